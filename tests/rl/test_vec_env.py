"""ShardedVecEnv (the default VecEnv of training) against a DummyVecEnv of the same envs."""

from __future__ import annotations

import functools
from pathlib import Path

import numpy as np
import pytest
from stable_baselines3.common.vec_env import DummyVecEnv

from difvar.envs import make_env
from difvar.rl.vec import ShardedVecEnv, make_vec_env

EPISODE = 3  # steps per episode: a short run crosses several auto-resets


def _fns(wordset: Path, n: int) -> list:
    return [
        functools.partial(make_env, "row", sounds_dir=str(wordset), episode_length=EPISODE)
        for _ in range(n)
    ]


def _assert_same_obs(a: dict, b: dict) -> None:
    assert a.keys() == b.keys()
    for key in a:
        np.testing.assert_array_equal(a[key], b[key], err_msg=key)


@pytest.fixture()
def pair(wordset: Path):
    """Three Row envs as a ShardedVecEnv of two uneven shards (1 + 2) and as a DummyVecEnv."""
    sharded = ShardedVecEnv(_fns(wordset, 3), n_workers=2)
    dummy = DummyVecEnv(_fns(wordset, 3))
    for venv in (sharded, dummy):
        venv.seed(11)
    yield sharded, dummy
    sharded.close()
    dummy.close()


def test_steps_resets_and_terminal_observations_match_a_dummy_vec_env(pair) -> None:
    sharded, dummy = pair
    assert len(sharded.processes) == 2
    assert sharded.num_envs == dummy.num_envs == 3
    assert sharded.observation_space == dummy.observation_space
    _assert_same_obs(sharded.reset(), dummy.reset())
    assert [i["view_intent"] for i in sharded.reset_infos] == [
        i["view_intent"] for i in dummy.reset_infos
    ]
    rng = np.random.default_rng(0)
    dones_seen = 0
    for t in range(2 * EPISODE + 1):
        actions = rng.integers(5, size=3)
        obs_s, rew_s, done_s, infos_s = sharded.step(actions)
        obs_d, rew_d, done_d, infos_d = dummy.step(actions)
        _assert_same_obs(obs_s, obs_d)
        np.testing.assert_array_equal(rew_s, rew_d)
        np.testing.assert_array_equal(done_s, done_d)
        assert done_s.all() == ((t + 1) % EPISODE == 0)
        for i_s, i_d in zip(infos_s, infos_d, strict=True):
            assert i_s.keys() == i_d.keys()
            assert (i_s["view_intent"], i_s["goal"], i_s["t"]) == (
                i_d["view_intent"],
                i_d["goal"],
                i_d["t"],
            )
            np.testing.assert_array_equal(i_s["current_sound"], i_d["current_sound"])
            if "terminal_observation" in i_d:
                dones_seen += 1
                assert i_s["TimeLimit.truncated"] == i_d["TimeLimit.truncated"] is True
                _assert_same_obs(i_s["terminal_observation"], i_d["terminal_observation"])
    assert dones_seen == 2 * 3  # two auto-resets of each env
    # a reseeded reset starts the same episodes again in both
    sharded.seed(11)
    dummy.seed(11)
    _assert_same_obs(sharded.reset(), dummy.reset())


def test_attributes_and_methods_reach_the_right_env(pair) -> None:
    sharded, dummy = pair
    sharded.reset()
    dummy.reset()
    for venv in (sharded, dummy):
        venv.set_attr("goal_intent", 2, indices=[2])
    assert sharded.get_attr("goal_intent") == dummy.get_attr("goal_intent") == [None, None, 2]
    assert sharded.get_attr("goal", indices=[0, 2]) == dummy.get_attr("goal", indices=[0, 2])
    assert sharded.env_method("oracle_action") == dummy.env_method("oracle_action")
    obs_s, obs_d = sharded.env_method("reset", seed=4), dummy.env_method("reset", seed=4)
    for (o_s, i_s), (o_d, i_d) in zip(obs_s, obs_d, strict=True):
        _assert_same_obs(o_s, o_d)
        assert i_s["goal"] == i_d["goal"]
    assert [i["goal"] for _, i in obs_s][2] == 2
    assert sharded.env_is_wrapped(DummyVecEnv) == [False, False, False]
    images = sharded.get_images()
    assert len(images) == 3 and images[0].shape == (256, 256, 3)


def test_close_ends_the_workers(wordset: Path) -> None:
    venv = make_vec_env("row", 3, seed=0, kind="sharded", env_kwargs={"sounds_dir": str(wordset)})
    assert isinstance(venv, ShardedVecEnv)
    procs = list(venv.processes)
    assert all(p.is_alive() for p in procs)
    venv.step_async(np.zeros(3, dtype=int))  # closing while a step is in flight
    venv.close()
    assert venv.closed and not any(p.is_alive() for p in procs)
    assert all(p.exitcode == 0 for p in procs)
    venv.close()  # a second close is a no-op
