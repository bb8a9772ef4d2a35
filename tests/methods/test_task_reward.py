"""E2E and Oracle (task reward + auxiliary losses): observations, labels, train/eval/finetune."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import torch
from checks import assert_rates_add_up
from rl_budgets import tiny_rl

from difvar.config import EvalConfig, FinetuneConfig
from difvar.config_methods import TaskRLConfig
from difvar.methods import get_method
from difvar.methods.labels import task_reward_labels
from difvar.methods.task_reward import (
    AuxPPO,
    TaskObsVecEnv,
    label_budget_steps,
    make_aux_ppo,
    probe_env,
)
from difvar.representation.user_pairs import UserPairs
from difvar.rl.vec import make_vec_env

TINY = tiny_rl()
EVAL = EvalConfig(domain="unseen", episodes_per_intent=1, seeds=1)


def _user_pairs(n: int) -> UserPairs:
    rng = np.random.default_rng(0)
    return UserPairs(
        rng.integers(0, 255, (n, 3, 64, 64), dtype=np.uint8),
        rng.normal(size=(n, 100, 40)).astype(np.float32),
        [f"p{i}" for i in range(n)],
    )


def _venv(wordset: Path, sound: bool, with_labels: bool = True) -> TaskObsVecEnv:
    kwargs = {"sounds": "wordset", "domain": "original"}
    facts = probe_env("row", kwargs)
    venv = make_vec_env("row", 2, 0, "dummy", {**kwargs, "episode_length": 3})
    return TaskObsVecEnv(
        venv,
        facts.n_intents,
        facts.labeler,
        sound=sound,
        intent_fn=None if sound else facts.labeler,
        with_labels=with_labels,
    )


def test_labels_follow_the_env_and_vanish_at_test_time(wordset: Path) -> None:
    venv = _venv(wordset, sound=False)
    obs = venv.reset()
    goals = venv.get_attr("goal")
    assert obs["label_goal"][:, 0].tolist() == goals
    assert obs["goal_intent"].argmax(1).tolist() == goals and "goal_sound" not in obs
    for _ in range(3):  # episode_length 3: the third step ends every episode
        obs, _, dones, infos = venv.step(np.zeros(2, np.int64))
    assert dones.all()
    for info in infos:
        term = info["terminal_observation"]
        assert (
            term["label_view"][0] == info["view_intent"] and term["label_goal"][0] == info["goal"]
        )
    assert (obs["label_view"] == -1).all()  # first view of a new episode: unknown, not guessed
    venv.close()
    test = _venv(wordset, sound=True, with_labels=False)
    obs = test.reset()
    assert (obs["label_view"] == -1).all() and (obs["label_goal"] == -1).all()
    assert obs["goal_sound"].shape == (2, 100, 40)
    test.close()


def test_policy_cannot_see_its_labels_and_aux_loss_trains(wordset: Path, tmp_path: Path) -> None:
    venv = _venv(wordset, sound=True)
    facts = probe_env("row", {"sounds": "wordset"})
    model = make_aux_ppo(
        TINY,
        TaskRLConfig(),
        venv,
        tmp_path,
        "cpu",
        facts.n_intents,
        aux_goal=True,
        mfcc=(facts.mfcc_mean, facts.mfcc_std),
    )
    assert isinstance(model, AuxPPO)
    obs = venv.reset()
    a1 = model.policy.obs_to_tensor(obs)[0]
    f1 = model.policy.extract_features(a1, model.policy.features_extractor)
    scrambled = dict(obs, label_view=obs["label_view"] * 0 + 3, label_goal=obs["label_goal"] + 1)
    f2 = model.policy.extract_features(
        model.policy.obs_to_tensor(scrambled)[0], model.policy.features_extractor
    )
    assert torch.equal(f1, f2)
    losses = model.policy.aux_losses(a1)
    assert set(losses) == {"view", "goal"}
    assert all(np.isfinite(v[0].item()) for v in losses.values())
    before = model.policy.goal_head.weight.detach().clone()
    model.learn(64)
    assert not torch.equal(before, model.policy.goal_head.weight)  # aux heads are trained
    venv.close()


def test_label_budget() -> None:
    per_step = lambda s, n: task_reward_labels(s, one_hot_per_step=1)["total"]  # noqa: E731
    assert label_budget_steps(30, 4, per_step) == (8, 4)  # 8 steps x 3 labels <= 30
    assert label_budget_steps(7, 4, per_step) == (2, 2)  # fewer envs when the budget is small
    with pytest.raises(ValueError, match="label budget"):
        label_budget_steps(2, 4, per_step)


@pytest.mark.parametrize("name", ["oracle", "e2e"])
def test_train_evaluate_finetune(name: str, wordset: Path, tmp_path: Path) -> None:
    method = get_method(name)
    run = tmp_path / "run"
    info = method.train(TINY, run, progress=False)
    assert info["steps"] >= 64 and (run / "policy.zip").is_file()
    assert info["label_usage"]["labels_per_step"] == 3
    res = method.evaluate(run, EVAL, progress=False)
    assert res["method"] == name and res["episodes"] == 4 and len(res["per_intent"]) == 4
    assert res["label_usage"]["total"] >= 3 * 64
    ft = method.finetune(
        run, _user_pairs(40), tmp_path / "ft", FinetuneConfig(n_envs=2), progress=False
    )
    assert 0 < ft["label_usage"]["total"] <= 40
    assert ft["domain"] == "unseen"
    assert_rates_add_up(method.evaluate(tmp_path / "ft", EVAL, progress=False))
