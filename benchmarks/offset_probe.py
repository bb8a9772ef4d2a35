"""Does the policy's input tell how many moves the gripper is from an object? (Row-real)

    python benchmarks/offset_probe.py --rep checkpoints/row-real-aligned-turn/rep \
        [--scenes 120] [--tag aligned-turn]

Row-real's best policies end 15-20 % of their episodes one or two moves from the goal's object
(``benchmarks/row_real_endings.py``), and a policy imitating the scripted solver on h^I does no
better than PPO (``benchmarks/imitation_probe.py``). This asks whether the last moves can be read
from what the policy sees at all. On the lattice world (``aligned_start``), for ``--scenes``
scenes, the gripper is put at every cell within ``--reach`` moves of each object's centre
(along the row and across it, either yaw), and each view is labelled with its offset from that
object in moves, ``(dx, dy)``. A classifier is fitted on 4 of 5 scenes and tested on the fifth,
reading either Dif-VAR's h^I (what the features policy reads, standardised) or the raw 64 px
image (a control: does the camera show it?), and with ``--raw-sizes`` the same views rendered
larger. A multi-layer perceptron (scikit-learn, one hidden layer) for each input, and with
``--cnn`` a small CNN trained on the raw images too; chance is ``1 / (2 reach + 1)`` per axis.

Writes ``benchmarks/results/offset_probe[_TAG].json`` and prints it: held-out accuracy of dx,
of dy and of both, per input, and the share of test views it puts within one move on both axes.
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
from sklearn.neural_network import MLPClassifier  # noqa: E402
from sklearn.preprocessing import StandardScaler  # noqa: E402

from difvar.envs import make_env  # noqa: E402
from difvar.envs import row_real as R  # noqa: E402
from difvar.envs.row_real_cameras import CAMERA_VIEWS, DEFAULT_CAMERA_VIEW  # noqa: E402
from difvar.representation import load_representation  # noqa: E402
from difvar.representation.train import rep_file  # noqa: E402
from difvar.utils import write_json  # noqa: E402

RESULTS = Path(__file__).parent / "results"
PROBE_SEED = 5151  # scenes apart from training (seed 0) and the near-miss probe
TEST_EVERY = 5  # every fifth scene is held out
HIDDEN = 256  # the probe's hidden layer
MAX_ITER = 400
CNN_EPOCHS = 30  # the --cnn reader's training
CNN_BATCH = 128
CNN_LR = 1e-3


def views(
    scenes: int,
    reach: int,
    seed: int,
    sizes: tuple[int, ...] = (),
    fixed_camera: bool = False,
    camera_view: str = DEFAULT_CAMERA_VIEW,
    env_kwargs: dict[str, Any] | None = None,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, dict[int, np.ndarray]]:
    """Images ``(N, 3, 64, 64)`` uint8, offsets ``(N, 2)`` in moves, scene ids ``(N,)`` and the
    same views rendered at each of ``sizes`` px: the gripper at each cell within ``reach``
    moves of every object's centre, at a random yaw, in the lattice world's original place;
    cells the workspace clips away are left out. ``fixed_camera``: the camera at the centre of
    its randomised range in every scene (a control: is the offset ambiguous under a varied
    camera, the gripper travelling 15 cm above the objects?). ``camera_view``: where the
    world's camera stands (:data:`~difvar.envs.row_real_cameras.CAMERA_VIEWS`); ``env_kwargs``:
    more world options (e.g. ``travel_height``)."""
    camera = CAMERA_VIEWS[camera_view].centre() if fixed_camera else None
    env = make_env(
        "row-real",
        domain="original",
        aligned_start=True,
        camera=camera,
        camera_view=camera_view,
        **(env_kwargs or {}),
    )
    rng = np.random.default_rng(seed)
    images, offsets, scene = [], [], []
    larger: dict[int, list[np.ndarray]] = {n: [] for n in sizes}
    try:
        for s in range(scenes):
            env.reset(seed=seed + s)
            for centre in env.block_positions():
                for dx in range(-reach, reach + 1):
                    for dy in range(-reach, reach + 1):
                        xy = centre + np.array([dx, dy], np.float64) * env.action_step
                        env.teleport(xy, R.YAWS[int(rng.integers(len(R.YAWS)))])
                        if not np.allclose(env.gripper_xy, xy, atol=1e-6):
                            continue  # clipped at the workspace's edge
                        images.append(env.camera_image())
                        for n in sizes:
                            larger[n].append(env.camera_image(n))
                        offsets.append((dx, dy))
                        scene.append(s)
    finally:
        env.close()
    return (
        np.stack(images),
        np.array(offsets),
        np.array(scene),
        {n: np.stack(v) for n, v in larger.items()},
    )


def scores(pred: np.ndarray, truth: np.ndarray) -> dict[str, float]:
    """Accuracies of predicted offsets ``(K, 2)`` against the true ones."""
    return {
        "dx_accuracy": round(float((pred[:, 0] == truth[:, 0]).mean()), 3),
        "dy_accuracy": round(float((pred[:, 1] == truth[:, 1]).mean()), 3),
        "both_accuracy": round(float((pred == truth).all(1).mean()), 3),
        "within_one_move": round(float((np.abs(pred - truth) <= 1).all(1).mean()), 3),
        "at_the_centre_recall": round(float((pred[(truth == 0).all(1)] == 0).all(1).mean()), 3),
    }


def fit(x: np.ndarray, offsets: np.ndarray, test: np.ndarray, seed: int) -> dict[str, Any]:
    """Held-out scores of one MLP per axis on features ``x`` ``(N, F)``."""
    scaler = StandardScaler().fit(x[~test])
    xs = scaler.transform(x)
    preds = []
    for axis in (0, 1):
        clf = MLPClassifier((HIDDEN,), max_iter=MAX_ITER, random_state=seed, early_stopping=True)
        clf.fit(xs[~test], offsets[~test, axis])
        preds.append(clf.predict(xs[test]))
    return scores(np.stack(preds, 1), offsets[test])


def fit_cnn(
    images: np.ndarray, offsets: np.ndarray, test: np.ndarray, reach: int, seed: int
) -> dict[str, Any]:
    """Held-out scores of a small CNN trained on the raw images ``(N, 3, n, n)`` uint8 (three
    stride-2 convolutions, so an 8 x 8 map at 64 px, one head per axis; Adam, CNN_EPOCHS)."""
    torch.manual_seed(seed)
    k = 2 * reach + 1
    net = torch.nn.Sequential(
        torch.nn.Conv2d(3, 32, 5, 2, 2),
        torch.nn.ReLU(),
        torch.nn.Conv2d(32, 64, 3, 2, 1),
        torch.nn.ReLU(),
        torch.nn.Conv2d(64, 64, 3, 2, 1),
        torch.nn.ReLU(),
        torch.nn.Flatten(),
        torch.nn.LazyLinear(HIDDEN),
        torch.nn.ReLU(),
        torch.nn.Linear(HIDDEN, 2 * k),
    )
    x = torch.as_tensor(images).float() / 255.0
    y = torch.as_tensor(offsets + reach)
    train = np.flatnonzero(~test)
    net(x[:1])
    opt = torch.optim.Adam(net.parameters(), lr=CNN_LR)
    rng = np.random.default_rng(seed)
    for _ in range(CNN_EPOCHS):
        net.train()
        for b in np.array_split(rng.permutation(train), max(1, len(train) // CNN_BATCH)):
            out = net(x[b]).view(len(b), 2, k)
            loss = torch.nn.functional.cross_entropy(out.transpose(1, 2), y[b])
            opt.zero_grad()
            loss.backward()
            opt.step()
    net.eval()
    with torch.inference_mode():
        pred = net(x[test]).view(-1, 2, k).argmax(2).numpy() - reach
    return scores(pred, offsets[test])


def main() -> None:
    ap = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    ap.add_argument(
        "--rep",
        type=Path,
        help="Dif-VAR folder (or run folder) whose h^I to read; without it only the raw "
        "images are read (a new camera view before any Dif-VAR is trained on it)",
    )
    ap.add_argument("--scenes", type=int, default=120)
    ap.add_argument("--reach", type=int, default=2, help="moves from the centre, per axis")
    ap.add_argument("--seed", type=int, default=PROBE_SEED)
    ap.add_argument(
        "--raw-sizes",
        default="",
        help="also read the raw image rendered at these sizes (px, comma-separated): does a "
        "finer camera show the last moves?",
    )
    ap.add_argument(
        "--cnn",
        action="store_true",
        help="also read the raw images with a small CNN trained on the offsets (a stronger "
        "reader than the MLP on pixels)",
    )
    ap.add_argument(
        "--pixel-mlp",
        action=argparse.BooleanOptionalAction,
        default=True,
        help="read the raw images with the MLP too (slow at 128 px; it read no more there)",
    )
    ap.add_argument(
        "--fixed-camera",
        action="store_true",
        help="the same camera pose in every scene (a control; training varies it)",
    )
    ap.add_argument(
        "--camera-view",
        choices=sorted(CAMERA_VIEWS),
        default=DEFAULT_CAMERA_VIEW,
        help="where the world's camera stands (difvar.envs.row_real_cameras)",
    )
    ap.add_argument(
        "--env-kwargs",
        type=json.loads,
        default={},
        help="more Row-real world options as JSON, e.g. '{\"travel_height\": 0.12}'",
    )
    ap.add_argument("--tag", default="")
    args = ap.parse_args()
    sizes = tuple(int(x) for x in args.raw_sizes.split(",") if x.strip())
    if args.rep is not None and not rep_file(args.rep).is_file():
        ap.error(f"--rep {args.rep}: no Dif-VAR checkpoint there")
    if args.rep is None and not (args.pixel_mlp or args.cnn):
        ap.error("nothing to read: give --rep, or read the raw images (--cnn / --pixel-mlp)")
    t0 = time.time()
    images, offsets, scene, larger = views(
        args.scenes,
        args.reach,
        args.seed,
        sizes,
        args.fixed_camera,
        args.camera_view,
        args.env_kwargs,
    )
    test = scene % TEST_EVERY == TEST_EVERY - 1
    inputs: dict[str, Any] = {}  # reader -> held-out scores
    if args.rep is not None:
        model = load_representation(rep_file(args.rep)).eval()
        with torch.inference_mode():
            h = torch.cat(
                [
                    model.embed_images_with_features(torch.as_tensor(images[i : i + 256]))[0]
                    for i in range(0, len(images), 256)
                ]
            ).numpy()
        inputs["h^I (the features policy's input)"] = fit(h, offsets, test, args.seed)
    raw = (images, *larger.values())  # 64 px, then each of --raw-sizes
    if args.pixel_mlp:
        for im in raw:
            pixels = im.reshape(len(im), -1).astype(np.float32) / 255.0
            inputs[f"raw image, {im.shape[-1]} px"] = fit(pixels, offsets, test, args.seed)
    if args.cnn:
        for im in raw:
            inputs[f"raw image, {im.shape[-1]} px, CNN"] = fit_cnn(
                im, offsets, test, args.reach, args.seed
            )
    result = {
        "rep": None if args.rep is None else str(args.rep),
        "camera_view": args.camera_view,
        "scenes": args.scenes,
        "reach_moves": args.reach,
        "fixed_camera": args.fixed_camera,
        "env_kwargs": args.env_kwargs,
        "views": int(len(images)),
        "test_views": int(test.sum()),
        "chance_per_axis": round(1 / (2 * args.reach + 1), 3),
        "inputs": inputs,
        "seconds": round(time.time() - t0, 1),
        "command": "python benchmarks/offset_probe.py"
        + ("" if args.rep is None else f" --rep {args.rep}")
        + f" --scenes {args.scenes} --reach {args.reach} --seed {args.seed}"
        + f" --camera-view {args.camera_view}"
        + (f" --raw-sizes {args.raw_sizes}" if sizes else "")
        + (" --cnn" if args.cnn else "")
        + ("" if args.pixel_mlp else " --no-pixel-mlp")
        + (" --fixed-camera" if args.fixed_camera else "")
        + (f" --env-kwargs '{json.dumps(args.env_kwargs)}'" if args.env_kwargs else "")
        + (f" --tag {args.tag}" if args.tag else ""),
        "machine": "2-core CPU (developer machine)",
    }
    path = RESULTS / f"offset_probe{'_' + args.tag if args.tag else ''}.json"
    write_json(path, result)
    print(json.dumps(result, indent=1))
    print(f"wrote {path}")


if __name__ == "__main__":
    main()
