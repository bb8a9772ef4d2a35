"""Pairs given by a person: a folder of ``NAME.png``/``NAME.jpg`` next to ``NAME.wav``, or a CSV.

What a non-expert can make and inspect: a photo of what the robot sees and a recording of
what they say about it. No intent labels. A recording that is silence (peak below
``difvar.audio.features.SILENCE_PEAK``) means "nothing of interest here" (the empty intent,
S = 0).

* Folder: every image needs a sound of the same stem and vice versa.
* CSV manifest: columns ``image,sound`` (paths relative to the CSV's folder or absolute),
  optionally ``negative``.
* ``NAME.neg.wav`` (optional): a sound of a different intent, for VAR's triplet fine-tuning.

Images of other sizes are resized (bilinear) to ``image_size``; sounds of any rate, mono or
stereo, are converted. Unmatched and unreadable files are all listed, by name, in one
:class:`UserPairsError` — or, with ``skip_bad=True``, kept in ``UserPairs.problems`` and
left out, so a caller can report them. Both files of a pair are checked (a pair with a bad
image and a bad sound names both).

A recording is cut to the command by voice activity (``difvar.audio.vad``: WebRTC VAD,
levelled, fitted to the 1 s MFCC window), so a command in the middle of a longer recording is
heard; one longer than ``MAX_RECORDING_SECONDS`` is refused (not one command) and one longer
than ``WARN_RECORDING_SECONDS`` is kept with a warning (``UserPairs.warnings``). A symlink that
points outside the pair folder is refused: the folder must hold what it names.
"""

from __future__ import annotations

import csv
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from difvar.audio.asr import CommandsLM
from difvar.audio.features import DEFAULT_MFCC, AudioError, SilentAudio, is_silence, load_audio
from difvar.audio.words import recording_sound
from difvar.config import MFCCConfig
from difvar.utils import PathLike

IMAGE_SUFFIXES = (".png", ".jpg", ".jpeg")
SOUND_SUFFIXES = (".wav", ".flac", ".ogg")
NEGATIVE_TAG = ".neg"  # NAME.neg.wav: a sound of another intent (VAR's triplets)
WARN_RECORDING_SECONDS = 5.0  # longer: kept, with a warning that voice activity found the command
MAX_RECORDING_SECONDS = 120.0  # longer: refused, not one command


class UserPairsError(ValueError):
    """Some user files could not be used; ``problems`` lists ``(file, reason)``."""

    def __init__(self, root: PathLike, problems: list[tuple[str, str]]) -> None:
        lines = "\n".join(f"  {f}: {r}" for f, r in problems)
        super().__init__(f"{root}: {len(problems)} problem(s) with the user pairs:\n{lines}")
        self.problems = problems


@dataclass
class UserPairs:
    """User pairs in memory.

    Attributes:
        images: ``(K, 3, n, n)`` uint8.
        sounds: ``(K, l, m)`` float32 MFCC (zeros for a silent recording).
        names: ``K`` pair names (file stems).
        problems: ``(file, reason)`` of files left out (only with ``skip_bad=True``).
        warnings: ``(file, reason)`` of files kept that the user should look at (long ones).
        negative_sounds: ``(K, l, m)`` MFCC of a sound of a *different* intent per image, when
            the user gave one (``NAME.neg.wav``; only VAR's triplet fine-tuning needs them).
    """

    images: np.ndarray
    sounds: np.ndarray
    names: list[str]
    problems: list[tuple[str, str]] = field(default_factory=list)
    negative_sounds: np.ndarray | None = None
    warnings: list[tuple[str, str]] = field(default_factory=list)

    def __len__(self) -> int:
        return len(self.names)

    @property
    def empty(self) -> np.ndarray:
        """``(K,)`` bool: the pairs whose sound is silence (S = 0)."""
        return is_silence(self.sounds)


def load_image(path: PathLike, size: int) -> np.ndarray:
    """An RGB image file as ``(3, size, size)`` uint8 (resized if needed)."""
    from PIL import Image

    with Image.open(path) as im:
        im = im.convert("RGB")
        if im.size != (size, size):
            im = im.resize((size, size), Image.BILINEAR)
        return np.asarray(im, dtype=np.uint8).transpose(2, 0, 1).copy()


def sound_features(
    path: PathLike,
    cfg: MFCCConfig = DEFAULT_MFCC,
    word_bins: int = 0,
    lm: CommandsLM | None = None,
) -> np.ndarray:
    """MFCC of a user recording (and with ``word_bins`` what the ASR hears with language
    model ``lm``, :func:`difvar.audio.words.recording_sound`); silence gives the "no sound"
    zeros (the empty intent)."""
    return _sound_and_warning(path, cfg, word_bins, lm)[0]


def _sound_and_warning(
    path: PathLike, cfg: MFCCConfig, word_bins: int = 0, lm: CommandsLM | None = None
) -> tuple[np.ndarray, str | None]:
    """Sound ``(l, m + word_bins)`` of a recording and a warning; ``AudioError`` for a refused
    one."""
    try:
        y = load_audio(path, cfg.sample_rate)
    except SilentAudio:
        return np.zeros((cfg.n_frames, cfg.n_mfcc + word_bins), np.float32), None
    seconds = len(y) / cfg.sample_rate
    if seconds > MAX_RECORDING_SECONDS:
        raise AudioError(
            path,
            f"{seconds:.1f} s long, more than {MAX_RECORDING_SECONDS:.0f} s for one command; "
            "trim the recording to the spoken command",
        )
    warning = None
    if seconds > WARN_RECORDING_SECONDS:
        warning = f"{seconds:.1f} s long; the command was taken where the voice is"
    return recording_sound(y, cfg, word_bins, lm), warning


def _outside(p: Path, root: Path) -> bool:
    """Whether ``p`` is a symlink whose target lies outside the folder ``root``."""
    if not p.is_symlink():
        return False
    return root.resolve() not in p.resolve().parents


def _folder_entries(root: Path) -> tuple[list[tuple[str, Path, Path]], list[tuple[str, str]]]:
    images: dict[str, Path] = {}
    sounds: dict[str, Path] = {}
    negatives: dict[str, Path] = {}
    problems: list[tuple[str, str]] = []
    for p in sorted(root.iterdir()):
        if p.name.startswith(".") or p.is_dir():
            continue
        if _outside(p, root):
            problems.append((p.name, f"a symlink to {p.resolve()}, outside the pair folder"))
            continue
        suffix = p.suffix.lower()
        if suffix in SOUND_SUFFIXES and p.stem.endswith(NEGATIVE_TAG):
            negatives[p.stem[: -len(NEGATIVE_TAG)]] = p
        elif suffix in IMAGE_SUFFIXES or suffix in SOUND_SUFFIXES:
            what, found = ("image", images) if suffix in IMAGE_SUFFIXES else ("sound", sounds)
            if p.stem in found:
                problems.append(
                    (p.name, f"second {what} for pair {p.stem!r} (also {found[p.stem].name})")
                )
            else:
                found[p.stem] = p
        else:
            problems.append((p.name, "neither an image (.png/.jpg) nor a sound (.wav/.flac/.ogg)"))
    for stem in sorted(set(images) - set(sounds)):
        problems.append((images[stem].name, f"no sound {stem}.wav next to it"))
    for stem in sorted(set(sounds) - set(images)):
        problems.append((sounds[stem].name, f"no image {stem}.png or {stem}.jpg next to it"))
    for stem in sorted(set(negatives) - set(images)):
        problems.append((negatives[stem].name, f"negative sound without an image {stem}.png"))
    both = sorted(set(images) & set(sounds))
    return [(s, images[s], sounds[s], negatives.get(s)) for s in both], problems


def _csv_entries(path: Path) -> tuple[list[tuple[str, Path, Path]], list[tuple[str, str]]]:
    entries, problems = [], []
    with path.open(newline="", encoding="utf-8") as f:
        reader = csv.DictReader(f)
        if not reader.fieldnames or not {"image", "sound"} <= set(reader.fieldnames):
            raise UserPairsError(
                path, [(path.name, f"needs columns image,sound (has {reader.fieldnames})")]
            )
        for i, row in enumerate(reader, start=2):
            img, snd = (Path(row[k]) for k in ("image", "sound"))
            img = img if img.is_absolute() else path.parent / img
            snd = snd if snd.is_absolute() else path.parent / snd
            missing = [str(p) for p in (img, snd) if not p.is_file()]
            if missing:
                problems.append((f"{path.name}:{i}", f"file(s) not found: {', '.join(missing)}"))
            else:
                neg = Path(row["negative"]) if row.get("negative") else None
                if neg is not None and not neg.is_absolute():
                    neg = path.parent / neg
                entries.append((f"{i - 1:05d}-{img.stem}", img, snd, neg))
    return entries, problems


def load_user_pairs(
    path: PathLike,
    image_size: int = 64,
    cfg: MFCCConfig = DEFAULT_MFCC,
    *,
    skip_bad: bool = False,
    word_bins: int = 0,
    lm: CommandsLM | None = None,
) -> UserPairs:
    """Read user pairs from a folder or a CSV manifest (see the module docstring);
    ``word_bins`` and ``lm``: the run's hybrid sound front end (:attr:`RLConfig.word_bins`,
    :func:`difvar.audio.words.run_hearing_lm`)."""
    root = Path(path)
    if root.is_dir():
        entries, problems = _folder_entries(root)
    elif root.is_file() and root.suffix.lower() == ".csv":
        entries, problems = _csv_entries(root)
    else:
        raise FileNotFoundError(f"{root}: not a folder of pairs nor a CSV manifest (image,sound)")
    images, sounds, names, negs = [], [], [], []
    warnings: list[tuple[str, str]] = []
    for name, img, snd, neg in entries:
        bad = len(problems)
        try:
            im = load_image(img, image_size)
        except Exception as exc:  # PIL raises several types for broken files
            problems.append((img.name, f"unreadable image ({exc})"))
        try:
            s, warn = _sound_and_warning(snd, cfg, word_bins, lm)
            if warn:
                warnings.append((snd.name, warn))
        except AudioError as exc:
            problems.append((snd.name, exc.reason))
        n = None
        if neg is not None:
            try:
                n = _sound_and_warning(neg, cfg, word_bins, lm)[0]
            except AudioError as exc:
                problems.append((neg.name, exc.reason))
        if len(problems) > bad:
            continue
        images.append(im)
        sounds.append(s)
        names.append(name)
        negs.append(n)
    if problems and not skip_bad:
        raise UserPairsError(root, problems)
    if not names:
        raise UserPairsError(root, problems or [(root.name, "no image-sound pairs found")])
    negatives = np.stack(negs).astype(np.float32) if all(n is not None for n in negs) else None
    return UserPairs(
        np.stack(images),
        np.stack(sounds).astype(np.float32),
        names,
        problems,
        negatives,
        warnings,
    )
