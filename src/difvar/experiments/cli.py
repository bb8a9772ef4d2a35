"""``difvar experiment ...``: the paper's tables and figures as runnable experiments."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer
from rich.console import Console

app = typer.Typer(no_args_is_help=True, help="The paper's experiments (tables and figures).")
console = Console()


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
    )
    folder = out or Path("runs") / f"table1-{env}-{sounds}"
    try:
        run_table1(cfg, folder)
    except ValueError as exc:
        console.print(f"[bold red]error:[/] {exc}")
        raise typer.Exit(2) from exc
    console.print((folder / "table1.md").read_text())
    console.print(f"wrote {folder / 'table1.md'} and {folder / 'table1.json'}")
