"""Word features of the hybrid sound front end: what the recogniser heard, as a fixed vector.

A command's waveform is transcribed by pocketsphinx (:mod:`difvar.audio.asr`); the transcript
becomes a hashed bag of its words and of their character trigrams (``word_bins`` numbers,
L2-normalised), so a misheard word ("life on" for "light on") still shares most of its trigrams
with the right one, and a wording never taught still shares its words. Hashing needs no
vocabulary, so a new phrasing's words have bins too.

The vector rides with the MFCC as ``word_bins`` more columns of every frame
(:func:`with_words`: ``(l, m)`` -> ``(l, m + word_bins)``, the same vector in each frame), so
pairs, sound banks, the reward and fine-tuning keep one sound array per clip; the sound encoder
splits the columns again (:class:`difvar.representation.model.SoundEncoder`). Silence (all
zeros) stays all zeros.
"""

from __future__ import annotations

import functools
import hashlib
from pathlib import Path
from typing import get_args

import numpy as np

from difvar.audio.asr import CommandsLM, PocketSphinxASR, text_words, transcribe_clips
from difvar.audio.features import DEFAULT_MFCC, is_silence, mfcc
from difvar.audio.manifest import read_manifest
from difvar.audio.vad import prepare_recording
from difvar.config import MFCCConfig, WordLM
from difvar.utils import PathLike

ASR_CACHE = "asr-transcripts.json"  # in a sound set's folder (the general language model)
WORD_LMS: tuple[str, ...] = get_args(WordLM)  # English, or the taught texts
TRIGRAM = 3


def _bin(token: str, n_bins: int) -> int:
    digest = hashlib.blake2b(token.encode(), digest_size=8).digest()
    return int.from_bytes(digest, "little") % n_bins


def text_tokens(text: str) -> list[str]:
    """The hashed units of a transcript: each word (``w:light``) and each character trigram of
    the word padded with spaces (``c: li``, ``c:lig``, ...), lower case."""
    out: list[str] = []
    for word in text_words(text):
        out.append(f"w:{word}")
        padded = f" {word} "
        out += [f"c:{padded[i : i + TRIGRAM]}" for i in range(len(padded) - TRIGRAM + 1)]
    return out


def word_vector(text: str, n_bins: int) -> np.ndarray:
    """``(n_bins,)`` float32: the transcript's hashed bag of :func:`text_tokens`, unit length
    (zeros for an empty transcript)."""
    v = np.zeros(n_bins, np.float32)
    for tok in text_tokens(text):
        v[_bin(tok, n_bins)] += 1.0
    norm = float(np.linalg.norm(v))
    return v / norm if norm > 0 else v


def with_words(mfcc: np.ndarray, words: np.ndarray) -> np.ndarray:
    """MFCC ``(..., l, m)`` and word vectors ``(..., V)`` -> ``(..., l, m + V)`` float32, the
    word vector repeated in every frame; a silent input (all-zero MFCC) keeps zero words."""
    mfcc = np.asarray(mfcc, np.float32)
    words = np.where(is_silence(mfcc)[..., None], 0.0, np.asarray(words, np.float32))
    frames = np.broadcast_to(words[..., None, :], (*mfcc.shape[:-1], words.shape[-1]))
    return np.concatenate([mfcc, frames], axis=-1).astype(np.float32)


def set_commands_lm(root: PathLike) -> CommandsLM:
    """The commands language model of the sound set at ``root``: the texts its training
    speakers say (never the unseen speakers' held-out wordings)."""
    clips = read_manifest(Path(root) / "manifest.csv")
    try:
        return CommandsLM.of([c.extra.get("text", "") for c in clips if c.split == "train"])
    except ValueError:
        raise ValueError(
            f"{root}: its training clips have no texts (a non-speech set), so there is no "
            "commands language model: use word_lm=general"
        ) from None


def check_word_lm(word_lm: str) -> None:
    """ValueError unless ``word_lm`` names a language model (:data:`WORD_LMS`)."""
    if word_lm not in WORD_LMS:
        raise ValueError(f"word_lm must be one of {', '.join(WORD_LMS)}, not {word_lm!r}")


def hearing_lm(root: PathLike, word_bins: int, word_lm: str) -> CommandsLM | None:
    """The language model that the hybrid front end (``word_bins`` > 0) hears the set at
    ``root`` with: its commands model for ``word_lm="commands"``; None for no words or for
    pocketsphinx's general English model."""
    check_word_lm(word_lm)
    return set_commands_lm(root) if word_bins and word_lm == "commands" else None


def run_hearing_lm(sounds: str, word_bins: int, word_lm: str) -> CommandsLM | None:
    """The recogniser's language model of a run whose worlds play the sound set ``sounds``
    (its :attr:`~difvar.config.RLConfig.word_bins` and ``word_lm``): what a person's
    recordings must be heard with. None = no words, or the general model."""
    from difvar.audio.corpora import corpus_dir

    return hearing_lm(corpus_dir(sounds), word_bins, word_lm)


def set_transcripts(
    root: PathLike,
    progress: bool = True,
    lm: CommandsLM | None = None,
    paths: list[str] | None = None,
) -> dict[str, str]:
    """The ASR transcript of every clip of the sound set at ``root`` (manifest path -> text),
    or of its clips ``paths`` only, transcribed once into ``root/asr-transcripts.json`` (with a
    commands model ``lm``, into ``root/asr-transcripts-<its digest>.json``)."""
    root = Path(root)
    if paths is None:
        paths = [c.path for c in read_manifest(root / "manifest.csv")]
    cache = ASR_CACHE if lm is None else f"asr-transcripts-{lm.digest}.json"
    return transcribe_clips(root, paths, root / cache, progress, lm)


def with_set_words(
    root: PathLike,
    paths: list[str],
    mfcc: np.ndarray,
    word_bins: int,
    progress: bool = True,
    lm: CommandsLM | None = None,
) -> np.ndarray:
    """The hybrid input of clips ``paths`` of the sound set at ``root``: their MFCC
    ``(N, l, m)`` with the words the recogniser heard in each (:func:`set_transcripts`, with
    language model ``lm``; None = the general one), ``(N, l, m + word_bins)``; unchanged when
    ``word_bins`` is 0."""
    if not word_bins:
        return mfcc
    heard = set_transcripts(root, progress, lm)
    return with_words(mfcc, np.stack([word_vector(heard[p], word_bins) for p in paths]))


@functools.lru_cache(maxsize=4)
def _asr(sample_rate: int, lm: CommandsLM | None = None) -> PocketSphinxASR:
    return PocketSphinxASR(sample_rate, lm)  # loading the models takes about a second: once


def recording_sound(
    y: np.ndarray,
    cfg: MFCCConfig = DEFAULT_MFCC,
    word_bins: int = 0,
    lm: CommandsLM | None = None,
) -> np.ndarray:
    """A person's recording as a robot's sound input: the command found by the voice-activity
    detector (:func:`difvar.audio.vad.prepare_recording`), its MFCC ``(l, m)`` float32, and with
    ``word_bins`` > 0 what the recogniser hears in it (language model ``lm``),
    ``(l, m + word_bins)``.

    Args:
        y: ``(n,)`` float32 waveform at ``cfg.sample_rate`` Hz, any length.
    """
    clip = prepare_recording(y, cfg)
    return add_heard_words(mfcc(clip, cfg), clip, word_bins, cfg.sample_rate, lm)


def add_heard_words(
    feats: np.ndarray,
    clip: np.ndarray,
    word_bins: int,
    sample_rate: int = 16000,
    lm: CommandsLM | None = None,
) -> np.ndarray:
    """MFCC ``(l, m)`` of ``clip`` (``(n,)`` float32 at ``sample_rate`` Hz) with what the
    recogniser (language model ``lm``) hears in the clip, ``(l, m + word_bins)``; unchanged
    when ``word_bins`` is 0."""
    if not word_bins:
        return feats
    return with_words(feats, word_vector(_asr(sample_rate, lm).transcribe(clip), word_bins))
