"""Dif-VAR's flat policy: PPO on the intrinsic reward of a trained representation (Sec. 3.2).

``train_rl`` writes a run directory (through :func:`difvar.rl.ppo.run_ppo`):

* ``config.yaml`` (resolved :class:`RLConfig`), ``run.json`` (what was trained, label usage),
* ``rep.pt`` (a copy of the frozen Dif-VAR, so the run folder is self-contained),
* ``policy.zip`` (SB3 PPO), ``checkpoints/`` (periodic, for resume), ``tb/`` (TensorBoard),
* ``progress.png`` (training success rate and intrinsic return).

Before any work, :func:`rep_mismatches` refuses a representation made for another env, sound
set, image size or set of intents.
"""

from __future__ import annotations

import shutil
from pathlib import Path
from typing import Any

import torch
from stable_baselines3 import PPO
from stable_baselines3.common.vec_env import VecEnv

from difvar.config import RLConfig, load_config, save_config
from difvar.envs import env_class
from difvar.representation import load_representation
from difvar.representation.train import REP_FILE, rep_file
from difvar.rl.policy import policy_kwargs
from difvar.rl.ppo import (
    POLICY_FILE,
    RUN_FILE,
    continued_ppo_settings,
    new_ppo,
    readable_zip,
    run_ppo,
)
from difvar.rl.reward import IntrinsicRewardVecEnv, run_reward_env
from difvar.rl.sil import ppo_class, sil_kwargs
from difvar.rl.vec import make_vec_env, run_env_kwargs
from difvar.utils import PathLike, atomic_path, read_json_if_present, resolve_device, write_json

__all__ = [
    "POLICY_FILE",
    "REP_FILE",
    "install_rep",
    "intrinsic_env",
    "keep_policy",
    "kept_run_config",
    "make_ppo",
    "train_rl",
]


def intrinsic_env(
    cfg: RLConfig,
    rep_path: PathLike,
    domain: str = "original",
    device: str = "cpu",
    env_overrides: dict[str, Any] | None = None,
) -> IntrinsicRewardVecEnv:
    """``cfg.n_envs`` envs with the batched intrinsic reward of the representation at
    ``rep_path``. ``env_overrides`` are env kwargs kept out of the saved config (e.g.
    ``goal_sounds`` arrays)."""
    model = load_representation(rep_path, device)
    venv = make_vec_env(
        cfg.env, cfg.n_envs, cfg.seed, cfg.vec_env, run_env_kwargs(cfg, domain, env_overrides)
    )
    return run_reward_env(venv, model, cfg, device, training=True)


def install_rep(rep: PathLike, run: Path) -> Path:
    """Copy a Dif-VAR checkpoint (a ``rep.pt`` or a folder holding one) to ``run/rep.pt``,
    atomically, unless it is that file; returns the source checkpoint."""
    src = rep_file(rep)
    if src.resolve() != (run / REP_FILE).resolve():
        with atomic_path(run / REP_FILE, suffix=".pt") as tmp:
            shutil.copyfile(src, tmp)
    return src


def rep_mismatches(rep_path: PathLike, cfg: RLConfig) -> list[str]:
    """Why a Dif-VAR checkpoint does not fit ``cfg``: ``["sound set: wordset (rep) vs ..."]``.

    Compares what the checkpoint records of its training pairs (env, sound set, intents) and its
    image size with the env and sound set of ``cfg``; empty when they agree (or when an old
    checkpoint does not record a field).
    """
    src = rep_file(rep_path)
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
    words = cfg.word_bins
    if model.cfg.word_bins != words:
        out.append(
            f"word bins of the hybrid front end: {model.cfg.word_bins} ({src}) vs {words} "
            f"(--env-option word_bins={model.cfg.word_bins} gives the env the rep's)"
        )
    elif words and model.cfg.word_lm != cfg.word_lm:
        out.append(
            f"language model of the hybrid front end: {model.cfg.word_lm} ({src}) vs "
            f"{cfg.word_lm} (--env-option word_lm={model.cfg.word_lm} gives the env the rep's)"
        )
    names = list(getattr(model, "intent_names", []) or [])
    if names and names != list(env_cls.intent_names):
        out.append(f"intents: {names} ({src}) vs {list(env_cls.intent_names)} ({cfg.env})")
    elif int(model.centroids.shape[0]) != len(env_cls.intent_names):
        out.append(
            f"number of intents: {int(model.centroids.shape[0])} ({src}) vs "
            f"{len(env_cls.intent_names)} ({cfg.env})"
        )
    return out


def make_ppo(
    cfg: RLConfig,
    venv: VecEnv,
    run_dir: Path,
    device: str,
    features_dim: int | None = None,
    hidden: int | None = None,
) -> PPO:
    """A fresh SB3 PPO with Dif-VAR's multi-input policy (:func:`difvar.rl.policy.policy_kwargs`;
    the hierarchy's sub-policies give their own ``features_dim`` and ``hidden`` widths)."""
    return new_ppo(
        cfg,
        venv,
        run_dir,
        device,
        policy_kwargs(cfg.ppo, features_dim, hidden),
        cls=ppo_class(cfg.ppo),
        **sil_kwargs(cfg.ppo),
    )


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
    src = rep_file(rep_path)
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
    install_rep(src, run)
    info = run_ppo(
        cfg,
        run,
        lambda device: intrinsic_env(cfg, run / REP_FILE, domain, device, env_overrides),
        lambda venv: make_ppo(cfg, venv, run, resolve_device(cfg.device)),
        ppo_class(cfg.ppo),
        init_policy=None if init_policy is None else Path(init_policy),
        custom_objects=None if init_policy is None else continued_ppo_settings(cfg.ppo),
        domain=domain,
        reward=cfg.reward,
        progress=progress,
        extra_run_info=extra_run_info,
        load_kwargs=sil_kwargs(cfg.ppo),
    )
    _plot_curve(info["curve"], run / "progress.png")
    return info


#: the files of a trained flat run that :func:`keep_policy` carries over unchanged
KEPT_POLICY_FILES = (POLICY_FILE, "config.yaml", "progress.png")


IMAGE_BRANCH = ("f_image.", "g_image.", "b_image.")  # what the policy's inputs come from


def image_branch_changed(a: PathLike, b: PathLike) -> list[str]:
    """The image-branch weights (f^I, g^I, the empty head) that differ between two Dif-VAR
    checkpoints: none when one was trained from the other with ``train_branches="sound"``."""
    sa, sb = (
        load_representation(rep_file(a)).state_dict(),
        load_representation(rep_file(b)).state_dict(),
    )
    keys = [k for k in sa if k.startswith(IMAGE_BRANCH)]
    return [k for k in keys if k not in sb or not torch.equal(sa[k], sb[k])]


def kept_run_config(run_dir: PathLike, rep_path: PathLike) -> RLConfig:
    """The config of a run that keeps ``run_dir``'s policy beside the Dif-VAR ``rep_path``
    (its worlds play the sounds with the Dif-VAR's hybrid front end); ValueError naming why
    the Dif-VAR does not fit (see :func:`keep_policy`)."""
    run = Path(run_dir)
    if not readable_zip(run / POLICY_FILE):
        raise ValueError(f"{run / POLICY_FILE}: not a complete policy zip file; retrain that run")
    src = rep_file(rep_path)
    cfg = load_config(RLConfig, run / "config.yaml")
    model = load_representation(src)
    kwargs = {k: v for k, v in cfg.env_kwargs.items() if k not in ("word_bins", "word_lm")}
    if model.cfg.word_bins:
        kwargs |= {"word_bins": model.cfg.word_bins, "word_lm": model.cfg.word_lm}
    heard = cfg.model_copy(update={"env_kwargs": kwargs})
    bad = rep_mismatches(src, heard)
    moved = image_branch_changed(run / REP_FILE, src) if (run / REP_FILE).is_file() else []
    if moved:
        bad.append(
            f"its image branch is not the run's ({len(moved)} tensors differ, e.g. {moved[0]})"
        )
    if bad:
        raise ValueError(f"{src} does not fit the run {run}: {'; '.join(bad)}")
    return heard


def keep_policy(
    run_dir: PathLike,
    rep_path: PathLike,
    out_dir: PathLike,
    extra_run_info: dict[str, Any] | None = None,
) -> dict[str, Any]:
    """A run folder ``out_dir`` with ``run_dir``'s trained policy, unchanged, beside another
    Dif-VAR (``rep_path``) whose image branch is the run's: a fine-tuning without RL steps, of
    the sound branch only (``FinetuneConfig.rl_steps`` 0), or a new hearing for the robot
    (``difvar keep-policy``), whose image features the policy was trained on.

    Copies the policy, its config and training curve; ``run.json`` is the trained run's with
    ``extra_run_info`` added (its ``steps`` stay the policy's). Checks that the Dif-VAR fits
    the run (:func:`rep_mismatches`), but for its hybrid front end: a Dif-VAR that hears the
    recogniser's words (``word_bins``, ``word_lm``) gives them to the new run's worlds (the
    policy reads v^S_g, never the sound itself), when its image branch is the run's weights
    bit for bit (:func:`image_branch_changed`). Returns the new run info.
    """
    run, out = Path(run_dir), Path(out_dir)
    cfg, heard = load_config(RLConfig, run / "config.yaml"), kept_run_config(run, rep_path)
    src = rep_file(rep_path)
    out.mkdir(parents=True, exist_ok=True)
    for name in KEPT_POLICY_FILES:
        if (run / name).is_file():
            with atomic_path(out / name, suffix=Path(name).suffix) as tmp:
                shutil.copyfile(run / name, tmp)
    install_rep(src, out)
    info = {**read_json_if_present(run / RUN_FILE), **(extra_run_info or {})}
    if heard.env_kwargs != cfg.env_kwargs:  # a new hearing: D_old must be heard as it hears
        save_config(heard, out / "config.yaml")
        info.pop("pairs_file", None)
        made = read_json_if_present(src.parent / "rep-metrics.json").get("pairs_file")
        if made:
            info["pairs_file"] = made
    write_json(out / RUN_FILE, info)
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
