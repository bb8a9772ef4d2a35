"""Every built-in sound set, built tiny (a few voices, instruments, generator families)."""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import pytest
import soundfile as sf

from difvar.audio import CORPORA, SoundBank, build_corpus, read_manifest
from difvar.audio.ambient import REAL_SOURCES
from difvar.audio.check import check_dir
from difvar.audio.convert import window_seconds
from difvar.audio.features import mfcc_key
from difvar.audio.notes import check_pitch, render_note
from difvar.audio.phrases import SYNTHETIC_TEMPLATES, SYNTHETIC_UNSEEN_TEMPLATES, expand_all
from difvar.config import MFCCConfig
from difvar.utils import read_json

TINY = {
    "n_espeak": 2,
    "takes": 1,
    "n_programs": 4,
    "n_families": 3,
    "clips_per_family": 2,
    "real_takes": 2,
}


@pytest.fixture(scope="module")
def sets_root(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """mix-desk and mix-row, tiny; their components (fsc, ambient, synthetic-pill, wordset,
    nsynth) are built next to them on the way."""
    root = tmp_path_factory.mktemp("sets")
    for mix in ("mix-desk", "mix-row"):
        build_corpus(mix, root / mix, jobs=1, progress=False, **TINY)
    return root


def _ordinal(text: str) -> int:
    """An independent reading of an ordinal command: the object index 0..3 of four, left to right."""
    words = {"first": 0, "second": 1, "third": 2, "fourth": 3}
    if "leftmost" in text:
        return 0
    if "rightmost" in text:
        return 3
    k = next(v for w, v in words.items() if re.search(rf"\b{w}\b", text))
    return 3 - k if "from the right" in text else k


def test_registry_intent_order() -> None:
    want = {
        "wordset": ("zero", "one", "two", "three"),
        "gsc-objects": ("house", "tree", "bird", "dog"),
        "fsc": (
            "activate light", "deactivate light", "activate music", "deactivate music",
            "bring shoes",
        ),
        "synthetic": ("first object", "second object", "third object", "fourth object"),
        "synthetic-pill": ("bring pill case",),
        "nsynth": ("C4", "D4", "E4", "F4"),
        "ambient": ("dog bark", "jackhammer", "clock alarm"),
        "mix-row": ("first block", "second block", "third block", "fourth block"),
        "mix-desk": ("activate light", "deactivate light", "mute alarm", "bring pill case"),
    }  # fmt: skip
    assert {k: CORPORA[k].intents for k in want} == want


def test_synthetic_phrasings_mean_their_intent() -> None:
    intents = CORPORA["synthetic"].intents
    for table in (SYNTHETIC_TEMPLATES, SYNTHETIC_UNSEEN_TEMPLATES):
        for intent, templates in table.items():
            for text in expand_all(templates):
                assert intents[_ordinal(text)] == intent, text
    assert _ordinal("bring the third object from the right to me") == 1


def test_fsc_paraphrases_and_held_out_wording() -> None:
    spec = CORPORA["fsc"]
    for intent in spec.intents:
        seen, unseen = set(spec.phrases[intent]), set(spec.unseen_phrases[intent])
        assert len(seen) >= 7 and unseen and not seen & unseen
    assert "turn on the lights" in spec.phrases["activate light"]
    assert "stop" in spec.phrases["deactivate music"]


def test_every_set_has_the_same_layout(sets_root: Path) -> None:
    names = ["fsc", "ambient", "synthetic-pill", "wordset", "nsynth", "mix-desk", "mix-row"]
    window = window_seconds()
    for name in names:
        root = sets_root / name
        info = read_json(root / "corpus.json")
        clips = read_manifest(root / "manifest.csv")
        assert info["name"] == name and info["build_seconds"] >= 0
        assert info["train"]["clips"] + info["unseen"]["clips"] == info["clips"] == len(clips)
        assert (root / f"features-{mfcc_key(MFCCConfig())}.npz").is_file()
        # first-seen intent order is the environment order (SoundBank's default)
        assert list(dict.fromkeys(c.intent for c in clips)) == list(CORPORA[name].intents)
        for c in clips[:: max(1, len(clips) // 25)]:
            assert re.fullmatch(rf"clips/{c.split}/{re.escape(c.speaker)}/[^/]+\.wav", c.path)
            meta = sf.info(str(root / c.path))
            assert meta.samplerate == 16000 and meta.channels == 1
            assert meta.duration <= window + 1e-3, (name, c.path, meta.duration)
        train = {c.speaker for c in clips if c.split == "train"}
        unseen = {c.speaker for c in clips if c.split == "unseen"}
        assert train and unseen and not train & unseen, name
        bank = SoundBank(root, "unseen")
        assert bank.intents == list(CORPORA[name].intents) and bank.features.any()
        assert check_dir(root).ok, [p.reason for p in check_dir(root).problems][:3]


def test_fsc_unseen_speakers_say_held_out_phrases(sets_root: Path) -> None:
    spec = CORPORA["fsc"]
    held = {p for ps in spec.unseen_phrases.values() for p in ps}
    clips = read_manifest(sets_root / "fsc" / "manifest.csv")
    assert not any(c.extra["text"] in held for c in clips if c.split == "train")
    for c in clips:
        allowed = set(spec.phrases[c.intent]) | (
            set(spec.unseen_phrases[c.intent]) if c.split == "unseen" else set()
        )
        assert c.extra["text"] in allowed


def test_ambient_real_and_procedural(sets_root: Path) -> None:
    root = sets_root / "ambient"
    clips = read_manifest(root / "manifest.csv")
    info = read_json(root / "corpus.json")
    present = [s for s in REAL_SOURCES if Path(s.path).is_file()]
    real = [c for c in clips if c.extra["real"] == "1"]
    assert {c.speaker for c in real} == {s.name for s in present}
    assert {m["name"] for m in info["real_sources_missing"]} == {
        s.name for s in REAL_SOURCES if s not in present
    }
    for s in present:
        assert {c.split for c in real if c.speaker == s.name} == {s.split}
    assert {c.extra["real"] for c in clips if c.intent == "jackhammer"} == {"0"}
    proc = [c for c in clips if c.engine == "procedural"]
    assert {c.intent for c in proc} == set(CORPORA["ambient"].intents)
    # procedural clips really vary (not one sound copied)
    a, b = (sf.read(str(root / c.path))[0] for c in proc[:2])
    assert not np.allclose(a, b)


def test_ambient_build_is_deterministic(sets_root: Path, tmp_path: Path) -> None:
    again = build_corpus("ambient", tmp_path / "a", jobs=1, progress=False, **{
        k: TINY[k] for k in ("n_families", "clips_per_family", "real_takes")
    })  # fmt: skip
    a = read_manifest(sets_root / "ambient" / "manifest.csv")
    b = read_manifest(again / "manifest.csv")
    assert [(c.path, c.speaker) for c in a] == [(c.path, c.speaker) for c in b]
    c0 = a[0].path
    assert (sets_root / "ambient" / c0).read_bytes() == (again / c0).read_bytes()


def test_nsynth_instruments_and_pitch(sets_root: Path) -> None:
    root = sets_root / "nsynth"
    clips = read_manifest(root / "manifest.csv")
    info = read_json(root / "corpus.json")
    midi = {"C4": 60, "D4": 62, "E4": 64, "F4": 65}
    for c in clips:
        dev = (float(c.extra["measured_midi"]) - midi[c.intent] + 6) % 12 - 6
        assert abs(dev) <= 0.5 and int(c.extra["program"]) < 112
    assert all(r["reason"] for r in info["rejected"])
    unseen = {c.speaker for c in clips if c.split == "unseen"}
    assert any(s.startswith("fluidr3-") for s in unseen), "held-out programs"
    programs = {split: {c.extra["program"] for c in clips if c.split == split} for split in
                ("train", "unseen")}  # fmt: skip
    assert not programs["train"] & programs["unseen"], "a held-out program heard in training"
    for font in (f["label"] for f in info["soundfonts"] if f["role"] == "unseen"):
        assert not any(c.extra["soundfont"] == font for c in clips if c.split == "train")


def test_pitch_check_accepts_octaves_and_rejects_wrong_notes() -> None:
    sr = 16000
    t = np.arange(sr) / sr
    c5 = (0.5 * np.sin(2 * np.pi * 523.25 * t)).astype(np.float32)
    ok = check_pitch(c5, sr, 60, 0.6)
    assert ok.ok and ok.octave == 1
    bad = check_pitch(c5, sr, 62, 0.6)
    assert not bad.ok and "wrong pitch" in bad.reason
    assert "silent" in check_pitch(np.zeros(sr, np.float32), sr, 60, 0.6).reason
    from difvar.audio.notes import SOUNDFONTS

    piano = render_note(SOUNDFONTS[0], 0, 64, 100, 0.4, MFCCConfig())
    assert check_pitch(piano, sr, 64, 0.4).ok


def test_mix_sets_keep_source_splits(sets_root: Path) -> None:
    from difvar.audio.mix import MIX_DESK, MIX_ROW

    for spec in (MIX_ROW, MIX_DESK):
        clips = read_manifest(sets_root / spec.name / "manifest.csv")
        sources = {m.set: read_manifest(sets_root / m.set / "manifest.csv") for m in
                   [s for ss in spec.sources.values() for s in ss]}  # fmt: skip
        split_of = {(name, c.path): c.split for name, cs in sources.items() for c in cs}
        for intent, srcs in spec.sources.items():
            got = {c.extra["source_set"] for c in clips if c.intent == intent}
            assert got == {s.set for s in srcs}, (spec.name, intent)
        for c in clips:
            assert split_of[(c.extra["source_set"], c.extra["source_path"])] == c.split
    row = read_manifest(sets_root / "mix-row" / "manifest.csv")
    kinds = {c.extra["source_set"] for c in row if c.intent == "first block"}
    assert kinds == {"wordset", "nsynth", "ambient"}


def test_options_that_do_not_apply_are_refused(tmp_path: Path) -> None:
    with pytest.raises(TypeError, match="n_espeak"):
        build_corpus("nsynth", tmp_path / "n", n_espeak=3, progress=False)
    with pytest.raises(KeyError, match="unknown sound set"):
        build_corpus("no-such-set", tmp_path / "x")
