"""Policy feature extractors for the Dict observation ``[I_t, v^I_t, v^S_g, M_t]``.

* ``"nature"``: SB3's ``CombinedExtractor`` (NatureCNN on the image, the vectors flattened).
* ``"keypoints"``: :class:`KeypointExtractor`, a small CNN ending in a *spatial soft-argmax*
  (Levine et al. 2016, "End-to-end training of deep visuomotor policies"): each of its K
  feature maps becomes the expected image position ``(x, y)`` of its activation. Where a task
  is "move to the n-th object", the policy needs *where* things are, which NatureCNN's
  flattened features give only after much training; a keypoint that fires on all four Row
  blocks is their centre, from which the n-th block is an affine function of the goal.
* ``"features"``: :class:`ImageFeatureExtractor`, an MLP layer on ``[h^I_t, v^I_t, v^S_g, M_t]``
  where h^I_t is the frozen Dif-VAR image encoder's output, computed once per step by the reward
  wrapper (``IntrinsicRewardVecEnv(image_features=True)``). No convolution is trained by PPO, so
  an update costs a fraction of the image extractors' and the rollout buffer holds vectors.
* ``"features-keypoints"``: the same layer reading h^I_t *and* the K keypoints of its own small
  CNN on the raw image (the keypoints extractor's convolutions). h^I is trained to tell which
  intent a view shows, not where an object lies (Desk's pill case, placed anywhere in a
  region: ``benchmarks/case_probe.py``); the keypoints give the policy the place.
* ``"features-grid"``: the same layer reading h^I *and* the flattened cells of a small
  stride-2 CNN of its own on the raw image (:func:`grid_conv`), the image's layout kept: each
  cell tells what is at its place. A CNN of this shape, trained on Desk's approach states
  alone, reads the last moves to the pill case from the pixels (``benchmarks/approach_probe.py``).
"""

from __future__ import annotations

from typing import Any, get_args

import gymnasium as gym
import torch
from stable_baselines3.common.torch_layers import BaseFeaturesExtractor, CombinedExtractor
from torch import nn

from difvar.config import FEATURE_EXTRACTORS, PIXEL_EXTRACTORS, Extractor, PPOConfig

EXTRACTORS = get_args(Extractor)
IMAGE_FEATURES_KEY = "h_image"
EMBEDDING_KEYS = ("v_image", "v_goal")  # Dif-VAR's unit embeddings v^I_t and v^S_g
STACKED_EMBEDDING = "v_image"  # the embedding that holds the last k views (frame_stack = k)


def uses_image_features(extractor: str) -> bool:
    """Whether policy ``extractor`` reads h^I (``h_image``)."""
    return extractor in FEATURE_EXTRACTORS


def uses_raw_image(extractor: str) -> bool:
    """Whether policy ``extractor`` reads the raw image (``image``)."""
    return extractor in PIXEL_EXTRACTORS


class SpatialSoftArgmax(nn.Module):
    """``(B, K, H, W)`` feature maps -> ``(B, 2K)`` expected ``(x, y)`` in [-1, 1] per map.

    The softmax temperature is learned (initialised to 1).
    """

    def __init__(self, height: int, width: int) -> None:
        super().__init__()
        ys, xs = torch.meshgrid(
            torch.linspace(-1.0, 1.0, height), torch.linspace(-1.0, 1.0, width), indexing="ij"
        )
        self.register_buffer("grid", torch.stack([xs.reshape(-1), ys.reshape(-1)], dim=1))
        self.log_temperature = nn.Parameter(torch.zeros(()))

    def forward(self, maps: torch.Tensor) -> torch.Tensor:
        b, k, h, w = maps.shape
        attn = torch.softmax(maps.reshape(b, k, h * w) / self.log_temperature.exp(), dim=-1)
        return (attn @ self.grid).reshape(b, 2 * k)


def keypoint_conv(channels: int, keypoints: int) -> nn.Sequential:
    """The keypoints CNN: ``(B, channels, H, W)`` -> ``(B, keypoints, H / 4, W / 4)`` maps."""
    return nn.Sequential(
        nn.Conv2d(channels, 16, 5, stride=2, padding=2),
        nn.ReLU(),
        nn.Conv2d(16, 32, 3, stride=2, padding=1),
        nn.ReLU(),
        nn.Conv2d(32, keypoints, 3, stride=1, padding=1),
    )


def grid_conv(channels: int, size: int, grid_channels: int, cells: int) -> nn.Sequential:
    """The grid CNN: ``(B, channels, size, size)`` -> ``(B, grid_channels * cells**2)``.

    Stride-2 convolutions halve the image until it is ``cells`` wide (two at least, one more per
    doubling), then an adaptive average pool makes the grid exactly ``cells x cells``, so a
    larger image is not averaged away into a few cells.
    """
    layers: list[nn.Module] = [nn.Conv2d(channels, 32, 5, stride=2, padding=2), nn.ReLU()]
    layers += [nn.Conv2d(32, grid_channels, 3, stride=2, padding=1), nn.ReLU()]
    width = size // 4
    while width > cells:
        layers += [nn.Conv2d(grid_channels, grid_channels, 3, stride=2, padding=1), nn.ReLU()]
        width //= 2
    return nn.Sequential(*layers, nn.AdaptiveAvgPool2d(cells), nn.Flatten())


def _image_shape(observation_space: gym.spaces.Dict, who: str) -> tuple[int, int, int]:
    image = observation_space["image"]
    if len(image.shape) != 3:
        raise ValueError(f"{who} needs a (3, H, W) image, got {image.shape}")
    c, h, w = image.shape
    return int(c), int(h), int(w)


class KeypointExtractor(BaseFeaturesExtractor):
    """Image -> conv -> K keypoints ``(x, y)`` and a pooled appearance vector; vectors appended.

    Args:
        observation_space: Dict with ``image`` (3, H, W) uint8 and any number of flat Boxes.
        keypoints: K, the number of soft-argmax maps.
        appearance_dim: size of the linear map of the 4x4-pooled feature maps (what is seen,
            not only where).
    """

    def __init__(
        self, observation_space: gym.spaces.Dict, keypoints: int = 32, appearance_dim: int = 64
    ) -> None:
        c, h, w = _image_shape(observation_space, "KeypointExtractor")
        vector_keys = [k for k in observation_space.spaces if k != "image"]
        vector_dim = sum(int(observation_space[k].shape[0]) for k in vector_keys)
        super().__init__(
            observation_space, features_dim=2 * keypoints + appearance_dim + vector_dim
        )
        self.vector_keys = vector_keys
        self.conv = keypoint_conv(c, keypoints)
        with torch.no_grad():
            fh, fw = self.conv(torch.zeros(1, c, h, w)).shape[-2:]
        self.soft_argmax = SpatialSoftArgmax(int(fh), int(fw))
        self.appearance = nn.Sequential(
            nn.ReLU(),
            nn.AdaptiveAvgPool2d(4),
            nn.Flatten(),
            nn.Linear(keypoints * 16, appearance_dim),
            nn.ReLU(),
        )

    def forward(self, observations: dict[str, torch.Tensor]) -> torch.Tensor:
        maps = self.conv(observations["image"].float())
        parts = [self.soft_argmax(maps), self.appearance(maps)]
        parts += [observations[k].flatten(1).float() for k in self.vector_keys]
        return torch.cat(parts, dim=1)


class ImageFeatureExtractor(BaseFeaturesExtractor):
    """``[LayerNorm(h^I), s v^I, s v^S_g, M]`` -> Linear -> ReLU, ``(B, width)``.

    h^I is post-ReLU and unnormalised (its scale depends on the Dif-VAR checkpoint), so it is
    layer-normalised first: each of its dimensions has unit variance. The embeddings v^I and
    v^S_g are unit vectors of d dimensions (about 1 / sqrt(d) each), so at ``s = 1`` the command
    carries 1 / d of the energy of one h^I dimension per dimension; ``scale_embeddings`` sets
    ``s = sqrt(d)``, the same scale as h^I. The robot state is used as it is. With
    ``keypoints = K > 0`` (the ``features-keypoints`` extractor) the layer also reads the
    ``(x, y)`` in [-1, 1] of K soft-argmax keypoints of a CNN of its own on the current raw
    ``image`` (:func:`keypoint_conv`), trained by the policy's loss: where things are. With
    ``grid = (C, G, W)`` (the ``features-grid`` extractor) it reads instead ``W`` features of
    the ``C x G x G`` cells of :func:`grid_conv` on the raw image (a linear layer on them).

    Args:
        observation_space: Dict with ``h_image``, with ``keypoints`` an ``image`` (3, H, W)
            uint8, and any number of other flat Boxes.
        width: output size.
        scale_embeddings: multiply ``v_image`` and ``v_goal`` by ``sqrt(d)``.
        frames: views in ``h_image`` and ``v_image`` (``PPOConfig.frame_stack``); each view's
            h^I is layer-normalised on its own.
        keypoints: K, soft-argmax maps on the raw image (0: not these).
        grid: ``(channels, cells, width)`` of the grid CNN on the raw image and of the layer
            that reads its cells (None: not this); at most one of ``keypoints`` and ``grid``.
    """

    def __init__(
        self,
        observation_space: gym.spaces.Dict,
        width: int = 256,
        scale_embeddings: bool = False,
        frames: int = 1,
        keypoints: int = 0,
        grid: tuple[int, int, int] | None = None,
    ) -> None:
        if IMAGE_FEATURES_KEY not in observation_space.spaces:
            raise ValueError(
                f"the 'features' extractor needs an {IMAGE_FEATURES_KEY!r} observation "
                "(IntrinsicRewardVecEnv(image_features=True))"
            )
        has_image = "image" in observation_space.spaces
        if keypoints and grid is not None:
            raise ValueError("the features extractor reads keypoints or a grid, not both")
        if has_image != (keypoints > 0 or grid is not None):
            raise ValueError(
                "the features extractor reads the raw image only with keypoints > 0 or a grid "
                f"(the 'features-keypoints' or 'features-grid' extractor); got "
                f"keypoints={keypoints}, grid={grid} and "
                f"{'an' if has_image else 'no'} 'image' observation"
            )
        super().__init__(observation_space, features_dim=width)
        self.vector_keys = [
            k for k in observation_space.spaces if k not in (IMAGE_FEATURES_KEY, "image")
        ]
        h_dim = int(observation_space[IMAGE_FEATURES_KEY].shape[0])
        if h_dim % frames:
            raise ValueError(f"h_image of {h_dim} floats does not hold {frames} views")
        vec_dim = sum(int(observation_space[k].shape[0]) for k in self.vector_keys)
        self.frames = frames
        self.norm = nn.LayerNorm(h_dim // frames)
        self.conv: nn.Module | None = None  # keypoints (parameter names as committed runs')
        self.grid: nn.Module | None = None
        image_dim = 0
        if keypoints:
            c, h, w = _image_shape(observation_space, "the features-keypoints extractor")
            self.conv = keypoint_conv(c, keypoints)
            with torch.no_grad():
                fh, fw = self.conv(torch.zeros(1, c, h, w)).shape[-2:]
            self.soft_argmax = SpatialSoftArgmax(int(fh), int(fw))
            image_dim = 2 * keypoints
        elif grid is not None:
            c, h, w = _image_shape(observation_space, "the features-grid extractor")
            # a linear layer of their own first: beside h^I in the one wide layer, thousands of
            # nearly constant cells drowned its few hundred inputs (the fit to the solver learnt
            # the actions' marginal only; benchmarks/imitation_probe.py)
            cells, image_dim = grid[0] * grid[1] ** 2, grid[2]
            self.grid = nn.Sequential(
                grid_conv(c, min(h, w), grid[0], grid[1]),
                nn.Linear(cells, image_dim),
            )
        self.net = nn.Sequential(nn.Linear(h_dim + vec_dim + image_dim, width), nn.ReLU())
        per_view = {k: frames if k == STACKED_EMBEDDING else 1 for k in self.vector_keys}
        self.gains = {
            k: (float(observation_space[k].shape[0]) / per_view[k]) ** 0.5
            if scale_embeddings and k in EMBEDDING_KEYS
            else 1.0
            for k in self.vector_keys
        }

    def forward(self, observations: dict[str, torch.Tensor]) -> torch.Tensor:
        h = observations[IMAGE_FEATURES_KEY].float()
        parts = [self.norm(h.reshape(h.shape[0], self.frames, -1)).flatten(1)]
        parts += [observations[k].flatten(1).float() * self.gains[k] for k in self.vector_keys]
        if self.conv is not None:
            parts.append(self.soft_argmax(self.conv(observations["image"].float())))
        if self.grid is not None:
            parts.append(self.grid(observations["image"].float()))
        return self.net(torch.cat(parts, dim=1))


def extractor_width(ppo: PPOConfig) -> int:
    """The free width of ``ppo.extractor`` as configured (see :func:`extractor_kwargs`)."""
    return {
        "nature": ppo.features_dim,
        "keypoints": ppo.appearance_dim,
        "features": ppo.features_width,
        "features-keypoints": ppo.features_width,
        "features-grid": ppo.features_width,
    }[ppo.extractor]


def grid_shape(ppo: PPOConfig) -> tuple[int, int, int]:
    """``(channels, cells, width)`` of the ``features-grid`` extractor as ``ppo`` sets it."""
    return ppo.grid_channels, ppo.grid_cells, ppo.grid_width


def extractor_kwargs(
    name: str,
    width: int,
    keypoints: int,
    scale_embeddings: bool = False,
    frames: int = 1,
    grid: tuple[int, int, int] | None = None,
) -> dict[str, Any]:
    """SB3 ``policy_kwargs`` entries for extractor ``name`` (see :data:`EXTRACTORS`).

    ``width`` is the extractor's free width: NatureCNN's output size, the keypoints
    extractor's appearance vector, or the features extractor's layer (the hierarchical policy
    sizes it to match parameter counts). ``grid`` is the ``features-grid`` CNN's
    ``(channels, cells, width)`` (default: ``PPOConfig``'s).
    """
    if grid is None:
        grid = grid_shape(PPOConfig())
    if name in FEATURE_EXTRACTORS:
        return {
            "features_extractor_class": ImageFeatureExtractor,
            "features_extractor_kwargs": {"width": width}
            | ({"scale_embeddings": True} if scale_embeddings else {})
            | ({"frames": frames} if frames > 1 else {})
            | ({"keypoints": keypoints} if name == "features-keypoints" else {})
            | ({"grid": tuple(grid)} if name == "features-grid" else {}),
        }
    if name == "nature":
        return {
            "features_extractor_class": CombinedExtractor,
            "features_extractor_kwargs": {"cnn_output_dim": width},
        }
    if name == "keypoints":
        return {
            "features_extractor_class": KeypointExtractor,
            "features_extractor_kwargs": {
                "keypoints": keypoints,
                "appearance_dim": width,
            },
        }
    raise ValueError(f"unknown policy extractor {name!r}; choose one of {EXTRACTORS}")


def policy_kwargs(
    ppo: PPOConfig, features_dim: int | None = None, hidden: int | None = None
) -> dict[str, Any]:
    """SB3 ``policy_kwargs`` of Dif-VAR's policy: ``ppo.extractor`` of width ``features_dim``
    (default :func:`extractor_width`) and pi / vf heads of ``hidden`` units (default
    ``ppo.head_width``). The ``features-grid`` policy keeps PyTorch's initialisation
    (``ortho_init=False``): SB3's orthogonal one, of gain sqrt(2) per layer, blew the grid CNN's
    cells on the mostly uniform image up to tens and left half the features layer's units dead."""
    from difvar.rl.ppo import head_arch

    width = extractor_width(ppo) if features_dim is None else features_dim
    return {
        **extractor_kwargs(
            ppo.extractor,
            width,
            ppo.keypoints,
            ppo.scale_embeddings,
            ppo.frame_stack,
            grid_shape(ppo),
        ),
        "net_arch": head_arch(ppo.head_width if hidden is None else hidden),
    } | ({"ortho_init": False} if ppo.extractor == "features-grid" else {})
