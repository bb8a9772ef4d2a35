"""Mix sets: several kinds of sound for one intent (the paper's Mix sets for Row and Desk).

A mix takes clips of other sets (building them first when they are not there) and relabels
them; each clip keeps its split, so speakers / instruments / recordings stay on their side. The
mapping (``MixSpec.sources``) is fixed and written to ``corpus.json``:

``mix-row`` (Row env, blocks left to right)

================  =============  ==========  ==============
intent            word (wordset)  note (nsynth)  ambient
================  =============  ==========  ==============
first block       "zero"          C4          dog bark
second block      "one"           D4          jackhammer
third block       "two"           E4          clock alarm
fourth block      "three"         F4          (none: the paper's ambient sets have three classes)
================  =============  ==========  ==============

``mix-desk`` (Desk env): activate light = FSC light-on phrases, deactivate light = FSC light-off
phrases, mute alarm = clock alarm sounds (ambient), bring pill case = synthetic pill-case phrases.
``mix-desk-grammar`` takes its light commands from ``fsc-grammar`` instead.
"""

from __future__ import annotations

import os
import shutil
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

from difvar.audio.manifest import Clip, read_manifest


@dataclass(frozen=True)
class MixSource:
    """Clips of intent ``intent`` of the set ``set``."""

    set: str
    intent: str


@dataclass(frozen=True)
class MixSpec:
    """A mix: for each intent (environment order), the sets and intents whose clips it takes."""

    name: str
    intents: tuple[str, ...]
    sources: dict[str, tuple[MixSource, ...]]
    description: str = ""
    kind: str = "mix"
    # size options are passed on to the component sets that understand them
    size_options: tuple[str, ...] = (
        "n_espeak",
        "takes",
        "neural_takes",
        "n_programs",
        "n_families",
        "clips_per_family",
        "real_takes",
    )

    @property
    def components(self) -> tuple[str, ...]:
        return tuple(dict.fromkeys(s.set for srcs in self.sources.values() for s in srcs))


MIX_ROW = MixSpec(
    name="mix-row",
    intents=("first block", "second block", "third block", "fourth block"),
    sources={
        "first block": (
            MixSource("wordset", "zero"),
            MixSource("nsynth", "C4"),
            MixSource("ambient", "dog bark"),
        ),
        "second block": (
            MixSource("wordset", "one"),
            MixSource("nsynth", "D4"),
            MixSource("ambient", "jackhammer"),
        ),
        "third block": (
            MixSource("wordset", "two"),
            MixSource("nsynth", "E4"),
            MixSource("ambient", "clock alarm"),
        ),
        "fourth block": (MixSource("wordset", "three"), MixSource("nsynth", "F4")),
    },
    description="Row mix: each block is a spoken number, a note or an environmental sound",
)

MIX_DESK = MixSpec(
    name="mix-desk",
    intents=("activate light", "deactivate light", "mute alarm", "bring pill case"),
    sources={
        "activate light": (MixSource("fsc", "activate light"),),
        "deactivate light": (MixSource("fsc", "deactivate light"),),
        "mute alarm": (MixSource("ambient", "clock alarm"),),
        "bring pill case": (MixSource("synthetic-pill", "bring pill case"),),
    },
    description="Desk mix: FSC light commands, clock alarms, synthetic pill-case phrases",
)

MIX_DESK_GRAMMAR = MixSpec(
    name="mix-desk-grammar",
    intents=MIX_DESK.intents,
    sources={
        **MIX_DESK.sources,
        "activate light": (MixSource("fsc-grammar", "activate light"),),
        "deactivate light": (MixSource("fsc-grammar", "deactivate light"),),
    },
    description="mix-desk with its light commands from fsc-grammar's many phrasings",
)


def _link_or_copy(src: Path, dst: Path) -> None:
    dst.parent.mkdir(parents=True, exist_ok=True)
    try:
        os.link(src, dst)
    except OSError:  # another file system, or links not allowed
        shutil.copy2(src, dst)


def assemble_mix(
    spec: MixSpec,
    staging: Path,
    components_root: Path,
    ensure: Callable[[str, Path], Path],
) -> tuple[list[Clip], dict[str, object]]:
    """Take the mapped clips of each component set into ``staging`` (hard links when possible).

    Args:
        components_root: folder holding the component sets (``<root>/<set>/manifest.csv``).
        ensure: ``ensure(set_name, folder) -> folder``, building a component that is missing.
    """
    comp_dirs = {name: ensure(name, components_root / name) for name in spec.components}
    manifests = {name: read_manifest(d / "manifest.csv") for name, d in comp_dirs.items()}
    clips: list[Clip] = []
    counts: dict[str, dict[str, int]] = {}
    for intent in spec.intents:
        for src in spec.sources[intent]:
            sel = [c for c in manifests[src.set] if c.intent == src.intent]
            if not sel:
                raise ValueError(
                    f"{comp_dirs[src.set]}: set {src.set!r} has no clips of intent "
                    f"{src.intent!r} needed by {spec.name}; rebuild it with "
                    f"`difvar sounds build {src.set}`"
                )
            counts.setdefault(intent, {})[f"{src.set}:{src.intent}"] = len(sel)
            for c in sel:
                speaker = f"{src.set}-{c.speaker}"
                rel = Path("clips") / c.split / speaker / Path(c.path).name
                _link_or_copy(comp_dirs[src.set] / c.path, staging / rel)
                extra = {
                    "source_set": src.set,
                    "source_intent": src.intent,
                    "source_path": c.path,
                    "real": c.extra.get("real", "0"),
                }
                if "text" in c.extra:
                    extra["text"] = c.extra["text"]
                clips.append(Clip(rel.as_posix(), intent, speaker, c.engine, c.split, extra))
    info: dict[str, object] = {
        "mapping": {i: [f"{s.set}:{s.intent}" for s in spec.sources[i]] for i in spec.intents},
        "components": {name: str(d) for name, d in comp_dirs.items()},
        "clips_per_source": counts,
    }
    return clips, info
