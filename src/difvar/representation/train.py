"""Training Dif-VAR on labelled pairs (SupCon + BCE, Eq. 2), with checkpoints and resume.

``train_representation`` writes into its output folder:

* ``rep.pt`` — the final model (weights, centroids, config, intent names);
* ``last.pt`` — the latest epoch (model + optimizer), used to resume;
* ``config.yaml``, ``rep-metrics.json``, ``history.json``, ``loss.png``, ``embeddings.png``;
* ``tb/`` — TensorBoard logs.

Training is deterministic on CPU for a fixed seed and ``num_threads=1``, and a resumed run is
bit-identical to an uninterrupted one: ``last.pt`` holds the augmentation generator's and the
batch order's random states. A checkpoint that cannot be read (truncated by a kill, or not a
checkpoint) raises a ``ValueError`` that names the file and what to do.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import torch

from difvar.config import RepBranches, RepModelConfig, RepTrainConfig, save_config
from difvar.representation.generalisation import ProxyConfig, rep_generalisation
from difvar.representation.image_views import augment_images
from difvar.representation.losses import empty_bce_loss, ssc_loss, supcon_loss
from difvar.representation.model import EMBED_BATCH, DifVAR
from difvar.representation.pairs import PairData
from difvar.representation.sound_views import augment_mfcc
from difvar.utils import (
    PathLike,
    atomic_path,
    read_json_if_present,
    resolve_device,
    seed_everything,
    write_json,
)

REP_FILE = "rep.pt"  # a trained Dif-VAR (or VAR), in its folder and in every run that uses it
METRICS_FILE = "rep-metrics.json"  # what its training measured, beside it
PAIRS_ATTRS = ("env", "env_name", "sounds", "domain", "n_intents", "intent_names")


def _torch_load(path: Path, device: str, fix: str) -> Any:
    """``torch.load`` whose error names the file and says what to do (``fix``)."""
    try:
        return torch.load(path, map_location=device, weights_only=False)
    except Exception as exc:  # zip / pickle / EOF errors of a truncated file
        raise ValueError(
            f"{path}: unreadable checkpoint (truncated or not a torch file: {exc}); {fix}"
        ) from exc


def split_by_episode(
    data: PairData, val_fraction: float, seed: int
) -> tuple[np.ndarray, np.ndarray]:
    """Train / held-out indices; whole scene layouts (episodes) go to one side."""
    eps = np.unique(data.episode)
    rng = np.random.default_rng(seed)
    n_val = max(1, int(round(len(eps) * val_fraction))) if val_fraction > 0 and len(eps) > 1 else 0
    val_eps = set(rng.choice(eps, size=n_val, replace=False).tolist()) if n_val else set()
    is_val = np.array([e in val_eps for e in data.episode])
    return np.flatnonzero(~is_val), np.flatnonzero(is_val)


def augment_sounds(
    sounds: torch.Tensor,
    has_sound: torch.Tensor,
    model: DifVAR,
    cfg: RepTrainConfig,
    gen: torch.Generator,
) -> torch.Tensor:
    """A batch's MFCC ``(B, l, m)`` float32 (CPU) with a ``cfg.sound_augment`` fraction of its
    sounds (``has_sound`` ``(B,)`` bool; "nothing here" stays silent) replaced by a random view
    (:func:`difvar.representation.generalisation.augment_mfcc`). Unchanged when it is 0."""
    if cfg.sound_augment <= 0:
        return sounds
    pick = (torch.rand(len(sounds), generator=gen) < cfg.sound_augment) & has_sound
    if not pick.any():
        return sounds
    view = ProxyConfig(
        vtlp=cfg.sound_vtlp,
        band_limit_p=cfg.sound_band_limit_p,
        branch_dropout=cfg.sound_branch_dropout,
    )
    mean = model.f_sound.mfcc_mean.detach().cpu()
    std = model.f_sound.mfcc_std.detach().cpu()
    out = sounds.clone()
    out[pick] = augment_mfcc(sounds[pick], mean, std, gen, view)
    return out


def trainable_parameters(model: DifVAR, branches: RepBranches) -> list[torch.nn.Parameter]:
    """The parameters the optimiser changes (``RepTrainConfig.train_branches``): all of them,
    or only the sound branch's (f^S, g^S). The others are frozen (``requires_grad`` False)."""
    prefixes = {"both": ("",), "sound": ("f_sound.", "g_sound.")}[branches]
    out = []
    for name, p in model.named_parameters():
        p.requires_grad_(name.startswith(prefixes))
        if p.requires_grad:
            out.append(p)
    return out


def _batches(n: int, batch_size: int, rng: np.random.Generator) -> list[np.ndarray]:
    idx = rng.permutation(n)
    nb = max(1, n // batch_size)
    return [idx[i * batch_size : (i + 1) * batch_size] for i in range(nb)]


@torch.no_grad()
def embed_all(
    model: DifVAR, data: PairData, device: str, batch: int = EMBED_BATCH
) -> dict[str, np.ndarray]:
    """z^I, b^I logits and z^S for every pair: ``{"z_image", "empty_logit", "z_sound"}``."""
    model.eval()
    zi, el, zs = [], [], []
    for s in range(0, len(data), batch):
        img = torch.as_tensor(data.images[s : s + batch], device=device)
        snd = torch.as_tensor(data.sounds[s : s + batch], device=device)
        _, z, e = model.encode_image(img)
        _, z2 = model.encode_sound(snd)
        zi.append(z.cpu().numpy())
        el.append(e.cpu().numpy())
        zs.append(z2.cpu().numpy())
    return {
        "z_image": np.concatenate(zi),
        "empty_logit": np.concatenate(el),
        "z_sound": np.concatenate(zs),
    }


def compute_centroids(
    emb: dict[str, np.ndarray], intents: np.ndarray, n_intents: int
) -> np.ndarray:
    """C_i: mean of the image and sound embeddings of intent i, ``(M, d)`` (non-empty intents)."""
    cents = []
    for i in range(n_intents):
        sel = intents == i
        if not sel.any():
            raise ValueError(f"no training pairs of intent {i}: cannot compute its centroid")
        cents.append(np.concatenate([emb["z_image"][sel], emb["z_sound"][sel]]).mean(0))
    return np.stack(cents).astype(np.float32)


def nearest_centroid(z: np.ndarray, centroids: np.ndarray) -> np.ndarray:
    """Eq. 7: argmax_i z . C_i / |C_i|, ``(N,)``."""
    c = centroids / np.linalg.norm(centroids, axis=1, keepdims=True)
    return np.argmax(z @ c.T, axis=1)


def centroid_geometry(centroids: np.ndarray) -> dict[str, Any]:
    """Cosines between the intent centroids ``(M, d)``: the geometry the reward inherits.

    Eq. 4 pays ``cos(v^I, v^S_g)``, so a wrong intent whose centroid has cosine ``c`` with the
    goal's pays about ``c`` per step: positive ``c`` makes wrong views a (small) attractor,
    negative ``c`` a penalty. Returns ``centroid_cos`` (``M x M``, rounded) and
    ``centroid_cos_max_offdiag`` / ``centroid_cos_min_offdiag``.
    """
    c = centroids / np.linalg.norm(centroids, axis=1, keepdims=True)
    cos = c @ c.T
    off = cos[~np.eye(len(c), dtype=bool)]
    return {
        "centroid_cos": np.round(cos.astype(np.float64), 3).tolist(),
        "centroid_cos_max_offdiag": float(off.max()) if off.size else float("nan"),
        "centroid_cos_min_offdiag": float(off.min()) if off.size else float("nan"),
    }


@torch.no_grad()
def sound_accuracy(model: DifVAR, sounds: np.ndarray, labels: np.ndarray, device: str) -> float:
    """Nearest-centroid intent accuracy of sound embeddings."""
    model.eval()
    zs = [
        model.encode_sound(torch.as_tensor(sounds[s : s + EMBED_BATCH], device=device))[1]
        .cpu()
        .numpy()
        for s in range(0, len(sounds), EMBED_BATCH)
    ]
    pred = nearest_centroid(np.concatenate(zs), model.centroids.cpu().numpy())
    return float((pred == labels).mean())


def image_metrics(model: DifVAR, data: PairData, device: str) -> dict[str, float]:
    """On held-out pairs: empty-head accuracy, intent accuracy of non-empty views, and both."""
    emb = embed_all(model, data, device)
    pred_non_empty = emb["empty_logit"] >= 0
    true_non_empty = ~data.empty
    cls = nearest_centroid(emb["z_image"], model.centroids.cpu().numpy())
    full = np.where(pred_non_empty, cls, data.n_intents)
    ne = true_non_empty
    return {
        "image_empty_acc": float((pred_non_empty == true_non_empty).mean()),
        "image_intent_acc": float((cls[ne] == data.intents[ne]).mean())
        if ne.any()
        else float("nan"),
        "image_full_acc": float((full == data.intents).mean()),
    }


def save_representation(model: DifVAR, path: PathLike, extra: dict[str, Any] | None = None) -> None:
    """Write a self-contained checkpoint (weights, centroids, model config, extras), atomically."""
    payload = {
        "state_dict": model.state_dict(),
        "model_config": model.cfg.model_dump(),
        **(extra or {}),
    }
    with atomic_path(path, suffix=".pt") as tmp:
        torch.save(payload, tmp)


def rep_file(path: PathLike) -> Path:
    """The checkpoint ``path`` names: ``path/rep.pt`` for a representation folder, else
    ``path`` itself."""
    p = Path(path)
    return p / REP_FILE if p.is_dir() else p


def rep_metrics(path: PathLike) -> dict[str, Any]:
    """``rep-metrics.json`` of a representation (its folder or its ``rep.pt``); ``{}`` when
    there is none (a representation from elsewhere)."""
    return read_json_if_present(rep_file(path).parent / METRICS_FILE)


def load_representation(path: PathLike, device: str = "cpu") -> DifVAR:
    """Load a Dif-VAR checkpoint (a ``rep.pt`` file or a folder holding one)."""
    p = rep_file(path)
    if not p.is_file():
        raise FileNotFoundError(f"{p}: no Dif-VAR checkpoint (train one with `difvar train-rep`)")
    payload = _torch_load(
        p, device, "train it again with `difvar train-rep` (or copy a complete file)"
    )
    if (
        not isinstance(payload, dict)
        or "state_dict" not in payload
        or "model_config" not in payload
    ):
        raise ValueError(f"{p}: not a Dif-VAR checkpoint (keys {sorted(payload)})")
    model_config = dict(payload["model_config"])
    model_config.setdefault("norm", "none")  # checkpoints from before encoder normalisation
    model = DifVAR(RepModelConfig.model_validate(model_config))
    model.load_state_dict(payload["state_dict"])
    model.intent_names = payload.get("intent_names", [])  # type: ignore[attr-defined]
    model.pairs_attrs = payload.get("pairs_attrs", {})  # type: ignore[attr-defined]
    return model.to(device).eval()


LossFn = Callable[
    [Any, torch.Tensor, torch.Tensor, RepTrainConfig], tuple[torch.Tensor, dict[str, float]]
]


def difvar_loss(
    out: Any, y: torch.Tensor, non_empty: torch.Tensor, cfg: RepTrainConfig
) -> tuple[torch.Tensor, dict[str, float]]:
    """Eq. 2: alpha_1 SupCon + alpha_2 BCE."""
    con = supcon_loss(out.z_image, out.z_sound, y, cfg.temperature)
    bce = empty_bce_loss(out.empty_logit, non_empty)
    return cfg.alpha_contrastive * con + cfg.alpha_bce * bce, {
        "contrastive": con.item(),
        "bce": bce.item(),
    }


def finetune_loss(
    out: Any, y: torch.Tensor, non_empty: torch.Tensor, cfg: RepTrainConfig
) -> tuple[torch.Tensor, dict[str, float]]:
    """Alg. 1 line 8: alpha_1 SSC + alpha_2 BCE (labels y are not used)."""
    con = ssc_loss(out.z_image, out.z_sound, cfg.temperature)
    bce = empty_bce_loss(out.empty_logit, non_empty)
    return cfg.alpha_contrastive * con + cfg.alpha_bce * bce, {
        "contrastive": con.item(),
        "bce": bce.item(),
    }


def start_from(init: DifVAR, want: RepModelConfig) -> DifVAR:
    """A copy of ``init`` to train further on pairs made for ``want``: the same network, or,
    when the pairs carry the hybrid front end's words and ``init`` hears none, ``init``'s
    weights with a fresh word branch (f^S adds its output to the CNN's, so what ``init``
    learnt stays where it was). Any other front-end mismatch is a ValueError."""
    if init.cfg.word_bins == want.word_bins:
        model = DifVAR(init.cfg)
        model.load_state_dict(init.state_dict())
        return model
    if init.cfg.word_bins:
        raise ValueError(
            f"the init Dif-VAR hears {init.cfg.word_bins} word bins, the pairs {want.word_bins}: "
            "collect the pairs with the init's --word-bins"
        )
    words = {k: getattr(want, k) for k in ("word_bins", "word_lm", "word_hidden")}
    model = DifVAR(init.cfg.model_copy(update=words))
    missing, unexpected = model.load_state_dict(init.state_dict(), strict=False)
    assert not unexpected and all(k.startswith("f_sound.words.") for k in missing), missing
    return model


def train_representation(
    data: PairData,
    cfg: RepTrainConfig,
    out_dir: PathLike,
    unseen_sounds: tuple[np.ndarray, np.ndarray] | None = None,
    *,
    init: DifVAR | None = None,
    loss_fn: LossFn = difvar_loss,
    centroid_data: PairData | None = None,
    progress: bool = True,
) -> dict[str, Any]:
    """Train (or fine-tune, with ``init`` and ``loss_fn=finetune_loss``) Dif-VAR on pairs.

    Args:
        data: pairs ``(I, S, y)``; y is used only by SupCon and the metrics.
        unseen_sounds: ``(mfcc (K, l, m), intent ids (K,))`` of unseen speakers for
            ``sound_intent_acc_unseen``.
        init: start from these weights (fine-tuning); otherwise a fresh network.
        centroid_data: pairs whose embeddings define the centroids (default: ``data``'s
            training part).

    Resumes from ``out_dir/last.pt`` when it exists and matches the config.
    """
    from rich.progress import BarColumn, Progress, TextColumn, TimeRemainingColumn
    from torch.utils.tensorboard import SummaryWriter

    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    save_config(cfg, out / "config.yaml")
    seed_everything(cfg.seed)
    torch.set_num_threads(cfg.num_threads)
    device = resolve_device(cfg.device)
    train_idx, val_idx = split_by_episode(data, cfg.val_fraction, cfg.seed)
    train, val = data.subset(train_idx), data.subset(val_idx)
    if init is not None:
        model = start_from(init, cfg.model)
    else:
        if cfg.model.image_size != data.images.shape[-1]:
            cfg.model.image_size = int(data.images.shape[-1])
        model = DifVAR(cfg.model)
        snd = train.sounds[~train.empty]
        if not len(snd):
            raise ValueError("no pair has a sound: cannot train the sound encoder (all S = 0)")
        model.f_sound.set_stats(snd.mean(axis=(0, 1)), snd.std(axis=(0, 1)))
    if cfg.train_branches == "sound" and init is None:
        raise ValueError(
            "train_branches='sound' keeps a trained Dif-VAR's image branch: give its weights "
            "as init (`difvar train-rep --init FOLDER`)"
        )
    model.to(device)
    params = trainable_parameters(model, cfg.train_branches)
    opt = torch.optim.AdamW(params, lr=cfg.lr, weight_decay=cfg.weight_decay)
    n_batches = max(1, len(train) // cfg.batch_size)
    sched = torch.optim.lr_scheduler.OneCycleLR(
        opt, max_lr=cfg.lr, total_steps=cfg.epochs * n_batches, pct_start=0.15
    )
    start_epoch, history = 0, []
    last = out / "last.pt"
    gen = torch.Generator().manual_seed(cfg.seed)
    rng = np.random.default_rng(cfg.seed)
    if last.is_file():
        ck = _torch_load(last, device, "delete it to train from the first epoch")
        if ck.get("config") == cfg.model_dump(mode="json") and ck.get("n_train") == len(train):
            model.load_state_dict(ck["state_dict"])
            opt.load_state_dict(ck["optimizer"])
            sched.load_state_dict(ck["scheduler"])
            start_epoch, history = ck["epoch"], ck["history"]
            if "gen_state" in ck:
                gen.set_state(ck["gen_state"])
                rng.bit_generator.state = ck["rng_state"]
            else:  # checkpoints from before the random states were saved
                rng = np.random.default_rng(cfg.seed + start_epoch)
            if progress and start_epoch < cfg.epochs:
                print(f"resuming from epoch {start_epoch} of {cfg.epochs} ({last})", flush=True)
    writer = SummaryWriter(str(out / "tb"))
    t0 = time.time()
    columns = [
        TextColumn("{task.description}"),
        BarColumn(),
        TextColumn("{task.completed}/{task.total}"),
        TimeRemainingColumn(),
    ]
    with Progress(*columns, disable=not progress, transient=True) as bar:
        task = bar.add_task(
            "training Dif-VAR", total=cfg.epochs * n_batches, completed=start_epoch * n_batches
        )
        for epoch in range(start_epoch, cfg.epochs):
            model.train()
            sums: dict[str, float] = {"loss": 0.0, "contrastive": 0.0, "bce": 0.0}
            for b in _batches(len(train), cfg.batch_size, rng):
                img = augment_images(torch.as_tensor(train.images[b]), cfg, gen).to(device)
                has_sound = torch.as_tensor(~train.empty[b])
                snd = augment_sounds(
                    torch.as_tensor(train.sounds[b]), has_sound, model, cfg, gen
                ).to(device)
                y = torch.as_tensor(train.intents[b], device=device)
                ne = has_sound.to(device)
                loss, parts = loss_fn(model(img, snd), y, ne, cfg)
                opt.zero_grad(set_to_none=True)
                loss.backward()
                opt.step()
                sched.step()
                sums["loss"] += loss.item()
                for k, v in parts.items():
                    sums[k] += v
                bar.advance(task)
            rec = {
                "epoch": epoch + 1,
                **{k: v / n_batches for k, v in sums.items()},
                "seconds": time.time() - t0,
            }
            _update_centroids(model, centroid_data or train, device)
            if len(val):
                rec.update(image_metrics(model, val, device))
            history.append(rec)
            for k, v in rec.items():
                if k != "epoch" and isinstance(v, float) and math.isfinite(v):
                    writer.add_scalar(f"rep/{k}", v, epoch + 1)
            with atomic_path(last, suffix=".pt") as tmp:
                torch.save(
                    {
                        "state_dict": model.state_dict(),
                        "optimizer": opt.state_dict(),
                        "scheduler": sched.state_dict(),
                        "epoch": epoch + 1,
                        "history": history,
                        "config": cfg.model_dump(mode="json"),
                        "n_train": len(train),
                        "gen_state": gen.get_state(),
                        "rng_state": rng.bit_generator.state,
                    },
                    tmp,
                )
    writer.close()
    _update_centroids(model, centroid_data or train, device)
    metrics: dict[str, Any] = {
        "pairs": len(data),
        "train_pairs": len(train),
        "heldout_pairs": len(val),
        "epochs": cfg.epochs,
        "final_loss": history[-1]["loss"] if history else float("nan"),
        "train_seconds": round(sum(h["seconds"] for h in history[-1:]), 1),
    }
    metrics.update(centroid_geometry(model.centroids.cpu().numpy()))
    if len(val):
        metrics.update(image_metrics(model, val, device))
    snd_train = train.sounds[~train.empty]
    metrics["sound_intent_acc_train"] = sound_accuracy(
        model, snd_train, train.intents[~train.empty], device
    )
    if unseen_sounds is not None:
        metrics["sound_intent_acc_unseen"] = sound_accuracy(
            model, unseen_sounds[0], unseen_sounds[1], device
        )
        metrics["unseen_clips"] = int(len(unseen_sounds[1]))
    # unseen accuracy by engine and wording; leave-one-engine/phrasing-out proxies
    metrics.update(rep_generalisation(model, data, cfg))
    save_representation(
        model,
        out / REP_FILE,
        {
            "intent_names": list(data.attrs.get("intent_names", [])),
            "pairs_attrs": {k: data.attrs[k] for k in PAIRS_ATTRS if k in data.attrs},
            "metrics": metrics,
        },
    )
    write_json(out / METRICS_FILE, metrics)
    write_json(out / "history.json", history)
    _plot_history(history, out / "loss.png")
    _plot_embeddings(model, val if len(val) else train, device, out / "embeddings.png")
    return metrics


def _update_centroids(model: DifVAR, data: PairData, device: str) -> None:
    emb = embed_all(model, data, device)
    model.set_centroids(torch.as_tensor(compute_centroids(emb, data.intents, data.n_intents)))


def _plot_history(history: list[dict[str, float]], path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    if not history:
        return
    fig, ax = plt.subplots(1, 2, figsize=(9, 3.2))
    ep = [h["epoch"] for h in history]
    for k in ("loss", "contrastive", "bce"):
        ax[0].plot(ep, [h[k] for h in history], label=k)
    ax[0].set_xlabel("epoch")
    ax[0].legend()
    for k in ("image_intent_acc", "image_empty_acc", "image_full_acc"):
        if k in history[-1]:
            ax[1].plot(ep, [h[k] for h in history], label=k)
    ax[1].set_xlabel("epoch")
    ax[1].set_ylim(0, 1.02)
    if ax[1].lines:
        ax[1].legend()
    fig.tight_layout()
    with atomic_path(path, suffix=".png") as tmp:
        fig.savefig(tmp, dpi=100)
    plt.close(fig)


def _plot_embeddings(
    model: DifVAR, data: PairData, device: str, path: Path, max_points: int = 1500
) -> None:
    """PCA of image (circles) and sound (triangles) embeddings coloured by intent (App. G style)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    sel = np.random.default_rng(0).permutation(len(data))[:max_points]
    sub = data.subset(np.sort(sel))
    emb = embed_all(model, sub, device)
    z = np.concatenate([emb["z_image"], emb["z_sound"][~sub.empty]])
    y = np.concatenate([sub.intents, sub.intents[~sub.empty]])
    kind = np.r_[np.zeros(len(sub)), np.ones(int((~sub.empty).sum()))]
    zc = z - z.mean(0)
    _, _, vt = np.linalg.svd(zc, full_matrices=False)
    xy = zc @ vt[:2].T
    fig, ax = plt.subplots(figsize=(4.5, 4.5))
    for k, marker in ((0, "o"), (1, "^")):
        m = kind == k
        ax.scatter(
            xy[m, 0], xy[m, 1], c=y[m], cmap="tab10", vmin=0, vmax=9, s=8, marker=marker, alpha=0.6
        )
    ax.set_title("Dif-VAR embeddings (PCA): o image, ^ sound")
    fig.tight_layout()
    with atomic_path(path, suffix=".png") as tmp:
        fig.savefig(tmp, dpi=100)
    plt.close(fig)
