"""Evaluation's greedy decoding with failed actions masked (``EvalConfig.mask_failed_actions``)
and with the actions already tried from a view masked (``EvalConfig.mask_tried_actions``)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from stable_baselines3.common.vec_env import DummyVecEnv

from difvar.config import EvalConfig
from difvar.envs import make_env
from difvar.methods import get_method
from difvar.rl.evaluate import FailedActionMask, TriedActionMask, run_episodes

STAY, PLUS_X, MINUS_X, PLUS_Y, MINUS_Y = 0, 1, 2, 3, 4  # Row's moves
LATE_STEPS = 8  # Row's last steps of an episode: any start reaches the line by then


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


@pytest.mark.parametrize("mask", ["mask_failed_actions", "mask_tried_actions"])
def test_a_run_evaluates_with_a_mask_and_says_so(tiny_run: Path, mask: str) -> None:
    cfg = EvalConfig(domain="original", episodes_per_intent=1, seeds=1, **{mask: True})
    res = get_method("difvar-flat").evaluate_run(tiny_run, cfg, progress=False)
    other = ({"mask_failed_actions", "mask_tried_actions"} - {mask}).pop()
    assert res[mask] is True and res[other] is False and res["episodes"] == 4
    assert ("revisit_tolerance" in res) is (mask == "mask_tried_actions")
    with pytest.raises(ValueError, match="deterministic"):
        EvalConfig(deterministic=False, **{mask: True})


def test_stay_is_never_masked() -> None:
    """Staying does nothing by design (holding a grasp pose until the episode ends)."""
    mask = FailedActionMask(1, 3, stay=0)
    failed = [{"action_effect": -1.0}]
    mask.update(np.array([0]), np.array([False]), failed)
    assert not mask.blocked.any()
    mask.update(np.array([2]), np.array([False]), failed)
    assert mask.blocked[0, 2] and mask.choose(np.array([[1.0, 0.0, 2.0]]))[0] == 0


def _views(*rows: list[float]) -> dict[str, np.ndarray]:
    """Policy observations of one env per row: v^I = the row, noisy M_t, a fixed goal."""
    rng = np.random.default_rng(len(rows))
    return {
        "v_image": np.array(rows, np.float32),
        "robot": rng.normal(size=(len(rows), 3)).astype(np.float32),  # a noisy sensor
        "v_goal": np.ones((len(rows), 2), np.float32),
    }


def test_a_view_seen_again_masks_the_actions_tried_from_it() -> None:
    mask = TriedActionMask(1, 3, stay=0, tolerance=1e-3)
    a, b = [1.0, 0.0], [0.0, 1.0]
    assert not mask.blocked(_views(a)).any()  # a first view: nothing tried yet
    mask.update(np.array([1]), np.array([False]))
    assert not mask.blocked(_views(b)).any()  # another view
    mask.update(np.array([2]), np.array([False]))
    blocked = mask.blocked(_views([1.0 + 1e-5, 0.0]))  # a again, within tolerance
    np.testing.assert_array_equal(blocked, [[False, True, False]])
    mask.update(np.array([2]), np.array([False]))
    # both moves tried from a: it forgets them, and the greedy action is free again
    assert not mask.blocked(_views(a)).any()
    mask.update(np.array([1]), np.array([False]))
    assert not mask.blocked(_views([1.01, 0.0])).any()  # 1 % away: a new view
    mask.update(np.array([0]), np.array([True]))  # a reset forgets the episode
    assert not mask.blocked(_views(a)).any() and len(mask.tried[0]) == 1


def test_stay_is_never_masked_from_a_seen_view() -> None:
    mask = TriedActionMask(1, 3, stay=0)
    for _ in range(3):
        assert not mask.blocked(_views([0.5, 0.5]))[0, 0]
        mask.update(np.array([0]), np.array([False]))


def test_the_view_is_the_camera_s_not_the_goal_or_m() -> None:
    mask = TriedActionMask(2, 3)
    obs = _views([0.5, 0.5], [0.5, 0.5])
    mask.blocked(obs)
    mask.update(np.array([1, 1]), np.array([False, False]))
    obs["v_goal"][1] = -1.0  # the goal changes, the world does not
    obs["robot"] += 0.1  # nor does it when M_t's noise does
    np.testing.assert_array_equal(mask.blocked(obs)[:, 1], [True, True])
    with pytest.raises(ValueError, match="without a view"):
        mask.blocked({"robot": obs["robot"]})


@pytest.mark.parametrize("seed", [0, 1])
def test_a_two_step_loop_is_broken(wordset: Path, seed: int) -> None:
    """A memoryless policy that moves +x left of a line and -x right of it shuttles between
    two cells to the end of the episode; with the tried actions masked it leaves the loop by
    its next best move, +y (-y at the edge), and sees more of the world."""
    venv = DummyVecEnv([lambda: make_env("row", goal_intent=0)])
    try:

        def scores(obs: dict[str, np.ndarray]) -> np.ndarray:
            s = np.zeros((1, int(venv.action_space.n)))
            s[0, PLUS_X if obs["robot"][0, 0] < 0.0 else MINUS_X] = 2.0  # M_t: where the tip is
            s[0, PLUS_Y], s[0, MINUS_Y] = 1.0, 0.5
            return s

        cells = {}
        for tried in (False, True):
            mask = TriedActionMask(1, int(venv.action_space.n), STAY) if tried else None
            venv.seed(seed)  # both decodings start from the same cell
            obs, path = venv.reset(), []
            for _ in range(venv.get_attr("episode_length")[0] - 1):
                blocked = mask.blocked(obs) if mask is not None else np.zeros((1, 5), bool)
                s = np.where(blocked, -np.inf, scores(obs))
                a = s.argmax(axis=1)
                obs, _, dones, _ = venv.step(a)
                if mask is not None:
                    mask.update(a, dones)
                path.append(tuple(np.round(obs["robot"][0], 3)))
            cells[tried] = len(set(path[-LATE_STEPS:]))
        assert cells[False] == 2 < cells[True]  # after the walk to the line: two cells
        flags = run_episodes(
            venv, lambda o: np.zeros(1, np.int64), 2, scores, mask_failed=False, mask_tried=True
        )
        assert len(flags[0]) == 2
    finally:
        venv.close()
