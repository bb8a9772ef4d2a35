"""Checks that can catch a wrong result, shared by the tests (instead of ``0 <= rate <= 1``)."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import pytest
import torch
from tensorboard.backend.event_processing.event_accumulator import EventAccumulator


def assert_rates_add_up(res: dict[str, Any]) -> None:
    """An evaluation record: every rate is whole successes out of its episodes, and the overall
    rate is the mean of the per-intent rates (each intent runs the same number of episodes)."""
    per = list(res["per_intent"].values())
    n = int(res["episodes"])
    each = n / len(per)
    assert each == int(each), res
    for rate in per:
        assert rate * each == pytest.approx(round(rate * each), abs=1e-9), res
    assert res["success_rate"] * n == pytest.approx(round(res["success_rate"] * n), abs=1e-9)
    assert res["success_rate"] == pytest.approx(float(np.mean(per)), abs=1e-9)


def assert_whole_fraction(rate: float, n: int) -> None:
    """``rate`` is some whole count out of ``n`` (a fraction a wrong normalisation would miss)."""
    assert n > 0 and 0 <= rate * n <= n, (rate, n)
    assert rate * n == pytest.approx(round(rate * n), abs=1e-9), (rate, n)


def nearest_centroid_accuracy(rep: Path, features: np.ndarray, labels: np.ndarray) -> float:
    """A saved Dif-VAR's sound accuracy, computed here: the highest cosine to its centroids."""
    from difvar.representation import load_representation

    model = load_representation(rep).eval()
    with torch.no_grad():
        z = model.encode_sound(torch.as_tensor(features))[1]
    c = torch.nn.functional.normalize(model.centroids, dim=1)
    return float((torch.argmax(z @ c.T, dim=1).numpy() == labels).mean())


def last_scalars(run: Path, prefix: str) -> dict[str, float]:
    """The last value of every TensorBoard scalar under ``prefix`` in ``run/tb`` (what a
    training run logged, to check it against what it wrote elsewhere)."""
    out: dict[str, float] = {}
    for events in sorted((run / "tb").rglob("events.out.tfevents.*")):
        acc = EventAccumulator(str(events))
        acc.Reload()
        for tag in acc.Tags()["scalars"]:
            if tag.startswith(prefix):
                out[tag] = acc.Scalars(tag)[-1].value
    return out
