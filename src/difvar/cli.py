"""The ``difvar`` command line (Typer).

Every option that sets a config field is made from that field (:func:`difvar.options.config_option`):
its default, its help and, for names (``--env``, ``--method``, ``--sounds``, ``--reward``,
``--domain``, ...), its choices, which ``--help`` lists. Every command checks its inputs and
destinations before any work, and a user error ends in one line (what, which file or option,
what to do) with exit status 2, never a traceback (set ``DIFVAR_DEBUG=1`` to see one). Run
folders record what made them (``made-by.json``): the same arguments resume, other ones are
refused unless ``--force`` (:mod:`difvar.cli_checks`).
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Annotated

import typer
from rich.console import Console
from rich.table import Table

from difvar.audio.cli import sound_set_option
from difvar.audio.corpora import SoundSetName
from difvar.cli_checks import check_trained_run, input_record, run_hash, same_config
from difvar.config import (
    CURRICULUM_ENVS,
    FEATURE_EXTRACTORS,
    CollectConfig,
    DemoBudget,
    Domain,
    EnvName,
    EvalConfig,
    Extractor,
    FinetuneConfig,
    GoalSamplingKind,
    ImageFeatures,
    MethodName,
    Norm,
    PPOConfig,
    RepBranches,
    RepModelConfig,
    RepTrainConfig,
    RewardKind,
    RLConfig,
    StartCurriculumConfig,
    Voices,
    check_policy_kept,
)
from difvar.envs.options import check_world, env_option_flag, world_options
from difvar.options import OneLineErrors, config_option, fail, guard_commands

NEEDS_REP = ("difvar-flat", "difvar-hier", "var")  # methods trained on a representation

app = typer.Typer(
    cls=OneLineErrors,
    add_completion=False,
    no_args_is_help=True,
    help="Dif-VAR: teach a robot to follow spoken commands.",
)
console = Console()
Force = Annotated[bool, typer.Option(help="start OUT over if other arguments made it")]


def _mount() -> None:
    """Sub-command groups live beside the code they drive."""
    from difvar.audio.cli import app as sounds_app
    from difvar.envs.cli import render
    from difvar.experiments.cli import app as experiment_app
    from difvar.experiments.cli import collect_user_pairs_cmd
    from difvar.serve.cli import serve

    app.add_typer(sounds_app, name="sounds", help="Sound corpora: build, import, check, show.")
    app.add_typer(
        experiment_app, name="experiment", help="The paper's experiments (tables, figures)."
    )
    app.command()(render)
    app.command()(serve)
    app.command("collect-user-pairs")(collect_user_pairs_cmd)
    for typer_app in (app, sounds_app, experiment_app):
        guard_commands(typer_app)


os.environ.setdefault("OMP_NUM_THREADS", "1")


@app.command()
def collect(
    out: Annotated[Path, typer.Option(help="pairs file (.h5)")],
    env: EnvName = config_option(CollectConfig, "env"),
    sounds: SoundSetName | None = sound_set_option(CollectConfig),
    n: int = config_option(CollectConfig, "n"),
    domain: Domain = config_option(CollectConfig, "domain"),
    seed: int = config_option(CollectConfig, "seed"),
    image_size: int = config_option(CollectConfig, "image_size"),
    near_miss: float = config_option(CollectConfig, "near_miss"),
    word_bins: int = config_option(CollectConfig, "word_bins"),
    env_option: list[str] | None = env_option_flag(
        "aligned_start=true (row-real, desk); train-rl must get the same"
    ),
    force: Annotated[bool, typer.Option(help="replace an existing pairs file")] = False,
) -> None:
    """Collect (image, sound, intent) pairs with the env's exploration policy."""
    import json

    from difvar.pipeline import collect as do_collect
    from difvar.pipeline import default_sounds, takes_near_miss
    from difvar.representation import load_pairs
    from difvar.representation.pairs import pairs_differences
    from difvar.utils import check_destination

    sounds = sounds or default_sounds(env)
    env_kwargs = world_options(env, env_option or [])
    check_world(env, sounds, env_kwargs)
    cfg = CollectConfig(
        env=env,
        sounds=sounds,
        n=n,
        domain=domain,
        seed=seed,
        image_size=image_size,
        near_miss=near_miss,
        word_bins=word_bins,
        env_kwargs=env_kwargs,
    )
    if near_miss > 0 and not takes_near_miss(env):
        fail(f"--near-miss {near_miss}: {env} draws no near-miss views; only row-real does")
    check_destination(out, folder=False, what="pairs")
    if out.is_file() and not force:
        want = {"env_name": env, "sounds": sounds, "domain": domain, "seed": seed, "n": n}
        want |= {"image_size": image_size, "near_miss": near_miss, "word_bins": word_bins}
        want["env_option"] = json.dumps(env_kwargs, sort_keys=True)
        try:
            diffs = pairs_differences(out, want)
        except ValueError:
            fail(f"{out}: exists and is not a readable pairs file; pass --force to replace it")
        if diffs:
            fail(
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
    epochs: int = config_option(RepTrainConfig, "epochs"),
    batch_size: int = config_option(RepTrainConfig, "batch_size"),
    lr: float = config_option(RepTrainConfig, "lr"),
    temperature: float = config_option(RepTrainConfig, "temperature"),
    norm: Norm = config_option(RepModelConfig, "norm"),
    sounds: SoundSetName | None = sound_set_option(
        CollectConfig, "sound set for the unseen-speaker metric"
    ),
    seed: int = config_option(RepTrainConfig, "seed"),
    device: str = config_option(RepTrainConfig, "device"),
    force: Force = False,
    proxy_steps: int = config_option(RepTrainConfig, "proxy_steps"),
    sound_augment: float = config_option(RepTrainConfig, "sound_augment"),
    sound_branch_dropout: float = config_option(RepTrainConfig, "sound_branch_dropout"),
    init: Annotated[
        Path | None,
        typer.Option(
            help="start from this Dif-VAR's weights (a folder from `difvar train-rep` or a "
            "run folder) instead of a fresh network, e.g. to go on with new pairs"
        ),
    ] = None,
    train_branches: RepBranches = config_option(RepTrainConfig, "train_branches"),
) -> None:
    """Train Dif-VAR (SupCon + BCE); resumes from OUT/last.pt."""
    from difvar.pipeline import train_rep as do_train
    from difvar.representation.pairs import pairs_info
    from difvar.representation.train import load_representation, rep_file
    from difvar.utils import prepare_run_folder

    start = None
    if train_branches == "sound" and init is None:
        fail(
            "--train-branches sound keeps a trained Dif-VAR's image branch: pass --init with "
            "its folder (a train-rep folder or a run folder)"
        )
    if init is not None:
        try:
            start = load_representation(rep_file(init), "cpu")
        except (FileNotFoundError, ValueError) as exc:
            fail(f"--init: {exc}")
        if start.cfg.norm != norm:
            fail(f"--init {init} has norm {start.cfg.norm!r}; pass --norm {start.cfg.norm}")

    cfg = RepTrainConfig(
        model=start.cfg if start is not None else RepModelConfig(norm=norm),
        epochs=epochs,
        batch_size=batch_size,
        lr=lr,
        temperature=temperature,
        seed=seed,
        device=device,
        proxy_steps=proxy_steps,
        sound_augment=sound_augment,
        sound_branch_dropout=sound_branch_dropout,
        train_branches=train_branches,
    )
    info = pairs_info(pairs)
    if sounds and info.get("sounds") and info["sounds"] != sounds:
        fail(
            f"--sounds {sounds} but {pairs} holds pairs of the sound set {info['sounds']}; "
            f"pass --sounds {info['sounds']} or collect pairs with --sounds {sounds}"
        )
    record = {
        "command": "train-rep",
        "options": {**cfg.model_dump(mode="json", exclude={"device"}), "sounds": sounds},
        "inputs": {"pairs": input_record(pairs, "pairs file")}
        | ({"init": input_record(rep_file(init), "Dif-VAR")} if init is not None else {}),
    }

    def legacy(folder: Path) -> bool:
        return same_config(folder, cfg, ("num_threads",))

    defaults = RepTrainConfig().model_dump(mode="json", exclude={"device"})
    status = prepare_run_folder(out, record, force=force, legacy_match=legacy, defaults=defaults)
    if status == "resume":
        console.print(f"{out}: same arguments as before; continuing it")
    metrics = do_train(pairs, out, cfg, sounds, init=start)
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
    env: EnvName = config_option(RLConfig, "env"),
    sounds: SoundSetName | None = sound_set_option(RLConfig),
    method: MethodName = config_option(RLConfig, "method"),
    steps: int = config_option(RLConfig, "steps"),
    n_envs: int = config_option(RLConfig, "n_envs"),
    reward: RewardKind = config_option(RLConfig, "reward"),
    seed: int = config_option(RLConfig, "seed"),
    device: str = config_option(RLConfig, "device"),
    checkpoint_every: int | None = config_option(RLConfig, "checkpoint_every"),
    goal_sampling: GoalSamplingKind = config_option(RLConfig, "goal_sampling"),
    goal_augment: float = config_option(RLConfig, "goal_augment"),
    start_curriculum: float = config_option(
        StartCurriculumConfig,
        "share",
        help="share of training episodes that start along the solver's path of the goal's own "
        "task, as far out as each goal's success allows (difvar.rl.curriculum; desk); 0 = off",
    ),
    curriculum_frontier: float = config_option(StartCurriculumConfig, "frontier"),
    extractor: Extractor = config_option(PPOConfig, "extractor"),
    scale_embeddings: bool = config_option(PPOConfig, "scale_embeddings"),
    image_features: ImageFeatures = config_option(PPOConfig, "image_features"),
    frame_stack: int = config_option(PPOConfig, "frame_stack"),
    action_memory: int = config_option(PPOConfig, "action_memory"),
    self_imitation: float = config_option(PPOConfig, "self_imitation"),
    ent_coef_final: float | None = config_option(PPOConfig, "ent_coef_final"),
    ent_anneal_start: int = config_option(PPOConfig, "ent_anneal_start"),
    ent_anneal_end: int = config_option(PPOConfig, "ent_anneal_end"),
    gamma: float = config_option(PPOConfig, "gamma"),
    gae_lambda: float = config_option(PPOConfig, "gae_lambda"),
    env_option: list[str] | None = env_option_flag(
        "start_path_remaining=100 (desk), visit_memory=true (home)"
    ),
    force: Force = False,
) -> None:
    """Train PPO with the intrinsic reward; resumes from OUT/checkpoints."""
    from difvar.audio import ensure_corpus
    from difvar.methods import get_method
    from difvar.pipeline import default_sounds
    from difvar.representation.train import REP_FILE, rep_file
    from difvar.utils import file_sha256, prepare_run_folder

    if rep is None and method in NEEDS_REP:
        fail(f"--method {method} needs --rep: a folder from `difvar train-rep`")
    reads_h = " or ".join(FEATURE_EXTRACTORS)
    if frame_stack > 1 and extractor not in FEATURE_EXTRACTORS:
        fail(f"--frame-stack {frame_stack} needs --extractor {reads_h} (it stacks h^I)")
    if image_features != "hidden" and extractor not in FEATURE_EXTRACTORS:
        fail(f"--image-features {image_features} needs --extractor {reads_h} (what it reads)")
    if ent_coef_final is not None and ent_anneal_end <= ent_anneal_start:
        fail(
            f"--ent-coef-final needs --ent-anneal-end (now {ent_anneal_end}) after "
            f"--ent-anneal-start (now {ent_anneal_start}): the env steps of the annealing"
        )
    if start_curriculum > 0 and env not in CURRICULUM_ENVS:
        fail(
            f"--start-curriculum needs a world whose starts follow a solver's path "
            f"(--env {' or '.join(CURRICULUM_ENVS)}), not --env {env}"
        )
    sounds = sounds or default_sounds(env)
    env_kwargs = world_options(env, env_option or [])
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
        goal_sampling=goal_sampling,
        goal_augment=goal_augment,
        start_curriculum=StartCurriculumConfig(
            share=start_curriculum, frontier=curriculum_frontier
        ),
        ppo=PPOConfig(
            extractor=extractor,
            scale_embeddings=scale_embeddings,
            image_features=image_features,
            frame_stack=frame_stack,
            action_memory=action_memory,
            self_imitation=self_imitation,
            ent_coef_final=ent_coef_final,
            ent_anneal_start=ent_anneal_start,
            ent_anneal_end=ent_anneal_end,
            gamma=gamma,
            gae_lambda=gae_lambda,
        ),
        env_kwargs=env_kwargs,
    )
    get_method(method).check_config(cfg)  # before any file is written
    inputs = {}
    if rep is not None:
        inputs["rep"] = input_record(rep, "representation (a folder from `difvar train-rep`)")
        if out.resolve() == rep.resolve() or out.resolve() in rep.resolve().parents:
            fail(f"--out {out} would overwrite the --rep input; choose another --out")
        if rep_file(rep).suffix == ".pt":
            from difvar.rl.train import rep_mismatches

            bad = rep_mismatches(rep, cfg)
            if bad:
                fail(f"--rep {rep} does not fit this run: {'; '.join(bad)}")
    record = {
        "command": "train-rl",
        "options": cfg.model_dump(mode="json", exclude={"device"}),
        "inputs": inputs,
    }

    def legacy(folder: Path) -> bool:  # a run from before made-by.json: same config and rep.pt
        rep_pt = None if rep is None else rep_file(rep)
        same_rep = (
            rep_pt is None
            or not (folder / REP_FILE).is_file()
            or (rep_pt.is_file() and file_sha256(rep_pt) == file_sha256(folder / REP_FILE))
        )
        ignore = ("steps", "checkpoint_every")  # a larger budget continues; checkpoints: no effect
        return same_rep and same_config(folder, cfg.model_copy(update={"method": method}), ignore)

    ensure_corpus(sounds)
    check_world(env, sounds, env_kwargs)
    status = prepare_run_folder(
        out,
        record,
        force=force,
        resumable=("steps", "checkpoint_every"),
        legacy_match=legacy,
        defaults=RLConfig().model_dump(mode="json", exclude={"device"}),
    )
    if status == "resume":
        console.print(f"{out}: same arguments as before; continuing it up to {steps} steps")
    info = get_method(method).train(cfg, out, rep=rep)
    console.print(
        f"[green]trained[/] {info['steps']} steps in {info['wall_seconds']} s ({info.get('steps_per_second')} steps/s); run: {out}"
    )


@app.command()
def evaluate(
    run: Annotated[Path, typer.Option(help="run folder from `difvar train-rl`")],
    domain: Domain = config_option(EvalConfig, "domain"),
    voices: Voices = config_option(EvalConfig, "voices"),
    episodes_per_intent: int = config_option(EvalConfig, "episodes_per_intent"),
    seeds: int = config_option(EvalConfig, "seeds"),
    method: MethodName | None = typer.Option(None, help="default: the run's method"),
    stochastic: Annotated[
        bool, typer.Option(help="sample actions instead of the policy's mode")
    ] = False,
    mask_failed_actions: bool = config_option(EvalConfig, "mask_failed_actions"),
    mask_tried_actions: bool = config_option(EvalConfig, "mask_tried_actions"),
    revisit_tolerance: float = config_option(EvalConfig, "revisit_tolerance"),
) -> None:
    """Success rate per intent; writes RUN/eval-<domain>[-train-voices][-masked][-tried].json."""
    from difvar.audio import ensure_corpus
    from difvar.methods import get_method
    from difvar.methods.base import eval_cfg_file_name, label_usage_of
    from difvar.utils import check_destination, describe_os_error, write_json

    for flag, on in (
        ("--mask-failed-actions", mask_failed_actions),
        ("--mask-tried-actions", mask_tried_actions),
    ):
        if stochastic and on:
            fail(f"{flag} masks greedy actions: drop --stochastic or it")
    cfg = EvalConfig(
        domain=domain,
        voices=voices,
        episodes_per_intent=episodes_per_intent,
        seeds=seeds,
        deterministic=not stochastic,
        mask_failed_actions=mask_failed_actions,
        mask_tried_actions=mask_tried_actions,
        revisit_tolerance=revisit_tolerance,
    )
    rl = check_trained_run(run)
    dest = run / eval_cfg_file_name(cfg)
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
        fail(f"{dest}: results above not saved: {describe_os_error(exc)}")
    console.print(f"wrote {dest}")


@app.command()
def finetune(
    run: Annotated[Path, typer.Option(help="trained run folder")],
    pairs: Annotated[
        Path, typer.Option(help="folder of NAME.png + NAME.wav, or a CSV image,sound")
    ],
    out: Annotated[Path, typer.Option(help="new run folder")],
    old_pairs: int = config_option(FinetuneConfig, "old_pairs"),
    rl_steps: int = config_option(FinetuneConfig, "rl_steps"),
    rep_epochs: int = config_option(FinetuneConfig, "rep_epochs"),
    domain: Domain = config_option(FinetuneConfig, "domain"),
    reward: RewardKind | None = config_option(FinetuneConfig, "reward"),
    rl_lr: float = config_option(FinetuneConfig, "rl_learning_rate", "--rl-lr"),
    sound_augment: float = config_option(FinetuneConfig, "sound_augment"),
    image_augment: float = config_option(FinetuneConfig, "image_augment"),
    rl_target_kl: float | None = config_option(FinetuneConfig, "rl_target_kl"),
    train_branches: RepBranches = config_option(FinetuneConfig, "train_branches"),
    skip_bad: Annotated[
        bool, typer.Option(help="leave out unusable files (listed) instead of stopping")
    ] = False,
    seed: int = config_option(FinetuneConfig, "seed"),
    force: Force = False,
) -> None:
    """Fine-tune a trained run with a person's image-sound pairs (Alg. 1)."""
    from difvar.audio.words import run_hearing_lm
    from difvar.experiments.user import goal_sounds_from_key
    from difvar.methods import get_method
    from difvar.methods.finetune import check_finetune_inputs
    from difvar.representation.user_pairs import UserPairsError, load_user_pairs
    from difvar.utils import check_destination, prepare_run_folder

    try:
        check_policy_kept(rl_steps, train_branches)
    except ValueError:
        fail(
            "--rl-steps 0 keeps the trained policy, which reads the image branch: pass "
            "--train-branches sound (a new voice or wording in a known place) or give RL steps"
        )
    cfg = FinetuneConfig(
        old_pairs=old_pairs,
        rl_steps=rl_steps,
        rep_epochs=rep_epochs,
        sound_augment=sound_augment,
        image_augment=image_augment,
        domain=domain,
        reward=reward,
        rl_learning_rate=rl_lr,
        rl_target_kl=rl_target_kl,
        train_branches=train_branches,
        seed=seed,
    )
    if not pairs.exists():
        fail(f"--pairs {pairs}: no such folder or CSV file")
    if out.resolve() == run.resolve() or out.resolve() in run.resolve().parents:
        fail(f"--out {out} is the trained run (--run {run}); fine-tuning writes a new run folder")
    rl = check_trained_run(run)
    check_destination(out, folder=True)
    try:
        get_method(rl.method).check_finetune(cfg)
    except ValueError as exc:
        fail(str(exc))
    check_finetune_inputs(run, rl, cfg)
    try:
        lm = run_hearing_lm(rl.sounds, rl.word_bins, rl.word_lm)
        user = load_user_pairs(
            pairs, rl.image_size, skip_bad=skip_bad, word_bins=rl.word_bins, lm=lm
        )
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
        "inputs": {"run": input_record(run, "run folder"), "pairs": input_record(pairs, "pairs")},
    }
    record["inputs"]["run"]["sha256"] = run_hash(run)
    defaults = FinetuneConfig().model_dump(mode="json", exclude={"device"})
    if prepare_run_folder(out, record, force=force, defaults=defaults) == "resume":
        console.print(f"{out}: same arguments as before; continuing it")
    goals = goal_sounds_from_key(pairs, user.names, user.sounds) if pairs.is_dir() else None
    info = get_method(rl.method).finetune(run, user, out, cfg, goal_sounds=goals)
    what = f"{info['steps']} RL steps" if cfg.rl_steps else "the sound branch; the policy kept"
    console.print(
        f"[green]fine-tuned[/] into {out}: {what}, labels used {info['label_usage']['total']}"
    )


@app.command("keep-policy")
def keep_policy_cmd(
    run: Annotated[Path, typer.Option(help="trained run folder (Ours (F)); its policy is kept")],
    rep: Annotated[
        Path,
        typer.Option(
            help="a Dif-VAR trained from the run's with `train-rep --train-branches sound`"
        ),
    ],
    out: Annotated[Path, typer.Option(help="new run folder")],
    force: Force = False,
) -> None:
    """A trained robot with a new hearing: its policy, unchanged, beside a Dif-VAR whose sound
    branch was retrained (e.g. to hear the recogniser's words, --word-bins)."""
    from difvar.rl.train import keep_policy, kept_run_config
    from difvar.utils import prepare_run_folder

    rl = check_trained_run(run)
    if rl.method != "difvar-flat":
        fail(f"--run {run}: a {rl.method} run; keep-policy keeps one flat policy (difvar-flat)")
    try:
        kept_run_config(run, rep)
    except (FileNotFoundError, ValueError) as exc:
        fail(f"--rep {rep}: {exc}")
    record = {
        "command": "keep-policy",
        "options": {},
        "inputs": {"run": input_record(run, "run folder"), "rep": input_record(rep, "Dif-VAR")},
    }
    record["inputs"]["run"]["sha256"] = run_hash(run)
    prepare_run_folder(out, record, force=force, defaults={})
    keep_policy(run, rep, out, {"kept_policy_of": str(run), "hearing": str(rep)})
    console.print(f"[green]kept[/] the policy of {run} with the Dif-VAR of {rep} in {out}")


@app.command()
def demo(
    out: Annotated[Path, typer.Option(help="run folder")] = Path("runs/demo"),
    pairs: int = config_option(DemoBudget, "pairs"),
    rep_epochs: int = config_option(DemoBudget, "rep_epochs"),
    rep_threads: int = config_option(DemoBudget, "rep_threads"),
    rl_steps: int = config_option(DemoBudget, "rl_steps"),
    n_envs: int = config_option(DemoBudget, "n_envs"),
) -> None:
    """The main job: sounds -> pairs -> Dif-VAR -> PPO -> success on unseen speakers."""
    from difvar.pipeline import run_demo
    from difvar.utils import check_destination

    budget = DemoBudget(
        pairs=pairs,
        rep_epochs=rep_epochs,
        rep_threads=rep_threads,
        rl_steps=rl_steps,
        n_envs=n_envs,
    )
    check_destination(out, folder=True)
    run_demo(out, budget)


_mount()

if __name__ == "__main__":  # pragma: no cover
    app()
