from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

from difvar.envs import GYM_IDS, make_env
from difvar.envs import home as H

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
    e = make_env("home", sounds=env_sounds, floor_plans=(201, 202, 203))
    yield e
    e.close()


def test_check_env(env: H.HomeEnv) -> None:
    check_env(env, skip_render_check=True)


def test_registered_with_gymnasium(env_sounds: str) -> None:
    e = gym.make(GYM_IDS["home"], sounds=env_sounds, domain="unseen")
    obs, _ = e.reset(seed=1)
    assert obs["image"].shape == (3, 64, 64) and obs["robot"].shape == (81,)
    e.close()


def test_observation_and_info(env: H.HomeEnv) -> None:
    obs, info = env.reset(seed=3)
    assert obs["image"].dtype == np.uint8 and obs["image"].shape == (3, 64, 64)
    assert obs["robot"].shape == (81,) and np.all(np.abs(obs["robot"]) <= 1)
    assert obs["sound"].any()
    assert set(info) >= {"intent", "goal", "sound", "is_success"}
    assert env.episode_length == 50 and env.action_space.n == 8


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
        env.reset(seed=seed, options={"intent": H.LAMP_ON})
        assert not env._on["lamp"]
        env.reset(seed=seed, options={"intent": H.TV_OFF})
        assert env._on["tv"]
        _, info = env.reset(seed=seed, options={"intent": H.FIND_PILLOW})
        assert "pillow" not in env.visible_objects() and not info["is_success"]
    env.reset(seed=0, options={"intent": H.LAMP_ON})
    if "lamp" not in env.visible_objects():
        env.step(H.TOGGLE_ON)
        assert not env._on["lamp"]


@pytest.mark.parametrize("domain", ["original", "unseen"])
def test_scripted_solver_succeeds_and_terminates(env_sounds: str, domain: str) -> None:
    e = make_env("home", sounds=env_sounds, domain=domain)
    successes = []
    for ep in range(10):
        e.reset(seed=300 + ep, options={"intent": ep % 5})
        info, terminated, truncated = {}, False, False
        while not (terminated or truncated):
            _, reward, terminated, truncated, info = e.step(e.oracle_action())
        assert terminated == info["is_success"]
        assert reward == 1.0 or not info["is_success"]
        successes.append(info["is_success"])
    e.close()
    assert np.mean(successes) >= 0.95


def test_sound_only_when_exactly_one_task_object_in_view(env: H.HomeEnv) -> None:
    rng = np.random.default_rng(0)
    counts = np.zeros(env.n_intents + 1, int)
    for k in range(120):
        if k % 20 == 0:
            env.reset(seed=k)
        _, info = env.exploration_step(rng)
        seen = env.visible_objects()
        counts[info["intent"]] += 1
        assert bool(info["sound"].any()) == (len(seen) == 1)
        if info["intent"] in (H.LAMP_ON, H.LAMP_OFF):
            assert seen == {"lamp"} and env._on["lamp"] == (info["intent"] == H.LAMP_ON)
        if info["intent"] == H.FIND_PILLOW:
            assert seen == {"pillow"}
    assert counts.min() >= 10, counts


def test_moves_rotations_and_local_grid(env: H.HomeEnv) -> None:
    env.reset(seed=4)
    pos, h = env._pos.copy(), env._heading
    env.step(H.ROTATE_LEFT)
    assert env._heading == (h + 1) % 8 and np.array_equal(env._pos, pos)
    env.step(H.ROTATE_RIGHT)
    env.step(H.MOVE_AHEAD)
    step = np.linalg.norm(env._pos - pos)
    assert step == pytest.approx(0.25) or step == 0.0
    grid = env.local_occupancy()
    turned = env.local_occupancy(heading=(env._heading + 4) % 8)
    np.testing.assert_array_equal(turned, grid[::-1, ::-1])
    assert grid[4, 4] == -1.0  # the agent stands on free floor
    _, info = env.reset(seed=4)
    noisy = env._robot_state().reshape(9, 9)
    assert np.mean(np.sign(noisy) == env.local_occupancy()) > 0.8


def test_bad_arguments(env_sounds: str, env: H.HomeEnv) -> None:
    env.reset(seed=0)
    with pytest.raises(ValueError, match="action"):
        env.step(8)
    with pytest.raises(ValueError, match="floor_plans"):
        make_env("home", sounds=env_sounds, floor_plans=(199,))


def test_collect_pairs(env_sounds: str, tmp_path: Path) -> None:
    from difvar.config import CollectConfig
    from difvar.pipeline import collect
    from difvar.representation import load_pairs

    path = collect(
        CollectConfig(env="home", sounds=env_sounds, n=40, steps_per_episode=10),
        tmp_path / "home.h5",
        progress=False,
    )
    data = load_pairs(path)
    assert len(data) == 40 and data.n_intents == 5 and (data.intents == 5).any()
