"""Dif-VAR (F): a flat PPO policy on [I_t, v^I_t, v^S_g, M_t] with Dif-VAR's intrinsic reward."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import torch
from rich.progress import Progress
from stable_baselines3 import PPO

from difvar.config import EvalConfig, FinetuneConfig, RLConfig
from difvar.envs import env_class
from difvar.methods.base import Method, run_config
from difvar.methods.finetune import finetune_difvar
from difvar.methods.labels import difvar_training_labels
from difvar.representation import load_representation
from difvar.representation.user_pairs import UserPairs
from difvar.rl.evaluate import run_episodes, summarize
from difvar.rl.policy import uses_image_features
from difvar.rl.reward import IntrinsicRewardVecEnv
from difvar.rl.train import POLICY_FILE, REP_FILE, train_rl
from difvar.rl.vec import make_vec_env
from difvar.utils import PathLike, read_json, resolve_device


class DifVarFlat(Method):
    """Dif-VAR with one policy for all intents (the paper's "Ours (F)")."""

    name = "difvar-flat"

    def train(
        self,
        cfg: RLConfig,
        run_dir: PathLike,
        *,
        rep: PathLike | None = None,
        progress: bool = True,
    ) -> dict[str, Any]:
        if rep is None:
            raise ValueError(
                "difvar-flat needs a trained representation: pass --rep DIR (from `difvar train-rep`)"
            )
        rep_dir = Path(rep)
        metrics_file = (rep_dir if rep_dir.is_dir() else rep_dir.parent) / "rep-metrics.json"
        rep_metrics = read_json(metrics_file) if metrics_file.is_file() else {}
        n_pairs = int(rep_metrics.get("pairs", 0))
        return train_rl(
            cfg.model_copy(update={"method": self.name}),
            rep,
            run_dir,
            progress=progress,
            extra_run_info={
                "label_usage": difvar_training_labels(n_pairs, cfg.steps, cfg.reward),
                "pairs_file": rep_metrics.get("pairs_file"),
            },
        )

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
        """Alg. 1: SSC + BCE on D_old + D, then self-supervised PPO (see methods.finetune)."""
        return finetune_difvar(
            run_dir, pairs, out_dir, cfg, goal_sounds=goal_sounds, progress=progress
        )

    def evaluate_run(self, run_dir: Path, cfg: EvalConfig, progress: bool = True) -> dict[str, Any]:
        rl = run_config(run_dir)
        device = resolve_device("auto")
        rep = load_representation(run_dir / REP_FILE, device)
        policy = PPO.load(run_dir / POLICY_FILE, device=device)
        n_intents = len(env_class(rl.env).intent_names)
        names = None
        per_intent: dict[str, list[bool]] = {}
        with Progress(disable=not progress, transient=True) as bar:
            task = bar.add_task(f"evaluating {self.name} ({cfg.domain})", total=cfg.seeds)
            for s in range(cfg.seeds):
                venv = make_vec_env(
                    rl.env,
                    n_intents,
                    seed=cfg.seed + 1000 * s,
                    kind="dummy",
                    env_kwargs={
                        "sounds": rl.sounds,
                        "domain": cfg.domain,
                        "voices": cfg.voices,
                        "image_size": rl.image_size,
                        **rl.env_kwargs,
                    },
                    per_env_kwargs=[{"goal_intent": i} for i in range(n_intents)],
                )
                names = names or list(venv.get_attr("intent_names", [0])[0])
                wrapped = IntrinsicRewardVecEnv(
                    venv, rep, rl.reward, device, uses_image_features(rl.ppo.extractor)
                )
                with torch.inference_mode():
                    res = run_episodes(
                        wrapped,
                        lambda o: policy.predict(o, deterministic=cfg.deterministic)[0],
                        cfg.episodes_per_intent,
                    )
                wrapped.close()
                for i, flags in enumerate(res):
                    per_intent.setdefault(names[i], []).extend(flags)
                bar.advance(task)
        return summarize(
            per_intent,
            cfg,
            rl.env,
            self.name,
            {"sounds": rl.sounds, "steps": int(read_json(run_dir / "run.json").get("steps", 0))},
        )
