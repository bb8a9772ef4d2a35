"""The recogniser's commands language model: a bigram model of the taught texts that listens
only for their words, hears a set's commands far better than general English, and keeps one
transcript cache per model."""

from __future__ import annotations

import math
import re
from collections import defaultdict
from pathlib import Path

import numpy as np
import pytest

from difvar.audio import read_manifest
from difvar.audio.asr import ASR_NAME, CommandsLM, PocketSphinxASR, transcribe_clips
from difvar.audio.features import load_audio
from difvar.audio.words import hearing_lm, set_commands_lm, set_transcripts
from difvar.utils import read_json


def _arpa(text: str) -> tuple[dict[str, tuple[float, float]], dict[tuple[str, str], float]]:
    uni, bi, section = {}, {}, ""
    for line in text.splitlines():
        if line.startswith("\\"):
            section = line
            continue
        parts = line.split()
        if section == "\\1-grams:" and parts:
            uni[parts[1]] = (float(parts[0]), float(parts[2]))
        elif section == "\\2-grams:" and parts:
            bi[(parts[1], parts[2])] = float(parts[0])
    return uni, bi


def test_the_commands_model_is_a_normalised_bigram_model_of_the_taught_words() -> None:
    lm = CommandsLM.of(["Bring me the LEFTMOST object", "the first one", "the first one", ""])
    assert lm.texts == ("bring me the leftmost object", "the first one")  # cleaned, once each
    assert lm == CommandsLM.of(["the first one", "bring me the leftmost object"])
    assert lm.digest != CommandsLM.of(["the first one"]).digest
    uni, bi = _arpa(lm.arpa())
    assert set(uni) == {"<s>", "</s>", *lm.words()}
    words = [w for w in uni if w != "<s>"]
    assert math.isclose(sum(10 ** uni[w][0] for w in words), 1.0, rel_tol=1e-3)
    for history in ("<s>", *lm.words()):  # P(. | history) sums to 1 with the back-off
        seen = {b: p for (a, b), p in bi.items() if a == history}
        backoff = 10 ** uni[history][1]
        total = sum(10**p for p in seen.values())
        total += backoff * sum(10 ** uni[w][0] for w in words if w not in seen)
        assert math.isclose(total, 1.0, rel_tol=1e-3), history
    with pytest.raises(ValueError, match="at least one text"):
        CommandsLM.of(["", "  "])


def test_a_word_missing_from_the_dictionary_is_said_as_its_parts_or_refused() -> None:
    asr = PocketSphinxASR(lm=CommandsLM.of(["the rightmost one"]))  # right + most
    assert asr.name.startswith(f"{ASR_NAME}+commands-")
    with pytest.raises(ValueError, match="cannot say: qxzvb"):
        PocketSphinxASR(lm=CommandsLM.of(["the qxzvb one"]))


def test_listening_for_the_commands_hears_them_better(wordset: Path) -> None:
    clips = [c for c in read_manifest(wordset / "manifest.csv") if c.engine != "espeak-ng"]
    lm = set_commands_lm(wordset)
    assert lm.texts == ("one", "three", "two", "zero")  # the training speakers' texts
    general, commands = PocketSphinxASR(), PocketSphinxASR(lm=lm)
    right: dict[str, int] = defaultdict(int)
    for c in clips:
        y = load_audio(wordset / c.path, 16000)
        heard = commands.transcribe(y)
        assert heard and set(heard.split()) <= set(lm.words())  # only taught words, never none
        right["commands"] += heard.split()[0] == c.intent
        right["general"] += c.intent in re.findall(r"[a-z]+", general.transcribe(y))
    assert right["commands"] >= 0.8 * len(clips), right
    assert right["commands"] > right["general"], right


@pytest.mark.parametrize("word_lm", ["general", "commands"])
def test_a_clip_is_heard_alike_whatever_was_heard_before(wordset: Path, word_lm: str) -> None:
    """pocketsphinx carries its noise and cepstral-mean estimates from one utterance to the
    next; the recogniser resets them, so a long-lived one hears each clip as a fresh one does."""
    lm = set_commands_lm(wordset) if word_lm == "commands" else None
    clips = [load_audio(wordset / c.path, 16000) for c in read_manifest(wordset / "manifest.csv")]
    clips = clips[:16]
    long_lived = PocketSphinxASR(lm=lm)
    in_order = [long_lived.transcribe(y) for y in clips]
    backwards = [long_lived.transcribe(y) for y in clips[::-1]][::-1]
    fresh = [PocketSphinxASR(lm=lm).transcribe(y) for y in clips]
    assert in_order == backwards == fresh


def test_hear_gives_the_answer_with_the_best_hypothesis_and_its_posterior(wordset: Path) -> None:
    """``hear`` answers as ``transcribe`` does, and tells the best hypothesis and its posterior:
    the answer is the best hypothesis unless that one is silence (then it is a fallback)."""
    lm = set_commands_lm(wordset)
    asr = PocketSphinxASR(lm=lm)
    clips = [load_audio(wordset / c.path, 16000) for c in read_manifest(wordset / "manifest.csv")]
    heard = [asr.hear(y) for y in clips[:8]]
    assert [h.text for h in heard] == [asr.transcribe(y) for y in clips[:8]]
    for h in heard:
        assert 0.0 <= h.posterior <= 1.0
        assert h.text == h.best or (h.from_fallback and not h.best)
    assert sum(bool(h.best) for h in heard) >= 6  # spoken digits: mostly heard at once
    quiet = asr.hear(np.zeros(16000, np.float32))
    assert quiet.text == quiet.best == "" and not quiet.from_fallback


def test_each_language_model_has_its_own_transcript_cache(wordset: Path, tmp_path: Path) -> None:
    paths = [c.path for c in read_manifest(wordset / "manifest.csv")][:6]
    only = CommandsLM.of(["zero", "one"])  # a fold that was never taught "two" and "three"
    cache = tmp_path / "t.json"
    heard = transcribe_clips(wordset, paths, cache, progress=False, lm=only)
    assert read_json(cache)["asr"] == only.name
    assert all(set(t.split()) <= {"zero", "one"} for t in heard.values())
    assert transcribe_clips(wordset, paths, cache, progress=False, lm=only) == heard
    assert (
        hearing_lm(wordset, 8, "general") is None and hearing_lm(wordset, 8, "commands") is not None
    )
    assert hearing_lm(wordset, 0, "commands") is None  # no words, no model
    with pytest.raises(ValueError, match="word_lm must be one of general, commands"):
        hearing_lm(wordset, 8, "english")
    full = set_transcripts(wordset, progress=False, lm=set_commands_lm(wordset))
    assert (wordset / f"asr-transcripts-{set_commands_lm(wordset).digest}.json").is_file()
    assert set(paths) <= set(full)
    some = sorted(full)[:3]  # a subset of the clips: from the same cache, heard alike
    assert set_transcripts(wordset, False, set_commands_lm(wordset), some) == {
        p: full[p] for p in some
    }


def test_a_set_without_texts_has_no_commands_model(wordset: Path, tmp_path: Path) -> None:
    rows = (wordset / "manifest.csv").read_text().splitlines()
    head = rows[0].split(",")
    text = head.index("text")
    blank = [",".join("" if i == text else v for i, v in enumerate(r.split(","))) for r in rows[1:]]
    (tmp_path / "manifest.csv").write_text("\n".join([rows[0], *blank]) + "\n")
    with pytest.raises(ValueError, match="no texts .* use word_lm=general"):
        set_commands_lm(tmp_path)
