"""Can the camera show the last moves of Desk's *pick up*? The approach to the case, read from pixels.

    python benchmarks/approach_probe.py [--episodes 600] [--sizes 64,128] [--camera EX,EY,EZ,TX,TY,TZ,FOV]
        [--second-camera EX,EY,EZ,TX,TY,TZ,FOV] [--back-view] [--tag T]

Every Desk policy so far, trained by PPO or fitted to the scripted solver, does the light, the
switch and the alarm but stops a few moves from the pill case (docs/desk-curriculum.md). This
asks whether the robot's camera shows those moves at all. The scripted solver does *pick up* in
the original place (`aligned_start` and `guarded_down` on, the world of the current run, so the
fingertip's offset from the case is a whole number of moves); every state of its approach
(the fingertip over the desk, at most ``--reach`` moves from the case on each axis, the case on
the desk) is recorded with its offset in moves ``(dx, dy)``, the solver's action and how many of
the case's pixels the camera sees (its segmentation mask; the arm can hide it). A small CNN
reading the raw image and the robot's own position (as the policy does) is trained on 4 of 5
episodes to tell the offset (one class per move on each axis) and the solver's action, and
tested on the fifth, once per image size in ``--sizes`` (the same states rendered at each size).
``--camera`` puts the world's static camera elsewhere (eye and target in metres, vertical field
of view in degrees; the world's own is ``DESK_CAMERA``): does another view show the moves better?
``--second-camera`` adds a second static view of the same state, its image stacked on the
first's channels (6 channels): do two views together tell both axes? ``--back-view`` reads the
world's own two-view image (DeskEnv's ``back_view`` option: the side and the back camera, each
in half of the image's rows).
Episodes are drawn as the world draws them (`PROBE_SEED`); one move is 3 cm.

Writes ``benchmarks/results/approach_probe[_TAG].json`` and prints it: held-out accuracy of dx,
dy, both, and the solver's action, per image size, overall and by the offset's distance
(Chebyshev, in moves), and the share of states where the case is hidden or nearly so.
"""

from __future__ import annotations

import argparse
import os
import time
from pathlib import Path
from typing import Any

os.environ.setdefault("OMP_NUM_THREADS", "1")

import numpy as np  # noqa: E402
import torch  # noqa: E402
from policy_probe_args import write_probe_result  # noqa: E402
from torch import nn  # noqa: E402

from difvar.config import PPOConfig  # noqa: E402
from difvar.envs.base import Camera  # noqa: E402
from difvar.envs.desk import DESK_CAMERA, DeskEnv  # noqa: E402
from difvar.envs.desk.layout import INTENT_PICK  # noqa: E402
from difvar.rl.policy import grid_conv  # noqa: E402

RESULTS = Path(__file__).parent / "results"
PROBE_SEED = 8383  # episodes apart from training (seed 0) and the other probes
TEST_EVERY = 5  # every fifth episode is held out
EPOCHS = 30
BATCH = 64
LR = 1e-3
HIDDEN = 128
N_ACTIONS = 9  # Desk's action space (difvar.envs.desk.ACTION_NAMES)
HIDDEN_PIXELS = 2  # the case counts as hidden when the camera sees fewer of its pixels


def seen_by(env: DeskEnv, camera: Camera, size: int) -> np.ndarray:
    """``(3, size, size)`` uint8: the env's state seen by ``camera`` (its own is put back)."""
    own = env.camera
    env.camera = camera
    try:
        return env.camera_image(size)
    finally:
        env.camera = own


def described(camera: Camera) -> dict[str, Any]:
    """A camera as the result file records it."""
    return {"eye": list(camera.eye), "target": list(camera.target), "fov": camera.fov}


def approach_states(
    episodes: int,
    sizes: list[int],
    reach: int,
    camera: Camera | None = None,
    second: Camera | None = None,
    back_view: bool = False,
) -> tuple[dict[str, np.ndarray], list[Camera]]:
    """The solver's *pick up* approach states: ``image_<size>`` ``(N, 3, size, size)`` uint8
    (``(N, 6, size, size)`` with a ``second`` camera: its view on the next channels),
    ``robot`` ``(N, 4)`` float32 (M_t: the fingertip and the fingers' opening, as the policy
    reads them),
    ``offset`` ``(N, 2)`` int (case minus fingertip, in moves), ``action`` ``(N,)`` int (the
    solver's), ``episode`` ``(N,)`` int, ``case_pixels`` ``(N,)`` int (at the first size); and
    the cameras of the world's image, top to bottom."""
    env = DeskEnv(aligned_start=True, guarded_down=True, camera=camera, back_view=back_view)
    out: dict[str, list[Any]] = {k: [] for k in ("robot", "offset", "action", "episode")}
    out["case_pixels"] = []
    for s in sizes:
        out[f"image_{s}"] = []
    step = float(env.action_step)
    try:
        for e in range(episodes):
            obs, _ = env.reset(seed=PROBE_SEED + e, options={"goal": INTENT_PICK})
            m = env.mechanics
            if m.case_parent != "desk":
                continue
            for _ in range(env.episode_length):
                a = env.oracle_action()
                off = (m.case_xyz[:2] - m.tip[:2]) / step
                if m.held is None and np.abs(off).max() <= reach + 0.5:
                    out["robot"].append(obs["robot"])
                    out["offset"].append(np.rint(off).astype(int))
                    out["action"].append(a)
                    out["episode"].append(e)
                    image, bodies = env.camera_image_and_bodies(sizes[0])
                    out["case_pixels"].append(int((bodies == env.case).sum()))
                    images = {sizes[0]: image} | {s: env.camera_image(s) for s in sizes[1:]}
                    for s, im in images.items():
                        if second is not None:
                            im = np.concatenate([im, seen_by(env, second, s)], 0)
                        out[f"image_{s}"].append(im)
                obs, _, done, _, info = env.step(a)
                if done or info.get("is_success"):
                    break
        cameras = env.view_cameras
    finally:
        env.close()
    return {k: np.stack(v) for k, v in out.items()}, cameras


class Reader(nn.Module):
    """A small CNN on the image, with the robot's state beside its features, and three heads:
    dx and dy (``2 * reach + 1`` classes each) and the solver's action. Stride-2 convolutions
    take a ``size`` px image down to 8 x 8 cells (one more per doubling of 64 px), so a larger
    image is not averaged away: the ``features-grid`` policy's CNN (:func:`grid_conv`)."""

    def __init__(self, size: int, reach: int, channels: int = 3) -> None:
        super().__init__()
        ppo = PPOConfig()  # the features-grid policy's CNN
        self.conv = grid_conv(channels, size, ppo.grid_channels, ppo.grid_cells)
        cells = ppo.grid_channels * ppo.grid_cells**2
        self.body = nn.Sequential(nn.Linear(cells + 4, HIDDEN), nn.ReLU())
        self.dx = nn.Linear(HIDDEN, 2 * reach + 1)
        self.dy = nn.Linear(HIDDEN, 2 * reach + 1)
        self.act = nn.Linear(HIDDEN, N_ACTIONS)

    def forward(self, image: torch.Tensor, robot: torch.Tensor) -> tuple[torch.Tensor, ...]:
        h = self.body(torch.cat([self.conv(image), robot], 1))
        return self.dx(h), self.dy(h), self.act(h)


def fit_reader(data: dict[str, np.ndarray], size: int, reach: int) -> dict[str, Any]:
    """Held-out accuracies of a :class:`Reader` on the ``size`` px images."""
    torch.manual_seed(0)
    test = data["episode"] % TEST_EVERY == 0
    x = torch.as_tensor(data[f"image_{size}"]).float() / 255.0
    r = torch.as_tensor(data["robot"]).float()
    cls = torch.as_tensor(np.clip(data["offset"], -reach, reach) + reach)
    act = torch.as_tensor(data["action"])
    net = Reader(size, reach, channels=x.shape[1])
    opt = torch.optim.Adam(net.parameters(), lr=LR)
    train = np.flatnonzero(~test)
    rng = np.random.default_rng(0)
    ce = nn.functional.cross_entropy
    for _ in range(EPOCHS):
        order = rng.permutation(train)
        for b in range(0, len(order), BATCH):
            i = torch.as_tensor(order[b : b + BATCH])
            px, py, pa = net(x[i], r[i])
            loss = ce(px, cls[i, 0]) + ce(py, cls[i, 1]) + ce(pa, act[i])
            opt.zero_grad()
            loss.backward()
            opt.step()
    held = torch.as_tensor(np.flatnonzero(test))
    with torch.no_grad():
        px, py, pa = net(x[held], r[held])
    ok_x = (px.argmax(1) == cls[held, 0]).numpy()
    ok_y = (py.argmax(1) == cls[held, 1]).numpy()
    ok_a = (pa.argmax(1) == act[held]).numpy()
    dist = np.abs(data["offset"][test]).max(1)

    def scores(sel: np.ndarray) -> dict[str, float]:
        return {
            "states": int(sel.sum()),
            "dx": round(float(ok_x[sel].mean()), 3),
            "dy": round(float(ok_y[sel].mean()), 3),
            "both": round(float((ok_x & ok_y)[sel].mean()), 3),
            "solver_action": round(float(ok_a[sel].mean()), 3),
        }

    every = np.ones(len(dist), bool)
    return {
        **scores(every),
        "by_distance_in_moves": {str(d): scores(dist == d) for d in np.unique(dist)},
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    ap.add_argument("--episodes", type=int, default=600, help="solver episodes (case anywhere)")
    ap.add_argument("--sizes", default="64,128", help="comma-separated image sizes (px)")
    ap.add_argument("--reach", type=int, default=3, help="moves from the case on each axis")
    ap.add_argument("--camera", default="", help="EX,EY,EZ,TX,TY,TZ,FOV: another static camera")
    ap.add_argument(
        "--second-camera", default="", help="EX,EY,EZ,TX,TY,TZ,FOV: a second view beside it"
    )
    ap.add_argument("--back-view", action="store_true", help="the world's two-view image")
    ap.add_argument("--tag", default="")
    args = ap.parse_args()

    def parse_camera(flag: str, text: str) -> Camera:
        try:
            v = [float(x) for x in text.split(",")]
        except ValueError:
            v = []
        if len(v) != 7 or not 5.0 <= v[6] <= 120.0:
            ap.error(f"{flag}: 7 numbers EX,EY,EZ,TX,TY,TZ,FOV (FOV 5-120 deg), got {text!r}")
        return Camera(eye=tuple(v[:3]), target=tuple(v[3:6]), fov=v[6], far=DESK_CAMERA.far)

    camera = parse_camera("--camera", args.camera) if args.camera else None
    second = parse_camera("--second-camera", args.second_camera) if args.second_camera else None
    if second is not None and args.back_view:
        ap.error("--second-camera or --back-view: the world's image already holds two views")
    try:
        sizes = [int(s) for s in args.sizes.split(",")]
    except ValueError:
        ap.error(f"--sizes: comma-separated integers, got {args.sizes!r}")
    if args.episodes < TEST_EVERY or args.reach < 1 or min(sizes) < 16:
        ap.error(f"--episodes >= {TEST_EVERY}, --reach >= 1 and every size >= 16")
    torch.set_num_threads(1)
    t0 = time.time()
    data, cameras = approach_states(
        args.episodes, sizes, args.reach, camera, second, args.back_view
    )
    hidden = data["case_pixels"] < HIDDEN_PIXELS
    print(f"{len(data['action'])} approach states from {len(np.unique(data['episode']))} episodes")
    res: dict[str, Any] = {
        "world": {"env": "desk", "domain": "original", "aligned_start": True, "guarded_down": True},
        "camera": described(cameras[0]),
        "second_camera": None if second is None else described(second),
        "back_view": bool(args.back_view),
        "image_cameras": [described(c) for c in cameras],
        "episodes": args.episodes,
        "episodes_case_on_desk": int(len(np.unique(data["episode"]))),
        "states": int(len(data["action"])),
        "reach_moves": args.reach,
        "case_pixels_at_first_size": {
            "size": sizes[0],
            "median": float(np.median(data["case_pixels"])),
            "hidden_share": round(float(hidden.mean()), 3),
        },
        "readers": {f"cnn_{s}px": fit_reader(data, s, args.reach) for s in sizes},
    }
    write_probe_result(RESULTS, "approach_probe", args.tag, res, t0)


if __name__ == "__main__":
    main()
