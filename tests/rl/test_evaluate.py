"""Evaluation's greedy decoding with failed actions masked (``EvalConfig.mask_failed_actions``)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from stable_baselines3.common.vec_env import DummyVecEnv

from difvar.config import EvalConfig
from difvar.envs import make_env
from difvar.methods import get_method
from difvar.rl.evaluate import FailedActionMask, run_episodes

PLUS_X, MINUS_X = 1, 2  # Row's moves


def test_the_mask_holds_failed_actions_until_the_world_changes() -> None:
    mask = FailedActionMask(2, 3)
    scores = np.array([[0.0, 2.0, 1.0], [5.0, 0.0, 0.0]])
    np.testing.assert_array_equal(mask.choose(scores), [1, 0])
    failed, moved = {"action_effect": -1.0}, {"action_effect": 1.0}
    mask.update(np.array([1, 0]), np.array([False, False]), [failed, moved])
    np.testing.assert_array_equal(mask.choose(scores), [2, 0])  # env 0: its next best
    mask.update(np.array([2, 0]), np.array([False, False]), [failed, failed])
    np.testing.assert_array_equal(mask.choose(scores), [0, 1])  # both failures stay masked
    mask.update(np.array([0, 1]), np.array([False, True]), [failed, failed])
    assert not mask.blocked[0].any()  # every action failed: the mask clears
    assert not mask.blocked[1].any()  # a reset clears it
    mask.update(np.array([1, 0]), np.array([False, False]), [failed, {"action_effect": 0.0}])
    assert mask.blocked[0, 1] and not mask.blocked[1].any()  # 0 (a fresh episode) is no failure


def test_masked_greedy_turns_back_from_the_workspace_edge(wordset: Path) -> None:
    """A policy that always prefers +x reaches Row's edge, where +x does nothing: plain greedy
    pushes on to the end of the episode, the masked one takes its next best move, -x."""
    venv = DummyVecEnv([lambda: make_env("row", goal_intent=0)])
    try:
        scores = np.zeros((1, int(venv.action_space.n)))
        scores[0, PLUS_X], scores[0, MINUS_X] = 2.0, 1.0
        mask = FailedActionMask(1, int(venv.action_space.n))
        venv.reset()
        effects, actions = [], []
        for _ in range(venv.get_attr("episode_length")[0] - 1):
            a = mask.choose(scores)
            _, _, dones, infos = venv.step(a)
            mask.update(a, dones, infos)
            actions.append(int(a[0]))
            effects.append(infos[0]["action_effect"])
        first_fail = effects.index(-1.0)  # the edge was reached
        assert all(e == 1.0 for e in effects[:first_fail])
        assert actions[first_fail + 1] == MINUS_X and effects[first_fail + 1] == 1.0
        # run_episodes with the same scores finishes its episodes through the mask
        flags = run_episodes(venv, lambda o: np.zeros(1, np.int64), 2, lambda o: scores)
        assert len(flags[0]) == 2
    finally:
        venv.close()


def test_a_run_evaluates_with_the_mask_and_says_so(tiny_run: Path) -> None:
    cfg = EvalConfig(domain="original", episodes_per_intent=1, seeds=1, mask_failed_actions=True)
    res = get_method("difvar-flat").evaluate_run(tiny_run, cfg, progress=False)
    assert res["mask_failed_actions"] is True and res["episodes"] == 4
    with pytest.raises(ValueError, match="deterministic"):
        EvalConfig(deterministic=False, mask_failed_actions=True)


def test_stay_is_never_masked() -> None:
    """Staying does nothing by design (holding a grasp pose until the episode ends)."""
    mask = FailedActionMask(1, 3, stay=0)
    failed = [{"action_effect": -1.0}]
    mask.update(np.array([0]), np.array([False]), failed)
    assert not mask.blocked.any()
    mask.update(np.array([2]), np.array([False]), failed)
    assert mask.blocked[0, 2] and mask.choose(np.array([[1.0, 0.0, 2.0]]))[0] == 0
