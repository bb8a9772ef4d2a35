"""``difvar sounds ...``: list, build, import, check and show sound sets.

Names (a set, a dataset, a fit policy) are choices the parser checks and ``--help`` lists;
errors are one line and exit status 2 (:class:`difvar.options.OneLineErrors`).
"""

from __future__ import annotations

from pathlib import Path
from typing import Annotated, Any, Literal

import typer
from rich.console import Console
from rich.table import Table

from difvar.audio.convert import FIT_POLICIES
from difvar.audio.corpora import CORPORA, SoundSetName
from difvar.audio.readers import DATASETS
from difvar.options import OneLineErrors, config_option, fail, guard_commands, one_of

app = typer.Typer(
    cls=OneLineErrors, no_args_is_help=True, help="Sound corpora: build, import, check, show."
)
console = Console(soft_wrap=True)  # long paths stay on one line (grep-able)
MAX_LISTED_PROBLEMS = 50
Dataset = Literal[DATASETS]  # type: ignore[valid-type]
FitPolicy = Literal[FIT_POLICIES]  # type: ignore[valid-type]


def sound_set_option(model: type, help: str = "sound set (default: the env's own)") -> Any:
    """The ``--sounds SET`` option of a command building ``model`` (a config with a ``sounds``
    field): no default (the world's own), the sets listed in its help."""
    return config_option(
        model, "sounds", default=None, help=one_of(help, SoundSetName), metavar="SET"
    )


def _print_counts(path: Path, what: str) -> None:
    from difvar.utils import read_json

    info = read_json(path / "corpus.json")
    console.print(
        f"[green]{what}[/] {info['name']} in {path}: {info['clips']} clips, "
        f"{info['build_seconds']} s"
    )
    for split in ("train", "unseen"):
        s = info[split]
        real = f", {s['real_clips']} real" if s.get("real_clips") else ""
        console.print(f"  {split}: {s['clips']} clips, {s['speakers']} speakers{real}")
    for w in info.get("warnings", []):
        console.print(f"  [yellow]warning:[/] {w}")
    for key in ("soundfonts_missing", "real_sources_missing"):
        for m in info.get(key, []):
            console.print(f"  [yellow]not used:[/] {m['path']} (install: {m['install']})")
    if info.get("rejected_notes"):
        console.print(
            f"  [yellow]{info['rejected_notes']} notes rejected by the pitch check[/] "
            "(listed in corpus.json: 'rejected')"
        )


@app.command("list")
def sounds_list() -> None:
    """The built-in sound sets, their intents (environment order) and whether they are built."""
    from difvar.audio import corpus_dir

    table = Table("set", "kind", "intents", "built")
    for name, spec in CORPORA.items():
        built = (corpus_dir(name) / "manifest.csv").is_file()
        table.add_row(name, spec.kind, ", ".join(spec.intents), "yes" if built else "-")
    console.print(table)


@app.command("build")
def sounds_build(
    name: Annotated[
        SoundSetName,
        typer.Argument(help=one_of("sound set (see `difvar sounds list`)", CORPORA), metavar="SET"),
    ],
    out: Annotated[
        Path | None, typer.Option(help="target folder (default data/sounds/NAME)")
    ] = None,
    n_espeak: Annotated[
        int | None, typer.Option(help="speech: espeak-ng persons (default: the set's)")
    ] = None,
    takes: Annotated[
        int | None, typer.Option(help="speech / notes: takes per speaker and intent")
    ] = None,
    neural_takes: Annotated[
        int | None,
        typer.Option(
            help="speech: takes per intent by each neural voice (Piper joe, hibari heart; "
            "models inside their packages); 0 = none (the default)"
        ),
    ] = None,
    n_programs: Annotated[
        int | None, typer.Option(help="notes: GM programs per soundfont (max 112)")
    ] = None,
    n_families: Annotated[
        int | None, typer.Option(help="ambient: generator families per intent")
    ] = None,
    clips_per_family: Annotated[int | None, typer.Option(help="ambient: clips per family")] = None,
    real_takes: Annotated[
        int | None, typer.Option(help="ambient: clips per real recording")
    ] = None,
    seed: int = 0,
    jobs: Annotated[int, typer.Option(help="worker processes")] = 2,
) -> None:
    """Generate a sound set offline: clips, manifest.csv, features and corpus.json.

    Size options apply to the kinds named in their help; a mix passes them on to the sets it
    is made from (built next to it when missing).
    """
    from difvar.audio import build_corpus

    if neural_takes is not None and neural_takes < 0:
        fail(f"--neural-takes must be >= 0 (0 leaves the neural voices out), got {neural_takes}")
    size = {
        "n_espeak": n_espeak,
        "takes": takes,
        "neural_takes": neural_takes,
        "n_programs": n_programs,
        "n_families": n_families,
        "clips_per_family": clips_per_family,
        "real_takes": real_takes,
    }
    try:
        path = build_corpus(name, out, seed=seed, jobs=jobs, **size)
    except (TypeError, FileNotFoundError, RuntimeError) as exc:
        fail(str(exc))
    _print_counts(path, "built")


@app.command("import")
def sounds_import(
    dataset: Annotated[Dataset, typer.Argument(help="the dataset's kind")],
    path: Annotated[Path, typer.Argument(help="the downloaded dataset's folder")],
    out: Annotated[
        Path | None, typer.Option(help="target folder (default data/sounds/DATASET-real)")
    ] = None,
    copy: Annotated[
        bool,
        typer.Option(
            help="convert clips into the set folder (16 kHz mono, fitted to the window); "
            "--no-copy writes absolute paths into PATH instead"
        ),
    ] = True,
    intents: Annotated[
        str | None,
        typer.Option(help="comma-separated intents to keep, in env order (default: the paper's)"),
    ] = None,
    all_intents: Annotated[bool, typer.Option(help="keep every class of the dataset")] = False,
    unseen_folds: Annotated[
        str | None, typer.Option(help="us8k / esc50: comma-separated folds -> unseen (10 / 5)")
    ] = None,
    fit: Annotated[FitPolicy | None, typer.Option(help="what to do with long clips")] = None,
    split: Annotated[
        Literal["train", "unseen"] | None,
        typer.Option(help="nsynth: the split of one folder whose name does not say it"),
    ] = None,
    jobs: int = 2,
) -> None:
    """Read a public dataset from disk into a set, keeping its own train / held-out split.

    \b
    PATH is the dataset's folder exactly as distributed:
      fsc     data/{train,valid,test}_data.csv (path,speakerId,transcription,action,object,
              location) + wavs/; valid + test -> unseen
      gsc     one folder per word (<word>/<speaker>_nohash_<k>.wav) + validation_list.txt +
              testing_list.txt; listed files -> unseen
      nsynth  nsynth-{train,valid,test}/ each with examples.json + audio/<note_str>.wav, or
              one such folder (--split if its name does not say which); valid + test -> unseen
      us8k    metadata/UrbanSound8K.csv + audio/fold1..fold10/; --unseen-folds (10) -> unseen
      esc50   meta/esc50.csv + audio/<fold>-<src>-<take>-<target>.wav; --unseen-folds (5)
    US8K / ESC-50: a source recording is the speaker; a source with any clip in an unseen
    fold is unseen as a whole.
    """
    from difvar.audio.readers import DatasetLayoutError, import_dataset
    from difvar.utils import read_json

    try:
        folds = tuple(int(f) for f in unseen_folds.split(",")) if unseen_folds else None
    except ValueError:
        fail(f"--unseen-folds must be comma-separated numbers, got {unseen_folds!r}")
    keep = tuple(i.strip() for i in intents.split(",") if i.strip()) if intents else None
    try:
        target = import_dataset(
            dataset,
            path,
            out,
            copy=copy,
            intents=keep,
            all_intents=all_intents,
            unseen_folds=folds,
            policy=fit,  # type: ignore[arg-type]
            split=split,
            jobs=jobs,
        )
    except DatasetLayoutError as exc:
        fail(str(exc))
    _print_counts(target, "imported")
    info = read_json(target / "corpus.json")
    if info["other_intent_clips_not_imported"]:
        console.print(
            f"  {info['other_intent_clips_not_imported']} clips of other intents not imported "
            "(use --intents or --all-intents)"
        )
    if info.get("sources_moved_to_unseen"):
        console.print(
            f"  {len(info['sources_moved_to_unseen'])} source recording(s) with clips in train "
            "and unseen folds are all unseen (one source never crosses the split)"
        )
    if info["problems"]:
        console.print(
            f"  [yellow]{info['problems']} files with problems[/] "
            f"(listed in {target / 'problems.csv'}):"
        )
        for p in info["problem_list"][:MAX_LISTED_PROBLEMS]:
            console.print(f"    {p['severity']}: {p['path']}: {p['reason']}")


@app.command("check")
def sounds_check(
    path: Annotated[Path, typer.Argument(help="a set folder, or any folder of sound files")],
    verbose: Annotated[bool, typer.Option(help="also list automatic conversions")] = False,
    jobs: int = 1,
) -> None:
    """List every problem by file; exit 1 if there is any (conversions are not problems)."""
    from difvar.audio.check import CheckReport, check_dir, inspect_clip

    if path.is_file():
        problems, conv = inspect_clip(path)
        report = CheckReport(path)
        report.clips, report.problems = 1, problems
        if conv:
            report.conversions.append((str(path), conv))
    elif not path.exists():
        fail(
            f"{path}: no such file or folder; give a sound file, a set folder or a folder of sounds"
        )
    else:
        report = check_dir(path, jobs=jobs)
    for p in report.problems:
        colour = "red" if p.severity == "error" else "yellow"
        console.print(f"[{colour}]{p.severity}[/]: {p.path}: {p.reason}")
    if verbose:
        for f, conv in report.conversions:
            console.print(f"converted: {f}: {conv}")
    console.print(
        f"{report.clips} clips checked: {len(report.errors)} errors, "
        f"{len(report.warnings)} warnings, {len(report.conversions)} converted automatically"
    )
    if not report.ok:
        raise typer.Exit(1)


@app.command("show")
def sounds_show(
    name: Annotated[str, typer.Argument(help="a built set's name, or a set folder")],
    out: Annotated[Path, typer.Option(help="PNG file to write")] = Path("sounds.png"),
    per_cell: Annotated[int, typer.Option(help="clips per intent and split")] = 3,
    seed: int = 0,
) -> None:
    """Draw log-mel spectrograms: a few clips per intent (rows) for train and unseen."""
    from difvar.audio import corpus_dir
    from difvar.audio.show import show_set

    root = Path(name) if Path(name).is_dir() else corpus_dir(name)
    if not (root / "manifest.csv").is_file():
        fail(f"{root}: no manifest.csv; build it first (`difvar sounds build {name}`)")
    png = show_set(root, out, per_cell=per_cell, seed=seed)
    console.print(f"[green]wrote[/] {png}")


guard_commands(app)  # one-line errors also when this group is used without `difvar`
