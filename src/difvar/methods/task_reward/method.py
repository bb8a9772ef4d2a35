"""Task-reward baselines: PPO on the simulator's hand-tuned reward, with auxiliary losses.

Shared by the baselines that use the task reward instead of Dif-VAR's intrinsic one: E2E (raw
goal MFCC in the observation), ANR (the intent predicted by ASR + NLU, one-hot) and Oracle (the
ground-truth intent, one-hot). :class:`TaskRewardMethod` trains them through
:func:`difvar.rl.ppo.run_ppo`, on the observations of :mod:`.observations` with the networks of
:mod:`.policy`; fine-tuning continues PPO until the user's label budget is spent
(:func:`label_budget_steps`).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from stable_baselines3 import PPO
from stable_baselines3.common.vec_env import VecEnv

from difvar.audio.features import mfcc_stats
from difvar.config import EvalConfig, RLConfig, load_config, save_config
from difvar.config_methods import TaskRLConfig
from difvar.envs import make_env
from difvar.methods.base import FinetuneJob, Method, copy_run_files, run_config
from difvar.methods.labels import episodes_in, task_reward_labels
from difvar.methods.task_reward.observations import ClipIntents, IntentFn, TaskObsVecEnv
from difvar.methods.task_reward.policy import AuxPPO, make_aux_ppo
from difvar.rl.compat import load_ppo
from difvar.rl.evaluate import evaluate_per_intent, ppo_logits, summarize
from difvar.rl.ppo import POLICY_FILE, RUN_FILE, run_ppo
from difvar.rl.vec import goal_vec_env, make_vec_env, run_env_kwargs
from difvar.utils import read_json_if_present, resolve_device, write_json


@dataclass
class EnvFacts:
    """What the task-reward baselines need to know of an env before building its VecEnv."""

    n_intents: int
    episode_length: int
    labeler: ClipIntents
    mfcc_mean: list[float]
    mfcc_std: list[float]


def probe_env(env_name: str, env_kwargs: dict[str, Any]) -> EnvFacts:
    """Build one env to read M, T, its goal bank (labeler) and the goal sounds' MFCC statistics."""
    env = make_env(env_name, **env_kwargs)
    try:
        f = env.goal_bank.features
        mean, std = mfcc_stats(f)
        return EnvFacts(
            n_intents=int(env.n_intents),
            episode_length=int(env.episode_length),
            labeler=ClipIntents(f, env.goal_bank.labels),
            mfcc_mean=mean.tolist(),
            mfcc_std=std.tolist(),
        )
    finally:
        env.close()


def label_budget_steps(
    budget: int, n_envs: int, labels_of: Callable[[int, int], int]
) -> tuple[int, int]:
    """The most env steps (a multiple of the env count) whose labels fit in ``budget``.

    ``labels_of(steps, n_envs)`` is the label usage of ``steps`` total env steps on ``n_envs``
    envs. Returns ``(steps, n_envs)``; fewer envs are used when the budget is below one step of all
    envs. Raises ``ValueError`` when not even one env step fits.
    """
    envs = int(n_envs)
    while envs > 1 and labels_of(envs, envs) > budget:
        envs -= 1
    if labels_of(envs, envs) > budget:
        raise ValueError(
            f"a label budget of {budget} does not pay for one env step "
            f"({labels_of(1, 1)} labels for one step): give more pairs"
        )
    lo, hi = 1, max(1, budget)  # rounds of `envs` steps; labels_of is non-decreasing
    while lo < hi:
        mid = (lo + hi + 1) // 2
        if labels_of(mid * envs, envs) <= budget:
            lo = mid
        else:
            hi = mid - 1
    return lo * envs, envs


def _no_fresh_policy(env: VecEnv) -> PPO:
    raise RuntimeError("fine-tuning continues a trained policy; none was given")


TASK_CONFIG_FILE = "task-rl.yaml"


class TaskRewardMethod(Method):
    """A baseline trained by PPO on the simulator's reward (see the module docstring).

    Subclasses set ``sound_input`` (the goal MFCC is an input), ``aux_goal`` (the goal-intent
    auxiliary loss) and override :meth:`intent_fn` (what intent, if any, the policy is told)
    and :meth:`prepare` (work before RL, e.g. ANR's ASR and NLU).
    """

    sound_input: bool = False
    aux_goal: bool = False
    keeps_memory = False  # its policy reads the simulator's observation, not Dif-VAR's wrapper
    self_imitates = False  # AuxPPO: the view-intent losses, not the self-imitation update
    artifacts: tuple[str, ...] = ()  # files of a run that a fine-tuned run needs too

    def __init__(self, task: TaskRLConfig | None = None) -> None:
        self.task = task or TaskRLConfig()

    # ----------------------------------------------------------------- hooks
    def prepare(self, cfg: RLConfig, run: Path, progress: bool) -> dict[str, Any]:
        """Work before RL; returns entries for ``run.json``."""
        return {}

    def intent_fn(
        self, run: Path, rl: RLConfig, env_kwargs: dict[str, Any], facts: EnvFacts, mode: str
    ) -> IntentFn | None:
        """The intent shown to the policy (``mode``: ``train``, ``finetune`` or ``test``)."""
        return None

    def intent_is_label(self, mode: str) -> bool:
        """Whether the intent the policy is told in ``mode`` is a ground-truth label."""
        return False

    # ----------------------------------------------------------------- helpers
    def task_config(self, run: Path) -> TaskRLConfig:
        f = run / TASK_CONFIG_FILE
        return load_config(TaskRLConfig, f) if f.is_file() else self.task

    def labels(
        self, steps: int, n_envs: int, facts: EnvFacts, mode: str, extra: int = 0
    ) -> dict[str, Any]:
        """Label usage of ``steps`` env steps (see :func:`.labels.task_reward_labels`)."""
        task = self.task
        one_hot = (
            1 if (task.aux_image_coef > 0 or (self.aux_goal and task.aux_sound_coef > 0)) else 0
        )
        intents = (
            episodes_in(steps, n_envs, facts.episode_length)
            if self.intent_is_label(mode) or (self.aux_goal and task.aux_sound_coef > 0)
            else 0
        )
        return task_reward_labels(
            steps, one_hot_per_step=one_hot, intent_labels=intents, nlu_labels=extra
        )

    def _venv(
        self,
        run: Path,
        rl: RLConfig,
        domain: str,
        mode: str,
        *,
        overrides: dict[str, Any] | None = None,
        per_intent: bool = False,
        seed: int | None = None,
    ) -> tuple[TaskObsVecEnv, EnvFacts]:
        """The policy's VecEnv in ``domain``: ``rl.n_envs`` envs, or with ``per_intent`` one env
        per goal intent (evaluation), seeded ``seed`` (default ``rl.seed``)."""
        kwargs = run_env_kwargs(rl, domain, overrides)
        facts = probe_env(rl.env, kwargs)
        seed = rl.seed if seed is None else seed
        if per_intent:
            venv = goal_vec_env(rl.env, list(range(facts.n_intents)), seed, kwargs)
        else:
            venv = make_vec_env(rl.env, rl.n_envs, seed, rl.vec_env, kwargs)
        wrapped = TaskObsVecEnv(
            venv,
            facts.n_intents,
            facts.labeler,
            sound=self.sound_input,
            intent_fn=self.intent_fn(run, rl, kwargs, facts, mode),
            with_labels=mode != "test",
        )
        return wrapped, facts

    # ----------------------------------------------------------------- Method API
    def train_run(
        self, cfg: RLConfig, run: Path, rep: Path | None, progress: bool
    ) -> dict[str, Any]:
        """PPO on the task reward in the original domain (``rep`` is not used)."""
        run.mkdir(parents=True, exist_ok=True)
        cfg = cfg.model_copy(update={"method": self.name})
        save_config(self.task, run / TASK_CONFIG_FILE)
        prep = self.prepare(cfg, run, progress)
        venv, facts = self._venv(run, cfg, "original", "train")
        device = resolve_device(cfg.device)
        mfcc = (facts.mfcc_mean, facts.mfcc_std) if self.sound_input else None
        info = run_ppo(
            cfg,
            run,
            venv,
            lambda env: make_aux_ppo(
                cfg, self.task, env, run, device, facts.n_intents, aux_goal=self.aux_goal, mfcc=mfcc
            ),
            AuxPPO,
            progress=progress,
            extra_run_info=prep,
        )
        info["label_usage"] = self.labels(
            info["steps"], cfg.n_envs, facts, "train", int(prep.get("nlu_labels", 0))
        )
        write_json(run / "run.json", info)
        return info

    def finetune_job(self, job: FinetuneJob) -> dict[str, Any]:
        """App. F: continue PPO in ``cfg.domain`` with the simulator's reward and labels.

        The user's pairs are not used as data (this method cannot learn from (I, S) pairs);
        they set the label budget: training stops when the rewards, one-hot labels and
        ground-truth intents it consumed would exceed ``len(pairs)`` labels.
        """
        run, out, cfg = job.run, job.out, job.cfg
        out.mkdir(parents=True, exist_ok=True)
        rl = run_config(run)
        self.task = self.task_config(run)
        overrides = {"goal_sounds": job.goal_sounds} if job.goal_sounds is not None else None
        facts = probe_env(rl.env, run_env_kwargs(rl, cfg.domain, overrides))
        budget = len(job.pairs)
        steps, envs = label_budget_steps(
            budget,
            cfg.n_envs,
            lambda s, n: self.labels(s, n, facts, "finetune")["total"],
        )
        saved = load_ppo(PPO, run / POLICY_FILE, device="cpu")
        n_steps = steps // envs
        custom = {"n_steps": n_steps, "batch_size": max(1, min(int(saved.batch_size), steps))}
        del saved
        rl_ft = rl.model_copy(
            update={
                "steps": steps,
                "n_envs": envs,
                "seed": cfg.seed,
                "device": cfg.device,
                "method": self.name,
                "checkpoint_every": max(steps, 1),
            }
        )
        copy_run_files(run, out, (TASK_CONFIG_FILE, *self.artifacts))
        venv, _ = self._venv(out, rl_ft, cfg.domain, "finetune", overrides=overrides)
        write_json(
            out / "finetune.json",
            {"config": cfg.model_dump(), "label_budget": budget, "rl_steps": steps, "n_envs": envs},
        )
        info = run_ppo(
            rl_ft,
            out,
            venv,
            _no_fresh_policy,
            AuxPPO,
            init_policy=run / POLICY_FILE,
            custom_objects=custom,
            domain=cfg.domain,
            progress=job.progress,
            extra_run_info={"finetuned_from": str(run)},
        )
        info["label_usage"] = self.labels(info["steps"], envs, facts, "finetune")
        write_json(out / "run.json", info)
        return info

    def evaluate_run(self, run_dir: Path, cfg: EvalConfig, progress: bool = True) -> dict[str, Any]:
        rl = run_config(run_dir)
        self.task = self.task_config(run_dir)
        model = load_ppo(AuxPPO, run_dir / POLICY_FILE, device=resolve_device("auto"))

        def venv(seed: int) -> VecEnv:
            overrides = {"voices": cfg.voices}
            return self._venv(
                run_dir, rl, cfg.domain, "test", overrides=overrides, per_intent=True, seed=seed
            )[0]

        per_intent = evaluate_per_intent(
            cfg,
            venv,
            lambda o: model.predict(o, deterministic=cfg.deterministic)[0],
            progress=progress,
            what=f"evaluating {self.name} ({cfg.domain})",
            scores=lambda o: ppo_logits(model, o),
        )
        info = read_json_if_present(run_dir / RUN_FILE)
        extra = {"sounds": rl.sounds, "steps": int(info.get("steps", 0))}
        extra.update({k: v for k, v in info.items() if k.startswith("asr_nlu")})
        return summarize(per_intent, cfg, rl.env, self.name, extra)
