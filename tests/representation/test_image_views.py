"""Random camera views for Dif-VAR's image branch (difvar.representation.image_views)."""

import torch

from difvar.config import RepTrainConfig
from difvar.representation.image_views import augment_images, camera_view, random_shift


def _square(n: int = 8, size: int = 32, half: int = 6) -> torch.Tensor:
    """``(n, 3, size, size)`` uint8: a bright square in the middle of a dark image."""
    x = torch.full((n, 3, size, size), 40, dtype=torch.uint8)
    c = size // 2
    x[:, :, c - half : c + half, c - half : c + half] = 200
    return x


def test_a_camera_view_without_zoom_or_jitter_is_the_image() -> None:
    x = _square()
    out = camera_view(x, 0.0, 0.0, torch.Generator().manual_seed(0))
    assert out.dtype == torch.float32
    torch.testing.assert_close(out, x.float())


def test_zooming_out_shrinks_what_the_camera_sees_and_zooming_in_grows_it() -> None:
    """A zoom in [1 - z, 1 + z]: the square's area changes by up to (1 +- z)^-2, both ways
    across a batch; pixel values stay in 0-255."""
    x = _square(n=64)
    out = camera_view(x, 0.3, 0.0, torch.Generator().manual_seed(1))
    area = (out[:, 0] > 120).float().sum(dim=(1, 2))
    base = float((x[0, 0] > 120).sum())
    assert (area < 0.9 * base).any() and (area > 1.1 * base).any()
    assert (area >= base / 1.3**2 * 0.8).all() and (area <= base / 0.7**2 * 1.2).all()
    assert out.min() >= 0 and out.max() <= 255


def test_jitter_changes_light_and_colour_within_its_range() -> None:
    x = _square(n=64)
    out = camera_view(x, 0.0, 0.25, torch.Generator().manual_seed(2))
    ratio = out.mean(dim=(2, 3)) / x.float().mean(dim=(2, 3))  # per image and channel
    assert ratio.std() > 0.05  # the views differ
    assert (ratio > 0.75**2 - 1e-6).all() and (ratio < 1.25**2 + 1e-6).all()
    assert (ratio[:, 0] != ratio[:, 1]).any()  # channels get their own gains


def test_augment_images_is_the_shift_alone_at_zero_and_changes_its_share_otherwise() -> None:
    x = _square(n=200)
    plain = augment_images(x, RepTrainConfig(), torch.Generator().manual_seed(3))
    torch.testing.assert_close(plain, random_shift(x, 2, torch.Generator().manual_seed(3)))
    cfg = RepTrainConfig(image_augment=0.5, image_shift=0)
    out = augment_images(x, cfg, torch.Generator().manual_seed(3))
    changed = (out != x.float()).flatten(1).any(1).float().mean()
    assert 0.35 < float(changed) < 0.65
    again = augment_images(x, cfg, torch.Generator().manual_seed(3))
    torch.testing.assert_close(out, again)  # the same generator state, the same views
