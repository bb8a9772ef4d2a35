"""Table 1: success rate of every method on one (env, sound set), beside the paper's numbers.

``run_table1`` runs the table as a Ray grid (:mod:`difvar.experiments.grid`): one shared cell
per seed collects the training pairs and trains Dif-VAR (shared by Dif-VAR (F), (H) and VAR,
which trains its triplet representation on the same pairs); one cell per method and seed
trains PPO for ``steps`` env steps and tests it on ``episodes_per_intent`` episodes per
intent with commands of unseen speakers. The experiment folder holds:

* ``cells/<method>/seed<k>.json`` (each cell's record: result or error), ``shared/`` (pairs,
  Dif-VAR, the ASR transcript cache), ``<method>/seed<k>/`` (each a run folder with its
  ``eval-<domain>.json`` and checkpoints);
* ``table1.json`` (all numbers), ``table1.md`` and ``table1.png`` (the table beside the
  paper's, with the budget stated), rewritten as each cell finishes.

Resumable: a finished cell is not run again; an interrupted one resumes from its checkpoints.
A method that does not apply (ANR on a non-speech set) is reported as "-", with the reason,
as in the paper; a cell that failed after its retries is shown as "failed" with its error.
"""

from __future__ import annotations

import shutil
import time
from pathlib import Path
from typing import Any

import numpy as np
from rich.console import Console

from difvar.audio import ensure_corpus
from difvar.config import (
    CollectConfig,
    EvalConfig,
    RepTrainConfig,
    RLConfig,
    load_config,
    save_config,
)
from difvar.config_methods import ANRConfig, Table1Config
from difvar.envs import ENVS
from difvar.experiments.grid import Cell, GridOptions, read_cell, run_grid
from difvar.methods import METHODS, Method, get_method
from difvar.methods.anr import ANR
from difvar.methods.base import MethodNotApplicable, eval_file_name
from difvar.methods.var import VAR
from difvar.representation.train import rep_metrics
from difvar.utils import PathLike, read_json, read_json_if_present, write_json, write_text_atomic

METHOD_TITLES = {
    "clip": "CLIP",
    "anr": "ANR",
    "e2e": "E2E",
    "var": "VAR",
    "difvar-flat": "Ours (F)",
    "difvar-hier": "Ours (H)",
    "oracle": "Oracle",
}
COLUMNS = tuple(METHOD_TITLES)

# Paper Table 1: env, sound set -> (PPO steps in millions, SR % per method; None = "-").
PAPER_TABLE1: dict[tuple[str, str], tuple[float, dict[str, float | None]]] = {
    ("row", "wordset"): (
        3.0,
        {
            "clip": 1.5,
            "anr": 85.5,
            "e2e": 95.5,
            "var": 97.0,
            "difvar-flat": 98.0,
            "difvar-hier": 96.0,
            "oracle": 98.0,
        },
    ),
    ("row", "nsynth"): (
        3.0,
        {
            "clip": None,
            "anr": None,
            "e2e": 92.5,
            "var": 98.0,
            "difvar-flat": 98.0,
            "difvar-hier": 97.0,
            "oracle": 98.0,
        },
    ),
    ("row", "mix"): (
        3.0,
        {
            "clip": None,
            "anr": None,
            "e2e": 94.0,
            "var": 95.5,
            "difvar-flat": 97.0,
            "difvar-hier": 95.0,
            "oracle": 98.0,
        },
    ),
    ("desk", "mix"): (
        9.0,
        {
            "clip": None,
            "anr": None,
            "e2e": 77.0,
            "var": 58.5,
            "difvar-flat": 84.5,
            "difvar-hier": 89.5,
            "oracle": 90.0,
        },
    ),
    ("home", "fsc"): (
        9.0,
        {
            "clip": 10.8,
            "anr": 66.0,
            "e2e": 68.0,
            "var": 65.6,
            "difvar-flat": 72.4,
            "difvar-hier": 76.8,
            "oracle": 79.2,
        },
    ),
}
PAPER_SOUND_NAMES = {"mix-desk": "mix"}  # our sound set -> the paper's name for it
PAPER_ANR_ACCURACY = {"wordset": 87.0, "fsc": 86.0}  # App. F, ASR + NLU intent accuracy (%)
NOT_BUILT = {
    "clip": "not built: CLIP needs pre-trained weights, which cannot be obtained offline",
}
NEEDS_REP = ("difvar-flat", "difvar-hier", "var")
SHARED = "shared"


def _method(name: str, cfg: Table1Config, out: Path, rep: Path | None) -> Method:
    if name == "anr":  # one transcript cache for all seeds
        return ANR(anr=ANRConfig(asr_cache=str(out / SHARED / f"asr-{cfg.sounds}.json")))
    if name == "var" and rep is not None and (rep / "config.yaml").is_file():
        # VAR learns from the same pairs with the same settings as Dif-VAR
        return VAR(rep_train=load_config(RepTrainConfig, rep / "config.yaml"))
    return get_method(name)


def _shared_rep(cfg: Table1Config, out: Path, seed: int, progress: bool) -> tuple[Path, Path]:
    """Dif-VAR of one seed and the pairs it learnt from (built once, reused on reruns).

    With ``cfg.rep`` the given Dif-VAR is copied into ``shared/`` (weights, config, metrics)
    and used for every seed; its pairs are ``cfg.rep_pairs`` or its metrics' ``pairs_file``.
    """
    from difvar.pipeline import collect, train_rep

    shared = out / SHARED
    if cfg.rep is not None:
        src = Path(cfg.rep)
        metrics = rep_metrics(src)
        pairs_file = cfg.rep_pairs or metrics.get("pairs_file")
        if not pairs_file or not Path(pairs_file).is_file():
            raise ValueError(
                f"{src}: the pairs it was trained on are unknown (no pairs_file in its "
                "rep-metrics.json); pass --rep-pairs PAIRS.h5"
            )
        rep = shared / "rep-given"
        rep.mkdir(parents=True, exist_ok=True)
        for name in ("rep.pt", "config.yaml"):
            shutil.copyfile(src / name, rep / name)
        write_json(
            rep / "rep-metrics.json",
            {**metrics, "pairs_file": str(Path(pairs_file).resolve()), "copied_from": str(src)},
        )
        return rep, Path(pairs_file)
    pairs = shared / f"pairs-s{seed}.h5"
    rep = shared / f"rep-s{seed}"
    if not pairs.is_file():
        collect(
            CollectConfig(env=cfg.env, sounds=cfg.sounds, n=cfg.pairs, seed=seed), pairs, progress
        )
    if not ((rep / "rep.pt").is_file() and (rep / "rep-metrics.json").is_file()):
        train_rep(
            pairs, rep, RepTrainConfig(epochs=cfg.rep_epochs, seed=seed), cfg.sounds, progress
        )
    return rep, pairs


def _finished(run: Path, cfg: Table1Config) -> dict[str, Any] | None:
    f = run / eval_file_name(cfg.eval_domain, True, cfg.eval_voices)
    if not f.is_file():
        return None
    res = read_json(f)
    same = (
        int(res.get("steps", 0)) >= cfg.steps
        and res.get("episodes_per_intent") == cfg.episodes_per_intent
        and res.get("seeds") == cfg.eval_seeds
    )
    return res if same else None


def _eval_config(cfg: Table1Config, seed: int) -> EvalConfig:
    """The test of every method: Table 1's is the original place with commands of unseen
    speakers (``eval_domain``, ``eval_voices``)."""
    return EvalConfig(
        domain=cfg.eval_domain,
        voices=cfg.eval_voices,
        episodes_per_intent=cfg.episodes_per_intent,
        seeds=cfg.eval_seeds,
        seed=10_000 + 100 * seed,
    )


def shared_rep_cell(work: Path, device: str, cfg: dict[str, Any], seed: int) -> dict[str, Any]:
    """Grid cell: the pairs and Dif-VAR of one seed (``shared/rep-s<seed>`` or ``rep-given``)."""
    c = Table1Config(**cfg)
    rep, pairs = _shared_rep(c, work.parent.parent, seed, progress=False)
    metrics = rep_metrics(rep)
    return {
        "rep": str(rep),
        "pairs": str(pairs),
        "sound_intent_acc_unseen": metrics.get("sound_intent_acc_unseen"),
    }


def method_cell(
    work: Path, device: str, cfg: dict[str, Any], name: str, seed: int, rep: str | None
) -> dict[str, Any]:
    """Grid cell: train ``name`` for ``cfg.steps`` PPO steps (resuming), test it; its Table 1 cell.

    A method that does not apply (ANR on a non-speech set) returns ``{"error": reason}``.
    """
    c = Table1Config(**cfg)
    run = work
    done = _finished(run, c)
    if done is not None:
        return _cell(run, done, c)
    rep_dir = Path(rep) if rep else None
    folder = work.parent.parent
    pairs = None
    if rep_dir is not None:  # the shared cell's record says which pairs it learnt from
        shared = read_cell(folder, f"{SHARED}/{rep_dir.name}")
        if shared is None or shared.get("status") != "done":
            raise RuntimeError(f"the shared Dif-VAR {rep_dir} is not built")
        pairs = Path(shared["result"]["pairs"])
        if name == "var" and c.rep is None and not pairs.is_file():
            _, pairs = _shared_rep(c, folder, seed, progress=False)  # not kept in git: rebuilt
    method = _method(name, c, folder, rep_dir)
    rl = RLConfig(
        env=c.env,
        sounds=c.sounds,
        method=name,
        steps=c.steps,
        n_envs=c.n_envs,
        vec_env=c.vec_env,
        seed=seed,
        checkpoint_every=None,  # the library's interval: about 10 per run, at most 50k steps
        device=device,
    )
    try:
        trained = method.train(rl, run, rep=pairs if name == "var" else rep_dir, progress=False)
        t0 = time.time()
        res = method.evaluate(run, _eval_config(c, seed), progress=False)
    except MethodNotApplicable as exc:  # e.g. ANR on non-speech: the paper's "-"
        return {"seed": seed, "error": str(exc)}
    # the training time of every segment of a resumed cell (run.json, from the checkpoints'
    # progress), then the test's
    test_s = time.time() - t0
    seconds = float(trained["wall_seconds"]) + test_s
    write_json(
        run / "table1-cell.json", {"seconds": round(seconds, 1), "test_seconds": round(test_s, 1)}
    )
    return _cell(run, res, c)


def _cell_kwargs(cfg: Table1Config) -> dict[str, Any]:
    """What a method cell's result depends on (not the list of methods or of seeds)."""
    return cfg.model_dump(exclude={"methods", "seeds"})


def table1_cells(cfg: Table1Config, folder: Path) -> list[Cell]:
    """The grid: one shared Dif-VAR cell per seed (if a method needs it), one cell per method."""
    cells: list[Cell] = []
    kw = _cell_kwargs(cfg)
    for k in range(cfg.seeds):
        seed = cfg.seed + k
        needs = any(m in NEEDS_REP for m in cfg.methods)
        rep_key = f"{SHARED}/rep-given" if cfg.rep is not None else f"{SHARED}/rep-s{seed}"
        if needs and not any(c.key == rep_key for c in cells):
            cells.append(Cell(rep_key, f"{__name__}:shared_rep_cell", {"cfg": kw, "seed": seed}))
        for name in cfg.methods:
            if name in NOT_BUILT:
                continue
            rep = str(folder / rep_key) if name in NEEDS_REP else None
            cells.append(
                Cell(
                    f"{name}/seed{seed}",
                    f"{__name__}:method_cell",
                    {"cfg": kw, "name": name, "seed": seed, "rep": rep},
                    deps=(rep_key,) if rep else (),
                    title=f"{METHOD_TITLES.get(name, name)}, seed {seed}",
                )
            )
    return cells


def collect_cells(
    cfg: Table1Config, folder: Path, cells: list[Cell]
) -> dict[str, list[dict[str, Any]]]:
    """Table rows' inputs from the cell files: per method, its seeds' cells (or errors)."""
    out: dict[str, list[dict[str, Any]]] = {m: [] for m in cfg.methods}
    for c in cells:
        if c.fn.endswith(":shared_rep_cell"):
            rec = read_cell(folder, c.key)
            if rec and rec["status"] == "failed":  # its methods fail too; say why once
                out.setdefault("_shared", []).append({"key": c.key, "error": rec["error"]})
            continue
        name, seed = c.kwargs["name"], c.kwargs["seed"]
        rec = read_cell(folder, c.key)
        if rec is None or rec.get("spec") != c.spec:
            out[name].append({"seed": seed, "missing": True})
        elif rec["status"] == "failed":
            out[name].append(
                {"seed": seed, "failed": rec["error"], "attempts": rec.get("attempts")}
            )
        else:
            out[name].append(rec["result"])
    return out


def run_table1(
    cfg: Table1Config,
    out: PathLike,
    progress: bool = True,
    grid: GridOptions | None = None,
) -> dict[str, Any]:
    """Train and test ``cfg.methods`` on ``(cfg.env, cfg.sounds)`` as a Ray grid.

    Writes ``cells/`` (one record per cell), ``table1.json`` and ``table1.md`` (rewritten as
    each cell finishes). Raises ``ValueError`` for unknown methods or envs.
    """
    unknown = [m for m in cfg.methods if m not in METHODS and m not in NOT_BUILT]
    if unknown:
        raise ValueError(f"unknown method(s) {unknown}; known: {sorted(METHODS)}")
    if cfg.env not in ENVS:
        raise ValueError(f"unknown env {cfg.env!r}; known: {sorted(ENVS)}")
    folder = Path(out).resolve()
    folder.mkdir(parents=True, exist_ok=True)
    save_config(cfg, folder / "table1.yaml")
    con = Console(quiet=not progress)
    ensure_corpus(cfg.sounds)  # built once here, read by every cell
    cells = table1_cells(cfg, folder)
    t_start = time.time()

    def rewrite(_rec: dict[str, Any] | None = None) -> dict[str, Any]:
        return _write(cfg, folder, collect_cells(cfg, folder, cells), time.time() - t_start)

    con.print(f"Table 1 grid: {len(cells)} cell(s) ({cfg.env} + {cfg.sounds}, {cfg.steps:,} steps)")
    run_grid(cells, folder, grid, on_record=rewrite, log=con.print)
    return rewrite()


def _cell(run: Path, res: dict[str, Any], cfg: Table1Config) -> dict[str, Any]:
    info = read_json_if_present(run / "run.json")
    timing = read_json_if_present(run / "table1-cell.json")
    cell = {
        "seed": int(run.name.removeprefix("seed")),
        "success_rate": res["success_rate"],
        "per_intent": res["per_intent"],
        "episodes": res["episodes"],
        "steps": int(info.get("steps", res.get("steps", 0))),
        "label_usage": (res.get("label_usage") or {}).get("total"),
        "train_seconds": info.get("wall_seconds"),
        "seconds": timing.get("seconds"),
        # False: trained in segments of which the first were not timed (resumed before
        # checkpoints kept their progress), so ``seconds`` is a lower bound
        "seconds_complete": bool(info.get("wall_complete", False)),
        "run": str(run),
    }
    for key in ("asr_nlu_accuracy_unseen", "parameters", "policy_choice_accuracy"):
        if key in res and res[key] is not None:
            cell[key] = res[key]
    return cell


def _seconds(row: dict[str, Any]) -> str:
    """A row's cell times (s), "≥ t" where a cell's training time misses untimed segments."""
    return ", ".join(
        ("" if ok else "≥ ") + _fmt(t, 0)
        for t, ok in zip(row["cell_seconds"], row["cell_seconds_complete"], strict=True)
        if t is not None
    )


def _fmt(x: float | None, digits: int = 1) -> str:
    return "-" if x is None else f"{x:.{digits}f}"


def _write(
    cfg: Table1Config, folder: Path, cells: dict[str, list[dict[str, Any]]], seconds: float
) -> dict[str, Any]:
    paper_key = (cfg.env, PAPER_SOUND_NAMES.get(cfg.sounds, cfg.sounds))
    paper_steps, paper = PAPER_TABLE1.get(paper_key, (None, {}))
    rows = []
    for name in sorted(
        set(cfg.methods) | {"clip"}, key=lambda m: COLUMNS.index(m) if m in COLUMNS else 99
    ):
        runs = [c for c in cells.get(name, []) if "success_rate" in c]
        errors = [c["error"] for c in cells.get(name, []) if "error" in c]
        failed = [c for c in cells.get(name, []) if "failed" in c]
        missing = [c["seed"] for c in cells.get(name, []) if c.get("missing")]
        status = [
            f"seed {c['seed']} FAILED after {c.get('attempts') or '?'} attempt(s): {c['failed']}"
            for c in failed
        ]
        if missing:
            status.append(f"seed(s) {missing} not run yet (rerun the command to resume)")
        sr = [100 * c["success_rate"] for c in runs]
        rows.append(
            {
                "method": name,
                "title": METHOD_TITLES.get(name, name),
                "paper_sr": paper.get(name),
                "sr_mean": float(np.mean(sr)) if sr else None,
                "sr_std": float(np.std(sr)) if len(sr) > 1 else None,
                "sr_per_seed": sr,
                "label_usage": runs[0]["label_usage"] if runs else None,
                "steps": runs[0]["steps"] if runs else None,
                "train_seconds": [c["train_seconds"] for c in runs],
                "cell_seconds": [c["seconds"] for c in runs],
                "cell_seconds_complete": [bool(c.get("seconds_complete")) for c in runs],
                "note": NOT_BUILT.get(name) or ("; ".join(sorted(set(errors)) + status) or None),
                "failed": len(failed),
                "missing": len(missing),
                "cells": cells.get(name, []),
            }
        )
    shared_errors = [f"{c['key']} FAILED: {c['error']}" for c in cells.get("_shared", [])]
    result = {
        "config": cfg.model_dump(),
        "shared_errors": shared_errors,
        "paper_steps_millions": paper_steps,
        "rows": rows,
        "seconds": round(seconds, 1),
    }
    write_json(folder / "table1.json", result)
    write_text_atomic(folder / "table1.md", table_markdown(cfg, result, folder))
    plot_table1(cfg, result, folder / "table1.png")
    return result


def plot_table1(cfg: Table1Config, result: dict[str, Any], path: Path) -> None:
    """Bars: our SR (mean, seeds as dots) beside the paper's, per method; budget in the title."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from difvar.utils import atomic_path

    rows = result["rows"]
    x = np.arange(len(rows))
    fig, ax = plt.subplots(figsize=(7, 3.4))
    paper = [r["paper_sr"] if r["paper_sr"] is not None else 0.0 for r in rows]
    ours = [r["sr_mean"] if r["sr_mean"] is not None else 0.0 for r in rows]
    ax.bar(x - 0.2, paper, 0.4, label=f"paper ({result['paper_steps_millions'] or '?'} M steps)")
    ax.bar(x + 0.2, ours, 0.4, label=f"ours ({cfg.steps / 1e6:.3g} M steps, {cfg.seeds} seed(s))")
    for i, r in enumerate(rows):
        ax.plot([x[i] + 0.2] * len(r["sr_per_seed"]), r["sr_per_seed"], "k.", ms=4)
        if r["sr_mean"] is None:
            tag = "failed" if r.get("failed") else "-"
            ax.text(x[i] + 0.2, 2, tag, ha="center", va="bottom", fontsize=7, rotation=90)
    ax.set_xticks(x, [r["title"] for r in rows], fontsize=8)
    ax.set_ylabel("success rate (%)")
    ax.set_ylim(0, 105)
    ax.set_title(f"Table 1: {cfg.env} + {cfg.sounds}", fontsize=10)
    ax.legend(fontsize=7, loc="upper left")
    fig.tight_layout()
    with atomic_path(path, suffix=".png") as tmp:
        fig.savefig(tmp, dpi=110)
    plt.close(fig)


def _thousands(x: Any) -> str:
    return f"{x:,}" if isinstance(x, int) else "?"


def _rep_budget(cfg: Table1Config, folder: Path) -> str:
    given = folder / SHARED / "rep-given" / "rep-metrics.json"
    if cfg.rep is not None and given.is_file():
        m = read_json(given)
        return (
            f"Dif-VAR reused from `{cfg.rep}` ({_thousands(m.get('pairs'))} pairs, "
            f"{m.get('epochs', '?')} epochs; VAR trained on the same pairs with the same settings)"
        )
    return f"{cfg.pairs:,} training pairs and {cfg.rep_epochs} epochs for the representations"


def _rep_quality(folder: Path) -> list[str]:
    """Unseen-speaker sound intent accuracy (nearest centroid) of each representation used."""
    out = []
    for name, pattern in (
        ("Dif-VAR", f"{SHARED}/rep-*/rep-metrics.json"),
        ("VAR", "var/seed*/rep-var/rep-metrics.json"),
    ):
        for f in sorted(folder.glob(pattern)):
            acc = read_json(f).get("sound_intent_acc_unseen")
            if acc is not None:
                out.append(
                    f"- {name} representation `{f.parent.relative_to(folder)}`: sound intent "
                    f"accuracy on unseen speakers {100 * acc:.1f} % (nearest centroid)"
                )
    return out


def table_markdown(cfg: Table1Config, result: dict[str, Any], folder: Path) -> str:
    """The Markdown table: ours beside the paper's, budget and test protocol stated."""
    paper_steps = result["paper_steps_millions"]
    lines = [
        f"# Table 1 — {cfg.env} + {cfg.sounds}",
        "",
        f"Budget: **{cfg.steps:,} PPO env steps** per method and seed "
        f"({cfg.steps / 1e6:.3g} M; paper: {paper_steps if paper_steps else '?'} M), "
        f"{cfg.seeds} seed(s), {_rep_budget(cfg, folder)}, "
        f"{cfg.n_envs} envs. Test: {cfg.episodes_per_intent} episodes per "
        f"intent x {cfg.eval_seeds} env seed(s), commands of {cfg.eval_voices} speakers in "
        f"the {cfg.eval_domain} place. SR in %.",
        "",
        "| Method | SR paper | SR ours | per seed | LU (labels) | PPO steps | train + test (s) |",
        "| --- | ---: | ---: | --- | ---: | ---: | ---: |",
    ]
    notes = []
    for r in result["rows"]:
        ours = (
            ("failed" if r.get("failed") else "-")
            if r["sr_mean"] is None
            else _fmt(r["sr_mean"]) + (f" ± {_fmt(r['sr_std'])}" if r["sr_std"] is not None else "")
        )
        lines.append(
            f"| {r['title']} | {_fmt(r['paper_sr'])} | {ours} | "
            f"{', '.join(_fmt(x) for x in r['sr_per_seed']) or '-'} | "
            f"{r['label_usage'] if r['label_usage'] is not None else '-'} | "
            f"{r['steps'] if r['steps'] is not None else '-'} | "
            f"{_seconds(r) or '-'} |"
        )
        if r["note"]:
            notes.append(f"- {r['title']}: {r['note']}")
        for c in r["cells"]:
            if "asr_nlu_accuracy_unseen" in c:
                ref = PAPER_ANR_ACCURACY.get(cfg.sounds)
                notes.append(
                    f"- ANR, seed {c['seed']}: ASR + NLU intent accuracy on unseen speakers "
                    f"{100 * c['asr_nlu_accuracy_unseen']:.1f} %"
                    + (f" (paper: {ref:.0f} %)" if ref else "")
                )
            if "parameters" in c and c["parameters"]:
                p = c["parameters"]
                notes.append(
                    f"- Ours (H), seed {c['seed']}: {p['hier'] // p['per_policy']} policies x "
                    f"{p['per_policy']:,} = {p['hier']:,} trainable parameters vs {p['flat']:,} "
                    f"for the flat policy (sub-policy CNN output {p['features_dim']}, hidden "
                    f"{p['hidden']}); Eq. 7 chose the right policy in "
                    f"{100 * c.get('policy_choice_accuracy', float('nan')):.1f} % of test steps"
                )
    notes += [f"- {e}" for e in result.get("shared_errors", [])]
    notes += _rep_quality(folder)
    cell_seconds = [
        c["seconds"] for r in result["rows"] for c in r["cells"] if c.get("seconds") is not None
    ]
    if not all(ok for r in result["rows"] for ok in r["cell_seconds_complete"]):
        notes.append(
            "- ≥ s: the cell was trained in segments, the first of them before checkpoints kept "
            "their training time (`checkpoints/progress.json`), so only the later ones are counted"
        )
    every = [c for r in result["rows"] for c in r["cells"]]
    n_failed = sum("failed" in c for c in every)
    n_missing = sum(bool(c.get("missing")) for c in every)
    n_done = len(every) - n_failed - n_missing
    lines += [
        "",
        *notes,
        "",
        f"Time of the cells (train + test, per method and seed): "
        f"{sum(cell_seconds) / 60:.1f} min in all; this call: {result['seconds'] / 60:.1f} min "
        "(finished cells are skipped on reruns).",
        "",
        f"Grid cells (method x seed, `cells/`): {n_done} done, {n_failed} failed, "
        f"{n_missing} not run yet.",
        "",
    ]
    return "\n".join(lines)
