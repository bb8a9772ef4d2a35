"""Policies saved under the earlier observation keys (``sound``, ``intent``) still load."""

from __future__ import annotations

from pathlib import Path

import gymnasium as gym
import numpy as np
import torch
from stable_baselines3 import PPO

from difvar.config import PPOConfig, RLConfig
from difvar.config_methods import TaskRLConfig
from difvar.methods.task_reward import AuxPPO, TaskObsVecEnv, make_aux_ppo, probe_env
from difvar.rl.compat import (
    RENAMED_OBS_KEYS,
    load_ppo,
    renamed_observation_space,
    saved_observation_space,
)
from difvar.rl.vec import make_vec_env

SHIPPED = Path(__file__).resolve().parents[2] / "checkpoints" / "row-wordset" / "policy.zip"
TINY = RLConfig(steps=64, n_envs=2, vec_env="dummy", ppo=PPOConfig(n_steps=32, batch_size=32))


def test_the_shipped_policy_loads_as_before() -> None:
    space = saved_observation_space(SHIPPED)
    assert set(space.spaces) == {"image", "robot", "v_goal", "v_image"}
    assert renamed_observation_space(space) is space
    before, after = PPO.load(SHIPPED, device="cpu"), load_ppo(PPO, SHIPPED, device="cpu")
    assert after.observation_space == before.observation_space
    space.seed(0)
    obs = {k: np.stack([v] * 3) for k, v in space.sample().items()}
    np.testing.assert_array_equal(
        after.predict(obs, deterministic=True)[0], before.predict(obs, deterministic=True)[0]
    )


def test_a_task_reward_policy_saved_under_the_old_keys_loads_under_the_new(
    wordset: Path, tmp_path: Path
) -> None:
    kwargs = {"sounds": "wordset", "domain": "original"}
    facts = probe_env("row", kwargs)
    venv = TaskObsVecEnv(
        make_vec_env("row", 2, 0, "dummy", kwargs),
        facts.n_intents,
        facts.labeler,
        sound=True,
        intent_fn=facts.labeler,  # both keys: the goal MFCC (E2E) and the goal intent (Oracle)
    )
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
    assert {"goal_sound", "goal_intent"} <= set(model.observation_space.spaces)
    obs = venv.reset()
    expected = model.predict(obs, deterministic=True)[0]
    new_space = model.observation_space
    old_names = {new: old for old, new in RENAMED_OBS_KEYS.items()}
    model.observation_space = gym.spaces.Dict(
        {old_names.get(k, k): v for k, v in new_space.spaces.items()}
    )
    model.save(tmp_path / "old.zip")  # as an earlier difvar wrote it
    assert {"sound", "intent"} <= set(saved_observation_space(tmp_path / "old.zip").spaces)
    loaded = load_ppo(AuxPPO, tmp_path / "old.zip", device="cpu")
    assert loaded.observation_space == new_space
    for name, weight in model.policy.state_dict().items():
        torch.testing.assert_close(loaded.policy.state_dict()[name], weight)
    np.testing.assert_array_equal(loaded.predict(obs, deterministic=True)[0], expected)
    # with today's env (the spaces are checked), e.g. to resume its training
    resumed = load_ppo(AuxPPO, tmp_path / "old.zip", env=venv, device="cpu")
    assert resumed.observation_space == venv.observation_space
    venv.close()
