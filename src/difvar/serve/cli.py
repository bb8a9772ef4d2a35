"""``difvar serve``: the web app and the robot's HTTP API, as a command (mounted by
:mod:`difvar.cli`)."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from difvar.options import config_option, fail
from difvar.serve.settings import ServeConfig


def serve(
    run: Annotated[Path, typer.Option(help="trained run folder (e.g. checkpoints/row-wordset)")],
    host: Annotated[
        str, typer.Option(help="address to listen on (0.0.0.0: the whole network)")
    ] = "127.0.0.1",
    port: int = 8000,
    pairs: Annotated[
        Path | None, typer.Option(help="pairs folder (default: data/pairs/<run name>)")
    ] = None,
    state: Annotated[
        Path | None, typer.Option(help="jobs and fine-tuned runs (default: data/serve/<run name>)")
    ] = None,
    mask_failed_actions: bool | None = config_option(
        ServeConfig, "mask_failed_actions", "--mask-failed-actions/--no-mask-failed-actions"
    ),
    mask_tried_actions: bool = config_option(ServeConfig, "mask_tried_actions"),
    revisit_tolerance: float = config_option(ServeConfig, "revisit_tolerance"),
) -> None:
    """Web app to teach, fine-tune and try the robot in a browser, and the robot's HTTP API."""
    from difvar.serve.app import ServeSetupError
    from difvar.serve.app import serve as run_server
    from difvar.utils import data_dir

    name = run.resolve().name
    try:
        run_server(
            run,
            host,
            port,
            pairs or data_dir() / "pairs" / name,
            state or data_dir() / "serve" / name,
            ServeConfig(
                mask_failed_actions=mask_failed_actions,
                mask_tried_actions=mask_tried_actions,
                revisit_tolerance=revisit_tolerance,
            ),
        )
    except ServeSetupError as exc:
        fail(str(exc))
