"""Phrasing grammars: each intent said in hundreds of ways, written as data (YAML), not code.

A grammar file (``difvar/audio/data/*.yaml``, e.g. ``fsc_grammar.yaml``) holds shared ``slots``
(lists of phrases) and, per intent, its own ``slots`` plus ``train`` and ``held_out`` patterns.
A pattern expands to every combination of its slots (``{name}``) and inline alternatives
(``{a|b|}``, ``""`` = the word left out); see :func:`difvar.audio.phrases.expand`.

``train`` phrasings are said by every speaker; ``held_out`` ones only by unseen speakers (a
sound set's ``unseen_phrases``), so the held-out part of the grammar is never heard in training
and measures whether the sound branch hears words or only learned the templates.
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from importlib import resources
from pathlib import Path

import yaml

from difvar.audio.phrases import expand_all
from difvar.utils import PathLike

_SLOT = re.compile(r"\{([A-Za-z_][A-Za-z0-9_]*)\}")
PARTS = ("train", "held_out")


class GrammarError(ValueError):
    """A grammar file is malformed; the message names the file, the intent and what is wrong."""


@dataclass(frozen=True)
class Grammar:
    """An expanded grammar.

    Attributes:
        intents: intent names in file order.
        train / held_out: ``{intent: phrasings}``, each a tuple of distinct strings.
        source: the file it was read from.
    """

    intents: tuple[str, ...]
    train: dict[str, tuple[str, ...]]
    held_out: dict[str, tuple[str, ...]]
    source: str

    def counts(self) -> dict[str, dict[str, int]]:
        """``{intent: {"train": n, "held_out": n}}`` phrasings."""
        return {
            i: {"train": len(self.train[i]), "held_out": len(self.held_out[i])}
            for i in self.intents
        }


def _substitute(pattern: str, slots: dict[str, list[str]], where: str) -> str:
    """Replace each ``{slot}`` by ``{alt1|alt2|...}`` so :func:`expand_all` can expand it."""

    def one(m: re.Match[str]) -> str:
        name = m.group(1)
        if name not in slots:
            raise GrammarError(
                f"{where}: unknown slot {{{name}}} in {pattern!r}; known: {sorted(slots)}"
            )
        return "{" + "|".join(slots[name]) + "}"

    return _SLOT.sub(one, pattern)


def _slot_table(value: object, where: str) -> dict[str, list[str]]:
    if not isinstance(value, dict):
        raise GrammarError(f"{where}: 'slots' must be a mapping of name -> list of phrases")
    bad = [k for k in value if not isinstance(k, str)]
    if bad:  # YAML reads the bare keys on / off / yes / no as booleans
        raise GrammarError(f"{where}: slot names must be words, got {bad} (quote or rename them)")
    return {k: _phrase_list(v, f"{where} slots.{k}") for k, v in value.items()}


def _phrase_list(value: object, where: str) -> list[str]:
    if not isinstance(value, list) or not all(isinstance(v, str) for v in value):
        raise GrammarError(f"{where}: expected a list of strings, got {value!r}")
    if any("{" in v or "}" in v or "|" in v for v in value):
        raise GrammarError(f"{where}: slot phrases may not contain braces or '|': {value!r}")
    return list(value)


def parse_grammar(data: object, source: str = "<grammar>") -> Grammar:
    """Expand a grammar given as the parsed YAML mapping (see the module docstring)."""
    if not isinstance(data, dict) or not isinstance(data.get("intents"), dict):
        raise GrammarError(f"{source}: needs a mapping with an 'intents' mapping")
    shared = _slot_table(data.get("slots") or {}, source)
    train: dict[str, tuple[str, ...]] = {}
    held: dict[str, tuple[str, ...]] = {}
    for intent, body in data["intents"].items():
        where = f"{source}: intent {intent!r}"
        if not isinstance(body, dict) or not body.get("train"):
            raise GrammarError(f"{where}: needs a non-empty 'train' list of patterns")
        own = _slot_table(body.get("slots") or {}, where)
        slots = {**shared, **own}
        out = {}
        for part in PARTS:
            patterns = body.get(part) or []
            if not isinstance(patterns, list) or not all(isinstance(p, str) for p in patterns):
                raise GrammarError(f"{where}: '{part}' must be a list of pattern strings")
            expanded = expand_all(tuple(_substitute(p, slots, where) for p in patterns))
            out[part] = tuple(p for p in expanded if p)
        overlap = set(out["train"]) & set(out["held_out"])
        if overlap:
            raise GrammarError(
                f"{where}: held-out phrasings also produced by 'train': {sorted(overlap)[:5]}"
            )
        train[str(intent)], held[str(intent)] = out["train"], out["held_out"]
    said = [(p, i) for i in train for p in train[i] + held[i]]
    owner: dict[str, str] = {}
    for p, i in said:
        if owner.setdefault(p, i) != i:
            raise GrammarError(f"{source}: {p!r} is a phrasing of both {owner[p]!r} and {i!r}")
    return Grammar(tuple(train), train, held, source)


def load_grammar(path: PathLike) -> Grammar:
    """Read and expand a grammar YAML file."""
    p = Path(path)
    try:
        data = yaml.safe_load(p.read_text(encoding="utf-8"))
    except (OSError, yaml.YAMLError) as exc:
        raise GrammarError(f"{p}: cannot read the grammar ({exc})") from exc
    return parse_grammar(data, str(p))


def builtin_grammar(name: str) -> Grammar:
    """A grammar shipped in ``difvar/audio/data/`` (``"fsc"`` -> ``fsc_grammar.yaml``)."""
    ref = resources.files("difvar.audio").joinpath("data", f"{name}_grammar.yaml")
    with resources.as_file(ref) as path:
        if not path.is_file():
            raise GrammarError(f"no built-in grammar {name!r} ({path} is missing)")
        return load_grammar(path)
