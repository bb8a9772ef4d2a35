"""Checks every world passes (parametrized over row, desk, home and row-real by ``world``)."""

from __future__ import annotations

import hashlib
import json
import os
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

from difvar.envs import GYM_IDS
from difvar.utils import atomic_path

# A short trajectory per world and domain (see ``record_trajectory``), pinned in two parts:
# - what is discrete (labels, which clips were drawn, terminated/truncated, the final RNG
#   state) as a sha256 digest (first 16 hex digits), which must match exactly;
# - what is floating point (robot states, rewards, each camera image as 8x8-pixel block means)
#   in ``REFERENCE``, which must match within the tolerances below. Exact hashes of them,
#   recorded on an earlier machine, failed for Row, Desk and Row-real on CI's AMD EPYC machines
#   at unchanged code (Home, whose robot is placed, not simulated, held): float results of
#   simulation and rendering are not the same bits on every CPU. A refactor that changes a
#   world still moves these.
# Rerecord (after a deliberate change of a world, saying why in the commit):
#   DIFVAR_RECORD_TRAJECTORIES=1 pytest tests/envs/test_worlds.py -k pinned
# History of the digests: home/original changed when Home's episodes stopped ending at
# success; desk/* when Desk began to start along the solver's path; all when the floating
# point parts moved out of the digest into ``REFERENCE`` (session 19).
PINNED = {
    "row/original": "6fa1657df2468eb8",
    "row/unseen": "3bc53596a443dcc0",
    "desk/original": "ae88b7f318af9f24",
    "desk/unseen": "93d8be585e4724b1",
    "home/original": "137b9c8fe65df9f2",
    "home/unseen": "c642105f4babeb8a",
    "row-real/original": "b032dadf17033613",
    "row-real/unseen": "b8040bd6afa9cfe8",
}
REFERENCE = Path(__file__).parent / "data" / "trajectories.npz"
IMAGE_BLOCK = 8  # pixels per side of the blocks whose mean intensity is pinned
# How far a frame's block means may move (intensity levels of 255). Rounding between CPUs flips
# a few pixels on an edge: few blocks move, and none by more than half a block of pixels at full
# contrast. A changed world moves many blocks a little (a colour) or some blocks far (a pose).
BLOCK_MOVED = 0.5  # levels: a block "moved"
IMAGE_MOVED_SHARE = 0.05  # of a frame's 3 x 8 x 8 blocks, at most this share may move
IMAGE_MAX_ATOL = 32.0  # levels: no block may move more
ROBOT_ATOL = 1e-3  # robot state units (m, rad, gripper opening) a state may move
REWARD_ATOL = 1e-4


def _blocks(image: np.ndarray) -> np.ndarray:
    """``(3, 64, 64)`` uint8 -> ``(3, 8, 8)`` float32 block means."""
    c, h, w = image.shape
    b = IMAGE_BLOCK
    return image.reshape(c, h // b, b, w // b, b).mean(axis=(2, 4)).astype(np.float32)


def record_trajectory(env, clip_index) -> tuple[str, dict[str, np.ndarray]]:
    """Three resets (intent 0, a drawn one, the last), 10 steps each (solver and random moves
    alternating) and 3 exploration steps after each: the digest of its discrete part and its
    floating point arrays ``images (n, 3, 8, 8)``, ``robot (n, robot_dim)``, ``reward (n,)``
    (NaN where an observation came from a reset or an exploration step)."""
    h = hashlib.sha256()
    images: list[np.ndarray] = []
    robot: list[np.ndarray] = []
    rewards: list[float] = []

    def feed(obs, info, outcome=None) -> None:
        goal = clip_index(env.goal_bank, obs["goal_sound"])
        current = clip_index(env.bank, info["current_sound"])
        names = tuple(
            None if k is None else b.paths[k]
            for k, b in ((goal, env.goal_bank), (current, env.bank))
        )
        images.append(_blocks(np.asarray(obs["image"])))
        robot.append(np.asarray(obs["robot"], np.float32))
        rewards.append(np.nan if outcome is None else float(outcome[0]))
        labels = (int(info["view_intent"]), int(info["goal"]), bool(info["is_success"]))
        ends = None if outcome is None else outcome[1:]
        h.update(repr((*labels, *(n or "silence" for n in names), ends)).encode())

    env.action_space.seed(0)
    rng = np.random.default_rng(0)
    for ep, intent in enumerate((0, None, env.n_intents - 1)):
        obs, info = env.reset(seed=10 + ep, options=None if intent is None else {"goal": intent})
        feed(obs, info)
        for t in range(10):
            a = env.oracle_action() if t % 2 == 0 else env.action_space.sample()
            obs, reward, terminated, truncated, info = env.step(a)
            feed(obs, info, (reward, terminated, truncated))
        for _ in range(3):
            feed(*env.exploration_step(rng))
    h.update(json.dumps(env.np_random.bit_generator.state, sort_keys=True).encode())
    arrays = {"images": np.stack(images), "robot": np.stack(robot), "reward": np.array(rewards)}
    return h.hexdigest()[:16], arrays


def _record(key: str, arrays: dict[str, np.ndarray]) -> None:
    """Adds ``key``'s arrays to ``REFERENCE`` (atomically, keeping the other worlds')."""
    kept = dict(np.load(REFERENCE)) if REFERENCE.is_file() else {}
    kept.update({f"{key}:{name}": a for name, a in arrays.items()})
    with atomic_path(REFERENCE) as tmp:
        np.savez_compressed(tmp, **kept)


@pytest.mark.parametrize("domain", ["original", "unseen"])
def test_trajectories_are_pinned(world, domain: str, make_world, clip_index) -> None:
    key = f"{world.name}/{domain}"
    digest, arrays = record_trajectory(make_world(world.name, domain=domain), clip_index)
    if os.environ.get("DIFVAR_RECORD_TRAJECTORIES") == "1":
        _record(key, arrays)
        pytest.skip(f"recorded {key}: digest {digest}")
    assert digest == PINNED[key], "labels, clips or episode ends changed"
    with np.load(REFERENCE) as ref:
        images, robot, reward = (ref[f"{key}:{n}"] for n in ("images", "robot", "reward"))
    assert arrays["images"].shape == images.shape
    moved = np.abs(arrays["images"] - images).reshape(len(images), -1)
    share = (moved > BLOCK_MOVED).mean(axis=1).max()
    assert share <= IMAGE_MOVED_SHARE, f"{share:.0%} of a camera image's blocks moved"
    assert moved.max() <= IMAGE_MAX_ATOL, f"a camera image block moved {moved.max():.1f} levels"
    np.testing.assert_allclose(arrays["robot"], robot, rtol=0, atol=ROBOT_ATOL)
    np.testing.assert_allclose(arrays["reward"], reward, rtol=0, atol=REWARD_ATOL)


def test_check_env(world, make_world) -> None:
    check_env(make_world(world.name, **world.kwargs), skip_render_check=True)


def test_registered_with_gymnasium(world, env_sounds: str) -> None:
    e = gym.make(GYM_IDS[world.name], sounds=env_sounds, domain="unseen")
    obs, _ = e.reset(seed=1)
    assert obs["image"].shape == (3, 64, 64) and obs["robot"].shape == (world.robot_dim,)
    e.close()


def test_observation_and_info(world, make_world, clip_index) -> None:
    env = make_world(world.name, **world.kwargs)
    assert env.episode_length == world.episode_length
    assert env.action_space.n == world.n_actions
    for seed in range(3):
        obs, info = env.reset(seed=seed)
        assert obs["image"].dtype == np.uint8 and obs["image"].shape == (3, 64, 64)
        np.testing.assert_array_equal(obs["image"], env.camera_image())
        image, bodies = env.camera_image_and_bodies()  # one render, the same view
        np.testing.assert_array_equal(image, obs["image"])
        c = env.client
        ids = {-1, *(c.getBodyUniqueId(i) for i in range(c.getNumBodies()))}
        assert bodies.shape == (64, 64) and set(np.unique(bodies).tolist()) <= ids
        assert obs["robot"].dtype == np.float32 and obs["robot"].shape == (world.robot_dim,)
        if world.robot_state is not None:
            np.testing.assert_allclose(obs["robot"], world.robot_state(env), atol=1e-6)
        assert set(info) >= {"view_intent", "goal", "current_sound", "is_success", "t"}
        assert info["goal"] == env.goal and info["t"] == 0
        # the goal command is a clip of the goal intent, never silence
        goal_clip = clip_index(env.goal_bank, obs["goal_sound"])
        assert goal_clip is not None and env.goal_bank.labels[goal_clip] == env.goal
        np.testing.assert_array_equal(obs["goal_sound"], env.goal_sound)
        assert info["view_intent"] == env.view_intent()
        current = clip_index(env.bank, info["current_sound"])
        if info["view_intent"] == env.empty_intent:
            assert current is None
        else:
            assert env.bank.labels[current] == info["view_intent"]


def test_goal_sound_stays_for_the_episode(world, make_world) -> None:
    env = make_world(world.name, **world.kwargs)
    env.action_space.seed(0)
    obs, _ = env.reset(seed=5)
    goal_sound = obs["goal_sound"].copy()
    for t in range(1, 6):
        obs, *_, info = env.step(env.action_space.sample())
        np.testing.assert_array_equal(obs["goal_sound"], goal_sound)
        assert info["t"] == t


def test_exploration_labels_are_the_views_and_sounds_match(world, make_world, clip_index) -> None:
    env = make_world(world.name, **world.kwargs)
    rng = np.random.default_rng(0)
    counts = np.zeros(env.n_intents + 1, int)
    for k in range(60):
        if k % 20 == 0:
            env.reset(seed=k)
        _, info = env.exploration_step(rng)
        intent = info["view_intent"]
        counts[intent] += 1
        assert intent == env.view_intent()
        current = clip_index(env.bank, info["current_sound"])
        assert (current is None) == (intent == env.empty_intent)
        assert current is None or env.bank.labels[current] == intent
    assert counts[: env.n_intents].min() >= 3, counts
    assert counts[-1] >= (3 if world.explores_empty else 0), counts


def test_bad_action_and_domain(world, make_world) -> None:
    env = make_world(world.name, **world.kwargs)
    env.reset(seed=0)
    with pytest.raises(ValueError, match="action"):
        env.step(world.n_actions)
    with pytest.raises(ValueError, match="domain"):
        make_world(world.name, domain="mars")


def test_action_feedback_ends_the_robot_state(world, make_world) -> None:
    """``action_feedback``: M_t gains one last value, 0 after a reset, -1 after an action that
    did nothing (Row, Desk and Row-real: action 0, "stay"), +1 after one that moved the robot;
    the rest of M_t is the world's own."""
    plain = make_world(world.name, **world.kwargs)
    env = make_world(world.name, action_feedback=True, **world.kwargs)
    assert env.observation_space["robot"].shape == (world.robot_dim + 1,)
    obs, _ = env.reset(seed=3)
    np.testing.assert_array_equal(obs["robot"][:-1], plain.reset(seed=3)[0]["robot"])
    assert obs["robot"][-1] == 0.0
    if world.robot_state is None:  # Home: tested with its walls in test_home_env.py
        return
    assert env.step(0)[0]["robot"][-1] == -1.0
    for action in range(1, world.n_actions):
        before = world.robot_state(env)
        obs = env.step(action)[0]
        if not np.allclose(world.robot_state(env), before):
            assert obs["robot"][-1] == 1.0
            break
    else:
        pytest.fail("no action moved the robot")
    env.reset(seed=4)
    assert env.robot_state()[-1] == 0.0


def test_seeding_is_deterministic(world, make_world) -> None:
    a, b = make_world(world.name, **world.kwargs), make_world(world.name, **world.kwargs)
    oa, ia = a.reset(seed=7)
    ob, ib = b.reset(seed=7)
    for act in (1, 3, 2, 4, 1):
        oa, ra, *_, ia = a.step(act)
        ob, rb, *_, ib = b.step(act)
        assert ra == rb
    for key in oa:
        np.testing.assert_array_equal(oa[key], ob[key])
    np.testing.assert_array_equal(ia["current_sound"], ib["current_sound"])
    assert (ia["view_intent"], ia["goal"]) == (ib["view_intent"], ib["goal"])


@pytest.mark.parametrize("domain", ["original", "unseen"])
def test_scripted_solver_succeeds(world, domain: str, make_world) -> None:
    env = make_world(world.name, domain=domain)
    for ep in range(world.solver_episodes):
        env.reset(seed=200 + ep, options={"goal": ep % env.n_intents})
        terminated = truncated = False
        t, reward, info = 0, 0.0, {}
        while not (terminated or truncated):
            _, reward, terminated, truncated, info = env.step(env.oracle_action())
            t += 1
            if world.succeeds_at_end and not truncated:
                assert not info["is_success"]
        assert info["is_success"], f"episode {ep} (intent {ep % env.n_intents})"
        if world.shows_success:
            assert info["view_intent"] == env.goal  # the view shows the goal reached
        assert reward == 1.0  # the task reward's success value
        assert truncated and not terminated and t == env.episode_length


def test_collect_pairs(world, env_sounds: str, tmp_path: Path) -> None:
    from difvar.config import CollectConfig
    from difvar.envs import env_class
    from difvar.pipeline import collect
    from difvar.representation import load_pairs

    path = collect(
        CollectConfig(env=world.name, sounds=env_sounds, n=40, steps_per_episode=10),
        tmp_path / "pairs.h5",
        progress=False,
    )
    data = load_pairs(path)
    m = len(env_class(world.name).intent_names)
    assert len(data) == 40 and data.images.shape[1:] == (3, 64, 64)
    assert data.n_intents == m
    assert (data.empty == (data.intents == m)).all()
    assert data.empty.any() or not world.explores_empty
    assert len(np.unique(data.intents[~data.empty])) >= m - 1
