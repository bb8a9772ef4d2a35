"""The end-to-end job (``difvar demo``): sounds -> pairs -> Dif-VAR -> PPO -> evaluation."""

from __future__ import annotations

import json
import os
import time
from pathlib import Path
from typing import Any

from rich.console import Console

from difvar.audio import SoundBank, ensure_corpus
from difvar.config import (
    CollectConfig,
    DemoBudget,
    EvalConfig,
    PPOConfig,
    RepTrainConfig,
    RLConfig,
)
from difvar.envs import make_env
from difvar.methods import get_method
from difvar.representation import collect_pairs, load_pairs, save_pairs, train_representation
from difvar.representation.model import DifVAR
from difvar.utils import PathLike, write_json


def default_sounds(env: str) -> str:
    """The sound set an env uses by default (its constructor's ``sounds`` default)."""
    import inspect

    from difvar.envs import env_class

    return str(inspect.signature(env_class(env).__init__).parameters["sounds"].default)


def takes_near_miss(env: str) -> bool:
    """Whether world ``env`` draws near-miss pair views (``CollectConfig.near_miss``)."""
    import inspect

    from difvar.envs import env_class

    return "near_miss" in inspect.signature(env_class(env).__init__).parameters


def collect(cfg: CollectConfig, out: PathLike, progress: bool = True) -> Path:
    """Collect ``cfg.n`` pairs into an HDF5 file (builds the sound set if needed)."""
    sounds = cfg.sounds or default_sounds(cfg.env)
    ensure_corpus(sounds)
    extra: dict[str, Any] = {"near_miss": cfg.near_miss} if cfg.near_miss > 0 else {}
    if extra and not takes_near_miss(cfg.env):
        raise ValueError(f"near_miss: {cfg.env} draws no near-miss views; only row-real does")
    if cfg.word_bins:
        extra["word_bins"] = cfg.word_bins
    extra.update(cfg.env_kwargs)
    env = make_env(cfg.env, sounds=sounds, domain=cfg.domain, image_size=cfg.image_size, **extra)
    try:
        data = collect_pairs(env, cfg.n, cfg.seed, cfg.steps_per_episode, progress)
    finally:
        env.close()
    data.attrs["env_name"] = cfg.env
    if cfg.near_miss > 0:
        data.attrs["near_miss"] = cfg.near_miss
    if cfg.word_bins:
        data.attrs["word_bins"] = cfg.word_bins
    if cfg.env_kwargs:
        data.attrs["env_kwargs"] = json.dumps(cfg.env_kwargs, sort_keys=True)
    save_pairs(out, data)
    return Path(out)


def train_rep(
    pairs: PathLike,
    out: PathLike,
    cfg: RepTrainConfig,
    sounds: str | None = None,
    progress: bool = True,
    init: DifVAR | None = None,
) -> dict[str, Any]:
    """Train Dif-VAR on a pairs file (from ``init``'s weights when given); unseen-speaker
    accuracy from the sound set's unseen split."""
    data = load_pairs(pairs)
    name = sounds or str(data.attrs.get("sounds", ""))
    words = int(data.attrs.get("word_bins", 0))
    if cfg.model.word_bins not in (0, words):
        raise ValueError(
            f"{pairs}: its sounds carry {words} word bins, the config asks for "
            f"{cfg.model.word_bins}; collect the pairs with --word-bins {cfg.model.word_bins}"
        )
    made_with = json.loads(str(data.attrs.get("env_kwargs", "{}")))
    heard = str(made_with.get("word_lm", "general")) if words else "general"
    model = cfg.model.model_copy(update={"word_bins": words, "word_lm": heard})
    cfg = cfg.model_copy(update={"model": model})
    unseen = None
    if name:
        bank = SoundBank(ensure_corpus(name), "unseen", word_bins=words, word_lm=heard)
        unseen = (bank.features, bank.labels)
    metrics = train_representation(data, cfg, out, unseen, init=init, progress=progress)
    metrics["pairs_file"] = str(Path(pairs).resolve())
    write_json(Path(out) / "rep-metrics.json", metrics)
    return metrics


def run_demo(
    out: PathLike = "runs/demo", budget: DemoBudget | None = None, progress: bool = True
) -> dict[str, Any]:
    """Build sounds, collect pairs, train Dif-VAR and PPO on Row, evaluate on unseen speakers."""
    b = budget or DemoBudget()
    con = Console()
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    t0 = time.time()
    times: dict[str, float] = {}

    con.rule("[bold]1/5 sounds: wordset (offline TTS voices)")
    ensure_corpus("wordset")
    times["sounds"] = time.time() - t0

    con.rule(f"[bold]2/5 collecting {b.pairs} image-sound pairs in Row")
    t = time.time()
    pairs = out / "pairs.h5"
    if not pairs.is_file():
        collect(CollectConfig(env="row", sounds="wordset", n=b.pairs), pairs, progress)
    times["collect"] = time.time() - t

    con.rule("[bold]3/5 training Dif-VAR (SupCon + BCE)")
    t = time.time()
    threads = max(1, min(b.rep_threads, os.cpu_count() or 1))
    rep_cfg = RepTrainConfig(epochs=b.rep_epochs, num_threads=threads)
    rep_metrics = train_rep(pairs, out / "rep", rep_cfg, "wordset", progress)
    times["train_rep"] = time.time() - t
    con.print({k: round(v, 3) for k, v in rep_metrics.items() if isinstance(v, float)})

    con.rule(f"[bold]4/5 PPO with the intrinsic reward, {b.rl_steps} steps")
    t = time.time()
    method = get_method("difvar-flat")
    rl_cfg = RLConfig(
        env="row",
        sounds="wordset",
        steps=b.rl_steps,
        n_envs=b.n_envs,
        ppo=PPOConfig(extractor=b.extractor),  # type: ignore[arg-type]
    )
    method.train(rl_cfg, out / "policy", rep=out / "rep", progress=progress)
    times["train_rl"] = time.time() - t

    con.rule("[bold]5/5 evaluating on unseen speakers")
    t = time.time()
    ev = method.evaluate(
        out / "policy",
        EvalConfig(domain="unseen", episodes_per_intent=b.episodes_per_intent, seeds=b.seeds),
        progress,
    )
    times["evaluate"] = time.time() - t
    summary = {
        "success_rate_unseen": ev["success_rate"],
        "per_intent": ev["per_intent"],
        "budget": vars(b),
        "rep_metrics": rep_metrics,
        "seconds": {k: round(v, 1) for k, v in times.items()}
        | {"total": round(time.time() - t0, 1)},
        "run_dir": str(out / "policy"),
    }
    write_json(out / "demo.json", summary)
    con.rule("[bold green]done")
    con.print(
        f"Success rate on unseen speakers: [bold]{ev['success_rate']:.1%}[/] over {ev['episodes']} episodes\n"
        f"Budget: {b.pairs} pairs, {b.rep_epochs} Dif-VAR epochs, {b.rl_steps} PPO steps, "
        f"{summary['seconds']['total'] / 60:.1f} min\nRun directory: {out / 'policy'}"
    )
    return summary
