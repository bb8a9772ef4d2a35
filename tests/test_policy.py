import gymnasium as gym
import numpy as np
import pytest
import torch

from difvar.rl.policy import KeypointExtractor, SpatialSoftArgmax, extractor_kwargs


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
