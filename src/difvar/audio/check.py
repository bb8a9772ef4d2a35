"""``difvar sounds check DIR``: every problem of a sound set (or a folder of sound files), by file.

Problems are *errors* (the clip cannot be used: missing, empty, corrupt, silent, NaN; a speaker
in both splits; a broken manifest) or *warnings* (the clip works but not as intended: far longer
than the MFCC window, so most of it is never heard; an intent with no clip in a split; a stale
feature cache). Automatic conversions (other sample rates, stereo) are not problems; they are
counted and listed with ``--verbose``.
"""

from __future__ import annotations

from collections import Counter, defaultdict
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass, field
from pathlib import Path

from difvar.audio.convert import (
    LONG_CLIP_FACTOR,
    audio_info,
    conversion_note,
    trim_silence,
    window_seconds,
)
from difvar.audio.features import DEFAULT_MFCC, AudioError, load_audio, load_features, mfcc_key
from difvar.audio.manifest import SPLITS, read_manifest
from difvar.config import MFCCConfig
from difvar.utils import PathLike

AUDIO_SUFFIXES = (".wav", ".flac", ".ogg", ".oga", ".mp3", ".aif", ".aiff")
CHECK_CHUNK = 32


@dataclass(frozen=True)
class Problem:
    """One problem: the file (or ``manifest.csv``), ``error`` or ``warning``, and why."""

    path: str
    severity: str
    reason: str


@dataclass
class CheckReport:
    """Everything :func:`check_dir` found."""

    root: Path
    clips: int = 0
    problems: list[Problem] = field(default_factory=list)
    conversions: list[tuple[str, str]] = field(default_factory=list)

    @property
    def errors(self) -> list[Problem]:
        return [p for p in self.problems if p.severity == "error"]

    @property
    def warnings(self) -> list[Problem]:
        return [p for p in self.problems if p.severity == "warning"]

    @property
    def ok(self) -> bool:
        """True when there is no problem at all (conversions are fine)."""
        return not self.problems


def inspect_clip(
    path: PathLike, cfg: MFCCConfig = DEFAULT_MFCC, long_factor: float = LONG_CLIP_FACTOR
) -> tuple[list[Problem], str]:
    """Problems of one sound file and the conversions it needs (``""`` when none)."""
    p = Path(path)
    info = audio_info(p)
    try:
        y = load_audio(p, cfg.sample_rate)
    except AudioError as exc:
        return [Problem(str(p), "error", exc.reason)], ""
    problems = []
    window = window_seconds(cfg)
    sound = len(trim_silence(y)) / cfg.sample_rate
    if sound > long_factor * window:
        problems.append(
            Problem(
                str(p),
                "warning",
                f"{sound:.2f} s of sound, far longer than the {window:.2f} s MFCC window: only "
                f"the first {window:.2f} s is heard; shorten the clip, or import it with "
                "`difvar sounds import` (which fits or crops it)",
            )
        )
    return problems, conversion_note(info, cfg.sample_rate)


def _inspect_chunk(args: tuple[list[str], MFCCConfig, float]) -> list[tuple[list[Problem], str]]:
    paths, cfg, long_factor = args
    return [inspect_clip(p, cfg, long_factor) for p in paths]


def _set_problems(root: Path, cfg: MFCCConfig) -> tuple[list[str], list[Problem]]:
    """Clip paths of a set folder and its set-level problems."""
    man = root / "manifest.csv"
    try:
        clips = read_manifest(man)
    except (ValueError, FileNotFoundError) as exc:
        return [], [Problem(str(man), "error", str(exc).replace(f"{man}: ", "", 1))]
    problems: list[Problem] = []
    dup = [p for p, n in Counter(c.path for c in clips).items() if n > 1]
    problems += [Problem(str(root / p), "error", "listed more than once") for p in dup]
    splits_of: dict[str, set[str]] = defaultdict(set)
    for c in clips:
        splits_of[c.speaker].add(c.split)
    for spk, s in sorted(splits_of.items()):
        if len(s) > 1:
            problems.append(
                Problem(
                    str(man),
                    "error",
                    f"speaker {spk!r} is in both train and unseen: unseen speakers must never be "
                    "heard in training (split by speaker)",
                )
            )
    intents = list(dict.fromkeys(c.intent for c in clips))
    have = {(c.intent, c.split) for c in clips}
    for i in intents:
        for s in SPLITS:
            if (i, s) not in have:
                problems.append(Problem(str(man), "warning", f"intent {i!r} has no clip in {s!r}"))
    cache = root / f"features-{mfcc_key(cfg)}.npz"
    if cache.is_file():
        try:
            cached = set(load_features(cache)[0])
            if not {c.path for c in clips} <= cached:
                problems.append(
                    Problem(
                        str(cache), "warning", "feature cache misses clips (rebuilt on next use)"
                    )
                )
        except Exception as exc:  # a damaged npz
            problems.append(Problem(str(cache), "warning", f"unreadable feature cache ({exc})"))
    listed = {(root / c.path).resolve() for c in clips}
    clip_dir = root / "clips"
    if clip_dir.is_dir():
        for f in sorted(clip_dir.rglob("*")):
            if f.suffix.lower() in AUDIO_SUFFIXES and f.resolve() not in listed:
                problems.append(
                    Problem(str(f), "warning", "not in manifest.csv (difvar never uses it)")
                )
    paths = [c.path if Path(c.path).is_absolute() else str(root / c.path) for c in clips]
    return paths, problems


def check_dir(
    root: PathLike,
    cfg: MFCCConfig = DEFAULT_MFCC,
    long_factor: float = LONG_CLIP_FACTOR,
    jobs: int = 1,
) -> CheckReport:
    """Check a set folder (with ``manifest.csv``) or any folder of sound files.

    Every file is decoded as difvar would (16 kHz mono). Returns a report; nothing is changed.
    """
    root = Path(root)
    report = CheckReport(root)
    if not root.is_dir():
        report.problems.append(Problem(str(root), "error", "no such folder"))
        return report
    if (root / "manifest.csv").is_file():
        paths, report.problems = _set_problems(root, cfg)
    else:
        paths = [str(f) for f in sorted(root.rglob("*")) if f.suffix.lower() in AUDIO_SUFFIXES]
        if not paths:
            report.problems.append(
                Problem(str(root), "error", f"no manifest.csv and no sound files {AUDIO_SUFFIXES}")
            )
    report.clips = len(paths)
    chunks = [
        (paths[i : i + CHECK_CHUNK], cfg, long_factor) for i in range(0, len(paths), CHECK_CHUNK)
    ]
    if jobs > 1 and len(chunks) > 1:
        with ProcessPoolExecutor(max_workers=jobs) as pool:
            results = [r for rs in pool.map(_inspect_chunk, chunks) for r in rs]
    else:
        results = [r for ch in chunks for r in _inspect_chunk(ch)]
    for path, (probs, conv) in zip(paths, results, strict=True):
        report.problems.extend(probs)
        if conv:
            report.conversions.append((path, conv))
    return report
