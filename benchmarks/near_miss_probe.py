"""Does Dif-VAR pay for a grasp pose the robot has *almost* reached? (Row-real)

    python benchmarks/near_miss_probe.py --rep checkpoints/row-real-synthetic-aug/rep \
        [--rep runs/rr-rep-nearmiss] [--scenes 40] [--domain original] [--tag nearmiss]

Row-real's episode ends in a grasp from wherever the gripper is, so a policy that stops one
move short of a pre-grasp pose fails. For ``--scenes`` scenes, each object is put at a pose
whose grasp lifts it (its centre, at a yaw that works), then the gripper moves 1 and 2 moves
(``action_step``) along each axis. For every such view it records whether the grasp would still
lift that object (the truth) and Dif-VAR's image term of the reward for that object as the goal,
max(0, v^I . c_k) with c_k the intent's centroid, as ``ic+`` pays it. A Dif-VAR that pays as
much one move off as at the pose gives PPO no reason to take the last move.

Writes ``benchmarks/results/near_miss_probe[_TAG].json`` and prints it: per representation and
distance (0, 1, 2 moves), the share of views still a grasp pose, the mean image term, the share
Dif-VAR reads as non-empty, and the share of the truly empty views it pays more than 0.5 for;
also the centre at the other yaw for the objects that need one yaw ("0_moves_turned": the
mug, the pudding box).
"""

from __future__ import annotations

import argparse
import json
import os
import time
from pathlib import Path
from typing import Any

os.environ.setdefault("OMP_NUM_THREADS", "1")

import numpy as np  # noqa: E402
import torch  # noqa: E402

from difvar.envs import make_env  # noqa: E402
from difvar.envs import row_real as R  # noqa: E402
from difvar.envs.row_real_cameras import CAMERA_VIEWS, DEFAULT_CAMERA_VIEW  # noqa: E402
from difvar.representation import load_representation  # noqa: E402
from difvar.representation.train import rep_file  # noqa: E402
from difvar.utils import write_json  # noqa: E402

RESULTS = Path(__file__).parent / "results"
PROBE_SEED = 4242  # scenes apart from training (seed 0)
PAID = 0.5  # an image term above this "pays" (the goal's own pose pays about 1)
DISTANCES = (0, 1, 2)  # moves from the pre-grasp pose
TURNED = -1  # the centre at the other yaw, where that object cannot be grasped ("0_moves_turned")


def _view_at(env: R.RowRealEnv, xy: np.ndarray, yaw: float) -> int:
    """Move the gripper over ``xy`` at ``yaw``; the view's intent (ordinal, or empty)."""
    env.teleport(xy, yaw)
    return env.view_intent()


def views(
    domain: str,
    scenes: int,
    seed: int,
    aligned: bool = False,
    camera_view: str = DEFAULT_CAMERA_VIEW,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Images ``(N, 3, n, n)`` uint8, goal ordinals ``(N,)`` and ``(N, 2)`` ints: each view's
    distance in moves and whether it is still a grasp pose of its object (1) or empty (0).
    ``aligned``: scenes of ``RowRealEnv(aligned_start=True)`` (objects on the move lattice);
    ``camera_view``: the world's camera view (``row_real_cameras``)."""
    env = make_env("row-real", domain=domain, aligned_start=aligned, camera_view=camera_view)
    images, goals, meta = [], [], []
    try:
        for s in range(scenes):
            env.reset(seed=seed + s)
            for ordinal, centre in enumerate(env.block_positions()):
                yaws = [y for y in R.YAWS if _view_at(env, centre, y) == ordinal]
                if not yaws:
                    continue
                for dist in DISTANCES:
                    moves = [(0, 0)] if dist == 0 else [(1, 0), (-1, 0), (0, 1), (0, -1)]
                    for dx, dy in moves:
                        xy = centre + np.array([dx, dy]) * dist * env.action_step
                        meta.append((dist, _view_at(env, xy, yaws[0]) == ordinal))
                        images.append(env.camera_image())
                        goals.append(ordinal)
                for turned in [y for y in R.YAWS if y not in yaws]:  # centre, the yaw that fails
                    meta.append((TURNED, _view_at(env, centre, turned) == ordinal))
                    images.append(env.camera_image())
                    goals.append(ordinal)
    finally:
        env.close()
    return np.stack(images), np.array(goals), np.array(meta)


def probe(rep: Path, images: np.ndarray, goals: np.ndarray, meta: np.ndarray) -> dict[str, Any]:
    model = load_representation(rep_file(rep)).eval()
    cents = torch.nn.functional.normalize(model.centroids, dim=1)
    with torch.inference_mode():
        v = model.embed_images(torch.as_tensor(images))
    term = np.maximum((v * cents[torch.as_tensor(goals)]).sum(1).numpy(), 0.0)
    nonempty = (v.norm(dim=1) > 0).numpy()
    out: dict[str, Any] = {}
    for dist in (*DISTANCES, TURNED):
        sel = meta[:, 0] == dist
        if not sel.any():
            continue
        truth = meta[sel, 1].astype(bool)
        empty_terms = term[sel][~truth]
        out["0_moves_turned" if dist == TURNED else f"{dist}_moves"] = {
            "views": int(sel.sum()),
            "still_a_grasp_pose": round(float(truth.mean()), 3),
            "mean_image_term": round(float(term[sel].mean()), 3),
            "read_non_empty": round(float(nonempty[sel].mean()), 3),
            "empty_views_paid": round(float((empty_terms > PAID).mean()), 3)
            if len(empty_terms)
            else None,
        }
    return out


def main() -> None:
    ap = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    ap.add_argument("--rep", type=Path, action="append", required=True, help="Dif-VAR folder")
    ap.add_argument("--scenes", type=int, default=40)
    ap.add_argument("--domain", default="original", choices=("original", "unseen"))
    ap.add_argument("--seed", type=int, default=PROBE_SEED)
    ap.add_argument(
        "--aligned", action="store_true", help="scenes with the objects on the move lattice"
    )
    ap.add_argument(
        "--camera-view",
        choices=sorted(CAMERA_VIEWS),
        default=DEFAULT_CAMERA_VIEW,
        help="where the world's camera stands (difvar.envs.row_real_cameras)",
    )
    ap.add_argument("--tag", default="")
    args = ap.parse_args()
    for rep in args.rep:
        if not rep_file(rep).is_file():
            ap.error(f"--rep {rep}: no Dif-VAR checkpoint there")
    t0 = time.time()
    images, goals, meta = views(args.domain, args.scenes, args.seed, args.aligned, args.camera_view)
    result = {
        "domain": args.domain,
        "camera_view": args.camera_view,
        "aligned_start": args.aligned,
        "scenes": args.scenes,
        "seed": args.seed,
        "paid_above": PAID,
        "reps": {str(rep): probe(rep, images, goals, meta) for rep in args.rep},
        "seconds": round(time.time() - t0, 1),
        "command": "python benchmarks/near_miss_probe.py "
        + " ".join(f"--rep {r}" for r in args.rep)
        + f" --scenes {args.scenes} --domain {args.domain} --seed {args.seed}"
        + (" --aligned" if args.aligned else "")
        + f" --camera-view {args.camera_view}"
        + (f" --tag {args.tag}" if args.tag else ""),
    }
    path = RESULTS / f"near_miss_probe{'_' + args.tag if args.tag else ''}.json"
    write_json(path, result)
    print(json.dumps(result, indent=1))
    print(f"wrote {path}")


if __name__ == "__main__":
    main()
