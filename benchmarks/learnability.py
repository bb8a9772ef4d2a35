"""Is a world learnable from its intrinsic reward? Random policy vs scripted solver, per domain.

    python benchmarks/learnability.py [--envs desk home row-real row] [--episodes 200]
                                      [--env-kwargs '{"start": "anywhere"}'] [--tag v2]

For each env and domain, with goals spread evenly over the intents:

* ``random``: uniform random actions. ``success_rate`` (read at the episode's end, as the
  evaluation does), ``goal_seen_rate`` (episodes in which the view's intent ever equals the goal:
  the steps on which Dif-VAR's reward r^i = v^I . v^S_g can pay; for Home and Desk that is the
  goal's *effect*, e.g. a lit lamp) and ``goal_seen_step_fraction`` (the share of all steps).
  A task that random exploration never completes within an episode gives PPO nothing under a
  sparse reward.
* ``solver``: the privileged scripted solver (``env.oracle_action()``): ``success_rate`` and
  ``median_steps_to_success`` (first step whose ``info["is_success"]`` is true), and that
  step's 90th percentile and maximum (``p90_steps_to_success``, ``max_steps_to_success``),
  which a shorter episode (``--env-kwargs '{"episode_length": N}'``) must leave room for.

Writes ``benchmarks/results/learnability[_TAG].json`` and prints it.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import time
from pathlib import Path
from typing import Any

os.environ.setdefault("OMP_NUM_THREADS", "1")

import numpy as np  # noqa: E402

from difvar.envs import DOMAINS, make_env  # noqa: E402
from difvar.envs.base import CommandEnv  # noqa: E402
from difvar.utils import write_json  # noqa: E402

RESULTS = Path(__file__).parent / "results"


def episode_stats(env: CommandEnv, episodes: int, policy: str, seed: int) -> dict[str, Any]:
    """``episodes`` episodes of ``policy`` (``random`` or ``solver``), goals cycling over intents."""
    env.action_space.seed(seed)
    success, seen, seen_steps, steps_total, first_success = [], [], 0, 0, []
    for e in range(episodes):
        goal = e % env.n_intents
        obs, info = env.reset(seed=seed * 100_003 + e, options={"goal": goal})
        ever_seen = info["view_intent"] == goal
        t_success = None
        done = False
        while not done:
            a = env.oracle_action() if policy == "solver" else env.action_space.sample()
            obs, _, term, trunc, info = env.step(a)
            steps_total += 1
            hit = info["view_intent"] == goal
            seen_steps += int(hit)
            ever_seen |= hit
            if info["is_success"] and t_success is None:
                t_success = int(info["t"])
            done = term or trunc
        success.append(bool(info["is_success"]))
        seen.append(bool(ever_seen))
        if t_success is not None:
            first_success.append(t_success)
    out: dict[str, Any] = {
        "episodes": episodes,
        "success_rate": float(np.mean(success)),
        "goal_seen_rate": float(np.mean(seen)),
        "goal_seen_step_fraction": seen_steps / max(1, steps_total),
        "mean_episode_steps": steps_total / episodes,
    }
    if policy == "solver":
        out["median_steps_to_success"] = (
            float(statistics.median(first_success)) if first_success else None
        )
        # The tail of the solver's path: a horizon shorter than it cuts tasks off.
        out["p90_steps_to_success"] = (
            float(np.percentile(first_success, 90)) if first_success else None
        )
        out["max_steps_to_success"] = max(first_success) if first_success else None
    return out


def main() -> None:
    ap = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    ap.add_argument("--envs", nargs="+", default=["desk", "home", "row-real", "row"])
    ap.add_argument("--episodes", type=int, default=200, help="random-policy episodes per domain")
    ap.add_argument("--solver-episodes", type=int, default=40, help="solver episodes per domain")
    ap.add_argument("--env-kwargs", default="{}", help="JSON env kwargs (e.g. a start option)")
    ap.add_argument("--tag", default="", help="suffix of the results file")
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args()
    kwargs = json.loads(args.env_kwargs)
    res: dict[str, Any] = {"env_kwargs": kwargs}
    for name in args.envs:
        res[name] = {}
        for domain in DOMAINS:
            env = make_env(name, domain=domain, **kwargs)
            t0 = time.time()
            res[name][domain] = {
                "random": episode_stats(env, args.episodes, "random", args.seed),
                "solver": episode_stats(env, args.solver_episodes, "solver", args.seed + 1),
                "episode_length": env.episode_length,
                "wall_seconds": round(time.time() - t0, 1),
            }
            env.close()
            print(json.dumps({name: {domain: res[name][domain]}}), flush=True)
    out = RESULTS / f"learnability{'_' + args.tag if args.tag else ''}.json"
    write_json(out, res)
    print(f"wrote {out}")


if __name__ == "__main__":
    main()
