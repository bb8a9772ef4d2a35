"""Offline speech recognition of the sound sets' clips: pocketsphinx (its wheel ships the
US-English acoustic model, dictionary and language model; nothing is downloaded).

Used by the ANR baseline (ASR + NLU, :mod:`difvar.methods.anr`) and by the word features of
the hybrid sound front end (:mod:`difvar.audio.words`). Transcripts are cached in a JSON file
keyed by clip, size and mtime, so a set is transcribed once.

Two language models: pocketsphinx's general English one (the default), and a *commands* one
(:class:`CommandsLM`), a bigram model of the texts the robot was taught (a sound set's
training texts). A robot listens for its commands, not for any English sentence: with the
general model pocketsphinx gets 3.6 % of the sets' clips exactly right, with the commands one
most of festival's and flite's. A text never taught can still be heard as a new order of the
taught words (the bigrams back off to the words), but not with new words.
"""

from __future__ import annotations

import hashlib
import math
import re
import tempfile
from collections import Counter
from dataclasses import dataclass
from itertools import islice
from pathlib import Path

import numpy as np
from rich.progress import Progress

from difvar.audio.features import load_audio
from difvar.utils import read_json, write_json

# "per-clip": each clip is decoded as by a fresh recogniser (its noise and cepstral-mean
# estimates reset), so a transcript never depends on the clips decoded before it; caches of the
# earlier decoding, which carried them over, are not reused.
ASR_NAME = "pocketsphinx-5-en-us-per-clip"
ASR_SAMPLE_RATE = 16000
PCM_SCALE = 32767  # float [-1, 1] -> int16
CACHE_SAVE_EVERY = 200  # clips between writes of the cache during a long transcription
BIGRAM_DISCOUNT = 0.5  # absolute discounting of the commands model's bigram counts
NBEST_FALLBACK = 20  # hypotheses searched for a non-empty one under the commands model
MIN_SPLIT = 2  # shortest part of an unknown compound word ("left" + "most")
BOS, EOS = "<s>", "</s>"
_WORD = re.compile(r"[a-z']+")


def text_words(text: str) -> list[str]:
    """The lower-case words of ``text`` as the recogniser spells them."""
    return _WORD.findall(text.lower())


@dataclass(frozen=True)
class CommandsLM:
    """A bigram language model of the taught texts, for pocketsphinx.

    Attributes:
        texts: the taught texts (a sound set's training texts), sorted, each once.
    """

    texts: tuple[str, ...]

    @classmethod
    def of(cls, texts: list[str] | set[str] | tuple[str, ...]) -> CommandsLM:
        """The model of ``texts`` (order and repeats do not matter; empty texts are dropped)."""
        clean = {" ".join(text_words(t)) for t in texts}
        if not clean - {""}:
            raise ValueError("a commands language model needs at least one text with words")
        return cls(tuple(sorted(clean - {""})))

    @property
    def digest(self) -> str:
        """A short name of the model (its texts' hash): the transcript cache's key."""
        return hashlib.sha1("\n".join(self.texts).encode()).hexdigest()[:10]

    @property
    def name(self) -> str:
        return f"{ASR_NAME}+commands-{self.digest}"

    def arpa(self) -> str:
        """The model as ARPA text: unigrams of the words (and ``</s>``) with back-off weights,
        bigrams of the texts with absolute discounting (``BIGRAM_DISCOUNT``)."""
        uni: Counter[str] = Counter()
        bi: Counter[tuple[str, str]] = Counter()
        for t in self.texts:
            ws = [BOS, *t.split(), EOS]
            uni.update(ws)
            bi.update(zip(ws, ws[1:], strict=False))
        total = sum(c for w, c in uni.items() if w != BOS)
        p_uni = {w: (0.0 if w == BOS else c / total) for w, c in uni.items()}
        followers = Counter(a for a, _ in bi)
        seen_mass: Counter[str] = Counter()  # unigram mass of the words seen after each history
        for a, b in bi:
            seen_mass[a] += p_uni[b]
        lines = ["\\data\\", f"ngram 1={len(uni)}", f"ngram 2={len(bi)}", "", "\\1-grams:"]
        for w, c in sorted(uni.items()):
            logp = -99.0 if w == BOS else math.log10(p_uni[w])
            left = BIGRAM_DISCOUNT * followers[w] / c  # the discounted mass, to the unigrams
            rest = 1.0 - seen_mass[w]
            backoff = math.log10(left / rest) if followers[w] and rest > 0 else 0.0
            lines.append(f"{logp:.4f} {w} {backoff:.4f}")
        lines += ["", "\\2-grams:"]
        for (a, b), c in sorted(bi.items()):
            lines.append(f"{math.log10((c - BIGRAM_DISCOUNT) / uni[a]):.4f} {a} {b}")
        return "\n".join([*lines, "", "\\end\\", ""])

    def words(self) -> list[str]:
        return sorted({w for t in self.texts for w in t.split()})


@dataclass(frozen=True)
class Heard:
    """What the recogniser made of one clip.

    Attributes:
        text: its answer (:meth:`PocketSphinxASR.transcribe`): under a commands model, the best
            hypothesis with words when the best one is silence.
        best: the best hypothesis's words ("" when it heard silence).
        posterior: that hypothesis's posterior probability, in [0, 1] (pocketsphinx's).
    """

    text: str
    best: str
    posterior: float

    @property
    def from_fallback(self) -> bool:
        """Whether the words come only from a lower hypothesis (the best one was silence)."""
        return bool(self.text) and not self.best


def pronunciation(decoder: object, word: str) -> str | None:
    """The dictionary's phones of ``word``, or those of two dictionary words it is made of
    ("leftmost" = "left" + "most"); None when neither is found."""
    phones = decoder.lookup_word(word)  # type: ignore[attr-defined]
    if phones:
        return str(phones)
    for i in range(len(word) - MIN_SPLIT, MIN_SPLIT - 1, -1):
        a = decoder.lookup_word(word[:i])  # type: ignore[attr-defined]
        b = decoder.lookup_word(word[i:])  # type: ignore[attr-defined]
        if a and b:
            return f"{a} {b}"
    return None


class PocketSphinxASR:
    """Offline speech-to-text with pocketsphinx's bundled US-English models; with ``lm`` it
    listens only for the taught commands' words (:class:`CommandsLM`), and a clip heard as
    silence gets its best non-empty hypothesis (the sound holds a command: the robot hears
    only clips that its world or its user gave it)."""

    def __init__(self, sample_rate: int = ASR_SAMPLE_RATE, lm: CommandsLM | None = None) -> None:
        try:
            from pocketsphinx import Decoder
        except ImportError as exc:  # pragma: no cover - a declared dependency
            raise ImportError("the ASR needs pocketsphinx: pip install pocketsphinx") from exc
        self.sample_rate = int(sample_rate)
        self.lm = lm
        if lm is None:
            self._decoder = Decoder(samprate=self.sample_rate, loglevel="FATAL")
            return
        general = Decoder(samprate=self.sample_rate, loglevel="FATAL")
        prons = {w: pronunciation(general, w) for w in lm.words()}
        unknown = sorted(w for w, p in prons.items() if p is None)
        if unknown:
            raise ValueError(
                f"the commands language model has words the recogniser cannot say: "
                f"{', '.join(unknown)}"
            )
        with tempfile.TemporaryDirectory() as tmp:
            arpa, dic = Path(tmp) / "commands.arpa", Path(tmp) / "commands.dict"
            arpa.write_text(lm.arpa())
            dic.write_text("".join(f"{w} {p}\n" for w, p in prons.items()))
            self._decoder = Decoder(
                samprate=self.sample_rate, loglevel="FATAL", lm=str(arpa), dict=str(dic)
            )

    @property
    def name(self) -> str:
        return self.lm.name if self.lm is not None else ASR_NAME

    def transcribe(self, waveform: np.ndarray) -> str:
        """``(n,)`` float32 audio in [-1, 1] at ``sample_rate`` Hz -> lower-case text, the same
        whatever this recogniser heard before (a long-lived one, as the web app's, and a batch
        over a set hear a clip alike)."""
        return self.hear(waveform).text

    def hear(self, waveform: np.ndarray) -> Heard:
        """:meth:`transcribe`'s answer with the best hypothesis and its posterior (a
        :class:`Heard`); the same audio as :meth:`transcribe` takes."""
        pcm = (np.clip(waveform, -1.0, 1.0) * PCM_SCALE).astype(np.int16).tobytes()
        d = self._decoder
        d.reinit_feat()  # forget the last clips' noise and cepstral-mean estimates
        d.start_utt()
        d.process_raw(pcm, full_utt=True)
        d.end_utt()
        hyp = d.hyp()
        text = hyp.hypstr.strip().lower() if hyp is not None else ""
        posterior = float(hyp.prob) if hyp is not None else 0.0
        if self.lm is None:
            return Heard(text, text, posterior)
        best = words = text_words(text)
        if not words:  # heard as silence: the best hypothesis with words
            for h in islice(d.nbest(), NBEST_FALLBACK):
                words = text_words(h.hypstr) if h is not None else []
                if words:
                    break
        return Heard(" ".join(words), " ".join(best), posterior)


def cache_key(root: Path, path: str) -> str:
    """A transcript cache's key of clip ``path`` (relative to ``root``): path, size, mtime."""
    st = (root / path).stat()
    return f"{path}|{st.st_size}|{st.st_mtime_ns}"


def transcribe_clips(
    root: Path,
    paths: list[str],
    cache_file: Path,
    progress: bool = True,
    lm: CommandsLM | None = None,
) -> dict[str, str]:
    """ASR transcripts of ``paths`` (relative to ``root``), from and into a JSON cache (one
    cache per language model: its ``asr`` field names the recogniser and the model)."""
    name = lm.name if lm is not None else ASR_NAME
    cache: dict[str, str] = {}
    if cache_file.is_file():
        data = read_json(cache_file)
        if data.get("asr") == name:
            cache = dict(data.get("clips", {}))
    keys = {p: cache_key(root, p) for p in paths}
    todo = [p for p in paths if keys[p] not in cache]
    if todo:
        asr = PocketSphinxASR(lm=lm)
        with Progress(disable=not progress, transient=True) as bar:
            task = bar.add_task(f"ASR ({name})", total=len(todo))
            for i, p in enumerate(todo):
                cache[keys[p]] = asr.transcribe(load_audio(root / p, ASR_SAMPLE_RATE))
                bar.advance(task)
                if (i + 1) % CACHE_SAVE_EVERY == 0:  # long jobs keep their progress
                    write_json(cache_file, {"asr": name, "clips": cache})
        write_json(cache_file, {"asr": name, "clips": cache})
    return {p: cache[keys[p]] for p in paths}
