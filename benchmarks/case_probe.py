"""Does the features policy's input tell where Desk's pill case is?

    python benchmarks/case_probe.py --rep checkpoints/desk-mix-desk/rep [--scenes 1500] [--tag T]

Desk's features policies, trained by PPO or fitted to the scripted solver's actions
(``benchmarks/imitation_probe.py``), do the light, the switch and the alarm but not *pick up*.
The button, the switch and the drawer stay in one place in the original desk, so the robot's
own position (in M_t) says where to go for them; the case is placed anywhere in a region of the
desk, or in the drawer, so the policy must find it in the image. This asks whether it can: for
``--scenes`` episode starts in the original place (the world's own start distribution), each
view is labelled with the case's centre ``(x, y)`` in metres and whether it lies in the drawer.
A multi-layer perceptron (scikit-learn, one hidden layer) is fitted on 4 of 5 scenes and tested
on the fifth, reading Dif-VAR's h^I (what the features policy reads, standardised), h^I with the
robot state, and with ``--cnn`` a small CNN trained on the raw 64 px images (a control: does the
camera show it?). The baseline predicts the training scenes' mean.

Writes ``benchmarks/results/case_probe[_TAG].json`` and prints it: held-out mean error of the
case's place (cm), the share of views read within one move (``action_step``, both axes), and
the accuracy of "in the drawer", per input.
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
from sklearn.neural_network import MLPClassifier, MLPRegressor  # noqa: E402
from sklearn.preprocessing import StandardScaler  # noqa: E402
from torch import nn  # noqa: E402

from difvar.envs import make_env  # noqa: E402
from difvar.representation import load_representation  # noqa: E402
from difvar.representation.train import rep_file  # noqa: E402

RESULTS = Path(__file__).parent / "results"
PROBE_SEED = 6262  # scenes apart from training (seed 0) and the other probes
TEST_EVERY = 5  # every fifth scene is held out
HIDDEN = 256  # the probe's hidden layer
MAX_ITER = 400
CNN_EPOCHS = 40
CNN_BATCH = 64
CNN_LR = 1e-3


def views(scenes: int, seed: int) -> dict[str, np.ndarray]:
    """Episode starts of Desk's original place: ``image`` ``(N, 3, 64, 64)`` uint8, ``robot``
    ``(N, 4)`` float32 (M_t's robot part), ``case_xy`` ``(N, 2)`` metres, ``in_drawer``
    ``(N,)`` bool."""
    env = make_env("desk", domain="original")
    out: dict[str, list[Any]] = {"image": [], "robot": [], "case_xy": [], "in_drawer": []}
    try:
        for s in range(scenes):
            obs, _ = env.reset(seed=seed + s)
            m = env.mechanics
            out["image"].append(obs["image"])
            out["robot"].append(obs["robot"])
            out["case_xy"].append(m.case_xyz[:2].copy())
            out["in_drawer"].append(m.case_parent == "drawer")
        step = float(env.action_step)
    finally:
        env.close()
    arrays = {k: np.stack(v) for k, v in out.items()}
    arrays["action_step"] = np.array(step)
    return arrays


def place_scores(pred: np.ndarray, truth: np.ndarray, step: float) -> dict[str, float]:
    """Held-out error of predicted case places ``(K, 2)`` (metres) against the true ones."""
    err = np.abs(pred - truth)
    return {
        "mean_error_cm": round(float(np.linalg.norm(pred - truth, axis=1).mean() * 100), 2),
        "within_one_move": round(float((err <= step).all(1).mean()), 3),
    }


def fit_mlp(x: np.ndarray, data: dict[str, np.ndarray], test: np.ndarray) -> dict[str, Any]:
    """Held-out scores of an MLP reading features ``x`` ``(N, F)``: the case's place (scenes
    with the case on the desk) and whether it is in the drawer (all scenes)."""
    xs = StandardScaler().fit(x[~test]).transform(x)
    desk = ~data["in_drawer"]
    reg = MLPRegressor(
        hidden_layer_sizes=(HIDDEN,), max_iter=MAX_ITER, random_state=0, early_stopping=True
    )
    reg.fit(xs[~test & desk], data["case_xy"][~test & desk])
    res = place_scores(
        reg.predict(xs[test & desk]), data["case_xy"][test & desk], float(data["action_step"])
    )
    clf = MLPClassifier(
        hidden_layer_sizes=(HIDDEN,), max_iter=MAX_ITER, random_state=0, early_stopping=True
    )
    clf.fit(xs[~test], data["in_drawer"][~test])
    res["in_drawer_accuracy"] = round(float(clf.score(xs[test], data["in_drawer"][test])), 3)
    return res


def fit_cnn(data: dict[str, np.ndarray], test: np.ndarray) -> dict[str, Any]:
    """Held-out scores of a small CNN regressing the case's place from the raw images (scenes
    with the case on the desk)."""
    torch.manual_seed(0)
    desk = ~data["in_drawer"]
    x = torch.as_tensor(data["image"]).float() / 255.0
    mean = data["case_xy"][~test & desk].mean(0)
    scale = data["case_xy"][~test & desk].std(0) + 1e-6
    y = torch.as_tensor((data["case_xy"] - mean) / scale).float()
    net = nn.Sequential(
        nn.Conv2d(3, 32, 5, stride=2, padding=2),
        nn.ReLU(),
        nn.Conv2d(32, 64, 3, stride=2, padding=1),
        nn.ReLU(),
        nn.Conv2d(64, 64, 3, stride=2, padding=1),
        nn.ReLU(),
        nn.Flatten(),
        nn.Linear(64 * 8 * 8, 128),
        nn.ReLU(),
        nn.Linear(128, 2),
    )
    opt = torch.optim.Adam(net.parameters(), lr=CNN_LR)
    train = np.flatnonzero(~test & desk)
    rng = np.random.default_rng(0)
    for _ in range(CNN_EPOCHS):
        order = rng.permutation(train)
        for b in range(0, len(order), CNN_BATCH):
            idx = torch.as_tensor(order[b : b + CNN_BATCH])
            loss = nn.functional.mse_loss(net(x[idx]), y[idx])
            opt.zero_grad()
            loss.backward()
            opt.step()
    held = np.flatnonzero(test & desk)
    with torch.no_grad():
        pred = net(x[torch.as_tensor(held)]).numpy() * scale + mean
    return place_scores(pred, data["case_xy"][held], float(data["action_step"]))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    ap.add_argument("--rep", type=Path, required=True, help="a Desk Dif-VAR folder (or rep.pt)")
    ap.add_argument("--scenes", type=int, default=1500, help="episode starts to read")
    ap.add_argument("--cnn", action="store_true", help="also a CNN on the raw images")
    ap.add_argument("--tag", default="")
    args = ap.parse_args()
    torch.set_num_threads(1)
    t0 = time.time()
    data = views(args.scenes, PROBE_SEED)
    test = np.arange(args.scenes) % TEST_EVERY == 0
    model = load_representation(rep_file(args.rep), "cpu")
    with torch.no_grad():
        h = np.concatenate(
            [
                model.embed_images_with_features(torch.as_tensor(data["image"][i : i + 256]))[0]
                .cpu()
                .numpy()
                for i in range(0, args.scenes, 256)
            ]
        )
    desk = ~data["in_drawer"]
    baseline = np.broadcast_to(data["case_xy"][~test & desk].mean(0), (int((test & desk).sum()), 2))
    res: dict[str, Any] = {
        "rep": str(args.rep),
        "scenes": args.scenes,
        "case_on_desk_share": round(float(desk.mean()), 3),
        "action_step_m": float(data["action_step"]),
        "readers": {
            "mean_of_training_scenes": {
                **place_scores(baseline, data["case_xy"][test & desk], float(data["action_step"])),
                "in_drawer_accuracy": round(
                    float(max(data["in_drawer"][test].mean(), 1 - data["in_drawer"][test].mean())),
                    3,
                ),
            },
            "h_I": fit_mlp(h, data, test),
            "h_I_and_robot": fit_mlp(np.hstack([h, data["robot"]]), data, test),
        },
    }
    if args.cnn:
        res["readers"]["cnn_raw_image"] = fit_cnn(data, test)
    write_probe_result(RESULTS, "case_probe", args.tag, res, t0)


if __name__ == "__main__":
    main()
