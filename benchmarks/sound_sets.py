"""Every sound set: size, speakers per split, build time, and how well unseen speakers are heard.

For each set: build it at full size (``jobs=2``), count clips and speakers / instruments /
recordings per split, then train only Dif-VAR's sound branch (f^S + g^S) on the train split with
SupCon among sounds (an augmented view of each MFCC; same-intent clips are positives), and report the
nearest-centroid intent accuracy (Eq. 7, centroids = mean train embedding per intent) on the
unseen split. The paper's ASR+NLU reached 86 % (FSC) and 87 % (Wordset).

    OMP_NUM_THREADS=2 .venv/bin/python benchmarks/sound_sets.py [--reuse] [--steps 600]

Training is a fixed 600 steps of 64 clips per set (one-cycle schedule), about 1.5 min per set on
an idle 2-core machine; ``--reuse`` measures sets already built under ``--root`` (their
``build_seconds`` are those of that build).

Beside the speaker split, each spoken set gets the honest proxies of issues #12 / #17
(:mod:`difvar.representation.generalisation`, ``generalisation`` in the JSON): the same training
at ``--proxy-steps`` per fold for the speaker split, leave-one-engine-out, leave-one-family-out
and leave-phrasing-out (per intent). ``--proxy-only`` keeps the JSON's speaker-split numbers
and measures only those:

    OMP_NUM_THREADS=1 nice -n 5 .venv/bin/python benchmarks/sound_sets.py --reuse --proxy-only \
        --sets wordset fsc

writes ``benchmarks/results/sound_sets.json``. Sets are built under ``data/sounds-bench/`` so a
run never replaces the sets other work uses in ``data/sounds/``.
"""

from __future__ import annotations

import argparse
import os
import platform
import time
from collections.abc import Iterator
from dataclasses import replace
from pathlib import Path

import numpy as np
import torch

from difvar.audio import CORPORA, SoundBank, build_corpus, read_manifest
from difvar.audio.words import WORD_LMS
from difvar.config import RepModelConfig
from difvar.representation.generalisation import ProxyConfig, sound_proxy
from difvar.representation.losses import supcon_loss
from difvar.representation.model import DifVAR
from difvar.representation.sound_views import augment_mfcc
from difvar.representation.train import nearest_centroid
from difvar.utils import project_root, read_json, seed_everything, write_json

SETS = (
    "wordset",
    "gsc-objects",
    "fsc",
    "synthetic",
    "synthetic-pill",
    "nsynth",
    "ambient",
    "mix-row",
    "mix-desk",
    "fsc-grammar",
    "mix-desk-grammar",
)
BATCH = 64
CALIBRATION_STEPS = 10
CALIBRATION_LR_FRACTION = 0.1
LR = 2e-3
WEIGHT_DECAY = 1e-4
TEMPERATURE = 0.1
VIEW = ProxyConfig(batch=BATCH, lr=LR, weight_decay=WEIGHT_DECAY, temperature=TEMPERATURE)
PROXY_STEPS = 300  # steps per leave-out fold (a fold per engine, family, phrasing fold)


def augment(
    x: torch.Tensor, mean: torch.Tensor, std: torch.Tensor, gen: torch.Generator
) -> torch.Tensor:
    """One random view of a batch of MFCC ``(N, l, m)``: shift, masks, loudness, noise."""
    return augment_mfcc(x, mean, std, gen, VIEW)


def sound_accuracy(root: Path, max_steps: int, max_seconds: float, seed: int) -> dict[str, float]:
    """Train the sound branch on ``train`` with SupCon; nearest-centroid accuracy on ``unseen``.

    The one-cycle learning-rate schedule spans the steps that fit in ``max_seconds`` (measured
    over the first :data:`CALIBRATION_STEPS` steps), at most ``max_steps``.
    """
    seed_everything(seed)
    train = SoundBank(root, "train")
    unseen = SoundBank(root, "unseen", train.intents)
    model = DifVAR(RepModelConfig())
    model.f_sound.set_stats(train.features.mean(axis=(0, 1)), train.features.std(axis=(0, 1)))
    params = list(model.f_sound.parameters()) + list(model.g_sound.parameters())
    opt = torch.optim.AdamW(params, lr=LR, weight_decay=WEIGHT_DECAY)
    x = torch.as_tensor(train.features)
    y = torch.as_tensor(train.labels)
    mean, std = model.f_sound.mfcc_mean, model.f_sound.mfcc_std
    gen = torch.Generator().manual_seed(seed)

    def batches() -> Iterator[torch.Tensor]:
        while True:
            perm = torch.randperm(len(x), generator=gen)
            for s in range(max(1, len(x) // BATCH)):
                yield perm[s * BATCH : (s + 1) * BATCH]

    def step(b: torch.Tensor) -> float:
        # one augmented view per clip (CPU budget): SupCon over the batch's sounds, each
        # anchor's positives = the other clips of its intent (and its own copy)
        _, z = model.encode_sound(augment(x[b], mean, std, gen))
        loss = supcon_loss(z, z, y[b], TEMPERATURE)
        opt.zero_grad(set_to_none=True)
        loss.backward()
        opt.step()
        return float(loss.item())

    model.train()
    it = batches()
    for g in opt.param_groups:
        g["lr"] = LR * CALIBRATION_LR_FRACTION
    t0 = time.time()
    for _ in range(CALIBRATION_STEPS):
        step(next(it))
    per_step = (time.time() - t0) / CALIBRATION_STEPS
    total = int(max(10, min(max_steps, (max_seconds - (time.time() - t0)) / per_step)))
    sched = torch.optim.lr_scheduler.OneCycleLR(opt, max_lr=LR, total_steps=total, pct_start=0.2)
    losses = []
    for _ in range(total):
        losses.append(step(next(it)))
        sched.step()
    done = CALIBRATION_STEPS + total
    model.eval()

    def embed(feats: np.ndarray) -> np.ndarray:
        with torch.no_grad():
            return np.concatenate(
                [
                    model.encode_sound(torch.as_tensor(feats[i : i + 512]))[1].numpy()
                    for i in range(0, len(feats), 512)
                ]
            )

    z_train = embed(train.features)
    cents = np.stack([z_train[train.labels == i].mean(0) for i in range(train.n_intents)])
    acc_u = float((nearest_centroid(embed(unseen.features), cents) == unseen.labels).mean())
    acc_t = float((nearest_centroid(z_train, cents) == train.labels).mean())
    per_intent = {
        name: float(
            (nearest_centroid(embed(unseen.features[unseen.labels == i]), cents) == i).mean()
        )
        for i, name in enumerate(unseen.intents)
    }
    extra: dict[str, object] = {}
    texts = {c.path: c.extra.get("text", "") for c in read_manifest(root / "manifest.csv")}
    spec = CORPORA.get(root.name)
    held = {p for ps in getattr(spec, "unseen_phrases", {}).values() for p in ps}
    if held:
        pred = nearest_centroid(embed(unseen.features), cents)
        is_held = np.array([texts[p] in held for p in unseen.paths])
        extra["unseen_accuracy_held_out_phrasings"] = round(
            float((pred[is_held] == unseen.labels[is_held]).mean()), 4
        )
        extra["unseen_accuracy_training_phrasings"] = round(
            float((pred[~is_held] == unseen.labels[~is_held]).mean()), 4
        )
        extra["unseen_clips_held_out_phrasings"] = int(is_held.sum())
    return {
        **extra,
        "unseen_accuracy": round(acc_u, 4),
        "train_accuracy": round(acc_t, 4),
        "unseen_accuracy_per_intent": {k: round(v, 4) for k, v in per_intent.items()},
        "steps": done,
        "batch": BATCH,
        "epochs": round(done * BATCH / len(x), 1),
        "final_loss": round(float(np.mean(losses[-20:])), 4),
        "train_seconds": round(time.time() - t0, 1),
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--sets", nargs="*", default=list(SETS))
    ap.add_argument("--root", type=Path, default=project_root() / "data" / "sounds-bench")
    ap.add_argument(
        "--out", type=Path, default=project_root() / "benchmarks/results/sound_sets.json"
    )
    ap.add_argument("--reuse", action="store_true", help="use sets already built under --root")
    ap.add_argument("--steps", type=int, default=600, help="optimizer steps per set (batch 64)")
    ap.add_argument(
        "--max-train-seconds", type=float, default=3600.0, help="fewer steps if slower than this"
    )
    ap.add_argument(
        "--proxy-steps",
        type=int,
        default=PROXY_STEPS,
        help="steps per leave-one-engine/family/phrasing-out fold (0: skip the proxies)",
    )
    ap.add_argument(
        "--proxy-only",
        action="store_true",
        help="keep --out's speaker-split numbers, (re)measure only the leave-out proxies",
    )
    ap.add_argument(
        "--word-bins",
        type=int,
        default=0,
        help="measure the proxies of the hybrid front end (MFCC + this many hashed ASR word "
        "bins, difvar.audio.words) into 'generalisation_hybrid'; 0 = the MFCC front end",
    )
    ap.add_argument(
        "--word-lm",
        choices=WORD_LMS,
        default="general",
        help="the ASR's language model for --word-bins: pocketsphinx's general English one, or "
        "commands = a bigram model of the set's training texts (a phrasing fold's: its own); "
        "measured into 'generalisation_hybrid_commands'",
    )
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args()
    torch.set_num_threads(int(os.environ.get("OMP_NUM_THREADS", "2")))
    old = read_json(args.out) if args.out.is_file() else {}
    results: dict[str, object] = dict(old.get("sets", {})) if args.proxy_only else {}
    for name in args.sets:
        root = args.root / name
        if not (args.reuse and (root / "manifest.csv").is_file()):
            build_corpus(name, root, jobs=args.jobs, seed=args.seed)
        info = read_json(root / "corpus.json")
        rec: dict[str, object] = {
            "kind": info["kind"],
            "intents": info["intents"],
            "clips": info["clips"],
            "build_seconds": info["build_seconds"],
        }
        for split in ("train", "unseen"):
            s = info[split]
            rec[split] = {k: s[k] for k in ("clips", "speakers", "real_clips")}
        for key in ("rejected_notes", "refit_clips", "real_clips", "voices"):
            if key in info:
                rec[key] = info[key]
        proxy_key = "generalisation_hybrid" if args.word_bins else "generalisation"
        if args.word_bins and args.word_lm == "commands":
            proxy_key += "_commands"
        if args.proxy_only and name in results:
            rec = {k: v for k, v in results[name].items() if k != proxy_key}
        elif len(CORPORA[name].intents) > 1:
            rec.update(sound_accuracy(root, args.steps, args.max_train_seconds, args.seed))
        else:
            rec["unseen_accuracy"] = None
            rec["note"] = "one intent: nothing to classify (used by mix-desk)"
        if args.proxy_steps > 0 and len(CORPORA[name].intents) > 1:
            model = RepModelConfig(word_bins=args.word_bins, word_lm=args.word_lm)
            cfg = replace(VIEW, steps=args.proxy_steps, seed=args.seed, model=model)
            rec[proxy_key] = sound_proxy(root, cfg, progress=True)
        results[name] = rec
        print(name, {k: rec[k] for k in ("clips", "build_seconds", "unseen_accuracy")}, flush=True)
    write_json(
        args.out,
        {
            "command": old.get("command")
            if args.proxy_only
            else "OMP_NUM_THREADS=2 .venv/bin/python benchmarks/sound_sets.py"
            + (" --reuse" if args.reuse else ""),
            "proxy_command": "OMP_NUM_THREADS=1 nice -n 5 .venv/bin/python benchmarks/sound_sets.py "
            f"--reuse --proxy-only --proxy-steps {args.proxy_steps} --sets ..."
            + (f" --word-bins {args.word_bins} --word-lm {args.word_lm}" if args.word_bins else ""),
            "steps_per_set": args.steps,
            "machine": f"{platform.machine()}, {os.cpu_count()} CPU cores, CPU only",
            "note": (
                "build_seconds of a mix counts only assembling it (its component sets are built "
                "first, above). Accuracy: Dif-VAR sound branch, SupCon among sounds on train, "
                "nearest centroid on unseen speakers / instruments / recordings. generalisation: "
                "the same training at proxy_steps per fold (difvar.representation."
                "generalisation): speaker split, leave-one-engine-out, leave-one-family-out "
                "(a recorded person over engines; all recorded voices), leave-phrasing-out "
                "(texts of each intent dealt into folds; unseen speakers saying held-out texts). "
                "generalisation_hybrid: the same with the hybrid front end (MFCC + the ASR's "
                "hashed words, --word-bins); generalisation_hybrid_commands: the same with "
                "the recogniser listening for the set's training texts (--word-lm commands)."
            ),
            "sets": results,
        },
    )


if __name__ == "__main__":
    main()
