"""Where does a new place cost success: Dif-VAR's view of it, or the policy?

    python benchmarks/place_probe.py --run checkpoints/home-fsc-aug/policy \
        [--finetuned runs/home-aug-labels/k300-rl300000-seed0] [--pairs 2000] [--tag home]

For the trained run's Dif-VAR (and a fine-tuned one, if given) and each place (original,
unseen), collects ``--pairs`` pairs with the env's exploration policy in that place, the
place's own voices for the sound of each view (``voices="unseen"`` in both places, so the sound
column compares places with the same speakers) and measures, as ``difvar train-rep`` does on
its held-out pairs: the empty head's accuracy, the intent accuracy of non-empty views (nearest
centroid), both together, and the sound branch's nearest-centroid accuracy on the pairs'
non-silent sounds. If the image branch holds its accuracy in the new place, the success lost
there is the policy's (its input h^I shifts); if it drops, the reward itself is wrong there.

Writes ``benchmarks/results/place_probe[_TAG].json`` and prints it.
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

from difvar.envs import make_env  # noqa: E402
from difvar.methods.base import run_config  # noqa: E402
from difvar.representation import collect_pairs, load_representation  # noqa: E402
from difvar.representation.train import REP_FILE, image_metrics, sound_accuracy  # noqa: E402
from difvar.rl.vec import run_env_kwargs  # noqa: E402
from difvar.utils import write_json  # noqa: E402

RESULTS = Path(__file__).parent / "results"
PROBE_SEED = 4242  # pairs drawn apart from training (seed 0) and the users' (1000 + s)


def probe(reps: dict[str, Path], run: Path, n: int, seed: int) -> dict[str, Any]:
    """Per place: the pairs' make-up and every representation's accuracies on them."""
    rl = run_config(run)
    models = {name: load_representation(path) for name, path in reps.items()}
    out: dict[str, Any] = {}
    for domain in ("original", "unseen"):
        env = make_env(rl.env, **run_env_kwargs(rl, domain, {"voices": "unseen"}))
        try:
            data = collect_pairs(env, n, seed, progress=False)
        finally:
            env.close()
        spoken = ~data.empty
        row: dict[str, Any] = {"pairs": len(data), "non_empty": int(spoken.sum())}
        for name, model in models.items():
            metrics = image_metrics(model, data, "cpu")
            metrics["sound_acc"] = sound_accuracy(
                model, data.sounds[spoken], data.intents[spoken], "cpu"
            )
            row[name] = {k: round(v, 4) for k, v in metrics.items()}
        out[domain] = row
    return out


def main() -> None:
    ap = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    ap.add_argument("--run", type=Path, required=True, help="trained run folder (rep.pt)")
    ap.add_argument("--finetuned", type=Path, default=None, help="a fine-tuned run of it")
    ap.add_argument("--pairs", type=int, default=2000, help="pairs per place")
    ap.add_argument("--seed", type=int, default=PROBE_SEED)
    ap.add_argument("--tag", default="")
    args = ap.parse_args()
    for folder in filter(None, [args.run, args.finetuned]):
        if not (folder / REP_FILE).is_file():
            ap.error(f"{folder}: no {REP_FILE}; pass a run folder")
    reps = {"trained": args.run / REP_FILE}
    if args.finetuned is not None:
        reps["finetuned"] = args.finetuned / REP_FILE
    t0 = time.time()
    result = {
        "run": str(args.run),
        "finetuned": None if args.finetuned is None else str(args.finetuned),
        "seed": args.seed,
        "voices": "unseen",
        "places": probe(reps, args.run, args.pairs, args.seed),
        "seconds": round(time.time() - t0, 1),
        "command": "python benchmarks/place_probe.py "
        + " ".join(
            f"--{k.replace('_', '-')} {v}" for k, v in vars(args).items() if v not in (None, "")
        ),
    }
    path = RESULTS / f"place_probe{'_' + args.tag if args.tag else ''}.json"
    write_json(path, result)
    print(json.dumps(result, indent=1))
    print(f"wrote {path}")


if __name__ == "__main__":
    np.set_printoptions(precision=3)
    main()
