"""Built-in sound sets, generated offline, and the registry that names them.

A set is a folder ``<root>/<name>/`` with ``clips/<split>/<speaker>/*.wav`` (16 kHz mono, at most
one MFCC window long), ``manifest.csv`` (see :mod:`difvar.audio.manifest`),
``features-<key>.npz`` (cached MFCC) and ``corpus.json`` (what was built, with which settings,
per-split counts and how long it took).

Registered sets (:data:`CORPORA`), intents in environment order:

=================  ======================================================================
``wordset``        "zero" "one" "two" "three" (spoken; the paper's Wordset from GSC)
``gsc-objects``    "house" "tree" "bird" "dog" (spoken)
``fsc``            activate / deactivate light, activate / deactivate music, bring shoes
                   (FSC-like sentences, many paraphrases, some only said by unseen speakers)
``synthetic``      first / second / third / fourth object (Row-real ordinal commands where
                   the reference side varies: "third from the right" = second object)
``synthetic-pill`` bring pill case (the Synthetic set's Desk command, used by ``mix-desk``)
``nsynth``         C4 D4 E4 F4 (FluidSynth notes over ~100 GM instruments, two soundfonts)
``ambient``        dog bark, jackhammer, clock alarm (real recordings + procedural sounds)
``mix-row``        first..fourth block = word / note / ambient sound (see :mod:`.mix`)
``mix-desk``       activate light, deactivate light, mute alarm, bring pill case
``fsc-grammar``    the fsc intents from a phrasing grammar (hundreds of wordings per intent, a
                   held-out part said only by unseen speakers; :mod:`.grammar`)
``mix-desk-grammar`` mix-desk with its light commands from ``fsc-grammar``
=================  ======================================================================

Speakers are split by person (TTS voice), instrument or recording source: nothing heard in
``unseen`` is heard in ``train``.
"""

from __future__ import annotations

import random
import tempfile
import time
from collections.abc import Callable
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any, Literal

import numpy as np

from difvar.audio import phrases
from difvar.audio.ambient import AmbientSetSpec, render_ambient_set
from difvar.audio.convert import (
    fit_to_window,
    normalise_peak,
    slug,
    stable_int,
    staged_dir,
    trim_silence,
    window_samples,
    window_seconds,
    write_clip,
)
from difvar.audio.features import DEFAULT_MFCC, file_mfcc, load_audio, mfcc_key, save_features
from difvar.audio.grammar import builtin_grammar
from difvar.audio.manifest import SPLITS, Clip, read_manifest, write_manifest
from difvar.audio.mix import MIX_DESK, MIX_DESK_GRAMMAR, MIX_ROW, MixSpec, assemble_mix
from difvar.audio.notes import NOTES, NoteSetSpec, render_note_set
from difvar.audio.voices import (
    NEURAL_VOICES,
    Prosody,
    Voice,
    select_voices,
    synthesize,
    synthesize_festival_batch,
    voice_split,
)
from difvar.config import MFCCConfig
from difvar.utils import PathLike, data_dir, write_json

SPEECH_FIT_MARGIN = 0.92  # re-speak faster when the trimmed utterance exceeds this much window
MAX_TTS_SPEEDUP = 3.0  # at most this much faster than the drawn speaking rate
FEATURE_CHUNK = 64  # clips per feature-extraction task


@dataclass(frozen=True)
class SpeechCorpusSpec:
    """A spoken corpus: intents, what each is said as, and how many voices say it.

    Attributes:
        intents: intent names, in the order environments index them.
        phrases: for each intent, the phrasings any speaker may use.
        unseen_phrases: phrasings said only by unseen speakers (held-out wording).
        takes: utterances per (voice, intent).
        n_espeak: espeak-ng persons (accent + variant); all flite/festival voices are added.
        neural_takes: utterances per intent by each neural voice (Piper's joe, hibari's heart;
            :func:`~difvar.audio.voices.neural_voices`, models inside their packages); ``0``
            leaves them out. Each is one person, so more takes than an espeak-ng persona's
            give the held-out engine of the proxy enough clips to measure.
        augment: apply noise / gain / stretch / pitch / shift augmentation.
        unseen_phrase_share: chance that an unseen speaker's take uses a held-out phrasing;
            ``None`` = draw uniformly over all its phrasings (the original sets). A grammar
            has hundreds of training wordings, so a uniform draw would rarely say a held-out one.

    Utterances longer than the MFCC window are spoken again faster (and, if still too long,
    time-compressed), so the whole command is heard; the manifest's ``fit`` column says so.
    """

    name: str
    intents: tuple[str, ...]
    phrases: dict[str, tuple[str, ...]]
    unseen_phrases: dict[str, tuple[str, ...]] = field(default_factory=dict)
    takes: int = 3
    n_espeak: int = 100
    augment: bool = True
    description: str = ""
    kind: str = "speech"
    size_options: tuple[str, ...] = ("n_espeak", "takes", "neural_takes")
    unseen_phrase_share: float | None = None
    neural_takes: int = 0


SoundSetSpec = SpeechCorpusSpec | NoteSetSpec | AmbientSetSpec | MixSpec

WORDSET = SpeechCorpusSpec(
    name="wordset",
    intents=("zero", "one", "two", "three"),
    phrases={w: (w,) for w in ("zero", "one", "two", "three")},
    description="Spoken numbers zero..three (the paper's Wordset, from GSC), TTS persons",
)
GSC_OBJECTS = SpeechCorpusSpec(
    name="gsc-objects",
    intents=phrases.GSC_OBJECTS,
    phrases={w: (w,) for w in phrases.GSC_OBJECTS},
    description="Spoken object names house, tree, bird, dog (GSC words), TTS persons",
)
FSC = SpeechCorpusSpec(
    name="fsc",
    intents=phrases.FSC_INTENTS,
    phrases=phrases.phrase_table(phrases.FSC_TEMPLATES),
    unseen_phrases=phrases.phrase_table(phrases.FSC_UNSEEN_TEMPLATES),
    takes=6,
    description=(
        "FSC-like household commands (Home env: light -> floor lamp, music -> TV, "
        "shoes -> pillow); unseen speakers also use held-out phrasings"
    ),
)
SYNTHETIC = SpeechCorpusSpec(
    name="synthetic",
    intents=phrases.SYNTHETIC_INTENTS,
    phrases=phrases.phrase_table(phrases.SYNTHETIC_TEMPLATES),
    unseen_phrases=phrases.phrase_table(phrases.SYNTHETIC_UNSEEN_TEMPLATES),
    takes=6,
    description=(
        "Synthetic ordinal commands for Row-real; the reference side varies "
        "('the third object from the right' is the second object)"
    ),
)
SYNTHETIC_PILL = SpeechCorpusSpec(
    name="synthetic-pill",
    intents=phrases.PILL_INTENTS,
    phrases=phrases.phrase_table(phrases.PILL_TEMPLATES),
    unseen_phrases=phrases.phrase_table(phrases.PILL_UNSEEN_TEMPLATES),
    takes=4,
    description="Synthetic 'bring pill case' commands (the Desk env's fourth intent)",
)
_FSC_GRAMMAR = builtin_grammar("fsc")
FSC_GRAMMAR = SpeechCorpusSpec(
    name="fsc-grammar",
    intents=_FSC_GRAMMAR.intents,
    phrases=_FSC_GRAMMAR.train,
    unseen_phrases=_FSC_GRAMMAR.held_out,
    takes=6,
    unseen_phrase_share=0.5,
    description=(
        "The fsc intents said in hundreds of ways (difvar/audio/data/fsc_grammar.yaml: verbs, "
        "objects, politeness, fillers, word order); unseen speakers also use the grammar's "
        'held-out part (new verbs, indirect requests: "it\'s dark in here")'
    ),
)
NSYNTH = NoteSetSpec(
    name="nsynth",
    notes=dict(NOTES),
    description=(
        "NSynth-like notes C4 D4 E4 F4 from FluidSynth over the 112 melodic GM programs; "
        "unseen = held-out programs and a held-out soundfont"
    ),
)
AMBIENT = AmbientSetSpec(
    name="ambient",
    description=(
        "Dog bark and jackhammer (US8K classes), clock alarm (ESC-50): real recordings "
        "from Debian packages and procedural generators"
    ),
)

CORPORA: dict[str, SoundSetSpec] = {
    s.name: s
    for s in (
        WORDSET,
        GSC_OBJECTS,
        FSC,
        SYNTHETIC,
        SYNTHETIC_PILL,
        NSYNTH,
        AMBIENT,
        MIX_ROW,
        MIX_DESK,
        FSC_GRAMMAR,
        MIX_DESK_GRAMMAR,
    )
}


SoundSetName = Literal[tuple(CORPORA)]  # type: ignore[valid-type]
"""The built-in sets' names (the command line's choices for ``--sounds``)."""


def register_corpus(spec: SoundSetSpec) -> None:
    """Add a set to the registry (name must be new)."""
    if spec.name in CORPORA:
        raise ValueError(f"corpus {spec.name!r} is already registered")
    CORPORA[spec.name] = spec


def corpus_dir(name: str, root: PathLike | None = None) -> Path:
    """Default folder of corpus ``name``: ``<data>/sounds/<name>``."""
    return Path(root) if root is not None else data_dir() / "sounds" / name


# --- speech -------------------------------------------------------------------------------------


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


def _finish_clip(y: np.ndarray, out: Path, cfg: MFCCConfig, augment: bool, seed: int) -> str:
    """Augment, fit to the window and peak-normalise a trimmed utterance into the WAV ``out``.

    Returns what fitting did (``""`` when nothing was needed).
    """
    sr = cfg.sample_rate
    if augment:
        np.random.seed(seed % (2**32))
        random.seed(seed)
        y = _augmenter()(y, sr)
    fitted = fit_to_window(y, sr, window_seconds(cfg), "fit")
    write_clip(out, normalise_peak(fitted.y), sr)
    return fitted.action


def _voice_jobs(
    spec: SpeechCorpusSpec, voice: Voice, seed: int
) -> list[tuple[str, str, str, int, Prosody]]:
    """(intent, text, file stem, take, prosody) for one voice."""
    rng = np.random.default_rng([seed, stable_int(voice.id)])
    split = voice_split(voice)
    jobs = []
    for intent in spec.intents:
        texts = list(spec.phrases[intent])
        if split == "unseen":
            texts += list(spec.unseen_phrases.get(intent, ()))
        own = list(spec.phrases[intent])
        held = list(spec.unseen_phrases.get(intent, ())) if split == "unseen" else []
        for take in range(spec.neural_takes if voice.engine in NEURAL_VOICES else spec.takes):
            if spec.unseen_phrase_share is not None and held:
                pool = held if rng.random() < spec.unseen_phrase_share else own
                text = pool[int(rng.integers(len(pool)))]
            else:
                text = texts[int(rng.integers(len(texts)))]
            prosody = Prosody(
                rate=float(rng.uniform(0.8, 1.25)), pitch=float(rng.uniform(0.75, 1.3))
            )
            jobs.append((intent, text, f"{slug(intent)}_{take}", take, prosody))
    return jobs


def _speak(voice: Voice, items: list[tuple[str, Path, Prosody]]) -> None:
    if voice.engine == "festival":
        synthesize_festival_batch(voice, items)
    else:
        for text, raw, prosody in items:
            synthesize(voice, text, raw, prosody)


def _build_voice(args: tuple[SpeechCorpusSpec, Voice, str, int, MFCCConfig]) -> list[Clip]:
    spec, voice, out_dir, seed, cfg = args
    out = Path(out_dir)
    sr = cfg.sample_rate
    split = voice_split(voice)
    speaker = slug(voice.id)
    jobs = _voice_jobs(spec, voice, seed)
    limit = SPEECH_FIT_MARGIN * window_samples(cfg)
    clips: list[Clip] = []
    with tempfile.TemporaryDirectory(prefix="difvar-tts-") as tmp:
        raws = [Path(tmp) / f"{stem}.wav" for _, _, stem, _, _ in jobs]
        prosodies = [p for *_, p in jobs]
        _speak(voice, [(t, r, p) for (_, t, _, _, p), r in zip(jobs, raws, strict=True)])
        waves = [trim_silence(load_audio(r, sr)) for r in raws]
        # Too long for the window: say it again, faster (natural speech beats time-stretching).
        again = [i for i, y in enumerate(waves) if len(y) > limit]
        if again:
            for i in again:
                factor = min(len(waves[i]) / (0.97 * limit), MAX_TTS_SPEEDUP)
                prosodies[i] = Prosody(prosodies[i].rate * factor, prosodies[i].pitch)
            fast = [Path(tmp) / f"fast-{jobs[i][2]}.wav" for i in again]
            _speak(voice, [(jobs[i][1], f, prosodies[i]) for i, f in zip(again, fast, strict=True)])
            for i, f in zip(again, fast, strict=True):
                waves[i] = trim_silence(load_audio(f, sr))
        for i, ((intent, text, stem, take, _), y) in enumerate(zip(jobs, waves, strict=True)):
            rel = Path("clips") / split / speaker / f"{stem}.wav"
            augment = spec.augment and take > 0  # take 0 stays clean
            fit = _finish_clip(
                y, out / rel, cfg, augment, seed * 1_000_003 + stable_int(voice.id) % 100_000 + i
            )
            if i in again:
                fit = ("re-spoken faster; " + fit).rstrip("; ")
            prosody = prosodies[i]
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
                        "fit": fit,
                        "real": "0",
                    },
                )
            )
    return clips


def render_speech_set(
    spec: SpeechCorpusSpec,
    staging: Path,
    *,
    seed: int,
    jobs: int,
    cfg: MFCCConfig,
    progress: bool,
) -> tuple[list[Clip], dict[str, object]]:
    """Speak every (voice, intent, take) of ``spec`` into ``staging``."""
    from rich.progress import Progress

    voices = select_voices(spec.n_espeak, seed, neural=spec.neural_takes > 0)
    args = [(spec, v, str(staging), seed, cfg) for v in voices]
    clips: list[Clip] = []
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
    info: dict[str, object] = {
        "n_espeak": spec.n_espeak,
        "takes": spec.takes,
        "neural_takes": spec.neural_takes,
        "voices": len(voices),
        "phrases": {i: len(spec.phrases[i]) for i in spec.intents},
        "unseen_phrases": {i: len(spec.unseen_phrases.get(i, ())) for i in spec.intents},
        "refit_clips": sum(bool(c.extra["fit"]) for c in clips),
    }
    return clips, info


def render_voice(
    spec: SpeechCorpusSpec,
    voice: Voice,
    out: PathLike,
    *,
    takes: int,
    seed: int = 0,
    cfg: MFCCConfig = DEFAULT_MFCC,
) -> list[Clip]:
    """``takes`` utterances of every intent of ``spec`` by one ``voice``, into the folder ``out``.

    Spoken as a set's build speaks them (rate and pitch drawn per take, take 0 clean, the others
    augmented when the set is), e.g. to simulate one person's recordings; clip paths are
    relative to ``out``.
    """
    if takes < 1:
        raise ValueError(f"takes must be >= 1, got {takes}")
    one = replace(spec, takes=takes, neural_takes=takes)  # a neural voice counts its own takes
    return _build_voice((one, voice, str(out), seed, cfg))


# --- features -----------------------------------------------------------------------------------


def _features_chunk(args: tuple[str, list[str], MFCCConfig]) -> np.ndarray:
    root, paths, cfg = args
    return np.stack([file_mfcc(Path(root) / p, cfg) for p in paths])


def build_features(
    out: PathLike, clips: list[Clip], cfg: MFCCConfig = DEFAULT_MFCC, jobs: int = 1
) -> Path:
    """Compute and cache the MFCC of every clip of a corpus folder; returns the cache path.

    Clip paths are relative to ``out`` (absolute paths, as written by ``--no-copy`` imports,
    are used as they are). The cache holds ``(N, l, m)`` float32.
    """
    out = Path(out)
    paths = [c.path for c in clips]
    if not paths:
        feats = np.zeros((0, cfg.n_frames, cfg.n_mfcc), np.float32)
    elif jobs > 1 and len(paths) > FEATURE_CHUNK:
        chunks = [paths[i : i + FEATURE_CHUNK] for i in range(0, len(paths), FEATURE_CHUNK)]
        with ProcessPoolExecutor(max_workers=jobs) as pool:
            feats = np.concatenate(
                list(pool.map(_features_chunk, [(str(out), ch, cfg) for ch in chunks]))
            )
    else:
        feats = _features_chunk((str(out), paths, cfg))
    path = out / f"features-{mfcc_key(cfg)}.npz"
    save_features(path, paths, feats, cfg)
    return path


# --- building any set ---------------------------------------------------------------------------


def corpus_summary(clips: list[Clip]) -> dict[str, object]:
    """Counts per split: clips, speakers, real clips, and clips per intent."""
    out: dict[str, object] = {"clips": len(clips)}
    for split in SPLITS:
        sel = [c for c in clips if c.split == split]
        out[split] = {
            "clips": len(sel),
            "speakers": len({c.speaker for c in sel}),
            "real_clips": sum(c.extra.get("real") == "1" for c in sel),
            "per_intent": {
                i: sum(c.intent == i for c in sel) for i in sorted({c.intent for c in sel})
            },
        }
    return out


def _check_coverage(spec: SoundSetSpec, clips: list[Clip]) -> list[str]:
    """Raise if an intent has no clip at all; return warnings for intents missing in a split."""
    have = {(c.intent, c.split) for c in clips}
    missing = [i for i in spec.intents if not any((i, s) in have for s in SPLITS)]
    if missing:
        raise RuntimeError(f"{spec.name}: no clip was made for intent(s) {missing}")
    return [
        f"split {s!r} has no clip of intent {i!r}"
        for i in spec.intents
        for s in SPLITS
        if (i, s) not in have
    ]


def _render(
    spec: SoundSetSpec,
    staging: Path,
    target: Path,
    common: dict[str, Any],
    size: dict[str, Any],
) -> tuple[list[Clip], dict[str, object]]:
    if isinstance(spec, SpeechCorpusSpec):
        return render_speech_set(replace(spec, **size), staging, **common)
    if isinstance(spec, NoteSetSpec):
        return render_note_set(replace(spec, **size), staging, **common)
    if isinstance(spec, AmbientSetSpec):
        return render_ambient_set(replace(spec, **size), staging, **common)
    if isinstance(spec, MixSpec):

        def ensure(name: str, folder: Path) -> Path:
            own = {k: v for k, v in size.items() if k in CORPORA[name].size_options}
            return ensure_corpus(name, folder, **common, **own)

        return assemble_mix(spec, staging, target.parent, ensure)
    raise TypeError(f"unknown kind of sound set: {type(spec).__name__}")


def build_set(
    spec: SoundSetSpec,
    out: PathLike | None = None,
    *,
    seed: int = 0,
    jobs: int = 2,
    cfg: MFCCConfig = DEFAULT_MFCC,
    progress: bool = True,
    **size: Any,
) -> Path:
    """Build any registered kind of set into ``out`` (default ``data/sounds/<name>``).

    Writes clips, ``manifest.csv`` (clips ordered by intent, so the first-seen intent order is
    the environment order), the feature cache and ``corpus.json``; the folder is replaced only
    when everything succeeded.

    Args:
        size: size options of the set's kind (``spec.size_options``), e.g. ``n_espeak``,
            ``takes`` (speech), ``n_programs`` (notes), ``n_families`` (ambient);
            ``None`` = the set's default.
    """
    given = {k: v for k, v in size.items() if v is not None}
    bad = sorted(set(given) - set(spec.size_options))
    if bad:
        raise TypeError(
            f"option(s) {bad} do not apply to {spec.name!r} ({spec.kind}); "
            f"its options: {list(spec.size_options)}"
        )
    target = corpus_dir(spec.name, out)
    t0 = time.time()
    common = {"seed": seed, "jobs": jobs, "cfg": cfg, "progress": progress}
    with staged_dir(target) as staging:
        clips, info = _render(spec, staging, target, common, given)
        order = {name: k for k, name in enumerate(spec.intents)}
        clips = sorted(clips, key=lambda c: order.get(c.intent, len(order)))
        warnings = _check_coverage(spec, clips)
        write_manifest(staging / "manifest.csv", clips)
        build_features(staging, clips, cfg, jobs=jobs)
        write_json(
            staging / "corpus.json",
            {
                "name": spec.name,
                "kind": spec.kind,
                "description": spec.description,
                "intents": list(spec.intents),
                "seed": seed,
                "options": given,
                "mfcc": cfg.model_dump(),
                **info,
                "warnings": warnings,
                "build_seconds": round(time.time() - t0, 1),
                **corpus_summary(clips),
            },
        )
    return target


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
    return build_set(
        spec, out, seed=seed, jobs=jobs, cfg=cfg, progress=progress, n_espeak=n_espeak, takes=takes
    )


def build_corpus(name: str, out: PathLike | None = None, **kwargs: Any) -> Path:
    """Build the registered set ``name`` (see :func:`build_set` for options)."""
    if name not in CORPORA:
        raise KeyError(f"unknown sound set {name!r}; known: {sorted(CORPORA)}")
    return build_set(CORPORA[name], out, **kwargs)


def ensure_corpus(name: str, root: PathLike | None = None, **kwargs: Any) -> Path:
    """Return the corpus folder, building it first if it has no manifest yet."""
    d = corpus_dir(name, root)
    if not (d / "manifest.csv").is_file():
        build_corpus(name, d, **kwargs)
    read_manifest(d / "manifest.csv")
    return d
