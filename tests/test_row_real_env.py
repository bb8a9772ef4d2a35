import math
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

from difvar.envs import GYM_IDS, make_env
from difvar.envs import row_real as R

# A tiny spoken corpus with 5 intents, built once per session in DIFVAR_DATA/sounds/ (shared
# with the other env test files).
ENV_SOUNDS = "env-test-sounds"
ENV_INTENTS = ("lamp on", "lamp off", "tv on", "tv off", "pillow")


@pytest.fixture(scope="session")
def env_sounds(data_root: Path) -> str:
    from difvar.audio.corpora import SpeechCorpusSpec, build_speech_corpus

    out = data_root / "sounds" / ENV_SOUNDS
    if not (out / "manifest.csv").is_file():
        spec = SpeechCorpusSpec(
            name=ENV_SOUNDS, intents=ENV_INTENTS, phrases={i: (i,) for i in ENV_INTENTS}
        )
        build_speech_corpus(spec, out, n_espeak=3, takes=1, jobs=1, progress=False)
    return ENV_SOUNDS


@pytest.fixture()
def env(env_sounds: str):
    e = make_env("row-real", sounds=env_sounds)
    yield e
    e.close()


def test_check_env(env: R.RowRealEnv) -> None:
    check_env(env, skip_render_check=True)


def test_registered_with_gymnasium(env_sounds: str) -> None:
    e = gym.make(GYM_IDS["row-real"], sounds=env_sounds, domain="unseen")
    obs, _ = e.reset(seed=1)
    assert obs["image"].shape == (3, 64, 64) and obs["robot"].shape == (3,)
    e.close()


def test_objects_are_ordered_left_to_right_in_the_image(env: R.RowRealEnv) -> None:
    for seed in range(6):
        env.reset(seed=seed)
        pts = np.c_[env.block_positions(), np.full(4, 0.05)]
        u = env._current_camera().project(pts, 64, 64)[:, 0]
        assert np.all(np.diff(u) > 0)
        assert sorted(env.object_names()) == sorted(o.name for o in R.OBJECTS)


def test_each_object_has_its_own_pregrasp_pose(env: R.RowRealEnv) -> None:
    env.reset(seed=0)
    names = [o.name for o in R.OBJECTS]
    for k, name in enumerate(names):
        center = env._blocks[k]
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
        xy = env._blocks[k] + rng.uniform(-0.03, 0.03, 2)
        env._yaw_index = int(rng.integers(2))
        env._move_tip(xy)
        predicted = env.grasp_would_lift()
        env._grasp()
        agree += predicted == env._lifted
        lifted += env._lifted is not None
    assert agree == trials and 0 < lifted < trials


@pytest.mark.parametrize("domain", ["original", "unseen"])
def test_scripted_solver_lifts_the_target(env_sounds: str, domain: str) -> None:
    e = make_env("row-real", sounds=env_sounds, domain=domain)
    successes = []
    for ep in range(8):
        e.reset(seed=400 + ep, options={"intent": ep % 4})
        info = {}
        for t in range(e.episode_length):
            _, _, terminated, truncated, info = e.step(e.oracle_action())
            assert not terminated and truncated == (t == e.episode_length - 1)
            if t < e.episode_length - 1:
                assert not info["is_success"]  # the grasp happens at the end
        successes.append(info["is_success"])
        assert info["intent"] == ep % 4 or not info["is_success"]
    e.close()
    assert np.mean(successes) >= 0.95


def test_domain_randomization_and_the_unseen_shift(env_sounds: str) -> None:
    orig = make_env("row-real", sounds=env_sounds)
    cams, spacings = [], []
    for seed in range(5):
        orig.reset(seed=seed)
        cam = orig._current_camera()
        assert R.FOV_RANGE[0] <= cam.fov <= R.FOV_RANGE[1]
        cams.append(cam.eye)
        ys = np.sort(orig._blocks[:, 1])
        spacings.append(np.diff(ys))
    assert len(set(cams)) == 5
    assert np.all(np.concatenate(spacings) <= R.SPACING_RANGE[1] + 1e-9)
    uns = make_env("row-real", sounds=env_sounds, domain="unseen")
    uns.reset(seed=0)
    cam = uns._current_camera()
    assert not R.FOV_RANGE[0] <= cam.fov <= R.FOV_RANGE[1]
    assert np.any(np.abs(np.array(cam.eye) - R.BASE_EYE) > R.EYE_JITTER)
    assert np.diff(np.sort(uns._blocks[:, 1])).min() > R.SPACING_RANGE[1]
    assert not set(orig.bank.speakers) & set(uns.bank.speakers)
    orig.close()
    uns.close()


def test_exploration_is_balanced_and_sounds_match(env: R.RowRealEnv) -> None:
    rng = np.random.default_rng(0)
    counts = np.zeros(env.n_intents + 1, int)
    for k in range(100):
        if k % 10 == 0:
            env.reset(seed=k)
        _, info = env.exploration_step(rng)
        counts[info["intent"]] += 1
        assert bool(info["sound"].any()) == (info["intent"] != env.empty_intent)
    assert counts.min() >= 10, counts


def test_bad_action(env: R.RowRealEnv) -> None:
    env.reset(seed=0)
    with pytest.raises(ValueError, match="action"):
        env.step(6)
    env.step(R.ACT_ROTATE)
    assert env.yaw in (0.0, math.pi / 2)


def test_collect_pairs(env_sounds: str, tmp_path: Path) -> None:
    from difvar.config import CollectConfig
    from difvar.pipeline import collect
    from difvar.representation import load_pairs

    path = collect(
        CollectConfig(env="row-real", sounds=env_sounds, n=40, steps_per_episode=10),
        tmp_path / "rr.h5",
        progress=False,
    )
    data = load_pairs(path)
    assert len(data) == 40 and data.n_intents == 4 and (data.intents == 4).any()
