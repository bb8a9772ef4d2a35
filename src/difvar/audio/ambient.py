"""Environmental sounds: dog bark and jackhammer (UrbanSound8K classes), clock alarm (ESC-50).

Two kinds of clips, told apart by the manifest's ``real`` column:

* **real** (``real=1``, engine ``recording``): made from recordings that Debian packages ship
  (see :data:`REAL_SOURCES`): excerpts and bark sequences with random pitch, gain, background
  noise and room. The "speaker" is the recording; held-out recordings are only in ``unseen``.
  A recording whose package is not installed is skipped and listed in ``corpus.json``.
* **procedural** (``real=0``, engine ``procedural``): physically-motivated generators with wide
  variation. A *family* (one seed) is one dog / one machine / one alarm clock model; clips of a
  family vary around it. The "speaker" is the family; held-out families are only in ``unseen``.

No Debian package ships a jackhammer recording, so jackhammer is procedural only.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from difvar.audio.convert import (
    held_out,
    loudest_start,
    slug,
    stable_int,
    window_samples,
    write_clip,
)
from difvar.audio.manifest import Clip
from difvar.config import MFCCConfig

AMBIENT_INTENTS = ("dog bark", "jackhammer", "clock alarm")
UNSEEN_FAMILY_FRACTION = 0.2
SNR_DB_RANGE = (8.0, 35.0)
PEAK_RANGE = (0.3, 0.95)  # output loudness varies clip to clip
ROOM_RT60_RANGE = (0.05, 0.9)
EPS = 1e-9


@dataclass(frozen=True)
class RealSource:
    """A recording shipped by a Debian package, used as one real source of an intent."""

    intent: str
    name: str
    path: str
    package: str
    split: str


REAL_SOURCES: tuple[RealSource, ...] = (
    RealSource(
        "dog bark", "scratch-dog1", "/usr/share/scratch/Media/Sounds/Animal/Dog1.wav", "scratch",
        "train",
    ),
    RealSource(
        "dog bark", "scratch-dog2", "/usr/share/scratch/Media/Sounds/Animal/Dog2.wav", "scratch",
        "unseen",
    ),
    RealSource(
        "dog bark", "tuxpaint-dog", "/usr/share/tuxpaint/stamps/animals/mammals/dogs/dog.ogg",
        "tuxpaint-stamps-default", "train",
    ),
    RealSource(
        "clock alarm", "freedesktop-alarm-clock-elapsed",
        "/usr/share/sounds/freedesktop/stereo/alarm-clock-elapsed.oga", "sound-theme-freedesktop",
        "train",
    ),
    RealSource(
        "clock alarm", "lomiri-alarm-clock", "/usr/share/sounds/lomiri/ringtones/Alarm clock.ogg",
        "lomiri-sounds", "unseen",
    ),
    RealSource(
        "clock alarm", "lomiri-alarm-synth", "/usr/share/sounds/lomiri/ringtones/Alarm synth.ogg",
        "lomiri-sounds", "train",
    ),
)  # fmt: skip


@dataclass(frozen=True)
class AmbientSetSpec:
    """Environmental sounds, procedural and real.

    Attributes:
        intents: subset of :data:`AMBIENT_INTENTS`, in environment order.
        n_families: generator families (dogs, machines, alarm clocks) per intent.
        clips_per_family: clips per family.
        real_takes: clips derived from each real recording.
    """

    name: str
    intents: tuple[str, ...] = AMBIENT_INTENTS
    n_families: int = 40
    clips_per_family: int = 8
    real_takes: int = 40
    real_sources: tuple[RealSource, ...] = REAL_SOURCES
    description: str = ""
    kind: str = "ambient"
    size_options: tuple[str, ...] = ("n_families", "clips_per_family", "real_takes")


# --- shared signal pieces ----------------------------------------------------------------------


def colored_noise(n: int, rng: np.random.Generator, exponent: float) -> np.ndarray:
    """Noise with power spectrum ~ 1/f^exponent (0 white, 1 pink, 2 brown), unit RMS, ``(n,)``."""
    spec = np.fft.rfft(rng.standard_normal(n))
    f = np.fft.rfftfreq(n)
    f[0] = f[1] if n > 2 else 1.0
    y = np.fft.irfft(spec / f ** (exponent / 2.0), n)
    return (y / (np.sqrt(np.mean(y**2)) + EPS)).astype(np.float32)


def resonator(x: np.ndarray, freq: float, q: float, sr: int) -> np.ndarray:
    """Second-order band-pass (peaking) filter of ``x`` at ``freq`` Hz with quality ``q``."""
    from scipy.signal import iirpeak, lfilter

    freq = float(np.clip(freq, 30.0, sr / 2 * 0.95))
    b, a = iirpeak(freq, max(q, 0.5), fs=sr)
    return lfilter(b, a, x).astype(np.float32)


def lowpass(x: np.ndarray, cutoff: float, sr: int) -> np.ndarray:
    """Butterworth low-pass (4th order) at ``cutoff`` Hz."""
    from scipy.signal import butter, sosfilt

    cutoff = float(np.clip(cutoff, 100.0, sr / 2 * 0.95))
    return sosfilt(butter(4, cutoff, fs=sr, output="sos"), x).astype(np.float32)


def highpass(x: np.ndarray, cutoff: float, sr: int) -> np.ndarray:
    """Butterworth high-pass (2nd order) at ``cutoff`` Hz."""
    from scipy.signal import butter, sosfilt

    cutoff = float(np.clip(cutoff, 20.0, sr / 2 * 0.95))
    return sosfilt(butter(2, cutoff, btype="highpass", fs=sr, output="sos"), x).astype(np.float32)


def room(y: np.ndarray, sr: int, rng: np.random.Generator) -> np.ndarray:
    """A random room: exponentially decaying noise impulse response; same length as ``y``."""
    from scipy.signal import fftconvolve

    rt60 = float(rng.uniform(*ROOM_RT60_RANGE))
    n = max(8, int(rt60 * sr))
    t = np.arange(n) / sr
    ir = rng.standard_normal(n) * np.exp(-6.9 * t / rt60)
    ir = lowpass(ir, float(rng.uniform(2500, 7500)), sr)
    ir /= np.sqrt(np.sum(ir**2)) + EPS
    direct = float(rng.uniform(0.6, 3.0))  # direct-to-reverberant ratio (distance)
    out = direct * y + fftconvolve(y, ir)[: len(y)]
    return out.astype(np.float32)


def background(n: int, sr: int, rng: np.random.Generator) -> np.ndarray:
    """Street / park / room background: coloured noise plus an optional distant hum, unit RMS."""
    y = colored_noise(n, rng, float(rng.uniform(0.0, 2.0)))
    if rng.random() < 0.4:  # traffic / appliance hum
        t = np.arange(n) / sr
        f = float(rng.uniform(40, 160))
        y = y + float(rng.uniform(0.2, 1.0)) * np.sin(2 * np.pi * f * t + rng.uniform(0, 6.3))
    return (y / (np.sqrt(np.mean(y**2)) + EPS)).astype(np.float32)


def scene(y: np.ndarray, sr: int, rng: np.random.Generator) -> np.ndarray:
    """Place a dry event in a scene: room, background noise at a random SNR, random loudness."""
    if rng.random() < 0.8:
        y = room(y, sr, rng)
    sig = float(np.sqrt(np.mean(y**2))) + EPS
    snr = float(rng.uniform(*SNR_DB_RANGE))
    y = y + background(len(y), sr, rng) * sig / 10 ** (snr / 20)
    peak = float(np.max(np.abs(y))) + EPS
    return (y * float(rng.uniform(*PEAK_RANGE)) / peak).astype(np.float32)


def envelope(n: int, sr: int, attack: float, decay: float) -> np.ndarray:
    """Linear attack over ``attack`` s then exponential decay with time constant ``decay`` s."""
    t = np.arange(n) / sr
    env = np.minimum(1.0, t / max(attack, 1e-4)) * np.exp(-np.maximum(t - attack, 0) / decay)
    return env.astype(np.float32)


# --- dog bark -----------------------------------------------------------------------------------


def dog_family(rng: np.random.Generator) -> dict[str, float]:
    """One dog: size sets pitch, formants and bark length; plus roughness and habits."""
    size = float(rng.uniform(0, 1))  # 0 = small dog, 1 = big dog
    return {
        "f0": float(2 ** np.interp(1 - size, [0, 1], [np.log2(220), np.log2(950)])),
        "formant_scale": float(1.0 / (0.75 + 0.6 * size)),
        "bark_s": float(np.interp(size, [0, 1], [0.08, 0.24])),
        "noise": float(rng.uniform(0.1, 0.7)),
        "growl_hz": float(rng.uniform(25, 90)),
        "growl_depth": float(rng.uniform(0.0, 0.6)),
        "rise": float(rng.uniform(1.0, 6.0)),  # semitones up at the start of a bark
        "fall": float(rng.uniform(3.0, 12.0)),  # semitones down by its end
        "barks_mean": float(rng.uniform(1.0, 3.5)),
        "gap_s": float(rng.uniform(0.08, 0.3)),
    }


def _one_bark(p: dict[str, float], sr: int, rng: np.random.Generator) -> np.ndarray:
    dur = p["bark_s"] * float(rng.uniform(0.75, 1.3))
    n = int(dur * sr)
    t = np.arange(n) / sr
    x = t / dur
    f0 = p["f0"] * 2 ** (float(rng.uniform(-1.5, 1.5)) / 12)
    semis = np.where(
        x < 0.25, p["rise"] * x / 0.25, p["rise"] - (p["rise"] + p["fall"]) * (x - 0.25)
    )
    f = f0 * 2 ** (semis / 12)
    phase = 2 * np.pi * np.cumsum(f) / sr
    n_h = int(min(30, (sr / 2) // (f0 * 2 ** (p["rise"] / 12))))
    voiced = sum(np.sin(h * phase) / h**0.7 for h in range(1, max(n_h, 1) + 1))
    noise = colored_noise(n, rng, 0.5) * p["noise"] * float(np.std(voiced) + EPS)
    src = voiced + noise
    growl = 1 + p["growl_depth"] * np.sin(2 * np.pi * p["growl_hz"] * t)
    out = np.zeros(n, np.float32)
    for fmt, q, g in ((650, 4, 1.0), (1500, 6, 0.7), (2700, 8, 0.4)):
        out += g * resonator(src.astype(np.float32), fmt * p["formant_scale"], q, sr)
    env = envelope(n, sr, attack=0.008 + 0.01 * rng.random(), decay=dur * 0.45)
    return (out * env * growl).astype(np.float32)


def dog_clip(p: dict[str, float], n: int, sr: int, rng: np.random.Generator) -> np.ndarray:
    """1-4 barks of one dog with gaps, dry, ``(n,)``."""
    y = np.zeros(n, np.float32)
    k = int(np.clip(rng.poisson(p["barks_mean"] - 1) + 1, 1, 4))
    pos = int(rng.uniform(0.0, 0.25) * sr)
    for _ in range(k):
        b = _one_bark(p, sr, rng) * float(rng.uniform(0.5, 1.0))
        if pos >= n:
            break
        m = min(len(b), n - pos)
        y[pos : pos + m] += b[:m]
        pos += len(b) + int(p["gap_s"] * float(rng.uniform(0.6, 1.5)) * sr)
    return y


# --- jackhammer ---------------------------------------------------------------------------------


def jackhammer_family(rng: np.random.Generator) -> dict[str, float]:
    """One pneumatic hammer: blow rate, chisel resonances, thump, compressor drone."""
    n_modes = int(rng.integers(2, 5))
    fam: dict[str, float] = {
        "rate": float(rng.uniform(11, 30)),  # blows per second
        "jitter": float(rng.uniform(0.0, 0.12)),
        "thump_hz": float(rng.uniform(50, 160)),
        "thump_gain": float(rng.uniform(0.2, 1.2)),
        "ring_s": float(rng.uniform(0.006, 0.035)),
        "drone_hz": float(rng.uniform(28, 75)),
        "drone_gain": float(rng.uniform(0.02, 0.25)),
        "hiss_gain": float(rng.uniform(0.02, 0.25)),
        "distance_hz": float(rng.uniform(2500, 7500)),
        "pause_p": float(rng.uniform(0.0, 0.5)),
        "n_modes": float(n_modes),
    }
    for i in range(n_modes):
        fam[f"mode{i}"] = float(2 ** rng.uniform(np.log2(350), np.log2(4500)))
        fam[f"q{i}"] = float(rng.uniform(5, 40))
    return fam


def jackhammer_clip(p: dict[str, float], n: int, sr: int, rng: np.random.Generator) -> np.ndarray:
    """A hammer running (maybe stopping or starting within the clip), dry, ``(n,)``."""
    exc = np.zeros(n, np.float32)
    period = sr / (p["rate"] * float(rng.uniform(0.9, 1.1)))
    on = np.ones(n, bool)
    if rng.random() < p["pause_p"]:  # the operator starts or stops within the clip
        cut = int(rng.uniform(0.3, 0.7) * n)
        on[:cut] = rng.random() < 0.5
        on[cut:] = not on[0]
    t = float(rng.uniform(0, period))
    while t < n:
        i = int(t)
        if on[i]:
            burst = int(rng.uniform(0.002, 0.006) * sr)
            exc[i : i + burst] += rng.standard_normal(min(burst, n - i)) * float(
                rng.uniform(0.6, 1)
            )
        t += period * (1 + p["jitter"] * float(rng.standard_normal()))
    ring = np.zeros(n, np.float32)
    for i in range(int(p["n_modes"])):
        ring += resonator(exc, p[f"mode{i}"], p[f"q{i}"], sr)
    tail = envelope(int(p["ring_s"] * 5 * sr) + 1, sr, 0.0005, p["ring_s"])
    from scipy.signal import fftconvolve

    ring = fftconvolve(ring, tail)[:n].astype(np.float32)
    thump = resonator(exc, p["thump_hz"], 2.0, sr) * p["thump_gain"] * 4
    tt = np.arange(n) / sr
    drone = (
        sum(np.sin(2 * np.pi * h * p["drone_hz"] * tt) / h for h in range(1, 8))
        * p["drone_gain"]
        * on
    )
    hiss = highpass(colored_noise(n, rng, 0.0), 3000, sr) * p["hiss_gain"] * on
    level = float(np.std(ring) + EPS)
    y = ring / level + thump / level + drone + hiss
    return lowpass(y.astype(np.float32), p["distance_hz"], sr)


# --- clock alarm --------------------------------------------------------------------------------

ALARM_TYPES = ("digital", "bell", "warble")
BELL_RATIOS = (1.0, 2.32, 4.25, 6.63)  # inharmonic partials of a small bell


def alarm_family(rng: np.random.Generator) -> dict[str, float]:
    """One alarm clock model: a digital beeper, a mechanical twin bell, or a warbling chirp."""
    kind = int(rng.integers(len(ALARM_TYPES)))
    return {
        "kind": float(kind),
        "freq": float(rng.uniform(1800, 4200) if kind != 1 else rng.uniform(1200, 3400)),
        "freq2": float(rng.uniform(0.75, 1.3)),  # second tone / second bell, relative
        "two_tone": float(rng.random() < 0.4),
        "beep_s": float(rng.uniform(0.04, 0.16)),
        "beep_gap_s": float(rng.uniform(0.03, 0.12)),
        "group": float(rng.integers(1, 5)),
        "group_gap_s": float(rng.uniform(0.15, 0.5)),
        "square": float(rng.uniform(0, 1)),  # 0 = sine beep, 1 = square-ish
        "strike_hz": float(rng.uniform(12, 26)),
        "bell_decay_s": float(rng.uniform(0.08, 0.4)),
        "rattle": float(rng.uniform(0.0, 0.4)),
        "warble_hz": float(rng.uniform(4, 16)),
        "warble_depth": float(rng.uniform(0.05, 0.25)),
    }


def _tone(f: float, n: int, sr: int, square: float) -> np.ndarray:
    t = np.arange(n) / sr
    y = np.sin(2 * np.pi * f * t)
    for h in (3, 5, 7):
        if h * f < sr / 2:
            y = y + square * np.sin(2 * np.pi * h * f * t) / h
    return y.astype(np.float32)


def alarm_clip(p: dict[str, float], n: int, sr: int, rng: np.random.Generator) -> np.ndarray:
    """The alarm ringing for one window, starting anywhere in its pattern, dry, ``(n,)``."""
    kind = ALARM_TYPES[int(p["kind"])]
    f = p["freq"] * 2 ** (float(rng.uniform(-0.4, 0.4)) / 12)
    pad = n * 2
    y = np.zeros(pad, np.float32)
    if kind == "digital":
        beep = int(p["beep_s"] * sr)
        env = np.minimum(1, np.minimum(np.arange(beep), np.arange(beep)[::-1]) / (0.004 * sr))
        pos = 0
        while pos < pad:
            for g in range(int(p["group"])):
                freq = f * (p["freq2"] if p["two_tone"] and g % 2 else 1.0)
                m = min(beep, pad - pos)
                if m <= 0:
                    break
                y[pos : pos + m] += (_tone(freq, beep, sr, p["square"]) * env)[:m]
                pos += beep + int(p["beep_gap_s"] * sr)
            pos += int(p["group_gap_s"] * sr)
    elif kind == "bell":
        period = sr / p["strike_hz"]
        ring_n = int(p["bell_decay_s"] * 4 * sr)
        strike = np.zeros(ring_n, np.float32)
        for k, r in enumerate(BELL_RATIOS):
            if f * r < sr / 2:
                strike += (
                    _tone(f * r, ring_n, sr, 0.0)
                    * envelope(ring_n, sr, 0.001, p["bell_decay_s"] / (1 + k))
                    / (1 + k)
                )
        t, k = 0.0, 0
        while t < pad:
            i = int(t)
            bell = strike if not (p["two_tone"] and k % 2) else _retune(strike, p["freq2"])
            m = min(ring_n, pad - i)
            y[i : i + m] += bell[:m] * float(rng.uniform(0.7, 1.0))
            t += period * (1 + 0.05 * float(rng.standard_normal()))
            k += 1
        y += highpass(colored_noise(pad, rng, 0.0), 2000, sr) * p["rattle"] * float(np.std(y))
    else:  # warble: a chirping tone, frequency-modulated, in bursts
        tt = np.arange(pad) / sr
        inst = f * (1 + p["warble_depth"] * np.sin(2 * np.pi * p["warble_hz"] * tt))
        y = np.sin(2 * np.pi * np.cumsum(inst) / sr).astype(np.float32)
        burst = p["beep_s"] * 4 + p["group_gap_s"]
        gate = (tt % burst) < p["beep_s"] * 4
        y *= gate.astype(np.float32)
    start = int(rng.uniform(0, n))
    return y[start : start + n]


def _retune(x: np.ndarray, ratio: float) -> np.ndarray:
    idx = np.arange(len(x)) * ratio
    return np.interp(idx, np.arange(len(x)), x, right=0.0).astype(np.float32)


GENERATORS: dict[
    str,
    tuple[
        Callable[[np.random.Generator], dict[str, float]],
        Callable[[dict[str, float], int, int, np.random.Generator], np.ndarray],
    ],
] = {
    "dog bark": (dog_family, dog_clip),
    "jackhammer": (jackhammer_family, jackhammer_clip),
    "clock alarm": (alarm_family, alarm_clip),
}


# --- real recordings ----------------------------------------------------------------------------


def _pitch_speed(y: np.ndarray, semitones: float) -> np.ndarray:
    """Resample-based pitch+speed change (a bigger or smaller dog, a slower or faster alarm)."""
    ratio = 2 ** (semitones / 12)
    idx = np.arange(0, len(y) - 1, ratio)
    return np.interp(idx, np.arange(len(y)), y).astype(np.float32)


def real_clip(
    source: RealSource, rec: np.ndarray, n: int, sr: int, rng: np.random.Generator
) -> np.ndarray:
    """One clip from a recording: barks in a sequence, or an excerpt of a long alarm; dry."""
    from difvar.audio.convert import trim_silence

    if len(rec) < n // 2:  # a single short event (a bark): make a sequence of 1-4
        event = trim_silence(rec)
        y = np.zeros(n, np.float32)
        pos = int(rng.uniform(0, 0.25) * sr)
        for _ in range(int(rng.integers(1, 5))):
            e = _pitch_speed(event, float(rng.uniform(-3, 3))) * float(rng.uniform(0.5, 1.0))
            if pos >= n:
                break
            m = min(len(e), n - pos)
            y[pos : pos + m] += e[:m]
            pos += len(e) + int(rng.uniform(0.05, 0.35) * sr)
        return y
    x = _pitch_speed(rec, float(rng.uniform(-1.5, 1.5)))
    if len(x) <= n:
        out = np.zeros(n, np.float32)
        out[: len(x)] = x
        return out
    if rng.random() < 0.5:  # the loudest window, or anywhere with sound in it
        start = loudest_start(x, n)
    else:
        start = int(rng.integers(0, len(x) - n))
        if np.max(np.abs(x[start : start + n])) < 0.05 * np.max(np.abs(x)):
            start = loudest_start(x, n)
    return x[start : start + n].copy()


# --- building -----------------------------------------------------------------------------------


def family_splits(intent: str, n_families: int) -> dict[int, str]:
    """Split of each procedural family of ``intent``: ``train`` or ``unseen`` (stable)."""
    names = [str(i) for i in range(n_families)]
    unseen = held_out(names, UNSEEN_FAMILY_FRACTION, f"family:{intent}")
    return {i: ("unseen" if str(i) in unseen else "train") for i in range(n_families)}


def _family_task(
    args: tuple[str, int, str, int, int, str, MFCCConfig],
) -> list[Clip]:
    intent, family, split, clips_per_family, seed, out_dir, cfg = args
    make_family, make_clip = GENERATORS[intent]
    sr, n = cfg.sample_rate, window_samples(cfg)
    frng = np.random.default_rng([seed, stable_int(intent), family])
    params = make_family(frng)
    speaker = f"gen-{slug(intent)}-{family:03d}"
    clips = []
    for k in range(clips_per_family):
        rng = np.random.default_rng([seed, stable_int(intent), family, k + 1])
        y = scene(make_clip(params, n, sr, rng), sr, rng)
        rel = Path("clips") / split / speaker / f"{slug(intent)}_{k}.wav"
        write_clip(Path(out_dir) / rel, y, sr)
        extra = {"real": "0", "family": str(family), "take": str(k)}
        if intent == "clock alarm":
            extra["alarm_type"] = ALARM_TYPES[int(params["kind"])]
        clips.append(Clip(rel.as_posix(), intent, speaker, "procedural", split, extra))
    return clips


def _real_task(args: tuple[RealSource, int, int, str, MFCCConfig]) -> list[Clip]:
    from difvar.audio.features import load_audio

    source, takes, seed, out_dir, cfg = args
    sr, n = cfg.sample_rate, window_samples(cfg)
    rec = load_audio(source.path, sr)
    clips = []
    for k in range(takes):
        rng = np.random.default_rng([seed, stable_int(source.name), k])
        y = scene(real_clip(source, rec, n, sr, rng), sr, rng)
        rel = Path("clips") / source.split / source.name / f"{slug(source.intent)}_{k}.wav"
        write_clip(Path(out_dir) / rel, y, sr)
        extra = {"real": "1", "source_file": source.path, "package": source.package, "take": str(k)}
        clips.append(
            Clip(rel.as_posix(), source.intent, source.name, "recording", source.split, extra)
        )
    return clips


def render_ambient_set(
    spec: AmbientSetSpec,
    staging: Path,
    *,
    seed: int,
    jobs: int,
    cfg: MFCCConfig,
    progress: bool,
) -> tuple[list[Clip], dict[str, object]]:
    """Generate every family's clips and the real-recording clips into ``staging``."""
    from concurrent.futures import ProcessPoolExecutor

    from rich.progress import Progress

    unknown = [i for i in spec.intents if i not in GENERATORS]
    if unknown:
        raise ValueError(f"no generator for intent(s) {unknown}; known: {sorted(GENERATORS)}")
    family_tasks: list[tuple[str, int, str, int, int, str, MFCCConfig]] = []
    for intent in spec.intents:
        for fam, split in family_splits(intent, spec.n_families).items():
            family_tasks.append(
                (intent, fam, split, spec.clips_per_family, seed, str(staging), cfg)
            )
    sources = [s for s in spec.real_sources if s.intent in spec.intents]
    present = [s for s in sources if Path(s.path).is_file()]
    missing = [s for s in sources if s not in present]
    real_tasks = [(s, spec.real_takes, seed, str(staging), cfg) for s in present]
    clips: list[Clip] = []
    with Progress(disable=not progress, transient=True) as bar:
        task = bar.add_task(f"generating {spec.name}", total=len(family_tasks) + len(real_tasks))
        if jobs > 1:
            with ProcessPoolExecutor(max_workers=jobs) as pool:
                for res in pool.map(_family_task, family_tasks, chunksize=4):
                    clips.extend(res)
                    bar.advance(task)
                for res in pool.map(_real_task, real_tasks):
                    clips.extend(res)
                    bar.advance(task)
        else:
            for t in family_tasks:
                clips.extend(_family_task(t))
                bar.advance(task)
            for r in real_tasks:
                clips.extend(_real_task(r))
                bar.advance(task)
    info: dict[str, object] = {
        "n_families": spec.n_families,
        "clips_per_family": spec.clips_per_family,
        "real_takes": spec.real_takes,
        "real_sources": [
            {"intent": s.intent, "name": s.name, "path": s.path, "split": s.split} for s in present
        ],
        "real_sources_missing": [
            {"name": s.name, "path": s.path, "install": f"apt-get install {s.package}"}
            for s in missing
        ],
        "real_clips": sum(c.extra.get("real") == "1" for c in clips),
    }
    return clips, info
