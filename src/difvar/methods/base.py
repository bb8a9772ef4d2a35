"""The method interface: every method trains, evaluates (and later fine-tunes) the same way."""

from __future__ import annotations

import abc
from pathlib import Path
from typing import Any

from difvar.config import EvalConfig, RLConfig, load_config
from difvar.utils import PathLike, read_json, write_json


class Method(abc.ABC):
    """A command-following method, registered by name (``--method NAME``)."""

    name: str = ""

    @abc.abstractmethod
    def train(
        self,
        cfg: RLConfig,
        run_dir: PathLike,
        *,
        rep: PathLike | None = None,
        progress: bool = True,
    ) -> dict[str, Any]:
        """Train the policy into ``run_dir``; returns the run info (also in ``run.json``)."""

    @abc.abstractmethod
    def evaluate_run(self, run_dir: Path, cfg: EvalConfig, progress: bool = True) -> dict[str, Any]:
        """Success rates of a trained run in ``cfg.domain`` (the eval JSON's content)."""

    def evaluate(self, run_dir: PathLike, cfg: EvalConfig, progress: bool = True) -> dict[str, Any]:
        """Evaluate and write ``run_dir/eval-<domain>.json``."""
        run = Path(run_dir)
        result = self.evaluate_run(run, cfg, progress)
        result.setdefault("label_usage", label_usage_of(run))
        write_json(run / f"eval-{cfg.domain}.json", result)
        return result


def run_config(run_dir: Path) -> RLConfig:
    """The resolved RL config saved in a run directory."""
    return load_config(RLConfig, run_dir / "config.yaml")


def label_usage_of(run_dir: Path) -> dict[str, Any]:
    """The label usage recorded in ``run.json`` (see :mod:`difvar.methods.labels`)."""
    info = read_json(run_dir / "run.json") if (run_dir / "run.json").is_file() else {}
    return info.get("label_usage", {"total": None, "note": "not recorded"})
