"""Dif-VAR (F): a flat PPO policy on [I_t, v^I_t, v^S_g, M_t] with Dif-VAR's intrinsic reward."""

from __future__ import annotations

from pathlib import Path
from typing import Any

from stable_baselines3 import PPO

from difvar.config import EvalConfig, RLConfig
from difvar.envs import env_class
from difvar.methods.base import FinetuneJob, Method, run_config
from difvar.methods.finetune import finetune_difvar
from difvar.methods.labels import difvar_labels
from difvar.representation import load_representation
from difvar.representation.train import REP_FILE, rep_metrics
from difvar.rl.evaluate import evaluate_per_intent, intrinsic_eval_env, ppo_logits, summarize
from difvar.rl.ppo import POLICY_FILE, RUN_FILE
from difvar.rl.train import train_rl
from difvar.utils import read_json, resolve_device


class DifVarFlat(Method):
    """Dif-VAR with one policy for all intents (the paper's "Ours (F)")."""

    name = "difvar-flat"
    finetune_continues = True
    augments_goals = True
    finetunes_sound_branch = True
    keeps_policy_without_rl = True

    def train_run(
        self, cfg: RLConfig, run: Path, rep: Path | None, progress: bool
    ) -> dict[str, Any]:
        if rep is None:
            raise ValueError(
                "difvar-flat needs a trained representation: pass --rep DIR (from `difvar train-rep`)"
            )
        metrics = rep_metrics(rep)
        n_pairs = int(metrics.get("pairs", 0))
        return train_rl(
            cfg.model_copy(update={"method": self.name}),
            rep,
            run,
            progress=progress,
            extra_run_info={
                "label_usage": difvar_labels(n_pairs, cfg.steps, cfg.reward),
                "pairs_file": metrics.get("pairs_file"),
            },
        )

    def finetune_job(self, job: FinetuneJob) -> dict[str, Any]:
        """Alg. 1: SSC + BCE on D_old + D, then self-supervised PPO (see methods.finetune)."""
        return finetune_difvar(job)

    def evaluate_run(
        self,
        run_dir: Path,
        cfg: EvalConfig,
        progress: bool = True,
        env_overrides: dict[str, Any] | None = None,
    ) -> dict[str, Any]:
        """``env_overrides``: further env kwargs, e.g. ``goal_sounds`` (one person's recordings
        as the goal commands)."""
        rl = run_config(run_dir)
        device = resolve_device("auto")
        rep = load_representation(run_dir / REP_FILE, device)
        policy = PPO.load(run_dir / POLICY_FILE, device=device)
        n_intents = len(env_class(rl.env).intent_names)
        per_intent = evaluate_per_intent(
            cfg,
            lambda seed: intrinsic_eval_env(rl, rep, n_intents, cfg, seed, device, env_overrides),
            lambda o: policy.predict(o, deterministic=cfg.deterministic)[0],
            progress=progress,
            what=f"evaluating {self.name} ({cfg.domain})",
            scores=lambda o: ppo_logits(policy, o),
        )
        return summarize(
            per_intent,
            cfg,
            rl.env,
            self.name,
            {"sounds": rl.sounds, "steps": int(read_json(run_dir / RUN_FILE).get("steps", 0))},
        )
