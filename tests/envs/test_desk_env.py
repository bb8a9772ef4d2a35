"""Desk-specific checks: start states, what the view shows, contact, the drawer, the starts."""

import numpy as np
import pytest

from difvar.envs import desk as D


@pytest.fixture()
def env(make_world) -> D.DeskEnv:
    return make_world("desk")


def test_light_tasks_start_opposite_and_alarm_rings(env: D.DeskEnv) -> None:
    for seed in range(4):
        _, info = env.reset(seed=seed, options={"goal": D.INTENT_LIGHT_ON})
        assert not env.bulb_on and not env.muted and env.bulb_in_view()
        assert info["view_intent"] == D.INTENT_LIGHT_OFF  # the view shows the opposite of the goal
        _, info = env.reset(seed=seed, options={"goal": D.INTENT_LIGHT_OFF})
        assert env.bulb_on and not info["is_success"]
        assert info["view_intent"] == D.INTENT_LIGHT_ON


def _hide(env: D.DeskEnv, in_view, seed: int = 0) -> None:
    """Move the arm near the cabinet until ``in_view()`` is False."""
    rng = np.random.default_rng(seed)
    for _ in range(500):
        env.teleport(env.mechanics.free_start(rng, D.NEAR_CABINET_LO, D.WS_HI))
        if not in_view():
            return
    pytest.fail("the arm never hid the part")


def test_view_intent_is_what_the_camera_shows(make_world) -> None:
    e = make_world("desk", domain="original")
    e.reset(seed=0, options={"goal": D.INTENT_MUTE})
    e.teleport(e.tip_position(), muted=True)
    assert e.led_in_view() and e.view_intent() == D.INTENT_MUTE
    _hide(e, e.led_in_view)  # the red LED hidden by the arm: the bulb decides
    assert e.view_intent() == (D.INTENT_LIGHT_ON if e.bulb_on else D.INTENT_LIGHT_OFF)
    e = make_world("desk", domain="unseen")
    e.reset(seed=0, options={"goal": D.INTENT_LIGHT_ON})
    _hide(e, e.bulb_in_view)  # bulb hidden, alarm ringing: nothing shown
    assert e.view_intent() == e.empty_intent


@pytest.mark.parametrize("domain", ["original", "unseen"])
def test_exploration_shows_every_intent_and_hidden_parts(make_world, domain: str) -> None:
    e = make_world("desk", domain=domain)
    rng = np.random.default_rng(0)
    e.reset(seed=0)
    counts = np.zeros(e.n_intents + 1, int)
    clock_hidden = 0
    for _ in range(150):
        _, info = e.exploration_step(rng)
        counts[info["view_intent"]] += 1
        clock_hidden += not e.led_in_view()
    assert counts[:4].min() >= 15, counts
    # The arm hides the bulb in the unseen layout only; the clock is hidden in both.
    assert counts[4] >= (10 if domain == "unseen" else 0), counts
    assert clock_hidden >= 3


def test_pressing_the_button_mutes_the_alarm(env: D.DeskEnv) -> None:
    env.reset(seed=5, options={"goal": D.INTENT_MUTE})
    bx, by = env.layout.button_xy
    env.teleport(np.array([bx, by, 0.1]), opening=0.0)
    rewards, info = [], {}
    for _ in range(5):
        _, reward, _, _, info = env.step(D.ACT_DOWN)
        rewards.append(reward)
    assert env.muted and info["is_success"] and rewards[-1] == 1.0
    assert rewards[0] < 0  # minus the distance to the button before the press
    assert env.mechanics.button_q >= D.BUTTON.press_depth
    assert info["view_intent"] == D.INTENT_MUTE


def test_pill_case_in_the_closed_drawer_needs_the_drawer_opened(env: D.DeskEnv) -> None:
    m = env.mechanics
    for seed in range(40):
        env.reset(seed=seed, options={"goal": D.INTENT_PICK})
        if m.case_parent == "drawer" and m.sliders["drawer"].q == 0.0:
            break
    else:
        pytest.fail("no episode with the pill case in the closed drawer")
    assert not D.case_accessible(m, env.action_step)
    # Straight down above the case: the desk top stops the fingers, closing grasps nothing.
    env.teleport(np.array([*m.case_xyz[:2], 0.1]))
    for _ in range(6):
        env.step(D.ACT_DOWN)
    assert env.tip_position()[2] == pytest.approx(D.GRIPPER.tip_clearance)  # on the desk top
    env.step(D.ACT_CLOSE)
    assert m.held is None and m.opening == 0.0
    # The scripted solver opens the drawer first.
    env.reset(seed=seed, options={"goal": D.INTENT_PICK})
    info = {}
    for _ in range(env.episode_length):
        _, _, _, _, info = env.step(env.oracle_action())
    assert info["is_success"] and m.sliders["drawer"].q > 0.1
    assert m.held == "case" and info["view_intent"] == D.INTENT_PICK


def test_unseen_domain_moves_and_restyles_the_desk() -> None:
    a, b = D.LAYOUTS["original"], D.LAYOUTS["unseen"]
    for attr in ("drawer_y", "button_xy", "switch_y", "bulb_y", "clock_y"):
        assert getattr(a, attr) != getattr(b, attr), attr
    assert a.desk_rgba != b.desk_rgba and a.case_rgba != b.case_rgba
    assert a.case_size != b.case_size
    assert D.desk_urdf(a) != D.desk_urdf(b)


def test_some_episodes_start_near_a_task_object(make_world) -> None:
    """start_near_task: starts near a task object are a few solver moves from that task; the
    solver still succeeds from every start; the probability is checked."""

    def solver_steps(e: D.DeskEnv, limit: int = 60) -> int:
        for t in range(limit):
            _, _, _, _, info = e.step(e.oracle_action())
            if info["is_success"]:
                return t + 1
        return limit

    e = make_world("desk", start_near_task=0.0, start_on_path=0.0)
    free, near = [], []
    for ep in range(5):
        e.reset(seed=400 + ep, options={"goal": D.INTENT_MUTE})
        free.append(solver_steps(e))
        e.reset(seed=400 + ep, options={"goal": D.INTENT_MUTE})
        e.teleport(e.start_near(D.INTENT_MUTE, np.random.default_rng(ep)))
        near.append(solver_steps(e))
    assert max(free) < 60 and max(near) <= 12
    assert np.mean(near) < np.mean(free)
    e = make_world("desk", start_near_task=1.0, start_on_path=0.0)
    for ep in range(4):
        e.reset(seed=500 + ep, options={"goal": ep % 4})
        assert solver_steps(e) < 60
    with pytest.raises(ValueError, match="start_near_task"):
        make_world("desk", start_near_task=1.5)


def test_starts_along_the_solver_path_are_a_few_steps_short_of_a_task(make_world) -> None:
    """start_on_path: the solver walks a task (independent of the goal) until it is at most
    START_PATH_REMAINING steps from done, never done; the light task toggles the bulb."""
    e = make_world("desk", start_on_path=0.0, start_near_task=0.0)
    m = e.mechanics
    for ep in range(8):
        task = ep % 4
        goal = (D.INTENT_MUTE, D.INTENT_PICK, D.INTENT_LIGHT_ON, D.INTENT_LIGHT_OFF)[ep % 4]
        e.reset(seed=600 + ep, options={"goal": goal})
        bulb = m.bulb_on
        k = e.walk_solver_path(task, np.random.default_rng(ep))
        assert k >= 0 and m.bulb_on == bulb  # a light task is never switched by the walk
        todo = (D.INTENT_LIGHT_OFF if bulb else D.INTENT_LIGHT_ON) if task < 2 else task
        assert not m.goal_done(todo)
        for _t in range(D.START_PATH_REMAINING):
            D.act_on(m, D.oracle_action(m, todo, e.action_step), e.action_step)
            if m.goal_done(todo):
                break
        assert m.goal_done(todo), (ep, task)
    e = make_world("desk", domain="unseen", start_on_path=1.0)
    starts = [(700 + ep, ep % 4) for ep in range(6)]
    starts.append((4, D.INTENT_LIGHT_ON))  # beside the case: closing grasped it, so the solver
    for seed, goal in starts:  # now rises a step before it closes the fingers
        _, info = e.reset(seed=seed, options={"goal": goal})
        assert not info["is_success"]  # a start never shows the goal done
        for _ in range(e.episode_length):
            _, _, _, truncated, info = e.step(e.oracle_action())
        assert info["is_success"]
    with pytest.raises(ValueError, match="start_on_path"):
        make_world("desk", start_on_path=-0.1)


def test_start_path_remaining_sets_how_far_short_the_start_is(make_world) -> None:
    """start_path_remaining = 1: every start along the path is one solver step from done;
    the episode length: anywhere along it (some starts many steps short). The start is
    recorded in start_kind / start_task."""
    short = make_world("desk", start_on_path=1.0, start_path_remaining=1)
    for ep in range(4):
        _, info = short.reset(seed=800 + ep, options={"goal": ep})
        assert short.start_kind == "path" and short.start_task is not None
        assert not info["is_success"]
        task = short.start_task
        m = short.mechanics
        todo = (D.INTENT_LIGHT_OFF if m.bulb_on else D.INTENT_LIGHT_ON) if task < 2 else task
        D.act_on(m, D.oracle_action(m, todo, short.action_step), short.action_step)
        assert m.goal_done(todo), (ep, task)
    wide = make_world("desk", start_on_path=1.0, start_path_remaining=100)
    rng = np.random.default_rng(0)
    walked = []
    for ep in range(12):
        wide.reset(seed=900 + ep, options={"goal": D.INTENT_MUTE})
        walked.append(wide.walk_solver_path(D.INTENT_MUTE, rng))
    assert min(walked) <= 2 and max(walked) >= 6  # from the free start on to near done
    free = make_world("desk", start_on_path=0.0, start_near_task=0.0)
    free.reset(seed=1)
    assert free.start_kind == "free" and free.start_task is None
    with pytest.raises(ValueError, match="start_path_remaining"):
        make_world("desk", start_path_remaining=0)


@pytest.mark.parametrize("domain", ["original", "unseen"])
def test_a_guarded_down_stops_on_what_is_below_and_the_solver_still_succeeds(
    make_world, domain: str
) -> None:
    e = make_world("desk", domain=domain, guarded_down=True)
    e.reset(seed=5, options={"goal": D.INTENT_MUTE})
    bx, by = e.layout.button_xy
    e.teleport(np.array([bx, by, 0.2]), opening=0.0)
    _, _, _, _, info = e.step(D.ACT_DOWN)  # one guarded move presses the button from 20 cm
    assert e.muted and info["is_success"]
    # Over the bare desk, one move down ends on the desk top; up is still one step.
    e.reset(seed=5, options={"goal": D.INTENT_LIGHT_ON})
    e.teleport(np.array([0.45, 0.0, 0.2]), opening=0.0)
    e.step(D.ACT_DOWN)
    assert e.tip_position()[2] == pytest.approx(D.GRIPPER.tip_clearance)
    e.step(D.ACT_UP)
    assert e.tip_position()[2] == pytest.approx(D.GRIPPER.tip_clearance + e.action_step)
    # The scripted solver completes every task with the guarded move.
    for goal in range(e.n_intents):
        for seed in range(3):
            e.reset(seed=seed, options={"goal": goal})
            for _ in range(e.episode_length):
                _, _, _, _, info = e.step(e.oracle_action())
                if info["is_success"]:
                    break
            assert info["is_success"], (goal, seed)


def test_the_training_curriculum_starts_on_the_goals_own_path(make_world) -> None:
    """set_start_curriculum (training only): with share 1 and reach 1 every start is one solver
    step short of the *goal's own* task, and every step's info says so; share 0 (the default,
    and every evaluation env) never starts that way."""
    e = make_world("desk")
    for ep in range(8):
        _, info = e.reset(seed=1000 + ep, options={"goal": ep % 4})
        assert info["start_kind"] != "curriculum"
    e.set_start_curriculum(1.0, [1, 1, 1, 1])
    for ep in range(8):
        goal = ep % 4
        _, info = e.reset(seed=1000 + ep, options={"goal": goal})
        assert info["start_kind"] == "curriculum" and e.start_task == goal
        assert not info["is_success"]
        _, _, _, _, info = e.step(e.oracle_action())
        assert info["is_success"] and info["start_kind"] == "curriculum", ep
    e.set_start_curriculum(1.0, [100, 100, 100, 100])  # anywhere along the goal's path
    e.reset(seed=5, options={"goal": D.INTENT_MUTE})
    for _ in range(e.episode_length):
        _, _, _, _, info = e.step(e.oracle_action())
    assert info["is_success"]
    e.set_start_curriculum(1.0, [100] * 4, frontier=1.0, lows=[100] * 4)  # past the path
    for ep in range(4):
        _, info = e.reset(seed=1100 + ep, options={"goal": ep})
        assert info["start_kind"] == "frontier"
        assert e.walk_solver_path(ep, np.random.default_rng(ep), 100, nearest=100) == 0
    e.set_start_curriculum(1.0, [1] * 4, frontier=1.0, lows=[1] * 4)  # the band [1, 1]
    _, info = e.reset(seed=7, options={"goal": D.INTENT_MUTE})
    assert e.step(e.oracle_action())[4]["is_success"] and info["start_kind"] == "frontier"
    e.set_start_curriculum(0.0, [1, 1, 1, 1])
    assert e.reset(seed=3)[1]["start_kind"] not in ("curriculum", "frontier")
    for share, reaches in ((1.5, [1] * 4), (0.5, [1] * 3), (0.5, [0, 1, 1, 1])):
        with pytest.raises(ValueError, match="curriculum"):
            e.set_start_curriculum(share, reaches)
    with pytest.raises(ValueError, match="curriculum lows"):
        e.set_start_curriculum(0.5, [4] * 4, frontier=0.5, lows=[5, 1, 1, 1])
    with pytest.raises(ValueError, match="curriculum frontier"):
        e.set_start_curriculum(0.5, [4] * 4, frontier=2.0)


def test_an_aligned_start_puts_the_case_on_the_lattice_of_the_moves(make_world) -> None:
    """aligned_start: whatever the start kind, the fingertip's offset from the pill case's centre
    is a whole number of moves on x and y, so the solver closes the fingers exactly over the
    case's centre, on the desk and in the drawer; the solver still does every task. Off, the
    offsets are not whole."""
    e = make_world("desk", aligned_start=True, start_near_task=0.5, start_on_path=0.3)
    step, kinds = e.action_step, set()
    for ep in range(24):
        e.reset(seed=ep, options={"goal": ep % e.n_intents})
        kinds.add(e.start_kind)
        m = e.mechanics
        off = (m.tip[:2] - m.case_xyz[:2]) / step
        assert np.allclose(off, np.round(off), atol=1e-6), (ep, e.start_kind, off)
        assert np.all(m.tip >= D.WS_LO - 1e-9) and np.all(m.tip <= D.WS_HI + 1e-9)
    assert {"free", "near", "path"} <= kinds
    for goal in range(e.n_intents):
        for seed in range(3):
            e.reset(seed=100 + seed, options={"goal": goal})
            for _ in range(e.episode_length):
                action = e.oracle_action()
                if goal == D.INTENT_PICK and action == D.ACT_CLOSE and e.mechanics.held is None:
                    dy = e.mechanics.tip[1] - e.mechanics.case_xyz[1]
                    assert abs(dy) < 1e-6, (goal, seed, e.mechanics.case_parent, dy)
                _, _, _, _, info = e.step(action)
                if info["is_success"]:
                    break
            assert info["is_success"], (goal, seed)
    plain = make_world("desk")
    offsets = []
    for ep in range(8):
        plain.reset(seed=ep)
        m = plain.mechanics
        offsets.append((m.tip[:2] - m.case_xyz[:2]) / step)
    assert not np.allclose(np.array(offsets), np.round(offsets), atol=1e-3)


@pytest.mark.parametrize("domain", ["original", "unseen"])
def test_a_narrow_case_is_grasped_one_move_off_its_centre_line(make_world, domain: str) -> None:
    """narrow_case: the fingers close on the pill case from one move off its centre along y
    (the closing axis) as along x; the default case only from its centre line along y; two
    moves off, neither."""

    def grasps(e, dx: int, dy: int) -> bool:
        """Open fingers dx, dy moves off the case's centre, at the case's mid-height: does the
        "close" action grasp it?"""
        seed = 7
        e.reset(seed=seed, options={"goal": D.INTENT_PICK})
        while e.mechanics.case_parent != "desk":
            seed += 1
            e.reset(seed=seed, options={"goal": D.INTENT_PICK})
        m = e.mechanics
        cx, cy = m.case_xyz[:2]
        mid_height = m.case_bottom() + e.layout.case_size[2] / 2
        m.tip = np.r_[cx + dx * e.action_step, cy + dy * e.action_step, mid_height]
        m.opening, m.held = D.GRIPPER.max_opening, None
        e.step(D.ACT_CLOSE)
        return m.held == "case"

    narrow = make_world("desk", domain=domain, narrow_case=True)
    plain = make_world("desk", domain=domain)
    assert narrow.layout.case_size[1] == D.NARROW_CASE_WIDTH[domain]
    assert narrow.layout.case_size[1] < plain.layout.case_size[1]
    assert narrow.layout.case_size[0::2] == plain.layout.case_size[0::2]
    for e in (narrow, plain):
        assert grasps(e, 0, 0) and grasps(e, 1, 0) and grasps(e, -1, 0)
        assert not grasps(e, 0, 2) and not grasps(e, 2, 0)
    assert grasps(narrow, 0, 1) and grasps(narrow, -1, -1) and grasps(narrow, 1, 1)
    assert not grasps(plain, 0, 1) and not grasps(plain, 0, -1)


def test_strip_heights_share_the_rows() -> None:
    from difvar.envs.base import strip_heights

    assert strip_heights(64, 1) == [64]
    assert strip_heights(65, 2) == [33, 32]
    with pytest.raises(ValueError, match="views"):
        strip_heights(64, 0)


def test_a_back_view_shows_the_desk_from_two_cameras(make_world) -> None:
    """back_view: the top half of the image is the side camera's view, the bottom half the back
    camera's; both see the pill case, and a move along y (the side camera's depth) shifts the
    case across the back view's image by more than across the side view's."""
    e = make_world("desk", back_view=True, aligned_start=True)
    obs, _ = e.reset(seed=3, options={"goal": D.INTENT_PICK})
    while e.mechanics.case_parent != "desk":
        obs, _ = e.reset(seed=int(e.np_random.integers(1 << 30)), options={"goal": D.INTENT_PICK})
    size = obs["image"].shape[1]
    image, bodies = e.camera_image_and_bodies()
    np.testing.assert_array_equal(image, obs["image"])
    half = size // 2

    def case_columns() -> tuple[float, float]:
        _, ids = e.camera_image_and_bodies()
        cols = [np.nonzero(ids[rows] == e.case)[1] for rows in (slice(0, half), slice(half, size))]
        assert all(len(c) for c in cols), "each camera sees the pill case"
        return float(cols[0].mean()), float(cols[1].mean())

    top, bottom = case_columns()
    e.mechanics.case_xyz[1] += 0.06  # two moves along the desk
    e.teleport(e.tip_position())  # drawn again
    top2, bottom2 = case_columns()
    assert abs(bottom2 - bottom) > abs(top2 - top) + 1.0, (top, top2, bottom, bottom2)
    plain = make_world("desk", aligned_start=True)
    plain.reset(seed=3, options={"goal": D.INTENT_PICK})
    assert not np.array_equal(plain.camera_image()[:, half:], e.camera_image()[:, half:])
