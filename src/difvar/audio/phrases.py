"""What the spoken sets say: intents (in environment order) and their phrasings, from templates.

A template like ``"{turn|switch} on the {lights|lamp}"`` expands to every combination. Each set has
phrasings any speaker may use and phrasings held out for unseen speakers only
(``*_UNSEEN``), so unseen speakers also say wordings never heard in training; held-out wordings
recombine known words ("put on" is heard in training only for music, never for the lamp).

Sets (Table 6 of the paper):

* FSC-like household commands; the Home env maps light -> floor lamp, music -> TV,
  shoes -> pillow.
* GSC object names.
* Synthetic ordinal commands for Row-real, where the reference side changes the meaning:
  "the third object from the right" is the *second* object of four.
* Synthetic "bring pill case" for the Desk mix (its own set, ``synthetic-pill``).
"""

from __future__ import annotations

import itertools
import re

_ALT = re.compile(r"\{([^{}]*)\}")


def expand(template: str) -> tuple[str, ...]:
    """All phrasings of a template: ``"{a|b} c"`` -> ``("a c", "b c")``; spaces are normalised."""
    parts = _ALT.split(template)
    fixed, choices = parts[0::2], [p.split("|") for p in parts[1::2]]
    out = []
    for combo in itertools.product(*choices):
        s = fixed[0]
        for c, f in zip(combo, fixed[1:], strict=True):
            s += c + f
        out.append(" ".join(s.split()))
    return tuple(dict.fromkeys(out))


def expand_all(templates: tuple[str, ...]) -> tuple[str, ...]:
    """Union of :func:`expand` over templates, first-seen order, no duplicates."""
    return tuple(dict.fromkeys(p for t in templates for p in expand(t)))


# --- FSC-like household commands (intent order = Home env order) -------------------------------
FSC_INTENTS = (
    "activate light",
    "deactivate light",
    "activate music",
    "deactivate music",
    "bring shoes",
)
FSC_TEMPLATES: dict[str, tuple[str, ...]] = {
    "activate light": (
        "{turn|switch} on the {lights|lamp|light}",
        "{turn|switch} the {lights|lamp} on",
        "{lights|lamp|light} on",
        "lights on please",
    ),
    "deactivate light": (
        "{turn|switch} off the {lights|lamp|light}",
        "{turn|switch} the {lights|lamp} off",
        "{lights|lamp|light} off",
        "lights off please",
        "kill the lights",
    ),
    "activate music": (
        "put on {the|some} music",
        "play",
        "play {the|some} music",
        "play music",
        "{start|turn on} the music",
        "music on",
        "start music",
    ),
    "deactivate music": (
        "pause",
        "pause {the|} music",
        "stop",
        "stop {the|} music",
        "turn off the music",
        "music off",
    ),
    "bring shoes": (
        "get me my shoes",
        "bring shoes",
        "bring {me|} my shoes",
        "bring me the shoes",
        "{get|fetch} {my|the} shoes",
        "shoes please",
    ),
}
FSC_UNSEEN_TEMPLATES: dict[str, tuple[str, ...]] = {
    "activate light": ("put on the lamp", "{switch|turn} the light on", "lamp on please"),
    "deactivate light": ("{switch|turn} the light off", "lamp off please"),
    "activate music": ("turn the music on", "music on please"),
    "deactivate music": ("turn the music off", "music off please"),
    "bring shoes": ("bring the shoes to me", "fetch me my shoes", "my shoes please"),
}

# --- GSC object names -------------------------------------------------------------------------
GSC_OBJECTS = ("house", "tree", "bird", "dog")

# --- Synthetic ordinal commands (Row-real; intent order = left to right) ----------------------
SYNTHETIC_INTENTS = ("first object", "second object", "third object", "fourth object")
SYNTHETIC_TEMPLATES: dict[str, tuple[str, ...]] = {
    "first object": (
        "I would like the first object",
        "give me the leftmost object",
        "{take|bring me} the first object",
        "the leftmost one",
        "first from the left",
        "fourth from the right",
        "the fourth object from the right",
    ),
    "second object": (
        "the second object from the left",
        "bring the third object from the right to me",
        "{take|bring me} the second object",
        "second from the left",
        "third from the right",
        "give me the second one",
    ),
    "third object": (
        "take the third object",
        "bring me the second object from the right",
        "take the third object from the left",
        "third from the left",
        "second from the right",
        "the third one",
    ),
    "fourth object": (
        "give the rightmost object to me",
        "hand over the fourth object",
        "the rightmost one",
        "fourth from the left",
        "first from the right",
        "take the fourth object",
    ),
}
SYNTHETIC_UNSEEN_TEMPLATES: dict[str, tuple[str, ...]] = {
    "first object": ("hand over the leftmost object", "the first one"),
    "second object": ("the third one from the right", "hand over the second object"),
    "third object": ("the second one from the right", "hand over the third object"),
    "fourth object": ("bring me the rightmost object", "the first one from the right"),
}

# --- Synthetic pill-case command (Desk mix) ---------------------------------------------------
PILL_INTENTS = ("bring pill case",)
PILL_TEMPLATES: dict[str, tuple[str, ...]] = {
    "bring pill case": (
        "pass over the pill box for me",
        "give me the pill case",
        "bring {me|} the pill case",
        "{the|my} pill case please",
        "hand me the pill box",
        "get my pill case",
        "bring me my pills",
    ),
}
PILL_UNSEEN_TEMPLATES: dict[str, tuple[str, ...]] = {
    "bring pill case": ("pass me the pill case", "fetch the pill box"),
}


def phrase_table(templates: dict[str, tuple[str, ...]]) -> dict[str, tuple[str, ...]]:
    """Expand a ``{intent: templates}`` table into ``{intent: phrasings}``."""
    return {intent: expand_all(t) for intent, t in templates.items()}
