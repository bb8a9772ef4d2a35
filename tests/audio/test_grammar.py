"""Phrasing grammars: written as data, expanded to hundreds of wordings, held-out part disjoint."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from difvar.audio import CORPORA
from difvar.audio.grammar import GrammarError, builtin_grammar, load_grammar, parse_grammar
from difvar.audio.phrases import FSC_INTENTS, FSC_TEMPLATES, phrase_table


def test_fsc_grammar_says_each_intent_in_hundreds_of_ways() -> None:
    g = builtin_grammar("fsc")
    assert g.intents == FSC_INTENTS  # the Home env's order
    for intent in g.intents:
        assert len(g.train[intent]) >= 200, intent
        assert len(g.held_out[intent]) >= 20, intent
        assert not set(g.train[intent]) & set(g.held_out[intent])
        assert all(p == " ".join(p.split()) and p for p in g.train[intent] + g.held_out[intent])
    assert "it's dark in here" in g.held_out["activate light"]
    assert "please turn on the lamp" in g.train["activate light"]
    # no wording means two intents
    owners: dict[str, str] = {}
    for i in g.intents:
        for p in g.train[i] + g.held_out[i]:
            assert owners.setdefault(p, i) == i, p


def test_grammar_set_is_registered_and_old_sets_unchanged() -> None:
    spec = CORPORA["fsc-grammar"]
    g = builtin_grammar("fsc")
    assert spec.phrases == g.train and spec.unseen_phrases == g.held_out
    assert spec.intents == CORPORA["fsc"].intents
    # the shipped sets keep their phrasings (checkpoints stay reproducible)
    assert CORPORA["fsc"].phrases == phrase_table(FSC_TEMPLATES)
    assert len(CORPORA["fsc"].phrases["activate light"]) == 14
    assert CORPORA["mix-desk"].sources["activate light"][0].set == "fsc"
    assert CORPORA["mix-desk-grammar"].sources["activate light"][0].set == "fsc-grammar"


def test_expansion_of_slots_and_alternatives() -> None:
    g = parse_grammar(
        {
            "slots": {"pre": ["", "please"]},
            "intents": {
                "on": {
                    "slots": {"thing": ["the lamp", "the light"]},
                    "train": ["{pre} switch on {thing}", "{lamp|light} on"],
                    "held_out": ["it's dark {in here|}"],
                },
                "off": {"train": ["{pre} {lamp|light} off"]},
            },
        }
    )
    assert set(g.train["on"]) == {
        "switch on the lamp",
        "switch on the light",
        "please switch on the lamp",
        "please switch on the light",
        "lamp on",
        "light on",
    }
    assert g.held_out["on"] == ("it's dark in here", "it's dark")
    assert g.held_out["off"] == ()
    assert g.counts()["off"] == {"train": 4, "held_out": 0}


@pytest.mark.parametrize(
    ("data", "message"),
    [
        ({"intents": {"on": {"train": ["{nope} x"]}}}, "unknown slot"),
        ({"intents": {"on": {"slots": {True: ["a"]}, "train": ["x"]}}}, "slot names must be"),
        ({"intents": {"on": {"held_out": ["x"]}}}, "non-empty 'train'"),
        ({"intents": {"on": {"train": ["x"], "held_out": ["{x|y}"]}}}, "also produced by"),
        ({"intents": {"a": {"train": ["x"]}, "b": {"train": ["x"]}}}, "phrasing of both"),
        ({"slots": {"s": ["{a}"]}, "intents": {"a": {"train": ["x"]}}}, "braces"),
        ([], "needs a mapping"),
    ],
)
def test_bad_grammars_say_what_is_wrong(data: object, message: str) -> None:
    with pytest.raises(GrammarError, match=message):
        parse_grammar(data, "g.yaml")


def test_load_grammar_file(tmp_path: Path) -> None:
    p = tmp_path / "g.yaml"
    p.write_text("intents:\n  go:\n    train: ['{go|run} now']\n")
    assert load_grammar(p).train["go"] == ("go now", "run now")
    p.write_text("intents: [unclosed\n")
    with pytest.raises(GrammarError, match="g.yaml: cannot read"):
        load_grammar(p)


def test_unseen_speakers_say_the_held_out_grammar_half_the_time() -> None:
    from dataclasses import replace

    from difvar.audio.corpora import _voice_jobs
    from difvar.audio.voices import Voice

    spec = replace(CORPORA["fsc-grammar"], takes=200)
    unseen, train = Voice("flite", "rms", "rms"), Voice("flite", "awb", "awb")
    jobs = _voice_jobs(spec, unseen, seed=0)
    held = [text in spec.unseen_phrases[intent] for intent, text, *_ in jobs]
    assert 0.4 < np.mean(held) < 0.6
    assert not any(
        text in spec.unseen_phrases[intent] for intent, text, *_ in _voice_jobs(spec, train, 0)
    )
    # the original sets draw as before: uniformly over all of an unseen speaker's phrasings
    assert CORPORA["fsc"].unseen_phrase_share is None
