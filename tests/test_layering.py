"""The package's layers: config -> audio -> envs -> representation -> rl -> methods ->
experiments -> cli, no import running back up (also none inside a function)."""

from __future__ import annotations

import ast
from pathlib import Path

import difvar

PACKAGE = Path(difvar.__file__).parent

# Each top-level module or package of difvar and its layer: a module may import only its own
# package and lower layers; utils, then options (the one-line error helpers), sit below config,
# and config_names (the names, limits and YAML functions config re-exports) just below it,
# then config_eval (evaluation's and the demo's configs, re-exported by config too).
LAYERS: dict[str, int] = {
    "utils": 0,
    "options": 1,
    "config_names": 2,
    "config_eval": 3,
    "config": 4,
    "config_methods": 5,
    "audio": 6,
    "envs": 7,
    "representation": 8,
    "rl": 9,
    "methods": 10,
    "pipeline": 11,
    "experiments": 12,
    "serve": 12,
    "cli_checks": 13,
    "cli": 14,
    "__init__": 15,
}


def _top(path: Path) -> str:
    return path.relative_to(PACKAGE).parts[0].removesuffix(".py")


def _imported_tops(tree: ast.AST) -> list[tuple[int, str]]:
    out = []
    for node in ast.walk(tree):
        names = []
        if isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            names = [node.module]
        elif isinstance(node, ast.Import):
            names = [a.name for a in node.names]
        for name in names:
            parts = name.split(".")
            if parts[0] == "difvar" and len(parts) > 1:
                out.append((node.lineno, parts[1]))
    return out


def test_every_module_has_a_layer() -> None:
    tops = {_top(p) for p in PACKAGE.rglob("*.py")}
    assert tops <= set(LAYERS), f"give these a layer in LAYERS: {sorted(tops - set(LAYERS))}"


def test_no_import_runs_back_up() -> None:
    upward = []
    for path in sorted(PACKAGE.rglob("*.py")):
        mine = _top(path)
        for line, other in _imported_tops(ast.parse(path.read_text(encoding="utf-8"))):
            if other != mine and LAYERS.get(other, 99) >= LAYERS[mine]:
                upward.append(f"{path.relative_to(PACKAGE)}:{line} imports difvar.{other}")
    assert not upward, "imports against the layering:\n" + "\n".join(upward)
