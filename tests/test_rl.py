import json
from pathlib import Path

from difvar.config import EvalConfig, PPOConfig, RLConfig
from difvar.methods import get_method


def test_train_resume_and_evaluate(tiny_rep: Path, tmp_path: Path) -> None:
    method = get_method("difvar-flat")
    cfg = RLConfig(
        steps=128,
        n_envs=2,
        vec_env="dummy",
        checkpoint_every=64,
        ppo=PPOConfig(n_steps=32, batch_size=32, n_epochs=1),
    )
    run = tmp_path / "run"
    info = method.train(cfg, run, rep=tiny_rep, progress=False)
    assert info["steps"] >= 128
    for f in ("policy.zip", "rep.pt", "config.yaml", "run.json"):
        assert (run / f).is_file(), f
    assert list((run / "checkpoints").glob("ppo_*_steps.zip"))
    # resume to a larger budget continues from the checkpoint
    info2 = method.train(cfg.model_copy(update={"steps": 192}), run, rep=tiny_rep, progress=False)
    assert info2["steps"] >= 192
    res = method.evaluate(
        run, EvalConfig(domain="unseen", episodes_per_intent=2, seeds=1), progress=False
    )
    saved = json.loads((run / "eval-unseen.json").read_text())
    assert saved == json.loads(json.dumps(res))
    assert 0.0 <= saved["success_rate"] <= 1.0
    assert saved["episodes"] == 8 and len(saved["per_intent"]) == 4
    assert (
        saved["domain"] == "unseen" and saved["env"] == "row" and saved["method"] == "difvar-flat"
    )
    assert saved["label_usage"]["pairs"] > 0
