"""The ``difvar`` command line (Typer).

Every command checks its inputs and destinations before any work, and a user error ends in one
line (what, which file or option, what to do) with exit status 2, never a traceback (set
``DIFVAR_DEBUG=1`` to see one). Run folders record what made them (``made-by.json``): the same
arguments resume, other ones are refused unless ``--force``.
"""

from __future__ import annotations

import functools
import os
from collections.abc import Callable
from pathlib import Path
from typing import Annotated, Any, TypeVar

import click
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
    for typer_app in (app, sounds_app, experiment_app):
        for cmd in typer_app.registered_commands:
            if not getattr(cmd.callback, "__wrapped__", None):
                cmd.callback = guarded(cmd.callback)  # type: ignore[arg-type]


os.environ.setdefault("OMP_NUM_THREADS", "1")


def _fail(msg: str) -> None:
    console.print(f"[bold red]error:[/] {msg}", soft_wrap=True, markup=True, highlight=False)
    raise typer.Exit(2)


# Config fields whose option has another name.
_OPTION_OF_FIELD = {"rl_learning_rate": "--rl-lr", "rl_target_kl": "--rl-target-kl"}

F = TypeVar("F", bound=Callable[..., Any])


def _validation_line(exc: Any) -> str:
    """A pydantic ValidationError as one line: ``--steps: input should be >= 1 (got -5)``."""
    parts = []
    for err in exc.errors():
        field = str(err["loc"][-1]) if err["loc"] else "?"
        option = _OPTION_OF_FIELD.get(field, "--" + field.replace("_", "-"))
        msg = str(err["msg"]).replace("Input should be", "must be")
        parts.append(f"{option}: {msg} (got {err.get('input')!r})")
    return "; ".join(parts)


def guarded(fn: F) -> F:
    """Turn user errors raised by ``fn`` into one line and exit 2 (see the module docstring)."""

    @functools.wraps(fn)
    def wrapper(*args: Any, **kwargs: Any) -> Any:
        from pydantic import ValidationError

        from difvar.utils import describe_os_error

        if os.environ.get("DIFVAR_DEBUG"):
            return fn(*args, **kwargs)
        try:
            return fn(*args, **kwargs)
        except (typer.Exit, typer.Abort, click.ClickException):
            raise
        except ValidationError as exc:
            _fail(_validation_line(exc))
        except KeyError as exc:  # unknown names in the registries
            _fail(str(exc.args[0]) if exc.args else str(exc))
        except OSError as exc:
            where = f"{exc.filename}: " if getattr(exc, "filename", None) else ""
            text = describe_os_error(exc) if exc.errno else str(exc)
            _fail(f"{where}{text}")
        except (ValueError, RuntimeError) as exc:
            _fail(" ".join(str(exc).split()) if "\n" not in str(exc).strip() else str(exc))

    return wrapper  # type: ignore[return-value]


def _choice(option: str, value: str, choices: Any) -> None:
    if value not in choices:
        _fail(f"{option}: unknown value {value!r}; choose one of {', '.join(sorted(choices))}")


def _check_env(env: str) -> None:
    from difvar.envs import ENVS

    _choice("--env", env, ENVS)


def _check_sounds(sounds: str | None) -> None:
    from difvar.audio import CORPORA

    if sounds:
        _choice("--sounds", sounds, CORPORA)


def _check_method(method: str | None) -> None:
    from difvar.methods import METHODS

    if method is not None:
        _choice("--method", method, METHODS)


def _input(path: Path, what: str) -> dict[str, str]:
    """A run input with its hash, for ``made-by.json``; a missing path is a one-line error."""
    from difvar.utils import path_sha256

    if not path.exists():
        _fail(f"{path}: no such {what}")
    return {"path": str(path.resolve()), "sha256": path_sha256(path)}


def _policy_files(run: Path) -> list[Path]:
    """The trained policies of a run folder (flat: policy.zip; hier: policies/pi*/policy.zip)."""
    flat = run / "policy.zip"
    return [flat] if flat.is_file() else sorted(run.glob("policies/*/policy.zip"))


def _check_trained_run(run: Path, option: str = "--run") -> Any:
    """The RL config of a trained run folder; one-line refusals for anything else."""
    from difvar.config import RepTrainConfig, load_config
    from difvar.methods.base import run_config
    from difvar.rl.train import readable_zip

    if not run.is_dir():
        _fail(f"{option} {run}: no such folder; train a run with `difvar train-rl`")
    if not (run / "config.yaml").is_file():
        _fail(
            f"{option} {run}: not a run folder (no config.yaml); train one with `difvar train-rl`"
        )
    try:
        rl = run_config(run)
    except ValueError:
        try:
            load_config(RepTrainConfig, run / "config.yaml")
        except ValueError:
            raise
        _fail(
            f"{option} {run}: a representation folder (made by `difvar train-rep`), not a "
            f"trained policy; train one with `difvar train-rl --rep {run}`"
        )
    policies = _policy_files(run)
    if not policies:
        _fail(
            f"{option} {run}: no trained policy (policy.zip) in it; the training was killed or "
            "failed: rerun `difvar train-rl` with the same arguments to resume it"
        )
    for pol in policies:
        if not readable_zip(pol):
            _fail(f"{pol}: not a complete policy zip file (truncated?); retrain the run")
    if (run / "rep.pt").is_file():
        from difvar.rl.train import rep_mismatches

        bad = rep_mismatches(run / "rep.pt", rl)
        if bad:
            _fail(f"{run}: config.yaml and rep.pt disagree ({'; '.join(bad)}); retrain the run")
    return rl


@app.command()
def collect(
    out: Annotated[Path, typer.Option(help="pairs file (.h5)")],
    env: str = "row",
    sounds: Annotated[str, typer.Option(help="sound set (default: the env's own)")] = "",
    n: Annotated[int, typer.Option(help="number of pairs")] = 20000,
    domain: str = "original",
    seed: int = 0,
    image_size: int = 64,
    force: Annotated[bool, typer.Option(help="replace an existing pairs file")] = False,
) -> None:
    """Collect (image, sound, intent) pairs with the env's exploration policy."""
    from difvar.config import CollectConfig
    from difvar.pipeline import collect as do_collect
    from difvar.pipeline import default_sounds
    from difvar.representation import load_pairs
    from difvar.representation.pairs import pairs_info
    from difvar.utils import check_destination

    _check_env(env)
    _check_sounds(sounds)
    sounds = sounds or default_sounds(env)
    cfg = CollectConfig(
        env=env, sounds=sounds, n=n, domain=domain, seed=seed, image_size=image_size
    )  # type: ignore[arg-type]
    check_destination(out, folder=False, what="pairs")
    if out.is_file() and not force:
        try:
            have = pairs_info(out)
        except ValueError:
            _fail(f"{out}: exists and is not a readable pairs file; pass --force to replace it")
        want = {"env_name": env, "sounds": sounds, "domain": domain, "seed": seed, "n": n}
        want["image_size"] = image_size
        diffs = [
            f"--{k.replace('_', '-')}: {have.get(k)} (in {out}) vs {v}"
            for k, v in want.items()
            if have.get(k) != v
        ]
        if diffs:
            _fail(
                f"{out} holds other pairs ({'; '.join(diffs)}); pass --force to replace it "
                "or choose a new --out"
            )
        console.print(f"{out} already holds these {n} pairs; nothing to do (--force recollects)")
        return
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
    force: Annotated[bool, typer.Option(help="start OUT over if other arguments made it")] = False,
    proxy_steps: Annotated[
        int, typer.Option(help="steps per leave-one-engine/phrasing-out fold (0 = none)")
    ] = 0,
) -> None:
    """Train Dif-VAR (SupCon + BCE); resumes from OUT/last.pt."""
    from difvar.config import RepModelConfig, RepTrainConfig
    from difvar.pipeline import train_rep as do_train
    from difvar.representation.pairs import pairs_info
    from difvar.utils import prepare_run_folder

    _check_sounds(sounds)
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
    info = pairs_info(pairs)
    if sounds and info.get("sounds") and info["sounds"] != sounds:
        _fail(
            f"--sounds {sounds} but {pairs} holds pairs of the sound set {info['sounds']}; "
            f"pass --sounds {info['sounds']} or collect pairs with --sounds {sounds}"
        )
    record = {
        "command": "train-rep",
        "options": {**cfg.model_dump(mode="json", exclude={"device"}), "sounds": sounds},
        "inputs": {"pairs": _input(pairs, "pairs file")},
    }

    def legacy(folder: Path) -> bool:
        return _same_config(folder, cfg, ("num_threads",))

    if prepare_run_folder(out, record, force=force, legacy_match=legacy) == "resume":
        console.print(f"{out}: same arguments as before; continuing it")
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
    checkpoint_every: Annotated[
        int | None,
        typer.Option(help="env steps between checkpoints (default: steps/10, >= one rollout)"),
    ] = None,
    force: Annotated[bool, typer.Option(help="start OUT over if other arguments made it")] = False,
) -> None:
    """Train PPO with the intrinsic reward; resumes from OUT/checkpoints."""
    from difvar.audio import ensure_corpus
    from difvar.config import RLConfig
    from difvar.methods import get_method
    from difvar.pipeline import default_sounds
    from difvar.utils import file_sha256, prepare_run_folder

    _check_env(env)
    _check_sounds(sounds)
    _check_method(method)
    if rep is None and method in ("difvar-flat", "difvar-hier", "var"):
        _fail(f"--method {method} needs --rep: a folder from `difvar train-rep`")
    sounds = sounds or default_sounds(env)
    cfg = RLConfig(
        env=env,
        sounds=sounds,
        method=method,
        steps=steps,
        n_envs=n_envs,
        reward=reward,
        seed=seed,
        device=device,
        checkpoint_every=checkpoint_every,
    )  # type: ignore[arg-type]
    inputs = {}
    if rep is not None:
        inputs["rep"] = _input(rep, "representation (a folder from `difvar train-rep`)")
        if out.resolve() == rep.resolve() or out.resolve() in rep.resolve().parents:
            _fail(f"--out {out} would overwrite the --rep input; choose another --out")
        rep_file = rep / "rep.pt" if rep.is_dir() else rep
        if rep_file.suffix == ".pt" or rep.is_dir():
            from difvar.rl.train import rep_mismatches

            bad = rep_mismatches(rep_file, cfg)
            if bad:
                _fail(f"--rep {rep} does not fit this run: {'; '.join(bad)}")
    record = {
        "command": "train-rl",
        "options": cfg.model_dump(mode="json", exclude={"device"}),
        "inputs": inputs,
    }

    def legacy(folder: Path) -> bool:  # a run from before made-by.json: same config and rep.pt
        rep_pt = rep / "rep.pt" if rep is not None and rep.is_dir() else rep
        same_rep = (
            rep_pt is None
            or not (folder / "rep.pt").is_file()
            or (rep_pt.is_file() and file_sha256(rep_pt) == file_sha256(folder / "rep.pt"))
        )
        ignore = ("steps", "checkpoint_every")  # a larger budget continues; checkpoints: no effect
        return same_rep and _same_config(folder, cfg.model_copy(update={"method": method}), ignore)

    status = prepare_run_folder(
        out, record, force=force, resumable=("steps", "checkpoint_every"), legacy_match=legacy
    )
    if status == "resume":
        console.print(f"{out}: same arguments as before; continuing it up to {steps} steps")
    ensure_corpus(sounds)
    info = get_method(method).train(cfg, out, rep=rep)
    console.print(
        f"[green]trained[/] {info['steps']} steps in {info['wall_seconds']} s ({info.get('steps_per_second')} steps/s); run: {out}"
    )


@app.command()
def evaluate(
    run: Annotated[Path, typer.Option(help="run folder from `difvar train-rl`")],
    domain: Annotated[
        str, typer.Option(help="the place: original (training visuals) or unseen")
    ] = "unseen",
    voices: Annotated[
        str, typer.Option(help="who speaks the commands: unseen (the paper's test) or train")
    ] = "unseen",
    episodes_per_intent: int = 50,
    seeds: int = 3,
    method: Annotated[str | None, typer.Option(help="default: the run's method")] = None,
    stochastic: Annotated[
        bool, typer.Option(help="sample actions instead of the policy's mode")
    ] = False,
) -> None:
    """Success rate per intent; writes RUN/eval-<domain>[-train-voices].json."""
    from difvar.audio import ensure_corpus
    from difvar.config import EvalConfig
    from difvar.methods import get_method
    from difvar.methods.base import eval_file_name, label_usage_of
    from difvar.utils import check_destination, describe_os_error, write_json

    _check_method(method)
    cfg = EvalConfig(
        domain=domain,
        voices=voices,
        episodes_per_intent=episodes_per_intent,
        seeds=seeds,
        deterministic=not stochastic,
    )  # type: ignore[arg-type]
    rl = _check_trained_run(run)
    dest = run / eval_file_name(domain, not stochastic, voices)
    check_destination(dest, folder=False, what="evaluation")
    ensure_corpus(rl.sounds)  # a fresh clone builds the run's sound set first (offline TTS)
    name = method or rl.method
    res = get_method(name).evaluate_run(run, cfg)
    res.setdefault("label_usage", label_usage_of(run))
    table = Table(
        "intent",
        "success rate",
        title=f"{name} on {res['env']} ({domain} place, {voices} voices), "
        f"{res['episodes']} episodes",
    )
    for k, v in res["per_intent"].items():
        table.add_row(k, f"{v:.1%}")
    table.add_row("[bold]all", f"[bold]{res['success_rate']:.1%}")
    console.print(table)
    try:
        write_json(dest, res)
    except OSError as exc:
        _fail(f"{dest}: results above not saved: {describe_os_error(exc)}")
    console.print(f"wrote {dest}")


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
    force: Annotated[bool, typer.Option(help="start OUT over if other arguments made it")] = False,
) -> None:
    """Fine-tune a trained run with a person's image-sound pairs (Alg. 1)."""
    from difvar.config import FinetuneConfig
    from difvar.experiments.user import goal_sounds_from_key
    from difvar.methods import get_method
    from difvar.methods.finetune import check_finetune_inputs
    from difvar.representation.user_pairs import UserPairsError, load_user_pairs
    from difvar.utils import check_destination, prepare_run_folder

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
    if not pairs.exists():
        _fail(f"--pairs {pairs}: no such folder or CSV file")
    if out.resolve() == run.resolve() or out.resolve() in run.resolve().parents:
        _fail(f"--out {out} is the trained run (--run {run}); fine-tuning writes a new run folder")
    rl = _check_trained_run(run)
    check_destination(out, folder=True)
    check_finetune_inputs(run, rl, cfg)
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
    for f, why in user.warnings:
        console.print(f"[yellow]warning:[/] {f}: {why}")
    console.print(f"{len(user)} user pairs ({int(user.empty.sum())} of nothing) from {pairs}")
    record = {
        "command": "finetune",
        "options": {**cfg.model_dump(mode="json", exclude={"device"}), "skip_bad": skip_bad},
        "inputs": {"run": _input(run, "run folder"), "pairs": _input(pairs, "pairs")},
    }
    record["inputs"]["run"]["sha256"] = _run_hash(run)
    if prepare_run_folder(out, record, force=force) == "resume":
        console.print(f"{out}: same arguments as before; continuing it")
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
    from difvar.config import CollectConfig
    from difvar.experiments.user import collect_user_pairs, key_path
    from difvar.utils import check_destination

    _check_env(env)
    _check_sounds(sounds)
    CollectConfig(env=env, n=labels, domain=domain, seed=seed)  # type: ignore[arg-type]
    check_destination(out, folder=True)
    if out.is_dir() and any(out.iterdir()) and not key_path(out).is_file():
        _fail(f"{out}: holds other files; choose a new or empty --out (it would be replaced)")

    folder = collect_user_pairs(
        env, out, labels, domain=domain, sounds=sounds, seed=seed, negatives=negatives
    )
    console.print(f"[green]wrote[/] {labels} pairs to {folder} (simulator key: {key_path(folder)})")


@app.command()
def serve(
    run: Annotated[Path, typer.Option(help="trained run folder (e.g. checkpoints/row-wordset)")],
    host: Annotated[
        str, typer.Option(help="address to listen on (0.0.0.0: the whole network)")
    ] = "127.0.0.1",
    port: int = 8000,
    pairs: Annotated[
        Path | None, typer.Option(help="pairs folder (default: data/pairs/<run name>)")
    ] = None,
    state: Annotated[
        Path | None, typer.Option(help="jobs and fine-tuned runs (default: data/serve/<run name>)")
    ] = None,
) -> None:
    """Web app to teach, fine-tune and try the robot in a browser, and the robot's HTTP API."""
    from difvar.serve.app import ServeSetupError
    from difvar.serve.app import serve as run_server
    from difvar.utils import data_dir

    name = run.resolve().name
    try:
        run_server(
            run,
            host,
            port,
            pairs or data_dir() / "pairs" / name,
            state or data_dir() / "serve" / name,
        )
    except ServeSetupError as exc:
        _fail(str(exc))


@app.command()
def demo(
    out: Path = Path("runs/demo"),
    pairs: int = 12_000,
    rep_epochs: int = 10,
    rl_steps: int = 150_000,
    n_envs: int = 8,
) -> None:
    """The main job: sounds -> pairs -> Dif-VAR -> PPO -> success on unseen speakers."""
    from difvar.pipeline import DemoBudget, run_demo
    from difvar.utils import check_destination

    for option, value, low in (
        ("--pairs", pairs, 1),
        ("--rep-epochs", rep_epochs, 1),
        ("--rl-steps", rl_steps, 1),
        ("--n-envs", n_envs, 1),
    ):
        if value < low:
            _fail(f"{option}: must be >= {low} (got {value})")
    check_destination(out, folder=True)

    run_demo(out, DemoBudget(pairs=pairs, rep_epochs=rep_epochs, rl_steps=rl_steps, n_envs=n_envs))


def _same_config(folder: Path, cfg: Any, ignore: tuple[str, ...] = ()) -> bool:
    """Whether ``folder/config.yaml`` holds ``cfg`` (fields in ``ignore`` and ``device`` aside)."""
    from difvar.config import load_config

    try:
        old = load_config(type(cfg), folder / "config.yaml")
    except ValueError:
        return False
    skip = {"device", *ignore}
    return old.model_dump(mode="json", exclude=skip) == cfg.model_dump(mode="json", exclude=skip)


def _run_hash(run: Path) -> str:
    """A trained run's identity: the hash of its policies and its rep.pt (not its eval files)."""
    import hashlib

    from difvar.utils import file_sha256

    h = hashlib.sha256()
    for f in [*_policy_files(run), run / "rep.pt"]:
        if f.is_file():
            h.update(file_sha256(f).encode())
    return h.hexdigest()


_mount()

if __name__ == "__main__":  # pragma: no cover
    app()
