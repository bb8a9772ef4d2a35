"""Row-real-specific checks: ordinal objects, pre-grasp poses, the grasp, domain randomization."""

import math

import numpy as np
import pytest

from difvar.envs import row_real as R
from difvar.envs.row_real_cameras import CAMERA_VIEWS, EYE_JITTER


@pytest.fixture()
def env(make_world) -> R.RowRealEnv:
    return make_world("row-real")


@pytest.mark.parametrize("view", sorted(CAMERA_VIEWS))
def test_objects_are_ordered_left_to_right_in_the_image(make_world, view: str) -> None:
    env = make_world("row-real", camera_view=view)
    for seed in range(6):
        env.reset(seed=seed)
        pts = np.c_[env.block_positions(), np.full(4, 0.05)]
        u = env.view_camera.project(pts, 64, 64)[:, 0]
        assert np.all(np.diff(u) > 0)
        assert sorted(env.object_names()) == sorted(o.name for o in R.OBJECTS)


def test_each_object_has_its_own_pregrasp_pose(env: R.RowRealEnv) -> None:
    env.reset(seed=0)
    names = [o.name for o in R.OBJECTS]
    for k, name in enumerate(names):
        center = env.object_positions()[k]
        ok = [env.grasp_would_lift(center, yaw) == k for yaw in R.YAWS]
        expected = {"mug": [False, True], "pudding box": [True, False]}.get(name, [True, True])
        assert ok == expected, name


def test_grasp_predictor_matches_the_contact_checked_grasp(env: R.RowRealEnv) -> None:
    rng = np.random.default_rng(1)
    agree = lifted = 0
    trials = 24
    for i in range(trials):
        env.reset(seed=50 + i)
        k = int(rng.integers(4))
        xy = env.object_positions()[k] + rng.uniform(-0.03, 0.03, 2)
        env.teleport(xy, R.YAWS[int(rng.integers(2))])
        predicted = env.grasp_would_lift()
        agree += predicted == env.grasp() == env.lifted_object
        lifted += env.lifted_object is not None
    assert agree == trials and 0 < lifted < trials


def test_a_lower_travel_height_still_grasps_and_is_checked(make_world) -> None:
    """The tip moves at the travel height and the grasp descends from there: from every
    pre-grasp pose the contact-checked grasp lifts what the predictor says, as at 15 cm."""
    low = make_world("row-real", travel_height=0.115)
    low.reset(seed=7)
    assert abs(low.tip_position()[2] - 0.115) < 2e-3
    for k, spec in enumerate(R.OBJECTS):
        low.reset(seed=7)
        low.teleport(low.object_positions()[k], spec.pregrasp_yaws[0])
        assert low.grasp_would_lift() == k
        assert low.grasp() == k, spec.name
    for bad in (0.09, 0.25):
        with pytest.raises(ValueError, match="travel_height is the tool tip's height"):
            make_world("row-real", travel_height=bad)


def test_the_side_view_sees_a_move_along_the_row_across_the_image(make_world) -> None:
    """In the side view a move along the row (y) moves the gripper's image almost only across
    the image (u); in the front view it is partly a move in depth (v)."""
    slant = {}
    for view in ("front", "side"):
        env = make_world("row-real", camera_view=view)
        env.reset(seed=0)
        xy = env.block_positions()[1]
        pts = np.array([[*xy, 0.15], [xy[0], xy[1] + env.action_step[1], 0.15]])
        du, dv = np.abs(np.diff(env.view_camera.project(pts, 64, 64), axis=0)[0])
        slant[view] = dv / du
    assert slant["side"] < 0.1 < slant["front"]


def test_an_unknown_camera_view_is_refused(make_world) -> None:
    with pytest.raises(ValueError, match="camera_view 'top': choose from front, side, high"):
        make_world("row-real", camera_view="top")


@pytest.mark.parametrize("view", sorted(CAMERA_VIEWS))
def test_domain_randomization_and_the_unseen_shift(make_world, view: str) -> None:
    cv = CAMERA_VIEWS[view]
    orig = make_world("row-real", camera_view=view)
    cams, spacings = [], []
    for seed in range(5):
        orig.reset(seed=seed)
        cam = orig.view_camera
        assert cv.fov_range[0] <= cam.fov <= cv.fov_range[1]
        assert np.all(np.abs(np.array(cam.eye) - cv.eye) <= EYE_JITTER + 1e-9)
        cams.append(cam.eye)
        ys = np.sort(orig.object_positions()[:, 1])
        spacings.append(np.diff(ys))
    assert len(set(cams)) == 5
    assert np.all(np.concatenate(spacings) <= R.SPACING_RANGE[1] + 1e-9)
    uns = make_world("row-real", domain="unseen", camera_view=view)
    uns.reset(seed=0)
    cam = uns.view_camera
    assert (cam.eye, cam.target, cam.fov) == (cv.unseen_eye, cv.unseen_target, cv.unseen_fov)
    assert not cv.fov_range[0] <= cam.fov <= cv.fov_range[1]
    assert np.any(np.abs(np.array(cam.eye) - cv.eye) > EYE_JITTER)
    np.testing.assert_allclose(np.diff(np.sort(uns.object_positions()[:, 1])), R.UNSEEN_SPACING)
    assert R.SPACING_RANGE[1] < R.UNSEEN_SPACING
    assert not set(orig.bank.speakers) & set(uns.bank.speakers)


def test_rotate_toggles_the_yaw(env: R.RowRealEnv) -> None:
    env.reset(seed=0)
    for _ in range(3):
        before = env.yaw
        obs, *_ = env.step(R.ACT_ROTATE)
        assert env.yaw == (math.pi / 2 if before == 0.0 else 0.0)
        assert obs["robot"][2] == (1.0 if env.yaw else -1.0)


def test_near_miss_views_are_empty_and_beside_a_pregrasp_pose(make_world) -> None:
    """near_miss = 1: every pair view is empty, one to NEAR_MISS_MOVES moves (or a turn) from
    a pose whose grasp lifts an object; near_miss = 0 leaves the views (and their random
    draws) as they were."""
    env = make_world("row-real", near_miss=1.0)
    rng = np.random.default_rng(3)
    env.reset(seed=5)
    step = env.action_step
    for _ in range(30):
        _, info = env.exploration_step(rng)
        assert info["view_intent"] == env.empty_intent
        tip = env.gripper_xy
        d = np.abs(env.object_positions() - tip)
        # within the pre-grasp window (+-2 cm) plus the moves, of some object, on one axis
        reach = 0.02 + R.NEAR_MISS_MOVES * step + 1e-6
        assert (d <= reach).all(axis=1).any()
    plain, again = make_world("row-real"), make_world("row-real", near_miss=0.0)
    views = []
    for e in (plain, again):
        e.reset(seed=9)
        r = np.random.default_rng(4)
        views.append([e.exploration_step(r)[1]["view_intent"] for _ in range(8)])
    assert views[0] == views[1]
    with pytest.raises(ValueError, match="near_miss"):
        make_world("row-real", near_miss=1.5)
    with pytest.raises(ValueError, match="near_miss_turn"):
        make_world("row-real", near_miss_turn=-0.1)


def test_turned_near_misses_are_the_other_yaw_at_a_pose_that_grasps(make_world) -> None:
    """near_miss_turn = 1: every near miss is a pre-grasp position at the yaw that does not
    grasp there (the empty view one turn from a grasp): turning back grasps."""
    env = make_world("row-real", near_miss=1.0, near_miss_turn=1.0, aligned_start=True)
    rng = np.random.default_rng(2)
    env.reset(seed=6)
    for _ in range(12):
        _, info = env.exploration_step(rng)
        assert info["view_intent"] == env.empty_intent
        k = env.grasp_would_lift(yaw=R.YAWS[1 - R.YAWS.index(env.yaw)])
        assert k is not None


@pytest.mark.parametrize("domain", ["original", "unseen"])
def test_aligned_start_puts_objects_and_gripper_on_one_lattice(make_world, domain: str) -> None:
    """aligned_start: every object's centre is a cell the gripper reaches, random moves (many
    against the workspace edge) keep the gripper on the cells, the gaps along the row are whole
    moves (the unseen place's wider than training's), and every pair view is a cell too."""
    env = make_world("row-real", domain=domain, aligned_start=True, near_miss=0.35)
    rng = np.random.default_rng(0)
    step = env.action_step
    for ep in range(3):
        env.reset(seed=ep)
        origin = env.object_positions()[0]
        centres = (env.object_positions() - origin) / step
        np.testing.assert_allclose(centres, np.round(centres), atol=1e-9)
        gaps = np.round(np.diff(np.sort(env.object_positions()[:, 1])) / step[1])
        allowed = [R.UNSEEN_ALIGNED_GAP_MOVES] if domain == "unseen" else R.ALIGNED_GAP_MOVES
        assert set(gaps) <= set(allowed)
        assert np.all(env.object_positions() >= R.WORKSPACE_LO)
        assert np.all(env.object_positions() <= R.WORKSPACE_HI)
        for _ in range(env.episode_length - 1):  # the grasp comes at the episode's end
            env.step(int(rng.integers(R.N_ACTIONS - 1)))  # moves only
            cells = (env.gripper_xy - origin) / step
            np.testing.assert_allclose(cells, np.round(cells), atol=1e-6)
    env.reset(seed=7)
    origin = env.object_positions()[0]
    for _ in range(40):
        env.exploration_step(rng)
        cells = (env.gripper_xy - origin) / step
        np.testing.assert_allclose(cells, np.round(cells), atol=1e-6)
    assert R.ALIGNED_GAP_MOVES[-1] < R.UNSEEN_ALIGNED_GAP_MOVES


def test_a_second_view_shows_the_row_from_two_cameras(make_world) -> None:
    """second_view: the image's top half is the middle band of the first camera's view, the
    bottom half the second camera's, varied as the first in training and at its unseen pose in
    the unseen place; both show the objects; the ordinal target stays the first camera's."""
    band = CAMERA_VIEWS["side"].centre().band(2)
    assert math.tan(math.radians(band.fov) / 2) == pytest.approx(
        math.tan(math.radians(CAMERA_VIEWS["side"].centre().fov) / 2) / 2
    )
    e = make_world("row-real", camera_view="side", second_view="front")
    seen = set()
    for seed in range(3):
        obs, _ = e.reset(seed=seed)
        first, second = e.view_cameras
        assert first == e.view_camera.band(2) and second.eye != first.eye
        seen.add(second.eye)
        _, bodies = e.camera_image_and_bodies()
        for rows in (slice(0, 32), slice(32, 64)):
            assert np.isin(e._obj_ids, bodies[rows]).all(), "each camera sees the four objects"
        u = e.view_camera.project(np.c_[e.block_positions(), np.full(4, 0.05)], 64, 64)[:, 0]
        assert np.all(np.diff(u) > 0)
    assert len(seen) == 3  # the second camera is varied too
    uns = make_world("row-real", domain="unseen", camera_view="side", second_view="front")
    uns.reset(seed=0)
    assert uns.view_cameras[1] == CAMERA_VIEWS["front"].unseen().band(2)
    with pytest.raises(ValueError, match="second_view must differ"):
        make_world("row-real", camera_view="side", second_view="side")
    with pytest.raises(ValueError, match="camera_view 'top'"):
        make_world("row-real", second_view="top")
