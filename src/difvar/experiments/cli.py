"""``difvar experiment ...``: the paper's tables and figures as runnable experiments.

Options that set a config field are made from it (:func:`difvar.options.config_option`); every
experiment runs its cells as Ray tasks, sized and placed by the grid options below. User errors
(bad options, unknown names, a grid that cannot start) are one line and exit status 2.
"""

from __future__ import annotations

import re
from pathlib import Path
from typing import Annotated, Literal

import typer
from rich.console import Console

from difvar.audio.cli import sound_set_option
from difvar.audio.corpora import SoundSetName
from difvar.config import (
    CollectConfig,
    Domain,
    EnvName,
    EvalConfig,
    FinetuneConfig,
    RewardKind,
    RLConfig,
    Voices,
)
from difvar.config_methods import Table1Config
from difvar.envs import ENVS
from difvar.experiments.grid import GridOptions
from difvar.options import OneLineErrors, config_option, fail, guard_commands, one_of

app = typer.Typer(
    cls=OneLineErrors,
    no_args_is_help=True,
    help="The paper's experiments (tables and figures).",
)
console = Console()

WORLDS_HELP = f"{', '.join(ENVS)}, a comma separated list, or all"
METHODS_HELP = "comma separated: " + ",".join(Table1Config().methods)

# Every experiment runs its cells as Ray tasks; these options size and place them.
Address = Annotated[
    str | None,
    typer.Option(help="Ray cluster to join: auto or HOST:PORT (default: a local Ray here)"),
]
CpusPerCell = Annotated[float, typer.Option(help="CPU cores reserved per cell")]
GpusPerCell = Annotated[float, typer.Option(help="GPUs per cell (a cell given one uses CUDA)")]
Retries = Annotated[int, typer.Option(help="extra attempts of a failed cell before it is reported")]
Out = Annotated[Path | None, typer.Option(help="experiment folder")]


def _grid(address: str | None, cpus: float, gpus: float, retries: int) -> GridOptions:
    if cpus <= 0 or gpus < 0 or retries < 0:
        fail("--cpus-per-cell must be > 0, --gpus-per-cell and --retries >= 0")
    return GridOptions(address=address, cpus_per_cell=cpus, gpus_per_cell=gpus, max_retries=retries)


def _ints(text: str, option: str) -> list[int]:
    """A comma separated list of non-negative integers (sorted, unique)."""
    try:
        vals = sorted({int(x) for x in text.split(",") if x.strip()})
    except ValueError:
        fail(f"{option} {text}: give whole numbers separated by commas, e.g. 0,50,150")
    if not vals or vals[0] < 0:
        fail(f"{option} {text}: give one or more numbers >= 0")
    return vals


def _names(text: str) -> list[str]:
    return [m.strip() for m in text.split(",") if m.strip()]


def _envs(env: str) -> list[str]:
    """``--env``: one world, a comma separated list, or ``all``."""
    names = list(ENVS) if env == "all" else _names(env)
    bad = [e for e in names if e not in ENVS]
    if bad or not names:
        fail(f"--env {env}: unknown world(s) {bad}; use one of {sorted(ENVS)} or all")
    return names


def _check_run(run: Path) -> None:
    if not (run / "config.yaml").is_file():
        fail(f"--run {run}: not a run folder (no config.yaml); train one with `difvar train-rl`")


def _show(folder: Path, table: str, *more: str) -> None:
    """Print the experiment's Markdown table and where its files are."""
    console.print((folder / table).read_text())
    console.print(f"wrote {', '.join(str(folder / f) for f in (table, *more))}")


def _finetune(
    old_pairs: int,
    reward: RewardKind | None,
    rl_lr: float,
    rep_epochs: int,
    image_augment: float,
) -> FinetuneConfig:
    """The fine-tuning settings of a grid's cells from the command's --old-pairs and --ft-*."""
    return FinetuneConfig(
        old_pairs=old_pairs,
        reward=reward,
        rl_learning_rate=rl_lr,
        rep_epochs=rep_epochs,
        image_augment=image_augment,
    )


@app.command("finetune")
def finetune_cmd(
    env: Annotated[str, typer.Option(help=f"the world: {', '.join(ENVS)}")] = "row",
    run: Annotated[
        Path | None, typer.Option(help="trained run to adapt (default: train one)")
    ] = None,
    labels: Annotated[
        str, typer.Option(help="label budgets, comma separated")
    ] = "0,50,100,150,300",
    rl_steps: int = config_option(FinetuneConfig, "rl_steps"),
    seeds: int = 1,
    episodes_per_intent: int = config_option(EvalConfig, "episodes_per_intent"),
    old_pairs: int = config_option(FinetuneConfig, "old_pairs"),
    train_steps: Annotated[int, typer.Option(help="PPO steps when --run is not given")] = 300_000,
    base_pairs: Annotated[int, typer.Option(help="pairs when --run is not given")] = 20_000,
    base_rep_epochs: Annotated[
        int, typer.Option(help="Dif-VAR epochs when --run is not given")
    ] = 12,
    base_reward: RewardKind = config_option(
        RLConfig, "reward", help="reward of the base RL when --run is not given"
    ),
    ft_reward: RewardKind | None = config_option(FinetuneConfig, "reward"),
    ft_rl_lr: float = config_option(FinetuneConfig, "rl_learning_rate", "--rl-lr"),
    ft_rep_epochs: int = config_option(FinetuneConfig, "rep_epochs", "--rep-epochs"),
    ft_image_augment: float = config_option(FinetuneConfig, "image_augment", "--image-augment"),
    out: Out = None,
    address: Address = None,
    cpus_per_cell: CpusPerCell = 1.0,
    gpus_per_cell: GpusPerCell = 0.0,
    retries: Retries = 2,
) -> None:
    """Success in the unseen domain before and after fine-tuning with each label budget."""
    from difvar.experiments.finetune import finetune_experiment, train_base

    grid = _grid(address, cpus_per_cell, gpus_per_cell, retries)
    budgets = _ints(labels, "--labels")
    if run is not None:
        _check_run(run)
    out = out or Path("runs") / f"experiment-finetune-{env}"
    base = run
    if base is None:
        _envs(env)
        base = train_base(env, out / "base", train_steps, base_pairs, base_rep_epochs, base_reward)
    res = finetune_experiment(
        base,
        out,
        budgets,
        seeds=seeds,
        rl_steps=rl_steps,
        episodes_per_intent=episodes_per_intent,
        finetune=_finetune(old_pairs, ft_reward, ft_rl_lr, ft_rep_epochs, ft_image_augment),
        grid=grid,
    )
    console.print((out / "table.md").read_text())
    console.print(
        f"results: {out / 'results.json'}; plot: {out / 'success_vs_labels.png'} "
        f"({len(res['cells'])} cells)"
    )


@app.command("table1")
def table1_cmd(
    env: Annotated[str, typer.Option(help=WORLDS_HELP)] = "row",
    sounds: Annotated[
        SoundSetName | None,
        typer.Option(
            help=one_of("sound set (default: each world's own)", SoundSetName), metavar="SET"
        ),
    ] = None,
    steps: int = config_option(Table1Config, "steps"),
    seeds: int = config_option(Table1Config, "seeds"),
    methods: Annotated[str, typer.Option(help=METHODS_HELP)] = ",".join(Table1Config().methods),
    pairs: int = config_option(Table1Config, "pairs"),
    rep_epochs: int = config_option(Table1Config, "rep_epochs"),
    n_envs: int = config_option(Table1Config, "n_envs"),
    episodes_per_intent: int = config_option(Table1Config, "episodes_per_intent"),
    eval_seeds: int = config_option(Table1Config, "eval_seeds"),
    domain: Domain = config_option(Table1Config, "eval_domain"),
    voices: Voices = config_option(Table1Config, "eval_voices"),
    rep: Annotated[
        Path | None, typer.Option(help=Table1Config.model_fields["rep"].description)
    ] = None,
    rep_pairs: Annotated[
        Path | None, typer.Option(help="the pairs file --rep was trained on")
    ] = None,
    out: Annotated[
        Path | None, typer.Option(help="experiment folder (one world: the folder itself)")
    ] = None,
    address: Address = None,
    cpus_per_cell: CpusPerCell = 1.0,
    gpus_per_cell: GpusPerCell = 0.0,
    retries: Retries = 2,
) -> None:
    """Table 1: every method's success rate on one (env, sound set), beside the paper's."""
    from difvar.experiments.table1 import run_table1
    from difvar.pipeline import default_sounds

    grid = _grid(address, cpus_per_cell, gpus_per_cell, retries)
    worlds = _envs(env)
    if rep is not None and len(worlds) > 1:
        fail("--rep is one world's Dif-VAR; give a single --env with it")
    for world in worlds:
        snd = sounds or default_sounds(world)
        cfg = Table1Config(
            env=world,
            sounds=snd,
            steps=steps,
            seeds=seeds,
            methods=_names(methods),
            pairs=pairs,
            rep_epochs=rep_epochs,
            n_envs=n_envs,
            episodes_per_intent=episodes_per_intent,
            eval_seeds=eval_seeds,
            eval_domain=domain,
            eval_voices=voices,
            rep=str(rep) if rep else None,
            rep_pairs=str(rep_pairs) if rep_pairs else None,
        )
        if out is None:
            folder = Path("runs") / f"table1-{world}-{snd}"
        else:
            folder = out if len(worlds) == 1 else out / f"{world}-{snd}"
        run_table1(cfg, folder, grid=grid)
        _show(folder, "table1.md", "table1.png", "table1.json")


@app.command("table3")
def table3_cmd(
    table1: Annotated[Path, typer.Option(help="a `difvar experiment table1` folder (its runs)")],
    labels: Annotated[str, typer.Option(help="label budgets K, comma separated")] = "0,150,300",
    methods: Annotated[
        str | None, typer.Option(help="comma separated (default: every trained one)")
    ] = None,
    rl_steps: int = config_option(FinetuneConfig, "rl_steps"),
    episodes_per_intent: int = config_option(EvalConfig, "episodes_per_intent"),
    old_pairs: int = config_option(FinetuneConfig, "old_pairs"),
    ft_reward: RewardKind | None = config_option(FinetuneConfig, "reward"),
    ft_rl_lr: float = config_option(FinetuneConfig, "rl_learning_rate", "--rl-lr"),
    ft_rep_epochs: int = config_option(FinetuneConfig, "rep_epochs", "--rep-epochs"),
    ft_image_augment: float = config_option(FinetuneConfig, "image_augment", "--image-augment"),
    out: Out = None,
    address: Address = None,
    cpus_per_cell: CpusPerCell = 1.0,
    gpus_per_cell: GpusPerCell = 0.0,
    retries: Retries = 2,
) -> None:
    """Table 3: every method before and after fine-tuning with each label budget (LU counted)."""
    from difvar.experiments.table3 import run_table3

    grid = _grid(address, cpus_per_cell, gpus_per_cell, retries)
    if not table1.is_dir():
        fail(f"--table1 {table1}: no such folder; run `difvar experiment table1` first")
    folder = out or table1.parent / f"{table1.name}-table3"
    run_table3(
        table1,
        folder,
        _ints(labels, "--labels"),
        methods=_names(methods) if methods else None,
        rl_steps=rl_steps,
        episodes_per_intent=episodes_per_intent,
        finetune=_finetune(old_pairs, ft_reward, ft_rl_lr, ft_rep_epochs, ft_image_augment),
        grid=grid,
    )
    _show(folder, "table3.md", "table3.png", "table3.json")


@app.command("labels")
def labels_cmd(
    run: Annotated[Path, typer.Option(help="trained run folder to fine-tune")],
    labels: Annotated[str, typer.Option(help="label budgets K")] = "0,50,100,150,300",
    rl_steps: Annotated[str, typer.Option(help="RL fine-tuning steps N")] = "20000,50000,100000",
    seeds: int = 1,
    episodes_per_intent: int = config_option(EvalConfig, "episodes_per_intent"),
    old_pairs: int = config_option(FinetuneConfig, "old_pairs"),
    ft_reward: RewardKind | None = config_option(FinetuneConfig, "reward"),
    ft_rl_lr: float = config_option(FinetuneConfig, "rl_learning_rate", "--rl-lr"),
    ft_rep_epochs: int = config_option(FinetuneConfig, "rep_epochs", "--rep-epochs"),
    ft_image_augment: float = config_option(FinetuneConfig, "image_augment", "--image-augment"),
    out: Out = None,
    address: Address = None,
    cpus_per_cell: CpusPerCell = 1.0,
    gpus_per_cell: GpusPerCell = 0.0,
    retries: Retries = 2,
) -> None:
    """Success vs label count and RL fine-tuning steps (Fig. 13-14, Table 4): curve + PNG."""
    from difvar.experiments.labels import run_labels

    grid = _grid(address, cpus_per_cell, gpus_per_cell, retries)
    _check_run(run)
    steps = [n for n in _ints(rl_steps, "--rl-steps") if n > 0]
    if not steps:
        fail("--rl-steps: give at least one number > 0")
    folder = out or Path("runs") / f"experiment-labels-{run.name}"
    run_labels(
        run,
        folder,
        _ints(labels, "--labels"),
        steps,
        seeds=seeds,
        episodes_per_intent=episodes_per_intent,
        finetune=_finetune(old_pairs, ft_reward, ft_rl_lr, ft_rep_epochs, ft_image_augment),
        grid=grid,
    )
    _show(folder, "labels.md", "labels.png", "labels.json")


@app.command("timing")
def timing_cmd(
    methods: Annotated[str, typer.Option(help=METHODS_HELP)] = ",".join(Table1Config().methods),
    env: Annotated[str, typer.Option(help=f"the world: {', '.join(ENVS)}")] = "row",
    sounds: Annotated[
        SoundSetName | None,
        typer.Option(
            help=one_of("sound set (default: the world's own)", SoundSetName), metavar="SET"
        ),
    ] = None,
    rep: Annotated[
        Path | None, typer.Option(help="Dif-VAR for Ours (F)/(H) runs trained for timing")
    ] = None,
    table1: Annotated[
        Path | None, typer.Option(help="time these trained runs (<method>/seed0) instead")
    ] = None,
    episodes: Annotated[int, typer.Option(help="test episodes per intent (1 is subtracted)")] = 6,
    cuda: Annotated[
        Literal["auto", "yes", "no"],
        typer.Option(help="also time on CUDA (auto: when a GPU is here)"),
    ] = "auto",
    out: Annotated[Path, typer.Option(help="experiment folder")] = Path("runs/table5"),
    address: Address = None,
    cpus_per_cell: CpusPerCell = 1.0,
    retries: Retries = 2,
) -> None:
    """Table 5: seconds per action of every method, CPU (one thread) and CUDA when present."""
    from difvar.experiments.table1 import METHOD_TITLES
    from difvar.experiments.timing import run_timing
    from difvar.pipeline import default_sounds

    grid = _grid(address, cpus_per_cell, 0.0, retries)
    names = _names(methods)
    bad = [m for m in names if m not in METHOD_TITLES or m == "clip"]
    if bad:
        fail(f"--methods: unknown or not built {bad}; use {','.join(Table1Config().methods)}")
    world = _envs(env)[0]
    use_cuda = cuda == "yes"
    if cuda == "auto" and address is None:
        import torch

        use_cuda = torch.cuda.is_available()
    run_timing(
        out,
        names,
        env=world,
        sounds=sounds or default_sounds(world),
        episodes=episodes,
        table1=table1,
        rep=rep,
        cuda=use_cuda,
        grid=grid,
    )
    _show(out, "table5.md", "table5.json")


@app.command("embeddings")
def embeddings_cmd(
    rep: Annotated[
        list[str],
        typer.Option(help="NAME=DIR of a rep.pt (Dif-VAR, VAR, a fine-tuned run); repeat"),
    ],
    pairs: Annotated[Path, typer.Option(help="pairs file from `difvar collect`")],
    n: Annotated[int, typer.Option(help="pairs drawn from the file")] = 600,
    projection: Annotated[Literal["pca", "tsne"], typer.Option(help="2-D projection")] = "pca",
    seed: int = 0,
    out: Annotated[Path, typer.Option(help="experiment folder")] = Path("runs/fig15"),
    address: Address = None,
    cpus_per_cell: CpusPerCell = 1.0,
    retries: Retries = 2,
) -> None:
    """Fig. 15: 2-D embeddings of images and sounds coloured by intent, one panel per --rep."""
    from difvar.experiments.embeddings import run_embeddings

    grid = _grid(address, cpus_per_cell, 0.0, retries)
    reps: dict[str, Path] = {}
    for item in rep:
        name, sep, path = item.partition("=")
        if not sep or not name or not path or not re.fullmatch(r"[A-Za-z0-9._+-]+", name):
            fail(f"--rep {item}: give NAME=DIR, e.g. --rep difvar=checkpoints/row-wordset")
        reps[name] = Path(path)
    res = run_embeddings(reps, pairs, out, n=n, projection=projection, seed=seed, grid=grid)
    for name, p in res["panels"].items():
        console.print(
            f"{name}: sound -> image-centroid accuracy {100 * p['sound_to_image_centroid_acc']:.1f} %"
        )
    for name, err in res["failed"].items():
        console.print(f"[red]{name}: FAILED: {err}")
    console.print(f"wrote {out / 'fig15.png'} (+ one PNG per panel) and {out / 'fig15.json'}")


guard_commands(app)  # one-line errors also when this group is used without `difvar`


# ``difvar collect-user-pairs`` (a top-level command, mounted by :mod:`difvar.cli`)
def collect_user_pairs_cmd(
    env: EnvName = config_option(CollectConfig, "env", default=...),
    out: Path = typer.Option(..., help="folder to write pair_NNNN.png + .wav into"),
    labels: int = typer.Option(..., help="number of pairs K"),
    domain: Domain = config_option(FinetuneConfig, "domain"),
    sounds: SoundSetName | None = sound_set_option(CollectConfig),
    negatives: Annotated[bool, typer.Option(help="also NAME.neg.wav (VAR's triplets)")] = False,
    seed: int = config_option(CollectConfig, "seed"),
) -> None:
    """Simulate a non-expert: K image-sound pairs from the unseen domain, no labels."""
    from difvar.experiments.user import collect_user_pairs, key_path
    from difvar.utils import check_destination

    CollectConfig(env=env, n=labels, domain=domain, seed=seed)
    check_destination(out, folder=True)
    if out.is_dir() and any(out.iterdir()) and not key_path(out).is_file():
        fail(f"{out}: holds other files; choose a new or empty --out (it would be replaced)")

    folder = collect_user_pairs(
        env, out, labels, domain=domain, sounds=sounds, seed=seed, negatives=negatives
    )
    console.print(f"[green]wrote[/] {labels} pairs to {folder} (simulator key: {key_path(folder)})")
