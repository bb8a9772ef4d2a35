"""The hybrid sound front end end to end: pairs, Dif-VAR, the worlds and a person's recordings
all carry what pocketsphinx hears after the MFCC, and a mismatch is refused in one line."""

from __future__ import annotations

from pathlib import Path

import numpy as np
from typer.testing import CliRunner

from difvar.audio import read_manifest
from difvar.audio.asr import PocketSphinxASR
from difvar.audio.features import DEFAULT_MFCC, load_audio
from difvar.audio.vad import prepare_recording
from difvar.audio.words import word_vector
from difvar.cli import app
from difvar.envs import make_env
from difvar.representation import load_pairs, load_representation
from difvar.representation.user_pairs import sound_features

BINS = 16
M = DEFAULT_MFCC.n_mfcc


def test_a_hybrid_robot_is_trained_and_hears_a_person(wordset: Path, tmp_path: Path) -> None:
    runner = CliRunner()
    pairs, rep, run = tmp_path / "p.h5", tmp_path / "rep", tmp_path / "run"
    res = runner.invoke(app, ["collect", "--out", str(pairs), "--n", "64", "--word-bins", "16"])
    assert res.exit_code == 0, res.output
    data = load_pairs(pairs)
    assert data.sounds.shape[1:] == (DEFAULT_MFCC.n_frames, M + BINS)
    assert int(data.attrs["word_bins"]) == BINS
    heard = data.sounds[:, 0, M:]
    silent = ~data.sounds[:, :, :M].reshape(len(data), -1).any(1)
    assert not heard[silent].any()  # "no sound" stays all zeros
    norms = np.linalg.norm(heard[~silent], axis=1)
    assert np.all((np.abs(norms - 1) < 1e-5) | (norms == 0))  # a transcript or nothing heard
    res = runner.invoke(
        app,
        [
            "train-rep",
            "--pairs",
            str(pairs),
            "--out",
            str(rep),
            "--epochs",
            "1",
            "--batch-size",
            "32",
        ],  # fmt: skip
    )
    assert res.exit_code == 0, res.output
    assert load_representation(rep / "rep.pt").cfg.word_bins == BINS
    base = ["train-rl", "--out", str(run), "--rep", str(rep), "--steps", "64", "--n-envs", "1"]
    res = runner.invoke(app, base)  # worlds without the words: refused, with the option to use
    assert res.exit_code == 2 and len(res.output.strip().splitlines()) == 1, res.output
    assert "word_bins=16" in res.output and not run.exists()
    res = runner.invoke(app, [*base, "--env-option", "word_bins=16"])
    assert res.exit_code == 0, res.output
    env = make_env("row", word_bins=BINS)
    try:
        assert env.observation_space["goal_sound"].shape == (DEFAULT_MFCC.n_frames, M + BINS)
    finally:
        env.close()
    res = runner.invoke(
        app, ["evaluate", "--run", str(run), "--episodes-per-intent", "1", "--seeds", "1"]
    )
    assert res.exit_code == 0, res.output
    # a person's recording: the MFCC of the command and what the recogniser hears in it
    clip = next(c for c in read_manifest(wordset / "manifest.csv") if c.split == "unseen")
    sound = sound_features(wordset / clip.path, word_bins=BINS)
    assert sound.shape == (DEFAULT_MFCC.n_frames, M + BINS)
    np.testing.assert_array_equal(sound[:, :M], sound_features(wordset / clip.path))
    said = prepare_recording(load_audio(wordset / clip.path, DEFAULT_MFCC.sample_rate))
    expected = word_vector(PocketSphinxASR().transcribe(said), BINS)
    for t in (0, DEFAULT_MFCC.n_frames - 1):
        np.testing.assert_allclose(sound[t, M:], expected)
