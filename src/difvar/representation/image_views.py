"""Random views of camera images for Dif-VAR's image branch while it trains or fine-tunes.

* :func:`random_shift`: every image shifted by up to ``image_shift`` px (the paper's
  augmentation, always on).
* :func:`augment_images`: a ``cfg.image_augment`` share of the images seen as another camera
  would see them: a zoom in or out by up to ``image_zoom`` (a field of view or distance not in
  the pairs) and brightness, contrast and per-channel colour gains by up to ``image_jitter``
  (other light, another table or wall colour). A user shows the robot a few hundred views of a
  new place (Alg. 1); these views keep the image branch from learning those few by heart.

Both take and return ``(N, 3, n, n)`` pixel values 0-255 (uint8 in, float32 out when
changed); the image encoder scales them.
"""

from __future__ import annotations

import torch
from torch import nn

from difvar.config import RepTrainConfig


def random_shift(images: torch.Tensor, max_shift: int, gen: torch.Generator) -> torch.Tensor:
    """Shift each image by up to ``max_shift`` px (replicate padding), ``(N, 3, n, n)``.

    Returns float pixel values 0-255 (the image encoder scales them), or ``images`` as they
    are for ``max_shift`` 0.
    """
    if max_shift <= 0:
        return images
    n, _, h, w = images.shape
    pad = nn.functional.pad(images.float(), (max_shift,) * 4, mode="replicate")
    dx = torch.randint(0, 2 * max_shift + 1, (n,), generator=gen)
    dy = torch.randint(0, 2 * max_shift + 1, (n,), generator=gen)
    return torch.stack([pad[i, :, dy[i] : dy[i] + h, dx[i] : dx[i] + w] for i in range(n)])


def _uniform(
    n: int, spread: float, gen: torch.Generator, shape: tuple[int, ...] = ()
) -> torch.Tensor:
    """``(n, *shape)`` factors uniform in ``[1 - spread, 1 + spread]``."""
    return 1.0 + spread * (2.0 * torch.rand((n, *shape), generator=gen) - 1.0)


def camera_view(
    images: torch.Tensor, zoom: float, jitter: float, gen: torch.Generator
) -> torch.Tensor:
    """Every image of ``(N, 3, n, n)`` (0-255) zoomed by a factor in ``[1 - zoom, 1 + zoom]``
    about a centre moved by up to the margin a zoom-in leaves (border pixels fill a zoom-out),
    then brightness x ``b``, contrast about its mean x ``c`` and each channel x ``g``, all
    uniform in ``[1 - jitter, 1 + jitter]``; clipped to 0-255. Float32 out."""
    x = images.float()
    n = len(x)
    if zoom > 0:
        scale = _uniform(n, zoom, gen)  # > 1: the camera sees more (zoom out)
        margin = (1.0 - scale).clamp(min=0.0)  # how far a zoom-in may move its window
        shift = margin[:, None] * (2.0 * torch.rand((n, 2), generator=gen) - 1.0)
        theta = torch.zeros(n, 2, 3)
        theta[:, 0, 0] = scale
        theta[:, 1, 1] = scale
        theta[:, :, 2] = shift
        grid = nn.functional.affine_grid(theta, list(x.shape), align_corners=False)
        x = nn.functional.grid_sample(x, grid, padding_mode="border", align_corners=False)
    if jitter > 0:
        mean = x.mean(dim=(1, 2, 3), keepdim=True)
        contrast = _uniform(n, jitter, gen, (1, 1, 1))
        gains = _uniform(n, jitter, gen, (1, 1, 1)) * _uniform(n, jitter, gen, (3, 1, 1))
        x = ((x - mean) * contrast + mean) * gains
    return x.clamp(0.0, 255.0)


def augment_images(images: torch.Tensor, cfg: RepTrainConfig, gen: torch.Generator) -> torch.Tensor:
    """A training batch's images ``(N, 3, n, n)``: each shifted (``cfg.image_shift``), and a
    ``cfg.image_augment`` share of them seen as another camera (:func:`camera_view`).
    Unchanged but for the shift when ``image_augment`` is 0 (the paper)."""
    x = random_shift(images, cfg.image_shift, gen)
    if cfg.image_augment <= 0:
        return x
    pick = torch.rand(len(x), generator=gen) < cfg.image_augment
    if not pick.any():
        return x
    out = x.float().clone()
    out[pick] = camera_view(out[pick], cfg.image_zoom, cfg.image_jitter, gen)
    return out
