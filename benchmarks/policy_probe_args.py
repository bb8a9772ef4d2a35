"""The command-line options, and the loading of a run, shared by the scripts that drive a
trained policy (``desk_starts.py``, ``stuck_probe.py``, ``row_real_endings.py``), and the
writing of a probe's result JSON (also ``case_probe.py``, ``approach_probe.py``)."""

from __future__ import annotations

import argparse
import time
from pathlib import Path
from typing import Any

import torch
from stable_baselines3 import PPO
from torch import nn

from difvar.config import RLConfig
from difvar.methods.base import run_config
from difvar.representation import load_representation
from difvar.representation.train import REP_FILE
from difvar.rl.ppo import POLICY_FILE
from difvar.utils import write_json


def policy_probe_parser(doc: str, what: str, episodes: int) -> argparse.ArgumentParser:
    """``--run`` (``what``), ``--voices``, ``--episodes`` (default ``episodes``), ``--stochastic``
    and ``--tag``; a script adds its own options."""
    ap = argparse.ArgumentParser(description=doc, formatter_class=argparse.RawTextHelpFormatter)
    ap.add_argument("--run", type=Path, required=True, help=what)
    ap.add_argument("--voices", default="train", choices=("train", "unseen"))
    ap.add_argument("--episodes", type=int, default=episodes, help="episodes per goal intent")
    ap.add_argument("--stochastic", action="store_true", help="sample actions")
    ap.add_argument("--tag", default="")
    return ap


def probe_header(args: argparse.Namespace, actions: str) -> dict[str, Any]:
    """The result JSON's first fields: the run, the voices, the episodes and the actions."""
    return {
        "run": str(args.run),
        "voices": args.voices,
        "episodes_per_intent": args.episodes,
        "actions": actions,
    }


def result_path(results: Path, name: str, tag: str) -> Path:
    """``results/<name>[_<tag>].json``."""
    return results / f"{name}{'_' + tag if tag else ''}.json"


def write_probe_result(results: Path, name: str, tag: str, res: dict[str, Any], t0: float) -> Path:
    """Add ``wall_seconds`` since ``t0`` (``time.time()``) to ``res``, write it to
    :func:`result_path` atomically, print it and where it went; returns the path."""
    res["wall_seconds"] = round(time.time() - t0, 1)
    out = result_path(results, name, tag)
    write_json(out, res)
    print(res)
    print(f"wrote {out}")
    return out


def load_policy_run(
    run: Path, env: str | None = None, policy: bool = True
) -> tuple[RLConfig, nn.Module, PPO | None]:
    """A flat policy folder's config, its frozen Dif-VAR and (with ``policy``) its PPO policy,
    on the CPU with one torch thread; with ``env``, a run of another world is refused."""
    rl = run_config(run)
    if env is not None and rl.env != env:
        raise SystemExit(f"--run {run}: a {rl.env} run; this probe is for {env} runs")
    torch.set_num_threads(1)
    rep = load_representation(run / REP_FILE, "cpu")
    return rl, rep, PPO.load(run / POLICY_FILE, device="cpu") if policy else None
