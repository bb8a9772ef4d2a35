"""Success vs label count and RL fine-tuning steps (the paper's Fig. 13-14 and Table 4 shape).

For one trained run, every label budget K is crossed with every RL fine-tuning budget N: a
Ray grid cell (:func:`difvar.experiments.finetune.finetune_cell`) gives the simulated user's
K pairs from the unseen domain, fine-tunes (Alg. 1) and tests there; K = 0 is the trained run
itself (one cell per seed). For Dif-VAR (whose fine-tuning continues its RL) one cell per K
fine-tunes to the largest N and is tested at every smaller N on the way; for the other methods
each N is a cell of its own. Writes ``cells/``, ``labels.json``, ``labels.md``
and ``labels.png`` (left: success vs K, one line per N; right: success vs N, one line per K).
"""

from __future__ import annotations

import time
from pathlib import Path
from typing import Any

import numpy as np
from rich.console import Console

from difvar.config import FinetuneConfig
from difvar.experiments.grid import Cell, GridOptions, read_cell, run_grid
from difvar.utils import PathLike, atomic_path, write_json, write_text_atomic


def labels_cells(
    base: Path,
    labels: list[int],
    rl_steps: list[int],
    seeds: int,
    episodes_per_intent: int,
    finetune: FinetuneConfig,
    continues: bool = False,
) -> list[Cell]:
    """One cell per (K > 0, N, seed), plus one K = 0 cell per seed.

    ``continues`` (the method's fine-tuning continues its RL, ``Method.finetune_continues``):
    one cell per (K > 0, seed) instead, fine-tuning to the largest N and tested at every N on
    the way, so the RL budgets cost one run, not their sum.
    """
    ft_kw = finetune.cell_kwargs()
    cells = []
    for seed in range(seeds):
        for k in labels:
            if k == 0:
                runs: list[tuple[int, list[int]]] = [(0, [])]
            elif continues:
                runs = [(max(rl_steps), sorted(rl_steps)[:-1])]
            else:
                runs = [(n, []) for n in rl_steps]
            for n, eval_at in runs:
                kwargs = {
                    "base": str(base),
                    "labels": k,
                    "seed": seed,
                    "rl_steps": n,
                    "episodes_per_intent": episodes_per_intent,
                    "finetune": ft_kw,
                    **({"eval_at": eval_at} if eval_at else {}),
                }
                cells.append(
                    Cell(
                        f"k{k}-rl{n}-seed{seed}",
                        "difvar.experiments.finetune:finetune_cell",
                        kwargs,
                    )
                )
    return cells


def run_labels(
    base_run: PathLike,
    out: PathLike,
    labels: list[int],
    rl_steps: list[int],
    *,
    seeds: int = 1,
    episodes_per_intent: int = 50,
    finetune: FinetuneConfig | None = None,
    grid: GridOptions | None = None,
    progress: bool = True,
) -> dict[str, Any]:
    """Run the K x N grid for ``base_run``; returns (and writes) the curve's points."""
    from difvar.methods import get_method
    from difvar.methods.base import run_config

    base, folder = Path(base_run).resolve(), Path(out).resolve()
    rl = run_config(base)
    folder.mkdir(parents=True, exist_ok=True)
    ft = finetune or FinetuneConfig()
    continues = get_method(rl.method).finetune_continues
    cells = labels_cells(base, labels, rl_steps, seeds, episodes_per_intent, ft, continues)
    meta = {
        "base_run": str(base),
        "env": rl.env,
        "sounds": rl.sounds,
        "method": rl.method,
        "labels": labels,
        "rl_steps": rl_steps,
        "seeds": seeds,
        "episodes_per_intent": episodes_per_intent,
        "finetune": ft.model_dump(),
    }
    t0 = time.time()

    def rewrite(_rec: dict[str, Any] | None = None) -> dict[str, Any]:
        result = {**meta, "points": _points(folder, cells), "seconds": round(time.time() - t0)}
        write_json(folder / "labels.json", result)
        write_text_atomic(folder / "labels.md", labels_markdown(result))
        plot_labels(result, folder / "labels.png")
        return result

    log = Console(quiet=not progress).print
    log(f"labels grid: {len(cells)} cell(s) (K = {labels}, RL steps = {rl_steps})")
    run_grid(cells, folder, grid, on_record=rewrite, log=log)
    return rewrite()


def _points(folder: Path, cells: list[Cell]) -> list[dict[str, Any]]:
    """Per (K, N): mean success over seeds, LU, failures."""
    by: dict[tuple[int, int], list[dict[str, Any]]] = {}
    for c in cells:
        rec = read_cell(folder, c.key)
        k = int(c.kwargs["labels"])
        budgets = [*c.kwargs.get("eval_at", []), int(c.kwargs["rl_steps"])]
        if rec is None or rec.get("spec") != c.spec:
            entries: list[dict[str, Any]] = [{"missing": c.kwargs["seed"]}] * len(budgets)
        elif rec["status"] == "failed":
            entries = [{"failed": f"seed {c.kwargs['seed']}: {rec['error']}"}] * len(budgets)
        else:  # a cell tested on its way holds one curve point per budget
            res = rec["result"]
            points = {p["rl_steps"]: p for p in res.get("curve", [])}
            entries = [{**res, **points.get(n, {})} for n in budgets]
        for n, entry in zip(budgets, entries, strict=True):
            by.setdefault((k, n), []).append(entry)
    points = []
    for (k, n), entries in sorted(by.items()):
        ok = [e for e in entries if "success_rate" in e]
        points.append(
            {
                "labels": k,
                "rl_steps": n,
                "sr_mean": float(np.mean([100 * e["success_rate"] for e in ok])) if ok else None,
                "sr_per_seed": [100 * e["success_rate"] for e in ok],
                "label_usage": sorted({e["label_usage"] for e in ok}),
                "failed": [e["failed"] for e in entries if "failed" in e],
                "missing": [e["missing"] for e in entries if "missing" in e],
            }
        )
    return points


def labels_markdown(result: dict[str, Any]) -> str:
    """Rows: K; columns: RL fine-tuning steps N; cells: SR (%)."""
    ns = result["rl_steps"]
    pts = {(p["labels"], p["rl_steps"]): p for p in result["points"]}
    lines = [
        f"# Success vs labels and RL fine-tuning steps: {result['env']} + {result['sounds']} "
        f"({result['method']})",
        "",
        f"Unseen domain; {result['seeds']} seed(s), {result['episodes_per_intent']} test "
        "episodes per intent; K = 0 is the trained run before fine-tuning. LU counted by the "
        "method's code. SR in %.",
        "",
        "| K (LU) | " + " | ".join(f"N = {n:,}" for n in ns) + " |",
        "| ---: |" + " ---: |" * len(ns),
    ]
    notes = []

    def fmt(p: dict[str, Any] | None) -> str:
        if p is None:
            return "-"
        if p["sr_mean"] is None:
            return "failed" if p["failed"] else "not run"
        return f"{p['sr_mean']:.1f}"

    for k in result["labels"]:
        row = [pts.get((k, 0)) if k == 0 else pts.get((k, n)) for n in ns]
        lu = next((p["label_usage"] for p in row if p and p["label_usage"]), [k])
        lines.append(f"| {k} ({', '.join(map(str, lu))}) | " + " | ".join(map(fmt, row)) + " |")
        for p in row:
            for f in (p or {}).get("failed", []):
                notes.append(f"- K={k}, N={p['rl_steps']}, {f} (FAILED after its retries)")
    return "\n".join([*lines, "", *dict.fromkeys(notes), ""])


def plot_labels(result: dict[str, Any], path: Path) -> None:
    """Left: SR vs K per N (K = 0 shared); right: SR vs N per K > 0."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    pts = {(p["labels"], p["rl_steps"]): p["sr_mean"] for p in result["points"]}
    before = pts.get((0, 0))
    fig, (a, b) = plt.subplots(1, 2, figsize=(9, 3.4))
    for n in result["rl_steps"]:
        xy = [(0, before)] if before is not None else []
        xy += [(k, pts[(k, n)]) for k in result["labels"] if k and pts.get((k, n)) is not None]
        if xy:
            a.plot(*zip(*xy, strict=True), "o-", label=f"N = {n:,} RL steps")
    for k in [k for k in result["labels"] if k]:
        xy = [(0, before)] if before is not None else []
        xy += [(n, pts[(k, n)]) for n in result["rl_steps"] if pts.get((k, n)) is not None]
        if xy:
            b.plot(*zip(*xy, strict=True), "o-", label=f"K = {k} labels")
    a.set_xlabel("labels K (user pairs)")
    b.set_xlabel("RL fine-tuning steps N")
    for ax in (a, b):
        ax.set_ylabel("success rate, unseen domain (%)")
        ax.set_ylim(0, 102)
        ax.legend(fontsize=7)
    fig.suptitle(f"{result['env']} + {result['sounds']} ({result['method']})", fontsize=10)
    fig.tight_layout()
    with atomic_path(path, suffix=".png") as tmp:
        fig.savefig(tmp, dpi=110)
    plt.close(fig)
