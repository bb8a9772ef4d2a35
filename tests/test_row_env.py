from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

from difvar.envs import GYM_IDS, make_env
from difvar.envs.row import RowEnv


@pytest.fixture()
def env(wordset: Path):
    e = make_env("row")
    yield e
    e.close()


def test_check_env(env: RowEnv) -> None:
    check_env(env, skip_render_check=True)


def test_registered_with_gymnasium(wordset: Path) -> None:
    e = gym.make(GYM_IDS["row"])
    obs, _ = e.reset(seed=1)
    assert obs["image"].shape == (3, 64, 64)
    e.close()


def test_observation_and_info(env: RowEnv) -> None:
    obs, info = env.reset(seed=3)
    assert obs["image"].dtype == np.uint8 and obs["image"].shape == (3, 64, 64)
    assert obs["robot"].shape == (2,) and np.all(np.abs(obs["robot"]) <= 1)
    assert obs["sound"].shape == (100, 40) and obs["sound"].any(), "the goal sound is never silence"
    assert set(info) >= {"intent", "goal", "sound", "is_success"}


def test_sound_trigger_matches_view_intent(env: RowEnv) -> None:
    rng = np.random.default_rng(0)
    env.reset(seed=0)
    seen = set()
    for _ in range(200):
        _, info = env.exploration_step(rng)
        seen.add(info["intent"])
        assert bool(info["sound"].any()) == (info["intent"] != env.empty_intent)
    assert seen == {0, 1, 2, 3, 4}


def test_blocks_are_ordered_left_to_right_in_the_image(env: RowEnv) -> None:
    for seed in range(5):
        env.reset(seed=seed)
        from difvar.envs.row import BLOCK_SIZE

        pts = np.c_[env.block_positions(), np.full(4, BLOCK_SIZE / 2)]
        u = env.camera.project(pts, 64, 64)[:, 0]
        assert np.all(np.diff(u) > 0)


def test_episode_truncates_and_oracle_succeeds(env: RowEnv) -> None:
    successes = []
    for ep in range(12):
        env.reset(seed=100 + ep, options={"intent": ep % 4})
        for t in range(env.episode_length):
            _, reward, terminated, truncated, info = env.step(env.oracle_action())
            assert not terminated
            assert truncated == (t == env.episode_length - 1)
        successes.append(info["is_success"])
        assert reward == 1.0 or not info["is_success"]
    assert np.mean(successes) >= 0.95


def test_seeding_is_deterministic(wordset: Path) -> None:
    a, b = make_env("row"), make_env("row")
    oa, _ = a.reset(seed=7)
    ob, _ = b.reset(seed=7)
    for _ in range(5):
        act = 3
        oa, *_ = a.step(act)
        ob, *_ = b.step(act)
    np.testing.assert_array_equal(oa["image"], ob["image"])
    np.testing.assert_array_equal(oa["sound"], ob["sound"])
    a.close()
    b.close()


def test_bad_action_and_domain(env: RowEnv, wordset: Path) -> None:
    env.reset(seed=0)
    with pytest.raises(ValueError, match="action"):
        env.step(9)
    with pytest.raises(ValueError, match="domain"):
        make_env("row", domain="mars")


def test_unseen_domain_uses_unseen_speakers(wordset: Path) -> None:
    orig, uns = make_env("row"), make_env("row", domain="unseen")
    assert orig.bank.split == "train" and uns.bank.split == "unseen"
    assert not set(orig.bank.speakers) & set(uns.bank.speakers)
    orig.close()
    uns.close()


def test_gripper_stays_on_the_lattice_through_the_block_centres(env: RowEnv) -> None:
    """Every reachable cell is exactly above a block or >= 5.5 cm from every block."""
    rng = np.random.default_rng(0)
    for ep in range(3):
        env.reset(seed=ep)
        origin, step = env.block_positions()[0], env.action_step
        np.testing.assert_allclose(step, [0.055, 0.11])
        for _ in range(40):  # random moves, many of them against the workspace edge
            env.step(int(rng.integers(5)))
            cells = (env._tip - origin) / step
            np.testing.assert_allclose(cells, np.round(cells), atol=1e-6)
        # every block centre is a lattice point, so the gripper can be exactly above it
        d = np.linalg.norm(env.block_positions() - env._tip, axis=1)
        assert np.all((d < 1e-6) | (d > step.min() - 1e-6))


def test_a_move_out_of_the_workspace_is_a_no_op(env: RowEnv) -> None:
    env.reset(seed=0)
    for _ in range(20):  # -x until the edge
        env.step(2)
    edge = env._tip.copy()
    env.step(2)
    np.testing.assert_allclose(env._tip, edge)
    env.step(1)
    np.testing.assert_allclose(env._tip, edge + [env.action_step[0], 0.0])


def test_place_and_voices_are_separate_choices(wordset) -> None:
    """domain picks the place, voices the speakers; voices default to the domain's own."""
    from difvar.envs import default_voices, make_env

    assert default_voices("original") == "train" and default_voices("unseen") == "unseen"
    banks = {}
    for domain, voices in [("original", None), ("original", "unseen"), ("unseen", "train")]:
        env = make_env("row", domain=domain, voices=voices)
        banks[(domain, voices)] = env.bank
        assert env.voices == (voices or default_voices(domain))
        env.close()
    train = make_env("row", domain="original").bank
    unseen = make_env("row", domain="unseen").bank
    assert banks[("original", None)] is train
    assert banks[("original", "unseen")] is unseen  # Table 1: original place, unseen voices
    assert banks[("unseen", "train")] is train
    assert train.split == "train" and unseen.split == "unseen"
    assert not set(train.speakers) & set(unseen.speakers)
    import pytest

    with pytest.raises(ValueError, match="voices"):
        make_env("row", voices="nobody")
