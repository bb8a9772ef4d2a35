"""Table 5: seconds per action of every method (App. "Time efficiency"; paper: GTX 1080 Ti).

One Ray grid cell per (device, method): ``cpu/<method>`` always (one torch thread, CUDA
hidden), ``cuda/<method>`` when a GPU is there. A cell takes the method's trained run (from a
Table 1 folder) or trains a tiny one (speed does not depend on the weights, only on the
networks, which have their default sizes), then times the method's own test loop
(``Method.evaluate_run``: observation wrappers, representation, policy) against the bare env:

    model s/action = (t_eval(E) - t_eval(1) - t_env(E - 1)) / ((E - 1) * T * n_intents)

where ``t_eval(E)`` runs E episodes per intent (one env per intent, batched), the difference
with E = 1 cancels loading and building (each the fastest of ``TIMING_REPEATS`` runs), and ``t_env`` steps the same envs with random actions
for the same number of steps. ANR's intents come from a transcript cache during the test, so
its ASR + NLU per command is timed apart (pocketsphinx on test clips) and added once per
episode (``/ T``). Writes ``cells/``, ``table5.json`` and ``table5.md``.
"""

from __future__ import annotations

import statistics
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
from rich.console import Console

from difvar.experiments.grid import Cell, GridOptions, read_cell, run_grid
from difvar.experiments.table1 import METHOD_TITLES
from difvar.utils import PathLike, read_json, write_json, write_text_atomic

PAPER_TABLE5 = {"anr": 0.041, "e2e": 0.018, "var": 0.024, "difvar-flat": 0.022}  # s, iTHOR + FSC
PAPER_NOTE = "paper: iTHOR + FSC, GTX 1080 Ti + i7-8700, 12,500 samples; Ours = Dif-VAR"
ALL_METHODS = ("anr", "e2e", "var", "difvar-flat", "difvar-hier", "oracle")
ASR_CLIPS = 10  # test clips transcribed to time ANR's ASR + NLU per command
TINY_STEPS = 256  # PPO steps of a run trained only to be timed
TINY_N_ENVS = 2
TIMING_REPEATS = 3  # each evaluation is timed this often and its fastest run counts (timeit's rule)


def _tiny_run(
    method: str, env: str, sounds: str, run: Path, rep: Path | None, pairs: Path | None, dev: str
) -> Path:
    from difvar.config import PPOConfig, RLConfig
    from difvar.methods import get_method

    if (run / "run.json").is_file():
        return run
    cfg = RLConfig(
        env=env,
        sounds=sounds,
        method=method,
        steps=TINY_STEPS,
        n_envs=TINY_N_ENVS,
        vec_env="dummy",
        device=dev,
        checkpoint_every=TINY_STEPS,
        ppo=PPOConfig(n_steps=64, batch_size=64, n_epochs=1),
    )
    get_method(method).train(cfg, run, rep=pairs if method == "var" else rep, progress=False)
    return run


def _fastest(fn: Callable[[], Any], repeats: int = TIMING_REPEATS) -> float:
    """Wall seconds of the fastest of ``repeats`` calls of ``fn``: other jobs on the machine
    only ever add time, so the minimum is the least disturbed measurement (and a difference of
    two such times does not go negative when a single run is delayed)."""
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return min(times)


def _env_seconds(env: str, env_kwargs: dict[str, Any], steps: int, seed: int) -> float:
    """Wall time of ``steps`` batched steps of one env per intent with random actions."""
    from difvar.envs import env_class
    from difvar.rl.vec import goal_vec_env

    n = len(env_class(env).intent_names)
    venv = goal_vec_env(env, list(range(n)), seed, env_kwargs)
    rng = np.random.default_rng(seed)
    venv.reset()
    t0 = time.perf_counter()
    for _ in range(steps):
        venv.step(rng.integers(0, venv.action_space.n, n))
    dt = time.perf_counter() - t0
    venv.close()
    return dt


def _asr_seconds(env_kwargs: dict[str, Any], run: Path) -> float:
    """Median seconds of pocketsphinx + the run's NLU on one test clip."""
    from difvar.audio import load_audio
    from difvar.audio.asr import PocketSphinxASR
    from difvar.envs import load_bank
    from difvar.methods.anr import NLU_FILE, IntentClassifier

    bank = load_bank(env_kwargs["sounds"], "unseen")
    asr, nlu = PocketSphinxASR(), IntentClassifier.load(run / NLU_FILE)
    times = []
    for p in list(bank.paths)[:ASR_CLIPS]:
        wav = load_audio(Path(bank.root) / p, asr.sample_rate)
        t0 = time.perf_counter()
        nlu.predict([asr.transcribe(wav)])
        times.append(time.perf_counter() - t0)
    return statistics.median(times)


def timing_cell(
    work: Path,
    device: str,
    method: str,
    env: str,
    sounds: str,
    episodes: int,
    run: str | None = None,
    rep: str | None = None,
    pairs: str | None = None,
) -> dict[str, Any]:
    """Grid cell: seconds per action of ``method`` on ``device`` (see the module docstring)."""
    import torch

    from difvar.config import EvalConfig
    from difvar.envs import env_class
    from difvar.methods import get_method
    from difvar.methods.base import run_config
    from difvar.utils import limit_threads

    limit_threads(1)
    if run is None:
        trained = _tiny_run(
            method,
            env,
            sounds,
            work / "run",
            Path(rep) if rep else None,
            Path(pairs) if pairs else None,
            device,
        )
    else:
        trained = Path(run)
    rl = run_config(trained)
    m = get_method(method)
    n_intents = len(env_class(rl.env).intent_names)
    probe = env_class(rl.env)(sounds=rl.sounds, **rl.env_kwargs)
    length = int(probe.episode_length)
    probe.close()
    ev = EvalConfig(domain="unseen", episodes_per_intent=1, seeds=1)
    m.evaluate_run(trained, ev, progress=False)  # warm-up (caches, first CUDA calls)
    t_one = _fastest(lambda: m.evaluate_run(trained, ev, progress=False))
    many = ev.model_copy(update={"episodes_per_intent": episodes})
    t_many = _fastest(lambda: m.evaluate_run(trained, many, progress=False))
    steps = (episodes - 1) * length
    kwargs = {"sounds": rl.sounds, "domain": "unseen", "image_size": rl.image_size}
    t_env = _env_seconds(rl.env, {**kwargs, **rl.env_kwargs}, steps, ev.seed)
    actions = steps * n_intents
    model = (t_many - t_one - t_env) / actions
    out: dict[str, Any] = {
        "method": method,
        "device": device,
        "cuda_name": torch.cuda.get_device_name(0) if device == "cuda" else None,
        "torch_threads": torch.get_num_threads(),
        "seconds_per_action": model,
        "seconds_per_action_with_env": (t_many - t_one) / actions,
        "env_seconds_per_action": t_env / actions,
        "actions_timed": actions,
        "batch": n_intents,
        "episode_length": length,
        "run": str(trained),
        "run_trained_for_timing": run is None,
    }
    if method == "anr":
        asr = _asr_seconds(kwargs, trained)
        out["asr_nlu_seconds_per_command"] = asr
        out["seconds_per_action_policy_only"] = model
        out["seconds_per_action"] = model + asr / length
        out["seconds_per_action_with_env"] += asr / length
    return out


def vars_pairs_cell(work: Path, device: str, env: str, sounds: str, n: int) -> dict[str, Any]:
    """Grid cell: a small pairs file for VAR's triplet representation (timing only)."""
    from difvar.config import CollectConfig
    from difvar.pipeline import collect

    work.mkdir(parents=True, exist_ok=True)
    path = work / "pairs.h5"
    if not path.is_file():
        collect(CollectConfig(env=env, sounds=sounds, n=n), path, progress=False)
    return {"pairs": str(path)}


def timing_cells(
    methods: list[str],
    env: str,
    sounds: str,
    episodes: int,
    *,
    cuda: bool,
    folder: Path,
    table1: Path | None = None,
    rep: Path | None = None,
    var_pairs: int = 300,
) -> list[Cell]:
    """CPU cells for every method (and CUDA cells when ``cuda``)."""
    cells: list[Cell] = []
    runs = {}
    if table1 is not None:
        for m in methods:
            r = table1 / m / "seed0"
            if (r / "run.json").is_file():
                runs[m] = str(r.resolve())
    needs_pairs = "var" in methods and "var" not in runs
    if needs_pairs:
        cells.append(
            Cell(
                "shared/var-pairs",
                f"{__name__}:vars_pairs_cell",
                {"env": env, "sounds": sounds, "n": var_pairs},
            )
        )
    for dev in ("cpu", "cuda") if cuda else ("cpu",):
        for m in methods:
            kw: dict[str, Any] = {"method": m, "env": env, "sounds": sounds, "episodes": episodes}
            deps: tuple[str, ...] = ()
            if m in runs:
                kw["run"] = runs[m]
            elif m in ("difvar-flat", "difvar-hier") and rep is not None:
                kw["rep"] = str(rep.resolve())
            elif m == "var":
                kw["pairs"] = str(folder / "shared" / "var-pairs" / "pairs.h5")
                deps = ("shared/var-pairs",)
            cells.append(
                Cell(
                    f"{dev}/{m}",
                    f"{__name__}:timing_cell",
                    kw,
                    deps=deps,
                    gpus=1.0 if dev == "cuda" else 0.0,
                )
            )
    return cells


def run_timing(
    out: PathLike,
    methods: list[str],
    *,
    env: str = "row",
    sounds: str = "wordset",
    episodes: int = 6,
    table1: PathLike | None = None,
    rep: PathLike | None = None,
    cuda: bool = False,
    grid: GridOptions | None = None,
    progress: bool = True,
) -> dict[str, Any]:
    """Time every method; write ``table5.json`` and ``table5.md`` into ``out``."""
    from difvar.audio import ensure_corpus

    if episodes < 2:
        raise ValueError("--episodes must be >= 2 (one episode is the baseline subtracted)")
    needs_rep = [m for m in methods if m in ("difvar-flat", "difvar-hier")]
    if needs_rep and rep is None and table1 is None:
        raise ValueError(f"{needs_rep} need a Dif-VAR: pass --rep DIR (e.g. checkpoints/...)")
    folder = Path(out).resolve()
    folder.mkdir(parents=True, exist_ok=True)
    ensure_corpus(sounds)
    cells = timing_cells(
        methods,
        env,
        sounds,
        episodes,
        cuda=cuda,
        folder=folder,
        table1=Path(table1).resolve() if table1 else None,
        rep=Path(rep) if rep else None,
    )
    meta = {"env": env, "sounds": sounds, "episodes_per_intent": episodes, "methods": methods}

    def rewrite(_rec: dict[str, Any] | None = None) -> dict[str, Any]:
        rows = []
        for c in cells:
            if not c.fn.endswith(":timing_cell"):
                continue
            rec = read_cell(folder, c.key)
            if rec is None or rec.get("spec") != c.spec:
                rows.append({"key": c.key, "missing": True})
            elif rec["status"] == "failed":
                rows.append({"key": c.key, "failed": rec["error"]})
            else:
                rows.append({"key": c.key, **rec["result"]})
        result = {**meta, "rows": rows}
        write_json(folder / "table5.json", result)
        write_text_atomic(folder / "table5.md", table5_markdown(result))
        return result

    log = Console(quiet=not progress).print
    log(f"timing grid: {len(cells)} cell(s) ({', '.join(methods)}; CUDA: {cuda})")
    run_grid(cells, folder, grid, on_record=rewrite, log=log)
    return rewrite()


def table5_markdown(result: dict[str, Any]) -> str:
    """Rows: methods; columns: s/action on each device, beside the paper's."""
    devices = sorted({r["key"].split("/")[0] for r in result["rows"]})
    head = " | ".join(f"{d.upper()} s/action (with env)" for d in devices)
    lines = [
        f"# Table 5 — seconds per action: {result['env']} + {result['sounds']}",
        "",
        f"Model time per action = the method's test loop minus the bare env, batched over the "
        f"test envs (one per intent), {result['episodes_per_intent'] - 1} timed episodes per "
        "intent; CPU: one torch thread, CUDA hidden. ANR adds its ASR + NLU per command / T.",
        "",
        f"| Method | {head} | paper (s) |",
        "| --- |" + " ---: |" * (len(devices) + 1),
    ]
    notes = []
    by = {r["key"]: r for r in result["rows"]}
    for m in result["methods"]:
        cols = []
        for d in devices:
            r = by.get(f"{d}/{m}", {"missing": True})
            if "failed" in r:
                cols.append("failed")
                notes.append(f"- {METHOD_TITLES.get(m, m)} ({d}): FAILED: {r['failed']}")
            elif r.get("missing"):
                cols.append("not run")
            else:
                cols.append(
                    f"{r['seconds_per_action']:.5f} ({r['seconds_per_action_with_env']:.5f})"
                )
                if "asr_nlu_seconds_per_command" in r:
                    notes.append(
                        f"- ANR ({d}): ASR + NLU {r['asr_nlu_seconds_per_command']:.3f} s per "
                        f"command; policy alone {r['seconds_per_action_policy_only']:.5f} s/action"
                    )
                if r.get("cuda_name"):
                    notes.append(f"- CUDA device: {r['cuda_name']}")
        paper = PAPER_TABLE5.get(m)
        lines.append(
            f"| {METHOD_TITLES.get(m, m)} | "
            + " | ".join(cols)
            + f" | {paper if paper is not None else '-'} |"
        )
    runs = [r for r in result["rows"] if r.get("run_trained_for_timing")]
    if runs:
        notes.append(
            f"- runs trained for timing only ({TINY_STEPS} PPO steps, default network sizes): "
            + ", ".join(sorted({r["method"] for r in runs}))
        )
    notes.append(f"- {PAPER_NOTE}")
    return "\n".join([*lines, "", *dict.fromkeys(notes), ""])


def read_table5(folder: PathLike) -> dict[str, Any]:
    """The ``table5.json`` of a timing folder."""
    return read_json(Path(folder) / "table5.json")
