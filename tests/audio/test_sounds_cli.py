"""``difvar sounds`` commands, run as a user would (tiny sizes)."""

from pathlib import Path

import pytest
from PIL import Image
from sound_fixtures import make_gsc, tone, write, write_bad
from typer.testing import CliRunner

from difvar.audio.cli import app

runner = CliRunner()


@pytest.fixture(scope="module")
def ambient(tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("cli") / "ambient"
    res = runner.invoke(
        app,
        ["build", "ambient", "--out", str(out), "--n-families", "3", "--clips-per-family", "2",
         "--real-takes", "2", "--jobs", "1"],
    )  # fmt: skip
    assert res.exit_code == 0, res.output
    assert "built" in res.output and "unseen:" in res.output
    return out


def test_list_names_every_set() -> None:
    res = runner.invoke(app, ["list"])
    assert res.exit_code == 0
    for name in ("wordset", "fsc", "gsc-objects", "synthetic", "nsynth", "ambient", "mix-row"):
        assert name in res.output


def test_check_passes_on_a_built_set(ambient: Path) -> None:
    res = runner.invoke(app, ["check", str(ambient)])
    assert res.exit_code == 0, res.output
    assert "0 errors, 0 warnings" in res.output


def test_check_fails_and_names_each_bad_file(tmp_path: Path) -> None:
    write(tmp_path / "fine.wav", tone(22050, 0.5, 300), 22050)
    write_bad(tmp_path / "broken.wav", "corrupt")
    write_bad(tmp_path / "zero-bytes.wav", "empty")
    res = runner.invoke(app, ["check", str(tmp_path), "--verbose"])
    assert res.exit_code == 1
    assert "broken.wav: cannot decode" in res.output
    assert "zero-bytes.wav: empty" in res.output
    assert "converted:" in res.output and "22050->16000 Hz" in res.output


def test_show_writes_a_spectrogram_grid(ambient: Path, tmp_path: Path) -> None:
    png = tmp_path / "ambient.png"
    res = runner.invoke(app, ["show", str(ambient), "--out", str(png), "--per-cell", "2"])
    assert res.exit_code == 0, res.output
    with Image.open(png) as im:
        w, h = im.size
    assert w > 400 and h > 300


def test_import_gsc_and_report_problems(tmp_path: Path) -> None:
    make_gsc(tmp_path / "gsc")
    out = tmp_path / "gsc-real"
    res = runner.invoke(app, ["import", "gsc", str(tmp_path / "gsc"), "--out", str(out),
                              "--intents", "house", "--jobs", "1"])  # fmt: skip
    assert res.exit_code == 0, res.output
    assert "imported" in res.output and "clips of other intents not imported" in res.output
    assert (out / "manifest.csv").is_file()
    res = runner.invoke(
        app, ["import", "gsc", str(tmp_path / "gsc"), "--out", str(out), "--jobs", "1"]
    )
    assert "1 files with problems" in res.output and "eeee5555_nohash_0.wav" in res.output


def test_bad_arguments_are_clear_errors(tmp_path: Path) -> None:
    res = runner.invoke(app, ["build", "nsynth", "--out", str(tmp_path / "n"), "--n-espeak", "3"])
    assert res.exit_code == 2 and "do not apply" in res.output
    res = runner.invoke(
        app, ["build", "wordset", "--out", str(tmp_path / "w"), "--neural-takes", "-1"]
    )
    assert res.exit_code == 2 and "--neural-takes must be >= 0" in res.output
    res = runner.invoke(app, ["build", "nope"])
    assert res.exit_code == 2 and "'nope' is not one of 'wordset'" in res.output
    res = runner.invoke(app, ["import", "us8k", str(tmp_path)])
    assert res.exit_code == 2 and "UrbanSound8K.csv" in res.output
