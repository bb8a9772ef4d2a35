"""``difvar sounds ...``: build, import, check and show sound sets."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer
from rich.console import Console

app = typer.Typer(no_args_is_help=True, help="Sound corpora: build, import, check, show.")
console = Console()


def _fail(msg: str) -> None:
    console.print(f"[bold red]error:[/] {msg}")
    raise typer.Exit(2)


@app.command("build")
def sounds_build(
    name: Annotated[str, typer.Argument(help="sound set: wordset, ...")],
    out: Annotated[
        Path | None, typer.Option(help="target folder (default data/sounds/NAME)")
    ] = None,
    n_espeak: Annotated[
        int | None, typer.Option(help="espeak-ng persons (default: the set's)")
    ] = None,
    takes: Annotated[int | None, typer.Option(help="utterances per voice and intent")] = None,
    seed: int = 0,
    jobs: int = 2,
) -> None:
    """Generate a sound set offline and write its clips and manifest.csv."""
    from difvar.audio import CORPORA, build_corpus
    from difvar.utils import read_json

    if name not in CORPORA:
        _fail(f"unknown sound set {name!r}; known: {', '.join(sorted(CORPORA))}")
    path = build_corpus(name, out, n_espeak=n_espeak, takes=takes, seed=seed, jobs=jobs)
    info = read_json(path / "corpus.json")
    console.print(
        f"[green]built[/] {name} in {path}: {info['clips']} clips, {info['build_seconds']} s"
    )
    for split in ("train", "unseen"):
        console.print(
            f"  {split}: {info[split]['clips']} clips, {info[split]['speakers']} speakers"
        )
