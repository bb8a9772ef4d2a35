"""Augmentation levers against new voices (issue #12 item 2), on the leave-one-engine-out proxy.

Each lever changes only how the sound branch's training views are drawn
(:class:`difvar.representation.generalisation.ProxyConfig`); the folds, steps and seed are those
of ``benchmarks/sound_sets.py``'s proxy, so the lever-free row equals its ``generalisation``.

    OMP_NUM_THREADS=1 nice -n 5 .venv/bin/python benchmarks/voice_levers.py --sets wordset

writes ``benchmarks/results/voice_levers.json`` (per set, per lever: accuracy per held-out
engine, the worst, and the mean).
"""

from __future__ import annotations

import argparse
import os
from dataclasses import replace
from pathlib import Path

import torch

from difvar.representation.generalisation import ProxyConfig, sound_proxy
from difvar.utils import project_root, read_json, write_json

BASE = ProxyConfig(batch=64, lr=2e-3, weight_decay=1e-4, temperature=0.1, steps=300)
LEVERS: dict[str, dict[str, object]] = {
    "none (sound_sets proxy)": {},
    "vtlp 0.1": {"vtlp": 0.1},
    "telephone band p=0.3": {"band_limit_p": 0.3},
    "vtlp 0.1 + telephone p=0.3": {"vtlp": 0.1, "band_limit_p": 0.3},
    "no SpecAugment masks": {"time_mask_frames": 0, "coef_mask": 0},
}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--sets", nargs="*", default=["wordset"])
    ap.add_argument("--levers", nargs="*", default=list(LEVERS))
    ap.add_argument("--root", type=Path, default=project_root() / "data" / "sounds-bench")
    ap.add_argument(
        "--out", type=Path, default=project_root() / "benchmarks/results/voice_levers.json"
    )
    ap.add_argument("--steps", type=int, default=BASE.steps)
    args = ap.parse_args()
    torch.set_num_threads(int(os.environ.get("OMP_NUM_THREADS", "2")))
    old = read_json(args.out) if args.out.is_file() else {}
    results: dict[str, dict[str, object]] = old.get("sets", {})
    for name in args.sets:
        for lever in args.levers:
            cfg = replace(BASE, steps=args.steps, **LEVERS[lever])  # type: ignore[arg-type]
            rep = sound_proxy(args.root / name, cfg, kinds=("engine",))["leave_one_engine_out"]
            engines = {k: v["accuracy"] for k, v in rep.items() if k != "worst"}
            row = {
                **engines,
                "worst": rep["worst"],
                "mean": round(sum(engines.values()) / len(engines), 4),
                "settings": LEVERS[lever],
            }
            results.setdefault(name, {})[lever] = row
            print(name, lever, row, flush=True)
            write_json(
                args.out,
                {
                    "command": "OMP_NUM_THREADS=1 nice -n 5 .venv/bin/python "
                    "benchmarks/voice_levers.py --sets " + " ".join(args.sets),
                    "steps": args.steps,
                    "note": "sound-only SupCon per leave-one-engine-out fold (train on the other "
                    "engines' training voices), nearest centroid on the held-out engine; run "
                    "beside other jobs on a 2-core machine (timings not comparable)",
                    "sets": results,
                },
            )


if __name__ == "__main__":
    main()
