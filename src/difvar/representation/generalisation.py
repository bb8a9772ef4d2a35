"""Honest proxies for new voices and new wordings: leave-one-engine / family / phrasing out.

Every spoken set's "unseen speakers" are voices of the same three TTS engines that speak in
training, and say mostly the same phrasings; that split overstates how well a new person, or a
new wording, is understood. This module measures it instead:

* **leave-one-engine-out**: train the sound branch on the other engines' training voices, test on
  every clip of the held-out engine (only clips whose text the training side also says, so the
  number measures the voice, not the wording);
* **leave-one-family-out**: the same for a *family* of voices sharing a source: a recorded
  person rendered by several engines (flite ``kal`` + festival ``kal_diphone``), and all
  recorded voices together (everything that is not espeak-ng's formant synthesiser);
* **leave-phrasing-out**: the texts of each intent said by training speakers are dealt into
  ``folds`` folds; fold k trains on training speakers saying the other folds' texts and tests on
  *unseen* speakers saying fold k's texts; accuracy is pooled over folds, per intent.

A fold trains only Dif-VAR's sound branch (f^S + g^S) with SupCon among sounds (one augmented
view per clip, same-intent clips are positives) for a fixed number of steps; accuracy is the
nearest-centroid intent (Eq. 7) with centroids = mean training embedding per intent.
:func:`sound_proxy` runs every fold of a set; :func:`unseen_breakdown` splits a trained model's
unseen-speaker accuracy by engine, family and wording (for ``rep-metrics.json``).
"""

from __future__ import annotations

import time
from collections.abc import Iterator
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np
import torch

from difvar.audio.asr import CommandsLM
from difvar.audio.features import DEFAULT_MFCC, load_audio, load_features, mfcc_key
from difvar.audio.manifest import Clip, read_manifest
from difvar.audio.words import hearing_lm, with_set_words
from difvar.config import RepModelConfig
from difvar.representation.losses import supcon_loss
from difvar.representation.model import EMBED_BATCH, DifVAR
from difvar.representation.sound_views import AcousticVariants, augment_mfcc
from difvar.utils import PathLike, seed_everything

ESPEAK_FAMILY = "espeak-ng"
RECORDED_FAMILY = "recorded"  # every voice built from a recorded person (flite, festival, ...)
TEST_ROOMS_SEED_OFFSET = 104_729  # the test's rooms are never the training rooms
MIN_TEST_CLIPS = 8  # an engine / family with fewer testable clips is not a fold


@dataclass(frozen=True)
class ProxyConfig:
    """How one fold's sound branch is trained (defaults = ``benchmarks/sound_sets.py``).

    Attributes:
        steps: optimizer steps (batch ``batch``), one-cycle schedule.
        lr / weight_decay / temperature: AdamW and SupCon settings.
        max_shift_frames / time_mask_frames / coef_mask / noise_std / c0_gain_std /
            stretch_range: the MFCC view augmentation (standardised units; masks are
            SpecAugment-style time and coefficient masks; c0 gain = loudness jitter).
        vtlp: vocal-tract-length perturbation: each clip's spectral envelope is warped along
            the mel axis by a factor drawn from ``[1 - vtlp, 1 + vtlp]`` (0 = off).
        band_limit_p: probability that a clip is heard through a telephone band (300-3400 Hz;
            mel bands outside it fall to the clip's floor).
        room_p: probability that a training clip is heard in a simulated room, its waveform
            convolved with one of ``rooms`` impulse responses (pyroomacoustics; a reverberation
            time of 0.2-0.8 s, the microphone 0.5-4 m away); each clip has ``room_variants``
            of them, computed once per fold (:class:`~.sound_views.AcousticVariants`).
        phone_p: probability that a training clip is heard down a telephone line (G.711
            mu-law at 8 kHz, on the waveform; independent of ``room_p``).
        branch_dropout: the hybrid front end's share of training views that keep one part
            only (half the words alone, half the MFCC alone), so each branch learns the
            intents (:func:`~.sound_views.augment_mfcc`).
        test_in_rooms: the test clips are heard in rooms too, each in one of ``rooms`` other
            rooms (drawn with another seed than the training rooms): how a command said
            across a real room is understood.
        n_mels / sample_rate: the mel bands and rate the MFCC were made with (to undo the DCT).
        folds: phrasing folds for leave-phrasing-out.
        seed: seeds torch, numpy and the batch order.
    """

    steps: int = 300
    batch: int = 64
    lr: float = 2e-3
    weight_decay: float = 1e-4
    temperature: float = 0.1
    max_shift_frames: int = 8
    time_mask_frames: int = 6
    coef_mask: int = 4
    noise_std: float = 0.15
    c0_gain_std: float = 0.25
    stretch_range: tuple[float, float] = (0.8, 1.2)
    folds: int = 3
    seed: int = 0
    model: RepModelConfig = field(default_factory=RepModelConfig)
    vtlp: float = 0.0
    band_limit_p: float = 0.0
    room_p: float = 0.0
    phone_p: float = 0.0
    room_variants: int = 2
    rooms: int = 32
    test_in_rooms: bool = False
    branch_dropout: float = 0.0
    n_mels: int = 64
    sample_rate: int = 16000


def train_sound_branch(
    features: np.ndarray,
    labels: np.ndarray,
    cfg: ProxyConfig,
    variants: AcousticVariants | None = None,
) -> tuple[DifVAR, dict[str, float]]:
    """Train f^S + g^S on MFCC ``(N, l, m)`` float32 with intent ids ``(N,)`` by SupCon; with
    ``variants`` (of the same N clips) a batch's clips are first swapped for their room and
    telephone versions with ``cfg.room_p`` and ``cfg.phone_p``.

    Returns the model (eval mode) and ``{"final_loss", "train_seconds", "steps"}``.
    """
    seed_everything(cfg.seed)
    model = DifVAR(cfg.model)
    model.f_sound.set_stats(features.mean(axis=(0, 1)), features.std(axis=(0, 1)))
    params = list(model.f_sound.parameters()) + list(model.g_sound.parameters())
    opt = torch.optim.AdamW(params, lr=cfg.lr, weight_decay=cfg.weight_decay)
    sched = torch.optim.lr_scheduler.OneCycleLR(
        opt, max_lr=cfg.lr, total_steps=max(1, cfg.steps), pct_start=0.2
    )
    x = torch.as_tensor(features)
    y = torch.as_tensor(labels)
    mean, std = model.f_sound.mfcc_mean, model.f_sound.mfcc_std
    gen = torch.Generator().manual_seed(cfg.seed)

    def batches() -> Iterator[torch.Tensor]:
        while True:
            perm = torch.randperm(len(x), generator=gen)
            for s in range(max(1, len(x) // cfg.batch)):
                yield perm[s * cfg.batch : (s + 1) * cfg.batch]

    model.train()
    it = batches()
    losses = []
    t0 = time.time()
    for _ in range(cfg.steps):
        b = next(it)
        xb = x[b] if variants is None else variants.apply(x[b], b, gen, cfg.room_p, cfg.phone_p)
        _, z = model.encode_sound(augment_mfcc(xb, mean, std, gen, cfg))
        loss = supcon_loss(z, z, y[b], cfg.temperature)
        opt.zero_grad(set_to_none=True)
        loss.backward()
        opt.step()
        sched.step()
        losses.append(float(loss.item()))
    model.eval()
    return model, {
        "final_loss": round(float(np.mean(losses[-20:])), 4) if losses else float("nan"),
        "train_seconds": round(time.time() - t0, 1),
        "steps": cfg.steps,
    }


@torch.no_grad()
def embed_sounds(model: DifVAR, features: np.ndarray) -> np.ndarray:
    """z^S ``(N, d)`` float32 of MFCC ``(N, l, m)``."""
    model.eval()
    if not len(features):
        return np.zeros((0, model.cfg.embed_dim), np.float32)
    return np.concatenate(
        [
            model.encode_sound(torch.as_tensor(features[i : i + EMBED_BATCH]))[1].numpy()
            for i in range(0, len(features), EMBED_BATCH)
        ]
    )


def nearest(z: np.ndarray, centroids: np.ndarray) -> np.ndarray:
    """Eq. 7: argmax_i z . C_i / |C_i| for ``z (N, d)``, ``centroids (M, d)`` -> ``(N,)``."""
    c = centroids / np.linalg.norm(centroids, axis=1, keepdims=True)
    return np.argmax(z @ c.T, axis=1)


def accuracy_report(pred: np.ndarray, labels: np.ndarray, intents: list[str]) -> dict[str, Any]:
    """``{"accuracy", "clips", "per_intent": {name: acc}}`` (intents without clips left out)."""
    per = {
        name: round(float((pred[labels == i] == i).mean()), 4)
        for i, name in enumerate(intents)
        if (labels == i).any()
    }
    return {
        "accuracy": round(float((pred == labels).mean()), 4) if len(labels) else None,
        "clips": int(len(labels)),
        "per_intent": per,
    }


# --- the clips of a set and its folds -----------------------------------------------------------


def voice_family(engine: str, person: str) -> str:
    """The source a voice is built from: ``espeak-ng`` (formant synthesis) or the person."""
    return ESPEAK_FAMILY if engine == ESPEAK_FAMILY else (person or engine)


@dataclass
class SetClips:
    """Every clip of a sound set with what the folds need.

    Attributes:
        features: ``(N, l, m)`` float32 MFCC; ``labels``: ``(N,)`` int64 intent ids.
        engine / family / text / split / path: ``(N,)`` str arrays from the manifest (a
            path relative to ``root``, the set's folder, or absolute).
        intents: intent names (index = id).
        held_phrases: texts only unseen speakers say (the set's own held-out wordings).
    """

    features: np.ndarray
    labels: np.ndarray
    engine: np.ndarray
    family: np.ndarray
    text: np.ndarray
    split: np.ndarray
    intents: list[str]
    held_phrases: set[str]
    path: np.ndarray
    root: Path
    word_bins: int = 0

    @classmethod
    def load(
        cls,
        root: PathLike,
        intents: list[str] | None = None,
        word_bins: int = 0,
        word_lm: str = "general",
    ) -> SetClips:
        """Read ``root/manifest.csv`` and its MFCC cache (build the set first); with
        ``word_bins`` the hybrid front end's input, the ASR's word vector of each clip after
        its MFCC (:func:`difvar.audio.words.with_words`; transcribed once into the set's
        folder, with the language model ``word_lm``: ``commands`` = the set's training
        texts)."""
        root = Path(root)
        clips: list[Clip] = read_manifest(root / "manifest.csv")
        cache = root / f"features-{mfcc_key(DEFAULT_MFCC)}.npz"
        if not cache.is_file():
            from difvar.audio.corpora import build_features

            build_features(root, clips, DEFAULT_MFCC)
        paths, feats = load_features(cache)
        index = {p: i for i, p in enumerate(paths)}
        intents = intents or list(dict.fromkeys(c.intent for c in clips))
        clips = [c for c in clips if c.intent in intents and c.path in index]
        train_texts = {c.extra.get("text", "") for c in clips if c.split == "train"}
        held = {
            c.extra.get("text", "")
            for c in clips
            if c.split == "unseen" and c.extra.get("text", "") not in train_texts
        }
        spec_held = _spec_unseen_phrases(root)
        if spec_held is not None:  # a set's declared held-out wordings (a grammar's held-out part)
            held &= spec_held
        features = np.stack([feats[index[c.path]] for c in clips]).astype(np.float32)
        return cls(
            features=with_set_words(
                root,
                [c.path for c in clips],
                features,
                word_bins,
                False,
                hearing_lm(root, word_bins, word_lm),
            ),
            labels=np.array([intents.index(c.intent) for c in clips], np.int64),
            engine=np.array([c.engine for c in clips]),
            family=np.array(
                [voice_family(c.engine, c.extra.get("person", c.speaker)) for c in clips]
            ),
            text=np.array([c.extra.get("text", "") for c in clips]),
            split=np.array([c.split for c in clips]),
            intents=list(intents),
            held_phrases=held - {""},
            path=np.array([c.path for c in clips]),
            root=root,
            word_bins=word_bins,
        )

    def heard_with(self, lm: CommandsLM) -> SetClips:
        """The same clips with the words heard under the commands model ``lm`` (a fold's own
        training texts: leave-phrasing-out must not teach the recogniser the held-out ones)."""
        mfcc = self.features[..., : self.features.shape[-1] - self.word_bins]
        heard = with_set_words(self.root, self.path.tolist(), mfcc, self.word_bins, False, lm)
        return replace(self, features=heard)

    def waves(self, idx: np.ndarray) -> list[np.ndarray]:
        """The waveforms ``(n_samples,)`` float32 of clips ``idx``, at the MFCC's rate."""
        return [load_audio(self.root / p, DEFAULT_MFCC.sample_rate) for p in self.path[idx]]


def _spec_unseen_phrases(root: Path) -> set[str] | None:
    """The registered set's ``unseen_phrases`` (by ``corpus.json``'s name), if it has any.

    With hundreds of phrasings many training wordings are, by chance, said only by unseen
    speakers; they are not "held out" and must not count as such.
    """
    from difvar.audio.corpora import CORPORA
    from difvar.utils import read_json

    info = root / "corpus.json"
    spec = CORPORA.get(str(read_json(info).get("name", ""))) if info.is_file() else None
    phrases = getattr(spec, "unseen_phrases", None)
    return {p for ps in phrases.values() for p in ps} if phrases else None


@dataclass(frozen=True)
class Fold:
    """Train on ``train`` indices, test on ``test`` indices (into :class:`SetClips`)."""

    kind: str
    name: str
    train: np.ndarray
    test: np.ndarray


def _covers(sc: SetClips, idx: np.ndarray) -> bool:
    return set(sc.labels[idx].tolist()) == set(range(len(sc.intents)))


def speaker_fold(sc: SetClips) -> Fold:
    """The set's own split: train speakers -> unseen speakers (all their clips)."""
    return Fold(
        "speaker",
        "unseen speakers",
        np.flatnonzero(sc.split == "train"),
        np.flatnonzero(sc.split == "unseen"),
    )


def _group_fold(sc: SetClips, kind: str, name: str, held: np.ndarray) -> Fold | None:
    train = np.flatnonzero((sc.split == "train") & ~held)
    said = set(sc.text[train].tolist())
    test = np.flatnonzero(held & np.isin(sc.text, list(said)))
    if len(test) < MIN_TEST_CLIPS or not _covers(sc, train):
        return None
    return Fold(kind, name, train, test)


def engine_folds(sc: SetClips) -> list[Fold]:
    """Leave-one-engine-out over the manifest's engines (TTS engines; in a mix also each
    non-speech source, e.g. ambient ``recording`` / ``procedural``), where the rest still
    covers every intent."""
    engines = sorted({e for e, f in zip(sc.engine, sc.family, strict=True) if f and e})
    out = [_group_fold(sc, "engine", e, sc.engine == e) for e in engines if len(engines) > 1]
    return [f for f in out if f is not None]


def family_folds(sc: SetClips) -> list[Fold]:
    """Leave-one-family-out: each recorded person rendered by >= 2 engines, and all recorded.

    espeak-ng is one engine and one family, so its fold is the engine fold and is not repeated.
    """
    fams: dict[str, set[str]] = {}
    for e, f in zip(sc.engine, sc.family, strict=True):
        fams.setdefault(f, set()).add(e)
    out = [
        _group_fold(sc, "family", f, sc.family == f)
        for f, es in sorted(fams.items())
        if f != ESPEAK_FAMILY and len(es) > 1
    ]
    recorded = (sc.engine != ESPEAK_FAMILY) & (sc.text != "")  # spoken, not formant-synthesised
    if recorded.any() and (sc.engine == ESPEAK_FAMILY).any():
        out.append(_group_fold(sc, "family", RECORDED_FAMILY, recorded))
    return [f for f in out if f is not None]


def phrasing_groups(sc: SetClips, folds: int, seed: int = 0) -> dict[str, int]:
    """Deal each intent's training texts into ``folds`` folds: ``{text: fold}``.

    Only intents said in two or more ways take part; texts are shuffled per intent with
    ``seed``, then dealt round-robin (each fold keeps at least one text of every intent).
    """
    rng = np.random.default_rng(seed)
    out: dict[str, int] = {}
    for i in range(len(sc.intents)):
        texts = sorted(set(sc.text[(sc.labels == i) & (sc.split == "train")].tolist()) - {""})
        if len(texts) < 2:
            continue
        k = min(folds, len(texts))
        for j, t in enumerate(rng.permutation(texts).tolist()):
            out[t] = j % k
    return out


def phrasing_folds(sc: SetClips, folds: int, seed: int = 0) -> list[Fold]:
    """Leave-phrasing-out: fold k = train speakers without fold-k texts -> unseen speakers' fold k."""
    groups = phrasing_groups(sc, folds, seed)
    if not groups:
        return []
    g = np.array([groups.get(t, -1) for t in sc.text])
    out = []
    for k in range(folds):
        train = np.flatnonzero((sc.split == "train") & (g != k))
        test = np.flatnonzero((sc.split == "unseen") & (g == k))
        if len(test) and _covers(sc, train):
            out.append(Fold("phrasing", f"fold {k}", train, test))
    return out


def run_fold(sc: SetClips, fold: Fold, cfg: ProxyConfig) -> tuple[np.ndarray, dict[str, Any]]:
    """Train on a fold's training clips; predictions ``(len(test),)`` and the training info."""
    variants = None
    if cfg.room_p > 0 or cfg.phone_p > 0:  # the waveform levers: the fold's clips, once
        variants = AcousticVariants.build(
            sc.waves(fold.train),
            rooms=cfg.room_p > 0,
            phone=cfg.phone_p > 0,
            variants=cfg.room_variants,
            n_rooms=cfg.rooms,
            seed=cfg.seed,
        )
    model, info = train_sound_branch(sc.features[fold.train], sc.labels[fold.train], cfg, variants)
    test = sc.features[fold.test]
    if cfg.test_in_rooms:
        heard = AcousticVariants.build(
            sc.waves(fold.test),
            rooms=True,
            phone=False,
            variants=1,
            n_rooms=cfg.rooms,
            seed=cfg.seed + TEST_ROOMS_SEED_OFFSET,
        )
        assert heard.room is not None
        test = np.concatenate([heard.room[:, 0], test[..., heard.room.shape[-1] :]], axis=-1)
    z_train = embed_sounds(model, sc.features[fold.train])
    y_train = sc.labels[fold.train]
    cents = np.stack([z_train[y_train == i].mean(0) for i in range(len(sc.intents))])
    pred = nearest(embed_sounds(model, test), cents)
    return pred, info


def _worst(per: dict[str, dict[str, Any]]) -> dict[str, Any]:
    name = min(per, key=lambda k: per[k]["accuracy"])
    return {"name": name, "accuracy": per[name]["accuracy"]}


def sound_proxy(
    root: PathLike,
    cfg: ProxyConfig = ProxyConfig(),
    kinds: tuple[str, ...] = ("speaker", "engine", "family", "phrasing"),
    progress: bool = False,
) -> dict[str, Any]:
    """Every leave-out proxy of the set at ``root``; see the module docstring for the protocol.

    Returns ``{"speaker_split": report (the set's own split, same budget),
    "held_out_wordings": the same model on unseen speakers' held-out texts (when the set has
    some: a grammar's held-out part, ``unseen_phrases``),
    "leave_one_engine_out": {engine: report, ..., "worst": ...},
    "leave_one_family_out": {...}, "leave_phrasing_out": {"accuracy", "per_intent",
    "worst_intent", "folds", "clips", "texts_per_fold"}, "proxy_steps"}`` (a kind with no
    valid fold is left out, e.g. one engine only).
    """
    words = cfg.model.word_bins
    sc = SetClips.load(root, word_bins=words, word_lm=cfg.model.word_lm)
    out: dict[str, Any] = {"proxy_steps": cfg.steps, "proxy_batch": cfg.batch}
    if words:
        out["front_end"] = f"mfcc+asr words ({words} bins, {cfg.model.word_lm} language model)"
    commands = bool(words) and cfg.model.word_lm == "commands"
    t0 = time.time()
    if "speaker" in kinds and len(sc.intents) > 1:
        fold = speaker_fold(sc)
        pred, _ = run_fold(sc, fold, cfg)
        out["speaker_split"] = accuracy_report(pred, sc.labels[fold.test], sc.intents)
        if sc.held_phrases:  # the set's held-out wordings (a grammar's held-out part)
            held = np.isin(sc.text[fold.test], sorted(sc.held_phrases))
            rep = accuracy_report(pred[held], sc.labels[fold.test][held], sc.intents)
            out["held_out_wordings"] = {**rep, "texts": len(sc.held_phrases)}
        if progress:
            print(f"  speaker_split: {out['speaker_split']['accuracy']}", flush=True)
    for kind, key, make in (
        ("engine", "leave_one_engine_out", engine_folds),
        ("family", "leave_one_family_out", family_folds),
    ):
        if kind not in kinds or len(sc.intents) < 2:
            continue
        per: dict[str, dict[str, Any]] = {}
        for fold in make(sc):
            pred, _ = run_fold(sc, fold, cfg)
            per[fold.name] = accuracy_report(pred, sc.labels[fold.test], sc.intents)
            if progress:
                print(f"  {key} {fold.name}: {per[fold.name]['accuracy']}", flush=True)
        if per:
            out[key] = {**per, "worst": _worst(per)}
    if "phrasing" in kinds and len(sc.intents) > 1:
        folds = phrasing_folds(sc, cfg.folds, cfg.seed)
        if folds:
            preds, labels = [], []
            for fold in folds:
                heard = sc.heard_with(CommandsLM.of(set(sc.text[fold.train]))) if commands else sc
                pred, _ = run_fold(heard, fold, cfg)
                preds.append(pred)
                labels.append(sc.labels[fold.test])
                if progress:
                    acc = float((pred == sc.labels[fold.test]).mean())
                    print(f"  leave_phrasing_out {fold.name}: {acc:.4f}", flush=True)
            rep = accuracy_report(np.concatenate(preds), np.concatenate(labels), sc.intents)
            per_i = rep["per_intent"]
            worst = min(per_i, key=per_i.get) if per_i else None
            out["leave_phrasing_out"] = {
                **rep,
                "worst_intent": {"name": worst, "accuracy": per_i[worst]} if worst else None,
                "folds": len(folds),
                "texts_per_intent": {
                    n: len(set(sc.text[(sc.labels == i) & (sc.split == "train")]) - {""})
                    for i, n in enumerate(sc.intents)
                },
            }
    out["proxy_seconds"] = round(time.time() - t0, 1)
    return out


def unseen_breakdown(
    root: PathLike,
    embed: Any,
    centroids: np.ndarray,
    intents: list[str],
    word_bins: int = 0,
    word_lm: str = "general",
) -> dict[str, Any]:
    """A trained model's unseen-speaker accuracy split by engine, family and wording.

    Args:
        root: the sound set's folder; ``embed``: MFCC ``(N, l, m)`` -> z^S ``(N, d)``;
        centroids: ``(M, d)``, intent order ``intents``; ``word_bins`` and ``word_lm``: the
        model's hybrid front end (:meth:`SetClips.load`).

    These engines were heard in training (other persons of them): this is *not* the
    leave-one-engine-out proxy (see :func:`sound_proxy`), only where the errors are.
    """
    sc = SetClips.load(root, intents, word_bins, word_lm)
    sel = np.flatnonzero(sc.split == "unseen")
    pred = nearest(embed(sc.features[sel]), centroids)
    y = sc.labels[sel]
    out: dict[str, Any] = {}
    for key, col in (("by_engine", sc.engine[sel]), ("by_family", sc.family[sel])):
        out[key] = {
            g: accuracy_report(pred[col == g], y[col == g], sc.intents)["accuracy"]
            for g in sorted(set(col.tolist()))
        }
    if sc.held_phrases:
        held = np.isin(sc.text[sel], sorted(sc.held_phrases))
        out["held_out_phrasings"] = accuracy_report(pred[held], y[held], sc.intents)
        out["training_phrasings"] = accuracy_report(pred[~held], y[~held], sc.intents)
    return out


def rep_generalisation(model: DifVAR, data: Any, cfg: Any) -> dict[str, Any]:
    """What ``train_representation`` adds to ``rep-metrics.json``: unseen-speaker accuracy by
    engine and wording, and the leave-one-out proxies (see the module docstring).

    Args:
        model: the trained Dif-VAR (its centroids set); ``data``: the :class:`PairData` it was
            trained on (``attrs["sounds"]`` names the sound set); ``cfg``: its
            ``RepTrainConfig`` (``proxy_steps``, ``model``, ``seed``).

    Returns ``{"sound_unseen_breakdown": ...}`` (the trained model's unseen-speaker accuracy by
    engine, family and wording) and, when ``cfg.proxy_steps > 0``, ``"sound_proxy"``: the
    leave-one-engine / family / phrasing-out accuracies of :func:`sound_proxy` (a sound branch
    of the same architecture trained per fold). Nothing when the set is not built here.
    """
    from difvar.audio.corpora import corpus_dir

    name = str(data.attrs.get("sounds", "")) if hasattr(data, "attrs") else ""
    if not name:
        return {}
    root = corpus_dir(name)
    if not (root / "manifest.csv").is_file():
        return {}
    centroids = model.centroids.detach().cpu().numpy()
    intents = list(dict.fromkeys(c.intent for c in read_manifest(root / "manifest.csv")))
    if len(intents) != len(centroids):
        return {}
    cpu = DifVAR(model.cfg)
    cpu.load_state_dict({k: v.detach().cpu() for k, v in model.state_dict().items()})
    try:  # an extra metric must not lose a finished training run
        breakdown = unseen_breakdown(
            root,
            lambda f: embed_sounds(cpu, f),
            centroids,
            intents,
            model.cfg.word_bins,
            model.cfg.word_lm,
        )
    except (OSError, ValueError, KeyError) as exc:
        return {"sound_unseen_breakdown": f"not measured: {exc}"}
    out: dict[str, Any] = {"sound_unseen_breakdown": breakdown}
    if cfg.proxy_steps > 0:
        proxy = ProxyConfig(steps=int(cfg.proxy_steps), seed=int(cfg.seed), model=cfg.model)
        out["sound_proxy"] = sound_proxy(root, proxy)
    return out
