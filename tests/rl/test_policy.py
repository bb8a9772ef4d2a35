import gymnasium as gym
import numpy as np
import pytest
import torch

from difvar.config import PPOConfig
from difvar.rl.policy import (
    ImageFeatureExtractor,
    KeypointExtractor,
    SpatialSoftArgmax,
    extractor_kwargs,
    extractor_width,
    grid_conv,
    policy_kwargs,
    uses_image_features,
    uses_raw_image,
)


def _space(size: int = 64) -> gym.spaces.Dict:
    return gym.spaces.Dict(
        {
            "image": gym.spaces.Box(0, 255, (3, size, size), np.uint8),
            "robot": gym.spaces.Box(-1, 1, (2,), np.float32),
            "v_image": gym.spaces.Box(-1, 1, (32,), np.float32),
            "v_goal": gym.spaces.Box(-1, 1, (32,), np.float32),
        }
    )


def test_soft_argmax_finds_a_peak() -> None:
    sa = SpatialSoftArgmax(16, 16)
    maps = torch.zeros(2, 3, 16, 16)
    maps[0, 0, 0, 15] = 50.0  # top right
    maps[0, 1, 15, 0] = 50.0  # bottom left
    maps[1, 2, 8, 8] = 50.0
    xy = sa(maps).reshape(2, 3, 2)
    np.testing.assert_allclose(xy[0, 0].detach(), [1.0, -1.0], atol=1e-3)
    np.testing.assert_allclose(xy[0, 1].detach(), [-1.0, 1.0], atol=1e-3)
    np.testing.assert_allclose(xy[1, 2].detach(), [16 / 15 - 1, 16 / 15 - 1], atol=1e-3)
    # flat maps give the image centre
    np.testing.assert_allclose(xy[1, 0].detach(), [0.0, 0.0], atol=1e-6)


def test_keypoint_extractor_output_and_gradients() -> None:
    space = _space()
    ex = KeypointExtractor(space, keypoints=8, appearance_dim=16)
    assert ex.features_dim == 2 * 8 + 16 + 2 + 32 + 32
    obs = {k: torch.as_tensor(np.stack([space[k].sample() for _ in range(3)])) for k in space}
    obs["image"] = obs["image"].float() / 255
    out = ex(obs)
    assert out.shape == (3, ex.features_dim)
    keypoints = out[:, :16]
    assert keypoints.abs().max() <= 1.0
    # the vectors are passed through unchanged, after the image features (Dict key order)
    vectors = torch.cat([obs[k].float() for k in space.spaces if k != "image"], dim=1)
    torch.testing.assert_close(out[:, -vectors.shape[1] :], vectors)
    out.sum().backward()
    assert all(p.grad is not None for p in ex.parameters())


def test_extractor_kwargs_names_the_choices() -> None:
    assert extractor_kwargs("keypoints", 64, 32)["features_extractor_kwargs"] == {
        "keypoints": 32,
        "appearance_dim": 64,
    }
    assert extractor_kwargs("nature", 128, 32)["features_extractor_kwargs"] == {
        "cnn_output_dim": 128
    }
    with pytest.raises(ValueError, match="keypoints"):
        extractor_kwargs("resnet", 64, 32)


def _feature_space(h_dim: int = 16) -> gym.spaces.Dict:
    return gym.spaces.Dict(
        {
            "h_image": gym.spaces.Box(0, np.inf, (h_dim,), np.float32),
            "robot": gym.spaces.Box(-1, 1, (2,), np.float32),
            "v_image": gym.spaces.Box(-1, 1, (4,), np.float32),
            "v_goal": gym.spaces.Box(-1, 1, (4,), np.float32),
        }
    )


def test_image_feature_extractor_normalises_h_and_reads_every_vector() -> None:
    space = _feature_space()
    ex = ImageFeatureExtractor(space, width=8)
    assert ex.features_dim == 8
    rng = np.random.default_rng(0)
    obs = {k: torch.as_tensor(rng.random((3, *space[k].shape), dtype=np.float32)) for k in space}
    out = ex(obs)
    assert out.shape == (3, 8) and (out >= 0).all()
    # h^I is layer-normalised: scaling it leaves the output unchanged
    scaled = {**obs, "h_image": obs["h_image"] * 50.0}
    torch.testing.assert_close(ex(scaled), out, atol=1e-4, rtol=1e-4)
    # the goal embedding reaches the output (a policy that ignored v^S_g could not follow commands)
    moved = {**obs, "v_goal": -obs["v_goal"]}
    assert not torch.allclose(ex(moved), out)
    out.sum().backward()
    assert all(p.grad is not None for p in ex.parameters())
    with pytest.raises(ValueError, match="h_image"):
        ImageFeatureExtractor(_space())


def test_features_extractor_is_configured_by_ppo_config() -> None:
    ppo = PPOConfig(extractor="features", features_width=96)
    assert uses_image_features(ppo.extractor) and not uses_image_features("keypoints")
    assert extractor_width(ppo) == 96
    kw = extractor_kwargs("features", extractor_width(ppo), ppo.keypoints)
    assert kw["features_extractor_class"] is ImageFeatureExtractor
    assert kw["features_extractor_kwargs"] == {"width": 96}
    assert extractor_width(PPOConfig(extractor="keypoints", appearance_dim=48)) == 48


def test_scaled_embeddings_enter_the_layer_on_the_scale_of_h_image() -> None:
    space = _feature_space()
    plain = ImageFeatureExtractor(space, width=8)
    scaled = ImageFeatureExtractor(space, width=8, scale_embeddings=True)
    scaled.load_state_dict(plain.state_dict())  # the same weights
    rng = np.random.default_rng(1)
    obs = {k: torch.as_tensor(rng.random((3, *space[k].shape), dtype=np.float32)) for k in space}
    d = space["v_goal"].shape[0]
    by_hand = {**obs, "v_image": obs["v_image"] * d**0.5, "v_goal": obs["v_goal"] * d**0.5}
    torch.testing.assert_close(scaled(obs), plain(by_hand))
    assert scaled.gains["robot"] == 1.0 and scaled.gains["v_goal"] == pytest.approx(d**0.5)
    kw = extractor_kwargs("features", 8, 32, scale_embeddings=True)
    assert kw["features_extractor_kwargs"] == {"width": 8, "scale_embeddings": True}
    ppo = PPOConfig(extractor="features", scale_embeddings=True)
    assert policy_kwargs(ppo)["features_extractor_kwargs"]["scale_embeddings"] is True


def _assert_the_image_alone_moves_it(
    ex: ImageFeatureExtractor, space: gym.spaces.Dict, cnn: torch.nn.Module | None
) -> None:
    """A change of the raw image alone (h^I and the vectors the same) changes the extractor's
    ``(3, 8)`` output, and the policy's loss reaches every parameter of its ``cnn``."""
    rng = np.random.default_rng(2)
    obs = {k: torch.as_tensor(space[k].sample()[None].repeat(3, 0)) for k in space}
    obs["image"] = torch.as_tensor(rng.integers(0, 256, (3, 3, 32, 32), dtype=np.uint8))
    out = ex(obs)
    assert out.shape == (3, 8)
    other = {**obs, "image": torch.flip(obs["image"], dims=(3,))}
    assert not torch.allclose(ex(other), out)
    out.sum().backward()
    assert cnn is not None and all(p.grad is not None for p in cnn.parameters())


def test_features_keypoints_extractor_reads_h_image_and_where_things_are_in_the_image() -> None:
    """``features-keypoints``: the features layer also reads K keypoints of its own CNN on the
    raw image, so a change of the image alone (h^I the same) changes its output, and the CNN
    is trained by the policy's loss."""
    space = gym.spaces.Dict(
        {**_feature_space().spaces, "image": gym.spaces.Box(0, 255, (3, 32, 32), np.uint8)}
    )
    ppo = PPOConfig(extractor="features-keypoints", features_width=8, keypoints=4)
    assert uses_image_features(ppo.extractor) and uses_raw_image(ppo.extractor)
    assert not uses_raw_image("features") and uses_raw_image("keypoints")
    kw = policy_kwargs(ppo)
    assert kw["features_extractor_class"] is ImageFeatureExtractor
    assert kw["features_extractor_kwargs"] == {"width": 8, "keypoints": 4}
    ex = ImageFeatureExtractor(space, **kw["features_extractor_kwargs"])
    assert ex.features_dim == 8 and ex.net[0].in_features == 16 + 2 + 4 + 4 + 2 * 4
    _assert_the_image_alone_moves_it(ex, space, ex.conv)
    # the raw image is read only by the keypoints branch: never silently ignored
    with pytest.raises(ValueError, match="features-keypoints"):
        ImageFeatureExtractor(space, width=8)
    with pytest.raises(ValueError, match="features-keypoints"):
        ImageFeatureExtractor(_feature_space(), width=8, keypoints=4)


@pytest.mark.parametrize("size, convs", [(32, 2), (64, 3), (128, 4)])
def test_grid_conv_halves_the_image_down_to_its_cells(size: int, convs: int) -> None:
    """The grid CNN keeps the image's layout: stride-2 convolutions down to ``cells`` wide,
    then exactly ``cells x cells`` cells of ``grid_channels`` each, whatever the image size."""
    net = grid_conv(3, size, grid_channels=5, cells=8)
    assert sum(isinstance(m, torch.nn.Conv2d) for m in net) == convs
    assert net(torch.zeros(2, 3, size, size)).shape == (2, 5 * 8 * 8)


def test_features_grid_extractor_reads_h_image_and_the_layout_of_the_image() -> None:
    """``features-grid``: the features layer also reads a layer on the cells of its own grid CNN
    on the raw image; a change of the image alone changes its output, the CNN is trained by the
    policy's loss, SB3's orthogonal initialisation is off (its gain blew the cells up and the
    fit learnt only the actions' marginal), and keypoints and a grid are not asked for at
    once."""
    space = gym.spaces.Dict(
        {**_feature_space().spaces, "image": gym.spaces.Box(0, 255, (3, 32, 32), np.uint8)}
    )
    ppo = PPOConfig(
        extractor="features-grid", features_width=8, grid_channels=3, grid_cells=4, grid_width=5
    )
    assert uses_image_features(ppo.extractor) and uses_raw_image(ppo.extractor)
    kw = policy_kwargs(ppo)
    assert kw["features_extractor_kwargs"] == {"width": 8, "grid": (3, 4, 5)}
    assert kw["ortho_init"] is False and "ortho_init" not in policy_kwargs(PPOConfig())
    ex = ImageFeatureExtractor(space, **kw["features_extractor_kwargs"])
    assert ex.net[0].in_features == 16 + 2 + 4 + 4 + 5
    assert ex.grid is not None and ex.grid[1].in_features == 3 * 4 * 4  # the cells' own layer
    _assert_the_image_alone_moves_it(ex, space, ex.grid)
    with pytest.raises(ValueError, match="not both"):
        ImageFeatureExtractor(space, width=8, keypoints=4, grid=(3, 4, 5))
    with pytest.raises(ValueError, match="features-grid"):
        ImageFeatureExtractor(_feature_space(), width=8, grid=(3, 4, 5))
