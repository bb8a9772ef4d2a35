"""A sound set without some of its voices: a whole TTS engine (or persons) left out.

The leave-one-engine-out proxy (:mod:`difvar.representation.generalisation`) trains the sound
branch alone without an engine. To train a *whole* robot without one (Dif-VAR, the policy) and
then meet a person who speaks like nobody in training — the setting of "adapting to one person"
— the envs, pair collection and ``train-rep`` need a set that simply lacks those voices. This
module writes one beside its source: ``<data>/sounds/<name>/`` with the filtered
``manifest.csv``, the source's feature cache cut to the kept clips, a ``corpus.json`` that says
what was left out, and the clips themselves as a link to the source's ``clips/`` folder (no
audio is copied). Any set name works wherever a built set is expected (``--sounds NAME``).
"""

from __future__ import annotations

import os
import shutil
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from difvar.audio.corpora import corpus_dir, ensure_corpus
from difvar.audio.features import DEFAULT_MFCC, load_features, mfcc_key, save_features
from difvar.audio.manifest import Clip, read_manifest, write_manifest
from difvar.config import MFCCConfig
from difvar.utils import read_json, write_json


def kept_clips(
    clips: Sequence[Clip], without_engines: Sequence[str], without_persons: Sequence[str] = ()
) -> list[Clip]:
    """The clips whose engine and person are not left out; ``ValueError`` when a split empties.

    ``without_persons`` names recorded persons (``kal``, ``slt``, ...: the ``person`` column),
    so that one speaker rendered by two engines goes with both.
    """
    engines, persons = set(without_engines), set(without_persons)
    unknown = engines - {c.engine for c in clips}
    if unknown:
        raise ValueError(
            f"no clips of engine(s) {sorted(unknown)} to leave out; the set has "
            f"{sorted({c.engine for c in clips})}"
        )
    keep = [
        c for c in clips if c.engine not in engines and c.extra.get("person", "") not in persons
    ]
    for split in ("train", "unseen"):
        for intent in dict.fromkeys(c.intent for c in clips):
            if not any(c.split == split and c.intent == intent for c in keep):
                raise ValueError(
                    f"leaving out {sorted(engines | persons)} leaves no {split} clip of {intent!r}"
                )
    return keep


def subset_name(
    source: str, without_engines: Sequence[str], without_persons: Sequence[str] = ()
) -> str:
    """The conventional name of a subset: ``wordset-without-flite``."""
    return "-".join([source, "without", *sorted(without_engines), *sorted(without_persons)])


def make_subset(
    source: str,
    without_engines: Sequence[str],
    without_persons: Sequence[str] = (),
    name: str | None = None,
    cfg: MFCCConfig = DEFAULT_MFCC,
) -> Path:
    """Write (or find, when it is already there with the same content) the set ``name``.

    Returns its folder. The source is built first if needed. An existing folder of that name
    that was made from other arguments is refused (``ValueError``), never overwritten.
    """
    name = name or subset_name(source, without_engines, without_persons)
    src = ensure_corpus(source)
    dst = corpus_dir(name)
    clips = read_manifest(src / "manifest.csv")
    keep = kept_clips(clips, without_engines, without_persons)
    made_from: dict[str, Any] = {
        "source": source,
        "without_engines": sorted(without_engines),
        "without_persons": sorted(without_persons),
    }
    if (dst / "corpus.json").is_file():
        have = read_json(dst / "corpus.json").get("subset_of")
        if have == made_from and (dst / "manifest.csv").is_file():
            return dst
        raise ValueError(
            f"{dst} exists and was not made as {made_from} (it holds {have}); choose another name"
        )
    staging = dst.with_name(f".{dst.name}.staging")
    shutil.rmtree(staging, ignore_errors=True)
    staging.mkdir(parents=True)
    os.symlink(os.path.relpath(src / "clips", staging.parent / dst.name), staging / "clips")
    write_manifest(staging / "manifest.csv", keep)
    cache = src / f"features-{mfcc_key(cfg)}.npz"
    if cache.is_file():
        paths, feats = load_features(cache)
        index = {p: i for i, p in enumerate(paths)}
        if all(c.path in index for c in keep):
            rows = np.array([index[c.path] for c in keep], dtype=np.int64)
            save_features(staging / cache.name, [c.path for c in keep], feats[rows], cfg)
    info = read_json(src / "corpus.json") if (src / "corpus.json").is_file() else {}
    info.update(
        {
            "name": name,
            "description": f"{source} without {', '.join(sorted(without_engines) + sorted(without_persons))}",
            "subset_of": made_from,
            "clips": len(keep),
            "left_out_clips": len(clips) - len(keep),
        }
    )
    write_json(staging / "corpus.json", info)
    if dst.exists():  # a folder without corpus.json: an interrupted write of ours, or a user's
        if any(dst.iterdir()):
            shutil.rmtree(staging)
            raise ValueError(f"{dst} exists and is not a difvar sound set; choose another name")
        dst.rmdir()
    staging.rename(dst)
    return dst


def source_of(name: str) -> str:
    """The set a built set was made from (``wordset`` for ``wordset-without-flite``); a set
    that is no subset is its own source."""
    info = corpus_dir(name) / "corpus.json"
    made = read_json(info).get("subset_of") if info.is_file() else None
    return str(made["source"]) if made else name
