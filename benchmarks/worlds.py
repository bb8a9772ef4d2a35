"""A world learns: pairs -> Dif-VAR -> PPO with a learning curve -> both test settings -> Alg. 1.

    python benchmarks/worlds.py --env home --steps 500000 [--eval-every 100000]
        [--extractor features] [--run checkpoints/home-fsc] [--pairs 8000] [--rep-epochs 30]
        [--labels 0,50,150,300 --ft-rl-steps 30000] [--episodes-per-intent 50]

Stages, each kept when done, so the same command resumes (also in a later session: the run
folder ``--run`` is small enough to commit — Dif-VAR ``rep/rep.pt``, the policy with its
optimizer state in ``policy/checkpoints/``, the config and the step count — while the pairs
file, which only Dif-VAR training and D_old need, lives in ``runs/worlds-<env>/``):

1. collect ``--pairs`` pairs in the original place (training voices; the world's options,
   ``--near-miss`` and ``--collect-env-kwargs``) and train Dif-VAR (``--rep-init`` from a
   trained one);
2. PPO (``difvar-flat``, ``--extractor``) in steps of ``--eval-every``; after each, success in
   the original place with unseen voices (``--curve-episodes`` per intent) -> the curve;
3. at the end, both of the paper's settings with ``--episodes-per-intent``: Table 1 (original
   place, unseen voices) and Table 3's "before" (unseen place, unseen voices);
4. with ``--labels``: the fine-tuning experiment (``difvar experiment finetune``) in the unseen
   place, before and after K user pairs.

Writes ``benchmarks/results/worlds_<env>.json``, merges the world's entry into
``benchmarks/results/worlds.json`` and plots every world's curve into ``worlds.png``; with
``--variant NAME`` (a trial beside the shipped run) only ``worlds_<env>_<NAME>.json``.
``--hier-run RUN [--hier-finetune-from FOLDER]`` adds a ``difvar-hier`` run's committed tests
and fine-tuning cells as the entry's ``ours_h``, so both architectures are reported.
Training levers: ``--goal-sampling by_failure`` (goals the policy fails on are given more
often, :mod:`difvar.rl.goals`), ``--scale-embeddings`` (the features policy's v^I and v^S_g on
the scale of h^I) and ``--sound-augment F`` (Dif-VAR hears a fraction F of its sounds augmented).
"""

from __future__ import annotations

import argparse
import hashlib
import json
import os
import time
from pathlib import Path
from typing import Any

import yaml

os.environ.setdefault("OMP_NUM_THREADS", "1")

from difvar.audio import ensure_corpus  # noqa: E402
from difvar.config import (  # noqa: E402
    CollectConfig,
    EvalConfig,
    FinetuneConfig,
    PPOConfig,
    RepTrainConfig,
    RLConfig,
    StartCurriculumConfig,
)
from difvar.experiments.finetune import finetune_experiment  # noqa: E402
from difvar.methods import get_method  # noqa: E402
from difvar.methods.base import eval_file_name  # noqa: E402
from difvar.pipeline import collect, default_sounds, train_rep  # noqa: E402
from difvar.representation.train import load_representation, rep_file  # noqa: E402
from difvar.rl.policy import EXTRACTORS  # noqa: E402
from difvar.utils import atomic_path, read_json, write_json  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
RESULTS = ROOT / "benchmarks" / "results"
METHOD = "difvar-flat"
KEPT_FIELDS = ("random_policy_success", "scripted_solver_success")  # not measured here


def prune_checkpoints(policy: Path) -> None:
    """Keep only the newest PPO checkpoint (the one a resume needs), so the folder stays small."""
    cks = sorted(
        (policy / "checkpoints").glob("ppo_*_steps.zip"), key=lambda p: int(p.stem.split("_")[1])
    )
    for ck in cks[:-1]:
        ck.unlink()


#: the greedy decodings a world is tested with: (entry suffix, failed actions masked, tried
#: actions masked); plain greedy is the paper's
DECODINGS = (("", False, False), ("_masked", True, False), ("_tried", False, True))


def evaluate(
    policy: Path,
    domain: str,
    episodes: int,
    seeds: int = 1,
    masked: bool = False,
    tried: bool = False,
) -> dict[str, Any]:
    cfg = EvalConfig(
        domain=domain,  # type: ignore[arg-type]
        voices="unseen",
        episodes_per_intent=episodes,
        seeds=seeds,
        mask_failed_actions=masked,
        mask_tried_actions=tried,
    )
    return get_method(METHOD).evaluate(policy, cfg, progress=False)


def plot_worlds(results: dict[str, Any], path: Path) -> None:
    """Success (original place, unseen voices) vs PPO steps, one line per world."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6, 3.6))
    for name, entry in sorted(results.items()):
        curve = entry.get("curve") or []
        if curve:
            ax.plot(
                [p["steps"] for p in curve],
                [100 * p["success"] for p in curve],
                marker="o",
                label=f"{name} ({entry.get('extractor')})",
            )
    ax.set_xlabel("PPO steps")
    ax.set_ylabel("success, original place, unseen voices (%)")
    ax.set_ylim(0, 100)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    with atomic_path(path, suffix=".png") as tmp:
        fig.savefig(tmp, dpi=110)
    plt.close(fig)


def same_run(recorded: Path, policy: Path) -> bool:
    """Whether a results file's absolute ``recorded`` run is ``policy``, also in a clone
    elsewhere (the same path below the repository's root)."""
    if recorded.resolve() == policy.resolve():
        return True
    mine = policy.resolve()
    tail = mine.relative_to(ROOT).parts if mine.is_relative_to(ROOT) else mine.parts
    return recorded.parts[-len(tail) :] == tail


def finetune_from_labels(folders: list[Path], policy: Path) -> tuple[dict[str, Any], int]:
    """Fine-tuning results from ``experiment labels`` folders of ``policy``: per label budget
    K > 0, its point at the largest RL budget N tested (one N for every K, else an error)."""
    best: dict[int, dict[str, Any]] = {}
    for folder in folders:
        res = read_json(folder / "labels.json")
        if not same_run(Path(res["base_run"]), policy):
            raise SystemExit(f"{folder}: fine-tunes {res['base_run']}, not {policy}")
        for p in res["points"]:
            k, n = int(p["labels"]), int(p["rl_steps"])
            if k and p["sr_mean"] is not None and n >= best.get(k, {}).get("rl_steps", -1):
                best[k] = {**p, "folder": str(folder)}
    steps = {p["rl_steps"] for p in best.values()}
    if len(steps) != 1:
        raise SystemExit(f"the label budgets were tested at different RL budgets: {best}")
    after = {
        str(k): {
            "success_rate": round(p["sr_mean"] / 100, 4),
            "label_usage": p["label_usage"],
            "folder": p["folder"],
        }
        for k, p in sorted(best.items())
    }
    return after, steps.pop()


def hier_entry(run: Path, labels: list[Path]) -> dict[str, Any]:
    """Ours (H) beside the flat entry: a ``difvar-hier`` run's committed test files (both
    settings, plain and with failed actions masked; 50 episodes per intent as the entry's) and
    its fine-tuning cells from ``experiment labels`` folders. Nothing is retrained or re-tested:
    a missing test file is an error that names the command which writes it."""
    info = read_json(run / "run.json")
    if info.get("method") != "difvar-hier":
        raise SystemExit(f"--hier-run {run}: a {info.get('method')} run, not difvar-hier")
    out: dict[str, Any] = {
        "run": str(run.resolve().relative_to(ROOT))
        if run.resolve().is_relative_to(ROOT)
        else str(run),
        "method": "difvar-hier",
        "steps": int(info["steps"]),
        "groups": info.get("groups"),
    }
    for domain, key in (
        ("original", "original_place_unseen_voices"),
        ("unseen", "unseen_place_before"),
    ):
        for suffix, masked, tried in DECODINGS:
            path = run / eval_file_name(domain, masked=masked, tried=tried)
            if not path.is_file():
                if suffix:
                    continue
                raise SystemExit(
                    f"{path} is missing: run `difvar evaluate --run {run} --domain {domain} "
                    "--episodes-per-intent 50 --seeds 1` first"
                )
            ev = read_json(path)
            out[f"success_{key}{suffix}"] = ev["success_rate"]
            if not suffix:
                out[f"per_intent_{key}"] = ev["per_intent"]
    after, ft_steps = finetune_from_labels(labels, run) if labels else ({}, None)
    out["success_unseen_place_after"] = {k: v["success_rate"] for k, v in after.items()}
    out["finetune_cells"] = after
    out["finetune_rl_steps_per_budget"] = ft_steps
    return out


def main() -> None:
    ap = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    ap.add_argument("--env", required=True, help="desk, home, row-real or row")
    ap.add_argument("--steps", type=int, default=500_000, help="PPO steps of the base policy")
    ap.add_argument("--eval-every", type=int, default=100_000, help="PPO steps between points")
    ap.add_argument("--curve-episodes", type=int, default=20, help="episodes/intent per point")
    ap.add_argument("--extractor", default="features", choices=EXTRACTORS, help="policy extractor")
    ap.add_argument("--n-envs", type=int, default=8)
    ap.add_argument("--pairs", type=int, default=8_000, help="Dif-VAR training pairs")
    ap.add_argument("--rep-epochs", type=int, default=30)
    ap.add_argument("--rep-lr", type=float, default=RepTrainConfig().lr, help="Dif-VAR's lr")
    ap.add_argument(
        "--rep-init",
        type=Path,
        default=None,
        help="train Dif-VAR from this trained one's weights (a run's rep folder or rep.pt)",
    )
    ap.add_argument(
        "--near-miss",
        type=float,
        default=CollectConfig().near_miss,
        help="share of the pairs that are near misses (CollectConfig; row-real)",
    )
    ap.add_argument(
        "--collect-env-kwargs",
        type=json.loads,
        default={},
        help="JSON dict of world options for collecting the pairs only, over --env-kwargs, "
        "e.g. '{\"near_miss_turn\": 0.5}' (row-real)",
    )
    ap.add_argument(
        "--sound-augment", type=float, default=0.0, help="Dif-VAR: fraction of sounds augmented"
    )
    ap.add_argument("--reward", default="ic+", help="base RL reward: i, ic, i+, ic+")
    ap.add_argument("--labels", default="", help="label budgets, e.g. 0,50,150,300")
    ap.add_argument("--ft-rl-steps", type=int, default=30_000, help="RL steps per budget")
    ap.add_argument(
        "--finetune-from",
        type=Path,
        action="append",
        default=[],
        help="instead of --labels: folders of `difvar experiment labels` on this run; each "
        "label budget's cell at its largest RL budget fills the fine-tuning results",
    )
    ap.add_argument("--old-pairs", type=int, default=2_000)
    ap.add_argument("--episodes-per-intent", type=int, default=50)
    ap.add_argument(
        "--goal-sampling", default="uniform", help="training goals: uniform or by_failure"
    )
    ap.add_argument(
        "--goal-augment",
        type=float,
        default=0.0,
        help="share of training episodes whose command the policy hears augmented (RLConfig)",
    )
    ap.add_argument(
        "--scale-embeddings", action="store_true", help="features policy: v^I, v^S_g x sqrt(d)"
    )
    ap.add_argument(
        "--image-features",
        choices=["hidden", "map"],
        default="hidden",
        help="features policy: h^I, or Dif-VAR's last convolution map (PPOConfig)",
    )
    ap.add_argument(
        "--frame-stack", type=int, default=1, help="features policy: views it remembers"
    )
    ap.add_argument(
        "--action-memory", type=int, default=0, help="past actions the policy sees (one-hot)"
    )
    ap.add_argument(
        "--self-imitation",
        type=float,
        default=0.0,
        help="weight of the self-imitation loss (0 = plain PPO)",
    )
    ap.add_argument(
        "--sil-min-return",
        type=float,
        default=PPOConfig().sil_min_return,
        help="self-imitation: an episode's summed intrinsic reward needed to replay it",
    )
    ap.add_argument(
        "--ent-coef-final",
        type=float,
        default=None,
        help="entropy coefficient reached at --ent-anneal-end (linear from 0.01); default: none",
    )
    ap.add_argument("--ent-anneal-start", type=int, default=0, help="env step the annealing starts")
    ap.add_argument("--ent-anneal-end", type=int, default=0, help="env step it ends")
    ap.add_argument(
        "--gamma", type=float, default=PPOConfig().gamma, help="PPO's discount per env step"
    )
    ap.add_argument(
        "--gae-lambda", type=float, default=PPOConfig().gae_lambda, help="PPO's GAE lambda"
    )
    ap.add_argument(
        "--start-curriculum",
        type=float,
        default=StartCurriculumConfig().share,
        help="share of training episodes started along the solver's path of the goal's own "
        "task, as far out as each goal's success allows (difvar.rl.curriculum; desk); "
        "evaluation keeps the world's starts; 0 = off",
    )
    ap.add_argument(
        "--curriculum-frontier",
        type=float,
        default=StartCurriculumConfig().frontier,
        help="share of the curriculum's starts in the band [reach / growth, reach], which "
        "decide each goal's reach (difvar.rl.curriculum); 0 = all uniform in [1, reach]",
    )
    ap.add_argument(
        "--word-bins",
        type=int,
        default=0,
        help="hybrid sound front end: the ASR's hashed words (this many bins) beside the MFCC, "
        "in the pairs, Dif-VAR and the worlds (difvar.audio.words); 0 = MFCC only",
    )
    ap.add_argument(
        "--env-kwargs",
        type=json.loads,
        default={},
        help="JSON dict of world options, e.g. '{\"start_path_remaining\": 100}' (Desk)",
    )
    ap.add_argument(
        "--variant",
        default="",
        help="write the results only to worlds_<env>_<variant>.json (a trial beside the "
        "world's shipped run), not to worlds.json",
    )
    ap.add_argument("--run", type=Path, default=None, help="default checkpoints/<env>-<sounds>")
    ap.add_argument(
        "--hier-run",
        type=Path,
        default=None,
        help="a trained Ours (H) run (difvar train-rl --method difvar-hier) of this world: its "
        "test files go beside the flat entry, under 'ours_h'",
    )
    ap.add_argument(
        "--hier-finetune-from",
        type=Path,
        action="append",
        default=[],
        help="folders of `difvar experiment labels` on --hier-run (its fine-tuning cells)",
    )
    args = ap.parse_args()
    for name in ("env_kwargs", "collect_env_kwargs"):
        if not isinstance(getattr(args, name), dict):
            flag = "--" + name.replace("_", "-")
            ap.error(f"{flag} must be a JSON object, got {getattr(args, name)!r}")
    env_kwargs: dict[str, Any] = dict(args.env_kwargs)
    if args.word_bins:
        env_kwargs["word_bins"] = args.word_bins
    sounds = default_sounds(args.env)
    ensure_corpus(sounds)  # a fresh clone builds the world's sound set first (offline TTS)
    run = args.run or ROOT / "checkpoints" / f"{args.env}-{sounds}"
    work = ROOT / "runs" / f"worlds-{args.env}"
    work.mkdir(parents=True, exist_ok=True)
    run.mkdir(parents=True, exist_ok=True)
    t0 = time.time()

    rep = run / "rep"
    if not (rep / "rep.pt").is_file():
        collect_cfg = CollectConfig(
            env=args.env,
            sounds=sounds,
            n=args.pairs,
            near_miss=args.near_miss,
            word_bins=args.word_bins,
            env_kwargs=env_kwargs | args.collect_env_kwargs,
        )
        # one pairs file per collection config, so a run never trains on another's pairs
        digest = hashlib.sha1(collect_cfg.model_dump_json().encode()).hexdigest()[:10]
        pairs = work / f"pairs-{digest}.h5"
        if not pairs.is_file():
            print(f"collecting {args.pairs} pairs in {args.env} -> {pairs}", flush=True)
            collect(collect_cfg, pairs)
        init = load_representation(rep_file(args.rep_init), "cpu") if args.rep_init else None
        print(f"training Dif-VAR ({args.rep_epochs} epochs) -> {rep}", flush=True)
        train_rep(
            pairs,
            rep,
            RepTrainConfig(
                epochs=args.rep_epochs, lr=args.rep_lr, sound_augment=args.sound_augment
            ),
            sounds,
            init=init,
        )
        (rep / "last.pt").unlink(missing_ok=True)  # the training checkpoint; rep.pt is the result
    t_rep = time.time() - t0

    policy = run / "policy"
    curve_path = run / "curve.json"
    curve: list[dict[str, Any]] = read_json(curve_path)["points"] if curve_path.is_file() else []
    cfg = RLConfig(
        env=args.env,
        sounds=sounds,
        method=METHOD,
        steps=args.steps,
        n_envs=args.n_envs,
        reward=args.reward,
        ppo=PPOConfig(
            extractor=args.extractor,
            scale_embeddings=args.scale_embeddings,
            image_features=args.image_features,
            frame_stack=args.frame_stack,
            action_memory=args.action_memory,
            self_imitation=args.self_imitation,
            sil_min_return=args.sil_min_return,
            ent_coef_final=args.ent_coef_final,
            ent_anneal_start=args.ent_anneal_start,
            ent_anneal_end=args.ent_anneal_end,
            gamma=args.gamma,
            gae_lambda=args.gae_lambda,
        ),
        checkpoint_every=args.eval_every,
        goal_sampling=args.goal_sampling,
        goal_augment=args.goal_augment,
        start_curriculum=StartCurriculumConfig(
            share=args.start_curriculum, frontier=args.curriculum_frontier
        ),
        env_kwargs=env_kwargs,
    )  # type: ignore[arg-type]
    target = args.eval_every
    while target <= args.steps:
        # a point is done once the policy has passed its target (PPO overshoots by a rollout)
        if not any(p["steps"] >= target for p in curve):
            t = time.time()
            info = get_method(METHOD).train(
                cfg.model_copy(update={"steps": target}), policy, rep=rep
            )
            prune_checkpoints(policy)
            ev = evaluate(policy, "original", args.curve_episodes)
            curve.append(
                {
                    "steps": int(info["steps"]),
                    "success": ev["success_rate"],
                    "per_intent": ev["per_intent"],
                    "train_success": info.get("final_train_success_rate"),
                    "steps_per_second": info.get("steps_per_second"),
                    "wall_seconds": round(time.time() - t, 1),
                }
            )
            write_json(curve_path, {"setting": "original place, unseen voices", "points": curve})
            print(json.dumps(curve[-1]), flush=True)
        target += args.eval_every

    final: dict[str, dict[str, Any]] = {}
    steps_now = int(read_json(policy / "run.json")["steps"])
    for domain in ("original", "unseen"):  # plain greedy, then the masked decodings
        for suffix, masked, tried in DECODINGS:
            path = policy / eval_file_name(domain, masked=masked, tried=tried)
            ev = read_json(path) if path.is_file() else None
            if (
                ev is None
                or ev.get("steps") != steps_now
                or ev.get("episodes_per_intent") != (args.episodes_per_intent)
            ):
                ev = evaluate(policy, domain, args.episodes_per_intent, masked=masked, tried=tried)
            final[domain + suffix] = ev

    after: dict[str, Any] = {}
    labels = sorted({int(x) for x in args.labels.split(",") if x.strip()})
    if labels and args.finetune_from:
        ap.error("--labels runs the fine-tuning cells, --finetune-from reads them: pass one")
    ft_steps: int | None = args.ft_rl_steps if labels else None
    if args.finetune_from:
        after, ft_steps = finetune_from_labels(args.finetune_from, policy)
    if labels:
        res = finetune_experiment(
            policy,
            work / "finetune",
            labels,
            rl_steps=args.ft_rl_steps,
            episodes_per_intent=args.episodes_per_intent,
            finetune=FinetuneConfig(old_pairs=args.old_pairs),
        )
        for c in res["cells"].values():
            after[str(c["labels"])] = {
                "success_rate": c["success_rate"],
                "per_intent": c["per_intent"],
                "label_usage": c["label_usage"],
                "wall_seconds": c["wall_seconds"],
            }
        write_json(run / "finetune.json", res)

    info = read_json(policy / "run.json")
    entry = {
        "env": args.env,
        "sounds": sounds,
        "method": METHOD,
        "extractor": args.extractor,
        "scale_embeddings": args.scale_embeddings,
        "image_features": args.image_features,
        "goal_sampling": args.goal_sampling,
        "goal_augment": args.goal_augment,
        "start_curriculum": args.start_curriculum,
        "curriculum_frontier": args.curriculum_frontier,
        "frame_stack": args.frame_stack,
        "action_memory": args.action_memory,
        "env_kwargs": env_kwargs,
        "self_imitation": args.self_imitation,
        "sil_min_return": args.sil_min_return,
        "word_bins": args.word_bins,
        "ent_coef_final": args.ent_coef_final,
        "ent_anneal": [args.ent_anneal_start, args.ent_anneal_end],
        "gamma": args.gamma,
        "gae_lambda": args.gae_lambda,
        "sound_augment": (yaml.safe_load((rep / "config.yaml").read_text()) or {}).get(
            "sound_augment", 0.0
        ),
        "reward": args.reward,
        "steps": steps_now,
        "pairs": args.pairs,
        "rep_metrics": read_json(rep / "rep-metrics.json"),
        "ppo_wall_seconds": info.get("wall_seconds"),
        "ppo_steps_per_second": info.get("steps_per_second"),
        "success_original_place_unseen_voices": final["original"]["success_rate"],
        "per_intent_original_place_unseen_voices": final["original"]["per_intent"],
        "success_unseen_place_before": final["unseen"]["success_rate"],
        "per_intent_unseen_place_before": final["unseen"]["per_intent"],
        "success_original_place_unseen_voices_masked": final["original_masked"]["success_rate"],
        "success_unseen_place_before_masked": final["unseen_masked"]["success_rate"],
        "success_original_place_unseen_voices_tried": final["original_tried"]["success_rate"],
        "success_unseen_place_before_tried": final["unseen_tried"]["success_rate"],
        "success_unseen_place_after": {k: v["success_rate"] for k, v in after.items() if k != "0"},
        "finetune_cells": after,
        "finetune_rl_steps_per_budget": ft_steps,
        "finetune_from": [str(d) for d in args.finetune_from] or None,
        "episodes_per_intent": args.episodes_per_intent,
        "curve": curve,
        "run": str(run.relative_to(ROOT)) if run.is_relative_to(ROOT) else str(run),
        "machine": "2-core CPU (developer machine), shared with other jobs",
        "note": "greedy actions; eval-original = original place with unseen voices (Table 1), "
        "eval-unseen = unseen place with unseen voices (Table 3 before); *_masked: greedy with "
        "failed actions masked (EvalConfig.mask_failed_actions); *_tried: greedy with the actions "
        "already taken from a view seen again masked (EvalConfig.mask_tried_actions)",
    }
    if args.hier_run is not None:
        entry["ours_h"] = hier_entry(args.hier_run, args.hier_finetune_from)
    elif args.hier_finetune_from:
        ap.error("--hier-finetune-from reads the cells of --hier-run: pass --hier-run too")
    learn = RESULTS / "learnability.json"
    if learn.is_file() and args.env in read_json(learn):
        entry["learnability"] = read_json(learn)[args.env]
    RESULTS.mkdir(parents=True, exist_ok=True)
    allp = RESULTS / "worlds.json"
    every = read_json(allp) if allp.is_file() else {}
    # the world's random-policy and scripted-solver rates come from benchmarks/learnability.py
    kept = {k: v for k, v in every.get(args.env, {}).items() if k in KEPT_FIELDS}
    entry = {**entry, **{k: v for k, v in kept.items() if k not in entry}}
    if args.variant:
        write_json(RESULTS / f"worlds_{args.env}_{args.variant}.json", entry)
    else:
        write_json(RESULTS / f"worlds_{args.env}.json", entry)
        every[args.env] = entry
        write_json(allp, every)
        plot_worlds(every, RESULTS / "worlds.png")
    print(
        json.dumps(
            {
                k: entry[k]
                for k in (
                    "env",
                    "steps",
                    "success_original_place_unseen_voices",
                    "success_unseen_place_before",
                    "success_unseen_place_after",
                )
            }
        )
        + f"  ({time.time() - t0:.0f} s; Dif-VAR {t_rep:.0f} s)"
    )


if __name__ == "__main__":
    try:
        main()
    except KeyboardInterrupt:  # Ctrl-C: each stage keeps what it finished, so the same resumes
        print("interrupted: rerun the same command to resume from the newest checkpoint")
        raise SystemExit(130) from None
