"""Readers of the public datasets, on tiny trees in their exact layouts (generated audio)."""

from pathlib import Path

import numpy as np
import pytest
import soundfile as sf
from sound_fixtures import make_esc50, make_fsc, make_gsc, make_nsynth, make_us8k

from difvar.audio import SoundBank, read_manifest
from difvar.audio.check import check_dir
from difvar.audio.convert import window_seconds
from difvar.audio.readers import DatasetLayoutError, import_dataset
from difvar.utils import read_json


def _import(kind: str, src: Path, out: Path, **kw: object) -> Path:
    return import_dataset(kind, src, out, jobs=1, progress=False, **kw)  # type: ignore[arg-type]


def _assert_converted(root: Path) -> None:
    for c in read_manifest(root / "manifest.csv"):
        info = sf.info(str(root / c.path))
        assert info.samplerate == 16000 and info.channels == 1
        assert info.duration <= window_seconds() + 1e-3
        assert c.path.startswith(f"clips/{c.split}/")


def test_fsc_keeps_split_maps_intents_and_reports_bad_files(tmp_path: Path) -> None:
    bad = make_fsc(tmp_path / "fsc")
    out = _import("fsc", tmp_path / "fsc", tmp_path / "fsc-real")
    clips = read_manifest(out / "manifest.csv")
    info = read_json(out / "corpus.json")
    # the paper's five intents, in env order; "increase volume" is not imported but counted
    assert info["intents"][0] == "activate light" and info["other_intent_clips_not_imported"] == 1
    assert list(dict.fromkeys(c.intent for c in clips)) == [
        "activate light", "deactivate light", "activate music", "deactivate music", "bring shoes"
    ]  # fmt: skip
    assert {c.speaker for c in clips if c.split == "train"} == {"spkA", "spkB"}
    assert {c.speaker for c in clips if c.split == "unseen"} == {"spkC", "spkD"}
    assert {c.extra["dataset_split"] for c in clips if c.split == "unseen"} == {"valid", "test"}
    # bad files are reported with the reason, never silently dropped
    problems = {Path(p["path"]).name: p["reason"] for p in info["problem_list"]}
    assert {Path(b).name for b in bad.values()} == set(problems)
    assert "cannot decode" in problems["corrupt.wav"]
    assert "empty" in problems["empty.wav"]
    assert "silent" in problems["silent.wav"]
    assert "corrupt.wav" in (out / "problems.csv").read_text()
    # rates 8 / 22.05 / 44.1 / 48 kHz and stereo were converted; the 3 s sentence was fitted
    _assert_converted(out)
    conv = {c.extra["text"]: c.extra["converted"] for c in clips}
    assert (
        "44100->16000 Hz" in conv["Switch off the lamp"] and "mono" in conv["Switch off the lamp"]
    )
    assert "8000->16000 Hz" in conv["Play the music"]
    assert "sped-up" in conv["Bring me my shoes"] or "cropped" in conv["Bring me my shoes"]
    bank = SoundBank(out, "unseen")
    assert bank.features.shape[1:] == (100, 40)
    assert check_dir(out).ok


def test_gsc_lists_define_unseen_and_speaker_from_file_name(tmp_path: Path) -> None:
    make_gsc(tmp_path / "gsc")
    out = _import("gsc", tmp_path / "gsc", tmp_path / "g")
    clips = read_manifest(out / "manifest.csv")
    assert [i for i in dict.fromkeys(c.intent for c in clips)] == ["zero", "one", "two", "three"]
    assert {c.speaker for c in clips if c.split == "unseen"} == {"cccc3333", "dddd4444"}
    assert {c.speaker for c in clips if c.split == "train"} == {"aaaa1111", "bbbb2222"}
    info = read_json(out / "corpus.json")
    assert info["problems"] == 1 and "eeee5555" in info["problem_list"][0]["path"]
    # one speaker says several words: file names must not collide
    assert len({c.path for c in clips}) == len(clips) == 16
    objects = _import("gsc", tmp_path / "gsc", tmp_path / "o", intents=("house",))
    assert {c.intent for c in read_manifest(objects / "manifest.csv")} == {"house"}
    with pytest.raises(DatasetLayoutError, match="bird"):
        _import("gsc", tmp_path / "gsc", tmp_path / "x", intents=("house", "bird"))


def test_nsynth_pitch_names_and_held_out_instruments(tmp_path: Path) -> None:
    make_nsynth(tmp_path / "nsynth")
    out = _import("nsynth", tmp_path / "nsynth", tmp_path / "n")
    clips = read_manifest(out / "manifest.csv")
    assert list(dict.fromkeys(c.intent for c in clips)) == ["C4", "D4", "E4", "F4"]
    assert {c.speaker for c in clips if c.split == "unseen"} == {"flute_synthetic_003"}
    assert all("cropped 4.00" in c.extra["converted"] for c in clips)
    _assert_converted(out)
    every = _import("nsynth", tmp_path / "nsynth", tmp_path / "n2", all_intents=True)
    assert "G4" in {c.intent for c in read_manifest(every / "manifest.csv")}


def test_us8k_and_esc50_folds(tmp_path: Path) -> None:
    make_us8k(tmp_path / "us8k")
    out = _import("us8k", tmp_path / "us8k", tmp_path / "u")
    clips = read_manifest(out / "manifest.csv")
    assert {c.intent for c in clips} == {"dog bark", "jackhammer"}
    assert {c.extra["fold"] for c in clips if c.split == "unseen"} == {"10"}
    assert not {c.speaker for c in clips if c.split == "train"} & {
        c.speaker for c in clips if c.split == "unseen"
    }
    _assert_converted(out)
    two = _import("us8k", tmp_path / "us8k", tmp_path / "u2", unseen_folds=(2, 10))
    assert {
        c.extra["fold"] for c in read_manifest(two / "manifest.csv") if c.split == "unseen"
    } == {
        "2",
        "10",
    }
    make_esc50(tmp_path / "esc")
    esc = _import("esc50", tmp_path / "esc", tmp_path / "e")
    e = read_manifest(esc / "manifest.csv")
    assert {c.intent for c in e} == {"clock alarm"}
    assert {c.speaker for c in e if c.split == "unseen"} == {"fs1003"}


def test_no_copy_points_into_the_dataset_and_check_flags_long_clips(tmp_path: Path) -> None:
    make_esc50(tmp_path / "esc")
    out = _import("esc50", tmp_path / "esc", tmp_path / "e", copy=False)
    clips = read_manifest(out / "manifest.csv")
    assert all(Path(c.path).is_absolute() and Path(c.path).is_file() for c in clips)
    assert not (out / "clips").exists()
    SoundBank(out, "train")  # features computed from the dataset's own files
    report = check_dir(out)
    assert report.warnings and not report.errors
    assert all("MFCC window" in p.reason for p in report.warnings)


def test_wrong_layout_says_what_is_missing(tmp_path: Path) -> None:
    (tmp_path / "empty").mkdir()
    with pytest.raises(DatasetLayoutError, match="UrbanSound8K.csv"):
        _import("us8k", tmp_path / "empty", tmp_path / "o")
    with pytest.raises(DatasetLayoutError, match="train_data.csv"):
        (tmp_path / "empty" / "data").mkdir()
        _import("fsc", tmp_path / "empty", tmp_path / "o")


def test_check_dir_on_a_plain_folder(tmp_path: Path) -> None:
    from sound_fixtures import tone, write, write_bad

    write(tmp_path / "ok48k.wav", tone(48000, 0.5, 300), 48000, stereo=True)
    write(tmp_path / "long.wav", tone(16000, 4.0, 300, noise=0.2), 16000)
    write_bad(tmp_path / "broken.wav", "corrupt")
    write_bad(tmp_path / "nothing.wav", "empty")
    write_bad(tmp_path / "quiet.wav", "silent")
    report = check_dir(tmp_path)
    by = {Path(p.path).name: p for p in report.problems}
    assert set(by) == {"long.wav", "broken.wav", "nothing.wav", "quiet.wav"}
    assert by["long.wav"].severity == "warning" and by["broken.wav"].severity == "error"
    assert [Path(p).name for p, _ in report.conversions] == ["ok48k.wav"]
    assert not report.ok
    assert np.isclose(report.clips, 5)
