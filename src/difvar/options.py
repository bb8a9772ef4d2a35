"""Command-line options made from the pydantic configs, and the one-line errors of every command.

:func:`config_option` turns a config field into a Typer option: its default, its help (the
field's description) and, where the command's parameter is typed with the field's ``Literal``
(:data:`difvar.config.EnvName`, :data:`~difvar.config.RewardKind`, ...), its choices, which
``--help`` lists and the parser enforces. So a name, a default or a help text is written once,
in :mod:`difvar.config`, and the configs validate the rest (ranges) when a command builds them.

Every ``difvar`` command group is a :class:`OneLineErrors` group: a parse error (an unknown
choice, a missing or unknown option) ends in one line ``error: ...`` and exit status 2, like the
user errors the commands find themselves (:func:`fail`, :func:`guarded`).
"""

from __future__ import annotations

import functools
import os
import sys
from collections.abc import Callable, Sequence
from typing import Any, TypeVar, get_args

import typer
from pydantic import BaseModel
from pydantic_core import PydanticUndefined
from rich.console import Console
from typer.core import TyperGroup

console = Console()

F = TypeVar("F", bound=Callable[..., Any])

# Config fields whose option has another name.
OPTION_OF_FIELD = {"rl_learning_rate": "--rl-lr", "rl_target_kl": "--rl-target-kl"}


def fail(msg: str) -> None:
    """Print ``error: msg`` as one line and exit with status 2."""
    console.print(f"[bold red]error:[/] {msg}", soft_wrap=True, markup=True, highlight=False)
    raise typer.Exit(2)


def field_default(model: type[BaseModel], name: str) -> Any:
    """The default of ``model``'s field ``name`` (calling its default factory)."""
    info = model.model_fields[name]
    if info.default_factory is not None:
        return info.default_factory()  # type: ignore[call-arg]
    return None if info.default is PydanticUndefined else info.default


def config_option(
    model: type[BaseModel],
    name: str,
    *param_decls: str,
    help: str | None = None,
    default: Any = PydanticUndefined,
    **kwargs: Any,
) -> Any:
    """A Typer option for field ``name`` of ``model``: its default and description.

    ``help`` replaces the description, ``default`` the field's default (e.g. ``None`` for "the
    env's own"); ``param_decls`` and ``kwargs`` go to ``typer.Option``. Type the command's
    parameter with the field's type (a ``Literal`` from :mod:`difvar.config`) for its choices.
    """
    value = field_default(model, name) if default is PydanticUndefined else default
    text = help if help is not None else model.model_fields[name].description
    return typer.Option(value, *param_decls, help=text, **kwargs)


def one_of(text: str, names: Any) -> str:
    """Help ``text`` with the choices spelled out (``names``: a ``Literal`` or a sequence), for
    options whose choices are too many to show as the metavar."""
    listed = get_args(names) or tuple(names)
    return f"{text}; one of {', '.join(map(str, listed))}"


def validation_line(exc: Any) -> str:
    """A pydantic ValidationError as one line: ``--steps: must be >= 1 (got -5)``."""
    parts = []
    for err in exc.errors():
        field = str(err["loc"][-1]) if err["loc"] else "?"
        option = OPTION_OF_FIELD.get(field, "--" + field.replace("_", "-"))
        msg = str(err["msg"]).replace("Input should be", "must be")
        parts.append(f"{option}: {msg} (got {err.get('input')!r})")
    return "; ".join(parts)


def guarded(fn: F) -> F:
    """Turn user errors raised by ``fn`` into one line and exit 2 (``DIFVAR_DEBUG=1``: raise)."""

    @functools.wraps(fn)
    def wrapper(*args: Any, **kwargs: Any) -> Any:
        from pydantic import ValidationError

        from difvar.utils import describe_os_error

        if os.environ.get("DIFVAR_DEBUG"):
            return fn(*args, **kwargs)
        try:
            return fn(*args, **kwargs)
        except (typer.Exit, typer.Abort, typer.TyperException):
            raise
        except ValidationError as exc:
            fail(validation_line(exc))
        except KeyError as exc:  # unknown names in the registries
            fail(str(exc.args[0]) if exc.args else str(exc))
        except OSError as exc:
            where = f"{exc.filename}: " if getattr(exc, "filename", None) else ""
            text = describe_os_error(exc) if exc.errno else str(exc)
            fail(f"{where}{text}")
        except (ValueError, RuntimeError) as exc:
            fail(" ".join(str(exc).split()) if "\n" not in str(exc).strip() else str(exc))

    return wrapper  # type: ignore[return-value]


def usage_line(exc: Any) -> str:
    """A parse error as one line, with where to read more: ``Invalid value for '--env': ...``."""
    msg = " ".join(exc.format_message().replace("Value error, ", "").split())
    ctx = getattr(exc, "ctx", None)
    return f"{msg} (see `{ctx.command_path} --help`)" if ctx is not None else msg


class OneLineErrors(TyperGroup):
    """A Typer command group whose parse errors are one line and exit status 2."""

    def main(
        self,
        args: Sequence[str] | None = None,
        prog_name: str | None = None,
        complete_var: str | None = None,
        standalone_mode: bool = True,
        **extra: Any,
    ) -> Any:
        if not standalone_mode:
            return super().main(args, prog_name, complete_var, standalone_mode, **extra)
        from typer import rich_utils
        from typer._click.exceptions import ClickException, UsageError

        try:
            rv = super().main(args, prog_name, complete_var, False, **extra)
        except ClickException as exc:
            if isinstance(exc, UsageError) and type(exc).__name__ != "NoArgsIsHelpError":
                console.print(
                    f"[bold red]error:[/] {usage_line(exc)}",
                    soft_wrap=True,
                    markup=True,
                    highlight=False,
                )
                sys.exit(2)
            if self.rich_markup_mode is not None:
                rich_utils.rich_format_error(exc)
            else:
                exc.show()
            sys.exit(exc.exit_code)
        except typer.Abort:
            print("Aborted!", file=sys.stderr)
            sys.exit(1)
        sys.exit(rv if isinstance(rv, int) else 0)


def guard_commands(app: typer.Typer) -> None:
    """Wrap every command of ``app`` in :func:`guarded` (once)."""
    for cmd in app.registered_commands:
        if cmd.callback is not None and not getattr(cmd.callback, "__wrapped__", None):
            cmd.callback = guarded(cmd.callback)
