"""The hybrid sound front end end to end: pairs, Dif-VAR, the worlds and a person's recordings
all carry what pocketsphinx hears after the MFCC, and a mismatch is refused in one line."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import torch
from typer.testing import CliRunner

from difvar.audio import read_manifest
from difvar.audio.asr import PocketSphinxASR
from difvar.audio.features import DEFAULT_MFCC, load_audio
from difvar.audio.vad import prepare_recording
from difvar.audio.words import run_hearing_lm, set_commands_lm, word_vector
from difvar.cli import app
from difvar.config import RLConfig, load_config
from difvar.envs import make_env
from difvar.representation import load_pairs, load_representation
from difvar.representation.train import start_from
from difvar.representation.user_pairs import sound_features
from difvar.utils import read_json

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


def test_a_robot_that_listens_for_its_commands(wordset: Path, tmp_path: Path) -> None:
    runner = CliRunner()
    plain, heard = tmp_path / "plain.h5", tmp_path / "heard.h5"
    commands = ["--word-bins", str(BINS), "--env-option", "word_lm=commands"]
    for out, extra in ((plain, []), (heard, commands)):
        res = runner.invoke(app, ["collect", "--out", str(out), "--n", "48", *extra])
        assert res.exit_code == 0, res.output
    bad = runner.invoke(app, ["collect", "--out", str(tmp_path / "x.h5"), "--n", "8",
                              "--env-option", "word_lm=english"])  # fmt: skip
    assert bad.exit_code == 2 and "word_lm must be one of general, commands" in bad.output
    lm = set_commands_lm(wordset)
    data = load_pairs(heard)
    words = data.sounds[~data.empty][:, 0, M:]
    taught = {tuple(word_vector(t, BINS)) for t in lm.texts}
    assert {tuple(w) for w in words} <= taught  # every sound heard as one of the taught commands
    rep0, rep1 = tmp_path / "rep0", tmp_path / "rep1"
    one_epoch = ["--epochs", "1", "--batch-size", "16"]
    res = runner.invoke(app, ["train-rep", "--pairs", str(plain), "--out", str(rep0), *one_epoch])
    assert res.exit_code == 0, res.output
    base = load_representation(rep0 / "rep.pt")
    grown = start_from(base, base.cfg.model_copy(update={"word_bins": BINS, "word_lm": "commands"}))
    kept = base.state_dict()
    for k, v in grown.state_dict().items():  # the init's weights, and a fresh word branch
        assert k.startswith("f_sound.words.") or torch.equal(v, kept[k]), k
    assert any(k.startswith("f_sound.words.") for k in grown.state_dict())
    res = runner.invoke(
        app,
        ["train-rep", "--pairs", str(heard), "--out", str(rep1), "--init", str(rep0), *one_epoch],
    )
    assert res.exit_code == 0, res.output
    model = load_representation(rep1 / "rep.pt")
    assert (model.cfg.word_bins, model.cfg.word_lm) == (BINS, "commands")
    run = tmp_path / "run"
    rl = ["train-rl", "--out", str(run), "--rep", str(rep1), "--steps", "64", "--n-envs", "1"]
    res = runner.invoke(app, [*rl, "--env-option", f"word_bins={BINS}"])  # general English
    assert res.exit_code == 2 and len(res.output.strip().splitlines()) == 1, res.output
    assert "word_lm=commands" in res.output and not run.exists()
    res = runner.invoke(
        app, [*rl, "--env-option", f"word_bins={BINS}", "--env-option", "word_lm=commands"]
    )
    assert res.exit_code == 0, res.output
    rl_cfg = load_config(RLConfig, run / "config.yaml")
    assert run_hearing_lm(rl_cfg.sounds, rl_cfg.word_bins, rl_cfg.word_lm) == lm
    # a trained MFCC-only robot gets the new hearing and keeps its policy byte for byte
    old_run, hearing, kept = tmp_path / "old-run", tmp_path / "hearing", tmp_path / "kept"
    res = runner.invoke(app, ["train-rl", "--out", str(old_run), "--rep", str(rep0), *rl[5:]])
    assert res.exit_code == 0, res.output
    res = runner.invoke(
        app,
        ["train-rep", "--pairs", str(heard), "--out", str(hearing), "--init", str(old_run),
         "--train-branches", "sound", "--sound-augment", "1", "--sound-branch-dropout", "0.5",
         *one_epoch],
    )  # fmt: skip
    assert res.exit_code == 0, res.output
    keep = ["keep-policy", "--run", str(old_run), "--out", str(kept), "--rep"]
    res = runner.invoke(app, [*keep, str(rep1)])  # both branches trained: the policy's inputs moved
    assert res.exit_code == 2 and "image branch is not the run's" in res.output, res.output
    assert len(res.output.strip().splitlines()) == 1 and not kept.exists()
    res = runner.invoke(app, [*keep, str(hearing)])
    assert res.exit_code == 0, res.output
    assert (kept / "policy.zip").read_bytes() == (old_run / "policy.zip").read_bytes()
    assert read_json(kept / "run.json")["pairs_file"] == str(heard.resolve())  # D_old has words
    kept_cfg = load_config(RLConfig, kept / "config.yaml")
    assert (kept_cfg.word_bins, kept_cfg.word_lm) == (BINS, "commands")
    res = runner.invoke(
        app, ["evaluate", "--run", str(kept), "--episodes-per-intent", "1", "--seeds", "1"]
    )
    assert res.exit_code == 0, res.output
    # a person's recording is heard with the same model as the world's sounds
    clip = next(c for c in read_manifest(wordset / "manifest.csv") if c.split == "unseen")
    sound = sound_features(wordset / clip.path, word_bins=BINS, lm=lm)
    said = prepare_recording(load_audio(wordset / clip.path, DEFAULT_MFCC.sample_rate))
    np.testing.assert_allclose(
        sound[0, M:], word_vector(PocketSphinxASR(lm=lm).transcribe(said), BINS)
    )
