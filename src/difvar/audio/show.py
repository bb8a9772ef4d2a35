"""A picture of a sound set: log-mel spectrograms, a few clips per intent (rows) and split."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from difvar.audio.convert import window_seconds
from difvar.audio.features import DEFAULT_MFCC, AudioError, load_audio
from difvar.audio.manifest import SPLITS, read_manifest
from difvar.config import MFCCConfig
from difvar.utils import PathLike, atomic_path, read_json

DEFAULT_PER_CELL = 3
MEL_BANDS = 64
TOP_DB = 80.0
PANEL_INCHES = (1.6, 1.2)
TITLE_CHARS = 24


def log_mel(y: np.ndarray, cfg: MFCCConfig = DEFAULT_MFCC) -> np.ndarray:
    """Log-mel spectrogram in dB (``(MEL_BANDS, n_frames)``) of one window of ``y``."""
    import librosa

    n_fft = int(round(cfg.sample_rate * cfg.win_ms / 1000))
    hop = int(round(cfg.sample_rate * cfg.hop_ms / 1000))
    y = y[: int(window_seconds(cfg) * cfg.sample_rate)]
    m = librosa.feature.melspectrogram(
        y=y, sr=cfg.sample_rate, n_fft=n_fft, hop_length=hop, n_mels=MEL_BANDS
    )
    out = librosa.power_to_db(m, ref=np.max, top_db=TOP_DB)
    frames = cfg.n_frames
    if out.shape[1] < frames:
        out = np.pad(out, ((0, 0), (0, frames - out.shape[1])), constant_values=-TOP_DB)
    return out[:, :frames]


def _short(name: str, keep: int = TITLE_CHARS) -> str:
    """``name`` shortened in the middle (``fsc-espeak…gb-x-rp-m3``) so panel titles stay small."""
    if len(name) <= keep:
        return name
    head = keep // 2 - 1
    return f"{name[:head]}…{name[-(keep - head - 1) :]}"


def show_set(
    root: PathLike,
    out: PathLike,
    per_cell: int = DEFAULT_PER_CELL,
    seed: int = 0,
    cfg: MFCCConfig = DEFAULT_MFCC,
) -> Path:
    """Write a PNG grid: one row per intent, ``per_cell`` clips of each split side by side.

    Clips are drawn at random (``seed``) from distinct speakers where possible; each panel is
    titled with its speaker (and text, for speech). Unreadable clips are shown as a red panel
    naming the reason rather than skipped.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    root = Path(root)
    clips = read_manifest(root / "manifest.csv")
    meta = root / "corpus.json"
    intents = (
        list(read_json(meta)["intents"])
        if meta.is_file()
        else list(dict.fromkeys(c.intent for c in clips))
    )
    rng = np.random.default_rng(seed)
    cols = [(s, k) for s in SPLITS for k in range(per_cell)]
    fig, axes = plt.subplots(
        len(intents),
        len(cols),
        figsize=(PANEL_INCHES[0] * len(cols), PANEL_INCHES[1] * len(intents) + 0.6),
        squeeze=False,
    )
    for r, intent in enumerate(intents):
        for split in SPLITS:
            pool = [c for c in clips if c.intent == intent and c.split == split]
            order = rng.permutation(len(pool))
            picked, speakers = [], set()
            for i in order:  # distinct speakers first
                if pool[i].speaker not in speakers:
                    picked.append(pool[i])
                    speakers.add(pool[i].speaker)
                if len(picked) == per_cell:
                    break
            for i in order:
                if len(picked) == per_cell:
                    break
                if pool[i] not in picked:
                    picked.append(pool[i])
            for k in range(per_cell):
                ax = axes[r][cols.index((split, k))]
                ax.set_xticks([])
                ax.set_yticks([])
                if k == 0:
                    ax.set_ylabel(f"{intent}\n[{split}]", fontsize=7)
                if k >= len(picked):
                    ax.set_facecolor("0.9")
                    continue
                c = picked[k]
                path = Path(c.path) if Path(c.path).is_absolute() else root / c.path
                try:
                    spec = log_mel(load_audio(path, cfg.sample_rate), cfg)
                    ax.imshow(spec, origin="lower", aspect="auto", cmap="magma")
                except AudioError as exc:
                    ax.set_facecolor("#f4cccc")
                    ax.text(0.5, 0.5, exc.reason, ha="center", va="center", fontsize=5, wrap=True)
                title = _short(c.speaker)
                if c.extra.get("text"):
                    title += f"\n{c.extra['text'][:26]}"
                ax.set_title(title, fontsize=5)
    name = read_json(meta)["name"] if meta.is_file() else root.name
    fig.suptitle(
        f"{name}: log-mel spectrograms ({window_seconds(cfg):.2f} s window), "
        f"{per_cell} per intent and split (train | unseen)",
        fontsize=9,
    )
    fig.tight_layout()
    out = Path(out)
    with atomic_path(out, suffix=".png") as tmp:
        fig.savefig(tmp, dpi=110)
    plt.close(fig)
    return out
