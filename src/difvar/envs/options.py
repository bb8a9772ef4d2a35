"""World options: ``--env-option KEY=VALUE`` as a world's constructor keywords, checked by
building the world once (``difvar collect``, ``train-rl``, ``render``)."""

from __future__ import annotations

from typing import Any

import typer

from difvar.options import fail

#: env arguments that are not world options: what a run sets itself (from its config and the
#: place it trains in), and the viewer's rendering
RUN_SET_ENV_ARGS = frozenset(
    {
        "sounds",
        "domain",
        "image_size",
        "voices",
        "goal_sounds",
        "camera",
        "render_mode",
        "render_size",
    }
)


def env_option_flag(examples: str) -> Any:
    """The repeatable ``--env-option KEY=VALUE`` option that :func:`world_options` reads;
    ``examples``: the options its help shows, e.g. ``"aligned_start=true (row-real)"``."""
    return typer.Option(
        None,
        help="a world option KEY=VALUE (the env's keyword; VALUE as JSON), repeatable, e.g. "
        + examples,
    )


def world_options(env: str, items: list[str]) -> dict[str, Any]:
    """``--env-option KEY=VALUE`` items as env kwargs (VALUE read as JSON, else kept as text);
    KEY must be a keyword of the world's constructor. Values are checked by :func:`check_world`."""
    import inspect
    import json

    from difvar.envs import env_class

    allowed = sorted(
        {
            name
            for klass in env_class(env).__mro__
            if "__init__" in vars(klass)
            for name, p in inspect.signature(klass.__init__).parameters.items()
            if p.kind is p.POSITIONAL_OR_KEYWORD and name != "self" and name not in RUN_SET_ENV_ARGS
        }
    )
    options: dict[str, Any] = {}
    for item in items:
        key, sep, text = item.partition("=")
        if not sep or not key:
            fail(f"--env-option {item!r}: write KEY=VALUE, e.g. --env-option {allowed[0]}=...")
        if key not in allowed:
            fail(f"--env-option {key}: {env} has no such option; choose from {', '.join(allowed)}")
        try:
            options[key] = json.loads(text)
        except json.JSONDecodeError:
            options[key] = text
    return options


def check_world(env: str, sounds: str, options: dict[str, Any]) -> None:
    """Build the world once with ``options`` (its sound set built): a bad value is a one-line
    refusal before any run folder is written."""
    if not options:
        return
    from difvar.envs import make_env

    try:
        make_env(env, sounds=sounds, **options).close()
    except (TypeError, ValueError) as exc:
        fail(f"--env-option: {exc}")
