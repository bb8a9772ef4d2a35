"""Sample efficiency on Row + Wordset: success on unseen speakers vs PPO steps.

    python benchmarks/row_learning.py --steps 1000000 [--eval-every 100000] [--run DIR]

Collects pairs, trains Dif-VAR, then trains PPO in chunks, evaluating on unseen speakers
after each chunk. Resumable: rerun the same command and it continues from the last chunk.
Writes ``benchmarks/results/row_learning.json`` and ``row_learning.png`` after every point,
and at the end copies the trained Dif-VAR and policy into ``checkpoints/row-wordset/``.
"""

from __future__ import annotations

import argparse
import os
import shutil
import time
from pathlib import Path

import yaml

os.environ.setdefault("OMP_NUM_THREADS", "1")

from difvar.config import (  # noqa: E402
    CollectConfig,
    EvalConfig,
    PPOConfig,
    RepTrainConfig,
    RLConfig,
)
from difvar.methods import get_method  # noqa: E402
from difvar.pipeline import collect, train_rep  # noqa: E402
from difvar.representation import load_representation  # noqa: E402
from difvar.representation.train import centroid_geometry  # noqa: E402
from difvar.utils import atomic_path, read_json, write_json  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
RESULTS = ROOT / "benchmarks" / "results"


def plot(points: list[dict[str, float]], path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(5, 3.4))
    ax.plot(
        [p["steps"] for p in points],
        [100 * p["success_rate"] for p in points],
        "o-",
        label="Dif-VAR (F), greedy actions",
    )
    sampled = [p for p in points if p.get("success_rate_stochastic") is not None]
    if sampled:
        ax.plot(
            [p["steps"] for p in sampled],
            [100 * p["success_rate_stochastic"] for p in sampled],
            "s--",
            label="sampled actions",
        )
    ax.axhline(95, color="grey", ls="--", lw=0.8, label="target 95 %")
    ax.set_xlabel("PPO env steps")
    ax.set_ylabel("success rate (%)")
    ax.set_ylim(0, 102)
    ax.set_title("Row + Wordset, unseen speakers")
    ax.legend(loc="lower right")
    fig.tight_layout()
    with atomic_path(path, suffix=".png") as tmp:
        fig.savefig(tmp, dpi=110)
    plt.close(fig)


def main() -> None:
    ap = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    ap.add_argument("--steps", type=int, default=1_000_000)
    ap.add_argument("--eval-every", type=int, default=100_000)
    ap.add_argument("--pairs", type=int, default=20_000)
    ap.add_argument("--rep-epochs", type=int, default=10)
    ap.add_argument(
        "--temperature", type=float, default=None, help="SupCon tau (default: RepTrainConfig's)"
    )
    ap.add_argument(
        "--extractor", default="nature", help="policy image features: nature, keypoints"
    )
    ap.add_argument("--reward", default="ic+", help="i, ic, i+ or ic+ (see difvar.rl.reward)")
    ap.add_argument(
        "--pairs-file", type=Path, default=None, help="reuse this pairs file instead of collecting"
    )
    ap.add_argument("--episodes-per-intent", type=int, default=50)
    ap.add_argument("--run", type=Path, default=ROOT / "runs" / "row-learning")
    ap.add_argument("--checkpoint-dir", type=Path, default=ROOT / "checkpoints" / "row-wordset")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument(
        "--name", default="row_learning", help="results file stem under benchmarks/results/"
    )
    ap.add_argument(
        "--no-checkpoint", action="store_true", help="do not copy the run to --checkpoint-dir"
    )
    args = ap.parse_args()
    run = args.run
    run.mkdir(parents=True, exist_ok=True)
    t0 = time.time()
    if args.pairs_file is not None and not (run / "pairs.h5").is_file():
        shutil.copyfile(args.pairs_file, run / "pairs.h5")
    if not (run / "pairs.h5").is_file():
        collect(
            CollectConfig(env="row", sounds="wordset", n=args.pairs, seed=args.seed),
            run / "pairs.h5",
        )
    if not (run / "rep" / "rep.pt").is_file():
        train_rep(
            run / "pairs.h5",
            run / "rep",
            RepTrainConfig(
                epochs=args.rep_epochs,
                seed=args.seed,
                **({} if args.temperature is None else {"temperature": args.temperature}),
            ),
            "wordset",
        )
    rep_metrics = read_json(run / "rep" / "rep-metrics.json")
    if "centroid_cos" not in rep_metrics:  # runs trained before the metric existed
        model = load_representation(run / "rep" / "rep.pt", "cpu")
        rep_metrics.update(centroid_geometry(model.centroids.numpy()))
    rep_cfg = yaml.safe_load((run / "rep" / "config.yaml").read_text(encoding="utf-8"))
    method = get_method("difvar-flat")
    out_json = RESULTS / f"{args.name}.json"
    state = read_json(run / "points.json") if (run / "points.json").is_file() else {"points": []}
    done = {p["steps"] for p in state["points"]}
    targets = list(range(args.eval_every, args.steps + 1, args.eval_every))
    if not targets or targets[-1] != args.steps:
        targets.append(args.steps)
    for target in targets:
        if target in done:
            continue
        cfg = RLConfig(
            env="row",
            sounds="wordset",
            steps=target,
            seed=args.seed,
            reward=args.reward,
            ppo=PPOConfig(extractor=args.extractor),
        )
        info = method.train(cfg, run / "policy", rep=run / "rep")
        final = target == targets[-1]
        ev_cfg = EvalConfig(
            domain="unseen",
            episodes_per_intent=args.episodes_per_intent,
            seeds=3 if final else 1,
        )
        ev = method.evaluate(run / "policy", ev_cfg)
        ev_s = method.evaluate(run / "policy", ev_cfg.model_copy(update={"deterministic": False}))
        state["points"].append(
            {
                "steps": target,
                "success_rate": ev["success_rate"],
                "episodes": ev["episodes"],
                "per_intent": ev["per_intent"],
                "success_rate_stochastic": ev_s["success_rate"],
                "per_intent_stochastic": ev_s["per_intent"],
                "wall_seconds": info["wall_seconds"],
            }
        )
        write_json(run / "points.json", state)
        result = {
            "domain": "unseen",
            "env": "row",
            "sounds": "wordset",
            "method": "difvar-flat",
            "points": state["points"],
            "rep_metrics": rep_metrics,
            "rep_temperature": rep_cfg.get("temperature"),
            "reward": args.reward,
            "extractor": args.extractor,
            "ppo_steps_per_second": info.get("steps_per_second"),
            "rl_wall_seconds": info["wall_seconds"],
            "note": "evaluation on unseen speakers: success_rate = deterministic policy (argmax), "
            "success_rate_stochastic = sampled actions; 50 episodes per intent per seed "
            "(1 seed, 3 at the last point)",
        }
        write_json(out_json, result)
        plot(state["points"], RESULTS / f"{args.name}.png")
        print(
            f"{target} steps: success on unseen speakers {ev['success_rate']:.1%} deterministic, "
            f"{ev_s['success_rate']:.1%} sampled ({time.time() - t0:.0f} s)",
            flush=True,
        )
    if args.no_checkpoint:
        return
    ck = args.checkpoint_dir
    ck.mkdir(parents=True, exist_ok=True)
    for name in (
        "rep.pt",
        "policy.zip",
        "config.yaml",
        "run.json",
        "eval-unseen.json",
        "progress.png",
    ):
        if (run / "policy" / name).is_file():
            shutil.copyfile(run / "policy" / name, ck / name)
    shutil.copyfile(run / "rep" / "rep-metrics.json", ck / "rep-metrics.json")
    print(f"copied the trained Dif-VAR and policy to {ck}")


if __name__ == "__main__":
    main()
