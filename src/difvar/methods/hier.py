"""Dif-VAR (H): a hierarchy of PPO policies, one per group of intents (Sec. 3.2, Eq. 7).

Given the goal command S_g, Dif-VAR picks the policy

    j = L(y_hat),   y_hat = argmax_i  v^S_g . C_i / |C_i|_2

with C_i the intent centroids saved with the representation and L a lookup table from intent
to policy (``HierConfig.groups``; per env defaults in :data:`HIER_GROUPS`). Each policy has the
flat policy's inputs ``[I_t, v^I_t, v^S_g, M_t]`` and Dif-VAR's intrinsic reward.

Same size as the flat policy: the sub-policies' CNN output and hidden widths are chosen so that
all of them together have the flat policy's number of trainable parameters (within
``param_tolerance``); both counts are saved in ``hier.json`` and ``run.json``.

Training: policy j practises on envs whose goals are the intents of group j (each env has a
fixed goal intent, the group's intents alternating over the envs); the budget ``cfg.steps`` is
split evenly, so the hierarchy uses as many env steps as the flat policy. At test time the
policy is chosen by Eq. 7 alone.

Run folder: ``config.yaml``, ``rep.pt``, ``hier.json``, ``policies/pi<j>/`` (each a PPO run
with checkpoints, resumable), ``run.json``.
"""

from __future__ import annotations

import time
from pathlib import Path
from typing import Any

import numpy as np
import torch
from stable_baselines3 import PPO
from stable_baselines3.common.policies import MultiInputActorCriticPolicy
from stable_baselines3.common.vec_env import VecEnv

from difvar.config import EvalConfig, PPOConfig, RLConfig, load_config, save_config
from difvar.config_methods import HierConfig
from difvar.envs import make_env
from difvar.methods.base import FinetuneJob, Method, copy_run_files, run_config
from difvar.methods.finetune import (
    finetune_representation,
    finetune_rl_config,
    goal_sound_overrides,
)
from difvar.methods.labels import difvar_labels
from difvar.representation import load_representation
from difvar.representation.model import DifVAR
from difvar.representation.train import REP_FILE, rep_metrics
from difvar.rl.evaluate import evaluate_per_intent, intrinsic_eval_env, ppo_logits, summarize
from difvar.rl.policy import policy_kwargs
from difvar.rl.ppo import POLICY_FILE, RUN_FILE, continued_ppo_settings, count_parameters, run_ppo
from difvar.rl.reward import run_reward_env
from difvar.rl.sil import ppo_class, sil_kwargs
from difvar.rl.train import install_rep, make_ppo
from difvar.rl.vec import goal_vec_env, run_env_kwargs
from difvar.utils import read_json, read_json_if_present, resolve_device, write_json

HIER_GROUPS: dict[str, list[list[int]]] = {
    "row": [[0, 1], [2, 3]],  # the two left blocks, the two right blocks
}
HIER_FILE = "hier.json"
HIER_CONFIG_FILE = "hier.yaml"
POLICIES_DIR = "policies"
HIDDEN_CHOICES = (32, 48, 64, 80, 96, 112, 128)
MIN_FEATURES = 8


def resolve_groups(cfg: HierConfig, env: str, n_intents: int) -> list[list[int]]:
    """The lookup table L as groups of intent ids; checks that they partition ``0..M-1``."""
    groups = cfg.groups
    if groups is None:
        default = HIER_GROUPS.get(env)
        if default is not None and sorted(i for g in default for i in g) == list(range(n_intents)):
            groups = default
        else:
            k = max(1, min(cfg.n_policies, n_intents))
            groups = [g.tolist() for g in np.array_split(np.arange(n_intents), k)]
    flat = sorted(i for g in groups for i in g)
    if any(not g for g in groups) or flat != list(range(n_intents)):
        raise ValueError(
            f"hierarchy groups {groups} must split the intents 0..{n_intents - 1} into "
            "non-empty groups, each intent in exactly one"
        )
    return [list(map(int, g)) for g in groups]


def lookup_table(groups: list[list[int]]) -> np.ndarray:
    """L: ``(M,)`` policy index of each intent."""
    table = np.empty(sum(len(g) for g in groups), np.int64)
    for j, g in enumerate(groups):
        table[g] = j
    return table


def policy_parameters(
    venv: VecEnv, features_dim: int, hidden: int, ppo: PPOConfig | None = None
) -> int:
    """Trainable parameters of one sub-policy (``ppo.extractor`` + pi/vf MLPs of ``hidden``)."""
    ppo = ppo or PPOConfig()
    policy = MultiInputActorCriticPolicy(
        venv.observation_space,
        venv.action_space,
        lambda _: 0.0,
        **policy_kwargs(ppo, features_dim, hidden),
        ortho_init=False,  # only counted: skip the costly initialisation
    )
    return count_parameters(policy)


def match_widths(
    venv: VecEnv, target: int, n_policies: int, cfg: HierConfig, ppo: PPOConfig | None = None
) -> tuple[int, int, int]:
    """``(features_dim, hidden, params per policy)`` so ``n_policies`` policies total ``target``.

    The count is bilinear in (features_dim f, hidden h) — the image head is linear in f (NatureCNN:
    ``1025 f``; keypoints: the appearance layer), each MLP ``(f + inputs) h`` — so four builds
    give it exactly; for each candidate h the best f is
    solved for, and the smallest gap wins (checked by a real build). Explicit widths in ``cfg``
    are kept. Raises ``ValueError`` if the gap exceeds ``cfg.param_tolerance``.
    """
    f0, h0 = MIN_FEATURES, HIDDEN_CHOICES[0]
    c00 = policy_parameters(venv, f0, h0, ppo)
    c10 = policy_parameters(venv, f0 + 1, h0, ppo) - c00  # d/df at h0
    c01 = policy_parameters(venv, f0, h0 + 1, ppo) - c00  # d/dh at f0
    c11 = policy_parameters(venv, f0 + 1, h0 + 1, ppo) - c00 - c10 - c01  # d2/dfdh

    def count(f: int, h: int) -> int:
        return c00 + c10 * (f - f0) + c01 * (h - h0) + c11 * (f - f0) * (h - h0)

    per = target / n_policies
    best: tuple[float, int, int] | None = None
    for h in (cfg.hidden,) if cfg.hidden else HIDDEN_CHOICES:
        if cfg.features_dim:
            f = cfg.features_dim
        else:
            slope = c10 + c11 * (h - h0)
            f = max(MIN_FEATURES, round(f0 + (per - count(f0, h)) / slope))
        gap = abs(n_policies * count(f, h) - target) / target
        if best is None or gap < best[0] - 1e-9:
            best = (gap, f, h)
    assert best is not None
    gap, f, h = best
    c = policy_parameters(venv, f, h, ppo)
    if c != count(f, h):  # pragma: no cover - the architecture changed shape
        raise RuntimeError(f"parameter count model is off: {c} != {count(f, h)}")
    if gap > cfg.param_tolerance:
        raise ValueError(
            f"sub-policies of widths (features {f}, hidden {h}) have {n_policies} x {c} "
            f"parameters, {gap:.1%} off the flat policy's {target}; set HierConfig widths or "
            "param_tolerance"
        )
    return f, h, c


class DifVarHier(Method):
    """Dif-VAR with one policy per group of intents, selected by Eq. 7 ("Ours (H)")."""

    name = "difvar-hier"
    draws_goals = False  # each sub-policy's envs pose fixed goals of its group
    finetune_continues = True
    finetunes_sound_branch = True  # its sub-policies then continue on unchanged image features

    def __init__(self, hier: HierConfig | None = None) -> None:
        self.hier = hier or HierConfig()

    # ----------------------------------------------------------------- pieces
    @staticmethod
    def _group_venv(
        rl: RLConfig,
        rep: DifVAR,
        group: list[int],
        domain: str,
        device: str,
        overrides: dict[str, Any] | None = None,
    ) -> VecEnv:
        if rl.n_envs < len(group):
            raise ValueError(
                f"a sub-policy for intents {group} needs at least {len(group)} envs "
                f"(one per goal intent); n_envs is {rl.n_envs}"
            )
        venv = goal_vec_env(
            rl.env,
            group,
            rl.seed,
            run_env_kwargs(rl, domain, overrides),
            n_envs=rl.n_envs,
            kind=rl.vec_env,
        )
        return run_reward_env(venv, rep, rl, device)

    def _train_policies(
        self,
        rl: RLConfig,
        run: Path,
        groups: list[list[int]],
        widths: tuple[int, int],
        steps: int,
        domain: str,
        *,
        init_from: Path | None = None,
        overrides: dict[str, Any] | None = None,
        progress: bool = True,
    ) -> list[dict[str, Any]]:
        device = resolve_device(rl.device)
        rep = load_representation(run / REP_FILE, device)
        per_policy = max(rl.n_envs, steps // len(groups))
        infos = []
        for j, group in enumerate(groups):
            sub = rl.model_copy(update={"steps": per_policy, "seed": rl.seed + j})
            sub_dir = run / POLICIES_DIR / f"pi{j}"
            venv = self._group_venv(sub, rep, group, domain, device, overrides)
            info = run_ppo(
                sub,
                sub_dir,
                venv,
                lambda env, sub=sub, sub_dir=sub_dir: make_ppo(sub, env, sub_dir, device, *widths),
                ppo_class(sub.ppo),
                init_policy=init_from / POLICIES_DIR / f"pi{j}" / POLICY_FILE
                if init_from is not None
                else None,
                custom_objects=continued_ppo_settings(sub.ppo) if init_from is not None else None,
                domain=domain,
                progress=progress,
                extra_run_info={"intents": group},
                load_kwargs=sil_kwargs(sub.ppo),
            )
            infos.append({k: v for k, v in info.items() if k != "curve"})
        return infos

    # ----------------------------------------------------------------- Method API
    def train_run(
        self, cfg: RLConfig, run: Path, rep: Path | None, progress: bool
    ) -> dict[str, Any]:
        if rep is None:
            raise ValueError(
                "difvar-hier needs a trained representation: pass --rep DIR "
                "(from `difvar train-rep`)"
            )
        run.mkdir(parents=True, exist_ok=True)
        cfg = cfg.model_copy(update={"method": self.name})
        save_config(cfg, run / "config.yaml")
        save_config(self.hier, run / HIER_CONFIG_FILE)
        metrics = rep_metrics(install_rep(rep, run))
        probe = make_env(cfg.env, **run_env_kwargs(cfg, "original"))
        n_intents = probe.n_intents
        probe.close()
        groups = resolve_groups(self.hier, cfg.env, n_intents)
        sizes = self._sizes(cfg, run, groups)
        write_json(run / HIER_FILE, sizes)
        t0 = time.time()
        subs = self._train_policies(
            cfg,
            run,
            groups,
            (sizes["features_dim"], sizes["hidden"]),
            cfg.steps,
            "original",
            progress=progress,
        )
        info = self._run_info(cfg, "original", subs, sizes, time.time() - t0)
        info["label_usage"] = difvar_labels(int(metrics.get("pairs", 0)), info["steps"], cfg.reward)
        info["label_usage"]["note"] = (
            "each sub-policy practises on goals of its own intents, posed by the simulator"
        )
        info["pairs_file"] = metrics.get("pairs_file")
        write_json(run / RUN_FILE, info)
        return info

    def _sizes(self, cfg: RLConfig, run: Path, groups: list[list[int]]) -> dict[str, Any]:
        """Widths of the sub-policies and the parameter counts (flat vs hierarchy)."""
        if (run / HIER_FILE).is_file():  # resume: keep the widths the policies were built with
            saved = read_json(run / HIER_FILE)
            if saved.get("groups") == groups:
                return saved
        device = resolve_device(cfg.device)
        rep = load_representation(run / REP_FILE, device)
        tiny = cfg.model_copy(update={"n_envs": len(groups[0]), "vec_env": "dummy"})
        venv = self._group_venv(tiny, rep, groups[0], "original", device)
        try:
            flat = count_parameters(make_ppo(cfg, venv, run, device).policy)
            f, h, per = match_widths(venv, flat, len(groups), self.hier, cfg.ppo)
        finally:
            venv.close()
        return {
            "groups": groups,
            "lookup": lookup_table(groups).tolist(),
            "features_dim": f,
            "hidden": h,
            "parameters_flat": flat,
            "parameters_per_policy": per,
            "parameters_hier": per * len(groups),
            "parameters_gap": round((per * len(groups) - flat) / flat, 4),
        }

    def _run_info(
        self,
        rl: RLConfig,
        domain: str,
        subs: list[dict[str, Any]],
        sizes: dict[str, Any],
        wall: float,
    ) -> dict[str, Any]:
        steps = int(sum(s["steps"] for s in subs))
        trained = sum(float(s["wall_seconds"]) for s in subs)
        return {
            "method": self.name,
            "env": rl.env,
            "sounds": rl.sounds,
            "reward": rl.reward,
            "domain": domain,
            "steps": steps,
            "wall_seconds": round(trained, 1),
            "wall_complete": all(s.get("wall_complete", False) for s in subs),
            "steps_per_second": round(steps / trained, 1) if trained > 0 else None,
            "session_seconds": round(wall, 1),
            "groups": sizes["groups"],
            "parameters": {
                "flat": sizes["parameters_flat"],
                "hier": sizes["parameters_hier"],
                "per_policy": sizes["parameters_per_policy"],
                "features_dim": sizes["features_dim"],
                "hidden": sizes["hidden"],
            },
            "policies": subs,
        }

    def finetune_job(self, job: FinetuneJob) -> dict[str, Any]:
        """Alg. 1 for the hierarchy: SSC + BCE fine-tuning of Dif-VAR (new centroids for Eq. 7),
        then self-supervised PPO of every sub-policy in ``cfg.domain`` with the trained run's
        reward kind (no labels)."""
        run, out, cfg = job.run, job.out, job.cfg
        out.mkdir(parents=True, exist_ok=True)
        rl = run_config(run)
        sizes = read_json(run / HIER_FILE)
        new_rep, _ = finetune_representation(run, job.pairs, out, cfg, job.progress)
        install_rep(new_rep, out)
        write_json(out / HIER_FILE, sizes)
        copy_run_files(run, out, (HIER_CONFIG_FILE,))
        rl_ft = finetune_rl_config(rl, cfg)
        save_config(rl_ft, out / "config.yaml")
        overrides = goal_sound_overrides(job.goal_sounds, out)
        t0 = time.time()
        subs = self._train_policies(
            rl_ft,
            out,
            sizes["groups"],
            (sizes["features_dim"], sizes["hidden"]),
            cfg.rl_steps,
            cfg.domain,
            init_from=run,
            overrides=overrides,
            progress=job.progress,
        )
        info = self._run_info(rl_ft, cfg.domain, subs, sizes, time.time() - t0)
        info["finetuned_from"] = str(run)
        info["label_usage"] = difvar_labels(len(job.pairs), info["steps"], rl_ft.reward)
        write_json(out / RUN_FILE, info)
        return info

    def evaluate_run(self, run_dir: Path, cfg: EvalConfig, progress: bool = True) -> dict[str, Any]:
        rl = run_config(run_dir)
        if (run_dir / HIER_CONFIG_FILE).is_file():
            self.hier = load_config(HierConfig, run_dir / HIER_CONFIG_FILE)
        device = resolve_device("auto")
        rep = load_representation(run_dir / REP_FILE, device)
        sizes = read_json(run_dir / HIER_FILE)
        table = np.asarray(sizes["lookup"], np.int64)
        policies = [
            PPO.load(run_dir / POLICIES_DIR / f"pi{j}" / POLICY_FILE, device=device)
            for j in range(len(sizes["groups"]))
        ]
        n_intents = len(table)
        goals = np.arange(n_intents)
        routed = {"steps": 0, "intent_ok": 0, "policy_ok": 0}

        def routed_outputs(obs: dict[str, np.ndarray], output: Any) -> np.ndarray:
            """Eq. 7 picks each env's policy; ``output(policy, sub-batch)`` is stacked back."""
            y_hat = rep.classify(torch.as_tensor(obs["v_goal"], device=device)).cpu().numpy()
            j = np.where(y_hat >= 0, table[np.maximum(y_hat, 0)], 0)  # Eq. 7
            routed["steps"] += len(j)
            routed["intent_ok"] += int((y_hat == goals).sum())
            routed["policy_ok"] += int((j == table[goals]).sum())
            out: np.ndarray | None = None
            for k, pi in enumerate(policies):
                idx = np.flatnonzero(j == k)
                if len(idx):
                    got = np.asarray(output(pi, {key: v[idx] for key, v in obs.items()}))
                    if out is None:
                        out = np.zeros((len(j), *got.shape[1:]), got.dtype)
                    out[idx] = got
            assert out is not None
            return out

        per_intent = evaluate_per_intent(
            cfg,
            lambda seed: intrinsic_eval_env(rl, rep, n_intents, cfg, seed, device),
            lambda o: routed_outputs(
                o, lambda pi, sub: pi.predict(sub, deterministic=cfg.deterministic)[0]
            ),
            progress=progress,
            what=f"evaluating {self.name} ({cfg.domain})",
            scores=lambda o: routed_outputs(o, ppo_logits),
        )
        info = read_json_if_present(run_dir / RUN_FILE)
        n = max(1, routed["steps"])
        return summarize(
            per_intent,
            cfg,
            rl.env,
            self.name,
            {
                "sounds": rl.sounds,
                "steps": int(info.get("steps", 0)),
                "goal_intent_accuracy": routed["intent_ok"] / n,
                "policy_choice_accuracy": routed["policy_ok"] / n,
                "parameters": info.get("parameters"),
            },
        )
