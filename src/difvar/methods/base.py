"""The method interface: every method trains, fine-tunes and evaluates the same way.

Also the run-folder helpers the methods share: the run's config (:func:`run_config`), its
recorded label usage (:func:`label_usage_of`), the eval file's name and the files a fine-tuned
run takes over from the trained one (:func:`copy_run_files`).
"""

from __future__ import annotations

import abc
import shutil
from collections.abc import Iterable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from difvar.config import EvalConfig, FinetuneConfig, RLConfig, load_config
from difvar.representation.user_pairs import UserPairs
from difvar.utils import PathLike, read_json_if_present, write_json


class MethodNotApplicable(ValueError):
    """A method that does not apply to a setting (ANR on a non-speech set): the paper's "-"."""


@dataclass(frozen=True)
class FinetuneJob:
    """One fine-tuning by a user (Alg. 1) of a trained run into a new run folder.

    Attributes:
        run: the trained run.
        pairs: the user's (I, S) pairs (no intent labels; the label budget is ``len(pairs)``).
        out: the new run folder.
        cfg: the fine-tuning settings (``cfg.domain``: where the robot practises).
        goal_sounds: ``(mfcc (K, l, m), intent ids (K,))`` — the simulator's knowledge of what
            the simulated user said, used only to pose RL goals from the user's own sounds
            (Alg. 1 line 12); never shown to the learner. ``None``: goals from the domain's
            speakers.
        progress: show progress bars.
    """

    run: Path
    pairs: UserPairs
    out: Path
    cfg: FinetuneConfig
    goal_sounds: tuple[np.ndarray, np.ndarray] | None = None
    progress: bool = True


class Method(abc.ABC):
    """A command-following method, registered by name (``--method NAME``).

    A method implements :meth:`train_run`, :meth:`finetune_job` and :meth:`evaluate_run`;
    callers use :meth:`train`, :meth:`finetune` and :meth:`evaluate`.
    """

    name: str = ""
    #: whether training draws each episode's goal (so ``RLConfig.goal_sampling="by_failure"``
    #: can weight it); False for a method whose envs each pose one fixed goal.
    draws_goals: bool = True
    #: whether a fine-tuning called again into the same folder with a larger
    #: ``FinetuneConfig.rl_steps`` continues its RL from there (its representation step is kept);
    #: then one fine-tuning gives success at several RL budgets (``experiment labels``).
    finetune_continues: bool = False
    #: whether the policy reads Dif-VAR's reward wrapper, which keeps the episode's views
    #: (``PPOConfig.frame_stack``) and actions (``PPOConfig.action_memory``).
    keeps_memory: bool = True
    #: whether the method's PPO can add the self-imitation update (``PPOConfig.self_imitation``).
    self_imitates: bool = True
    #: whether its training can give the policy augmented views of the commands
    #: (``RLConfig.goal_augment``: Dif-VAR's sound encoder and a policy that draws goals).
    augments_goals: bool = False
    #: whether its fine-tuning can train Dif-VAR's sound branch alone
    #: (``FinetuneConfig.train_branches="sound"``: a person's new voice or words).
    finetunes_sound_branch: bool = False
    #: whether its fine-tuning can keep the trained policy as it is (``FinetuneConfig.rl_steps``
    #: 0, after a sound-branch-only step).
    keeps_policy_without_rl: bool = False

    def check_config(self, cfg: RLConfig) -> None:
        """Raise ``ValueError`` (one line) for settings this method cannot honour."""
        memory = cfg.ppo.frame_stack > 1 or cfg.ppo.action_memory > 0
        if memory and not self.keeps_memory:
            raise ValueError(
                f"--frame-stack / --action-memory: {self.name}'s policy keeps no memory of "
                "its episode; use them with difvar-flat or difvar-hier"
            )
        if cfg.ppo.self_imitation > 0 and not self.self_imitates:
            raise ValueError(
                f"--self-imitation: {self.name} trains its own PPO variant; use it with "
                "difvar-flat or difvar-hier"
            )
        if cfg.goal_augment > 0 and not self.augments_goals:
            raise ValueError(
                f"--goal-augment: {self.name}'s training hears no augmented commands; use it "
                "with difvar-flat"
            )
        if cfg.goal_sampling == "by_failure" and not self.draws_goals:
            raise ValueError(
                f"--goal-sampling by_failure: {self.name} gives each env one fixed goal, so "
                "there is no draw to weight; use --goal-sampling uniform with this method"
            )

    def check_finetune(self, cfg: FinetuneConfig) -> None:
        """Raise ``ValueError`` (one line) for fine-tuning settings this method cannot honour."""
        if cfg.train_branches == "sound" and not self.finetunes_sound_branch:
            raise ValueError(
                f"--train-branches sound: {self.name}'s fine-tuning does not train Dif-VAR's "
                "sound branch alone; use it with difvar-flat or difvar-hier"
            )
        if cfg.rl_steps == 0 and not self.keeps_policy_without_rl:
            raise ValueError(
                f"--rl-steps 0: {self.name}'s fine-tuning cannot keep its trained policy without "
                "RL; give RL steps, or use difvar-flat"
            )

    def train(
        self,
        cfg: RLConfig,
        run_dir: PathLike,
        *,
        rep: PathLike | None = None,
        progress: bool = True,
    ) -> dict[str, Any]:
        """Train the policy into ``run_dir`` (``rep``: the representation or pairs a method
        learns from, if any); returns the run info (also in ``run.json``)."""
        self.check_config(cfg)
        return self.train_run(cfg, Path(run_dir), None if rep is None else Path(rep), progress)

    @abc.abstractmethod
    def train_run(
        self, cfg: RLConfig, run: Path, rep: Path | None, progress: bool
    ) -> dict[str, Any]:
        """:meth:`train` with paths."""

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
        """Adapt a trained run to ``cfg.domain`` with a user's pairs into a new run folder (see
        :class:`FinetuneJob`). Returns the new run's info; ``label_usage`` counts the labels
        this fine-tuning used."""
        self.check_finetune(cfg)
        job = FinetuneJob(Path(run_dir), pairs, Path(out_dir), cfg, goal_sounds, progress)
        return self.finetune_job(job)

    @abc.abstractmethod
    def finetune_job(self, job: FinetuneJob) -> dict[str, Any]:
        """:meth:`finetune` of one :class:`FinetuneJob`."""

    @abc.abstractmethod
    def evaluate_run(self, run_dir: Path, cfg: EvalConfig, progress: bool = True) -> dict[str, Any]:
        """Success rates of a trained run in ``cfg.domain`` (the eval JSON's content)."""

    def evaluate(self, run_dir: PathLike, cfg: EvalConfig, progress: bool = True) -> dict[str, Any]:
        """Evaluate and write ``run_dir/eval-<domain>.json``."""
        run = Path(run_dir)
        result = self.evaluate_run(run, cfg, progress)
        result.setdefault("label_usage", label_usage_of(run))
        write_json(run / eval_cfg_file_name(cfg), result)
        return result


def eval_file_name(
    domain: str,
    deterministic: bool = True,
    voices: str = "unseen",
    masked: bool = False,
    tried: bool = False,
) -> str:
    """``eval-<domain>.json``: the place ``domain`` with unseen voices (the paper's test).

    ``-train-voices`` is added for training speakers, ``-stochastic`` for sampled actions,
    ``-masked`` for greedy actions with failed actions masked (``mask_failed_actions``),
    ``-tried`` for greedy actions that avoid the actions already tried from a view
    (``mask_tried_actions``).
    """
    voice_part = "" if voices == "unseen" else f"-{voices}-voices"
    greedy = ("-masked" if masked else "") + ("-tried" if tried else "")
    mode = greedy if deterministic else "-stochastic"
    return f"eval-{domain}{voice_part}{mode}.json"


def eval_cfg_file_name(cfg: EvalConfig) -> str:
    """:func:`eval_file_name` of an evaluation config."""
    return eval_file_name(
        cfg.domain, cfg.deterministic, cfg.voices, cfg.mask_failed_actions, cfg.mask_tried_actions
    )


def run_config(run_dir: Path) -> RLConfig:
    """The resolved RL config saved in a run directory."""
    return load_config(RLConfig, run_dir / "config.yaml")


def label_usage_of(run_dir: Path) -> dict[str, Any]:
    """The label usage recorded in ``run.json`` (see :mod:`difvar.methods.labels`)."""
    info = read_json_if_present(run_dir / "run.json")
    return info.get("label_usage", {"total": None, "note": "not recorded"})


def copy_run_files(run: Path, out: Path, names: Iterable[str]) -> None:
    """Copy the files ``names`` that ``run`` has into ``out`` (a fine-tuned run's settings)."""
    for name in names:
        if (run / name).is_file():
            shutil.copyfile(run / name, out / name)
