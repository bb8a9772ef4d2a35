"""Table 3 (and Table 2's small version): success in the unseen domain before/after fine-tuning.

Every method trained by a Table 1 experiment (``<table1>/<method>/seed<k>/``) is fine-tuned
with each label budget K (``K = 0``: the trained policy as it is) by
:func:`difvar.experiments.finetune.finetune_cell`, one Ray grid cell per
(method, seed, K). LU is what each method's own code counts (``label_usage.total`` of the
fine-tuned run). Writes ``cells/``, ``table3.json``, ``table3.md`` and ``table3.png``.
"""

from __future__ import annotations

import time
from pathlib import Path
from typing import Any

import numpy as np
from rich.console import Console

from difvar.config import FinetuneConfig
from difvar.experiments.grid import Cell, GridOptions, read_cell, run_grid
from difvar.experiments.table1 import METHOD_TITLES
from difvar.utils import PathLike, atomic_path, write_json, write_text_atomic

# Paper, Table 2 (success over unseen domains): env -> (LU of the "after" column,
# {method: (before %, after %)}); None = "-" (does not apply).
PAPER_TABLE3: dict[str, tuple[int, dict[str, tuple[float, float] | None]]] = {
    "home": (
        253,
        {
            "anr": (18.8, 19.8),
            "e2e": (18.4, 19.8),
            "var": (19.6, 57.9),
            "difvar-flat": (20.8, 85.8),
            "difvar-hier": (23.2, 88.4),
        },
    ),
    "desk": (
        150,
        {
            "anr": None,
            "e2e": (44.5, 45.0),
            "var": (35.5, 58.0),
            "difvar-flat": (69.0, 84.5),
            "difvar-hier": (70.0, 90.0),
        },
    ),
    "row-real": (
        300,
        {
            "anr": (13.8, 15.0),
            "e2e": (15.0, 15.0),
            "var": (18.8, 56.3),
            "difvar-flat": (18.8, 78.8),
            "difvar-hier": (16.3, 75.0),
        },
    ),
}
ORDER = ("anr", "e2e", "var", "difvar-flat", "difvar-hier", "oracle")


def trained_runs(table1: Path, methods: list[str] | None) -> dict[str, list[Path]]:
    """The finished runs of a Table 1 folder: method -> its seed folders (with a policy)."""
    out: dict[str, list[Path]] = {}
    for name in ORDER:
        if methods is not None and name not in methods:
            continue
        runs = sorted(
            p
            for p in (table1 / name).glob("seed*")
            if (p / "config.yaml").is_file()
            and ((p / "policy.zip").is_file() or (p / "policies").is_dir())
        )
        if runs:
            out[name] = runs
    return out


def table3_cells(
    runs: dict[str, list[Path]],
    labels: list[int],
    rl_steps: int,
    episodes_per_intent: int,
    finetune: FinetuneConfig,
) -> list[Cell]:
    """One cell per (method, trained seed, K)."""
    ft_kw = finetune.cell_kwargs()
    cells = []
    for name, seeds in runs.items():
        for run in seeds:
            seed = int(run.name.removeprefix("seed"))
            for k in labels:
                cells.append(
                    Cell(
                        f"{name}/seed{seed}/k{k}",
                        "difvar.experiments.finetune:finetune_cell",
                        {
                            "base": str(run.resolve()),
                            "labels": k,
                            "seed": seed,
                            "rl_steps": rl_steps,
                            "episodes_per_intent": episodes_per_intent,
                            "finetune": ft_kw,
                        },
                        title=f"{METHOD_TITLES.get(name, name)} seed {seed}, K={k}",
                    )
                )
    return cells


def run_table3(
    table1: PathLike,
    out: PathLike,
    labels: list[int],
    *,
    methods: list[str] | None = None,
    rl_steps: int = 100_000,
    episodes_per_intent: int = 50,
    finetune: FinetuneConfig | None = None,
    grid: GridOptions | None = None,
    progress: bool = True,
) -> dict[str, Any]:
    """Fine-tune every trained method of ``table1`` with each budget; write the table."""
    src, folder = Path(table1).resolve(), Path(out).resolve()
    runs = trained_runs(src, methods)
    if not runs:
        raise ValueError(
            f"{src}: no trained runs (<method>/seed<k>/ with config.yaml); run "
            "`difvar experiment table1 --out` that folder first"
        )
    folder.mkdir(parents=True, exist_ok=True)
    ft = finetune or FinetuneConfig()
    cells = table3_cells(runs, labels, rl_steps, episodes_per_intent, ft)
    env = _env_of(runs)
    t0 = time.time()
    meta = {
        "table1": str(src),
        "env": env,
        "labels": labels,
        "rl_steps": rl_steps,
        "episodes_per_intent": episodes_per_intent,
        "finetune": ft.model_dump(),
    }

    def rewrite(_rec: dict[str, Any] | None = None) -> dict[str, Any]:
        result = {**meta, "rows": _rows(folder, cells), "seconds": round(time.time() - t0, 1)}
        write_json(folder / "table3.json", result)
        write_text_atomic(folder / "table3.md", table3_markdown(result))
        plot_table3(result, folder / "table3.png")
        return result

    log = Console(quiet=not progress).print
    log(f"Table 3 grid: {len(cells)} cell(s) ({', '.join(runs)}; K = {labels})")
    run_grid(cells, folder, grid, on_record=rewrite, log=log)
    return rewrite()


def _env_of(runs: dict[str, list[Path]]) -> str:
    from difvar.methods.base import run_config

    return run_config(next(iter(runs.values()))[0]).env


def _rows(folder: Path, cells: list[Cell]) -> list[dict[str, Any]]:
    by: dict[str, dict[int, list[dict[str, Any]]]] = {}
    for c in cells:
        name = c.key.split("/")[0]
        rec = read_cell(folder, c.key)
        entry: dict[str, Any]
        if rec is None or rec.get("spec") != c.spec:
            entry = {"missing": True, "seed": c.kwargs["seed"]}
        elif rec["status"] == "failed":
            entry = {"failed": rec["error"], "seed": c.kwargs["seed"]}
        else:
            entry = rec["result"]
        by.setdefault(name, {}).setdefault(int(c.kwargs["labels"]), []).append(entry)
    rows = []
    for name, per_k in by.items():
        cols = {}
        for k, entries in sorted(per_k.items()):
            ok = [e for e in entries if "success_rate" in e]
            sr = [100 * e["success_rate"] for e in ok]
            cols[str(k)] = {
                "sr_mean": float(np.mean(sr)) if sr else None,
                "sr_per_seed": sr,
                "label_usage": [e["label_usage"] for e in ok],
                "failed": [f"seed {e['seed']}: {e['failed']}" for e in entries if "failed" in e],
                "missing": [e["seed"] for e in entries if e.get("missing")],
            }
        rows.append({"method": name, "title": METHOD_TITLES.get(name, name), "by_labels": cols})
    return rows


def table3_markdown(result: dict[str, Any]) -> str:
    """Rows: methods; columns: SR (%) and LU per budget, the paper's before/after beside."""
    ks = [str(k) for k in result["labels"]]
    paper_lu, paper = PAPER_TABLE3.get(result["env"], (None, {}))
    head = " | ".join(f"K={k}: SR (LU)" for k in ks)
    lines = [
        f"# Table 3 — fine-tuning in the unseen domain: {result['env']}",
        "",
        f"Trained runs from `{result['table1']}`; K user pairs from the unseen domain "
        f"(simulated non-expert), {result['rl_steps']:,} RL fine-tuning steps per budget, "
        f"test: {result['episodes_per_intent']} episodes per intent in the unseen domain. "
        "LU = labels used by the fine-tuning, counted by each method's code. SR in %.",
        "",
        f"| Method | {head} | paper before / after (LU {paper_lu or '?'}) |",
        "| --- |" + " ---: |" * (len(ks) + 1),
    ]
    notes = []
    for r in result["rows"]:
        cells = []
        for k in ks:
            c = r["by_labels"].get(k)
            if c is None or c["sr_mean"] is None:
                cells.append("failed" if c and c["failed"] else "-")
            else:
                lu = sorted(set(c["label_usage"]))
                cells.append(f"{c['sr_mean']:.1f} ({', '.join(str(x) for x in lu)})")
            for f in (c or {}).get("failed", []):
                notes.append(f"- {r['title']}, K={k}, {f} (FAILED after its retries)")
            if c and c["missing"]:
                notes.append(f"- {r['title']}, K={k}: seeds {c['missing']} not run yet")
        p = paper.get(r["method"])
        ref = "-" if p is None else f"{p[0]:.1f} / {p[1]:.1f}"
        lines.append(f"| {r['title']} | " + " | ".join(cells) + f" | {ref} |")
    return "\n".join([*lines, "", *notes, ""])


def plot_table3(result: dict[str, Any], path: Path) -> None:
    """Success vs label budget, one line per method."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(5, 3.4))
    for r in result["rows"]:
        pts = [
            (int(k), c["sr_mean"]) for k, c in r["by_labels"].items() if c["sr_mean"] is not None
        ]
        if pts:
            ax.plot(*zip(*sorted(pts), strict=True), "o-", label=r["title"])
    ax.set_xlabel("labels K (user pairs)")
    ax.set_ylabel("success rate, unseen domain (%)")
    ax.set_ylim(0, 102)
    ax.set_title(f"Table 3: {result['env']}, {result['rl_steps']:,} RL steps", fontsize=10)
    ax.legend(fontsize=7)
    fig.tight_layout()
    with atomic_path(path, suffix=".png") as tmp:
        fig.savefig(tmp, dpi=110)
    plt.close(fig)
