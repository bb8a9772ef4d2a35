from pathlib import Path

import numpy as np
import pytest
import torch

from difvar.representation import load_representation
from difvar.rl import IntrinsicRewardVecEnv, make_vec_env


def _embed(model, images=None, sounds=None) -> np.ndarray:
    if images is not None:
        return model.embed_images(torch.as_tensor(images)).numpy()
    return model.embed_sounds(torch.as_tensor(sounds)).numpy()


def test_reward_is_the_dot_product_and_uses_the_ending_episode(tiny_rep: Path) -> None:
    model = load_representation(tiny_rep)
    venv = make_vec_env("row", 2, seed=0, kind="dummy", env_kwargs={"episode_length": 3})
    env = IntrinsicRewardVecEnv(venv, model, reward="ic")
    obs = env.reset()
    goal_sounds = np.stack([e.goal_sound for e in venv.envs])
    np.testing.assert_allclose(obs["v_goal"], _embed(model, sounds=goal_sounds), atol=1e-5)
    for t in range(3):
        goal_before = np.stack([e.goal_sound for e in venv.envs]).copy()
        obs, reward, dones, infos = env.step(np.array([3, 4]))
        v_goal = _embed(model, sounds=goal_before)
        if t < 2:
            assert not dones.any()
            images = obs["image"]
        else:  # the episode ended: the reward uses the final image and the old goal
            assert dones.all()
            images = np.stack([i["terminal_observation"]["image"] for i in infos])
            assert not np.array_equal(images, obs["image"])
            for i, info in enumerate(infos):
                np.testing.assert_allclose(
                    info["terminal_observation"]["v_goal"], v_goal[i], atol=1e-5
                )
                np.testing.assert_allclose(
                    info["terminal_observation"]["v_image"],
                    _embed(model, images=images[i : i + 1])[0],
                    atol=1e-5,
                )
            new_goal = _embed(model, sounds=np.stack([e.goal_sound for e in venv.envs]))
            np.testing.assert_allclose(obs["v_goal"], new_goal, atol=1e-5)
        v_img = _embed(model, images=images)
        cur = _embed(model, sounds=np.stack([i["current_sound"] for i in infos]))
        expected = (v_img * v_goal).sum(1) + (cur * v_goal).sum(1)
        np.testing.assert_allclose(reward, expected, atol=1e-5)
        assert set(obs) == {"image", "robot", "v_image", "v_goal"}
    env.close()


def test_image_only_reward(tiny_rep: Path) -> None:
    model = load_representation(tiny_rep)
    venv = make_vec_env("row", 2, seed=1, kind="dummy")
    env = IntrinsicRewardVecEnv(venv, model, reward="i")
    obs = env.reset()
    obs2, reward, _, _ = env.step(np.array([0, 0]))
    np.testing.assert_allclose(reward, (obs2["v_image"] * obs["v_goal"]).sum(1), atol=1e-5)
    env.close()


def test_rectified_reward_clips_each_cosine_term_at_zero(tiny_rep: Path) -> None:
    model = load_representation(tiny_rep)
    venv = make_vec_env("row", 4, seed=2, kind="dummy", env_kwargs={"episode_length": 50})
    env = IntrinsicRewardVecEnv(venv, model, reward="ic+")
    obs = env.reset()
    v_goal = obs["v_goal"]
    rng = np.random.default_rng(0)
    for _ in range(12):
        obs, reward, dones, infos = env.step(rng.integers(0, 5, size=4))
        assert not dones.any()
        img = (obs["v_image"] * v_goal).sum(1)
        cur = (_embed(model, sounds=np.stack([i["current_sound"] for i in infos])) * v_goal).sum(1)
        np.testing.assert_allclose(reward, np.maximum(img, 0) + np.maximum(cur, 0), atol=1e-5)
        assert (reward >= 0).all()
    env.close()


def test_unknown_reward_names_the_choices(tiny_rep: Path) -> None:
    model = load_representation(tiny_rep)
    venv = make_vec_env("row", 1, seed=0, kind="dummy")
    with pytest.raises(ValueError, match="ic\\+"):
        IntrinsicRewardVecEnv(venv, model, reward="sparse")
    venv.close()


def test_image_features_replace_the_image_and_match_the_encoder(tiny_rep: Path) -> None:
    """With image_features the policy sees h^I (from the same pass as v^I), not the image."""
    model = load_representation(tiny_rep)
    venv = make_vec_env("row", 2, seed=3, kind="dummy", env_kwargs={"episode_length": 2})
    env = IntrinsicRewardVecEnv(venv, model, reward="ic+", image_features=True)
    assert set(env.observation_space.spaces) == {"h_image", "robot", "v_image", "v_goal"}
    obs = env.reset()
    for _ in range(2):
        obs, _, dones, infos = env.step(np.array([1, 2]))
        images = np.stack([e.camera_image() for e in venv.envs])  # the views just reached
        if dones.all():  # the terminal observation carries the final view's features:
            # its v^I is the gated projection of its h^I (Eq. 3), through the model's own heads
            term = infos[0]["terminal_observation"]
            assert set(term) == {"h_image", "robot", "v_image", "v_goal"}
            with torch.inference_mode():
                h = torch.as_tensor(term["h_image"][None])
                z = torch.nn.functional.normalize(model.g_image(h), dim=1)
                gate = (model.b_image(h).squeeze(1) >= 0).float().unsqueeze(1)
            np.testing.assert_allclose(term["v_image"], (z * gate)[0].numpy(), atol=1e-5)
        else:
            with torch.inference_mode():
                h, v = model.embed_images_with_features(torch.as_tensor(images))
            np.testing.assert_allclose(obs["h_image"], h.numpy(), atol=1e-5)
            np.testing.assert_allclose(obs["v_image"], v.numpy(), atol=1e-5)
            np.testing.assert_allclose(obs["v_image"], _embed(model, images=images), atol=1e-5)
        assert obs["h_image"].shape == (2, model.feature_dim)
    env.close()


def test_the_convolution_map_replaces_h_with_the_same_reward_and_embeddings(
    tiny_rep: Path,
) -> None:
    """features="map": ``h_image`` is the encoder's last convolution map (flattened, what its fc
    layer reads), while v^I and the reward are those of the h^I env on the same seeds."""
    model = load_representation(tiny_rep)
    map_dim = model.image_features_dim("map")
    assert map_dim == model.f_image.fc[1].in_features != model.feature_dim

    def make(features: str) -> IntrinsicRewardVecEnv:
        venv = make_vec_env("row", 2, seed=3, kind="dummy", env_kwargs={"episode_length": 3})
        return IntrinsicRewardVecEnv(venv, model, "ic+", image_features=True, features=features)

    env, ref = make("map"), make("hidden")
    assert env.observation_space["h_image"].shape == (map_dim,)
    obs, ref_obs = env.reset(), ref.reset()
    for _ in range(2):
        images = np.stack([e.camera_image() for e in env.venv.envs])
        with torch.inference_mode():
            conv = model.f_image.conv(torch.as_tensor(images).float() / 255.0).flatten(1)
        np.testing.assert_allclose(obs["h_image"], conv.numpy(), atol=1e-5)
        np.testing.assert_allclose(obs["v_image"], ref_obs["v_image"], atol=1e-6)
        obs, reward, _, _ = env.step(np.array([1, 3]))
        ref_obs, ref_reward, _, _ = ref.step(np.array([1, 3]))
        np.testing.assert_allclose(reward, ref_reward, atol=1e-6)
    env.close()
    ref.close()
    venv = make_vec_env("row", 1, seed=3, kind="dummy")
    with pytest.raises(ValueError, match="needs image_features=True"):
        IntrinsicRewardVecEnv(venv, model, "ic+", features="map")
    venv.close()


def test_a_view_history_remembers_the_episode_and_forgets_at_its_end(tiny_rep: Path) -> None:
    """history = 3: h_image and v_image hold the episode's last 3 views, newest first, zeros
    before its first; the terminal observation keeps the ended episode's views, the next
    episode starts empty; rewards are those of the one-view env on the same seeds."""
    model = load_representation(tiny_rep)
    k, hid, d = 3, int(model.feature_dim), int(model.embed_dim)

    def make(history: int) -> IntrinsicRewardVecEnv:
        venv = make_vec_env("row", 2, seed=4, kind="dummy", env_kwargs={"episode_length": 4})
        return IntrinsicRewardVecEnv(venv, model, "ic+", image_features=True, history=history)

    env, one = make(k), make(1)
    assert env.observation_space["h_image"].shape == (k * hid,)
    assert env.observation_space["v_image"].shape == (k * d,)
    obs, ref = env.reset(), one.reset()
    views = [ref["h_image"]]  # the one-view env's h^I, the truth for each step
    np.testing.assert_allclose(obs["h_image"][:, :hid], views[0], atol=1e-6)
    assert not obs["h_image"][:, hid:].any() and not obs["v_image"][:, d:].any()
    for _ in range(5):
        obs, rew, dones, infos = env.step(np.array([1, 2]))
        ref, ref_rew, _, ref_infos = one.step(np.array([1, 2]))
        np.testing.assert_allclose(rew, ref_rew, atol=1e-6)
        if dones.all():  # t = 4: the ended episode's last view, then its earlier two
            term = infos[0]["terminal_observation"]["h_image"].reshape(k, hid)
            np.testing.assert_allclose(term[0], ref_infos[0]["terminal_observation"]["h_image"])
            np.testing.assert_allclose(term[1:], [views[-1][0], views[-2][0]], atol=1e-6)
            views = [ref["h_image"]]
            assert not obs["h_image"][:, hid:].any()  # the new episode remembers nothing
        else:
            views.append(ref["h_image"])
            stacked = obs["h_image"].reshape(2, k, hid)
            for j in range(min(k, len(views))):
                np.testing.assert_allclose(stacked[:, j], views[-1 - j], atol=1e-6)
        np.testing.assert_allclose(obs["v_image"][:, :d], ref["v_image"], atol=1e-6)
    env.close()
    one.close()
    with pytest.raises(ValueError, match="features"):
        IntrinsicRewardVecEnv(make_vec_env("row", 1, seed=0, kind="dummy"), model, "ic+", history=2)
    with pytest.raises(ValueError, match="keep_image"):
        IntrinsicRewardVecEnv(
            make_vec_env("row", 1, seed=0, kind="dummy"), model, "ic+", keep_image=True
        )


def test_an_action_memory_holds_the_episode_s_last_actions_and_forgets_at_its_end(
    tiny_rep: Path,
) -> None:
    """actions = 2: past_actions holds the episode's last 2 actions one-hot, newest first,
    zeros before its first step; the terminal observation keeps the ended episode's actions,
    the next episode starts with none; rewards are those of the env without a memory."""
    model = load_representation(tiny_rep)

    def make(actions: int) -> IntrinsicRewardVecEnv:
        venv = make_vec_env("row", 2, seed=4, kind="dummy", env_kwargs={"episode_length": 3})
        return IntrinsicRewardVecEnv(venv, model, "ic+", actions=actions)

    env, plain = make(2), make(0)
    n_act = int(env.action_space.n)  # type: ignore[attr-defined]
    assert env.observation_space["past_actions"].shape == (2 * n_act,)
    assert "past_actions" not in plain.observation_space.spaces
    eye = np.eye(n_act, dtype=np.float32)
    obs = env.reset()
    plain.reset()
    assert not obs["past_actions"].any()
    taken: list[np.ndarray] = []
    for t in range(4):
        act = np.array([t % n_act, (t + 2) % n_act])
        obs, rew, dones, infos = env.step(act)
        _, plain_rew, _, _ = plain.step(act)
        np.testing.assert_allclose(rew, plain_rew, atol=1e-6)
        taken.append(act)
        if dones.all():  # t = 2: the ended episode's last two actions, then a fresh memory
            term = infos[1]["terminal_observation"]["past_actions"].reshape(2, n_act)
            np.testing.assert_array_equal(term, eye[[taken[-1][1], taken[-2][1]]])
            assert not obs["past_actions"].any()
            taken = []
        else:
            mem = obs["past_actions"].reshape(2, 2, n_act)
            np.testing.assert_array_equal(mem[:, 0], eye[taken[-1]])
            if len(taken) > 1:
                np.testing.assert_array_equal(mem[:, 1], eye[taken[-2]])
            else:
                assert not mem[:, 1].any()
    env.close()
    plain.close()


def test_augmented_goals_reach_the_policy_and_leave_the_reward(tiny_rep: Path) -> None:
    """goal_augment = 1: every new episode's v_goal is an augmented view's embedding (another
    unit vector, never the clip's own), across an episode's end too; the reward still uses the
    clip's own v^S_g, so it equals the plain wrapper's on the same episodes."""
    model = load_representation(tiny_rep)

    def wrapped(share: float) -> IntrinsicRewardVecEnv:
        venv = make_vec_env("row", 2, seed=3, kind="dummy", env_kwargs={"episode_length": 2})
        return IntrinsicRewardVecEnv(venv, model, reward="ic+", goal_augment=share, seed=5)

    plain, heard = wrapped(0.0), wrapped(1.0)
    obs_p, obs_h = plain.reset(), heard.reset()
    for t in range(4):  # two episodes each
        clean = _embed(model, sounds=np.stack([e.goal_sound for e in heard.venv.envs]))
        np.testing.assert_allclose(obs_p["v_goal"], clean, atol=1e-5)
        np.testing.assert_allclose(np.linalg.norm(obs_h["v_goal"], axis=1), 1.0, atol=1e-5)
        assert np.all(np.abs(obs_h["v_goal"] - clean).max(axis=1) > 1e-3), t
        before = obs_h["v_goal"].copy()
        obs_p, r_p, done_p, _ = plain.step(np.array([3, 4]))
        obs_h, r_h, done_h, infos = heard.step(np.array([3, 4]))
        np.testing.assert_allclose(r_h, r_p, atol=1e-5)
        np.testing.assert_array_equal(done_h, done_p)
        for i in range(2):  # an episode keeps the command it heard, to its last observation
            last = infos[i]["terminal_observation"] if done_h[i] else obs_h
            v = last["v_goal"] if done_h[i] else last["v_goal"][i]
            np.testing.assert_allclose(v, before[i], atol=1e-6)
    assert done_h.all()
    plain.close()
    heard.close()
    with pytest.raises(ValueError, match="goal_augment"):
        wrapped(1.5)
