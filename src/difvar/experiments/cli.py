"""``difvar experiment ...``: the paper's tables and figures as runnable experiments."""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING, Annotated

import typer
from rich.console import Console

if TYPE_CHECKING:
    from difvar.experiments.grid import GridOptions

app = typer.Typer(no_args_is_help=True, help="The paper's experiments (tables and figures).")
console = Console()

# Every experiment runs its cells as Ray tasks; these options size and place them.
Address = Annotated[
    str | None,
    typer.Option(help="Ray cluster to join: auto or HOST:PORT (default: a local Ray here)"),
]
CpusPerCell = Annotated[float, typer.Option(help="CPU cores reserved per cell")]
GpusPerCell = Annotated[float, typer.Option(help="GPUs per cell (a cell given one uses CUDA)")]
Retries = Annotated[int, typer.Option(help="extra attempts of a failed cell before it is reported")]


def _grid(address: str | None, cpus: float, gpus: float, retries: int) -> GridOptions:
    from difvar.experiments.grid import GridOptions

    if cpus <= 0 or gpus < 0 or retries < 0:
        _fail("--cpus-per-cell must be > 0, --gpus-per-cell and --retries >= 0")
    return GridOptions(address=address, cpus_per_cell=cpus, gpus_per_cell=gpus, max_retries=retries)


def _fail(msg: str) -> None:
    console.print(f"[bold red]error:[/] {msg}")
    raise typer.Exit(2)


def _ints(text: str, option: str) -> list[int]:
    """A comma separated list of non-negative integers (sorted, unique)."""
    try:
        vals = sorted({int(x) for x in text.split(",") if x.strip()})
    except ValueError:
        _fail(f"{option} {text}: give whole numbers separated by commas, e.g. 0,50,150")
    if not vals or vals[0] < 0:
        _fail(f"{option} {text}: give one or more numbers >= 0")
    return vals


def _envs(env: str) -> list[str]:
    """``--env``: one world, a comma separated list, or ``all``."""
    from difvar.envs import ENVS

    names = list(ENVS) if env == "all" else [e.strip() for e in env.split(",") if e.strip()]
    bad = [e for e in names if e not in ENVS]
    if bad or not names:
        _fail(f"--env {env}: unknown world(s) {bad}; use one of {sorted(ENVS)} or all")
    return names


@app.command("finetune")
def finetune_cmd(
    env: Annotated[str, typer.Option(help="row, desk, home, row-real")] = "row",
    run: Annotated[
        Path | None, typer.Option(help="trained run to adapt (default: train one)")
    ] = None,
    labels: Annotated[
        str, typer.Option(help="label budgets, comma separated")
    ] = "0,50,100,150,300",
    rl_steps: Annotated[int, typer.Option(help="self-supervised PPO steps per budget")] = 100_000,
    seeds: int = 1,
    episodes_per_intent: int = 50,
    old_pairs: int = 2000,
    train_steps: Annotated[int, typer.Option(help="PPO steps when --run is not given")] = 300_000,
    base_pairs: Annotated[int, typer.Option(help="pairs when --run is not given")] = 20_000,
    base_rep_epochs: Annotated[
        int, typer.Option(help="Dif-VAR epochs when --run is not given")
    ] = 12,
    base_reward: Annotated[
        str, typer.Option(help="reward of the base RL when --run is not given: i, ic, i+, ic+")
    ] = "ic+",
    ft_reward: Annotated[
        str | None, typer.Option(help="RL fine-tuning reward (default: the trained run's)")
    ] = None,
    out: Annotated[Path | None, typer.Option(help="experiment folder")] = None,
    address: Address = None,
    cpus_per_cell: CpusPerCell = 1.0,
    gpus_per_cell: GpusPerCell = 0.0,
    retries: Retries = 2,
) -> None:
    """Success in the unseen domain before and after fine-tuning with each label budget."""
    from difvar.config import FinetuneConfig
    from difvar.experiments.finetune import finetune_experiment, train_base

    grid = _grid(address, cpus_per_cell, gpus_per_cell, retries)
    budgets = _ints(labels, "--labels")
    if run is not None and not (run / "config.yaml").is_file():
        _fail(f"--run {run}: not a run folder (no config.yaml); train one with `difvar train-rl`")
    out = out or Path("runs") / f"experiment-finetune-{env}"
    base = run
    if base is None:
        _envs(env)
        base = train_base(env, out / "base", train_steps, base_pairs, base_rep_epochs, base_reward)
    try:
        res = finetune_experiment(
            base,
            out,
            budgets,
            seeds=seeds,
            rl_steps=rl_steps,
            episodes_per_intent=episodes_per_intent,
            finetune=FinetuneConfig(old_pairs=old_pairs, reward=ft_reward),  # type: ignore[arg-type]
            grid=grid,
        )
    except ValueError as exc:
        _fail(str(exc))
    console.print((out / "table.md").read_text())
    console.print(
        f"results: {out / 'results.json'}; plot: {out / 'success_vs_labels.png'} ({len(res['cells'])} cells)"
    )


@app.command("table1")
def table1_cmd(
    env: Annotated[str, typer.Option(help="row, desk, home, row-real, a list, or all")] = "row",
    sounds: Annotated[
        str, typer.Option(help="sound set, e.g. wordset (default: each world's own)")
    ] = "",
    steps: Annotated[int, typer.Option(help="PPO env steps per method and seed")] = 200_000,
    seeds: int = 1,
    methods: Annotated[
        str,
        typer.Option(help="comma separated: anr,e2e,var,difvar-flat,difvar-hier,oracle"),
    ] = "anr,e2e,var,difvar-flat,difvar-hier,oracle",
    pairs: Annotated[int, typer.Option(help="training pairs for Dif-VAR and VAR")] = 20_000,
    rep_epochs: int = 10,
    n_envs: int = 4,
    episodes_per_intent: int = 50,
    eval_seeds: int = 1,
    rep: Annotated[
        Path | None, typer.Option(help="reuse this trained Dif-VAR folder (default: train one)")
    ] = None,
    rep_pairs: Annotated[
        Path | None, typer.Option(help="the pairs file --rep was trained on")
    ] = None,
    out: Annotated[
        Path | None, typer.Option(help="experiment folder (one world: the folder itself)")
    ] = None,
    address: Address = None,
    cpus_per_cell: CpusPerCell = 1.0,
    gpus_per_cell: GpusPerCell = 0.0,
    retries: Retries = 2,
) -> None:
    """Table 1: every method's success rate on one (env, sound set), beside the paper's."""
    from pydantic import ValidationError

    from difvar.config import Table1Config
    from difvar.experiments.grid import GridError
    from difvar.experiments.table1 import run_table1
    from difvar.pipeline import default_sounds

    grid = _grid(address, cpus_per_cell, gpus_per_cell, retries)
    worlds = _envs(env)
    if rep is not None and len(worlds) > 1:
        _fail("--rep is one world's Dif-VAR; give a single --env with it")
    for world in worlds:
        snd = sounds or default_sounds(world)
        try:
            cfg = Table1Config(
                env=world,
                sounds=snd,
                steps=steps,
                seeds=seeds,
                methods=[m.strip() for m in methods.split(",") if m.strip()],
                pairs=pairs,
                rep_epochs=rep_epochs,
                n_envs=n_envs,
                episodes_per_intent=episodes_per_intent,
                eval_seeds=eval_seeds,
                rep=str(rep) if rep else None,
                rep_pairs=str(rep_pairs) if rep_pairs else None,
            )
        except ValidationError as exc:
            _fail(f"table1 options: {exc.errors()[0]['msg']}")
        if out is None:
            folder = Path("runs") / f"table1-{world}-{snd}"
        else:
            folder = out if len(worlds) == 1 else out / f"{world}-{snd}"
        try:
            run_table1(cfg, folder, grid=grid)
        except (ValueError, GridError) as exc:
            _fail(str(exc))
        console.print((folder / "table1.md").read_text())
        console.print(
            f"wrote {folder / 'table1.md'}, {folder / 'table1.png'} and {folder / 'table1.json'}"
        )
