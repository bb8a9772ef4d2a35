"""VAR: in-batch triplets, triplet-trained representation, RL, triplet fine-tuning."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import torch
from rl_budgets import tiny_rl

from difvar.config import EvalConfig, FinetuneConfig, RepTrainConfig
from difvar.methods import get_method
from difvar.methods.var import VAR, in_batch_negatives
from difvar.representation import save_pairs
from difvar.representation.user_pairs import UserPairs


def test_in_batch_negatives_have_another_intent() -> None:
    y = torch.tensor([0, 0, 1, 2, 4, 1])
    ne = torch.tensor([True, True, True, True, False, True])
    a, n = in_batch_negatives(y, ne)
    assert a.tolist() == [0, 1, 2, 3, 5]
    assert (y[a] != y[n]).all() and ne[n].all()
    a, _ = in_batch_negatives(torch.tensor([1, 1]), torch.tensor([True, True]))
    assert len(a) == 0


def test_needs_the_pairs_of_a_difvar_folder(tiny_rep: Path, tmp_path: Path) -> None:
    with pytest.raises(ValueError, match="pairs"):
        get_method("var").representation(tiny_rep, tmp_path / "run")


def test_train_evaluate_finetune(row_pairs, tmp_path: Path) -> None:
    pairs_file = tmp_path / "pairs.h5"
    save_pairs(pairs_file, row_pairs)
    method = VAR(rep_train=RepTrainConfig(epochs=1, batch_size=64))
    cfg = tiny_rl()
    run = tmp_path / "run"
    info = method.train(cfg, run, rep=pairs_file, progress=False)
    assert (run / "rep-var" / "rep.pt").is_file()
    assert method.representation(tmp_path / "elsewhere", run) == run / "rep-var"  # reused
    lu = info["label_usage"]
    assert (
        lu["total"]
        == 2 * lu["triplets"] + lu["empty_pairs"]
        == 2 * int((~row_pairs.empty).sum()) + int(row_pairs.empty.sum())
    )
    res = method.evaluate(run, EvalConfig(domain="unseen", episodes_per_intent=1, seeds=1), False)
    assert res["method"] == "var" and res["episodes"] == 4
    sel = np.arange(10)
    user = UserPairs(row_pairs.images[sel], row_pairs.sounds[sel], [f"u{i}" for i in sel])
    ft_cfg = FinetuneConfig(old_pairs=64, rep_epochs=1, batch_size=32, rl_steps=64, n_envs=2)
    with pytest.raises(ValueError, match="negative sound"):
        method.finetune(run, user, tmp_path / "ft", ft_cfg, progress=False)
    neg = row_pairs.sounds[np.roll(np.arange(len(row_pairs)), 7)[sel]]
    user.negative_sounds = neg
    ft = method.finetune(run, user, tmp_path / "ft", ft_cfg, progress=False)
    assert ft["label_usage"]["total"] <= len(user)  # the same label budget as Dif-VAR's
