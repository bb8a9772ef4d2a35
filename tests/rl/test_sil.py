"""Self-imitation (difvar.rl.sil): the replay keeps good episodes with their returns; the PPO
variant cuts its rollouts into episodes, updates from the replay, and saves and resumes as
itself."""

from pathlib import Path

import numpy as np
import pytest
from rl_budgets import TINY_PPO, tiny_rl

from difvar.rl.sil import EpisodeReplay, SelfImitationPPO, ppo_class
from difvar.rl.train import intrinsic_env, make_ppo


def test_replay_keeps_good_episodes_with_discounted_returns_in_a_ring() -> None:
    replay = EpisodeReplay(capacity=5, gamma=0.5, min_return=1.0)
    obs = {"x": np.arange(3, dtype=np.float32)[:, None]}
    assert not replay.add_episode(obs, np.array([0, 1, 2]), np.array([0.0, 0.5, 0.0]))
    assert replay.size == 0
    assert replay.add_episode(obs, np.array([0, 1, 2]), np.array([0.0, 0.0, 4.0]))
    np.testing.assert_allclose(replay.returns[:3], [1.0, 2.0, 4.0])  # 4 * 0.5^k
    replay.add_episode(obs, np.array([3, 4, 5]), np.array([2.0, 0.0, 0.0]))
    assert replay.size == 5 and replay.episodes == 2  # the ring wrapped: 6 steps, 5 kept
    np.testing.assert_array_equal(replay.actions, [5, 1, 2, 3, 4])
    np.testing.assert_allclose(replay.returns[3:], [2.0, 0.0])
    assert replay.returns[0] == 0.0 and replay.obs["x"][0, 0] == 2.0
    batch, actions, returns = replay.sample(7, np.random.default_rng(0))
    assert batch["x"].shape == (7, 1) and actions.shape == returns.shape == (7,)


def test_self_imitation_ppo_replays_whole_episodes_and_resumes_as_itself(
    tiny_rep: Path, tmp_path: Path
) -> None:
    ppo = TINY_PPO.model_copy(
        update={"extractor": "features", "self_imitation": 1.0, "sil_min_return": -1e9}
    )
    cfg = tiny_rl(160, ppo=ppo)
    assert ppo_class(cfg.ppo) is SelfImitationPPO and ppo_class(TINY_PPO) is not SelfImitationPPO
    venv = intrinsic_env(cfg, tiny_rep)
    try:
        model = make_ppo(cfg, venv, tmp_path, "cpu")
        assert isinstance(model, SelfImitationPPO)
        model.learn(160)
        replay = model._replay
        # Row's episodes last 20 steps: 5 rollouts of 32 steps x 2 envs close 7 episodes or more
        assert replay.episodes >= 7 and replay.size == 20 * replay.episodes
        assert replay.obs.keys() == set(venv.observation_space.spaces)
        # every update after the replay held a batch took sil_batches steps
        assert model.sil_steps >= cfg.ppo.sil_batches
        model.save(tmp_path / "sil.zip")
        again = SelfImitationPPO.load(tmp_path / "sil.zip", env=venv, device="cpu")
        assert again.sil_coef == pytest.approx(1.0) and again._replay.size == 0
    finally:
        venv.close()
    # a run resumes as SelfImitationPPO, with the config's settings (not the saved ones)
    from difvar.methods import get_method

    run = tmp_path / "run"
    method = get_method("difvar-flat")
    method.train(cfg.model_copy(update={"steps": 64}), run, rep=tiny_rep, progress=False)
    later = cfg.model_copy(
        update={"steps": 128, "ppo": ppo.model_copy(update={"sil_min_return": 5.0})}
    )
    info = method.train(later, run, rep=tiny_rep, progress=False)
    assert info["steps"] >= 128
    venv = intrinsic_env(later, tiny_rep)
    try:
        from difvar.rl.ppo import POLICY_FILE

        resumed = SelfImitationPPO.load(run / POLICY_FILE, env=venv)  # as the resumed run saved it
        assert resumed.sil_min_return == 5.0 and resumed._replay.min_return == 5.0
    finally:
        venv.close()
