"""The fine-tuning experiment (Sec. 4.3, Table 4, Fig. 13-14): success vs. label budget.

For each seed and label budget K (one Ray grid cell each, :mod:`difvar.experiments.grid`):
K = 0 evaluates the trained run in the unseen domain; K > 0 has the simulated user give K pairs
there, fine-tunes (Alg. 1) and evaluates again. Writes ``cells/`` (one record per cell),
``results.json``, ``table.md`` and ``success_vs_labels.png`` into the experiment folder;
finished cells are kept, so the command resumes. ``finetune_cell`` is also the cell of
``experiment table3`` (methods x budgets) and ``experiment labels`` (budgets x RL steps).
"""

from __future__ import annotations

import time
from pathlib import Path
from typing import Any

import numpy as np
from rich.console import Console

from difvar.audio.words import run_hearing_lm
from difvar.config import (
    CollectConfig,
    EvalConfig,
    FinetuneConfig,
    RepTrainConfig,
    RewardKind,
    RLConfig,
)
from difvar.experiments.grid import Cell, GridOptions, cell_file, read_cell, run_grid
from difvar.experiments.user import collect_user_pairs, goal_sounds_from_key
from difvar.methods import get_method
from difvar.methods.base import run_config
from difvar.representation.user_pairs import load_user_pairs
from difvar.utils import PathLike, atomic_path, read_json_if_present, write_json

USER_PAIRS_SEED_OFFSET = 1000  # cell seed s: the simulated user's pairs are drawn with 1000 + s
CURVE_FILE = "finetune-curve.json"  # a cell's points tested on its way (eval_at), for resume

PAPER_TABLE4 = {
    "home": "iTHOR: 20.8 % -> 85.8 % with 253 labels (Ours F)",
    "desk": "Desk: 69.0 % -> 84.5 % with 150 labels (Ours F)",
    "row-real": "Row-real: 18.8 % -> 78.8 % with 300 labels (Ours F)",
}


def finetune_cell(
    work: Path,
    device: str,
    base: str,
    labels: int,
    seed: int,
    rl_steps: int,
    episodes_per_intent: int,
    finetune: dict[str, Any],
    user_dir: str | None = None,
    eval_at: list[int] | None = None,
) -> dict[str, Any]:
    """Grid cell: ``labels`` = K user pairs from the unseen domain, Alg. 1, test there.

    K = 0 tests the trained run ``base`` as it is. The fine-tuned run is ``work`` and the
    user's pairs ``user_dir`` (default ``work/user``). LU is counted by the method's code.
    ``eval_at``: smaller RL budgets at which the same fine-tuning is also tested on its way
    to ``rl_steps`` (methods whose fine-tuning continues, ``Method.finetune_continues``); the
    result's ``curve`` holds one point per budget, the last being ``rl_steps``.
    """
    base_run = Path(base)
    rl = run_config(base_run)
    method = get_method(rl.method)
    ft = FinetuneConfig(**finetune).model_copy(
        update={"rl_steps": rl_steps, "seed": seed, "device": device}
    )
    ev_cfg = EvalConfig(domain="unseen", episodes_per_intent=episodes_per_intent, seeds=1)
    ev_cfg = ev_cfg.model_copy(update={"seed": ev_cfg.seed + seed})
    t0 = time.time()
    curve: list[dict[str, Any]] = []
    if labels == 0:
        ev = method.evaluate(base_run, ev_cfg, progress=False)
        lu = 0
    else:
        folder = Path(user_dir) if user_dir else work / "user"
        collect_user_pairs(
            rl.env,
            folder,
            labels,
            seed=USER_PAIRS_SEED_OFFSET + seed,
            sounds=rl.sounds,
            negatives=rl.method == "var",
            env_kwargs=rl.env_kwargs,
        )
        lm = run_hearing_lm(rl.sounds, rl.word_bins, rl.word_lm)
        pairs = load_user_pairs(folder, rl.image_size, word_bins=rl.word_bins, lm=lm)
        goals = goal_sounds_from_key(folder, pairs.names, pairs.sounds)
        budgets = sorted({n for n in eval_at or [] if 0 < n < rl_steps} | {rl_steps})
        if len(budgets) > 1 and not method.finetune_continues:
            raise ValueError(f"{rl.method}: its fine-tuning does not continue; test one budget")
        # points tested before an interruption are kept: a resumed PPO has passed them
        done = {p["rl_steps"]: p for p in read_json_if_present(work / CURVE_FILE).get("points", [])}
        for n in budgets:
            if n in done and n != rl_steps:
                curve.append(done[n])
                continue
            step = ft.model_copy(update={"rl_steps": n})
            method.finetune(base_run, pairs, work, step, goal_sounds=goals, progress=False)
            ev = method.evaluate(work, ev_cfg, progress=False)
            curve.append(
                {"rl_steps": n, "success_rate": ev["success_rate"], "per_intent": ev["per_intent"]}
            )
            write_json(work / CURVE_FILE, {"points": curve})
        lu = ev.get("label_usage", {}).get("total", labels)
    return {
        "method": rl.method,
        "labels": labels,
        "seed": seed,
        "rl_steps": rl_steps if labels else 0,
        "success_rate": ev["success_rate"],
        "per_intent": ev["per_intent"],
        "episodes": ev["episodes"],
        "label_usage": lu,
        **({"curve": curve} if len(curve) > 1 else {}),
        "wall_seconds": round(time.time() - t0, 1),
    }


def _import_legacy(out: Path, cells: list[Cell], legacy: dict[str, Any]) -> None:
    """Cells of a results.json written before the grid become cell records (no rerun)."""
    for c in cells:
        old = legacy.get(f"{c.kwargs['labels']}/{c.kwargs['seed']}")
        if old is None or "success_rate" not in old or read_cell(out, c.key) is not None:
            continue
        rec = {
            "key": c.key,
            "status": "done",
            "spec": c.spec,
            "fn": c.fn,
            "kwargs": c.kwargs,
            "result": {**old, "rl_steps": c.kwargs["rl_steps"] if old["labels"] else 0},
            "attempts": 1,
            "seconds": old.get("wall_seconds"),
            "imported_from": "results.json",
        }
        write_json(cell_file(out, c.key), rec)


def finetune_experiment(
    base_run: PathLike,
    out: PathLike,
    labels: list[int],
    *,
    seeds: int = 1,
    rl_steps: int = 100_000,
    episodes_per_intent: int = 50,
    finetune: FinetuneConfig | None = None,
    progress: bool = True,
    grid: GridOptions | None = None,
) -> dict[str, Any]:
    """Run the experiment for a trained run as a Ray grid (one cell per budget and seed).

    Returns (and writes) the results: ``cells`` maps ``"K/seed"`` to a cell's numbers; a
    cell that failed after its retries is there with ``failed`` (its error).
    """
    base, out = Path(base_run).resolve(), Path(out).resolve()
    out.mkdir(parents=True, exist_ok=True)
    rl = run_config(base)
    ft = (finetune or FinetuneConfig()).model_copy(update={"rl_steps": rl_steps})
    res_path = out / "results.json"
    old = read_json_if_present(res_path)
    legacy = old.get("cells", {}) if old.get("rl_steps") == rl_steps else {}
    ft_kw = ft.cell_kwargs()
    cells = [
        Cell(
            f"finetuned-{k}-seed{seed}",
            f"{__name__}:finetune_cell",
            {
                "base": str(base),
                "labels": k,
                "seed": seed,
                "rl_steps": rl_steps,
                "episodes_per_intent": episodes_per_intent,
                "finetune": ft_kw,
                "user_dir": str(out / f"user-{k}-seed{seed}"),
            },
        )
        for seed in range(seeds)
        for k in labels
    ]
    _import_legacy(out, cells, legacy)
    results: dict[str, Any] = {
        "env": rl.env,
        "sounds": rl.sounds,
        "method": rl.method,
        "base_run": str(base),
        "rl_steps": rl_steps,
        "labels": labels,
        "seeds": seeds,
        "finetune": ft.model_dump(),
        "rl_reward": ft.reward or rl.reward,
        "cells": {},
    }

    def rewrite(_rec: dict[str, Any] | None = None) -> None:
        results["cells"] = {}
        for c in cells:
            rec = read_cell(out, c.key)
            if rec is None or rec.get("spec") != c.spec:
                continue
            name = f"{c.kwargs['labels']}/{c.kwargs['seed']}"
            if rec["status"] == "done":
                results["cells"][name] = rec["result"]
            else:
                results["cells"][name] = {
                    "labels": c.kwargs["labels"],
                    "seed": c.kwargs["seed"],
                    "failed": rec["error"],
                    "attempts": rec.get("attempts"),
                }
        write_json(res_path, results)
        write_table(results, out / "table.md")
        plot(results, out / "success_vs_labels.png")

    log = Console(quiet=not progress).print
    run_grid(cells, out, grid, on_record=rewrite, log=log)
    rewrite()
    return results


def _by_labels(results: dict[str, Any]) -> dict[int, list[dict[str, Any]]]:
    """Finished cells by label budget (failed ones are listed apart by ``write_table``)."""
    by: dict[int, list[dict[str, Any]]] = {}
    for c in results["cells"].values():
        if "success_rate" in c:
            by.setdefault(int(c["labels"]), []).append(c)
    return dict(sorted(by.items()))


def write_table(results: dict[str, Any], path: Path) -> None:
    """Markdown: success in the unseen domain per label budget (mean and spread over seeds)."""
    lines = [
        f"# Fine-tuning in the unseen domain: {results['env']} + {results['sounds']} ({results['method']})",
        "",
        f"RL fine-tuning: {results['rl_steps']} steps per budget, reward r^{results.get('rl_reward') or results['finetune']['reward']}; seeds: {results['seeds']}.",
        "",
        "| LU (user pairs) | success rate (%) | seeds | episodes | wall (s) |",
        "| ---: | ---: | ---: | ---: | ---: |",
    ]
    for k, cells in _by_labels(results).items():
        sr = np.array([c["success_rate"] for c in cells]) * 100
        spread = f" ± {sr.std():.1f}" if len(sr) > 1 else ""
        lines.append(
            f"| {k} | {sr.mean():.1f}{spread} | {len(cells)} | {sum(c['episodes'] for c in cells)} | {sum(c['wall_seconds'] for c in cells):.0f} |"
        )
    for c in results["cells"].values():
        if "failed" in c:
            lines.append(f"| {c['labels']} | failed (seed {c['seed']}) | - | - | - |")
    failures = [c for c in results["cells"].values() if "failed" in c]
    if failures:
        lines += [""] + [
            f"- K = {c['labels']}, seed {c['seed']}: FAILED after {c.get('attempts') or '?'} "
            f"attempt(s): {c['failed']}"
            for c in failures
        ]
    if results["env"] in PAPER_TABLE4:
        lines += ["", f"Paper (Table 4): {PAPER_TABLE4[results['env']]}."]
    with atomic_path(path, suffix=".md") as tmp:
        tmp.write_text("\n".join(lines) + "\n", encoding="utf-8")


def plot(results: dict[str, Any], path: Path) -> None:
    """Success vs. number of labels (the shape of Fig. 13-14)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    by = _by_labels(results)
    ks = list(by)
    mean = [100 * np.mean([c["success_rate"] for c in by[k]]) for k in ks]
    fig, ax = plt.subplots(figsize=(5, 3.4))
    ax.plot(ks, mean, "o-", label=results["method"])
    ax.set_xlabel("labels (user pairs)")
    ax.set_ylabel("success rate, unseen domain (%)")
    ax.set_ylim(0, 102)
    ax.set_title(f"{results['env']} + {results['sounds']}")
    ax.legend(loc="lower right")
    fig.tight_layout()
    with atomic_path(path, suffix=".png") as tmp:
        fig.savefig(tmp, dpi=110)
    plt.close(fig)


def train_base(
    env: str,
    folder: Path,
    steps: int,
    pairs: int = 20_000,
    rep_epochs: int = 12,
    reward: RewardKind = "ic+",
) -> Path:
    """Collect pairs, train Dif-VAR and a flat policy in the original domain of ``env``.

    Resumable (each finished stage is kept). Returns the policy run folder ``folder/policy``.
    """
    from difvar.pipeline import collect, default_sounds, train_rep

    sounds = default_sounds(env)
    folder.mkdir(parents=True, exist_ok=True)
    if not (folder / "pairs.h5").is_file():
        collect(CollectConfig(env=env, sounds=sounds, n=pairs), folder / "pairs.h5")
    if not (folder / "rep" / "rep.pt").is_file():
        train_rep(folder / "pairs.h5", folder / "rep", RepTrainConfig(epochs=rep_epochs), sounds)
    get_method("difvar-flat").train(
        RLConfig(env=env, sounds=sounds, steps=steps, reward=reward),
        folder / "policy",
        rep=folder / "rep",
    )
    return folder / "policy"
