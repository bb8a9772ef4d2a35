"""Does the sound branch generalise better when re-aligned with augmentation? A probe.

    python benchmarks/sound_branch_probe.py --rep checkpoints/row-real-synthetic/rep/rep.pt \
        --sounds synthetic [--steps 1500] [--variants aug,noaug,augplain] [--tag row-real]

Dif-VAR's full training (``difvar train-rep``) uses no augmentation of the MFCC. This probe
keeps a trained Dif-VAR's image branch and intent centroids fixed and continues training only
its sound branch (f^S + g^S) on the sound set's training clips, with a cosine cross-entropy
towards the fixed centroids (temperature 0.25, AdamW 3e-4, batch 64):

* ``noaug``: clean clips (the control: what further training alone gives);
* ``augplain``: the SpecAugment-style view of ``difvar.representation.generalisation``
  (rate, shift, time and coefficient masks, loudness, noise);
* ``aug``: the same plus vocal-tract-length perturbation (0.15) and a telephone band (p 0.3).

Because the centroids (and the image branch) stay fixed, a policy trained on the old
representation keeps its inputs' meaning. Reports nearest-centroid accuracy on the training
clips and on the unseen speakers, before and after, and writes
``benchmarks/results/sound_branch_probe[_TAG].json``.
"""

from __future__ import annotations

import argparse
import copy
import json
import os
import time
from pathlib import Path
from typing import Any

os.environ.setdefault("OMP_NUM_THREADS", "1")

import torch  # noqa: E402
import torch.nn.functional as F  # noqa: E402

from difvar.audio.bank import SoundBank  # noqa: E402
from difvar.audio.corpora import ensure_corpus  # noqa: E402
from difvar.representation import load_representation  # noqa: E402
from difvar.representation.generalisation import ProxyConfig  # noqa: E402
from difvar.representation.model import DifVAR  # noqa: E402
from difvar.representation.sound_views import augment_mfcc  # noqa: E402
from difvar.utils import write_json  # noqa: E402

RESULTS = Path(__file__).parent / "results"
VARIANTS: dict[str, ProxyConfig | None] = {
    "noaug": None,
    "augplain": ProxyConfig(),
    "aug": ProxyConfig(vtlp=0.15, band_limit_p=0.3),
}
TEMPERATURE = 0.25
LR = 3e-4
BATCH = 64


def accuracy(model: DifVAR, bank: SoundBank) -> float:
    """Nearest-centroid intent accuracy on every clip of ``bank``."""
    with torch.inference_mode():
        pred = model.classify(model.embed_sounds(torch.as_tensor(bank.features))).numpy()
    return float((pred == bank.labels).mean())


def realign(
    rep: DifVAR, train: SoundBank, aug: ProxyConfig | None, steps: int, seed: int
) -> DifVAR:
    """A copy of ``rep`` whose sound branch was trained ``steps`` more steps (see module doc)."""
    model = copy.deepcopy(rep)
    centroids = F.normalize(model.centroids, dim=1)
    params = list(model.f_sound.parameters()) + list(model.g_sound.parameters())
    opt = torch.optim.AdamW(params, lr=LR, weight_decay=1e-4)
    x, y = torch.as_tensor(train.features), torch.as_tensor(train.labels)
    mean, std = model.f_sound.mfcc_mean, model.f_sound.mfcc_std
    gen = torch.Generator().manual_seed(seed)
    model.train()
    for _ in range(steps):
        b = torch.randint(0, len(x), (BATCH,), generator=gen)
        xb = x[b] if aug is None else augment_mfcc(x[b], mean, std, gen, aug)
        _, z = model.encode_sound(xb)
        loss = F.cross_entropy(z @ centroids.T / TEMPERATURE, y[b])
        opt.zero_grad(set_to_none=True)
        loss.backward()
        opt.step()
    model.eval()
    return model


def main() -> None:
    ap = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    ap.add_argument("--rep", type=Path, required=True, help="a trained Dif-VAR rep.pt")
    ap.add_argument("--sounds", required=True, help="its sound set, e.g. synthetic")
    ap.add_argument("--steps", type=int, default=1500)
    ap.add_argument("--variants", default="aug,noaug,augplain")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--tag", default="")
    args = ap.parse_args()
    torch.set_num_threads(1)
    torch.manual_seed(args.seed)
    names = [v for v in args.variants.split(",") if v]
    unknown = sorted(set(names) - set(VARIANTS))
    if unknown:
        ap.error(f"--variants: unknown {unknown}; choose from {sorted(VARIANTS)}")
    rep = load_representation(args.rep, "cpu")
    root = ensure_corpus(args.sounds)
    train, unseen = SoundBank(root, "train"), SoundBank(root, "unseen")
    out: dict[str, Any] = {
        "rep": str(args.rep),
        "sounds": args.sounds,
        "steps": args.steps,
        "before": {"train": accuracy(rep, train), "unseen": accuracy(rep, unseen)},
        "variants": {},
    }
    print(json.dumps({"before": out["before"]}), flush=True)
    for name in names:
        t = time.time()
        model = realign(rep, train, VARIANTS[name], args.steps, args.seed)
        res = {
            "train": accuracy(model, train),
            "unseen": accuracy(model, unseen),
            "seconds": round(time.time() - t, 1),
        }
        out["variants"][name] = res
        print(json.dumps({name: res}), flush=True)
    tag = f"_{args.tag}" if args.tag else ""
    write_json(RESULTS / f"sound_branch_probe{tag}.json", out)


if __name__ == "__main__":
    main()
