"""VAR (Chang et al. 2021), Dif-VAR's predecessor: a triplet loss on (I, S+, S-).

The representation is Dif-VAR's network (same encoders, heads, empty-intent head b^I and
gating, Eq. 3) trained with

    alpha_t * max(0, |z^I - z^S+|^2 - |z^I - z^S-|^2 + margin) + alpha_bce * BCE(b^I, e)

instead of SupCon, so the comparison isolates the objective. In training, each non-empty pair
(I, S+) gets a negative S- drawn from the batch's sounds of another intent. RL is the flat
Dif-VAR policy with VAR's embeddings and the reward r^ic (Sec. 4.2: "Both our method and VAR
use Eq. 5").

Fine-tuning (App. F): the user gives a negative sound per image (``NAME.neg.wav``,
``UserPairs.negative_sounds``); VAR is fine-tuned on D_old (in-batch negatives) + the user's
triplets with the triplet loss, then PPO self-improves with r^i. Each triplet costs 2 labels:
with ``equal_label_budget`` VAR uses as many of the user's triplets as fit in ``len(pairs)``
labels (the label budget Dif-VAR gets from the same user).

Label usage in training: 2 per triplet (each non-empty training pair), 1 per empty-view pair.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import torch

from difvar.audio import SoundBank, ensure_corpus
from difvar.config import FinetuneConfig, RepTrainConfig, RLConfig, load_config, save_config
from difvar.config_methods import VARConfig
from difvar.methods.base import FinetuneJob, run_config
from difvar.methods.difvar_flat import DifVarFlat
from difvar.methods.finetune import (
    FINETUNE_REP_DIR,
    finetune_rl_config,
    goal_sound_overrides,
    old_training_pairs,
)
from difvar.methods.labels import var_labels
from difvar.representation import PairData, load_pairs, load_representation
from difvar.representation.image_views import random_shift
from difvar.representation.losses import empty_bce_loss, triplet_loss
from difvar.representation.model import DifVAR
from difvar.representation.train import (
    METRICS_FILE,
    REP_FILE,
    compute_centroids,
    embed_all,
    rep_metrics,
    save_representation,
    train_representation,
)
from difvar.representation.user_pairs import UserPairs
from difvar.rl.train import POLICY_FILE, train_rl
from difvar.utils import PathLike, read_json, resolve_device, seed_everything, write_json

VAR_REP_DIR = "rep-var"
VAR_CONFIG_FILE = "var.yaml"
OBJECTIVE = "triplet"
IMAGE_SHIFT = RepTrainConfig().image_shift  # px, as in Dif-VAR training


def in_batch_negatives(
    labels: torch.Tensor, non_empty: torch.Tensor
) -> tuple[torch.Tensor, torch.Tensor]:
    """For each non-empty pair, a random non-empty pair of another intent in the batch.

    Args:
        labels: ``(N,)`` intent ids; non_empty: ``(N,)`` bool.

    Returns ``(anchors, negatives)`` index tensors of equal length (anchors without any valid
    negative in the batch are dropped).
    """
    ne = non_empty.bool()
    valid = ne[:, None] & ne[None, :] & (labels[:, None] != labels[None, :])
    scores = torch.rand(valid.shape, device=labels.device).masked_fill(~valid, -1.0)
    best, neg = scores.max(1)
    anchors = torch.nonzero(best >= 0).flatten()
    return anchors, neg[anchors]


def var_loss(cfg: VARConfig) -> Callable[..., tuple[torch.Tensor, dict[str, float]]]:
    """The training loss for :func:`train_representation` (``loss_fn``): triplet + BCE.

    The triplet term is reported under ``contrastive`` (the name the training loop logs).
    """

    def loss(
        out: Any, y: torch.Tensor, non_empty: torch.Tensor, rep_cfg: RepTrainConfig
    ) -> tuple[torch.Tensor, dict[str, float]]:
        a, n = in_batch_negatives(y, non_empty)
        if len(a):
            trip = triplet_loss(out.z_image[a], out.z_sound[a], out.z_sound[n], cfg.margin)
        else:
            trip = out.z_image.sum() * 0.0
        bce = empty_bce_loss(out.empty_logit, non_empty)
        return cfg.alpha_triplet * trip + cfg.alpha_bce * bce, {
            "contrastive": trip.item(),
            "bce": bce.item(),
        }

    return loss


def _unseen_sounds(data: PairData) -> tuple[np.ndarray, np.ndarray] | None:
    name = str(data.attrs.get("sounds", ""))
    if not name:
        return None
    bank = SoundBank(ensure_corpus(name), "unseen")
    return bank.features, bank.labels


class VAR(DifVarFlat):
    """VAR's triplet representation + the flat policy with r^ic (the paper's "VAR")."""

    name = "var"
    augments_goals = False  # its triplet representation has no Dif-VAR sound statistics
    finetunes_sound_branch = False  # its triplet fine-tuning trains the whole model
    keeps_policy_without_rl = False

    def __init__(
        self, var: VARConfig | None = None, rep_train: RepTrainConfig | None = None
    ) -> None:
        self.var = var or VARConfig()
        self.rep_train = rep_train  # training settings when given bare pairs (default: defaults)

    def representation(self, rep: PathLike, run: Path, progress: bool = True) -> Path:
        """The VAR checkpoint to use, training it when ``rep`` is not one.

        ``rep`` may be a VAR folder (its ``rep-metrics.json`` says ``objective: triplet``), a
        pairs file (``.h5``; trained with ``rep_train`` or the default settings), or a Dif-VAR
        folder: then VAR is trained on the same pairs (``pairs_file`` in its metrics) with the
        same training settings (its ``config.yaml``), into ``run/rep-var``.
        """
        src = Path(rep)
        out = run / VAR_REP_DIR
        if (out / REP_FILE).is_file() and rep_metrics(out).get("objective") == OBJECTIVE:
            return out
        rep_cfg = self.rep_train or RepTrainConfig()
        if src.is_dir():
            metrics = rep_metrics(src)
            if metrics.get("objective") == OBJECTIVE:
                return src
            pairs = metrics.get("pairs_file")
            if not pairs:
                raise ValueError(
                    f"{src}: not a VAR representation and no pairs_file in its rep-metrics.json; "
                    "pass --rep PAIRS.h5 to train VAR's triplet representation"
                )
            if (src / "config.yaml").is_file():
                rep_cfg = load_config(RepTrainConfig, src / "config.yaml")
        elif src.suffix == ".h5":
            pairs = str(src)
        else:
            raise ValueError(f"{src}: expected a representation folder or a pairs file (.h5)")
        data = load_pairs(pairs)
        metrics = train_representation(
            data,
            rep_cfg,
            out,
            _unseen_sounds(data),
            loss_fn=var_loss(self.var),
            progress=progress,
        )
        metrics.update(
            objective=OBJECTIVE,
            margin=self.var.margin,
            pairs_file=str(Path(pairs).resolve()),
            triplets=int((~data.empty).sum()),
            empty_pairs=int(data.empty.sum()),
        )
        write_json(out / METRICS_FILE, metrics)
        return out

    def train_run(
        self, cfg: RLConfig, run: Path, rep: Path | None, progress: bool
    ) -> dict[str, Any]:
        if rep is None:
            raise ValueError(
                "var needs pairs or a representation: pass --rep PAIRS.h5, a VAR folder, or a "
                "Dif-VAR folder (VAR is then trained on the same pairs)"
            )
        run.mkdir(parents=True, exist_ok=True)
        save_config(self.var, run / VAR_CONFIG_FILE)
        rep_dir = self.representation(rep, run, progress)
        metrics = read_json(rep_dir / METRICS_FILE)
        return train_rl(
            cfg.model_copy(update={"method": self.name}),
            rep_dir / REP_FILE,
            run,
            progress=progress,
            extra_run_info={
                "label_usage": var_labels(
                    int(metrics.get("triplets", 0)),
                    int(metrics.get("empty_pairs", 0)),
                    cfg.steps,
                    cfg.reward,
                ),
                "pairs_file": metrics.get("pairs_file"),
                "rep_metrics": {k: v for k, v in metrics.items() if isinstance(v, int | float)},
            },
        )

    # ----------------------------------------------------------------- fine-tuning
    def select_triplets(self, pairs: UserPairs, seed: int) -> tuple[np.ndarray, int]:
        """Indices of the user's pairs VAR uses, and their labels (2 per triplet, 1 per empty)."""
        if pairs.negative_sounds is None:
            raise ValueError(
                "VAR fine-tuning needs a negative sound (another intent) for every image: "
                "add NAME.neg.wav next to each NAME.png (or a 'negative' CSV column)"
            )
        order = np.random.default_rng(seed).permutation(len(pairs))
        budget = len(pairs) if self.var.equal_label_budget else None
        keep, used = [], 0
        for i in order:
            cost = 1 if pairs.empty[i] else 2
            if budget is not None and used + cost > budget:
                continue
            keep.append(int(i))
            used += cost
        return np.sort(np.array(keep, np.int64)), used

    def finetune_representation(
        self,
        model: DifVAR,
        old: PairData,
        pairs: UserPairs,
        idx: np.ndarray,
        cfg: FinetuneConfig,
        progress: bool = True,
    ) -> tuple[DifVAR, list[dict[str, float]]]:
        """Triplet + BCE on D_old (in-batch negatives) and the user's triplets; new centroids."""
        from rich.progress import Progress

        assert pairs.negative_sounds is not None
        device = resolve_device(cfg.device)
        seed_everything(cfg.seed)
        model = model.to(device).train()
        k_old = len(old)
        images = np.concatenate([old.images, pairs.images[idx]])
        sounds = np.concatenate([old.sounds, pairs.sounds[idx]])
        negatives = np.concatenate([np.zeros_like(old.sounds), pairs.negative_sounds[idx]])
        labels = np.concatenate([old.intents, np.full(len(idx), -1, np.int64)])
        non_empty = np.concatenate([~old.empty, ~pairs.empty[idx]])
        opt = torch.optim.AdamW(model.parameters(), lr=cfg.rep_lr)
        gen = torch.Generator().manual_seed(cfg.seed)
        rng = np.random.default_rng(cfg.seed)
        n = len(labels)
        n_batches = max(1, n // cfg.batch_size)
        history = []
        with Progress(disable=not progress, transient=True) as bar:
            task = bar.add_task("fine-tuning VAR (triplets)", total=cfg.rep_epochs * n_batches)
            for epoch in range(cfg.rep_epochs):
                perm = rng.permutation(n)
                sums = {"triplet": 0.0, "bce": 0.0}
                for b in range(n_batches):
                    sel = np.sort(perm[b * cfg.batch_size : (b + 1) * cfg.batch_size])
                    img = random_shift(torch.as_tensor(images[sel]), IMAGE_SHIFT, gen).to(device)
                    out = model(img, torch.as_tensor(sounds[sel], device=device))
                    y = torch.as_tensor(labels[sel], device=device)
                    ne = torch.as_tensor(non_empty[sel], device=device)
                    is_old = torch.as_tensor(sel < k_old, device=device)
                    a, neg = in_batch_negatives(y, ne & is_old)
                    anchors = [out.z_image[a]]
                    pos = [out.z_sound[a]]
                    negs = [out.z_sound[neg]]
                    user = torch.nonzero(~is_old & ne).flatten()
                    if len(user):
                        _, z_neg = model.encode_sound(
                            torch.as_tensor(negatives[sel][user.cpu().numpy()], device=device)
                        )
                        anchors.append(out.z_image[user])
                        pos.append(out.z_sound[user])
                        negs.append(z_neg)
                    za, zp, zn = torch.cat(anchors), torch.cat(pos), torch.cat(negs)
                    trip = (
                        triplet_loss(za, zp, zn, self.var.margin)
                        if len(za)
                        else out.z_image.sum() * 0.0
                    )
                    bce = empty_bce_loss(out.empty_logit, ne)
                    loss = self.var.alpha_triplet * trip + self.var.alpha_bce * bce
                    opt.zero_grad(set_to_none=True)
                    loss.backward()
                    opt.step()
                    sums["triplet"] += trip.item()
                    sums["bce"] += bce.item()
                    bar.advance(task)
                history.append({"epoch": epoch + 1, **{k: v / n_batches for k, v in sums.items()}})
        model.eval()
        emb = embed_all(model, old, device)
        model.set_centroids(torch.as_tensor(compute_centroids(emb, old.intents, old.n_intents)))
        return model, history

    def finetune_job(self, job: FinetuneJob) -> dict[str, Any]:
        """App. F: triplet fine-tuning of VAR, then self-supervised PPO (the trained run's reward kind)."""
        run, out, cfg, pairs = job.run, job.out, job.cfg, job.pairs
        out.mkdir(parents=True, exist_ok=True)
        if (run / VAR_CONFIG_FILE).is_file():
            self.var = load_config(VARConfig, run / VAR_CONFIG_FILE)
        save_config(self.var, out / VAR_CONFIG_FILE)
        idx, labels_used = self.select_triplets(pairs, cfg.seed)
        rl = run_config(run)
        old, old_source = old_training_pairs(run, rl, cfg.old_pairs, cfg.seed)
        t0 = time.time()
        model, history = self.finetune_representation(
            load_representation(run / REP_FILE), old, pairs, idx, cfg, job.progress
        )
        rep_out = out / FINETUNE_REP_DIR
        save_representation(model, rep_out / REP_FILE, {"history": history, "objective": OBJECTIVE})
        n_trip = int((~pairs.empty[idx]).sum())
        n_empty = int(pairs.empty[idx].sum())
        write_json(
            out / "finetune.json",
            {
                "config": cfg.model_dump(),
                "user_pairs": len(pairs),
                "triplets_used": n_trip,
                "empty_pairs_used": n_empty,
                "labels_used": labels_used,
                "old_pairs": len(old),
                "old_source": old_source,
                "rep_seconds": round(time.time() - t0, 1),
                "history": history,
            },
        )
        overrides = goal_sound_overrides(job.goal_sounds, out)
        rl_cfg = finetune_rl_config(rl, cfg, method=self.name)
        return train_rl(
            rl_cfg,
            rep_out / REP_FILE,
            out,
            init_policy=run / POLICY_FILE,
            domain=cfg.domain,
            env_overrides=overrides,
            progress=job.progress,
            extra_run_info={
                "finetuned_from": str(run),
                "label_usage": var_labels(n_trip, n_empty, cfg.rl_steps, rl_cfg.reward),
            },
        )
