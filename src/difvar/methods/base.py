"""The method interface: every method trains, evaluates (and later fine-tunes) the same way."""

from __future__ import annotations

import abc
from pathlib import Path
from typing import Any

import numpy as np

from difvar.config import EvalConfig, FinetuneConfig, RLConfig, load_config
from difvar.representation.user_pairs import UserPairs
from difvar.utils import PathLike, read_json, write_json


class MethodNotApplicable(ValueError):
    """A method that does not apply to a setting (ANR on a non-speech set): the paper's "-"."""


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
    def finetune(
        self,
        run_dir: PathLike,
        pairs: UserPairs,
        out_dir: PathLike,
        cfg: FinetuneConfig,
        *,
        goal_sounds: tuple[np.ndarray, np.ndarray] | None = None,
        progress: bool = True,
    ) -> dict[str, Any]:
        """Adapt a trained run to ``cfg.domain`` with a user's pairs; write a new run to ``out_dir``.

        Args:
            run_dir: the trained run.
            pairs: the user's (I, S) pairs (no intent labels; the label budget is ``len(pairs)``).
            goal_sounds: ``(mfcc (K, l, m), intent ids (K,))`` — the simulator's knowledge of what
                the simulated user said, used only to pose RL goals from the user's own sounds
                (Alg. 1 line 12); never shown to the learner. ``None``: goals from the domain's
                speakers.

        Returns the new run's info; ``label_usage`` counts the labels this fine-tuning used.
        """

    @abc.abstractmethod
    def evaluate_run(self, run_dir: Path, cfg: EvalConfig, progress: bool = True) -> dict[str, Any]:
        """Success rates of a trained run in ``cfg.domain`` (the eval JSON's content)."""

    def evaluate(self, run_dir: PathLike, cfg: EvalConfig, progress: bool = True) -> dict[str, Any]:
        """Evaluate and write ``run_dir/eval-<domain>.json``."""
        run = Path(run_dir)
        result = self.evaluate_run(run, cfg, progress)
        result.setdefault("label_usage", label_usage_of(run))
        write_json(run / eval_file_name(cfg.domain, cfg.deterministic, cfg.voices), result)
        return result


def eval_file_name(domain: str, deterministic: bool = True, voices: str = "unseen") -> str:
    """``eval-<domain>.json``: the place ``domain`` with unseen voices (the paper's test).

    ``-train-voices`` is added for training speakers, ``-stochastic`` for sampled actions.
    """
    voice_part = "" if voices == "unseen" else f"-{voices}-voices"
    return f"eval-{domain}{voice_part}{'' if deterministic else '-stochastic'}.json"


def run_config(run_dir: Path) -> RLConfig:
    """The resolved RL config saved in a run directory."""
    return load_config(RLConfig, run_dir / "config.yaml")


def label_usage_of(run_dir: Path) -> dict[str, Any]:
    """The label usage recorded in ``run.json`` (see :mod:`difvar.methods.labels`)."""
    info = read_json(run_dir / "run.json") if (run_dir / "run.json").is_file() else {}
    return info.get("label_usage", {"total": None, "note": "not recorded"})
