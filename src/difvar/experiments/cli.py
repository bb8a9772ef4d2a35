"""``difvar experiment ...``: the paper's tables and figures as runnable experiments."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer
from rich.console import Console

app = typer.Typer(no_args_is_help=True, help="The paper's experiments (tables and figures).")
console = Console()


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
) -> None:
    """Success in the unseen domain before and after fine-tuning with each label budget."""
    from difvar.config import FinetuneConfig
    from difvar.experiments.finetune import finetune_experiment, train_base

    budgets = sorted({int(x) for x in labels.split(",") if x.strip()})
    out = out or Path("runs") / f"experiment-finetune-{env}"
    base = run
    if base is None:
        base = train_base(env, out / "base", train_steps, base_pairs, base_rep_epochs, base_reward)
    res = finetune_experiment(
        base,
        out,
        budgets,
        seeds=seeds,
        rl_steps=rl_steps,
        episodes_per_intent=episodes_per_intent,
        finetune=FinetuneConfig(old_pairs=old_pairs, reward=ft_reward),  # type: ignore[arg-type]
    )
    console.print((out / "table.md").read_text())
    console.print(
        f"results: {out / 'results.json'}; plot: {out / 'success_vs_labels.png'} ({len(res['cells'])} cells)"
    )


@app.command("table1")
def table1_cmd(
    env: Annotated[str, typer.Option(help="row, desk, home")] = "row",
    sounds: Annotated[str, typer.Option(help="sound set, e.g. wordset")] = "wordset",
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
    out: Annotated[Path | None, typer.Option(help="experiment folder")] = None,
) -> None:
    """Table 1: every method's success rate on one (env, sound set), beside the paper's."""
    from difvar.config import Table1Config
    from difvar.experiments.table1 import run_table1

    cfg = Table1Config(
        env=env,
        sounds=sounds,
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
    folder = out or Path("runs") / f"table1-{env}-{sounds}"
    try:
        run_table1(cfg, folder)
    except ValueError as exc:
        console.print(f"[bold red]error:[/] {exc}")
        raise typer.Exit(2) from exc
    console.print((folder / "table1.md").read_text())
    console.print(f"wrote {folder / 'table1.md'} and {folder / 'table1.json'}")
