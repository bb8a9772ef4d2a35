from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

from difvar.envs import GYM_IDS, make_env
from difvar.envs import desk as D

# A tiny spoken corpus with 5 intents (the envs take the first M in order), built once per
# session in DIFVAR_DATA/sounds/ (shared with the other env test files).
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
    e = make_env("desk", sounds=env_sounds)
    yield e
    e.close()


def test_check_env(env: D.DeskEnv) -> None:
    check_env(env, skip_render_check=True)


def test_registered_with_gymnasium(env_sounds: str) -> None:
    e = gym.make(GYM_IDS["desk"], sounds=env_sounds, domain="unseen")
    obs, _ = e.reset(seed=1)
    assert obs["image"].shape == (3, 64, 64)
    e.close()


def test_observation_and_info(env: D.DeskEnv) -> None:
    obs, info = env.reset(seed=3)
    assert obs["image"].dtype == np.uint8 and obs["image"].shape == (3, 64, 64)
    assert obs["robot"].shape == (4,) and np.all(np.abs(obs["robot"]) <= 1)
    assert obs["sound"].shape == (100, 40) and obs["sound"].any()
    assert set(info) >= {"intent", "goal", "sound", "is_success"}
    assert env.episode_length == 100 and env.action_space.n == 9


def test_light_tasks_start_opposite_and_alarm_rings(env: D.DeskEnv) -> None:
    for seed in range(4):
        _, info = env.reset(seed=seed, options={"intent": D.INTENT_LIGHT_ON})
        assert not env.bulb_on and not env.muted and env.bulb_in_view()
        assert info["intent"] == D.INTENT_LIGHT_OFF  # the view shows the opposite of the goal
        _, info = env.reset(seed=seed, options={"intent": D.INTENT_LIGHT_OFF})
        assert env.bulb_on and not info["is_success"]
        assert info["intent"] == D.INTENT_LIGHT_ON


def _hide(env: D.DeskEnv, in_view, seed: int = 0) -> None:
    """Move the arm near the cabinet until ``in_view()`` is False."""
    rng = np.random.default_rng(seed)
    for _ in range(500):
        env._tip = env._free_start(rng, D.NEAR_CABINET_LO, D.WS_HI)
        env._sync(full=True)
        if not in_view():
            return
    pytest.fail("the arm never hid the part")


def test_view_intent_is_what_the_camera_shows(env_sounds: str) -> None:
    e = make_env("desk", sounds=env_sounds, domain="original")
    e.reset(seed=0, options={"intent": D.INTENT_MUTE})
    e._muted = True
    e._sync()
    assert e.led_in_view() and e._view_intent() == D.INTENT_MUTE
    _hide(e, e.led_in_view)  # the red LED hidden by the arm: the bulb decides
    assert e._view_intent() == (D.INTENT_LIGHT_ON if e.bulb_on else D.INTENT_LIGHT_OFF)
    e.close()
    e = make_env("desk", sounds=env_sounds, domain="unseen")
    e.reset(seed=0, options={"intent": D.INTENT_LIGHT_ON})
    _hide(e, e.bulb_in_view)  # bulb hidden, alarm ringing: nothing shown
    assert e._view_intent() == e.empty_intent
    e.close()


@pytest.mark.parametrize("domain", ["original", "unseen"])
def test_exploration_is_balanced_and_sounds_match(env_sounds: str, domain: str) -> None:
    e = make_env("desk", sounds=env_sounds, domain=domain)
    rng = np.random.default_rng(0)
    e.reset(seed=0)
    counts = np.zeros(e.n_intents + 1, int)
    clock_hidden = 0
    for _ in range(150):
        _, info = e.exploration_step(rng)
        counts[info["intent"]] += 1
        clock_hidden += not e.led_in_view()
        assert bool(info["sound"].any()) == (info["intent"] != e.empty_intent)
        assert info["intent"] == e._view_intent()
    e.close()
    assert counts[:4].min() >= 15, counts
    # The arm hides the bulb in the unseen layout only; the clock is hidden in both.
    assert counts[4] >= (10 if domain == "unseen" else 0), counts
    assert clock_hidden >= 3


def test_pressing_the_button_mutes_the_alarm(env: D.DeskEnv) -> None:
    env.reset(seed=5, options={"intent": D.INTENT_MUTE})
    bx, by = env.layout.button_xy
    env._tip = np.array([bx, by, 0.1])
    env._opening = 0.0
    info = {}
    for _ in range(5):
        _, reward, _, _, info = env.step(6)  # down
    assert env.muted and info["is_success"] and reward == 1.0
    assert info["intent"] == D.INTENT_MUTE


def test_pill_case_in_the_closed_drawer_needs_the_drawer_opened(env: D.DeskEnv) -> None:
    for seed in range(40):
        env.reset(seed=seed, options={"intent": D.INTENT_PICK})
        if env._case_parent == "drawer" and env._sliders["drawer"].q == 0.0:
            break
    else:
        pytest.fail("no episode with the pill case in the closed drawer")
    assert not env._case_accessible()
    # Straight down above the case: the desk top stops the fingers, closing grasps nothing.
    env._tip = np.array([*env._case_xyz[:2], 0.1])
    for _ in range(6):
        env.step(6)
    assert env.tip_position()[2] >= 0.0
    env.step(D.ACT_CLOSE)
    assert env._held is None
    # The scripted solver opens the drawer first.
    env.reset(seed=seed, options={"intent": D.INTENT_PICK})
    info = {}
    for _ in range(env.episode_length):
        _, _, _, _, info = env.step(env.oracle_action())
    assert info["is_success"] and env._sliders["drawer"].q > 0.1
    assert info["intent"] == D.INTENT_PICK


@pytest.mark.parametrize("domain", ["original", "unseen"])
def test_scripted_solver_succeeds(env_sounds: str, domain: str) -> None:
    e = make_env("desk", sounds=env_sounds, domain=domain)
    successes = []
    for ep in range(8):
        e.reset(seed=200 + ep, options={"intent": ep % 4})
        info = {}
        for t in range(e.episode_length):
            _, _, terminated, truncated, info = e.step(e.oracle_action())
            assert not terminated and truncated == (t == e.episode_length - 1)
        successes.append(info["is_success"])
    e.close()
    assert np.mean(successes) >= 0.95


def test_unseen_domain_moves_and_restyles_the_desk() -> None:
    a, b = D.LAYOUTS["original"], D.LAYOUTS["unseen"]
    for attr in ("drawer_y", "button_xy", "switch_y", "bulb_y", "clock_y"):
        assert getattr(a, attr) != getattr(b, attr), attr
    assert a.desk_rgba != b.desk_rgba and a.case_rgba != b.case_rgba
    assert a.case_size != b.case_size
    assert D.desk_urdf(a) != D.desk_urdf(b)


def test_seeding_is_deterministic(env_sounds: str) -> None:
    a, b = make_env("desk", sounds=env_sounds), make_env("desk", sounds=env_sounds)
    oa, _ = a.reset(seed=7)
    ob, _ = b.reset(seed=7)
    for act in (1, 3, 6, 8, 5):
        oa, *_ = a.step(act)
        ob, *_ = b.step(act)
    np.testing.assert_array_equal(oa["image"], ob["image"])
    np.testing.assert_array_equal(oa["robot"], ob["robot"])
    a.close()
    b.close()


def test_bad_action_and_domain(env: D.DeskEnv, env_sounds: str) -> None:
    env.reset(seed=0)
    with pytest.raises(ValueError, match="action"):
        env.step(9)
    with pytest.raises(ValueError, match="domain"):
        make_env("desk", sounds=env_sounds, domain="mars")


def test_collect_pairs(env_sounds: str, tmp_path: Path) -> None:
    from difvar.config import CollectConfig
    from difvar.pipeline import collect
    from difvar.representation import load_pairs

    path = collect(
        CollectConfig(env="desk", sounds=env_sounds, n=40, steps_per_episode=10),
        tmp_path / "desk.h5",
        progress=False,
    )
    data = load_pairs(path)
    assert len(data) == 40 and data.images.shape[1:] == (3, 64, 64)
    assert data.n_intents == 4 and len(np.unique(data.intents[~data.empty])) == 4
    assert (data.empty == (data.intents == 4)).all()


def test_some_episodes_start_near_a_task_object(env_sounds: str) -> None:
    """start_near_task: starts near a task object are a few solver moves from that task; the
    solver still succeeds from every start; the probability is checked."""

    def solver_steps(e: D.DeskEnv, limit: int = 60) -> int:
        for t in range(limit):
            _, _, _, _, info = e.step(e.oracle_action())
            if info["is_success"]:
                return t + 1
        return limit

    e = make_env("desk", sounds=env_sounds, start_near_task=0.0)
    free, near = [], []
    for ep in range(5):
        e.reset(seed=400 + ep, options={"intent": D.INTENT_MUTE})
        free.append(solver_steps(e))
        e.reset(seed=400 + ep, options={"intent": D.INTENT_MUTE})
        e._tip = e._start_near(D.INTENT_MUTE, np.random.default_rng(ep))
        e._sync(full=True)
        near.append(solver_steps(e))
    e.close()
    assert max(free) < 60 and max(near) <= 12
    assert np.mean(near) < np.mean(free)
    e = make_env("desk", sounds=env_sounds, start_near_task=1.0)
    for ep in range(4):
        e.reset(seed=500 + ep, options={"intent": ep % 4})
        assert solver_steps(e) < 60
    e.close()
    with pytest.raises(ValueError, match="start_near_task"):
        make_env("desk", sounds=env_sounds, start_near_task=1.5)
