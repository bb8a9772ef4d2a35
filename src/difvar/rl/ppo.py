"""PPO for every method: construction from a :class:`PPOConfig`, checkpoints, resume, the
training loop and the run's ``run.json``.

:func:`new_ppo` builds an SB3 PPO (or a subclass) with the configured hyper-parameters;
:func:`run_ppo` trains it on a VecEnv into a run folder: ``config.yaml``, periodic
``checkpoints/ppo_<steps>_steps.zip`` (written atomically every :func:`checkpoint_interval`
env steps, with ``checkpoints/progress.json``: the wall time and training curve that led to
the newest one), ``policy.zip`` and ``run.json`` (steps, wall time, the training success curve).
A second call resumes from the newest complete checkpoint (an incomplete one is named and
skipped), and its wall time and curve carry on from that checkpoint's, also after a kill;
``init_policy`` continues a trained policy instead (fine-tuning). Dif-VAR's flat policy
(:func:`difvar.rl.train.train_rl`), its hierarchy and the task-reward baselines all train
through here.
"""

from __future__ import annotations

import sys
import time
import zipfile
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import torch
from stable_baselines3 import PPO
from stable_baselines3.common.callbacks import BaseCallback, CallbackList
from stable_baselines3.common.vec_env import VecEnv, VecMonitor
from torch import nn

from difvar.config import (
    CHECKPOINTS_PER_RUN,
    MAX_CHECKPOINT_EVERY,
    PPOConfig,
    RLConfig,
    save_config,
)
from difvar.rl.compat import load_ppo
from difvar.rl.curriculum import StartCurriculum
from difvar.rl.goals import GoalSampling
from difvar.utils import (
    atomic_path,
    read_json_if_present,
    resolve_device,
    seed_everything,
    write_json,
)

POLICY_FILE = "policy.zip"
RUN_FILE = "run.json"


def ppo_kwargs(ppo: PPOConfig) -> dict[str, Any]:
    """SB3 ``PPO`` keyword arguments of the configured hyper-parameters."""
    return {
        "learning_rate": ppo.learning_rate,
        "n_steps": ppo.n_steps,
        "batch_size": ppo.batch_size,
        "n_epochs": ppo.n_epochs,
        "gamma": ppo.gamma,
        "gae_lambda": ppo.gae_lambda,
        "clip_range": ppo.clip_range,
        "ent_coef": ppo.ent_coef,
        "vf_coef": ppo.vf_coef,
        "max_grad_norm": ppo.max_grad_norm,
        "target_kl": ppo.target_kl,
    }


def head_arch(width: int) -> dict[str, list[int]]:
    """SB3 ``net_arch`` of the pi and vf heads: one hidden layer of ``width`` each."""
    return {"pi": [int(width)], "vf": [int(width)]}


def new_ppo(
    cfg: RLConfig,
    venv: VecEnv,
    run_dir: Path,
    device: str,
    policy_kwargs: dict[str, Any],
    *,
    cls: type[PPO] = PPO,
    policy: str | type = "MultiInputPolicy",
    **extra: Any,
) -> PPO:
    """A fresh ``cls`` (SB3 PPO or a subclass) with ``cfg.ppo``'s hyper-parameters.

    ``extra`` are the subclass's own arguments; TensorBoard logs go to ``run_dir/tb``.
    """
    return cls(
        policy,
        venv,
        **extra,
        **ppo_kwargs(cfg.ppo),
        policy_kwargs=policy_kwargs,
        tensorboard_log=str(Path(run_dir) / "tb"),
        seed=cfg.seed,
        device=device,
        verbose=0,
    )


def continued_ppo_settings(ppo: PPOConfig) -> dict[str, Any]:
    """Settings that replace a loaded policy's own when training continues from it.

    SB3 restores a saved PPO with the hyper-parameters it was trained with; fine-tuning
    (Alg. 1) continues it with ``ppo.learning_rate`` and ``ppo.target_kl`` instead (pass the
    result as ``custom_objects`` to ``PPO.load``).
    """
    return {"learning_rate": ppo.learning_rate, "target_kl": ppo.target_kl}


def count_parameters(module: nn.Module) -> int:
    """Number of trainable parameters."""
    return int(sum(p.numel() for p in module.parameters() if p.requires_grad))


class CurveCallback(BaseCallback):
    """Keeps (timesteps, rollout success rate, mean episode return) after every rollout."""

    def __init__(self) -> None:
        super().__init__()
        self.points: list[dict[str, float]] = []

    def _on_step(self) -> bool:
        return True

    def _on_rollout_end(self) -> None:
        succ = self.model.ep_success_buffer
        rew = [e["r"] for e in self.model.ep_info_buffer]
        if succ:
            self.points.append(
                {
                    "steps": int(self.num_timesteps),
                    "success_rate": float(np.mean(succ)),
                    "ep_return": float(np.mean(rew)) if rew else float("nan"),
                }
            )


class EntropyAnneal(BaseCallback):
    """Sets the PPO's entropy coefficient before each update from the config's schedule
    (:meth:`difvar.config.PPOConfig.ent_coef_at` of the env steps so far); logs it as
    ``train/ent_coef``. A resumed run continues the schedule where its steps are."""

    def __init__(self, ppo: PPOConfig) -> None:
        super().__init__()
        self.ppo = ppo

    def _set(self) -> None:
        self.model.ent_coef = self.ppo.ent_coef_at(int(self.num_timesteps))
        self.logger.record("train/ent_coef", float(self.model.ent_coef))

    def _on_training_start(self) -> None:
        self._set()

    def _on_step(self) -> bool:
        return True

    def _on_rollout_end(self) -> None:  # SB3 updates the policy right after this
        self._set()


def _say(msg: str) -> None:
    """A line for the user on stderr (what training does: resume, skipped checkpoints)."""
    print(msg, file=sys.stderr, flush=True)


def checkpoint_interval(cfg: RLConfig) -> int:
    """Env steps between checkpoints: ``cfg.checkpoint_every``, or about
    ``CHECKPOINTS_PER_RUN`` per budget, at least one rollout (``n_steps * n_envs``) and at most
    ``MAX_CHECKPOINT_EVERY``."""
    if cfg.checkpoint_every is not None:
        return int(cfg.checkpoint_every)
    rollout = cfg.ppo.n_steps * cfg.n_envs
    return int(min(MAX_CHECKPOINT_EVERY, max(rollout, cfg.steps // CHECKPOINTS_PER_RUN)))


def readable_zip(path: Path) -> bool:
    """Whether ``path`` is a complete zip file (every member's CRC checks)."""
    try:
        with zipfile.ZipFile(path) as z:
            return z.testzip() is None
    except (zipfile.BadZipFile, OSError, EOFError):
        return False


def latest_checkpoint(run_dir: Path) -> Path | None:
    """The newest readable ``checkpoints/ppo_<steps>_steps.zip`` of a run, if any.

    A truncated or corrupt checkpoint (a kill during a write by an older version) is named on
    stderr and skipped for the previous good one.
    """
    ck = sorted(
        (run_dir / "checkpoints").glob("ppo_*_steps.zip"), key=lambda p: int(p.stem.split("_")[1])
    )
    for path in reversed(ck):
        if readable_zip(path):
            return path
        _say(f"warning: {path} is not a complete zip file (killed write?); skipping it")
    return None


PROGRESS_FILE = "progress.json"  # in checkpoints/: what led to the newest checkpoint


def checkpoint_progress(run: Path, steps: int) -> tuple[float, list[dict[str, float]], bool]:
    """The wall time (s) and training curve that led to ``run``'s checkpoint at ``steps``, and
    whether that time is complete.

    From ``checkpoints/progress.json`` when it belongs to that checkpoint, else from
    ``run.json`` (a run saved before the progress file existed, or whose newest checkpoint was
    unreadable: the time of segments killed before it is then unknown, not counted, and the
    time is marked incomplete unless ``run.json`` was written at that very checkpoint).
    """
    saved = read_json_if_present(run / "checkpoints" / PROGRESS_FILE)
    if saved.get("steps") == steps:
        complete = bool(saved.get("wall_complete", False))
        return float(saved["wall_seconds"]), list(saved["curve"]), complete
    prev = read_json_if_present(run / RUN_FILE)
    complete = prev.get("steps") == steps and bool(prev.get("wall_complete", False))
    return float(prev.get("wall_seconds", 0.0)), list(prev.get("curve", [])), complete


class AtomicCheckpoint(BaseCallback):
    """Saves ``checkpoints/ppo_<steps>_steps.zip`` every ``every`` env steps, atomically, then
    ``progress()`` (wall time and curve so far) as ``checkpoints/progress.json``.

    SB3's ``CheckpointCallback`` writes in place, so a kill mid-write leaves a truncated zip.
    """

    def __init__(
        self, every: int, folder: Path, progress: Callable[[], dict[str, Any]] | None = None
    ) -> None:
        super().__init__()
        self.every, self.folder, self.progress = int(every), folder, progress
        self.next_at = 0

    def _on_training_start(self) -> None:
        self.next_at = (self.num_timesteps // self.every + 1) * self.every

    def _on_step(self) -> bool:
        if self.num_timesteps >= self.next_at:
            save_checkpoint(self.model, self.folder, self.progress)
            self.next_at = (self.num_timesteps // self.every + 1) * self.every
        return True


def save_checkpoint(
    model: PPO, folder: Path, progress: Callable[[], dict[str, Any]] | None = None
) -> Path:
    """Write ``folder/ppo_<num_timesteps>_steps.zip`` atomically, then ``progress()`` as
    ``folder/progress.json`` (its ``steps`` name the checkpoint); returns the zip's path."""
    path = folder / f"ppo_{model.num_timesteps}_steps.zip"
    with atomic_path(path, suffix=".zip") as tmp:
        model.save(tmp)
    if progress is not None:
        write_json(folder / PROGRESS_FILE, {**progress(), "steps": int(model.num_timesteps)})
    return path


def learn_and_save(
    model: PPO,
    cfg: RLConfig,
    run: Path,
    *,
    resumed: bool,
    progress: bool = True,
    callbacks: list[BaseCallback] | None = None,
) -> tuple[list[dict[str, float]], int, float, float, bool]:
    """Train ``model`` up to ``cfg.steps`` env steps with checkpoints, then save it.

    Writes ``run/policy.zip`` and a final ``checkpoints/ppo_<steps>_steps.zip`` (so a later call
    with a larger budget resumes from here). Returns the whole training curve (a resumed run's
    earlier segments first), the steps trained now, the wall time of this call (s), that of
    the whole run (s) and whether the latter counts every segment
    (:func:`checkpoint_progress`). ``callbacks`` run beside the curve and the checkpoints.
    """
    done_steps = int(model.num_timesteps) if resumed else 0
    remaining = max(0, cfg.steps - done_steps)
    before_s, before_curve, complete = (
        checkpoint_progress(run, done_steps) if resumed else (0.0, [], True)
    )
    if resumed:
        _say(f"resuming from step {done_steps} of {cfg.steps} ({run / 'checkpoints'})")
    curve = CurveCallback()
    t0 = time.time()

    def progress() -> dict[str, Any]:
        return {
            "wall_seconds": round(before_s + time.time() - t0, 1),
            "curve": before_curve + curve.points,
            "wall_complete": complete,
        }

    ckpt = AtomicCheckpoint(checkpoint_interval(cfg), run / "checkpoints", progress)
    if remaining:
        model.learn(
            remaining,
            callback=CallbackList([curve, ckpt, *(callbacks or [])]),
            reset_num_timesteps=not resumed,
            tb_log_name="ppo",
            progress_bar=progress,
        )
    wall = time.time() - t0
    with atomic_path(run / POLICY_FILE, suffix=".zip") as tmp:
        model.save(tmp)
    final_ck = run / "checkpoints" / f"ppo_{model.num_timesteps}_steps.zip"
    if not final_ck.is_file() or remaining:
        save_checkpoint(model, run / "checkpoints", progress)
    return before_curve + curve.points, remaining, wall, before_s + wall, complete


def _start_model(
    run: Path,
    env: VecEnv,
    device: str,
    new_model: Callable[[VecEnv], PPO],
    ppo_cls: type[PPO],
    init_policy: Path | None,
    custom_objects: dict[str, Any] | None,
    load_kwargs: dict[str, Any] | None = None,
) -> tuple[PPO, bool]:
    """The PPO to train and whether it resumes: the newest checkpoint of ``run``, else
    ``init_policy`` (its step count reset to 0), else ``new_model(env)``. ``load_kwargs`` set
    attributes of a loaded model (e.g. the self-imitation settings of the config)."""
    resume = latest_checkpoint(run)
    source = resume if resume is not None else init_policy
    if source is None:
        return new_model(env), False
    model = load_ppo(
        ppo_cls,
        source,
        env=env,
        device=device,
        custom_objects=custom_objects,
        tensorboard_log=str(run / "tb"),
        **(load_kwargs or {}),
    )
    if resume is None:
        model.num_timesteps = 0
    return model, resume is not None


def run_ppo(
    cfg: RLConfig,
    run_dir: Path,
    venv: VecEnv | Callable[[str], VecEnv],
    new_model: Callable[[VecEnv], PPO],
    ppo_cls: type[PPO] = PPO,
    *,
    init_policy: Path | None = None,
    custom_objects: dict[str, Any] | None = None,
    domain: str = "original",
    reward: str | None = None,
    progress: bool = True,
    extra_run_info: dict[str, Any] | None = None,
    callbacks: list[BaseCallback] | None = None,
    load_kwargs: dict[str, Any] | None = None,
) -> dict[str, Any]:
    """Train a PPO on ``venv`` (wrapped in a VecMonitor here) for ``cfg.steps`` env steps.

    Saves ``config.yaml``, periodic ``checkpoints/``, ``policy.zip`` and ``run.json`` (see the
    module docstring); resumes from the newest checkpoint; ``init_policy`` continues a trained
    policy (fine-tuning), with ``custom_objects`` replacing saved settings (e.g. ``n_steps``).

    Args:
        venv: the VecEnv, or a function of the torch device that builds it after the seeds
            are set; closed at the end.
        new_model: builds a fresh PPO on the monitored VecEnv (no checkpoint, no init policy).
        reward: the reward kind, recorded in ``run.json`` when given.
        extra_run_info: more entries for ``run.json``.
        load_kwargs: attributes set on a resumed or continued model (``ppo_cls.load``).
        callbacks: more SB3 callbacks for ``learn``. Every run also gets
            :class:`difvar.rl.goals.GoalSampling` (per-intent training success in TensorBoard;
            goals drawn by failure when ``cfg.goal_sampling`` says so), and
            :class:`EntropyAnneal` when ``cfg.ppo.ent_coef_final`` is set, and
            :class:`difvar.rl.curriculum.StartCurriculum` when ``cfg.start_curriculum.share``
            is above 0.
    """
    run = Path(run_dir)
    run.mkdir(parents=True, exist_ok=True)
    save_config(cfg, run / "config.yaml")
    seed_everything(cfg.seed)
    torch.set_num_threads(cfg.torch_threads)
    device = resolve_device(cfg.device)
    env = VecMonitor(venv(device) if callable(venv) else venv)
    n_intents = int(env.get_attr("n_intents", [0])[0])
    goals = GoalSampling(cfg, n_intents)
    schedules: list[BaseCallback] = (
        [EntropyAnneal(cfg.ppo)] if cfg.ppo.ent_coef_final is not None else []
    )
    if cfg.start_curriculum.share > 0:
        schedules.append(
            StartCurriculum(
                cfg.start_curriculum,
                n_intents,
                run,
                Path(init_policy).parent if init_policy is not None else None,
            )
        )
    try:
        model, resumed = _start_model(
            run, env, device, new_model, ppo_cls, init_policy, custom_objects, load_kwargs
        )
        points, remaining, wall, total_s, complete = learn_and_save(
            model,
            cfg,
            run,
            resumed=resumed,
            progress=progress,
            callbacks=[goals, *schedules, *(callbacks or [])],
        )
    finally:
        env.close()
    prev = read_json_if_present(run / RUN_FILE)
    info = {
        "method": cfg.method,
        "env": cfg.env,
        "sounds": cfg.sounds,
        **({"reward": reward} if reward is not None else {}),
        "domain": domain,
        "steps": int(model.num_timesteps),
        "wall_seconds": round(total_s, 1),
        "wall_complete": complete,  # False: a segment before a resume was not timed
        "steps_per_second": round(remaining / wall, 1)
        if remaining and wall > 0
        else prev.get("steps_per_second"),
        "final_train_success_rate": points[-1]["success_rate"] if points else None,
        "curve": points,
        **prev.get("extra", {}),
        **(extra_run_info or {}),
    }
    write_json(run / RUN_FILE, info)
    return info
