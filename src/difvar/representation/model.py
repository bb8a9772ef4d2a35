"""The Dif-VAR network (Sec. 3.1, Fig. 2a): two encoders, two projection heads, an empty head.

* f^I: image ``(N, 3, n, n)`` uint8 -> h^I ``(N, d_I)``; f^S: MFCC ``(N, l, m)`` -> h^S ``(N, d_S)``.
* g^I, g^S: h -> z ``(N, d)``, L2-normalised onto the unit sphere.
* b^I: h^I -> logit of "non-empty" (e = 1).
* Gating (Eq. 3): v^I = 1{sigmoid(b^I) >= 0.5} z^I, v^S = 1{S != 0} z^S.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
import torch
import torch.nn.functional as F
from torch import nn

from difvar.audio.features import MFCC_STD_FLOOR, is_silence
from difvar.config import ImageFeatures, RepModelConfig

EMBED_BATCH = 512  # inputs per forward pass when embedding without gradients


def _conv_stack(
    in_ch: int, channels: tuple[int, ...], first_kernel: int, norm: str = "none"
) -> nn.Sequential:
    layers: list[nn.Module] = []
    c = in_ch
    for i, out in enumerate(channels):
        k = first_kernel if i == 0 else 3
        layers.append(nn.Conv2d(c, out, k, stride=2, padding=k // 2))
        if norm == "group":
            layers.append(nn.GroupNorm(min(8, out), out))
        layers.append(nn.ReLU(inplace=True))
        c = out
    return nn.Sequential(*layers)


class MFCCStandardisation(nn.Module):
    """A module whose MFCC input ``(N, l, m)`` is standardised per coefficient with statistics
    of the training sounds (:func:`difvar.audio.features.mfcc_stats`).

    They are buffers ``mfcc_mean`` and ``mfcc_std`` ``(m,)``, so a checkpoint carries them; the
    std is floored at ``MFCC_STD_FLOOR`` (a coefficient constant over the sounds).
    """

    def _init_stats(self, n_mfcc: int) -> None:
        self.register_buffer("mfcc_mean", torch.zeros(n_mfcc))
        self.register_buffer("mfcc_std", torch.ones(n_mfcc))

    def set_stats(self, mean: Any, std: Any) -> None:
        """Store ``(m,)`` mean and std (arrays or lists); the std floored. Statistics of a hybrid
        input's ``m + word_bins`` columns keep their MFCC part (words are not standardised)."""
        m = self.mfcc_mean.numel()
        mean, std = np.asarray(mean, np.float32)[:m], np.asarray(std, np.float32)[:m]
        self.mfcc_mean.copy_(torch.as_tensor(mean, dtype=torch.float32))
        self.mfcc_std.copy_(torch.as_tensor(np.maximum(std, MFCC_STD_FLOOR), dtype=torch.float32))

    def standardise(self, mfcc: torch.Tensor) -> torch.Tensor:
        """``(N, l, m)`` -> the standardised MFCC, same shape."""
        return (mfcc - self.mfcc_mean) / self.mfcc_std


class ImageEncoder(nn.Module):
    """f^I: a stride-2 CNN on ``(N, 3, n, n)`` uint8 images -> ``(N, hidden_dim)``."""

    def __init__(self, cfg: RepModelConfig) -> None:
        super().__init__()
        self.conv = _conv_stack(3, cfg.image_channels, first_kernel=5, norm=cfg.norm)
        with torch.no_grad():
            n = self.conv(torch.zeros(1, 3, cfg.image_size, cfg.image_size)).numel()
        self.map_dim = int(n)  # the last convolution map, flattened (channels x 4 x 4 at 64 px)
        self.fc = nn.Sequential(nn.Flatten(), nn.Linear(n, cfg.hidden_dim), nn.ReLU(inplace=True))

    def forward(self, image: torch.Tensor) -> torch.Tensor:
        """``(N, 3, n, n)`` pixel values 0-255 (uint8, or float after augmentation)."""
        return self.forward_with_map(image)[1]

    def forward_with_map(self, image: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """``(N, 3, n, n)`` -> (last convolution map flattened ``(N, map_dim)``, post-ReLU;
        h^I ``(N, hidden_dim)``) in one pass."""
        conv_map = self.conv(image.float() / 255.0).flatten(1)
        return conv_map, self.fc(conv_map)


class SoundEncoder(MFCCStandardisation):
    """f^S: a CNN on MFCC ``(N, l, m)`` -> ``(N, hidden_dim)``, standardised first
    (:class:`MFCCStandardisation`).

    With ``cfg.word_bins`` > 0 (the hybrid front end) the input is ``(N, l, m + word_bins)``:
    the last columns are the ASR's word vector (:mod:`difvar.audio.words`, the same in every
    frame), which a linear layer maps to ``(N, hidden_dim)`` and adds to the CNN's features.
    """

    def __init__(self, cfg: RepModelConfig) -> None:
        super().__init__()
        self._init_stats(cfg.n_mfcc)
        self.n_mfcc, self.word_bins = cfg.n_mfcc, cfg.word_bins
        self.conv = _conv_stack(1, cfg.sound_channels, first_kernel=3, norm=cfg.norm)
        self.fc = nn.Sequential(
            nn.AdaptiveAvgPool2d((4, 2)),
            nn.Flatten(),
            nn.Linear(cfg.sound_channels[-1] * 8, cfg.hidden_dim),
            nn.ReLU(inplace=True),
        )
        if cfg.word_bins:
            self.words = nn.Sequential(
                nn.Linear(cfg.word_bins, cfg.word_hidden),
                nn.ReLU(inplace=True),
                nn.Linear(cfg.word_hidden, cfg.hidden_dim),
                nn.ReLU(inplace=True),
            )

    def forward(self, sound: torch.Tensor) -> torch.Tensor:
        if sound.shape[-1] != self.n_mfcc + self.word_bins:
            raise ValueError(
                f"f^S expects {self.n_mfcc} MFCC + {self.word_bins} word columns per frame, got "
                f"{sound.shape[-1]} (a sound set made with another front end?)"
            )
        h = self.fc(self.conv(self.standardise(sound[..., : self.n_mfcc]).unsqueeze(1)))
        if self.word_bins:
            h = h + self.words(sound[:, 0, self.n_mfcc :])
        return h


def _head(cfg: RepModelConfig) -> nn.Sequential:
    return nn.Sequential(
        nn.Linear(cfg.hidden_dim, cfg.proj_hidden),
        nn.ReLU(inplace=True),
        nn.Linear(cfg.proj_hidden, cfg.embed_dim),
    )


@dataclass
class DifVAROutput:
    """Everything one forward pass gives (all ``(N, ...)`` tensors)."""

    h_image: torch.Tensor
    z_image: torch.Tensor
    empty_logit: torch.Tensor
    h_sound: torch.Tensor
    z_sound: torch.Tensor


class DifVAR(nn.Module):
    """Dif-VAR: image and sound branches mapping into one unit hypersphere (Fig. 2a-b)."""

    def __init__(self, cfg: RepModelConfig) -> None:
        super().__init__()
        self.cfg = cfg
        self.f_image = ImageEncoder(cfg)
        self.f_sound = SoundEncoder(cfg)
        self.g_image = _head(cfg)
        self.g_sound = _head(cfg)
        self.b_image = nn.Linear(cfg.hidden_dim, 1)
        self.register_buffer("centroids", torch.zeros(0, cfg.embed_dim))

    def encode_image(
        self, image: torch.Tensor, features: ImageFeatures = "hidden"
    ) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        """``(N, 3, n, n)`` -> (image features, z^I unit, b^I logit ``(N,)``).

        The features are h^I ``(N, hidden_dim)`` or, with ``features="map"``, the encoder's
        last convolution map ``(N, map_dim)`` (:meth:`image_features_dim`).
        """
        conv_map, h = self.f_image.forward_with_map(image)
        out = h if features == "hidden" else conv_map
        return out, F.normalize(self.g_image(h), dim=1), self.b_image(h).squeeze(1)

    def encode_sound(self, mfcc: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """``(N, l, m)`` -> (h^S, z^S unit)."""
        h = self.f_sound(mfcc)
        return h, F.normalize(self.g_sound(h), dim=1)

    def forward(self, image: torch.Tensor, mfcc: torch.Tensor) -> DifVAROutput:
        hi, zi, e = self.encode_image(image)
        hs, zs = self.encode_sound(mfcc)
        return DifVAROutput(hi, zi, e, hs, zs)

    @torch.no_grad()
    def embed_images(self, image: torch.Tensor) -> torch.Tensor:
        """v^I (Eq. 3): z^I where b^I predicts non-empty, else the zero vector. ``(N, d)``."""
        _, z, e = self.encode_image(image)
        return z * (e >= 0.0).float().unsqueeze(1)  # sigmoid(e) >= 0.5  <=>  e >= 0

    @torch.no_grad()
    def embed_images_with_features(
        self, image: torch.Tensor, features: ImageFeatures = "hidden"
    ) -> tuple[torch.Tensor, torch.Tensor]:
        """``(N, 3, n, n)`` -> (image features ``(N, image_features_dim(features))``, v^I
        ``(N, d)``) in one forward pass.

        The features are what a ``features`` policy reads (the frozen encoder the reward
        already runs; ``difvar.rl.policy``): h^I, the image encoder's output, or its last
        convolution map (``PPOConfig.image_features``).
        """
        f, z, e = self.encode_image(image, features)
        return f, z * (e >= 0.0).float().unsqueeze(1)

    @property
    def feature_dim(self) -> int:
        """Size of h^I, the image features of :meth:`embed_images_with_features`."""
        return self.cfg.hidden_dim

    def image_features_dim(self, features: ImageFeatures = "hidden") -> int:
        """Size of the image features ``features`` (h^I, or the flattened convolution map)."""
        return self.cfg.hidden_dim if features == "hidden" else self.f_image.map_dim

    @torch.no_grad()
    def embed_sounds(self, mfcc: torch.Tensor) -> torch.Tensor:
        """v^S (Eq. 3): z^S for real sounds, the zero vector for S = 0. ``(N, d)``."""
        _, z = self.encode_sound(mfcc)
        return z * (~is_silence(mfcc)).float().unsqueeze(1)

    @torch.no_grad()
    def classify(self, v: torch.Tensor) -> torch.Tensor:
        """Nearest-centroid intent by cosine (Eq. 7): ``(N, d)`` -> ``(N,)`` ids; -1 for v = 0."""
        if len(self.centroids) == 0:
            raise RuntimeError("model has no centroids; train it or call set_centroids first")
        c = F.normalize(self.centroids, dim=1)
        ids = (v @ c.T).argmax(1)
        return torch.where(v.abs().amax(1) > 0, ids, torch.full_like(ids, -1))

    def _load_from_state_dict(self, state_dict, prefix, *args, **kwargs):  # type: ignore[no-untyped-def]
        # The number of centroids (intents) is known only from the checkpoint: resize first.
        key = prefix + "centroids"
        if key in state_dict:
            self.centroids = torch.zeros_like(state_dict[key], device=self.centroids.device)
        super()._load_from_state_dict(state_dict, prefix, *args, **kwargs)

    def set_centroids(self, centroids: torch.Tensor) -> None:
        """Store per-intent centroids C_i ``(M, d)`` (saved with the weights)."""
        self.centroids = centroids.detach().to(self.centroids.device).float()

    @property
    def embed_dim(self) -> int:
        return self.cfg.embed_dim
