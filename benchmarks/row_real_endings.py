"""Where do a Row-real policy's episodes end? At the goal's object, beside it, or elsewhere.

    python benchmarks/row_real_endings.py --run checkpoints/row-real-aligned-goalaug/policy \
        [--voices train] [--episodes 25] [--stochastic] [--tag rr-goalaug-train]

Row-real's episode ends in a grasp from wherever the gripper is, so a failure is a gripper that
is not in a pre-grasp pose of the goal's object at the last step. This drives a Dif-VAR (F)
run's policy in the original place (greedy unless ``--stochastic``), one env per goal intent,
and sorts every episode's end by the gripper's last position (from the terminal observation's
robot state M_t) against the objects' centres, in moves (``action_step``, city-block):

* ``success``: the grasp lifted the goal's object;
* ``goal_cell``: on the goal object's centre cell and the grasp failed (the wrong yaw);
* ``one_move`` / ``two_moves`` / ``farther``: nearest to the goal's object, that far off;
* ``other_object``: nearest to another object.

Also, per kind, how many of those episodes ever had the goal's pre-grasp view (the env's truth,
``info["view_intent"]``: the steps on which Dif-VAR's reward can pay).

Writes ``benchmarks/results/row_real_endings[_TAG].json`` and prints a line per intent.
"""

from __future__ import annotations

import os
import time
from collections import Counter
from pathlib import Path
from typing import Any

os.environ.setdefault("OMP_NUM_THREADS", "1")

import numpy as np  # noqa: E402
import torch  # noqa: E402
from policy_probe_args import (  # noqa: E402
    load_policy_run,
    policy_probe_parser,
    probe_header,
    result_path,
)

from difvar.config import EvalConfig  # noqa: E402
from difvar.envs import env_class  # noqa: E402
from difvar.envs.row_real import WORKSPACE_HI, WORKSPACE_LO  # noqa: E402
from difvar.rl.evaluate import intrinsic_eval_env  # noqa: E402
from difvar.utils import write_json  # noqa: E402

RESULTS = Path(__file__).parent / "results"
PROBE_SEED = 777  # episodes apart from training (seed 0) and the curve's evaluation
KINDS = ("success", "goal_cell", "one_move", "two_moves", "farther", "other_object")


def gripper_from_robot_state(robot: np.ndarray) -> np.ndarray:
    """The gripper's (x, y) in metres from Row-real's M_t (x, y scaled to [-1, 1], yaw)."""
    return (np.asarray(robot[:2]) + 1) / 2 * (WORKSPACE_HI - WORKSPACE_LO) + WORKSPACE_LO


def ending_kind(
    gripper: np.ndarray, objects: np.ndarray, goal: int, success: bool, step: float
) -> str:
    """One of :data:`KINDS` for a gripper at ``gripper (2,)`` m over objects ``(4, 2)`` m in
    ordinal order, goal ordinal ``goal``, moves of ``step`` m."""
    if success:
        return "success"
    moves = np.abs(objects - gripper).sum(1) / step
    if int(np.argmin(moves)) != goal:
        return "other_object"
    off = int(round(float(moves[goal])))
    return {0: "goal_cell", 1: "one_move", 2: "two_moves"}.get(off, "farther")


def probe(run: Path, voices: str, episodes: int, stochastic: bool) -> dict[str, Any]:
    """Per goal intent name: episodes, the share of each ending kind, and how many of each
    kind ever had the goal's pre-grasp view."""
    rl, rep, policy = load_policy_run(run, "row-real")
    assert policy is not None
    names = env_class(rl.env).intent_names
    cfg = EvalConfig(domain="original", voices=voices, episodes_per_intent=episodes, seeds=1)
    venv = intrinsic_eval_env(rl, rep, len(names), cfg, PROBE_SEED, "cpu")
    step = float(np.atleast_1d(venv.get_attr("action_step", [0])[0])[0])
    n = venv.num_envs
    obs = venv.reset()
    objects = venv.env_method("block_positions")  # they stay put unless lifted
    seen = np.zeros(n, bool)
    done = np.zeros(n, int)
    kinds: list[Counter[str]] = [Counter() for _ in range(n)]
    seen_by_kind: list[Counter[str]] = [Counter() for _ in range(n)]
    with torch.inference_mode():
        while done.min() < episodes:
            act = policy.predict(obs, deterministic=not stochastic)[0]
            obs, _, dones, infos = venv.step(act)
            for i in np.flatnonzero(~dones):
                seen[i] |= infos[i]["view_intent"] == infos[i]["goal"]
            if not dones.any():
                continue
            fresh = venv.env_method("block_positions")  # the new episodes' scenes
            for i in np.flatnonzero(dones):
                info = infos[i]
                if done[i] < episodes:
                    ok = bool(info.get("is_success"))
                    grip = gripper_from_robot_state(info["terminal_observation"]["robot"])
                    kind = ending_kind(grip, objects[i], int(info["goal"]), ok, step)
                    kinds[i][kind] += 1
                    seen_by_kind[i][kind] += int(seen[i] or ok)
                    done[i] += 1
                objects[i], seen[i] = fresh[i], False
    venv.close()
    return {
        names[i]: {
            "episodes": int(sum(kinds[i].values())),
            "endings": {k: round(kinds[i][k] / episodes, 3) for k in KINDS},
            "goal_view_reached": {k: int(seen_by_kind[i][k]) for k in KINDS if kinds[i][k]},
        }
        for i in range(n)
    }


def main() -> None:
    ap = policy_probe_parser(__doc__, "a Row-real Dif-VAR (F) policy folder", episodes=25)
    args = ap.parse_args()
    t0 = time.time()
    per_intent = probe(args.run, args.voices, args.episodes, args.stochastic)
    total = Counter()
    for row in per_intent.values():
        for k, share in row["endings"].items():
            total[k] += share / len(per_intent)
    res = {
        **probe_header(args, "sampled" if args.stochastic else "greedy"),
        "note": "the gripper's last position (terminal M_t) against the objects' centres, in "
        "moves (city-block); goal_view_reached: episodes of that kind that ever had the goal's "
        "pre-grasp view (env truth)",
        "endings": {k: round(v, 3) for k, v in total.items()},
        "per_intent": per_intent,
        "wall_seconds": round(time.time() - t0, 1),
    }
    out = result_path(RESULTS, "row_real_endings", args.tag)
    write_json(out, res)
    for name, row in per_intent.items():
        print(f"{name:>14}: " + ", ".join(f"{k} {v:.0%}" for k, v in row["endings"].items() if v))
    print(f"all: {res['endings']}\nwrote {out}")


if __name__ == "__main__":
    main()
