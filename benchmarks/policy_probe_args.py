"""The command-line options shared by the scripts that drive a trained policy
(``desk_starts.py``, ``stuck_probe.py``)."""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any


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
