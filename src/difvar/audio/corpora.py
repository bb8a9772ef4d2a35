"""Built-in sound corpora, generated offline, and the registry that names them.

A corpus is a folder ``<root>/<name>/`` with ``clips/<split>/<speaker>/*.wav`` (16 kHz mono),
``manifest.csv`` (see :mod:`difvar.audio.manifest`), ``features-<key>.npz`` (cached MFCC) and
``corpus.json`` (what was built, with which settings, and how long it took).
"""

from __future__ import annotations

import random
import re
import shutil
import tempfile
import time
from collections.abc import Callable
from concurrent.futures import ProcessPoolExecutor
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np

from difvar.audio.features import DEFAULT_MFCC, file_mfcc, load_audio, mfcc_key, save_features
from difvar.audio.manifest import Clip, read_manifest, write_manifest
from difvar.audio.voices import (
    Prosody,
    Voice,
    select_voices,
    synthesize,
    synthesize_festival_batch,
    voice_split,
)
from difvar.config import MFCCConfig
from difvar.utils import PathLike, data_dir, write_json


@dataclass(frozen=True)
class SpeechCorpusSpec:
    """A spoken corpus: intents, what each is said as, and how many voices say it.

    Attributes:
        intents: intent names, in the order environments index them.
        phrases: for each intent, the phrasings any speaker may use.
        unseen_phrases: phrasings said only by unseen speakers (held-out wording).
        takes: utterances per (voice, intent).
        n_espeak: espeak-ng persons (accent + variant); all flite/festival voices are added.
        augment: apply noise / gain / stretch / pitch / shift augmentation.
    """

    name: str
    intents: tuple[str, ...]
    phrases: dict[str, tuple[str, ...]]
    unseen_phrases: dict[str, tuple[str, ...]] = field(default_factory=dict)
    takes: int = 3
    n_espeak: int = 100
    augment: bool = True
    description: str = ""


WORDSET = SpeechCorpusSpec(
    name="wordset",
    intents=("zero", "one", "two", "three"),
    phrases={w: (w,) for w in ("zero", "one", "two", "three")},
    description="Spoken numbers zero..three (the paper's Wordset, from GSC), TTS persons",
)

CORPORA: dict[str, SpeechCorpusSpec] = {WORDSET.name: WORDSET}


def register_corpus(spec: SpeechCorpusSpec) -> None:
    """Add a corpus to the registry (name must be new)."""
    if spec.name in CORPORA:
        raise ValueError(f"corpus {spec.name!r} is already registered")
    CORPORA[spec.name] = spec


def corpus_dir(name: str, root: PathLike | None = None) -> Path:
    """Default folder of corpus ``name``: ``<data>/sounds/<name>``."""
    return Path(root) if root is not None else data_dir() / "sounds" / name


def _augmenter() -> Callable[[np.ndarray, int], np.ndarray]:
    from audiomentations import AddGaussianSNR, Compose, Gain, PitchShift, Shift, TimeStretch

    comp = Compose(
        [
            AddGaussianSNR(min_snr_db=15.0, max_snr_db=40.0, p=0.6),
            Gain(min_gain_db=-8.0, max_gain_db=6.0, p=0.5),
            TimeStretch(min_rate=0.85, max_rate=1.15, leave_length_unchanged=False, p=0.3),
            PitchShift(min_semitones=-2.0, max_semitones=2.0, p=0.3),
            Shift(min_shift=-0.08, max_shift=0.08, shift_unit="fraction", rollover=False, p=0.5),
        ]
    )
    return lambda y, sr: comp(samples=y, sample_rate=sr)


def _finish_clip(raw: Path, out: Path, sr: int, augment: bool, seed: int) -> None:
    """Resample, trim silence, augment and peak-normalise ``raw`` into a 16-bit WAV ``out``."""
    import librosa
    import soundfile as sf

    y = load_audio(raw, sr)
    y, _ = librosa.effects.trim(y, top_db=35)
    if augment:
        np.random.seed(seed % (2**32))
        random.seed(seed)
        y = _augmenter()(y, sr)
    peak = float(np.max(np.abs(y))) or 1.0
    y = 0.9 * y / peak
    out.parent.mkdir(parents=True, exist_ok=True)
    sf.write(str(out), y.astype(np.float32), sr, subtype="PCM_16")


def _slug(s: str) -> str:
    return re.sub(r"[^a-zA-Z0-9]+", "-", s).strip("-").lower()


def _voice_jobs(
    spec: SpeechCorpusSpec, voice: Voice, seed: int
) -> list[tuple[str, str, str, int, Prosody]]:
    """(intent, text, file stem, take, prosody) for one voice."""
    rng = np.random.default_rng([seed, _stable_int(voice.id)])
    split = voice_split(voice)
    jobs = []
    for intent in spec.intents:
        texts = list(spec.phrases[intent])
        if split == "unseen":
            texts += list(spec.unseen_phrases.get(intent, ()))
        for take in range(spec.takes):
            text = texts[int(rng.integers(len(texts)))]
            prosody = Prosody(
                rate=float(rng.uniform(0.8, 1.25)), pitch=float(rng.uniform(0.75, 1.3))
            )
            jobs.append((intent, text, f"{_slug(intent)}_{take}", take, prosody))
    return jobs


def _build_voice(args: tuple[SpeechCorpusSpec, Voice, str, int, int]) -> list[Clip]:
    spec, voice, out_dir, seed, sr = args
    out = Path(out_dir)
    split = voice_split(voice)
    speaker = _slug(voice.id)
    jobs = _voice_jobs(spec, voice, seed)
    clips: list[Clip] = []
    with tempfile.TemporaryDirectory(prefix="difvar-tts-") as tmp:
        raws = [Path(tmp) / f"{stem}.wav" for _, _, stem, _, _ in jobs]
        if voice.engine == "festival":
            synthesize_festival_batch(voice, [(t, r, p) for (_, t, _, _, p), r in zip(jobs, raws)])
        else:
            for (_, text, _, _, prosody), raw in zip(jobs, raws):
                synthesize(voice, text, raw, prosody)
        for i, ((intent, text, stem, take, prosody), raw) in enumerate(zip(jobs, raws)):
            rel = Path("clips") / split / speaker / f"{stem}.wav"
            augment = spec.augment and take > 0  # take 0 stays clean
            _finish_clip(
                raw, out / rel, sr, augment, seed * 1_000_003 + _stable_int(voice.id) % 100_000 + i
            )
            clips.append(
                Clip(
                    path=rel.as_posix(),
                    intent=intent,
                    speaker=speaker,
                    engine=voice.engine,
                    split=split,
                    extra={
                        "text": text,
                        "person": voice.person,
                        "take": str(take),
                        "rate": f"{prosody.rate:.3f}",
                        "pitch": f"{prosody.pitch:.3f}",
                        "augmented": str(int(augment)),
                        "real": "0",
                    },
                )
            )
    return clips


def build_features(out: PathLike, clips: list[Clip], cfg: MFCCConfig = DEFAULT_MFCC) -> Path:
    """Compute and cache the MFCC of every clip of a corpus folder; returns the cache path."""
    out = Path(out)
    feats = np.stack([file_mfcc(out / c.path, cfg) for c in clips]) if clips else np.zeros((0,))
    path = out / f"features-{mfcc_key(cfg)}.npz"
    save_features(path, [c.path for c in clips], feats, cfg)
    return path


def build_speech_corpus(
    spec: SpeechCorpusSpec,
    out: PathLike | None = None,
    *,
    n_espeak: int | None = None,
    takes: int | None = None,
    seed: int = 0,
    jobs: int = 2,
    cfg: MFCCConfig = DEFAULT_MFCC,
    progress: bool = True,
) -> Path:
    """Render a spoken corpus with offline TTS voices; write clips, manifest and features.

    Args:
        spec: what to say.
        out: target folder (default ``data/sounds/<name>``); replaced atomically when done.
        n_espeak / takes: override the spec's size (small values for tests).
        jobs: worker processes.

    Returns:
        The corpus folder.
    """
    from rich.progress import Progress

    if n_espeak is not None or takes is not None:
        spec = SpeechCorpusSpec(
            **{**asdict(spec), "n_espeak": n_espeak or spec.n_espeak, "takes": takes or spec.takes}
        )
    target = corpus_dir(spec.name, out)
    t0 = time.time()
    voices = select_voices(spec.n_espeak, seed)
    staging = Path(
        tempfile.mkdtemp(
            prefix=f".{target.name}.", dir=target.parent if target.parent.exists() else None
        )
    )
    target.parent.mkdir(parents=True, exist_ok=True)
    try:
        clips: list[Clip] = []
        args = [(spec, v, str(staging), seed, cfg.sample_rate) for v in voices]
        with Progress(disable=not progress, transient=True) as bar:
            task = bar.add_task(f"speaking {spec.name}", total=len(args))
            if jobs > 1:
                with ProcessPoolExecutor(max_workers=jobs) as pool:
                    for res in pool.map(_build_voice, args):
                        clips.extend(res)
                        bar.advance(task)
            else:
                for a in args:
                    clips.extend(_build_voice(a))
                    bar.advance(task)
        write_manifest(staging / "manifest.csv", clips)
        build_features(staging, clips, cfg)
        summary = corpus_summary(clips)
        write_json(
            staging / "corpus.json",
            {
                "name": spec.name,
                "description": spec.description,
                "intents": list(spec.intents),
                "seed": seed,
                "n_espeak": spec.n_espeak,
                "takes": spec.takes,
                "mfcc": cfg.model_dump(),
                "build_seconds": round(time.time() - t0, 1),
                **summary,
            },
        )
        if target.exists():
            shutil.rmtree(target)
        staging.rename(target)
    finally:
        if staging.exists():
            shutil.rmtree(staging, ignore_errors=True)
    return target


def corpus_summary(clips: list[Clip]) -> dict[str, object]:
    """Counts per split: clips, speakers, and clips per intent."""
    out: dict[str, object] = {"clips": len(clips)}
    for split in ("train", "unseen"):
        sel = [c for c in clips if c.split == split]
        out[split] = {
            "clips": len(sel),
            "speakers": len({c.speaker for c in sel}),
            "per_intent": {
                i: sum(c.intent == i for c in sel) for i in sorted({c.intent for c in sel})
            },
        }
    return out


def build_corpus(name: str, out: PathLike | None = None, **kwargs: object) -> Path:
    """Build the registered corpus ``name`` (see :func:`build_speech_corpus` for options)."""
    if name not in CORPORA:
        raise KeyError(f"unknown sound set {name!r}; known: {sorted(CORPORA)}")
    return build_speech_corpus(CORPORA[name], out, **kwargs)  # type: ignore[arg-type]


def ensure_corpus(name: str, root: PathLike | None = None, **kwargs: object) -> Path:
    """Return the corpus folder, building it first if it has no manifest yet."""
    d = corpus_dir(name, root)
    if not (d / "manifest.csv").is_file():
        build_corpus(name, d, **kwargs)
    read_manifest(d / "manifest.csv")
    return d


def _stable_int(s: str) -> int:
    """A process-independent hash of ``s`` (Python's ``hash`` is salted per process)."""
    import hashlib

    return int(hashlib.sha1(s.encode()).hexdigest()[:8], 16)
