"""Contrastive and classification losses of Dif-VAR (Eq. 1, 2, 6) and VAR's triplet loss.

All take L2-normalised embeddings. For a batch of N pairs, ``z_image`` and ``z_sound`` are
``(N, d)`` float tensors; the 2N views are indexed k = 1..2N as in the paper (images first).
"""

from __future__ import annotations

import torch
import torch.nn.functional as F


def _logits_2n(z_image: torch.Tensor, z_sound: torch.Tensor, temperature: float) -> torch.Tensor:
    """Pairwise ``z_k . z_j / tau`` over the 2N views, self-similarity masked to -inf: ``(2N, 2N)``."""
    if z_image.shape != z_sound.shape or z_image.ndim != 2:
        raise ValueError(
            f"expected two (N, d) tensors of one shape, got {tuple(z_image.shape)} and {tuple(z_sound.shape)}"
        )
    z = torch.cat([z_image, z_sound], dim=0)
    logits = z @ z.T / temperature
    eye = torch.eye(len(z), dtype=torch.bool, device=z.device)
    return logits.masked_fill(eye, float("-inf"))


def supcon_loss(
    z_image: torch.Tensor,
    z_sound: torch.Tensor,
    labels: torch.Tensor,
    temperature: float = 0.1,
    reduction: str = "mean",
) -> torch.Tensor:
    """Supervised contrastive loss over all 2N images and sounds of a batch (Eq. 1).

    Args:
        z_image, z_sound: ``(N, d)`` unit vectors; row i of each is one pair.
        labels: ``(N,)`` int intent ids y (the empty intent is an ordinary id, M).
        reduction: ``"sum"`` is Eq. 1 exactly; ``"mean"`` divides it by 2N.

    Every view has at least one positive (its pair partner), so |P(k)| >= 1.
    """
    y = torch.cat([labels, labels]).to(z_image.device)
    logits = _logits_2n(z_image, z_sound, temperature)
    log_prob = logits - torch.logsumexp(logits, dim=1, keepdim=True)
    pos = (y[:, None] == y[None, :]) & ~torch.eye(len(y), dtype=torch.bool, device=y.device)
    per_anchor = -(log_prob.masked_fill(~pos, 0.0).sum(1) / pos.sum(1))
    return per_anchor.sum() if reduction == "sum" else per_anchor.mean()


def ssc_loss(
    z_image: torch.Tensor, z_sound: torch.Tensor, temperature: float = 0.1, reduction: str = "mean"
) -> torch.Tensor:
    """Self-supervised contrastive loss (Eq. 6): the only positive of a view is its pair partner.

    Used in fine-tuning, where users give (I, S) pairs without intent labels.
    """
    n = len(z_image)
    logits = _logits_2n(z_image, z_sound, temperature)
    partner = torch.cat([torch.arange(n, 2 * n), torch.arange(0, n)]).to(logits.device)
    per_anchor = F.cross_entropy(logits, partner, reduction="none")
    return per_anchor.sum() if reduction == "sum" else per_anchor.mean()


def empty_bce_loss(empty_logits: torch.Tensor, non_empty: torch.Tensor) -> torch.Tensor:
    """BCE of the empty-intent head b^I (Eq. 2): target e = 1 for non-empty, 0 for empty.

    Args:
        empty_logits: ``(N,)`` pre-sigmoid outputs of b^I.
        non_empty: ``(N,)`` {0, 1} labels e.
    """
    return F.binary_cross_entropy_with_logits(empty_logits, non_empty.float())


def triplet_loss(
    anchor: torch.Tensor, positive: torch.Tensor, negative: torch.Tensor, margin: float = 0.5
) -> torch.Tensor:
    """VAR's triplet loss on (I, S+, S-): ``max(0, |a - p|^2 - |a - n|^2 + margin)``, mean."""
    d_pos = (anchor - positive).pow(2).sum(1)
    d_neg = (anchor - negative).pow(2).sum(1)
    return F.relu(d_pos - d_neg + margin).mean()
