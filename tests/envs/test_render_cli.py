from pathlib import Path

import imageio.v2 as imageio
import pytest
from typer.testing import CliRunner

from difvar.cli import app


@pytest.mark.parametrize(
    ("env", "domain", "frames"),
    [("desk", "unseen", 101), ("home", "original", None), ("row-real", "unseen", 41)],
)
def test_render_records_an_oracle_episode(
    env: str, domain: str, frames: int | None, env_sounds: str, data_root: Path, tmp_path: Path
) -> None:
    # frames: reset + one per step (Home stops at success); the GIF writer merges repeats.
    out = tmp_path / f"{env}.gif"
    corpus = str(data_root / "sounds" / env_sounds)  # the tests' own set: not a registered name
    args = ["render", "--env", env, "--domain", domain, "--sounds-dir", corpus]
    r = CliRunner().invoke(app, [*args, "--out", str(out), "--size", "32", "--intent", "0"])
    assert r.exit_code == 0, r.output
    assert "success 1/1" in " ".join(r.output.split())
    if frames is not None:
        assert f"wrote {frames} frames" in r.output
    video = imageio.mimread(out)
    assert video[0].shape[:2] == (32, 32) and 2 <= len(video) <= 101


def test_render_rejects_bad_arguments(env_sounds: str, data_root: Path, tmp_path: Path) -> None:
    runner = CliRunner()
    r = runner.invoke(app, ["render", "--env", "nope", "--out", str(tmp_path / "a.gif")])
    assert r.exit_code == 2 and "'nope' is not one of 'row', 'desk', 'home', 'row-real'" in r.output
    r = runner.invoke(app, ["render", "--env", "desk", "--out", str(tmp_path / "a.avi")])
    assert r.exit_code != 0 and ".gif" in r.output
    r = runner.invoke(
        app,
        [
            "render",
            "--env",
            "desk",
            "--sounds-dir",
            str(data_root / "sounds" / env_sounds),
            "--intent",
            "7",
            "--out",
            str(tmp_path / "a.gif"),
        ],
    )
    assert r.exit_code != 0 and "intent" in r.output


def test_render_takes_world_options(env_sounds: str, data_root: Path, tmp_path: Path) -> None:
    corpus = str(data_root / "sounds" / env_sounds)
    base = ["render", "--env", "row-real", "--sounds-dir", corpus, "--size", "32", "--intent", "1"]
    frames = {}
    for view in ("front", "side"):
        out = tmp_path / f"{view}.gif"
        r = CliRunner().invoke(
            app, [*base, "--env-option", f"camera_view={view}", "--out", str(out)]
        )
        assert r.exit_code == 0, r.output
        frames[view] = imageio.mimread(out)[0]
    assert (frames["front"] != frames["side"]).any()  # the same scene seen from elsewhere
    r = CliRunner().invoke(app, [*base, "--env-option", "camera_view=top", "--out", "x.gif"])
    assert r.exit_code == 2 and "camera_view 'top': choose from" in " ".join(r.output.split())
    r = CliRunner().invoke(app, [*base, "--env-option", "zoom=2", "--out", "x.gif"])
    assert r.exit_code == 2 and "row-real has no such option" in " ".join(r.output.split())
