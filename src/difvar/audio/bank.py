"""SoundBank: the MFCC of one split of a corpus, indexed by intent, for envs to sample from."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from difvar.audio.corpora import build_features
from difvar.audio.features import DEFAULT_MFCC, is_silence, load_features, mfcc_key
from difvar.audio.manifest import read_manifest
from difvar.audio.words import hearing_lm, with_set_words
from difvar.config import MFCCConfig
from difvar.utils import PathLike


class SoundBank:
    """MFCC clips of one corpus split, grouped by intent.

    Args:
        root: corpus folder (with ``manifest.csv``).
        split: ``train`` or ``unseen``.
        intents: the intent names in environment order (index = intent id). Default: the
            corpus's intents in first-seen manifest order.
        word_bins: the hybrid front end: each clip's MFCC followed by the ASR's word vector of
            that many bins in every frame (:mod:`difvar.audio.words`; the set is transcribed
            once); 0 = MFCC only.
        word_lm: the recogniser's language model for those words: ``general`` English, or
            ``commands``, the set's training texts (:func:`difvar.audio.words.hearing_lm`).

    Attributes:
        features: ``(N, l, m)`` float32 (``m`` = MFCC coefficients + ``word_bins``).
        labels: ``(N,)`` int64 intent ids.
        speakers: ``(N,)`` speaker ids.
    """

    def __init__(
        self,
        root: PathLike,
        split: str = "train",
        intents: list[str] | None = None,
        cfg: MFCCConfig = DEFAULT_MFCC,
        word_bins: int = 0,
        word_lm: str = "general",
    ) -> None:
        self.root = Path(root)
        clips = read_manifest(self.root / "manifest.csv")
        cache = self.root / f"features-{mfcc_key(cfg)}.npz"
        if not cache.is_file():
            build_features(self.root, clips, cfg)
        paths, feats = load_features(cache)
        index = {p: i for i, p in enumerate(paths)}
        missing = [c.path for c in clips if c.path not in index]
        if missing:
            build_features(self.root, clips, cfg)
            paths, feats = load_features(cache)
            index = {p: i for i, p in enumerate(paths)}
        if intents is None:
            intents = list(dict.fromkeys(c.intent for c in clips))
        unknown = sorted({c.intent for c in clips if c.split == split} - set(intents))
        sel = [c for c in clips if c.split == split and c.intent in intents]
        if not sel:
            raise ValueError(f"{self.root}: no clips in split {split!r} for intents {intents}")
        self.split = split
        self.intents = list(intents)
        self.ignored_intents = unknown
        self.features = with_set_words(
            self.root,
            [c.path for c in sel],
            np.stack([feats[index[c.path]] for c in sel]).astype(np.float32),
            word_bins,
            lm=hearing_lm(self.root, word_bins, word_lm),
        )
        self.labels = np.array([self.intents.index(c.intent) for c in sel], dtype=np.int64)
        self.speakers = np.array([c.speaker for c in sel])
        self.paths = [c.path for c in sel]
        self._by_intent = [np.flatnonzero(self.labels == i) for i in range(len(self.intents))]
        empty = [self.intents[i] for i, ix in enumerate(self._by_intent) if len(ix) == 0]
        if empty:
            raise ValueError(f"{self.root}: split {split!r} has no clips for intent(s) {empty}")

    @classmethod
    def from_arrays(
        cls, features: np.ndarray, labels: np.ndarray, intents: list[str], split: str = "user"
    ) -> SoundBank:
        """A bank from MFCC ``(N, l, m)`` and intent ids ``(N,)`` (e.g. a user's recordings)."""
        if len(features) != len(labels) or features.ndim != 3:
            raise ValueError(
                f"need (N, l, m) features and (N,) labels, got {features.shape} and {labels.shape}"
            )
        bank = cls.__new__(cls)
        bank.root = None  # type: ignore[assignment]
        bank.split = split
        bank.intents = list(intents)
        bank.ignored_intents = []
        keep = (labels >= 0) & (labels < len(intents)) & ~is_silence(features)
        bank.features = np.ascontiguousarray(features[keep], dtype=np.float32)
        bank.labels = labels[keep].astype(np.int64)
        bank.speakers = np.array([split] * int(keep.sum()))
        bank.paths = []
        bank._by_intent = [np.flatnonzero(bank.labels == i) for i in range(len(intents))]
        missing = [intents[i] for i, ix in enumerate(bank._by_intent) if len(ix) == 0]
        if missing:
            raise ValueError(
                f"no sounds for intent(s) {missing}: every intent needs at least one goal sound"
            )
        return bank

    @property
    def n_intents(self) -> int:
        return len(self.intents)

    @property
    def shape(self) -> tuple[int, int]:
        """``(l, m)`` of one MFCC."""
        return self.features.shape[1], self.features.shape[2]

    def sample_index(self, intent: int, rng: np.random.Generator) -> int:
        """Index (into ``features`` / ``paths``) of a random clip of ``intent``."""
        ix = self._by_intent[intent]
        return int(ix[int(rng.integers(len(ix)))])

    def sample(self, intent: int, rng: np.random.Generator) -> np.ndarray:
        """A random clip's MFCC for ``intent``: ``(l, m)`` float32 (a view; do not modify)."""
        ix = self._by_intent[intent]
        return self.features[ix[int(rng.integers(len(ix)))]]

    def silence(self) -> np.ndarray:
        """The "no sound" input: ``(l, m)`` zeros."""
        return np.zeros(self.shape, dtype=np.float32)

    def __len__(self) -> int:
        return len(self.labels)
