"""Dif-VAR (F) in the other worlds, before and after fine-tuning by a (simulated) non-expert.

    python benchmarks/worlds.py --env desk [--steps 150000] [--labels 0,50,150,300]
                                [--ft-rl-steps 30000] [--pairs 8000] [--rep-epochs 8]

For one env: collects pairs, trains Dif-VAR and a flat PPO policy in the original domain
(``difvar.experiments.finetune.train_base``), evaluates it in the original domain, then runs
the fine-tuning experiment (``difvar experiment finetune``: K user pairs from the unseen domain,
Alg. 1, evaluation in the unseen domain; K = 0 is the policy before fine-tuning). Resumable:
rerun the same command and finished stages are kept. Prints and writes
``benchmarks/results/worlds_<env>.json``; the run folder is ``runs/worlds-<env>/``.
"""

from __future__ import annotations

import argparse
import json
import os
import time
from pathlib import Path

os.environ.setdefault("OMP_NUM_THREADS", "1")

from difvar.config import EvalConfig, FinetuneConfig  # noqa: E402
from difvar.experiments.finetune import finetune_experiment, train_base  # noqa: E402
from difvar.methods import get_method  # noqa: E402
from difvar.utils import read_json, write_json  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
RESULTS = ROOT / "benchmarks" / "results"


def main() -> None:
    ap = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    ap.add_argument("--env", required=True, help="desk, home, row-real or row")
    ap.add_argument("--steps", type=int, default=150_000, help="PPO steps of the base policy")
    ap.add_argument("--pairs", type=int, default=8_000, help="Dif-VAR training pairs")
    ap.add_argument("--rep-epochs", type=int, default=30)
    ap.add_argument("--reward", default="ic+", help="base RL reward: i, ic, i+, ic+")
    ap.add_argument("--labels", default="0,50,150,300", help="label budgets (user pairs)")
    ap.add_argument("--ft-rl-steps", type=int, default=30_000, help="RL steps per budget")
    ap.add_argument(
        "--ft-reward", default=None, help="fine-tuning reward (default: the base run's)"
    )
    ap.add_argument("--old-pairs", type=int, default=2_000)
    ap.add_argument("--episodes-per-intent", type=int, default=25)
    ap.add_argument("--run", type=Path, default=None, help="default runs/worlds-<env>")
    args = ap.parse_args()
    run = args.run or ROOT / "runs" / f"worlds-{args.env}"
    t0 = time.time()
    policy = train_base(
        args.env, run / "base", args.steps, args.pairs, args.rep_epochs, args.reward
    )
    t_base = time.time() - t0
    method = get_method("difvar-flat")
    ev_path = policy / "eval-original.json"
    trained = read_json(policy / "run.json").get("steps")
    ev_orig = read_json(ev_path) if ev_path.is_file() else None
    if ev_orig is None or ev_orig.get("steps") != trained:  # missing or older than the policy
        ev_orig = method.evaluate(
            policy, EvalConfig(domain="original", episodes_per_intent=args.episodes_per_intent)
        )
    labels = sorted({int(x) for x in args.labels.split(",") if x.strip()})
    t1 = time.time()
    res = finetune_experiment(
        policy,
        run / "finetune",
        labels,
        rl_steps=args.ft_rl_steps,
        episodes_per_intent=args.episodes_per_intent,
        finetune=FinetuneConfig(old_pairs=args.old_pairs, reward=args.ft_reward),  # type: ignore[arg-type]
    )
    info = read_json(policy / "run.json")
    out = {
        "env": args.env,
        "sounds": info.get("sounds"),
        "method": "difvar-flat",
        "pairs": args.pairs,
        "rep_metrics": read_json(run / "base" / "rep" / "rep-metrics.json"),
        "base_rl_steps": info.get("steps"),
        "base_reward": args.reward,
        "base_rl_wall_seconds": info.get("wall_seconds"),
        "base_rl_steps_per_second": info.get("steps_per_second"),
        "success_original": ev_orig["success_rate"],
        "per_intent_original": ev_orig["per_intent"],
        "finetune_rl_steps_per_budget": args.ft_rl_steps,
        "finetune_reward": args.ft_reward,
        "unseen": [
            {
                "labels": c["labels"],
                "success_rate": c["success_rate"],
                "per_intent": c["per_intent"],
                "label_usage": c["label_usage"],
                "wall_seconds": c["wall_seconds"],
            }
            for c in sorted(res["cells"].values(), key=lambda c: c["labels"])
        ],
        "episodes_per_intent": args.episodes_per_intent,
        "wall_seconds_this_call": {
            "base": round(t_base, 1),
            "finetune": round(time.time() - t1, 1),
        },
        "note": "deterministic policy; the unseen domain of each env (README, Worlds); "
        "fine-tuning = Alg. 1 with a simulated non-expert (difvar collect-user-pairs)",
    }
    RESULTS.mkdir(parents=True, exist_ok=True)
    write_json(RESULTS / f"worlds_{args.env}.json", out)
    print(json.dumps({k: out[k] for k in ("env", "base_rl_steps", "success_original", "unseen")}))


if __name__ == "__main__":
    main()
