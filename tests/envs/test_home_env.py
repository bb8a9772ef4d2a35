"""Home-specific checks: the floor plans, toggling, what the view shows, moves and the grid."""

import numpy as np
import pytest

from difvar.envs import home as H


@pytest.fixture()
def env(make_world) -> H.HomeEnv:
    return make_world("home", floor_plans=(201, 202, 203))


def test_floor_plans_are_fixed_and_the_unseen_ones_use_new_things() -> None:
    assert H.DOMAIN_PLANS["original"] == tuple(range(201, 221))
    assert H.DOMAIN_PLANS["unseen"] == tuple(range(226, 231))
    again = H.floor_plan.__wrapped__(205)
    assert again.parts == H.floor_plan(205).parts
    train_kinds: set[str] = set()
    for plan in (*H.DOMAIN_PLANS["original"], *H.DOMAIN_PLANS["unseen"]):
        fp = H.floor_plan(plan)
        objs = {p.obj for p in fp.parts}
        assert {"lamp", "tv", "pillow"} <= objs
        styles = H.UNSEEN_STYLES if plan >= 226 else H.TRAIN_STYLES
        assert fp.arrangement in styles.arrangements
        assert fp.styles["sofa"] in styles.sofas and fp.styles["lamp"] in styles.lamps
        kinds = {(p.shape, p.size, p.rgba) for p in fp.parts}
        if plan < 226:
            train_kinds |= kinds
        else:  # furniture never seen in training
            assert fp.floor_rgba not in H.TRAIN_STYLES.floors
            assert len(kinds - train_kinds) > len(kinds) // 2
    assert not set(H.TRAIN_STYLES.arrangements) & set(H.UNSEEN_STYLES.arrangements)
    assert not set(H.TRAIN_STYLES.decorations) & set(H.UNSEEN_STYLES.decorations)


def test_task_object_starts_opposite_and_toggle_needs_it_in_view(env: H.HomeEnv) -> None:
    for seed in range(3):
        env.reset(seed=seed, options={"goal": H.LAMP_ON})
        assert not env.lamp_on
        env.reset(seed=seed, options={"goal": H.TV_OFF})
        assert env.tv_on
        _, info = env.reset(seed=seed, options={"goal": H.FIND_PILLOW})
        assert "pillow" not in env.visible_objects() and not info["is_success"]
    for seed in range(20):
        env.reset(seed=seed, options={"goal": H.LAMP_ON})
        if "lamp" not in env.visible_objects():
            break
    else:
        pytest.fail("every start sees the lamp")
    env.step(H.TOGGLE_ON)
    assert not env.lamp_on  # not in view: the toggle does nothing


def test_toggle_switches_the_object_in_view(env: H.HomeEnv) -> None:
    rng = np.random.default_rng(3)
    env.reset(seed=3)
    for _ in range(100):
        _, info = env.exploration_step(rng)
        if info["view_intent"] == H.TV_OFF:  # the TV alone in view, off
            break
    else:
        pytest.fail("no view of the TV alone")
    lamp = env.lamp_on
    _, _, _, _, info = env.step(H.TOGGLE_ON)
    assert env.tv_on and info["view_intent"] == H.TV_ON and env.lamp_on == lamp
    _, _, _, _, info = env.step(H.TOGGLE_OFF)
    assert not env.tv_on and info["view_intent"] == H.TV_OFF


def test_sound_only_when_exactly_one_task_object_in_view(env: H.HomeEnv) -> None:
    rng = np.random.default_rng(0)
    counts = np.zeros(env.n_intents + 1, int)
    for k in range(120):
        if k % 20 == 0:
            env.reset(seed=k)
        _, info = env.exploration_step(rng)
        seen = env.visible_objects()
        counts[info["view_intent"]] += 1
        assert bool(info["current_sound"].any()) == (len(seen) == 1)
        if info["view_intent"] in (H.LAMP_ON, H.LAMP_OFF):
            assert seen == {"lamp"} and env.lamp_on == (info["view_intent"] == H.LAMP_ON)
        if info["view_intent"] in (H.TV_ON, H.TV_OFF):
            assert seen == {"tv"} and env.tv_on == (info["view_intent"] == H.TV_ON)
        if info["view_intent"] == H.FIND_PILLOW:
            assert seen == {"pillow"}
    assert counts.min() >= 10, counts


def test_moves_rotations_and_local_grid(env: H.HomeEnv) -> None:
    obs, _ = env.reset(seed=4)
    # the robot state is the local grid with cells flipped (p = 0.05) and noise (std 0.1)
    noisy = obs["robot"].reshape(9, 9)
    assert np.mean(np.sign(noisy) == env.local_occupancy()) > 0.8
    assert np.mean(np.abs(noisy - env.local_occupancy()) < 0.5) > 0.8
    pos, h = env.position, env.heading
    env.step(H.ROTATE_LEFT)
    assert env.heading == (h + 1) % 8 and np.array_equal(env.position, pos)
    env.step(H.ROTATE_RIGHT)
    assert env.heading == h
    target = H.move_target(pos, h, H.MOVE_AHEAD)
    env.step(H.MOVE_AHEAD)
    expected = target if H.can_move(env.occ, pos, target) else pos
    np.testing.assert_array_equal(env.position, expected)
    assert np.linalg.norm(target - pos) == pytest.approx(0.25)
    grid = env.local_occupancy()
    turned = env.local_occupancy(heading=(env.heading + 4) % 8)
    np.testing.assert_array_equal(turned, grid[::-1, ::-1])
    assert grid[4, 4] == -1.0  # the agent stands on free floor


def test_visit_memory_marks_where_the_robot_has_looked(make_world) -> None:
    """visit_memory: M_t = occupancy then the visits grid; a cell's value is 2 f - 1 with f the
    share of headings faced there; the grid turns with the robot; a new episode forgets."""
    e = make_world("home", floor_plans=(201, 202, 203), visit_memory=True)
    obs, _ = e.reset(seed=4)
    assert obs["robot"].shape == (162,) and e.observation_space["robot"].shape == (162,)
    visits = obs["robot"][81:].reshape(9, 9)
    np.testing.assert_array_equal(visits, e.local_visits())
    assert visits[4, 4] == pytest.approx(2 / 8 - 1) and (visits > -1).sum() == 1
    for _ in range(3):
        e.step(H.ROTATE_LEFT)
    assert e.local_visits()[4, 4] == pytest.approx(2 * 4 / 8 - 1)
    for _ in range(5):
        e.step(H.ROTATE_LEFT)
    assert e.local_visits()[4, 4] == 1.0  # turned full circle
    pos = e.position
    e.step(H.MOVE_AHEAD)
    if not np.array_equal(e.position, pos):  # the cell left behind is one row behind the robot
        v = e.local_visits()
        assert v[5, 4] == 1.0 and v[4, 4] == pytest.approx(2 / 8 - 1)
    e.reset(seed=5)
    assert (e.local_visits() > -1).sum() == 1
    assert make_world("home", floor_plans=(201,)).observation_space["robot"].shape == (81,)


def test_bad_floor_plans(make_world) -> None:
    with pytest.raises(ValueError, match="floor_plans"):
        make_world("home", floor_plans=(199,))


def test_episode_runs_on_after_success_unless_end_at_success(env: H.HomeEnv) -> None:
    """By default (the paper) reaching the goal does not end the episode; the toggled state
    holds, so success is still true at the last step. ``end_at_success`` ends it there."""
    for end_at_success in (False, True):
        env.end_at_success = end_at_success
        env.reset(seed=5, options={"goal": H.LAMP_ON})
        steps, reached, terminated, truncated, info = 0, None, False, False, {}
        while not (terminated or truncated):
            _, _, terminated, truncated, info = env.step(env.oracle_action())
            steps += 1
            if info["is_success"] and reached is None:
                reached = steps
        assert reached is not None and info["is_success"] and env.lamp_on
        if end_at_success:
            assert terminated and steps == reached < env.episode_length
        else:
            assert truncated and not terminated and steps == env.episode_length
    env.end_at_success = False


def test_action_feedback_tells_a_blocked_move_from_one_that_moved(make_world) -> None:
    """Home's action_feedback: +1 after a turn or a move, -1 after a move into a wall and after
    a toggle with nothing to toggle in view."""
    e = make_world("home", floor_plans=(201, 202, 203), action_feedback=True)
    obs, _ = e.reset(seed=4)
    assert obs["robot"].shape == (82,) and obs["robot"][-1] == 0.0
    assert e.step(H.ROTATE_LEFT)[0]["robot"][-1] == 1.0
    for _ in range(60):  # walk ahead until something blocks the way
        pos = e.position
        obs = e.step(H.MOVE_AHEAD)[0]
        if np.array_equal(e.position, pos):
            break
        assert obs["robot"][-1] == 1.0
    assert np.array_equal(e.position, pos) and obs["robot"][-1] == -1.0
    visible = e.visible_objects()
    can_toggle = any(o in visible and not getattr(e, f"{o}_on") for o in ("lamp", "tv"))
    assert e.step(H.TOGGLE_ON)[0]["robot"][-1] == (1.0 if can_toggle else -1.0)
