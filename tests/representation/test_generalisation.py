"""Leave-one-engine / family / phrasing-out proxies: the folds hold out what they say, and the
accuracies are what the trained sound branch gets."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from difvar.audio.features import DEFAULT_MFCC, mfcc_key, save_features
from difvar.audio.manifest import Clip, read_manifest, write_manifest
from difvar.config import RepModelConfig
from difvar.representation.generalisation import (
    ProxyConfig,
    SetClips,
    engine_folds,
    family_folds,
    phrasing_folds,
    phrasing_groups,
    sound_proxy,
)
from difvar.utils import read_json

FRAMES, COEFS = 20, 16  # small fake MFCC (the proxy works for any (l, m) its net is built for)
SMALL_NET = RepModelConfig(
    sound_channels=(8, 16),
    hidden_dim=32,
    proj_hidden=32,
    embed_dim=8,
    n_frames=FRAMES,
    n_mfcc=COEFS,
)
TINY = ProxyConfig(steps=30, batch=32, seed=0, model=SMALL_NET)


@pytest.fixture(scope="module")
def tiny_fsc(data_root: Path) -> Path:
    from difvar.audio import build_corpus

    return build_corpus(
        "fsc", data_root / "sounds-gen" / "fsc", n_espeak=3, takes=1, jobs=1, progress=False
    )


def test_engine_and_family_folds_hold_out_whole_engines(wordset: Path) -> None:
    sc = SetClips.load(wordset)
    folds = {f.name: f for f in engine_folds(sc)}
    assert set(folds) == {"espeak-ng", "flite", "festival"}
    for name, f in folds.items():
        assert name not in set(sc.engine[f.train]) and set(sc.engine[f.test]) == {name}
        assert set(sc.split[f.train]) == {"train"}  # unseen persons are never trained on
        assert len(f.test) == (sc.engine == name).sum()  # wordset: every text is trained
    fams = {f.name: f for f in family_folds(sc)}
    # kal is spoken by flite (kal, kal16) and festival (kal_diphone): held out from both
    assert {"kal", "slt", "recorded"} <= set(fams)
    assert set(sc.engine[fams["kal"].test]) == {"flite", "festival"}
    assert "kal" not in set(sc.family[fams["kal"].train])
    assert set(sc.engine[fams["recorded"].train]) == {"espeak-ng"}


def test_phrasing_folds_hold_out_wordings(tiny_fsc: Path) -> None:
    sc = SetClips.load(tiny_fsc)
    groups = phrasing_groups(sc, 3)
    folds = phrasing_folds(sc, 3)
    assert folds
    tested = []
    for k, f in enumerate(folds):
        train_texts, test_texts = set(sc.text[f.train]), set(sc.text[f.test])
        assert not train_texts & test_texts
        assert {groups[t] for t in test_texts} == {int(f.name.split()[-1])}
        assert set(sc.split[f.test]) == {"unseen"} and set(sc.split[f.train]) == {"train"}
        assert set(sc.labels[f.train]) == set(range(len(sc.intents))), k
        tested.extend(f.test.tolist())
    assert len(tested) == len(set(tested))  # each unseen clip is tested at most once
    # every intent said in two or more ways keeps a wording in every fold's training side
    for i in range(len(sc.intents)):
        texts = {t for t, g in groups.items() if t in set(sc.text[sc.labels == i])}
        assert len({groups[t] for t in texts}) == min(3, len(texts))


def _fake_set(root: Path, signal: bool) -> Path:
    """Two intents, three engines; MFCC = intent pattern (or nothing) + an engine offset."""
    rng = np.random.default_rng(0)
    frames, m = FRAMES, COEFS
    patterns = rng.standard_normal((2, frames, m)).astype(np.float32)
    clips, feats = [], []
    for e, engine in enumerate(("espeak-ng", "flite", "festival")):
        offset = 0.3 * rng.standard_normal((1, m)).astype(np.float32)
        for p in range(4):
            split = "unseen" if p == 3 else "train"
            for i, intent in enumerate(("on", "off")):
                for t, text in enumerate((f"{intent} now", f"{intent} please", f"{intent} go")):
                    x = offset + 0.5 * rng.standard_normal((frames, m)).astype(np.float32)
                    feats.append(x + (patterns[i] if signal else 0))
                    path = f"clips/{split}/{engine}{p}/{intent}_{t}.wav"
                    person = engine if e == 0 else f"{engine}{p}"
                    extra = {"text": text, "person": person}
                    clips.append(Clip(path, intent, f"{engine}{p}", engine, split, extra))
    root.mkdir(parents=True)
    write_manifest(root / "manifest.csv", clips)
    save_features(
        root / f"features-{mfcc_key(DEFAULT_MFCC)}.npz",
        [c.path for c in clips],
        np.stack(feats),
        DEFAULT_MFCC,
    )
    return root


def test_proxy_measures_what_the_branch_learns(tmp_path: Path) -> None:
    good = sound_proxy(_fake_set(tmp_path / "good", True), TINY)
    bad = sound_proxy(_fake_set(tmp_path / "bad", False), TINY, kinds=("engine", "phrasing"))
    loeo = good["leave_one_engine_out"]
    assert set(loeo) == {"espeak-ng", "flite", "festival", "worst"}
    assert min(loeo[e]["accuracy"] for e in ("espeak-ng", "flite", "festival")) >= 0.9
    assert loeo["worst"]["accuracy"] == min(
        loeo[e]["accuracy"] for e in ("espeak-ng", "flite", "festival")
    )
    assert good["leave_phrasing_out"]["accuracy"] >= 0.9
    assert good["leave_phrasing_out"]["clips"] == 3 * 2 * 3  # 3 engines x 2 intents x 3 texts
    assert good["speaker_split"]["accuracy"] >= 0.9
    # no intent signal at all: about chance (2 intents), never the learnable set's numbers
    assert bad["leave_phrasing_out"]["accuracy"] <= 0.75
    assert bad["leave_one_engine_out"]["worst"]["accuracy"] <= 0.75


def test_the_hybrid_front_end_hears_the_words_the_mfcc_lacks(tmp_path: Path) -> None:
    """MFCC without intent signal, transcripts that name the intent: the MFCC branch stays near
    chance on held-out wordings, the hybrid (MFCC + hashed ASR words) gets them."""
    from difvar.audio.asr import ASR_NAME, cache_key
    from difvar.audio.words import ASR_CACHE
    from difvar.utils import write_json

    root = _fake_set(tmp_path / "words", False)
    clips = read_manifest(root / "manifest.csv")
    for c in clips:  # the cache is keyed by the clip file's size and mtime
        (root / c.path).parent.mkdir(parents=True, exist_ok=True)
        (root / c.path).write_bytes(b"RIFF")
    heard = {cache_key(root, c.path): c.extra["text"].replace("please", "peas") for c in clips}
    write_json(root / ASR_CACHE, {"asr": ASR_NAME, "clips": heard})  # no pocketsphinx needed
    hybrid = ProxyConfig(
        steps=60, batch=32, seed=0, model=SMALL_NET.model_copy(update={"word_bins": 64})
    )
    sc = SetClips.load(root, word_bins=64)
    assert sc.features.shape[1:] == (FRAMES, COEFS + 64)
    mfcc_only = sound_proxy(root, TINY, kinds=("phrasing",))["leave_phrasing_out"]
    with_words = sound_proxy(root, hybrid, kinds=("phrasing",))
    assert with_words["front_end"].startswith("mfcc+asr")
    assert mfcc_only["accuracy"] <= 0.75  # 30 steps; 60 give it at most 0.72 (seeds 0-2)
    assert with_words["leave_phrasing_out"]["accuracy"] >= 0.9  # 1.0 at seeds 0-2


def test_rep_metrics_break_down_unseen_accuracy(tiny_rep: Path, wordset: Path) -> None:
    metrics = read_json(tiny_rep / "rep-metrics.json")
    by_engine = metrics["sound_unseen_breakdown"]["by_engine"]
    unseen = [c for c in read_manifest(wordset / "manifest.csv") if c.split == "unseen"]
    counts = {e: sum(c.engine == e for c in unseen) for e in by_engine}
    assert set(by_engine) == {c.engine for c in unseen}
    pooled = sum(by_engine[e] * counts[e] for e in by_engine) / sum(counts.values())
    # same model, centroids and clips as sound_intent_acc_unseen: the split must add up
    assert pooled == pytest.approx(metrics["sound_intent_acc_unseen"], abs=1e-3)
    assert "sound_proxy" not in metrics  # proxy_steps = 0 by default
