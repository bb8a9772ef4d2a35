"""The ``difvar`` command line (Typer)."""

from __future__ import annotations

import os
from pathlib import Path
from typing import Annotated

import typer
from rich.console import Console
from rich.table import Table

app = typer.Typer(
    add_completion=False,
    no_args_is_help=True,
    help="Dif-VAR: teach a robot to follow spoken commands.",
)
console = Console()


def _mount() -> None:
    """Sub-command groups live beside the code they drive."""
    from difvar.audio.cli import app as sounds_app
    from difvar.envs.cli import render
    from difvar.experiments.cli import app as experiment_app

    app.add_typer(sounds_app, name="sounds", help="Sound corpora: build, import, check, show.")
    app.add_typer(
        experiment_app, name="experiment", help="The paper's experiments (tables, figures)."
    )
    app.command()(render)


os.environ.setdefault("OMP_NUM_THREADS", "1")


def _fail(msg: str) -> None:
    console.print(f"[bold red]error:[/] {msg}")
    raise typer.Exit(2)


@app.command()
def collect(
    out: Annotated[Path, typer.Option(help="pairs file (.h5)")],
    env: str = "row",
    sounds: Annotated[str, typer.Option(help="sound set (default: the env's own)")] = "",
    n: Annotated[int, typer.Option(help="number of pairs")] = 20000,
    domain: str = "original",
    seed: int = 0,
    image_size: int = 64,
) -> None:
    """Collect (image, sound, intent) pairs with the env's exploration policy."""
    from difvar.config import CollectConfig
    from difvar.pipeline import collect as do_collect
    from difvar.pipeline import default_sounds
    from difvar.representation import load_pairs

    sounds = sounds or default_sounds(env)
    cfg = CollectConfig(
        env=env, sounds=sounds, n=n, domain=domain, seed=seed, image_size=image_size
    )  # type: ignore[arg-type]
    path = do_collect(cfg, out)
    data = load_pairs(path)
    counts = {str(i): int((data.intents == i).sum()) for i in range(data.n_intents + 1)}
    console.print(
        f"[green]wrote[/] {len(data)} pairs to {path}; per intent (last = empty): {counts}"
    )


@app.command("train-rep")
def train_rep(
    pairs: Annotated[Path, typer.Option(help="pairs file from `difvar collect`")],
    out: Annotated[Path, typer.Option(help="output folder")],
    epochs: int = 12,
    batch_size: int = 256,
    lr: float = 1e-3,
    temperature: Annotated[float, typer.Option(help="SupCon tau")] = 0.25,
    norm: Annotated[str, typer.Option(help="encoder normalisation: group or none")] = "group",
    sounds: Annotated[
        str | None, typer.Option(help="sound set for the unseen-speaker metric")
    ] = None,
    seed: int = 0,
    device: str = "auto",
    proxy_steps: Annotated[
        int, typer.Option(help="steps per leave-one-engine/phrasing-out fold (0 = none)")
    ] = 0,
) -> None:
    """Train Dif-VAR (SupCon + BCE); resumes from OUT/last.pt."""
    from difvar.config import RepModelConfig, RepTrainConfig
    from difvar.pipeline import train_rep as do_train

    cfg = RepTrainConfig(
        model=RepModelConfig(norm=norm),  # type: ignore[arg-type]
        epochs=epochs,
        batch_size=batch_size,
        lr=lr,
        temperature=temperature,
        seed=seed,
        device=device,
        proxy_steps=proxy_steps,
    )
    metrics = do_train(pairs, out, cfg, sounds)
    table = Table("metric", "value", title=f"Dif-VAR ({out})")
    for k, v in metrics.items():
        table.add_row(k, f"{v:.4f}" if isinstance(v, float) else str(v))
    console.print(table)


@app.command("train-rl")
def train_rl(
    out: Annotated[Path, typer.Option(help="run folder")],
    rep: Annotated[
        Path | None, typer.Option(help="representation folder (`difvar train-rep`)")
    ] = None,
    env: str = "row",
    sounds: Annotated[str, typer.Option(help="sound set (default: the env's own)")] = "",
    method: str = "difvar-flat",
    steps: int = 200_000,
    n_envs: int = 8,
    reward: Annotated[
        str, typer.Option(help="ic+ (Eq. 5 rectified), ic (Eq. 5), i+, i (Eq. 4)")
    ] = "ic+",
    seed: int = 0,
    device: str = "auto",
) -> None:
    """Train PPO with the intrinsic reward; resumes from OUT/checkpoints."""
    from difvar.audio import ensure_corpus
    from difvar.config import RLConfig
    from difvar.methods import get_method
    from difvar.pipeline import default_sounds

    sounds = sounds or default_sounds(env)
    ensure_corpus(sounds)
    cfg = RLConfig(
        env=env,
        sounds=sounds,
        method=method,
        steps=steps,
        n_envs=n_envs,
        reward=reward,
        seed=seed,
        device=device,
    )  # type: ignore[arg-type]
    info = get_method(method).train(cfg, out, rep=rep)
    console.print(
        f"[green]trained[/] {info['steps']} steps in {info['wall_seconds']} s ({info.get('steps_per_second')} steps/s); run: {out}"
    )


@app.command()
def evaluate(
    run: Annotated[Path, typer.Option(help="run folder from `difvar train-rl`")],
    domain: str = "unseen",
    episodes_per_intent: int = 50,
    seeds: int = 3,
    method: Annotated[str | None, typer.Option(help="default: the run's method")] = None,
    stochastic: Annotated[
        bool, typer.Option(help="sample actions instead of the policy's mode")
    ] = False,
) -> None:
    """Success rate per intent; writes RUN/eval-<domain>.json."""
    from difvar.config import EvalConfig
    from difvar.methods import get_method
    from difvar.methods.base import eval_file_name, run_config

    if not (run / "config.yaml").is_file():
        _fail(f"{run}: not a run folder (no config.yaml); train one with `difvar train-rl`")
    from difvar.audio import ensure_corpus

    rl = run_config(run)
    ensure_corpus(rl.sounds)  # a fresh clone builds the run's sound set first (offline TTS)
    name = method or rl.method
    res = get_method(name).evaluate(
        run,
        EvalConfig(
            domain=domain,
            episodes_per_intent=episodes_per_intent,
            seeds=seeds,
            deterministic=not stochastic,
        ),  # type: ignore[arg-type]
    )
    table = Table(
        "intent",
        "success rate",
        title=f"{name} on {res['env']} ({domain}), {res['episodes']} episodes",
    )
    for k, v in res["per_intent"].items():
        table.add_row(k, f"{v:.1%}")
    table.add_row("[bold]all", f"[bold]{res['success_rate']:.1%}")
    console.print(table)
    console.print(f"wrote {run / eval_file_name(domain, not stochastic)}")


@app.command()
def finetune(
    run: Annotated[Path, typer.Option(help="trained run folder")],
    pairs: Annotated[
        Path, typer.Option(help="folder of NAME.png + NAME.wav, or a CSV image,sound")
    ],
    out: Annotated[Path, typer.Option(help="new run folder")],
    old_pairs: Annotated[
        int, typer.Option(help="|D_old|: original training pairs mixed in")
    ] = 2000,
    rl_steps: Annotated[int, typer.Option(help="self-supervised PPO steps")] = 100_000,
    rep_epochs: int = 15,
    domain: Annotated[str, typer.Option(help="where the robot practises")] = "unseen",
    reward: Annotated[
        str | None, typer.Option(help="i, i+, ic, ic+ (default: the trained run's)")
    ] = None,
    rl_lr: Annotated[float, typer.Option(help="PPO learning rate of the RL fine-tuning")] = 1e-4,
    rl_target_kl: Annotated[
        float, typer.Option(help="PPO target_kl of the RL fine-tuning (early stop of an update)")
    ] = 0.02,
    skip_bad: Annotated[
        bool, typer.Option(help="leave out unusable files (listed) instead of stopping")
    ] = False,
    seed: int = 0,
) -> None:
    """Fine-tune a trained run with a person's image-sound pairs (Alg. 1)."""
    from difvar.config import FinetuneConfig
    from difvar.experiments.user import goal_sounds_from_key
    from difvar.methods import get_method
    from difvar.methods.base import run_config
    from difvar.representation.user_pairs import UserPairsError, load_user_pairs

    rl = run_config(run)
    try:
        user = load_user_pairs(pairs, rl.image_size, skip_bad=skip_bad)
    except UserPairsError as exc:
        console.print(
            f"[bold red]{len(exc.problems)} problem(s)[/] in {pairs} (use --skip-bad to leave them out):"
        )
        for f, why in exc.problems:
            console.print(f"  {f}: {why}")
        raise typer.Exit(2) from exc
    for f, why in user.problems:
        console.print(f"[yellow]left out[/] {f}: {why}")
    console.print(f"{len(user)} user pairs ({int(user.empty.sum())} of nothing) from {pairs}")
    cfg = FinetuneConfig(
        old_pairs=old_pairs,
        rl_steps=rl_steps,
        rep_epochs=rep_epochs,
        domain=domain,
        reward=reward,
        rl_learning_rate=rl_lr,
        rl_target_kl=rl_target_kl,
        seed=seed,
    )  # type: ignore[arg-type]
    goals = goal_sounds_from_key(pairs, user.names, user.sounds) if pairs.is_dir() else None
    info = get_method(rl.method).finetune(run, user, out, cfg, goal_sounds=goals)
    console.print(
        f"[green]fine-tuned[/] into {out}: {info['steps']} RL steps, labels used {info['label_usage']['total']}"
    )


@app.command("collect-user-pairs")
def collect_user_pairs_cmd(
    env: Annotated[str, typer.Option(help="row, desk, home, row-real")],
    out: Annotated[Path, typer.Option(help="folder to write pair_NNNN.png + .wav into")],
    labels: Annotated[int, typer.Option(help="number of pairs K")],
    domain: str = "unseen",
    sounds: Annotated[str | None, typer.Option(help="default: the env's own")] = None,
    negatives: Annotated[bool, typer.Option(help="also NAME.neg.wav (VAR's triplets)")] = False,
    seed: int = 0,
) -> None:
    """Simulate a non-expert: K image-sound pairs from the unseen domain, no labels."""
    from difvar.experiments.user import collect_user_pairs, key_path

    folder = collect_user_pairs(
        env, out, labels, domain=domain, sounds=sounds, seed=seed, negatives=negatives
    )
    console.print(f"[green]wrote[/] {labels} pairs to {folder} (simulator key: {key_path(folder)})")


@app.command()
def demo(
    out: Path = Path("runs/demo"),
    pairs: int = 12_000,
    rep_epochs: int = 10,
    rl_steps: int = 250_000,
    n_envs: int = 4,
) -> None:
    """The main job: sounds -> pairs -> Dif-VAR -> PPO -> success on unseen speakers."""
    from difvar.pipeline import DemoBudget, run_demo

    run_demo(out, DemoBudget(pairs=pairs, rep_epochs=rep_epochs, rl_steps=rl_steps, n_envs=n_envs))


_mount()

if __name__ == "__main__":  # pragma: no cover
    app()
