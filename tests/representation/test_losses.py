import math

import torch
import torch.nn.functional as F

from difvar.representation.losses import empty_bce_loss, ssc_loss, supcon_loss, triplet_loss


def _rand(n: int, d: int, seed: int) -> tuple[torch.Tensor, torch.Tensor]:
    g = torch.Generator().manual_seed(seed)
    return F.normalize(torch.randn(n, d, generator=g), dim=1), F.normalize(
        torch.randn(n, d, generator=g), dim=1
    )


def supcon_loop(zi: torch.Tensor, zs: torch.Tensor, y: torch.Tensor, tau: float) -> float:
    """Eq. 1 computed literally with Python loops."""
    z = torch.cat([zi, zs]).double()
    lab = torch.cat([y, y]).tolist()
    k_all = range(len(z))
    total = 0.0
    for k in k_all:
        pos = [p for p in k_all if p != k and lab[p] == lab[k]]
        denom = sum(math.exp(float(z[k] @ z[j]) / tau) for j in k_all if j != k)
        total -= sum(math.log(math.exp(float(z[k] @ z[p]) / tau) / denom) for p in pos) / len(pos)
    return total


def ssc_loop(zi: torch.Tensor, zs: torch.Tensor, tau: float) -> float:
    """Eq. 6 computed literally: the positive of view k is its pair partner p(k)."""
    z = torch.cat([zi, zs]).double()
    n = len(zi)
    total = 0.0
    for k in range(2 * n):
        p = (k + n) % (2 * n)
        denom = sum(math.exp(float(z[k] @ z[j]) / tau) for j in range(2 * n) if j != k)
        total -= math.log(math.exp(float(z[k] @ z[p]) / tau) / denom)
    return total


def test_supcon_matches_equation_1() -> None:
    for seed, tau in ((0, 0.1), (1, 0.5), (2, 1.0)):
        zi, zs = _rand(9, 5, seed)
        y = torch.tensor([0, 1, 2, 0, 1, 4, 4, 2, 0])
        ref = supcon_loop(zi, zs, y, tau)
        got = supcon_loss(zi, zs, y, tau, reduction="sum").item()
        assert abs(got - ref) < 1e-3 * max(1, abs(ref))
        assert abs(supcon_loss(zi, zs, y, tau).item() - ref / 18) < 1e-4 * max(1, abs(ref))


def test_ssc_matches_equation_6() -> None:
    zi, zs = _rand(7, 4, 3)
    ref = ssc_loop(zi, zs, 0.2)
    assert abs(ssc_loss(zi, zs, 0.2, reduction="sum").item() - ref) < 1e-3 * abs(ref)


def test_supcon_rewards_aligned_embeddings() -> None:
    y = torch.tensor([0, 1, 2, 3] * 4)
    proto = F.normalize(torch.eye(8)[:4], dim=1)
    aligned = supcon_loss(proto[y], proto[y], y, 0.1)
    zi, zs = _rand(16, 8, 5)
    assert aligned < supcon_loss(zi, zs, y, 0.1)


def test_bce_and_triplet() -> None:
    logits = torch.tensor([10.0, -10.0])
    assert empty_bce_loss(logits, torch.tensor([1, 0])) < 1e-3
    assert empty_bce_loss(logits, torch.tensor([0, 1])) > 5
    a = torch.tensor([[1.0, 0.0]])
    assert triplet_loss(a, a, -a, margin=0.5) == 0
    assert triplet_loss(a, -a, a, margin=0.5) > 4
