"""Offline speech recognition of the sound sets' clips: pocketsphinx (its wheel ships the
US-English acoustic model, dictionary and language model; nothing is downloaded).

Used by the ANR baseline (ASR + NLU, :mod:`difvar.methods.anr`) and by the word features of
the hybrid sound front end (:mod:`difvar.audio.words`). Transcripts are cached in a JSON file
keyed by clip, size and mtime, so a set is transcribed once.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from rich.progress import Progress

from difvar.audio.features import load_audio
from difvar.utils import read_json, write_json

ASR_NAME = "pocketsphinx-5-en-us"
ASR_SAMPLE_RATE = 16000
PCM_SCALE = 32767  # float [-1, 1] -> int16
CACHE_SAVE_EVERY = 200  # clips between writes of the cache during a long transcription


class PocketSphinxASR:
    """Offline speech-to-text with pocketsphinx's bundled US-English models."""

    def __init__(self, sample_rate: int = ASR_SAMPLE_RATE) -> None:
        try:
            from pocketsphinx import Decoder
        except ImportError as exc:  # pragma: no cover - a declared dependency
            raise ImportError("the ASR needs pocketsphinx: pip install pocketsphinx") from exc
        self.sample_rate = int(sample_rate)
        self._decoder = Decoder(samprate=self.sample_rate, loglevel="FATAL")

    def transcribe(self, waveform: np.ndarray) -> str:
        """``(n,)`` float32 audio in [-1, 1] at ``sample_rate`` Hz -> lower-case text."""
        pcm = (np.clip(waveform, -1.0, 1.0) * PCM_SCALE).astype(np.int16).tobytes()
        d = self._decoder
        d.start_utt()
        d.process_raw(pcm, full_utt=True)
        d.end_utt()
        hyp = d.hyp()
        return hyp.hypstr.strip().lower() if hyp is not None else ""


def cache_key(root: Path, path: str) -> str:
    """A transcript cache's key of clip ``path`` (relative to ``root``): path, size, mtime."""
    st = (root / path).stat()
    return f"{path}|{st.st_size}|{st.st_mtime_ns}"


def transcribe_clips(
    root: Path, paths: list[str], cache_file: Path, progress: bool = True
) -> dict[str, str]:
    """ASR transcripts of ``paths`` (relative to ``root``), from and into a JSON cache."""
    cache: dict[str, str] = {}
    if cache_file.is_file():
        data = read_json(cache_file)
        if data.get("asr") == ASR_NAME:
            cache = dict(data.get("clips", {}))
    keys = {p: cache_key(root, p) for p in paths}
    todo = [p for p in paths if keys[p] not in cache]
    if todo:
        asr = PocketSphinxASR()
        with Progress(disable=not progress, transient=True) as bar:
            task = bar.add_task(f"ASR ({ASR_NAME})", total=len(todo))
            for i, p in enumerate(todo):
                cache[keys[p]] = asr.transcribe(load_audio(root / p, ASR_SAMPLE_RATE))
                bar.advance(task)
                if (i + 1) % CACHE_SAVE_EVERY == 0:  # long jobs keep their progress
                    write_json(cache_file, {"asr": ASR_NAME, "clips": cache})
        write_json(cache_file, {"asr": ASR_NAME, "clips": cache})
    return {p: cache[keys[p]] for p in paths}
