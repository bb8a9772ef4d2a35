"""One person the robot never heard: their recordings, their teaching session, their numbers."""

from __future__ import annotations

import filecmp
from pathlib import Path

import numpy as np
import pytest
from checks import assert_rates_add_up, assert_whole_fraction, nearest_centroid_accuracy

from difvar.experiments.person import (
    find_voice,
    person_accuracy,
    record_person,
    recordings_mfcc,
    success_with_person_goals,
)
from difvar.experiments.user import collect_person_pairs, key_path
from difvar.representation.user_pairs import load_user_pairs
from difvar.utils import read_json


@pytest.fixture(scope="module")
def person(wordset: Path, tmp_path_factory: pytest.TempPathFactory):
    out = tmp_path_factory.mktemp("person")
    return record_person(
        "wordset", find_voice("flite:awb"), out, enrol_per_intent=2, test_per_intent=1
    )


def test_a_person_records_every_command(person) -> None:
    assert [i for i, _ in person.enrol] == [0, 1, 2, 3, 0, 1, 2, 3]  # round-robin sessions
    assert sorted(i for i, _ in person.test) == [0, 1, 2, 3]
    files = [p for _, p in person.enrol + person.test]
    assert len(set(files)) == 12 and all(p.is_file() for p in files)
    # takes differ (prosody and augmentation per take), as one person's recordings do
    assert not filecmp.cmp(person.enrol[0][1], person.enrol[4][1], shallow=False)
    with pytest.raises(ValueError, match="1..8"):
        person.session(9)
    with pytest.raises(ValueError, match="not installed"):
        find_voice("flite:nobody")


def test_a_neural_voice_is_a_person_no_set_has_heard(wordset: Path, tmp_path: Path) -> None:
    from difvar.experiments.person import check_unheard

    joe = find_voice("piper:en_US-joe-medium")
    check_unheard("wordset", joe)  # the default sets leave the neural voices out
    rec = record_person("wordset", joe, tmp_path, enrol_per_intent=1, test_per_intent=1)
    assert len(rec.enrol) == len(rec.test) == 4
    assert all(p.is_file() for _, p in rec.enrol + rec.test)


def test_a_teaching_session_pairs_views_with_the_persons_recordings(
    person, wordset: Path, tmp_path: Path
) -> None:
    session = person.session(5)
    folder = collect_person_pairs("row", tmp_path / "session", session, 2, sounds="wordset")
    key = read_json(key_path(folder))["pairs"]
    assert sorted(p["intent"] for p in key) == sorted([i for i, _ in session] + [4, 4])
    for p in key:
        if p["intent"] < 4:  # the person's own file, as recorded
            assert filecmp.cmp(folder / f"{p['name']}.wav", p["clip"], shallow=False)
    user = load_user_pairs(folder)
    assert len(user) == 7 and int(user.empty.sum()) == 2


def test_the_persons_accuracy_and_success(person, tiny_run: Path) -> None:
    mfcc, labels = recordings_mfcc(person.test)
    assert mfcc.shape == (4, 100, 40) and labels.tolist() == [0, 1, 2, 3]
    acc = person_accuracy(tiny_run / "rep.pt", mfcc, labels, person.intents)
    assert acc["accuracy"] == pytest.approx(
        nearest_centroid_accuracy(tiny_run / "rep.pt", mfcc, labels), abs=1e-4
    )
    assert_whole_fraction(acc["accuracy"], 4)
    res = success_with_person_goals(tiny_run, (mfcc, labels), episodes_per_intent=2)
    assert res["episodes"] == 8 and res["goals"] == "the person's test recordings"
    assert_rates_add_up(res)
    with pytest.raises(ValueError, match="at least one recording"):
        collect_person_pairs("row", tiny_run.parent / "x", [], 1, sounds="wordset")
    assert np.isfinite(mfcc).all()


def test_a_person_in_their_own_words(wordset: Path, tmp_path: Path) -> None:
    from difvar.audio.corpora import CORPORA
    from difvar.audio.subset import make_subset
    from difvar.experiments.person import check_unheard

    spec = CORPORA["fsc"]
    rec = record_person(
        "fsc",
        find_voice("flite:rms"),
        tmp_path,
        wording="held-out",
        enrol_per_intent=1,
        test_per_intent=1,
    )
    assert len(rec.enrol) == 5 and len(rec.test) == 5
    for c in rec.clips:  # only phrasings that training never says
        assert c.extra["text"] in spec.unseen_phrases[c.intent]
        assert c.extra["text"] not in spec.phrases[c.intent]
    with pytest.raises(ValueError, match="no held-out phrasings"):
        record_person("wordset", find_voice("flite:awb"), tmp_path, wording="held-out",
                      enrol_per_intent=1, test_per_intent=1)  # fmt: skip
    # a person must be new to the robot: kal is a training voice (flite and festival)
    with pytest.raises(ValueError, match="heard in training"):
        check_unheard("wordset", find_voice("flite:kal"))
    subset = make_subset("wordset", ["flite"], name="ws-person").name
    check_unheard(subset, find_voice("flite:awb"))
    with pytest.raises(ValueError, match="heard in training"):  # festival still says kal
        check_unheard(subset, find_voice("flite:kal"))
