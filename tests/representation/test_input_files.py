"""User files and downloaded datasets that could be silently misread (issue 16): long
recordings, symlinks out of a pair folder, pairs with two bad files, `sounds check FILE`, and
the dataset readers' source grouping, missing listed files and truncated clips.

The dataset trees are tiny copies of the real layouts with the real file names the issue
names (ESC-50's ``4-209698-A-37`` / ``5-209698-A-38``); the audio is generated.
"""

from __future__ import annotations

import csv
import json
from pathlib import Path

import imageio.v2 as imageio
import numpy as np
import pytest
import soundfile as sf
from sound_fixtures import make_gsc, make_us8k, tone, write
from typer.testing import CliRunner

from difvar.audio import read_manifest
from difvar.audio.readers import DatasetLayoutError, import_dataset
from difvar.cli import app
from difvar.representation.user_pairs import UserPairsError, load_user_pairs
from difvar.utils import read_json

runner = CliRunner()


def _image(path: Path) -> None:
    imageio.imwrite(path, np.full((64, 64, 3), 120, np.uint8))


def _import(kind: str, src: Path, out: Path, **kw: object) -> Path:
    return import_dataset(kind, src, out, jobs=1, progress=False, **kw)  # type: ignore[arg-type]


def test_long_recordings_are_refused_or_warned_by_file(tmp_path: Path) -> None:
    sr = 16000
    late = np.zeros(60 * sr, np.float32)
    late[30 * sr : 31 * sr] = tone(sr, 1.0, 300)  # a sound at 30 s of 60 s
    _image(tmp_path / "late.png")
    sf.write(tmp_path / "late.wav", late, sr)
    _image(tmp_path / "endless.png")
    sf.write(tmp_path / "endless.wav", np.tile(tone(sr, 1.0, 300), 121), sr)
    _image(tmp_path / "ok.png")
    sf.write(tmp_path / "ok.wav", tone(sr, 0.8, 300), sr)
    with pytest.raises(UserPairsError) as e:
        load_user_pairs(tmp_path)
    assert [f for f, _ in e.value.problems] == ["endless.wav"]
    assert "121.0 s long" in e.value.problems[0][1] and "trim" in e.value.problems[0][1]
    kept = load_user_pairs(tmp_path, skip_bad=True)
    assert kept.names == ["late", "ok"]
    assert kept.warnings == [("late.wav", "60.0 s long; the command was taken where the voice is")]
    # the late sound is heard, not the silent first second
    assert np.abs(kept.sounds[kept.names.index("late")]).max() > 0


def test_symlinks_out_of_the_folder_and_both_bad_files(tmp_path: Path) -> None:
    outside = tmp_path / "elsewhere"
    outside.mkdir()
    sf.write(outside / "secret.wav", tone(16000, 0.5, 300), 16000)
    pairs = tmp_path / "pairs"
    pairs.mkdir()
    _image(pairs / "a.png")
    (pairs / "a.wav").symlink_to(outside / "secret.wav")
    _image(pairs / "b.png")
    sf.write(pairs / "inner.wav", tone(16000, 0.5, 300), 16000)
    (pairs / "b.wav").symlink_to(pairs / "inner.wav")  # inside: fine
    (pairs / "c.png").write_bytes(b"not a png")
    (pairs / "c.wav").write_bytes(b"not a wav")
    _image(pairs / "inner.png")
    with pytest.raises(UserPairsError) as e:
        load_user_pairs(pairs)
    problems = dict(e.value.problems)
    assert "outside the pair folder" in problems["a.wav"]
    assert "unreadable image" in problems["c.png"] and "c.wav" in problems
    assert "a.png" in problems  # its sound was refused, so it has none
    assert set(problems) == {"a.wav", "a.png", "c.png", "c.wav"}


def test_sounds_check_takes_a_file(tmp_path: Path) -> None:
    wav = write(tmp_path / "x.wav", tone(44100, 0.5, 300), 44100)
    res = runner.invoke(app, ["sounds", "check", str(wav), "--verbose"])
    assert res.exit_code == 0 and "1 clips checked: 0 errors" in res.output, res.output
    assert "44100->16000 Hz" in res.output
    (tmp_path / "bad.wav").write_bytes(b"RIFF")
    res = runner.invoke(app, ["sounds", "check", str(tmp_path / "bad.wav")])
    assert res.exit_code == 1 and "bad.wav" in res.output and "1 errors" in res.output
    res = runner.invoke(app, ["sounds", "check", str(tmp_path / "nosuch.wav")])
    assert res.exit_code == 2 and "no such file or folder" in res.output


def _esc50(root: Path) -> None:
    rows = [
        ["4-209698-A-37", 4, 37, "clock_alarm", 209698],
        ["5-209698-A-38", 5, 38, "clock_tick", 209698],
        ["1-100038-A-14", 1, 38, "clock_tick", 100038],
        ["2-100648-A-37", 2, 37, "clock_alarm", 100648],
        ["5-200334-A-37", 5, 37, "clock_alarm", 200334],
    ]
    (root / "meta").mkdir(parents=True)
    with (root / "meta" / "esc50.csv").open("w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["filename", "fold", "target", "category", "esc10", "src_file", "take"])
        for name, fold, target, cat, src in rows:
            write(root / "audio" / f"{name}.wav", tone(44100, 5.0, 1500 + target, 0.02), 44100)
            w.writerow([f"{name}.wav", fold, target, cat, "False", src, "A"])


def test_esc50_source_never_crosses_the_split(tmp_path: Path) -> None:
    _esc50(tmp_path / "esc")
    out = _import("esc50", tmp_path / "esc", tmp_path / "e", intents=("clock alarm", "clock tick"))
    split = {c.extra["source"].split("/")[-1]: c.split for c in read_manifest(out / "manifest.csv")}
    assert split["4-209698-A-37.wav"] == split["5-209698-A-38.wav"] == "unseen"
    assert split["1-100038-A-14.wav"] == split["2-100648-A-37.wav"] == "train"
    assert read_json(out / "corpus.json")["sources_moved_to_unseen"] == ["fs209698"]
    # the default intent alone: the source has no clip in fold 5, it stays in train
    alone = _import("esc50", tmp_path / "esc", tmp_path / "e1")
    split = {
        c.extra["source"].split("/")[-1]: c.split for c in read_manifest(alone / "manifest.csv")
    }
    assert split["4-209698-A-37.wav"] == "train"


def test_us8k_source_grouping_and_truncated_clips(tmp_path: Path) -> None:
    root = tmp_path / "us8k"
    make_us8k(root)
    meta = root / "metadata" / "UrbanSound8K.csv"
    rows = list(csv.reader(meta.open()))
    # fsID 103 (dog bark, fold 1) also has a siren slice in fold 2; one slice is truncated
    rows.append(["103-8-0-1.wav", 103, 0.0, 4.0, 1, 2, 8, "siren"])
    write(root / "audio" / "fold2" / "103-8-0-1.wav", tone(44100, 1.0, 800), 44100)
    with meta.open("w", newline="") as f:
        csv.writer(f).writerows(rows)
    out = _import("us8k", root, tmp_path / "u", unseen_folds=(1,), all_intents=True)
    clips = read_manifest(out / "manifest.csv")
    by_file = {Path(c.extra["source"]).name: c for c in clips}
    assert by_file["103-8-0-1.wav"].split == "unseen" and by_file["103-3-0-0.wav"].split == "unseen"
    train = {c.speaker for c in clips if c.split == "train"}
    unseen = {c.speaker for c in clips if c.split == "unseen"}
    assert train and not train & unseen
    problems = {Path(p["path"]).name: p for p in read_json(out / "corpus.json")["problem_list"]}
    assert "decoded 1.00 s but the metadata says 4.00 s" in problems["103-8-0-1.wav"]["reason"]
    assert problems["103-8-0-1.wav"]["severity"] == "warning"


def test_gsc_missing_listed_file_is_reported(tmp_path: Path) -> None:
    make_gsc(tmp_path / "gsc")
    (tmp_path / "gsc" / "one" / "dddd4444_nohash_0.wav").unlink()  # listed in testing_list.txt
    out = _import("gsc", tmp_path / "gsc", tmp_path / "g")
    problems = {Path(p["path"]).name + p["path"].split("/")[-2]: p["reason"]
                for p in read_json(out / "corpus.json")["problem_list"]}  # fmt: skip
    assert "listed in testing_list.txt but file not found" in problems["dddd4444_nohash_0.wavone"]


def test_nsynth_message_and_import_help(tmp_path: Path) -> None:
    part = tmp_path / "my-notes"
    (part / "audio").mkdir(parents=True)
    (part / "examples.json").write_text(json.dumps({}))
    with pytest.raises(DatasetLayoutError, match="--split train"):
        _import("nsynth", part, tmp_path / "n")
    res = runner.invoke(app, ["sounds", "import", "--help"], env={"COLUMNS": "200"})
    for layout in ("validation_list.txt", "UrbanSound8K.csv", "esc50.csv", "examples.json",
                   "_data.csv", "--split"):  # fmt: skip
        assert layout in res.output, layout
