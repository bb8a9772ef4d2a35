"""ASR + NLU + RL (ANR, Sec. 4.2 (4), App. F): a modular speech pipeline in front of RL.

1. ASR: pocketsphinx (:mod:`difvar.audio.asr`; offline, its wheel ships the US-English
   acoustic model, dictionary and language model) transcribes each command's waveform.
   DeepSpeech, the paper's ASR, is no longer maintained. Transcripts are cached in the sound
   set's ``asr-transcripts.json`` (keyed by clip, size and mtime; shared by every run on it).
2. NLU: a text intent classifier (TF-IDF of character n-grams + logistic regression) trained
   on the ASR transcripts of the *training* speakers (and, by default, their clean manifest
   transcripts), so it learns the ASR's typical errors ("two" heard as "to", "so").
3. RL: PPO on the simulator's hand-tuned reward; the policy sees the image, the robot state and
   the predicted intent as a one-hot vector, with the view-intent auxiliary loss.

The observation holds the goal's MFCC only, so ANR finds the waveform of the clip the robot
heard through the sound bank: every goal MFCC is a row of the bank, aligned with its file path
(``SoundBank.paths``). Goal sounds given as bare arrays (``goal_sounds``) have no waveform; ANR
then cannot transcribe them (fine-tuning uses ground-truth intents, App. F, so it does not
need to).

Only for spoken sound sets: a corpus without transcripts (notes, environmental sounds) raises
a ``ValueError`` — the paper's "-".
"""

from __future__ import annotations

import pickle
from pathlib import Path
from typing import Any

import numpy as np

from difvar.audio.asr import ASR_NAME, transcribe_clips
from difvar.audio.manifest import Clip, read_manifest
from difvar.audio.words import ASR_CACHE
from difvar.config import RLConfig, load_config, save_config
from difvar.config_methods import ANRConfig, TaskRLConfig
from difvar.envs import load_bank
from difvar.methods.base import MethodNotApplicable
from difvar.methods.task_reward import (
    ClipIntents,
    EnvFacts,
    IntentFn,
    TaskRewardMethod,
    probe_env,
)
from difvar.rl.vec import run_env_kwargs
from difvar.utils import PathLike, atomic_path, write_json

NLU_FILE = "nlu.pkl"
ANR_CONFIG_FILE = "anr.yaml"
ANR_REPORT = "anr.json"
N_EXAMPLES = 12  # transcripts shown in anr.json


def speech_clips(root: Path) -> dict[str, Clip]:
    """The clips of a spoken corpus by manifest path; ``ValueError`` if it is not speech."""
    clips = read_manifest(root / "manifest.csv")
    missing = [c.path for c in clips if not c.extra.get("text", "").strip()]
    if missing:
        raise MethodNotApplicable(
            f"{root}: ANR needs spoken commands with transcripts (a 'text' column); "
            f"{len(missing)} of {len(clips)} clips have none (e.g. {missing[0]}). "
            "ANR does not apply to non-speech sound sets (the paper's '-')."
        )
    return {c.path: c for c in clips}


class IntentClassifier:
    """NLU: text -> intent id, TF-IDF of character n-grams + multinomial logistic regression."""

    def __init__(self, cfg: ANRConfig) -> None:
        from sklearn.feature_extraction.text import TfidfVectorizer
        from sklearn.linear_model import LogisticRegression
        from sklearn.pipeline import make_pipeline

        self.pipeline = make_pipeline(
            TfidfVectorizer(analyzer="char_wb", ngram_range=(cfg.ngram_min, cfg.ngram_max)),
            LogisticRegression(C=cfg.nlu_c, max_iter=2000),
        )

    @staticmethod
    def _prep(texts: list[str]) -> list[str]:
        return [f" {t.strip().lower()} " for t in texts]

    def fit(self, texts: list[str], labels: np.ndarray) -> IntentClassifier:
        if len(set(labels.tolist())) < 2:
            raise ValueError("the NLU needs examples of at least two intents")
        self.pipeline.fit(self._prep(texts), labels)
        return self

    def predict(self, texts: list[str]) -> np.ndarray:
        """``K`` texts -> ``(K,)`` intent ids."""
        return np.asarray(self.pipeline.predict(self._prep(texts)), np.int64)

    def save(self, path: PathLike) -> None:
        with atomic_path(path, suffix=".pkl") as tmp:
            tmp.write_bytes(pickle.dumps(self))

    @staticmethod
    def load(path: PathLike) -> IntentClassifier:
        p = Path(path)
        if not p.is_file():
            raise FileNotFoundError(f"{p}: no NLU model (train the ANR run first)")
        return pickle.loads(p.read_bytes())  # noqa: S301 - our own file


class ANR(TaskRewardMethod):
    """ASR (pocketsphinx) + NLU (text classifier) + RL on the task reward ("ANR")."""

    name = "anr"
    artifacts = (NLU_FILE, ANR_CONFIG_FILE, ANR_REPORT)

    def __init__(self, task: TaskRLConfig | None = None, anr: ANRConfig | None = None) -> None:
        super().__init__(task)
        self.anr = anr or ANRConfig()

    # ----------------------------------------------------------------- pieces
    def _cache(self, root: Path) -> Path:
        """The transcript cache: the config's, else the sound set's own (shared with every
        run on that set and with the hybrid front end, :mod:`difvar.audio.words`)."""
        return Path(self.anr.asr_cache) if self.anr.asr_cache else root / ASR_CACHE

    @staticmethod
    def _bank_of(env_kwargs: dict[str, Any], domain: str | None = None) -> Any:
        return load_bank(
            env_kwargs["sounds"],
            domain or env_kwargs.get("domain", "original"),
            env_kwargs.get("sounds_dir"),
            env_kwargs.get("sound_intents"),
            env_kwargs.get("voices") if domain is None else None,
        )

    def fit_nlu(
        self, rl: RLConfig, run: Path, n_intents: int, progress: bool = True
    ) -> dict[str, Any]:
        """Transcribe the corpus, train the NLU on training speakers, test it on unseen ones.

        Writes ``nlu.pkl`` and ``anr.json`` (accuracies, confusion matrix, examples) into
        ``run``; returns the entries for ``run.json``.
        """
        kwargs = run_env_kwargs(rl, "original")
        train_bank = self._bank_of(kwargs, "original")
        unseen_bank = self._bank_of(kwargs, "unseen")
        root = Path(train_bank.root)
        clips = speech_clips(root)
        intents = list(train_bank.intents[:n_intents])

        def split(bank: Any) -> tuple[list[str], np.ndarray]:
            keep = [i for i, y in enumerate(bank.labels) if y < n_intents]
            return [bank.paths[i] for i in keep], bank.labels[keep]

        train_paths, y_train = split(train_bank)
        unseen_paths, y_unseen = split(unseen_bank)
        hyp = transcribe_clips(root, train_paths + unseen_paths, self._cache(root), progress)
        texts = [hyp[p] for p in train_paths]
        labels = y_train
        if self.anr.nlu_clean_text:
            texts = texts + [clips[p].extra["text"] for p in train_paths]
            labels = np.concatenate([y_train, y_train])
        nlu = IntentClassifier(self.anr).fit(texts, labels)
        nlu.save(run / NLU_FILE)
        pred_train = nlu.predict([hyp[p] for p in train_paths])
        pred_unseen = nlu.predict([hyp[p] for p in unseen_paths])
        confusion = np.zeros((n_intents, n_intents), np.int64)
        np.add.at(confusion, (y_unseen, pred_unseen), 1)
        report = {
            "asr": ASR_NAME,
            "intents": intents,
            "nlu_examples": len(texts),
            "train_clips": len(train_paths),
            "unseen_clips": len(unseen_paths),
            "asr_nlu_accuracy_train": float((pred_train == y_train).mean()),
            "asr_nlu_accuracy_unseen": float((pred_unseen == y_unseen).mean()),
            "asr_exact_unseen": float(
                np.mean([hyp[p] == clips[p].extra["text"].lower() for p in unseen_paths])
            ),
            "per_intent_accuracy_unseen": {
                intents[i]: float((pred_unseen[y_unseen == i] == i).mean())
                for i in range(n_intents)
            },
            "confusion_unseen": confusion.tolist(),
            "examples_unseen": [
                {"clip": p, "text": clips[p].extra["text"], "asr": hyp[p], "nlu": intents[int(k)]}
                for p, k in list(zip(unseen_paths, pred_unseen, strict=True))[
                    :: max(1, len(unseen_paths) // N_EXAMPLES)
                ]
            ],
        }
        write_json(run / ANR_REPORT, report)
        return {
            "asr": ASR_NAME,
            "asr_nlu_accuracy_train": report["asr_nlu_accuracy_train"],
            "asr_nlu_accuracy_unseen": report["asr_nlu_accuracy_unseen"],
            "nlu_labels": len(texts),
        }

    # ----------------------------------------------------------------- hooks
    def prepare(self, cfg: RLConfig, run: Path, progress: bool) -> dict[str, Any]:
        save_config(self.anr, run / ANR_CONFIG_FILE)
        n_intents = probe_env(cfg.env, run_env_kwargs(cfg, "original")).n_intents
        return self.fit_nlu(cfg, run, n_intents, progress)

    def intent_is_label(self, mode: str) -> bool:
        return mode == "finetune" or (mode == "train" and not self.anr.train_on_predicted)

    def intent_fn(
        self, run: Path, rl: RLConfig, env_kwargs: dict[str, Any], facts: EnvFacts, mode: str
    ) -> IntentFn | None:
        if self.intent_is_label(mode):
            return facts.labeler  # App. F: fine-tuning as if ASR + NLU were perfect
        if (run / ANR_CONFIG_FILE).is_file():
            self.anr = load_config(ANRConfig, run / ANR_CONFIG_FILE)
        if env_kwargs.get("goal_sounds") is not None:
            raise ValueError(
                "ANR transcribes the goal's waveform; goal sounds given as MFCC arrays have none"
            )
        bank = self._bank_of(env_kwargs)
        root = Path(bank.root)
        hyp = transcribe_clips(root, list(bank.paths), self._cache(root), progress=False)
        pred = IntentClassifier.load(run / NLU_FILE).predict([hyp[p] for p in bank.paths])
        return ClipIntents(
            bank.features,
            pred,
            missing="ANR: a goal MFCC is not a clip of the sound bank, so there is no waveform "
            "to transcribe",
        )
