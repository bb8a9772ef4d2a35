"""Dif-VAR (H): the lookup table, equal parameter counts, Eq. 7 routing, train/eval/finetune."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from checks import assert_whole_fraction
from rl_budgets import tiny_rl

from difvar.config import EvalConfig, FinetuneConfig
from difvar.config_methods import HierConfig
from difvar.methods import get_method
from difvar.methods.hier import lookup_table, resolve_groups
from difvar.representation.user_pairs import UserPairs


def test_groups_and_lookup() -> None:
    assert resolve_groups(HierConfig(), "row", 4) == [[0, 1], [2, 3]]
    assert resolve_groups(HierConfig(n_policies=3), "desk", 5) == [[0, 1], [2, 3], [4]]
    assert lookup_table([[2, 0], [1, 3]]).tolist() == [0, 1, 0, 1]
    with pytest.raises(ValueError, match="exactly one"):
        resolve_groups(HierConfig(groups=[[0, 1], [1, 2, 3]]), "row", 4)


def test_train_evaluate_finetune(tiny_rep: Path, row_pairs, tmp_path: Path) -> None:
    method = get_method("difvar-hier")
    cfg = tiny_rl(128)
    run = tmp_path / "run"
    info = method.train(cfg, run, rep=tiny_rep, progress=False)
    p = info["parameters"]
    assert abs(p["hier"] - p["flat"]) / p["flat"] <= 0.03 and p["per_policy"] < p["flat"]
    assert info["steps"] >= 128 and len(info["policies"]) == 2
    for j in range(2):
        assert (run / "policies" / f"pi{j}" / "policy.zip").is_file()
    res = method.evaluate(run, EvalConfig(domain="unseen", episodes_per_intent=1, seeds=1), False)
    assert res["episodes"] == 4 and res["method"] == "difvar-hier"
    routed = 4 * 20  # one episode of Row's 20 steps per intent env: 80 selector decisions
    assert_whole_fraction(res["policy_choice_accuracy"], routed)
    assert_whole_fraction(res["goal_intent_accuracy"], routed)
    assert res["policy_choice_accuracy"] >= res["goal_intent_accuracy"]
    sel = np.flatnonzero(~row_pairs.empty)[:12]
    pairs = UserPairs(row_pairs.images[sel], row_pairs.sounds[sel], [f"u{i}" for i in sel])
    ft_cfg = FinetuneConfig(old_pairs=64, rep_epochs=1, batch_size=32, rl_steps=64, n_envs=2)
    ft = method.finetune(run, pairs, tmp_path / "ft", ft_cfg, progress=False)
    assert ft["label_usage"]["total"] == 12 and ft["domain"] == "unseen"
    assert method.evaluate(tmp_path / "ft", EvalConfig(episodes_per_intent=1, seeds=1), False)
