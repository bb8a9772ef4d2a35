"""The served robot's policies: each kind of policy acts through ``difvar.serve.robot`` as it
acts in its training env (h^I features, memory of views and actions, the last action's
effect, the tried-action mask, a hearing that knows words).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from serve_helpers import CHECKPOINT, corpus_clip, http, running_server


def test_a_features_policy_acts_as_sb3_predicts(wordset: Path) -> None:
    """A run whose policy reads Dif-VAR's h^I (the shipped ``row-wordset-levers``) acts, traced,
    exactly as SB3's predict on the observation its training env built."""
    import torch

    from difvar.audio.features import DEFAULT_MFCC, mfcc
    from difvar.serve.robot import ActNet, Robot, World
    from difvar.serve.settings import ServeConfig
    from difvar.serve.uploads import decode_audio

    robot = Robot(CHECKPOINT.parent / "row-wordset-levers" / "policy")
    assert robot.cfg.ppo.extractor == "features" and not isinstance(robot.net, ActNet)
    clip = corpus_clip(wordset, "one").read_bytes()
    v, _, _ = robot.goal(mfcc(decode_audio(clip, DEFAULT_MFCC, ServeConfig())))
    world = World(robot.cfg, "unseen", seed=5)
    try:
        for _ in range(6):
            img, state = world.view(), world.obs["robot"]
            act = robot.act(img, state, v)
            with torch.inference_mode():
                h, v_img = robot.rep.embed_images_with_features(torch.as_tensor(img[None]))
            obs = {"h_image": h.numpy(), "robot": state[None], "v_image": v_img.numpy()}
            obs["v_goal"] = v[None]
            assert act.action == int(robot.ppo.predict(obs, deterministic=True)[0][0])
            assert act.similarity == pytest.approx(float(v_img[0].numpy() @ v), abs=1e-4)
            world.step(act.action)
    finally:
        world.close()


@pytest.mark.parametrize(
    ("frames", "past_actions", "features"),
    [(3, 0, "hidden"), (1, 4, "hidden"), (2, 2, "hidden"), (2, 1, "map")],
)
def test_a_policy_with_memory_acts_as_in_its_env(
    tiny_rep: Path, tmp_path: Path, frames: int, past_actions: int, features: str
) -> None:
    """frame_stack = f, action_memory = a: the robot's memory of an episode gives the
    observation the training env gives (its last f views, its last a actions), so the served
    action is SB3's predict on the env's observation; also for a policy that reads Dif-VAR's
    convolution map (``image_features="map"``)."""
    import torch

    from difvar.config import PPOConfig, RLConfig
    from difvar.methods import get_method
    from difvar.representation import load_representation
    from difvar.rl import IntrinsicRewardVecEnv, make_vec_env
    from difvar.serve.robot import ActNet, Robot

    ppo = PPOConfig(
        extractor="features",
        frame_stack=frames,
        action_memory=past_actions,
        image_features=features,
        n_steps=32,
        batch_size=32,
        n_epochs=1,
    )
    cfg = RLConfig(steps=64, n_envs=2, vec_env="dummy", ppo=ppo)
    get_method("difvar-flat").train(cfg, tmp_path / "run", rep=tiny_rep, progress=False)
    robot = Robot(tmp_path / "run")
    assert (robot.frames, robot.past_actions) == (frames, past_actions)
    assert not isinstance(robot.net, ActNet)
    with pytest.raises(ValueError, match=f"remembers {frames} views and {past_actions} actions"):
        robot.act(np.zeros((3, 64, 64), np.uint8), np.zeros(robot.robot_dim, np.float32), None)
    venv = make_vec_env("row", 1, seed=7, kind="dummy")
    env = IntrinsicRewardVecEnv(
        venv,
        load_representation(tiny_rep),
        "ic+",
        image_features=True,
        features=features,
        history=frames,
        actions=past_actions,
    )
    obs, memory = env.reset(), robot.new_memory()
    assert robot.remembers
    try:
        for _ in range(6):
            image = venv.envs[0].camera_image()
            if past_actions:
                np.testing.assert_array_equal(memory.actions.one_hot(), obs["past_actions"])
            else:
                assert "past_actions" not in obs and memory.actions.one_hot().shape == (1, 0)
            act = robot.act(image, obs["robot"][0], obs["v_goal"][0], memory)
            if memory.views is not None:
                np.testing.assert_allclose(memory.views.h.reshape(1, -1), obs["h_image"], atol=1e-5)
            with torch.inference_mode():
                want = int(robot.ppo.predict(obs, deterministic=True)[0][0])
            assert act.action == want
            obs, _, _, _ = env.step(np.array([act.action]))
    finally:
        env.close()


def test_a_feedback_policy_reads_the_reported_effect_and_the_mask_skips_failed_actions(
    tiny_rep: Path, tmp_path: Path
) -> None:
    """A run trained with ``action_feedback`` acts, from the robot's own state and the effect it
    reports, as SB3's predict on its training env's observation; with the mask, an action the
    robot reported did nothing is not answered again until something changes."""
    import torch

    from difvar.config import PPOConfig, RLConfig
    from difvar.methods import get_method
    from difvar.representation import load_representation
    from difvar.rl import IntrinsicRewardVecEnv, make_vec_env
    from difvar.serve.robot import Robot

    ppo = PPOConfig(extractor="features", n_steps=32, batch_size=32, n_epochs=1)
    kwargs = {"action_feedback": True}
    cfg = RLConfig(steps=64, n_envs=2, vec_env="dummy", ppo=ppo, env_kwargs=kwargs)
    get_method("difvar-flat").train(cfg, tmp_path / "run", rep=tiny_rep, progress=False)
    plain = Robot(tmp_path / "run", mask_failed_actions=False)
    assert plain.reads_effect and plain.robot_dim == 2
    venv = make_vec_env("row", 1, seed=7, kind="dummy", env_kwargs=kwargs)
    env = IntrinsicRewardVecEnv(venv, load_representation(tiny_rep), "ic+", image_features=True)
    obs, memory, effect, seen = env.reset(), plain.new_memory(), 0.0, set()
    script = [1, 0, 2, 0, 3, 4, 0, 1]  # the env steps moves and stays (a tiny policy may not)
    try:
        for step in script:
            image = venv.envs[0].camera_image()
            state = obs["robot"][0]
            assert state[-1] == effect  # the env's M_t ends with the effect the robot reports
            act = plain.act(image, state[:-1], obs["v_goal"][0], memory, effect)
            with torch.inference_mode():
                assert act.action == int(plain.ppo.predict(obs, deterministic=True)[0][0])
            obs, _, _, infos = env.step(np.array([step]))
            effect = float(infos[0]["action_effect"])
            seen.add(effect)
        with pytest.raises(ValueError, match="report it as effect"):
            plain.act(image, state[:-1], obs["v_goal"][0], memory)
        with pytest.raises(ValueError, match="effect must be"):
            plain.act(image, state[:-1], obs["v_goal"][0], memory, 0.0)
    finally:
        env.close()
    assert seen == {-1.0, 1.0}, "the episode should hold actions with and without effect"

    # by default a policy that reads the effect is not masked (it learnt what to do after a
    # failed action); the mask is then the server's choice (--mask-failed-actions)
    assert not Robot(tmp_path / "run").mask_failed_actions
    masked = Robot(tmp_path / "run", mask_failed_actions=True)
    goal = obs["v_goal"][0]
    memory = masked.new_memory()
    first = masked.act(image, state[:-1], goal, memory).action
    answered = [first]
    for _ in range(masked.n_actions):  # the same view, reported unchanged each time
        answered.append(masked.act(image, state[:-1], goal, memory, -1.0).action)
    moves = [a for a in answered if a != masked.stay]
    if answered[0] != masked.stay:  # a move that did nothing is not answered again ...
        assert answered[1] != answered[0]
    # ... until every move failed (then the mask clears) or the policy chose to stay
    assert len(set(moves[: masked.n_actions - 1])) == len(moves[: masked.n_actions - 1])
    reference = masked.new_memory()  # the unmasked answer to the same view after an effect
    masked.act(image, state[:-1], goal, reference)
    want = masked.act(image, state[:-1], goal, reference, 1.0).action
    assert masked.act(image, state[:-1], goal, memory, 1.0).action == want  # the mask cleared


def test_the_tried_action_mask_answers_a_new_move_from_a_view_seen_again(tiny_run: Path) -> None:
    """``mask_tried_actions``: the same view sent again gets the best move not yet answered
    from it, where plain greedy answers the same move every time; a new memory forgets."""
    from difvar.envs import make_env
    from difvar.serve.robot import Robot

    plain, tried = Robot(tiny_run), Robot(tiny_run, mask_tried_actions=True)
    d = int(plain.rep.embed_dim)
    goal = np.full(d, 1.0 / np.sqrt(d), np.float32)
    env = make_env("row", goal_intent=0)
    try:
        for seed in range(20):  # a view from which the tiny policy moves (not stays)
            env.reset(seed=seed)
            image, state = env.camera_image(), env.robot_state()
            first = plain.act(image, state, goal, plain.new_memory()).action
            if first != plain.stay:
                break
        assert first != plain.stay, "no view of 20 where the tiny policy moves"
    finally:
        env.close()
    memory = tried.new_memory()
    answers = [tried.act(image, state, goal, memory).action for _ in range(tried.n_actions - 1)]
    moves = [a for a in answers if a != tried.stay]
    assert answers[0] == first and len(set(moves)) == len(moves) > 1
    assert tried.act(image, state, goal, tried.new_memory()).action == first
    with pytest.raises(ValueError, match="tried-action mask"):
        tried.act(image, state, goal)
    # one pixel's lowest bit changed: the same view within the default tolerance, a new one
    # within a tolerance of (almost) zero, where the greedy move is answered again
    nudged = image.copy()
    nudged[0, 0, 0] ^= 1
    for tolerance, again in ((None, False), (1e-300, True)):
        robot = (
            tried
            if tolerance is None
            else Robot(tiny_run, mask_tried_actions=True, revisit_tolerance=tolerance)
        )
        memory = robot.new_memory()
        assert robot.act(image, state, goal, memory).action == first
        assert (robot.act(nudged, state, goal, memory).action == first) is again


def test_a_robot_that_hears_words_hears_a_spoken_goal_with_its_commands_model(
    wordset: Path, tmp_path: Path
) -> None:
    """The committed Row robot with the commands hearing: /goal hears the recording through the
    run's commands language model, as the run computed here does."""
    from difvar.audio.features import DEFAULT_MFCC, mfcc
    from difvar.audio.words import add_heard_words, set_commands_lm
    from difvar.serve.robot import Robot
    from difvar.serve.settings import ServeConfig
    from difvar.serve.uploads import decode_audio

    run = CHECKPOINT.parent / "row-wordset-hear" / "policy"
    robot = Robot(run)
    assert robot.word_bins == 256 and robot.hearing_lm == set_commands_lm(wordset)
    with running_server(tmp_path / "pairs", tmp_path / "state", run=run) as (base, _):
        for word in ("zero", "two"):
            data = corpus_clip(wordset, word).read_bytes()
            y = decode_audio(data, DEFAULT_MFCC, ServeConfig())
            heard = add_heard_words(mfcc(y, DEFAULT_MFCC), y, 256, 16000, robot.hearing_lm)
            _, intent, sim = robot.goal(heard)
            g = http.post(base + "/api/v1/goal", files={"audio": ("c.wav", data)}).json()
            assert g["intent_id"] == intent and g["similarity"] == pytest.approx(sim, abs=1e-5)
