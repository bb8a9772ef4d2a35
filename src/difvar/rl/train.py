"""PPO on the intrinsic reward of a trained representation (flat policy, Sec. 3.2).

``train_rl`` writes a run directory:

* ``config.yaml`` (resolved :class:`RLConfig`), ``run.json`` (what was trained, label usage),
* ``rep.pt`` (a copy of the frozen Dif-VAR, so the run folder is self-contained),
* ``policy.zip`` (SB3 PPO), ``checkpoints/`` (periodic, for resume), ``tb/`` (TensorBoard),
* ``progress.png`` (training success rate and intrinsic return).
"""

from __future__ import annotations

import shutil
import time
from pathlib import Path
from typing import Any

import numpy as np
import torch
from stable_baselines3 import PPO
from stable_baselines3.common.callbacks import BaseCallback, CallbackList, CheckpointCallback
from stable_baselines3.common.vec_env import VecEnv, VecMonitor

from difvar.config import PPOConfig, RLConfig, save_config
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


def latest_checkpoint(run_dir: Path) -> Path | None:
    """The newest ``checkpoints/ppo_<steps>_steps.zip`` of a run, if any."""
    ck = sorted(
        (run_dir / "checkpoints").glob("ppo_*_steps.zip"), key=lambda p: int(p.stem.split("_")[1])
    )
    return ck[-1] if ck else None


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
    curve = CurveCallback()
    ckpt = CheckpointCallback(
        max(1, cfg.checkpoint_every // cfg.n_envs), str(run / "checkpoints"), name_prefix="ppo"
    )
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
        with atomic_path(final_ck, suffix=".zip") as tmp:
            model.save(tmp)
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
    run.mkdir(parents=True, exist_ok=True)
    save_config(cfg, run / "config.yaml")
    src = Path(rep_path)
    src = src / REP_FILE if src.is_dir() else src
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
