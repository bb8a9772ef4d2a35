"""The sound manifest: one CSV row per clip, ``path,intent,speaker,engine,split`` (+ extras).

``path`` is relative to the manifest's folder; ``intent`` is the intent name; ``speaker`` is the
person (a TTS voice, an instrument, a recording source); ``split`` is ``train`` or ``unseen``.
"""

from __future__ import annotations

import csv
import io
from dataclasses import dataclass, field
from pathlib import Path

from difvar.utils import PathLike, write_text_atomic

REQUIRED_COLUMNS = ("path", "intent", "speaker", "engine", "split")
SPLITS = ("train", "unseen")


@dataclass(frozen=True)
class Clip:
    """One row of a manifest."""

    path: str
    intent: str
    speaker: str
    engine: str
    split: str
    extra: dict[str, str] = field(default_factory=dict)


def write_manifest(path: PathLike, clips: list[Clip]) -> None:
    """Write ``clips`` as a manifest CSV, atomically; extra columns are the union over clips."""
    extras: list[str] = []
    for c in clips:
        for k in c.extra:
            if k not in extras:
                extras.append(k)
    buf = io.StringIO()
    w = csv.writer(buf)
    w.writerow([*REQUIRED_COLUMNS, *extras])
    for c in clips:
        w.writerow(
            [c.path, c.intent, c.speaker, c.engine, c.split, *(c.extra.get(k, "") for k in extras)]
        )
    write_text_atomic(path, buf.getvalue())


def read_manifest(path: PathLike) -> list[Clip]:
    """Read a manifest CSV; errors name the file, line and column."""
    p = Path(path)
    if not p.is_file():
        raise FileNotFoundError(
            f"{p}: manifest not found (build the set with `difvar sounds build`)"
        )
    with p.open(newline="", encoding="utf-8") as f:
        reader = csv.DictReader(f)
        cols = reader.fieldnames or []
        missing = [c for c in REQUIRED_COLUMNS if c not in cols]
        if missing:
            raise ValueError(f"{p}: missing column(s) {missing}; expected {list(REQUIRED_COLUMNS)}")
        clips = []
        for i, row in enumerate(reader, start=2):
            if row["split"] not in SPLITS:
                raise ValueError(f"{p}:{i}: split {row['split']!r} is not one of {SPLITS}")
            if not row["path"] or not row["intent"]:
                raise ValueError(f"{p}:{i}: empty path or intent")
            extra = {k: v for k, v in row.items() if k not in REQUIRED_COLUMNS and k is not None}
            clips.append(
                Clip(row["path"], row["intent"], row["speaker"], row["engine"], row["split"], extra)
            )
    if not clips:
        raise ValueError(f"{p}: manifest has no clips")
    return clips
