import csv
from pathlib import Path

import numpy as np

from difvar.audio import SoundBank, read_manifest
from difvar.audio.voices import available_voices, voice_split


def test_manifest_columns_and_splits(wordset: Path) -> None:
    with open(wordset / "manifest.csv") as f:
        header = next(csv.reader(f))
    assert header[:5] == ["path", "intent", "speaker", "engine", "split"]
    clips = read_manifest(wordset / "manifest.csv")
    assert {c.intent for c in clips} == {"zero", "one", "two", "three"}
    assert {c.split for c in clips} == {"train", "unseen"}
    assert {c.engine for c in clips} >= {"espeak-ng", "flite", "festival"}
    for c in clips:
        assert (wordset / c.path).is_file()


def test_speakers_are_disjoint_between_splits(wordset: Path) -> None:
    clips = read_manifest(wordset / "manifest.csv")
    train = {c.speaker for c in clips if c.split == "train"}
    unseen = {c.speaker for c in clips if c.split == "unseen"}
    assert train and unseen and not train & unseen
    persons_train = {c.extra["person"] for c in clips if c.split == "train"}
    persons_unseen = {c.extra["person"] for c in clips if c.split == "unseen"}
    assert not persons_train & persons_unseen, "one recorded person on both sides of the split"


def test_espeak_variants_never_cross_the_split() -> None:
    by_variant: dict[str, set[str]] = {}
    for v in available_voices():
        if v.engine == "espeak-ng":
            by_variant.setdefault(v.name.split("+")[1], set()).add(voice_split(v))
    assert by_variant and all(len(s) == 1 for s in by_variant.values())
    assert any(s == {"unseen"} for s in by_variant.values())


def test_sound_bank(wordset: Path) -> None:
    bank = SoundBank(wordset, "train")
    assert bank.intents == ["zero", "one", "two", "three"]
    assert bank.features.shape[1:] == (100, 40)
    rng = np.random.default_rng(0)
    for i in range(4):
        s = bank.sample(i, rng)
        assert s.any()
    assert not bank.silence().any()
    unseen = SoundBank(wordset, "unseen")
    assert not set(unseen.speakers) & set(bank.speakers)


def test_build_is_deterministic(wordset: Path, tmp_path: Path) -> None:
    from difvar.audio import build_corpus

    again = build_corpus("wordset", tmp_path / "w2", n_espeak=5, takes=1, jobs=1, progress=False)
    a = read_manifest(wordset / "manifest.csv")
    b = read_manifest(again / "manifest.csv")
    assert [(c.path, c.intent, c.speaker, c.extra["text"]) for c in a] == [
        (c.path, c.intent, c.speaker, c.extra["text"]) for c in b
    ]


def test_neural_voices_speak_from_their_packages_and_split_by_person(tmp_path: Path) -> None:
    from difvar.audio import build_corpus
    from difvar.audio.features import load_audio
    from difvar.audio.voices import NEURAL_VOICES, Prosody, neural_voices, synthesize

    voices = {v.engine: v for v in neural_voices()}
    assert set(voices) == set(NEURAL_VOICES)  # both are declared dependencies
    assert voice_split(voices["piper"]) == "train" and voice_split(voices["hibari"]) == "unseen"
    # Pitch comes from the written sample rate: a higher pitch at the same rate is not longer.
    lengths = {}
    for pitch in (0.8, 1.25):
        out = tmp_path / f"joe-{pitch}.wav"
        synthesize(voices["piper"], "three", out, Prosody(rate=1.0, pitch=pitch))
        y = load_audio(out)
        assert np.abs(y).max() > 0.1
        lengths[pitch] = len(y)
    assert 0.7 < lengths[1.25] / lengths[0.8] < 1.3
    # A set built with them holds their clips; without, none (the default).
    with_neural = build_corpus(
        "wordset", tmp_path / "wn", n_espeak=2, takes=1, neural_takes=2, jobs=1, progress=False
    )
    clips = read_manifest(with_neural / "manifest.csv")
    for engine in NEURAL_VOICES:  # neural_takes per intent, the others takes
        assert sum(c.engine == engine for c in clips) == 2 * 4
    flite = [v for v in available_voices() if v.engine == "flite"]
    assert sum(c.engine == "flite" for c in clips) == len(flite) * 4
    assert not {"piper", "hibari"} & {v.engine for v in available_voices()}  # opt-in only
