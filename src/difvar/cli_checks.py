"""What the ``difvar`` commands check of their inputs and run folders before any work.

A trained run folder is checked whole (:func:`check_trained_run`: its config, a complete policy,
a ``rep.pt`` that fits the config); inputs are recorded with their hashes (:func:`input_record`,
:func:`run_hash`) in the output's ``made-by.json``, so the same arguments resume a run and other
ones are refused (:func:`same_config` for runs made before ``made-by.json``). A refusal is one
line and exit status 2 (:func:`difvar.options.fail`).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from difvar.options import fail


def input_record(path: Path, what: str) -> dict[str, str]:
    """A run input with its hash, for ``made-by.json``; a missing path is a one-line error."""
    from difvar.utils import path_sha256

    if not path.exists():
        fail(f"{path}: no such {what}")
    return {"path": str(path.resolve()), "sha256": path_sha256(path)}


def policy_files(run: Path) -> list[Path]:
    """The trained policies of a run folder (flat: policy.zip; hier: policies/pi*/policy.zip)."""
    flat = run / "policy.zip"
    return [flat] if flat.is_file() else sorted(run.glob("policies/*/policy.zip"))


def check_trained_run(run: Path, option: str = "--run") -> Any:
    """The RL config of a trained run folder; one-line refusals for anything else."""
    from difvar.config import RepTrainConfig, load_config
    from difvar.methods.base import run_config
    from difvar.rl.ppo import readable_zip

    if not run.is_dir():
        fail(f"{option} {run}: no such folder; train a run with `difvar train-rl`")
    if not (run / "config.yaml").is_file():
        fail(f"{option} {run}: not a run folder (no config.yaml); train one with `difvar train-rl`")
    try:
        rl = run_config(run)
    except ValueError:
        try:
            load_config(RepTrainConfig, run / "config.yaml")
        except ValueError:
            raise
        fail(
            f"{option} {run}: a representation folder (made by `difvar train-rep`), not a "
            f"trained policy; train one with `difvar train-rl --rep {run}`"
        )
    policies = policy_files(run)
    if not policies:
        fail(
            f"{option} {run}: no trained policy (policy.zip) in it; the training was killed or "
            "failed: rerun `difvar train-rl` with the same arguments to resume it"
        )
    for pol in policies:
        if not readable_zip(pol):
            fail(f"{pol}: not a complete policy zip file (truncated?); retrain the run")
    if (run / "rep.pt").is_file():
        from difvar.rl.train import rep_mismatches

        bad = rep_mismatches(run / "rep.pt", rl)
        if bad:
            fail(f"{run}: config.yaml and rep.pt disagree ({'; '.join(bad)}); retrain the run")
    return rl


def same_config(folder: Path, cfg: Any, ignore: tuple[str, ...] = ()) -> bool:
    """Whether ``folder/config.yaml`` holds ``cfg`` (fields in ``ignore`` and ``device`` aside)."""
    from difvar.config import load_config

    try:
        old = load_config(type(cfg), folder / "config.yaml")
    except ValueError:
        return False
    skip = {"device", *ignore}
    return old.model_dump(mode="json", exclude=skip) == cfg.model_dump(mode="json", exclude=skip)


def run_hash(run: Path) -> str:
    """A trained run's identity: the hash of its policies and its rep.pt (not its eval files)."""
    import hashlib

    from difvar.utils import file_sha256

    h = hashlib.sha256()
    for f in [*policy_files(run), run / "rep.pt"]:
        if f.is_file():
            h.update(file_sha256(f).encode())
    return h.hexdigest()
