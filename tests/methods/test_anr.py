"""ANR: pocketsphinx on the corpus' waveforms, the text NLU, and the RL agent on its intents."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import numpy as np
import pytest
from rl_budgets import tiny_rl

from difvar.audio import SoundBank, load_audio
from difvar.audio.asr import PocketSphinxASR, transcribe_clips
from difvar.config import EvalConfig, FinetuneConfig
from difvar.config_methods import ANRConfig
from difvar.methods.anr import ANR, IntentClassifier, speech_clips
from difvar.representation.user_pairs import UserPairs

TINY = tiny_rl()


def test_asr_hears_a_clear_voice(wordset: Path) -> None:
    bank = SoundBank(wordset, "train")
    asr = PocketSphinxASR()
    heard = [
        asr.transcribe(load_audio(wordset / p))
        for p, spk in zip(bank.paths, bank.speakers, strict=True)
        if spk.startswith("flite")
    ][:8]
    assert any(w in " ".join(heard) for w in ("zero", "one", "two", "three"))


def test_nlu_learns_asr_errors() -> None:
    texts = ["zero", "the limb", "one", "wow", "two", "to", "three", "for me"]
    nlu = IntentClassifier(ANRConfig()).fit(texts, np.array([0, 0, 1, 1, 2, 2, 3, 3]))
    assert nlu.predict(["to", "zero", "free"]).tolist()[:2] == [2, 0]


def test_non_speech_sets_are_refused(wordset: Path, tmp_path: Path) -> None:
    lines = (wordset / "manifest.csv").read_text().splitlines()
    header = lines[0].split(",")
    col = header.index("text")
    rows = [",".join(v if i != col else "" for i, v in enumerate(r.split(","))) for r in lines[1:]]
    (tmp_path / "manifest.csv").write_text("\n".join([lines[0], *rows]) + "\n")
    with pytest.raises(ValueError, match="non-speech"):
        speech_clips(tmp_path)


def test_transcripts_are_cached(wordset: Path, tmp_path: Path) -> None:
    paths = SoundBank(wordset, "unseen").paths[:2]
    cache = tmp_path / "asr.json"
    first = transcribe_clips(wordset, paths, cache, progress=False)
    assert cache.is_file()
    assert transcribe_clips(wordset, paths, cache, progress=False) == first


def test_train_evaluate_finetune(wordset: Path, tmp_path: Path) -> None:
    method = ANR(anr=ANRConfig(asr_cache=str(tmp_path / "asr.json")))
    run = tmp_path / "run"
    info = method.train(TINY, run, progress=False)
    acc = info["asr_nlu_accuracy_unseen"]
    assert info["label_usage"]["nlu_labels"] > 0
    assert (run / "nlu.pkl").is_file() and (run / "anr.json").is_file()
    report = json.loads((run / "anr.json").read_text())
    confusion = np.array(report["confusion_unseen"])  # rows: true intent, columns: predicted
    assert confusion.sum() == report["unseen_clips"] > 0
    assert acc == pytest.approx(np.trace(confusion) / confusion.sum())
    res = method.evaluate(run, EvalConfig(domain="unseen", episodes_per_intent=1, seeds=1), False)
    assert res["method"] == "anr" and res["asr_nlu_accuracy_unseen"] == acc
    rng = np.random.default_rng(0)
    pairs = UserPairs(
        rng.integers(0, 255, (30, 3, 64, 64), dtype=np.uint8),
        rng.normal(size=(30, 100, 40)).astype(np.float32),
        [f"p{i}" for i in range(30)],
    )
    ft = method.finetune(run, pairs, tmp_path / "ft", FinetuneConfig(n_envs=2), progress=False)
    assert 0 < ft["label_usage"]["total"] <= 30
    shutil.rmtree(tmp_path / "ft" / "checkpoints")
    assert ANR().evaluate(tmp_path / "ft", EvalConfig(episodes_per_intent=1, seeds=1), False)
