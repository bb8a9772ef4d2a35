"""Readers for the public datasets of the paper, from a folder the user downloaded.

``import_dataset(kind, PATH)`` writes a set folder like the built-in ones (``manifest.csv``,
features, ``corpus.json``), keeping the dataset's own split: its held-out part (FSC valid+test,
GSC validation+testing lists, NSynth valid+test, the chosen US8K / ESC-50 folds) becomes
``unseen``; the original split or fold is kept in a manifest column.

Layouts (exactly as distributed):

* ``fsc``: ``data/{train,valid,test}_data.csv`` (columns ``path,speakerId,transcription,action,
  object,location``; paths relative to the dataset root) + ``wavs/``.
* ``gsc``: one folder per word + ``validation_list.txt`` / ``testing_list.txt``; the speaker is
  the file-name part before ``_nohash_``.
* ``nsynth``: ``examples.json`` + ``audio/<note_str>.wav`` in ``nsynth-{train,valid,test}/`` (or
  PATH is one of those folders).
* ``us8k``: ``metadata/UrbanSound8K.csv`` + ``audio/fold1..10/``; speaker = source recording.
* ``esc50``: ``meta/esc50.csv`` + ``audio/``; speaker = source recording.

By default (``copy=True``) every clip is converted into the set folder: 16 kHz mono WAV, leading
and trailing silence trimmed, and fitted to the MFCC window (FSC sentences are sped up; notes
keep their onset; environmental clips keep their loudest second); what was done is in the
``converted`` column. With ``copy=False`` the manifest's paths are absolute paths into the
dataset folder and nothing is written there. Files that cannot be used (missing, empty,
corrupt, silent) are never silently dropped: each is listed with its reason in
``problems.csv`` and ``corpus.json``: so are GSC files listed in ``validation_list.txt`` /
``testing_list.txt`` but missing on disk, and clips whose decoded length falls short of their
metadata (US8K ``end - start``, ESC-50's 5 s, NSynth's 4 s: a truncated file).

US8K and ESC-50 have no speakers; a source recording is the speaker, and one source can lie in
several folds (ESC-50's ``4-209698-A-37`` clock alarm and ``5-209698-A-38`` clock tick). After
the intents are chosen, every clip of a source with any clip in an unseen fold goes to
``unseen`` (:func:`group_sources`), so no source is heard on both sides of the split.
"""

from __future__ import annotations

import csv
import json
import time
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass
from pathlib import Path

from difvar.audio.check import Problem
from difvar.audio.convert import (
    FitPolicy,
    audio_info,
    conversion_note,
    fit_to_window,
    slug,
    staged_dir,
    trim_silence,
    window_seconds,
    write_clip,
)
from difvar.audio.corpora import build_features, corpus_summary
from difvar.audio.features import DEFAULT_MFCC, AudioError, load_audio
from difvar.audio.manifest import Clip, write_manifest
from difvar.audio.phrases import FSC_INTENTS
from difvar.config import MFCCConfig
from difvar.utils import PathLike, data_dir, write_json, write_text_atomic

DATASETS = ("fsc", "gsc", "nsynth", "us8k", "esc50")
DEFAULT_POLICY: dict[str, FitPolicy] = {
    "fsc": "fit",
    "gsc": "crop-loudest",
    "nsynth": "crop-start",
    "us8k": "crop-loudest",
    "esc50": "crop-loudest",
}
# The paper's intents of each dataset, in environment order.
DEFAULT_INTENTS: dict[str, tuple[str, ...]] = {
    "fsc": FSC_INTENTS,
    "gsc": ("zero", "one", "two", "three"),
    "nsynth": ("C4", "D4", "E4", "F4"),
    "us8k": ("dog bark", "jackhammer"),
    "esc50": ("clock alarm",),
}
DEFAULT_UNSEEN_FOLDS = {"us8k": (10,), "esc50": (5,)}
FSC_SPLITS = {"train": "train", "valid": "unseen", "test": "unseen"}
NSYNTH_SPLITS = {"nsynth-train": "train", "nsynth-valid": "unseen", "nsynth-test": "unseen"}
NOTE_NAMES = ("C", "C#", "D", "D#", "E", "F", "F#", "G", "G#", "A", "A#", "B")
IMPORT_CHUNK = 32
ESC50_SECONDS = 5.0  # every ESC-50 clip
NSYNTH_SECONDS = 4.0  # every NSynth note
SHORT_TOLERANCE_SECONDS = 0.05  # decoded clips this much shorter than their metadata: reported


class DatasetLayoutError(ValueError):
    """The folder is not laid out as the dataset is distributed; says what is missing."""


@dataclass(frozen=True)
class Record:
    """One clip of a dataset before conversion."""

    source: str
    intent: str
    speaker: str
    split: str
    stem: str
    extra: dict[str, str]


def note_name(midi: int) -> str:
    """MIDI note number -> scientific pitch name (60 -> ``"C4"``)."""
    return f"{NOTE_NAMES[midi % 12]}{midi // 12 - 1}"


def _need(path: Path, what: str, kind: str) -> Path:
    if not path.exists():
        raise DatasetLayoutError(
            f"{path}: not found; a {kind} folder has {what} (see `difvar sounds import --help`)"
        )
    return path


def _read_csv(path: Path, columns: tuple[str, ...]) -> list[dict[str, str]]:
    with path.open(newline="", encoding="utf-8") as f:
        reader = csv.DictReader(f)
        missing = [c for c in columns if c not in (reader.fieldnames or [])]
        if missing:
            raise DatasetLayoutError(f"{path}: missing column(s) {missing}; expected {columns}")
        return list(reader)


def fsc_intent(action: str, obj: str, location: str, all_intents: bool) -> str | None:
    """The intent of an FSC row: one of the paper's five (else ``None``).

    With ``all_intents``: ``"action object [location]"`` for every row.
    """
    if all_intents:
        return " ".join(x for x in (action, obj, location) if x and x != "none")
    if action in ("activate", "deactivate") and obj in ("lights", "lamp"):
        return f"{action} light"
    if action in ("activate", "deactivate") and obj == "music":
        return f"{action} music"
    if action == "bring" and obj == "shoes":
        return "bring shoes"
    return None


def fsc_records(root: Path, all_intents: bool) -> list[Record]:
    """Records of Fluent Speech Commands (train -> train, valid + test -> unseen)."""
    data = _need(root / "data", "data/{train,valid,test}_data.csv and wavs/", "FSC")
    out = []
    for name, split in FSC_SPLITS.items():
        csv_path = _need(data / f"{name}_data.csv", "data/{train,valid,test}_data.csv", "FSC")
        cols = ("path", "speakerId", "transcription", "action", "object", "location")
        for row in _read_csv(csv_path, cols):
            full = fsc_intent(row["action"], row["object"], row["location"], True)
            paper = fsc_intent(row["action"], row["object"], row["location"], False)
            intent = full if all_intents or paper is None else paper
            out.append(
                Record(
                    str(root / row["path"]),
                    intent,
                    row["speakerId"],
                    split,
                    Path(row["path"]).stem,
                    {"text": row["transcription"], "dataset_split": name},
                )
            )
    return out


def gsc_records(root: Path) -> list[Record]:
    """Records of Google Speech Commands (validation + testing lists -> unseen)."""
    held: dict[str, str] = {}
    listed: dict[str, str] = {}
    for name in ("validation_list.txt", "testing_list.txt"):
        f = _need(root / name, "word folders + validation_list.txt + testing_list.txt", "GSC")
        for line in f.read_text(encoding="utf-8").split():
            held[line.strip()] = name.split("_")[0]
            listed[line.strip()] = name
    out = []
    for word_dir in sorted(d for d in root.iterdir() if d.is_dir() and not d.name.startswith("_")):
        for wav in sorted(word_dir.glob("*.wav")):
            rel = f"{word_dir.name}/{wav.name}"
            split = "unseen" if rel in held else "train"
            speaker = wav.stem.split("_nohash_")[0]
            out.append(
                Record(
                    str(wav),
                    word_dir.name,
                    speaker,
                    split,
                    f"{slug(word_dir.name)}-{wav.stem}",
                    {"dataset_split": held.get(rel, "train"), "text": word_dir.name},
                )
            )
    if not out:
        raise DatasetLayoutError(f"{root}: no word folders with .wav files (GSC layout)")
    for rel in sorted(listed):
        wav = root / rel
        if "/" in rel and not wav.is_file():  # listed but missing: its record fails as a problem
            word, stem = rel.split("/")[0], Path(rel).stem
            out.append(
                Record(
                    str(wav),
                    word,
                    stem.split("_nohash_")[0],
                    "unseen",
                    f"{slug(word)}-{stem}",
                    {"dataset_split": held[rel], "text": word, "listed_in": listed[rel]},
                )
            )
    return out


def nsynth_records(root: Path, split: str | None = None) -> list[Record]:
    """Records of NSynth (nsynth-train -> train, nsynth-valid / nsynth-test -> unseen)."""
    parts = [root / d for d in NSYNTH_SPLITS if (root / d).is_dir()]
    if not parts:
        _need(
            root / "examples.json",
            "examples.json + audio/ (or nsynth-{train,valid,test}/)",
            "NSynth",
        )
        parts = [root]
    out = []
    for part in parts:
        sp = NSYNTH_SPLITS.get(part.name, split)
        if sp is None:
            guess = "unseen" if any(k in part.name for k in ("valid", "test")) else None
            sp = guess or ("train" if "train" in part.name else None)
        if sp is None:
            raise DatasetLayoutError(
                f"{part}: cannot tell the NSynth split from the folder name; name it "
                "nsynth-train / nsynth-valid / nsynth-test, or pass --split train|unseen"
            )
        meta = json.loads(_need(part / "examples.json", "examples.json", "NSynth").read_text())
        for key, ex in sorted(meta.items()):
            out.append(
                Record(
                    str(part / "audio" / f"{ex.get('note_str', key)}.wav"),
                    note_name(int(ex["pitch"])),
                    str(ex["instrument_str"]),
                    sp,
                    str(ex.get("note_str", key)),
                    {
                        "dataset_split": part.name,
                        "midi": str(ex["pitch"]),
                        "velocity": str(ex.get("velocity", "")),
                        "instrument_family": str(ex.get("instrument_family_str", "")),
                        "instrument_source": str(ex.get("instrument_source_str", "")),
                        "expected_seconds": str(NSYNTH_SECONDS),
                    },
                )
            )
    return out


def us8k_records(root: Path, unseen_folds: tuple[int, ...]) -> list[Record]:
    """Records of UrbanSound8K (the ``unseen_folds`` -> unseen); speaker = source recording."""
    meta = _need(
        root / "metadata" / "UrbanSound8K.csv",
        "metadata/UrbanSound8K.csv + audio/fold*/",
        "UrbanSound8K",
    )
    rows = _read_csv(meta, ("slice_file_name", "fsID", "fold", "class"))
    return [
        Record(
            str(root / "audio" / f"fold{r['fold']}" / r["slice_file_name"]),
            r["class"].replace("_", " "),
            f"fs{r['fsID']}",
            "unseen" if int(r["fold"]) in unseen_folds else "train",
            Path(r["slice_file_name"]).stem,
            {"fold": r["fold"], "salience": r.get("salience", ""), **_us8k_seconds(r)},
        )
        for r in rows
    ]


def esc50_records(root: Path, unseen_folds: tuple[int, ...]) -> list[Record]:
    """Records of ESC-50 (the ``unseen_folds`` -> unseen); speaker = source recording."""
    meta = _need(root / "meta" / "esc50.csv", "meta/esc50.csv + audio/", "ESC-50")
    rows = _read_csv(meta, ("filename", "fold", "category", "src_file"))
    return [
        Record(
            str(root / "audio" / r["filename"]),
            r["category"].replace("_", " "),
            f"fs{r['src_file']}",
            "unseen" if int(r["fold"]) in unseen_folds else "train",
            Path(r["filename"]).stem,
            {"fold": r["fold"], "expected_seconds": str(ESC50_SECONDS)},
        )
        for r in rows
    ]


def _us8k_seconds(row: dict[str, str]) -> dict[str, str]:
    try:
        return {"expected_seconds": f"{float(row['end']) - float(row['start']):.3f}"}
    except (KeyError, ValueError):
        return {}


def group_sources(records: list[Record]) -> tuple[list[Record], list[str]]:
    """Put every clip of a source (``speaker``) with any clip in ``unseen`` into ``unseen``.

    Returns the records and the sources that were moved (they had clips on both sides).
    """
    unseen = {r.speaker for r in records if r.split == "unseen"}
    moved = sorted({r.speaker for r in records if r.split == "train" and r.speaker in unseen})
    out = [
        Record(r.source, r.intent, r.speaker, "unseen", r.stem, {**r.extra, "moved": "source"})
        if r.split == "train" and r.speaker in unseen
        else r
        for r in records
    ]
    return out, moved


def _convert(
    args: tuple[list[Record], str, bool, FitPolicy, MFCCConfig],
) -> list[tuple[Clip | None, list[Problem]]]:
    """Decode, check and (if ``copy``) convert a chunk of records."""
    records, out_dir, copy, policy, cfg = args
    out = Path(out_dir)
    sr = cfg.sample_rate
    results: list[tuple[Clip | None, list[Problem]]] = []
    for r in records:
        info = audio_info(r.source)
        try:
            y = load_audio(r.source, sr)
        except AudioError as exc:
            reason = exc.reason
            if "listed_in" in r.extra:
                reason = f"listed in {r.extra['listed_in']} but {reason}"
            results.append((None, [Problem(r.source, "error", reason)]))
            continue
        extra = dict(r.extra)
        extra["orig_seconds"] = f"{info.seconds:.3f}" if info.seconds is not None else ""
        notes = [conversion_note(info, sr)]
        problems = []
        expected = float(extra.pop("expected_seconds", "") or 0.0)
        decoded = len(y) / sr
        if expected and decoded < expected - SHORT_TOLERANCE_SECONDS:
            problems.append(
                Problem(
                    r.source,
                    "warning",
                    f"decoded {decoded:.2f} s but the metadata says {expected:.2f} s "
                    "(truncated file?)",
                )
            )
        if copy:
            trimmed = trim_silence(y)
            if len(trimmed) < len(y):
                notes.append("silence trimmed")
            fitted = fit_to_window(trimmed, sr, window_seconds(cfg), policy)
            notes.append(fitted.action)
            rel = Path("clips") / r.split / slug(r.speaker) / f"{r.stem}.wav"
            write_clip(out / rel, fitted.y, sr)
            path = rel.as_posix()
        else:
            path = str(Path(r.source).resolve())
            seconds = len(trim_silence(y)) / sr
            if seconds > window_seconds(cfg) * 1.5:
                problems.append(
                    Problem(
                        r.source,
                        "warning",
                        f"{seconds:.2f} s of sound; only the first {window_seconds(cfg):.2f} s "
                        "is heard (import with copy to fit it)",
                    )
                )
        extra["converted"] = "; ".join(n for n in notes if n)
        extra["source"] = r.source
        extra["real"] = "1"
        results.append((Clip(path, r.intent, r.speaker, "dataset", r.split, extra), problems))
    return results


def dataset_records(
    kind: str,
    root: Path,
    *,
    all_intents: bool = False,
    unseen_folds: tuple[int, ...] | None = None,
    split: str | None = None,
) -> list[Record]:
    """Every record of a dataset folder (before intent filtering)."""
    if kind == "fsc":
        return fsc_records(root, all_intents)
    if kind == "gsc":
        return gsc_records(root)
    if kind == "nsynth":
        return nsynth_records(root, split)
    if kind == "us8k":
        return us8k_records(root, unseen_folds or DEFAULT_UNSEEN_FOLDS["us8k"])
    if kind == "esc50":
        return esc50_records(root, unseen_folds or DEFAULT_UNSEEN_FOLDS["esc50"])
    raise ValueError(f"unknown dataset {kind!r}; known: {DATASETS}")


def import_dataset(
    kind: str,
    root: PathLike,
    out: PathLike | None = None,
    *,
    copy: bool = True,
    intents: tuple[str, ...] | None = None,
    all_intents: bool = False,
    unseen_folds: tuple[int, ...] | None = None,
    policy: FitPolicy | None = None,
    split: str | None = None,
    jobs: int = 2,
    cfg: MFCCConfig = DEFAULT_MFCC,
    progress: bool = True,
) -> Path:
    """Import a downloaded dataset into a set folder (default ``data/sounds/<kind>-real``).

    Args:
        intents: the intents to keep, in environment order (default: the paper's, see
            :data:`DEFAULT_INTENTS`); ``all_intents`` keeps every class instead.
        unseen_folds: US8K / ESC-50 folds that become ``unseen`` (default 10 / 5).
        policy: how clips longer than the window are fitted (default per dataset).
        split: the split of a single NSynth folder whose name does not say it.

    Returns:
        The set folder. Unusable files are listed in ``problems.csv`` there.
    """
    from rich.progress import Progress

    if kind not in DATASETS:
        raise ValueError(f"unknown dataset {kind!r}; known: {DATASETS}")
    src = Path(root)
    if not src.is_dir():
        raise DatasetLayoutError(f"{src}: no such folder")
    t0 = time.time()
    records = dataset_records(
        kind, src, all_intents=all_intents, unseen_folds=unseen_folds, split=split
    )
    found = list(dict.fromkeys(r.intent for r in records))
    if all_intents:
        keep = tuple(sorted(found))
    else:
        keep = tuple(intents) if intents else DEFAULT_INTENTS[kind]
        absent = [i for i in keep if i not in found]
        if absent:
            raise DatasetLayoutError(
                f"{src}: no clip of intent(s) {absent}; the dataset has {sorted(found)[:40]}"
            )
    skipped = len(records)
    records = [r for r in records if r.intent in keep]
    skipped -= len(records)
    moved: list[str] = []
    if kind in ("us8k", "esc50"):
        records, moved = group_sources(records)
    target = Path(out) if out is not None else data_dir() / "sounds" / f"{kind}-real"
    pol = policy or DEFAULT_POLICY[kind]
    with staged_dir(target) as staging:
        chunks = [records[i : i + IMPORT_CHUNK] for i in range(0, len(records), IMPORT_CHUNK)]
        args = [(ch, str(staging), copy, pol, cfg) for ch in chunks]
        results: list[tuple[Clip | None, list[Problem]]] = []
        with Progress(disable=not progress, transient=True) as bar:
            task = bar.add_task(f"importing {kind}", total=len(records))
            if jobs > 1 and len(args) > 1:
                with ProcessPoolExecutor(max_workers=jobs) as pool:
                    for res in pool.map(_convert, args):
                        results.extend(res)
                        bar.advance(task, len(res))
            else:
                for a in args:
                    res = _convert(a)
                    results.extend(res)
                    bar.advance(task, len(res))
        order = {name: k for k, name in enumerate(keep)}
        clips = sorted((c for c, _ in results if c is not None), key=lambda c: order[c.intent])
        problems = [p for _, ps in results for p in ps]
        if not clips:
            raise DatasetLayoutError(
                f"{src}: none of the {len(records)} clips could be read; first problems: "
                + "; ".join(f"{p.path}: {p.reason}" for p in problems[:3])
            )
        write_manifest(staging / "manifest.csv", clips)
        _write_problems(staging / "problems.csv", problems)
        build_features(staging, clips, cfg, jobs=jobs)
        write_json(
            staging / "corpus.json",
            {
                "name": target.name,
                "kind": "import",
                "dataset": kind,
                "source": str(src.resolve()),
                "copied": copy,
                "fit_policy": pol,
                "intents": list(keep),
                "other_intent_clips_not_imported": skipped,
                "sources_moved_to_unseen": moved,
                "problems": len(problems),
                "problem_list": [p.__dict__ for p in problems[:200]],
                "mfcc": cfg.model_dump(),
                "build_seconds": round(time.time() - t0, 1),
                **corpus_summary(clips),
            },
        )
    return target


def _write_problems(path: Path, problems: list[Problem]) -> None:
    lines = ["path,severity,reason"]
    for p in problems:
        row = [p.path, p.severity, p.reason]
        lines.append(",".join('"' + x.replace('"', '""') + '"' for x in row))
    write_text_atomic(path, "\n".join(lines) + "\n")
