import json
from pathlib import Path

import pytest
import torch
from checks import assert_rates_add_up
from rl_budgets import TINY_PPO, tiny_rl

from difvar.config import EvalConfig
from difvar.methods import get_method


def test_train_resume_and_evaluate(tiny_rep: Path, tmp_path: Path) -> None:
    method = get_method("difvar-flat")
    cfg = tiny_rl(128)
    run = tmp_path / "run"
    info = method.train(cfg, run, rep=tiny_rep, progress=False)
    assert info["steps"] >= 128
    for f in ("policy.zip", "rep.pt", "config.yaml", "run.json"):
        assert (run / f).is_file(), f
    assert list((run / "checkpoints").glob("ppo_*_steps.zip"))
    # resume to a larger budget continues from the checkpoint
    info2 = method.train(cfg.model_copy(update={"steps": 192}), run, rep=tiny_rep, progress=False)
    assert info2["steps"] >= 192
    # a run killed after a checkpoint (no run.json of that segment) keeps the time and curve
    # that led to the checkpoint: they come from checkpoints/progress.json
    progress = json.loads((run / "checkpoints" / "progress.json").read_text())
    assert progress["steps"] == info2["steps"] and progress["wall_seconds"] > info["wall_seconds"]
    assert progress["curve"] == info2["curve"]
    (run / "run.json").unlink()
    info3 = method.train(cfg.model_copy(update={"steps": 256}), run, rep=tiny_rep, progress=False)
    assert info3["wall_seconds"] >= progress["wall_seconds"]
    assert info3["curve"][: len(progress["curve"])] == progress["curve"]
    assert len(info3["curve"]) > len(progress["curve"])
    assert info["wall_complete"] and info2["wall_complete"] and info3["wall_complete"]
    # without either record of the segments before the checkpoint, the time says it is partial
    (run / "run.json").unlink()
    (run / "checkpoints" / "progress.json").unlink()
    info4 = method.train(cfg.model_copy(update={"steps": 320}), run, rep=tiny_rep, progress=False)
    assert not info4["wall_complete"] and info4["wall_seconds"] < info3["wall_seconds"]
    res = method.evaluate(
        run, EvalConfig(domain="unseen", episodes_per_intent=2, seeds=1), progress=False
    )
    saved = json.loads((run / "eval-unseen.json").read_text())
    assert saved == json.loads(json.dumps(res))
    assert_rates_add_up(saved)
    assert saved["episodes"] == 8 and len(saved["per_intent"]) == 4
    assert (
        saved["domain"] == "unseen" and saved["env"] == "row" and saved["method"] == "difvar-flat"
    )
    assert saved["label_usage"]["pairs"] > 0


def test_features_policy_trains_resumes_and_evaluates(tiny_rep: Path, tmp_path: Path) -> None:
    """The ``features`` policy (MLP on h^I) end to end: train, resume, evaluate both settings."""
    from difvar.representation import load_representation

    method = get_method("difvar-flat")
    cfg = tiny_rl(ppo=TINY_PPO.model_copy(update={"extractor": "features"}))
    run = tmp_path / "run"
    assert method.train(cfg, run, rep=tiny_rep, progress=False)["steps"] >= 64
    assert (
        method.train(cfg.model_copy(update={"steps": 128}), run, rep=tiny_rep, progress=False)[
            "steps"
        ]
        >= 128
    )
    from stable_baselines3 import PPO

    policy = PPO.load(run / "policy.zip")
    assert "h_image" in policy.observation_space.spaces
    assert "image" not in policy.observation_space.spaces
    h_dim = load_representation(tiny_rep).feature_dim
    assert policy.observation_space["h_image"].shape == (h_dim,)
    table1 = method.evaluate(
        run, EvalConfig(domain="original", episodes_per_intent=1, seeds=1), progress=False
    )
    assert table1["domain"] == "original" and table1["voices"] == "unseen"
    assert (run / "eval-original.json").is_file()
    train_voices = method.evaluate(
        run,
        EvalConfig(domain="original", voices="train", episodes_per_intent=1, seeds=1),
        progress=False,
    )
    assert train_voices["voices"] == "train"
    assert (run / "eval-original-train-voices.json").is_file()


@pytest.mark.parametrize("extractor", ["features-keypoints", "features-grid"])
def test_features_and_pixels_policy_trains_and_evaluates(
    tiny_rep: Path, tmp_path: Path, extractor: str
) -> None:
    """``features-keypoints`` and ``features-grid`` end to end: the policy sees h^I and the
    raw image, trains, evaluates, and the served robot's one-module step gives the policy's own
    greedy action."""
    from stable_baselines3 import PPO

    from difvar.representation import load_representation
    from difvar.serve.robot import ActNet

    method = get_method("difvar-flat")
    ppo = TINY_PPO.model_copy(
        update={
            "extractor": extractor,
            "keypoints": 4,
            "grid_channels": 4,
            "grid_cells": 4,
            "grid_width": 8,
        }
    )
    run = tmp_path / "run"
    assert method.train(tiny_rl(ppo=ppo), run, rep=tiny_rep, progress=False)["steps"] >= 64
    policy = PPO.load(run / "policy.zip")
    assert {"h_image", "image"} <= set(policy.observation_space.spaces)
    res = method.evaluate(
        run, EvalConfig(domain="original", episodes_per_intent=1, seeds=1), progress=False
    )
    assert res["episodes"] == 4
    rep = load_representation(tiny_rep)
    net = ActNet(rep, policy.policy)
    space = policy.observation_space
    image = torch.as_tensor(space["image"].sample()[None])
    robot = torch.as_tensor(space["robot"].sample()[None])
    goal = torch.as_tensor(space["v_goal"].sample()[None])
    empty = torch.zeros(1, 0)
    with torch.no_grad():
        logits, _, _, h, v = net(image, robot, goal, empty, empty, empty)
        obs = {"h_image": h, "image": image, "robot": robot, "v_image": v, "v_goal": goal}
        want = policy.policy.get_distribution(obs).distribution.logits
    torch.testing.assert_close(torch.log_softmax(logits, dim=1), want)  # SB3 normalises


def test_entropy_annealing_follows_its_schedule_across_a_resume(
    tiny_rep: Path, tmp_path: Path
) -> None:
    """``ent_coef_final``: the coefficient falls linearly from ``ent_coef`` between the two steps
    (read back from the saved policies), and a resumed run continues the schedule."""
    import pytest
    from stable_baselines3 import PPO

    ppo = TINY_PPO.model_copy(
        update={
            "ent_coef": 0.02,
            "ent_coef_final": 0.0,
            "ent_anneal_start": 64,
            "ent_anneal_end": 192,
        }  # fmt: skip
    )
    assert [ppo.ent_coef_at(s) for s in (0, 64, 128, 192, 500)] == pytest.approx(
        [0.02, 0.02, 0.01, 0.0, 0.0]
    )
    assert TINY_PPO.ent_coef_at(10**6) == TINY_PPO.ent_coef  # no schedule: constant
    with pytest.raises(ValueError, match="ent_anneal_end 0 must come after"):
        type(TINY_PPO).model_validate({**TINY_PPO.model_dump(), "ent_coef_final": 0.0})
    method = get_method("difvar-flat")
    run = tmp_path / "run"
    cfg = tiny_rl(128, ppo=ppo)
    method.train(cfg, run, rep=tiny_rep, progress=False)
    # the last update of the first call came after the rollout that ended at step 128
    assert PPO.load(run / "policy.zip").ent_coef == pytest.approx(ppo.ent_coef_at(128))
    method.train(cfg.model_copy(update={"steps": 256}), run, rep=tiny_rep, progress=False)
    assert PPO.load(run / "policy.zip").ent_coef == pytest.approx(0.0)
