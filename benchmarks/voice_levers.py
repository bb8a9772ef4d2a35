"""Augmentation levers against new voices (issue #12 item 2), on the leave-one-engine-out proxy.

Each lever changes only how the sound branch's training views are drawn
(:class:`difvar.representation.generalisation.ProxyConfig`); the folds, steps and seed are those
of ``benchmarks/sound_sets.py``'s proxy, so the lever-free row equals its ``generalisation``.

    OMP_NUM_THREADS=1 nice -n 5 .venv/bin/python benchmarks/voice_levers.py --sets wordset

writes ``benchmarks/results/voice_levers.json`` (per set, per lever: accuracy per held-out
engine, the worst, and the mean). ``--word-bins 256 --word-lm commands`` measures the same
levers with the hybrid front end (what the recogniser hears, listening for the set's training
texts), each row named with its front end.
"""

from __future__ import annotations

import argparse
import os
import shlex
import sys
from dataclasses import replace
from pathlib import Path

import torch

from difvar.audio.words import WORD_LMS
from difvar.config import RepModelConfig
from difvar.representation.generalisation import (
    ProxyConfig,
    SetClips,
    accuracy_report,
    engine_folds,
    run_fold,
)
from difvar.utils import project_root, read_json, write_json

BASE = ProxyConfig(batch=64, lr=2e-3, weight_decay=1e-4, temperature=0.1, steps=300)
LEVERS: dict[str, dict[str, object]] = {
    "none (sound_sets proxy)": {},
    "vtlp 0.1": {"vtlp": 0.1},
    "telephone band p=0.3": {"band_limit_p": 0.3},
    "vtlp 0.1 + telephone p=0.3": {"vtlp": 0.1, "band_limit_p": 0.3},
    "no SpecAugment masks": {"time_mask_frames": 0, "coef_mask": 0},
    # the waveform levers (difvar.audio.rooms): simulated rooms and a G.711 telephone line
    "room p=0.5": {"room_p": 0.5},
    "telephone line (G.711) p=0.3": {"phone_p": 0.3},
    "room p=0.5 + G.711 line p=0.3": {"room_p": 0.5, "phone_p": 0.3},
    "vtlp 0.1 + telephone p=0.3 + room p=0.5": {"vtlp": 0.1, "band_limit_p": 0.3, "room_p": 0.5},
    # the hybrid front end's (--word-bins): views that keep only the words or only the MFCC
    "branch dropout 0.5": {"branch_dropout": 0.5},
    "vtlp 0.1 + telephone p=0.3 + branch dropout 0.5": {
        "vtlp": 0.1,
        "band_limit_p": 0.3,
        "branch_dropout": 0.5,
    },
}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--sets", nargs="*", default=["wordset"])
    ap.add_argument("--levers", nargs="*", default=list(LEVERS), choices=list(LEVERS))
    ap.add_argument("--root", type=Path, default=project_root() / "data" / "sounds-bench")
    ap.add_argument(
        "--out", type=Path, default=project_root() / "benchmarks/results/voice_levers.json"
    )
    ap.add_argument("--steps", type=int, default=BASE.steps)
    ap.add_argument("--engines", nargs="*", default=None, help="held-out engines (default all)")
    ap.add_argument(
        "--test-in-rooms",
        action="store_true",
        help="hear the held-out engine's clips in simulated rooms (ProxyConfig.test_in_rooms)",
    )
    ap.add_argument(
        "--word-bins",
        type=int,
        default=0,
        help="the hybrid front end: MFCC + this many hashed ASR word bins (0 = MFCC only)",
    )
    ap.add_argument(
        "--word-lm",
        choices=WORD_LMS,
        default="general",
        help="the ASR's language model with --word-bins (commands = the set's training texts)",
    )
    args = ap.parse_args()
    model = RepModelConfig(word_bins=args.word_bins, word_lm=args.word_lm)
    front = f" + {args.word_lm} words ({args.word_bins} bins)" if args.word_bins else ""
    for name in args.sets:
        if not (args.root / name / "manifest.csv").is_file():
            ap.error(
                f"no built sound set {name!r} under {args.root}: pass --root data/sounds "
                f"(where `difvar sounds build {name}` puts it)"
            )
    torch.set_num_threads(int(os.environ.get("OMP_NUM_THREADS", "2")))
    old = read_json(args.out) if args.out.is_file() else {}
    results: dict[str, dict[str, object]] = old.get("sets", {})
    for name in args.sets:
        for lever in args.levers:
            cfg = replace(  # type: ignore[arg-type]
                BASE,
                steps=args.steps,
                test_in_rooms=args.test_in_rooms,
                model=model,
                **LEVERS[lever],
            )
            sc = SetClips.load(args.root / name, word_bins=args.word_bins, word_lm=args.word_lm)
            folds = [f for f in engine_folds(sc) if not args.engines or f.name in args.engines]
            if not folds:
                ap.error(f"--engines {' '.join(args.engines)}: {name} has none of them")
            engines = {}
            for fold in folds:
                pred, _ = run_fold(sc, fold, cfg)
                engines[fold.name] = accuracy_report(pred, sc.labels[fold.test], sc.intents)[
                    "accuracy"
                ]
            row = {
                **engines,
                "worst": min(engines.values()),
                "mean": round(sum(engines.values()) / len(engines), 4),
                "settings": LEVERS[lever] | ({"front_end": front.lstrip(" +")} if front else {}),
            }
            results.setdefault(name, {}).setdefault(lever + front, {}).update(row)
            print(name, lever + front, row, flush=True)
            write_json(
                args.out,
                {
                    "command": "OMP_NUM_THREADS=1 .venv/bin/python "
                    + shlex.join(["benchmarks/voice_levers.py", *sys.argv[1:]]),
                    "steps": args.steps,
                    "test_in_rooms": args.test_in_rooms,
                    "note": "sound-only SupCon per leave-one-engine-out fold (train on the other "
                    "engines' training voices), nearest centroid on the held-out engine; run "
                    "beside other jobs on a 2-core machine (timings not comparable)",
                    "sets": results,
                },
            )


if __name__ == "__main__":
    main()
