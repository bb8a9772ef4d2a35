"""Evaluation: success rate per intent and domain, over several env seeds (Sec. 4.2).

For each seed, one env per intent runs with that goal intent fixed until it has completed
``episodes_per_intent`` episodes; an episode succeeds if ``info["is_success"]`` holds at its
last step. The policy acts deterministically by default. A rate without episodes is ``None``
(JSON ``null``), never NaN.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np
from stable_baselines3.common.vec_env import VecEnv

from difvar.config import EvalConfig


def run_episodes(
    venv: VecEnv,
    act: Callable[[dict[str, np.ndarray]], np.ndarray],
    episodes_per_env: int,
) -> list[list[bool]]:
    """Step ``venv`` with ``act`` until every env has finished ``episodes_per_env`` episodes.

    Returns per env the success flags of its first ``episodes_per_env`` episodes.
    """
    obs = venv.reset()
    results: list[list[bool]] = [[] for _ in range(venv.num_envs)]
    while min(len(r) for r in results) < episodes_per_env:
        obs, _, dones, infos = venv.step(act(obs))
        for i in np.flatnonzero(dones):
            if len(results[i]) < episodes_per_env:
                results[i].append(bool(infos[i].get("is_success", False)))
    return results


def summarize(
    per_intent: dict[str, list[bool]],
    cfg: EvalConfig,
    env: str,
    method: str,
    extra: dict[str, Any] | None = None,
) -> dict[str, Any]:
    """The eval JSON: overall and per-intent success, episode counts, domain, env, method."""
    flat = [s for v in per_intent.values() for s in v]
    return {
        "success_rate": float(np.mean(flat)) if flat else None,
        "per_intent": {k: float(np.mean(v)) if v else None for k, v in per_intent.items()},
        "episodes": len(flat),
        "episodes_per_intent": cfg.episodes_per_intent,
        "seeds": cfg.seeds,
        "domain": cfg.domain,
        "voices": cfg.voices,
        "env": env,
        "method": method,
        "deterministic": cfg.deterministic,
        **(extra or {}),
    }
