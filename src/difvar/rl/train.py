"""PPO on the intrinsic reward of a trained representation (flat policy, Sec. 3.2).

``train_rl`` writes a run directory:

* ``config.yaml`` (resolved :class:`RLConfig`), ``run.json`` (what was trained, label usage),
* ``rep.pt`` (a copy of the frozen Dif-VAR, so the run folder is self-contained),
* ``policy.zip`` (SB3 PPO), ``checkpoints/`` (periodic, for resume), ``tb/`` (TensorBoard),
* ``progress.png`` (training success rate and intrinsic return).

Checkpoints are written atomically every :func:`checkpoint_interval` env steps; a resume takes
the newest one that is a complete zip file and names (and skips) any that is not. Before any
work, :func:`rep_mismatches` refuses a representation made for another env, sound set, image
size or set of intents.
"""

from __future__ import annotations

import shutil
import sys
import time
import zipfile
from pathlib import Path
from typing import Any

import numpy as np
import torch
from stable_baselines3 import PPO
from stable_baselines3.common.callbacks import BaseCallback, CallbackList
from stable_baselines3.common.vec_env import VecEnv, VecMonitor

from difvar.config import (
    CHECKPOINTS_PER_RUN,
    MAX_CHECKPOINT_EVERY,
    PPOConfig,
    RLConfig,
    save_config,
)
from difvar.envs import env_class
from difvar.representation import load_representation
from difvar.rl.policy import extractor_kwargs, extractor_width, uses_image_features
from difvar.rl.reward import IntrinsicRewardVecEnv
from difvar.rl.vec import make_vec_env
from difvar.utils import (
    PathLike,
    atomic_path,
    read_json,
    resolve_device,
    seed_everything,
    write_json,
)

POLICY_FILE = "policy.zip"
REP_FILE = "rep.pt"


class CurveCallback(BaseCallback):
    """Keeps (timesteps, rollout success rate, mean intrinsic return) after every rollout."""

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


def build_policy_env(
    cfg: RLConfig,
    rep_path: PathLike,
    domain: str = "original",
    device: str = "cpu",
    env_overrides: dict[str, Any] | None = None,
) -> VecEnv:
    """The training VecEnv: ``cfg.n_envs`` envs + batched intrinsic reward + episode monitor.

    ``env_overrides`` are env kwargs kept out of the saved config (e.g. ``goal_sounds`` arrays).
    """
    model = load_representation(rep_path, device)
    kwargs = {
        "sounds": cfg.sounds,
        "domain": domain,
        "image_size": cfg.image_size,
        **cfg.env_kwargs,
    }
    venv = make_vec_env(
        cfg.env, cfg.n_envs, cfg.seed, cfg.vec_env, {**kwargs, **(env_overrides or {})}
    )
    return VecMonitor(
        IntrinsicRewardVecEnv(
            venv, model, cfg.reward, device, image_features=uses_image_features(cfg.ppo.extractor)
        )
    )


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


class AtomicCheckpoint(BaseCallback):
    """Saves ``checkpoints/ppo_<steps>_steps.zip`` every ``every`` env steps, atomically.

    SB3's ``CheckpointCallback`` writes in place, so a kill mid-write leaves a truncated zip.
    """

    def __init__(self, every: int, folder: Path) -> None:
        super().__init__()
        self.every, self.folder = int(every), folder
        self.next_at = 0

    def _on_training_start(self) -> None:
        self.next_at = (self.num_timesteps // self.every + 1) * self.every

    def _on_step(self) -> bool:
        if self.num_timesteps >= self.next_at:
            save_checkpoint(self.model, self.folder)
            self.next_at = (self.num_timesteps // self.every + 1) * self.every
        return True


def save_checkpoint(model: PPO, folder: Path) -> Path:
    """Write ``folder/ppo_<num_timesteps>_steps.zip`` atomically; returns its path."""
    path = folder / f"ppo_{model.num_timesteps}_steps.zip"
    with atomic_path(path, suffix=".zip") as tmp:
        model.save(tmp)
    return path


def rep_mismatches(rep_path: PathLike, cfg: RLConfig) -> list[str]:
    """Why a Dif-VAR checkpoint does not fit ``cfg``: ``["sound set: wordset (rep) vs ..."]``.

    Compares what the checkpoint records of its training pairs (env, sound set, intents) and its
    image size with the env and sound set of ``cfg``; empty when they agree (or when an old
    checkpoint does not record a field).
    """
    src = Path(rep_path)
    src = src / REP_FILE if src.is_dir() else src
    model = load_representation(src)
    made = dict(getattr(model, "pairs_attrs", {}) or {})
    env_cls = env_class(cfg.env)
    out = []
    if model.cfg.image_size != cfg.image_size:
        out.append(f"image size: {model.cfg.image_size} ({src}) vs {cfg.image_size} (--image-size)")
    env_made = made.get("env_name") or made.get("env")
    if env_made and env_made not in (cfg.env, env_cls.__name__):
        out.append(f"env: {env_made} ({src}) vs {cfg.env} (--env)")
    if made.get("sounds") and made["sounds"] != cfg.sounds:
        out.append(f"sound set: {made['sounds']} ({src}) vs {cfg.sounds} (--sounds)")
    names = list(getattr(model, "intent_names", []) or [])
    if names and names != list(env_cls.intent_names):
        out.append(f"intents: {names} ({src}) vs {list(env_cls.intent_names)} ({cfg.env})")
    elif int(model.centroids.shape[0]) != len(env_cls.intent_names):
        out.append(
            f"number of intents: {int(model.centroids.shape[0])} ({src}) vs "
            f"{len(env_cls.intent_names)} ({cfg.env})"
        )
    return out


def continued_ppo_settings(ppo: PPOConfig) -> dict[str, Any]:
    """Settings that replace a loaded policy's own when training continues from it.

    SB3 restores a saved PPO with the hyper-parameters it was trained with; fine-tuning
    (Alg. 1) continues it with ``ppo.learning_rate`` and ``ppo.target_kl`` instead (pass the
    result as ``custom_objects`` to ``PPO.load``).
    """
    return {"learning_rate": ppo.learning_rate, "target_kl": ppo.target_kl}


def make_ppo(cfg: RLConfig, venv: VecEnv, run_dir: Path, device: str) -> PPO:
    """A fresh SB3 PPO with the multi-input CNN policy."""
    ppo = cfg.ppo
    return PPO(
        "MultiInputPolicy",
        venv,
        learning_rate=ppo.learning_rate,
        n_steps=ppo.n_steps,
        batch_size=ppo.batch_size,
        n_epochs=ppo.n_epochs,
        gamma=ppo.gamma,
        gae_lambda=ppo.gae_lambda,
        clip_range=ppo.clip_range,
        ent_coef=ppo.ent_coef,
        vf_coef=ppo.vf_coef,
        max_grad_norm=ppo.max_grad_norm,
        target_kl=ppo.target_kl,
        policy_kwargs={
            **extractor_kwargs(ppo.extractor, extractor_width(ppo), ppo.keypoints),
            "net_arch": {"pi": [ppo.head_width], "vf": [ppo.head_width]},
        },
        tensorboard_log=str(run_dir / "tb"),
        seed=cfg.seed,
        device=device,
        verbose=0,
    )


def learn_and_save(
    model: PPO, cfg: RLConfig, run: Path, *, resumed: bool, progress: bool = True
) -> tuple[CurveCallback, int, float]:
    """Train ``model`` up to ``cfg.steps`` env steps with checkpoints, then save it.

    Writes ``run/policy.zip`` and a final ``checkpoints/ppo_<steps>_steps.zip`` (so a later call
    with a larger budget resumes from here). Returns the curve, the steps trained now and the
    wall time (s).
    """
    done_steps = int(model.num_timesteps) if resumed else 0
    remaining = max(0, cfg.steps - done_steps)
    if resumed:
        _say(f"resuming from step {done_steps} of {cfg.steps} ({run / 'checkpoints'})")
    curve = CurveCallback()
    ckpt = AtomicCheckpoint(checkpoint_interval(cfg), run / "checkpoints")
    t0 = time.time()
    if remaining:
        model.learn(
            remaining,
            callback=CallbackList([curve, ckpt]),
            reset_num_timesteps=not resumed,
            tb_log_name="ppo",
            progress_bar=progress,
        )
    wall = time.time() - t0
    with atomic_path(run / POLICY_FILE, suffix=".zip") as tmp:
        model.save(tmp)
    final_ck = run / "checkpoints" / f"ppo_{model.num_timesteps}_steps.zip"
    if not final_ck.is_file():
        save_checkpoint(model, run / "checkpoints")
    return curve, remaining, wall


def train_rl(
    cfg: RLConfig,
    rep_path: PathLike,
    run_dir: PathLike,
    *,
    init_policy: PathLike | None = None,
    domain: str = "original",
    env_overrides: dict[str, Any] | None = None,
    progress: bool = True,
    extra_run_info: dict[str, Any] | None = None,
) -> dict[str, Any]:
    """Train a flat PPO policy with Dif-VAR's intrinsic reward; resumable from checkpoints.

    Args:
        cfg: the RL config (``steps`` = total env steps).
        rep_path: a Dif-VAR checkpoint (copied into the run directory).
        init_policy: continue from this policy (fine-tuning); otherwise a fresh one.
        domain: where the robot practises (``unseen`` when fine-tuning after deployment).
        env_overrides: env kwargs not stored in the YAML config (e.g. ``goal_sounds`` arrays).
    """
    run = Path(run_dir)
    src = Path(rep_path)
    src = src / REP_FILE if src.is_dir() else src
    bad = rep_mismatches(src, cfg)
    if bad:
        raise ValueError(
            f"{src} was trained for other data than this run: {'; '.join(bad)}; "
            "train a representation on pairs of this env and sound set (`difvar collect`, "
            "`difvar train-rep`)"
        )
    if init_policy is not None and not readable_zip(Path(init_policy)):
        raise ValueError(f"{init_policy}: not a complete policy zip file; retrain that run")
    run.mkdir(parents=True, exist_ok=True)
    save_config(cfg, run / "config.yaml")
    if src.resolve() != (run / REP_FILE).resolve():
        with atomic_path(run / REP_FILE, suffix=".pt") as tmp:
            shutil.copyfile(src, tmp)
    seed_everything(cfg.seed)
    torch.set_num_threads(cfg.torch_threads)
    device = resolve_device(cfg.device)
    venv = build_policy_env(cfg, run / REP_FILE, domain, device, env_overrides)
    resume = latest_checkpoint(run)
    if resume is not None:
        model = PPO.load(resume, env=venv, device=device, tensorboard_log=str(run / "tb"))
    elif init_policy is not None:
        model = PPO.load(
            init_policy,
            env=venv,
            device=device,
            custom_objects=continued_ppo_settings(cfg.ppo),
            tensorboard_log=str(run / "tb"),
        )
        model.num_timesteps = 0
    else:
        model = make_ppo(cfg, venv, run, device)
    try:
        curve, remaining, wall = learn_and_save(
            model, cfg, run, resumed=resume is not None, progress=progress
        )
    finally:
        venv.close()
    prev = read_json(run / "run.json") if (run / "run.json").is_file() else {}
    points = prev.get("curve", []) + curve.points
    info = {
        "method": cfg.method,
        "env": cfg.env,
        "sounds": cfg.sounds,
        "reward": cfg.reward,
        "domain": domain,
        "steps": int(model.num_timesteps),
        "wall_seconds": round(prev.get("wall_seconds", 0.0) + wall, 1),
        "steps_per_second": round(remaining / wall, 1)
        if remaining and wall > 0
        else prev.get("steps_per_second"),
        "final_train_success_rate": points[-1]["success_rate"] if points else None,
        "curve": points,
        **prev.get("extra", {}),
        **(extra_run_info or {}),
    }
    write_json(run / "run.json", info)
    _plot_curve(points, run / "progress.png")
    return info


def _plot_curve(points: list[dict[str, float]], path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    if not points:
        return
    fig, ax = plt.subplots(figsize=(5, 3.2))
    ax.plot(
        [p["steps"] for p in points],
        [p["success_rate"] for p in points],
        label="train success rate",
    )
    ax.set_xlabel("env steps")
    ax.set_ylim(0, 1.02)
    ax2 = ax.twinx()
    ax2.plot(
        [p["steps"] for p in points],
        [p["ep_return"] for p in points],
        color="tab:orange",
        alpha=0.6,
        label="intrinsic return",
    )
    ax.legend(loc="lower right")
    fig.tight_layout()
    with atomic_path(path, suffix=".png") as tmp:
        fig.savefig(tmp, dpi=100)
    plt.close(fig)
