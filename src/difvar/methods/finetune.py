"""Fine-tuning by a non-expert (Alg. 1): Dif-VAR with SSC + BCE, then self-supervised PPO.

1. D = the user's pairs (no labels); D_old = a subset of the original training pairs.
2. Dif-VAR' = Dif-VAR trained on D_new = D_old + D with alpha_1 SSC + alpha_2 BCE, the empty
   label e from S = 0 (lines 4-9). Centroids are recomputed from D_old's embeddings.
3. PPO continues from the trained policy in the deployment domain, with a smaller step
   (``FinetuneConfig.rl_learning_rate``, ``rl_target_kl``) and the trained run's
   reward kind (``FinetuneConfig.reward`` overrides it) computed by
   Dif-VAR' (plus the current-sound term if configured); goals come from D's sounds when the
   simulator knows what the user said (lines 11-24). No simulator reward, no labels.

:func:`check_finetune_inputs` reads every input (rep.pt, the old pairs' file) before any work,
and refuses old pairs of another sound set or image size; the output is never the input run.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from difvar.config import (
    OLD_PAIRS_SEED_OFFSET,
    CollectConfig,
    FinetuneConfig,
    RepTrainConfig,
    RLConfig,
)
from difvar.envs import make_env
from difvar.methods.base import FinetuneJob, run_config
from difvar.representation import PairData, collect_pairs, load_pairs, load_representation
from difvar.representation.train import REP_FILE, finetune_loss, train_representation
from difvar.representation.user_pairs import UserPairs
from difvar.rl.vec import run_env_kwargs
from difvar.utils import read_json_if_present, write_json

FINETUNE_REP_DIR = "rep-finetune"


def finetune_rl_config(rl: RLConfig, cfg: FinetuneConfig, **update: Any) -> RLConfig:
    """The RL config of Alg. 1's self-supervised PPO: the trained run's, with the fine-tuning
    budget, seed, envs and reward (``cfg.reward`` or the run's own), and the fine-tuning PPO
    step size (``cfg.rl_learning_rate``, ``cfg.rl_target_kl``). ``update`` sets more fields."""
    ppo = rl.ppo.model_copy(
        update={"learning_rate": cfg.rl_learning_rate, "target_kl": cfg.rl_target_kl}
    )
    return rl.model_copy(
        update={
            "steps": cfg.rl_steps,
            "reward": cfg.reward or rl.reward,
            "n_envs": cfg.n_envs,
            "seed": cfg.seed,
            "device": cfg.device,
            "ppo": ppo,
            **update,
        }
    )


def check_finetune_inputs(run: Path, rl: RLConfig, cfg: FinetuneConfig) -> None:
    """Read the run's inputs of a fine-tuning before any work; ``ValueError`` names the file.

    Loads ``run/rep.pt`` (a truncated file fails here, not after training) and checks that the
    recorded training pairs (``run.json``'s ``pairs_file``, used as D_old) are readable and of
    the run's sound set and image size.
    """
    from difvar.representation.pairs import pairs_info

    if (run / REP_FILE).is_file():
        load_representation(run / REP_FILE)
    info = read_json_if_present(run / "run.json")
    path = info.get("pairs_file")
    if cfg.old_pairs and path and Path(path).is_file():
        have = pairs_info(path)
        if have.get("sounds") and have["sounds"] != rl.sounds:
            raise ValueError(
                f"{path} (the run's training pairs, D_old) holds the sound set {have['sounds']} "
                f"but the run {run} uses {rl.sounds}; the run's run.json names the wrong file"
            )
        if int(have["word_bins"]) != rl.word_bins:
            raise ValueError(
                f"{path} (D_old) carries {have['word_bins']} word bins but the run {run} "
                f"hears {rl.word_bins}; the run's run.json names the wrong file"
            )
        if have["image_size"] != rl.image_size:
            raise ValueError(
                f"{path} (D_old) has {have['image_size']} px images but the run {run} uses "
                f"{rl.image_size} px"
            )


def goal_sound_overrides(
    goal_sounds: tuple[np.ndarray, np.ndarray] | None, out: Path
) -> dict[str, Any]:
    """Env kwargs that pose RL goals from the user's own sounds (Alg. 1 line 12): ``goal_sounds``
    is ``(mfcc (K, l, m), intent ids (K,))``, also saved to ``out/goal_sounds.npz``; ``None``:
    no override (goals from the domain's speakers)."""
    if goal_sounds is None:
        return {}
    np.savez(out / "goal_sounds.npz", features=goal_sounds[0], labels=goal_sounds[1])
    return {"goal_sounds": goal_sounds}


def user_pair_data(pairs: UserPairs, n_intents: int) -> PairData:
    """The user's pairs as :class:`PairData` with unknown intents (-1); episodes -1."""
    k = len(pairs)
    return PairData(
        images=pairs.images,
        sounds=pairs.sounds,
        intents=np.full(k, -1, np.int64),
        empty=pairs.empty,
        episode=np.full(k, -1, np.int64),
        attrs={"n_intents": n_intents, "source": "user"},
    )


def old_training_pairs(run_dir: Path, rl: RLConfig, n: int, seed: int) -> tuple[PairData, str]:
    """``n`` pairs of the original training data (D_old) and where they came from.

    Uses the training pairs file recorded with the run when it is present; otherwise collects
    ``n`` fresh pairs in the original domain with the same exploration policy (the same
    distribution as the training data).
    """
    info = read_json_if_present(run_dir / "run.json")
    path = info.get("pairs_file")
    rng = np.random.default_rng(seed)
    if path and Path(path).is_file():
        data = load_pairs(path)
        idx = np.sort(rng.choice(len(data), size=min(n, len(data)), replace=False))
        return data.subset(idx), str(path)
    cfg = CollectConfig(
        env=rl.env,
        sounds=rl.sounds,
        n=n,
        seed=seed + OLD_PAIRS_SEED_OFFSET,
        image_size=rl.image_size,
    )
    env = make_env(cfg.env, **run_env_kwargs(rl, "original"))
    try:
        return collect_pairs(
            env, cfg.n, cfg.seed, cfg.steps_per_episode, progress=False
        ), "collected (original domain)"
    finally:
        env.close()


def finetune_representation(
    run: Path, pairs: UserPairs, out: Path, cfg: FinetuneConfig, progress: bool = True
) -> tuple[Path, dict[str, Any]]:
    """Alg. 1 lines 4-9 on a Dif-VAR run: SSC + BCE on D_old + D; centroids from D_old.

    Returns the new ``rep.pt`` and a summary (also written to ``out/finetune.json``).
    """
    model = load_representation(run / REP_FILE)
    rl = run_config(run)
    old, old_source = old_training_pairs(run, rl, cfg.old_pairs, cfg.seed)
    new = PairData.concat([old, user_pair_data(pairs, int(model.centroids.shape[0]))])
    rep_cfg = RepTrainConfig(
        model=model.cfg,
        epochs=cfg.rep_epochs,
        batch_size=cfg.batch_size,
        lr=cfg.rep_lr,
        sound_augment=cfg.sound_augment,
        image_augment=cfg.image_augment,
        temperature=cfg.temperature,
        alpha_contrastive=cfg.alpha_contrastive,
        alpha_bce=cfg.alpha_bce,
        val_fraction=0.0,
        train_branches=cfg.train_branches,
        seed=cfg.seed,
        device=cfg.device,
    )
    metrics = train_representation(
        new,
        rep_cfg,
        out / FINETUNE_REP_DIR,
        init=model,
        loss_fn=finetune_loss,
        centroid_data=old,
        progress=progress,
    )
    summary = {
        "config": cfg.model_dump(),
        "user_pairs": len(pairs),
        "user_empty": int(pairs.empty.sum()),
        "old_pairs": len(old),
        "old_source": old_source,
        "rep_metrics": metrics,
    }
    write_json(out / "finetune.json", summary)
    return out / FINETUNE_REP_DIR / REP_FILE, summary


def finetune_difvar(job: FinetuneJob) -> dict[str, Any]:
    """Alg. 1 on a Dif-VAR run; ``job.out`` becomes a run folder that ``evaluate`` reads."""
    from difvar.methods.labels import difvar_labels
    from difvar.rl.train import POLICY_FILE, keep_policy, train_rl

    run, out, cfg, pairs, progress = job.run, job.out, job.cfg, job.pairs, job.progress
    if out.resolve() == run.resolve():
        raise ValueError(f"{out}: the output of a fine-tuning cannot be the trained run itself")
    rl = run_config(run)
    check_finetune_inputs(run, rl, cfg)
    out.mkdir(parents=True, exist_ok=True)
    rep_path, _ = finetune_representation(run, pairs, out, cfg, progress)
    rl_cfg = finetune_rl_config(rl, cfg)
    label_usage = difvar_labels(len(pairs), cfg.rl_steps, rl_cfg.reward)
    if cfg.rl_steps == 0:  # only the sound branch changed: the policy sees what it was trained on
        return keep_policy(
            run,
            rep_path,
            out,
            {"finetuned_from": str(run), "label_usage": label_usage, "rl_steps": 0},
        )
    overrides = goal_sound_overrides(job.goal_sounds, out)
    return train_rl(
        rl_cfg,
        rep_path,
        out,
        init_policy=run / POLICY_FILE,
        domain=cfg.domain,
        env_overrides=overrides,
        progress=progress,
        extra_run_info={
            "finetuned_from": str(run),
            "label_usage": label_usage,
        },
    )
