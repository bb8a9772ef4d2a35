"""Goals drawn by failure: the weights, the env's draw, and a real training that sets them."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from checks import last_scalars
from rl_budgets import tiny_rl

from difvar.envs import make_env
from difvar.methods import get_method
from difvar.rl.goals import goal_weights


def test_goal_weights_favour_the_intents_that_fail() -> None:
    p = goal_weights([None, 0.0, 1.0, 0.5], floor=0.2)
    np.testing.assert_allclose(p, np.array([1.2, 1.2, 0.2, 0.7]) / 3.3)
    assert p.sum() == pytest.approx(1.0)
    np.testing.assert_allclose(goal_weights([0.3] * 4, floor=0.2), 0.25)


def test_env_draws_goals_by_its_weights(wordset: Path) -> None:
    env = make_env("row")
    try:
        env.set_goal_weights([0, 0, 1, 0])
        assert {env.reset(seed=s)[1]["goal"] for s in range(12)} == {2}
        env.set_goal_weights([3, 1, 0, 0])
        goals = [env.reset()[1]["goal"] for _ in range(200)]
        assert set(goals) == {0, 1}
        assert 0.6 < goals.count(0) / len(goals) < 0.9  # 3 : 1
        assert env.reset(options={"goal": 3})[1]["goal"] == 3  # a fixed goal still wins
        env.set_goal_weights(None)
        assert set(env.reset()[1]["goal"] for _ in range(60)) == {0, 1, 2, 3}
        for bad in ([1, 1, 1], [-1, 1, 1, 1], [0, 0, 0, 0], [np.nan, 1, 1, 1]):
            with pytest.raises(ValueError, match="goal weights"):
                env.set_goal_weights(bad)
    finally:
        env.close()


def test_training_by_failure_logs_success_and_sets_weights(tiny_rep: Path, tmp_path: Path) -> None:
    cfg = tiny_rl(
        steps=192,
        goal_sampling="by_failure",
        goal_sampling_min_episodes=1,
        env_kwargs={"episode_length": 6},
    )
    get_method("difvar-flat").train(cfg, tmp_path, rep=tiny_rep, progress=False)
    success = last_scalars(tmp_path, "goals/success_")
    weights = last_scalars(tmp_path, "goals/weight_")
    assert len(weights) == 4 and success  # 32 episodes: every intent drawn
    assert sum(weights.values()) == pytest.approx(1.0, abs=1e-5)
    rates = [success.get(f"goals/success_{i}") for i in range(4)]
    expected = goal_weights(rates, cfg.goal_sampling_floor)
    for i in range(4):
        assert weights[f"goals/weight_{i}"] == pytest.approx(expected[i], abs=1e-5)


def test_every_method_that_draws_goals_samples_them_by_failure(tmp_path: Path) -> None:
    """The task-reward baselines train through the same loop, so the option reaches them."""
    cfg = tiny_rl(
        steps=192,
        method="oracle",
        goal_sampling="by_failure",
        goal_sampling_min_episodes=1,
        env_kwargs={"episode_length": 6},
    )
    get_method("oracle").train(cfg, tmp_path, progress=False)
    weights = last_scalars(tmp_path, "goals/weight_")
    assert len(weights) == 4 and sum(weights.values()) == pytest.approx(1.0, abs=1e-5)


def test_a_method_with_fixed_goals_refuses_goals_by_failure(tiny_rep: Path, tmp_path: Path) -> None:
    cfg = tiny_rl(method="difvar-hier", goal_sampling="by_failure")
    with pytest.raises(ValueError, match="fixed goal"):
        get_method("difvar-hier").train(cfg, tmp_path / "run", rep=tiny_rep, progress=False)
    assert not (tmp_path / "run").exists()  # refused before any file is written
