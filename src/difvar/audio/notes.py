"""NSynth-like notes: C4, D4, E4, F4 rendered offline with FluidSynth and General MIDI soundfonts.

An *instrument* (the "speaker" of a note set) is one (soundfont, GM program) pair. Unseen
instruments are the held-out GM programs (20 %, by a stable hash) in every soundfont, so no
rendering of a held-out program is heard in training, plus every program of a held-out
soundfont (``role="unseen"``: MuseScore General, used when its package is installed).
Debian's FluidR3 and TimGM6mb (two different sample sets) are both split by program.

Each take varies velocity (volume), note length (tempo) and an optional small room. The pitch
of every rendered note is checked (YIN over the sustain); notes whose pitch class is not the
intended one (bells, pitched effects, detuned patches) are rejected and listed in
``corpus.json`` with the measured pitch. Percussive and sound-effect programs (GM 113-128) have
no pitch and are excluded up front.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from difvar.audio.convert import held_out, stable_int, window_samples, write_clip
from difvar.audio.manifest import Clip
from difvar.config import MFCCConfig

NOTES: dict[str, int] = {"C4": 60, "D4": 62, "E4": 64, "F4": 65}  # intent -> MIDI note
N_MELODIC_PROGRAMS = 112  # GM programs 1-112; 113-128 are percussive / sound effects
UNSEEN_PROGRAM_FRACTION = 0.2
VELOCITY_RANGE = (40, 127)
NOTE_SECONDS_RANGE = (0.2, 0.75)  # key held for; the release rings on to the window's end
PITCH_TOLERANCE_SEMITONES = 0.5
PITCH_FMIN_HZ = 110.0
PITCH_FMAX_HZ = 2100.0
PITCH_SEGMENT = (0.04, 0.5)  # seconds of the note used for the pitch estimate
SILENT_PEAK = 1e-3
SYNTH_GAIN = 0.6
ROOM_PROBABILITY = 0.4
PROGRAMS_PER_TASK = 8


@dataclass(frozen=True)
class SoundFont:
    """A General MIDI soundfont on disk.

    ``role``: ``split`` (programs split by hash) or ``unseen`` (every program held out).
    """

    label: str
    path: str
    package: str
    role: str


SOUNDFONTS: tuple[SoundFont, ...] = (
    SoundFont("fluidr3", "/usr/share/sounds/sf2/FluidR3_GM.sf2", "fluid-soundfont-gm", "split"),
    SoundFont("timgm6mb", "/usr/share/sounds/sf2/TimGM6mb.sf2", "timgm6mb-soundfont", "split"),
    SoundFont(
        "musescore",
        "/usr/share/sounds/sf3/MuseScore_General.sf3",
        "musescore-general-soundfont-small",
        "unseen",
    ),
)

GM_PROGRAMS = (
    "acoustic grand piano", "bright acoustic piano", "electric grand piano", "honky-tonk piano",
    "electric piano 1", "electric piano 2", "harpsichord", "clavinet", "celesta", "glockenspiel",
    "music box", "vibraphone", "marimba", "xylophone", "tubular bells", "dulcimer",
    "drawbar organ", "percussive organ", "rock organ", "church organ", "reed organ", "accordion",
    "harmonica", "tango accordion", "nylon guitar", "steel guitar", "jazz guitar", "clean guitar",
    "muted guitar", "overdriven guitar", "distortion guitar", "guitar harmonics",
    "acoustic bass", "finger bass", "pick bass", "fretless bass", "slap bass 1", "slap bass 2",
    "synth bass 1", "synth bass 2", "violin", "viola", "cello", "contrabass", "tremolo strings",
    "pizzicato strings", "orchestral harp", "timpani", "string ensemble 1", "string ensemble 2",
    "synth strings 1", "synth strings 2", "choir aahs", "voice oohs", "synth voice",
    "orchestra hit", "trumpet", "trombone", "tuba", "muted trumpet", "french horn",
    "brass section", "synth brass 1", "synth brass 2", "soprano sax", "alto sax", "tenor sax",
    "baritone sax", "oboe", "english horn", "bassoon", "clarinet", "piccolo", "flute",
    "recorder", "pan flute", "blown bottle", "shakuhachi", "whistle", "ocarina", "square lead",
    "sawtooth lead", "calliope lead", "chiff lead", "charang lead", "voice lead", "fifths lead",
    "bass and lead", "new age pad", "warm pad", "polysynth pad", "choir pad", "bowed pad",
    "metallic pad", "halo pad", "sweep pad", "rain fx", "soundtrack fx", "crystal fx",
    "atmosphere fx", "brightness fx", "goblins fx", "echoes fx", "sci-fi fx", "sitar", "banjo",
    "shamisen", "koto", "kalimba", "bagpipe", "fiddle", "shanai",
)  # fmt: skip


@dataclass(frozen=True)
class NoteSetSpec:
    """A set of pitched notes rendered with FluidSynth.

    Attributes:
        notes: intent name -> MIDI note number, in environment order.
        takes: renderings per (instrument, note), each with its own velocity and length.
        n_programs: melodic GM programs per soundfont (at most 112), spread over the range.
        soundfonts: candidate soundfonts; those not installed are skipped (and listed).
    """

    name: str
    notes: dict[str, int]
    takes: int = 4
    n_programs: int = N_MELODIC_PROGRAMS
    soundfonts: tuple[SoundFont, ...] = SOUNDFONTS
    description: str = ""
    kind: str = "notes"
    size_options: tuple[str, ...] = ("takes", "n_programs")
    extra: dict[str, str] = field(default_factory=dict)

    @property
    def intents(self) -> tuple[str, ...]:
        return tuple(self.notes)


def midi_to_hz(note: float) -> float:
    """Frequency in Hz of a (fractional) MIDI note number (A4 = 69 = 440 Hz)."""
    return 440.0 * 2.0 ** ((note - 69.0) / 12.0)


def hz_to_midi(hz: float) -> float:
    """Fractional MIDI note number of a frequency in Hz."""
    return 69.0 + 12.0 * math.log2(hz / 440.0)


@dataclass(frozen=True)
class PitchCheck:
    """Result of :func:`check_pitch`: the measured pitch, its offset, and whether it passes."""

    ok: bool
    measured_midi: float
    octave: int  # octaves above (+) or below (-) the intended note
    cents: float  # pitch-class deviation in cents
    reason: str


def check_pitch(y: np.ndarray, sr: int, midi: int, note_seconds: float) -> PitchCheck:
    """Is ``y`` (``(n,)`` float32) the MIDI note ``midi``, in any octave?

    YIN (librosa) over the held part of the note; the median f0's pitch class must be within
    :data:`PITCH_TOLERANCE_SEMITONES` of the intended one. Octave shifts are allowed (many GM
    patches sound an octave off by design) and recorded.
    """
    import librosa

    if float(np.max(np.abs(y))) < SILENT_PEAK:
        return PitchCheck(False, float("nan"), 0, float("nan"), "silent (no sound rendered)")
    a = int(PITCH_SEGMENT[0] * sr)
    b = int(min(max(note_seconds, PITCH_SEGMENT[0] + 0.1), PITCH_SEGMENT[1]) * sr)
    seg = y[a:b]
    f0 = librosa.yin(seg, fmin=PITCH_FMIN_HZ, fmax=PITCH_FMAX_HZ, sr=sr, frame_length=1024)
    f0 = f0[np.isfinite(f0)]
    if len(f0) == 0:
        return PitchCheck(False, float("nan"), 0, float("nan"), "no pitch found")
    measured = hz_to_midi(float(np.median(f0)))
    diff = measured - midi
    dev = (diff + 6.0) % 12.0 - 6.0
    octave = int(round((diff - dev) / 12.0))
    ok = abs(dev) <= PITCH_TOLERANCE_SEMITONES
    reason = (
        "" if ok else f"wrong pitch: measured MIDI {measured:.2f}, expected {midi} (any octave)"
    )
    return PitchCheck(ok, measured, octave, dev * 100.0, reason)


def pick_programs(n: int) -> list[int]:
    """``n`` melodic GM programs (0-based) spread over 0..111, both program splits represented."""
    n = max(1, min(n, N_MELODIC_PROGRAMS))
    if n == N_MELODIC_PROGRAMS:
        return list(range(N_MELODIC_PROGRAMS))
    unseen = sorted(_unseen_programs())
    seen = [p for p in range(N_MELODIC_PROGRAMS) if p not in unseen]
    k_unseen = min(len(unseen), max(1, int(round(n * UNSEEN_PROGRAM_FRACTION)))) if n > 1 else 0
    k_seen = n - k_unseen

    def spread(pool: list[int], k: int) -> list[int]:
        if k <= 0:
            return []
        idx = np.linspace(0, len(pool) - 1, k).round().astype(int)
        return [pool[i] for i in sorted(set(idx.tolist()))]

    return sorted(spread(seen, k_seen) + spread(unseen, k_unseen))


@functools.lru_cache(maxsize=1)
def _unseen_programs() -> frozenset[int]:
    names = [str(p) for p in range(N_MELODIC_PROGRAMS)]
    return frozenset(int(p) for p in held_out(names, UNSEEN_PROGRAM_FRACTION, "gm-program"))


def instrument_split(font: SoundFont, program: int) -> str:
    """``train`` or ``unseen`` for one instrument (soundfont, program)."""
    if font.role == "unseen":
        return "unseen"
    return "unseen" if program in _unseen_programs() else "train"


def installed_soundfonts(fonts: Sequence[SoundFont] = SOUNDFONTS) -> list[SoundFont]:
    """The soundfonts of ``fonts`` present on this machine."""
    return [f for f in fonts if Path(f.path).is_file()]


# One synthesizer per worker process and soundfont (loading FluidR3 takes ~0.2 s).
_SYNTHS: dict[str, tuple[object, int]] = {}


def _synth(font: SoundFont, sr: int) -> tuple[object, int]:
    try:
        import fluidsynth
    except ImportError as exc:  # pragma: no cover - a hard dependency, kept for a clear message
        raise RuntimeError(
            "pyfluidsynth is missing: `pip install pyfluidsynth` (and apt-get install fluidsynth)"
        ) from exc
    key = f"{font.path}@{sr}"
    if key not in _SYNTHS:
        fs = fluidsynth.Synth(samplerate=float(sr), gain=SYNTH_GAIN)
        fs.setting("synth.reverb.active", 0)
        fs.setting("synth.chorus.active", 0)
        sfid = fs.sfload(font.path)
        if sfid < 0:
            raise RuntimeError(f"{font.path}: FluidSynth cannot load this soundfont")
        _SYNTHS[key] = (fs, sfid)
    return _SYNTHS[key]


def render_note(
    font: SoundFont, program: int, midi: int, velocity: int, note_seconds: float, cfg: MFCCConfig
) -> np.ndarray:
    """One note as mono float32 ``(window_samples,)``: key held ``note_seconds``, then released."""
    fs, sfid = _synth(font, cfg.sample_rate)
    sr = cfg.sample_rate
    total = window_samples(cfg)
    on = min(int(note_seconds * sr), total)
    fs.program_select(0, sfid, 0, program)  # type: ignore[attr-defined]
    fs.noteon(0, midi, velocity)  # type: ignore[attr-defined]
    a = fs.get_samples(on)  # type: ignore[attr-defined]
    fs.noteoff(0, midi)  # type: ignore[attr-defined]
    b = fs.get_samples(total - on) if total > on else np.zeros(0, np.int16)  # type: ignore[attr-defined]
    fs.cc(0, 120, 0)  # type: ignore[attr-defined]  # all sound off: nothing leaks into the next note
    fs.get_samples(256)  # type: ignore[attr-defined]
    stereo = np.concatenate([a, b]).astype(np.float32).reshape(-1, 2)
    return stereo.mean(axis=1) / 32768.0


def small_room(y: np.ndarray, sr: int, rng: np.random.Generator) -> np.ndarray:
    """Convolve with a random small-room impulse response (RT60 0.1-0.5 s); same length."""
    from scipy.signal import fftconvolve

    rt60 = float(rng.uniform(0.1, 0.5))
    n = int(rt60 * sr)
    t = np.arange(n) / sr
    ir = rng.standard_normal(n) * np.exp(-6.9 * t / rt60)
    ir[0] = 1.0 / float(rng.uniform(0.15, 0.6))  # direct path vs reverberant energy
    ir /= np.sqrt(np.sum(ir**2))
    return fftconvolve(y, ir)[: len(y)].astype(np.float32)


def _render_task(
    args: tuple[NoteSetSpec, SoundFont, list[int], str, int, MFCCConfig],
) -> tuple[list[Clip], list[dict[str, object]]]:
    spec, font, programs, out_dir, seed, cfg = args
    out = Path(out_dir)
    sr = cfg.sample_rate
    clips: list[Clip] = []
    rejected: list[dict[str, object]] = []
    for program in programs:
        split = instrument_split(font, program)
        speaker = f"{font.label}-p{program:03d}"
        for intent, midi in spec.notes.items():
            for take in range(spec.takes):
                rng = np.random.default_rng([seed, stable_int(speaker), midi, take])
                velocity = int(rng.integers(VELOCITY_RANGE[0], VELOCITY_RANGE[1] + 1))
                seconds = float(rng.uniform(*NOTE_SECONDS_RANGE))
                y = render_note(font, program, midi, velocity, seconds, cfg)
                check = check_pitch(y, sr, midi, seconds)
                if not check.ok:
                    rejected.append(
                        {
                            "speaker": speaker,
                            "program": program,
                            "instrument": GM_PROGRAMS[program],
                            "intent": intent,
                            "take": take,
                            "reason": check.reason,
                        }
                    )
                    continue
                room = bool(rng.random() < ROOM_PROBABILITY)
                if room:
                    y = small_room(y, sr, rng)
                peak = float(np.max(np.abs(y)))
                if peak > 0.99:
                    y = y * (0.99 / peak)
                rel = Path("clips") / split / speaker / f"{intent.lower()}_{take}.wav"
                write_clip(out / rel, y, sr)
                clips.append(
                    Clip(
                        path=rel.as_posix(),
                        intent=intent,
                        speaker=speaker,
                        engine="fluidsynth",
                        split=split,
                        extra={
                            "soundfont": font.label,
                            "program": str(program),
                            "instrument": GM_PROGRAMS[program],
                            "midi": str(midi),
                            "velocity": str(velocity),
                            "note_seconds": f"{seconds:.3f}",
                            "measured_midi": f"{check.measured_midi:.2f}",
                            "octave": str(check.octave),
                            "cents": f"{check.cents:.0f}",
                            "room": str(int(room)),
                            "take": str(take),
                            "real": "0",
                        },
                    )
                )
    return clips, rejected


def render_note_set(
    spec: NoteSetSpec,
    staging: Path,
    *,
    seed: int,
    jobs: int,
    cfg: MFCCConfig,
    progress: bool,
) -> tuple[list[Clip], dict[str, object]]:
    """Render every (instrument, note, take) into ``staging``; returns clips and build facts."""
    from concurrent.futures import ProcessPoolExecutor

    from rich.progress import Progress

    fonts = installed_soundfonts(spec.soundfonts)
    if not any(f.role == "split" for f in fonts):
        need = " ".join(f.package for f in spec.soundfonts if f.role == "split")
        raise FileNotFoundError(
            f"no General MIDI soundfont found at {[f.path for f in spec.soundfonts]}; "
            f"install one: `apt-get install fluidsynth {need}`"
        )
    programs = pick_programs(spec.n_programs)
    tasks = []
    for font in fonts:
        for i in range(0, len(programs), PROGRAMS_PER_TASK):
            chunk = programs[i : i + PROGRAMS_PER_TASK]
            tasks.append((spec, font, chunk, str(staging), seed, cfg))
    clips: list[Clip] = []
    rejected: list[dict[str, object]] = []
    with Progress(disable=not progress, transient=True) as bar:
        task = bar.add_task(f"rendering {spec.name}", total=len(tasks))
        if jobs > 1:
            with ProcessPoolExecutor(max_workers=jobs) as pool:
                for c, r in pool.map(_render_task, tasks):
                    clips.extend(c)
                    rejected.extend(r)
                    bar.advance(task)
        else:
            for t in tasks:
                c, r = _render_task(t)
                clips.extend(c)
                rejected.extend(r)
                bar.advance(task)
    missing = [
        {"soundfont": f.label, "path": f.path, "install": f"apt-get install {f.package}"}
        for f in spec.soundfonts
        if f not in fonts
    ]
    info: dict[str, object] = {
        "takes": spec.takes,
        "programs": programs,
        "soundfonts": [{"label": f.label, "path": f.path, "role": f.role} for f in fonts],
        "soundfonts_missing": missing,
        "unseen_programs": sorted(p for p in programs if p in _unseen_programs()),
        "rejected_notes": len(rejected),
        "rejected": rejected,
    }
    return clips, info
