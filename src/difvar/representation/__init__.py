"""Dif-VAR: the visual-audio representation (model, losses, pairs, training).

RL reads a representation only through :class:`RewardModel`.
"""

from __future__ import annotations

from typing import Protocol, runtime_checkable

import torch

from difvar.representation.losses import empty_bce_loss, ssc_loss, supcon_loss, triplet_loss
from difvar.representation.model import DifVAR
from difvar.representation.pairs import PairData, collect_pairs, load_pairs, save_pairs
from difvar.representation.train import load_representation, train_representation


@runtime_checkable
class RewardModel(Protocol):
    """What RL needs from a representation: gated embeddings on one sphere (Eq. 3)."""

    embed_dim: int

    def embed_images(self, image: torch.Tensor) -> torch.Tensor:
        """``(N, 3, n, n)`` uint8 -> v^I ``(N, d)`` (zero for predicted-empty views)."""
        ...

    def embed_sounds(self, mfcc: torch.Tensor) -> torch.Tensor:
        """``(N, l, m)`` float32 -> v^S ``(N, d)`` (zero for S = 0)."""
        ...


__all__ = [
    "DifVAR",
    "PairData",
    "RewardModel",
    "collect_pairs",
    "empty_bce_loss",
    "load_pairs",
    "load_representation",
    "save_pairs",
    "ssc_loss",
    "supcon_loss",
    "train_representation",
    "triplet_loss",
]
