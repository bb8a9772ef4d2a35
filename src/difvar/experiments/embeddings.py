"""Fig. 15: 2-D embeddings of images and sounds coloured by intent, one panel per representation.

Each representation (Dif-VAR or VAR, before or after fine-tuning: any folder or file with a
``rep.pt``) is one Ray grid cell: it embeds the images and the non-silent sounds of a pairs
file (``difvar collect``) with its encoders (``z^I``, ``z^S``: unit vectors before the
empty-intent gate), projects images and sounds *together* to 2-D (scikit-learn PCA, or t-SNE)
and writes ``fig15-<name>.png`` plus the points (``cells/<name>.json``). The driver then draws
all panels side by side in ``fig15.png``. Circles: images; triangles: sounds; grey: empty views.
A good representation puts the images and the sounds of one intent in one cluster.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
from rich.console import Console

from difvar.experiments.grid import Cell, GridOptions, read_cell, run_grid
from difvar.utils import PathLike, atomic_path, write_json

PROJECTIONS = ("pca", "tsne")
EMBED_BATCH = 256  # images/sounds per forward pass
TSNE_PERPLEXITY = 30.0


def _intent_names(attrs: dict[str, Any], n: int) -> list[str]:
    names = attrs.get("intent_names")
    if isinstance(names, list | tuple | np.ndarray) and len(names) == n:
        return [str(x) for x in names]
    try:
        from difvar.envs import env_class

        env_names = list(env_class(str(attrs.get("env_name"))).intent_names)
        if len(env_names) == n:
            return env_names
    except KeyError:
        pass
    return [f"intent {i}" for i in range(n)]


def embed_pairs(rep: Path, pairs: Path, n: int, seed: int) -> dict[str, Any]:
    """``z^I`` of up to ``n`` images and ``z^S`` of their non-silent sounds; ``(k, d)`` float32."""
    import torch

    from difvar.representation import load_pairs
    from difvar.representation.train import load_representation

    data = load_pairs(pairs)
    rng = np.random.default_rng(seed)
    idx = np.sort(rng.choice(len(data), size=min(n, len(data)), replace=False))
    model = load_representation(rep, "cpu").eval()
    images, sounds = data.images[idx], data.sounds[idx]
    has_sound = np.abs(sounds.reshape(len(sounds), -1)).max(1) > 0
    zi, zs = [], []
    with torch.inference_mode():
        for i in range(0, len(idx), EMBED_BATCH):
            zi.append(model.encode_image(torch.as_tensor(images[i : i + EMBED_BATCH]))[1].numpy())
        snd = sounds[has_sound]
        for i in range(0, len(snd), EMBED_BATCH):
            zs.append(model.encode_sound(torch.as_tensor(snd[i : i + EMBED_BATCH]))[1].numpy())
    intents = data.intents[idx].astype(np.int64)
    d = zi[0].shape[1]
    return {
        "image_z": np.concatenate(zi),
        "image_intent": intents,
        "sound_z": np.concatenate(zs) if zs else np.zeros((0, d), np.float32),
        "sound_intent": intents[has_sound],
        "n_intents": data.n_intents,
        "names": _intent_names(dict(data.attrs), data.n_intents),
    }


def project(z: np.ndarray, method: str, seed: int) -> np.ndarray:
    """``(k, d)`` -> ``(k, 2)`` with PCA or t-SNE (images and sounds projected together)."""
    if method == "pca":
        from sklearn.decomposition import PCA

        return PCA(n_components=2, random_state=seed).fit_transform(z)
    from sklearn.manifold import TSNE

    perplexity = min(TSNE_PERPLEXITY, max(2.0, (len(z) - 1) / 3))
    return TSNE(2, perplexity=perplexity, random_state=seed, init="pca").fit_transform(z)


def embeddings_cell(
    work: Path, device: str, name: str, rep: str, pairs: str, n: int, projection: str, seed: int
) -> dict[str, Any]:
    """Grid cell: one panel of Fig. 15 (``fig15-<name>.png``) and its 2-D points."""
    from difvar.utils import limit_threads

    limit_threads(1)
    e = embed_pairs(Path(rep), Path(pairs), n, seed)
    xy = project(np.concatenate([e["image_z"], e["sound_z"]]), projection, seed)
    k = len(e["image_z"])
    panel = {
        "name": name,
        "rep": rep,
        "pairs": pairs,
        "projection": projection,
        "names": e["names"],
        "n_intents": e["n_intents"],
        "image_xy": xy[:k].round(4).tolist(),
        "image_intent": e["image_intent"].tolist(),
        "sound_xy": xy[k:].round(4).tolist(),
        "sound_intent": e["sound_intent"].tolist(),
        "separation": separation(e),
    }
    draw([panel], work.parent.parent / f"fig15-{name}.png")
    return panel


def separation(e: dict[str, Any]) -> dict[str, float]:
    """How well sounds find their images: nearest image-centroid accuracy of the sounds."""
    zi, yi, zs, ys = e["image_z"], e["image_intent"], e["sound_z"], e["sound_intent"]
    ids = [i for i in range(e["n_intents"]) if (yi == i).any()]
    if not ids or not len(zs):
        return {"sound_to_image_centroid_acc": float("nan")}
    cent = np.stack([zi[yi == i].mean(0) for i in ids])
    pred = np.asarray(ids)[np.argmax(zs @ cent.T, axis=1)]
    return {"sound_to_image_centroid_acc": float((pred == ys).mean())}


def draw(panels: list[dict[str, Any]], path: Path) -> None:
    """Panels side by side: images as circles, sounds as triangles, one colour per intent."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, len(panels), figsize=(4.2 * len(panels), 4.0), squeeze=False)
    cmap = plt.get_cmap("tab10")
    for ax, p in zip(axes[0], panels, strict=True):
        n = p["n_intents"]
        for kind, marker in (("image", "o"), ("sound", "^")):
            xy = np.asarray(p[f"{kind}_xy"]).reshape(-1, 2)
            y = np.asarray(p[f"{kind}_intent"], np.int64)
            for i in range(n + 1):
                sel = y == i
                if not sel.any():
                    continue
                colour = "0.7" if i == n else cmap(i % 10)
                label = (p["names"][i] if i < n else "empty") if kind == "image" else None
                ax.scatter(
                    *xy[sel].T,
                    s=9 if kind == "image" else 18,
                    c=[colour],
                    marker=marker,
                    alpha=0.6,
                    linewidths=0,
                    label=label,
                )
        acc = p["separation"]["sound_to_image_centroid_acc"]
        ax.set_title(
            f"{p['name']} ({p['projection'].upper()})\nsound→image-centroid acc {100 * acc:.0f} %",
            fontsize=9,
        )
        ax.set_xticks([])
        ax.set_yticks([])
    axes[0][0].legend(fontsize=6, loc="best", markerscale=1.5)
    fig.text(0.01, 0.01, "o images, ^ sounds", fontsize=7)
    fig.tight_layout()
    with atomic_path(path, suffix=".png") as tmp:
        fig.savefig(tmp, dpi=110)
    plt.close(fig)


def run_embeddings(
    reps: dict[str, Path],
    pairs: PathLike,
    out: PathLike,
    *,
    n: int = 600,
    projection: str = "pca",
    seed: int = 0,
    grid: GridOptions | None = None,
    progress: bool = True,
) -> dict[str, Any]:
    """One cell per representation; ``fig15.png`` with all panels, ``fig15.json`` the points."""
    if projection not in PROJECTIONS:
        raise ValueError(f"--projection {projection}: use one of {PROJECTIONS}")
    for name, rep in reps.items():
        f = rep / "rep.pt" if rep.is_dir() else rep
        if not f.is_file():
            raise ValueError(f"--rep {name}={rep}: no rep.pt there (a Dif-VAR/VAR or run folder)")
    if not Path(pairs).is_file():
        raise ValueError(f"--pairs {pairs}: no such file; collect some with `difvar collect`")
    folder = Path(out).resolve()
    folder.mkdir(parents=True, exist_ok=True)
    cells = [
        Cell(
            f"fig15/{name}",
            f"{__name__}:embeddings_cell",
            {
                "name": name,
                "rep": str(Path(rep).resolve()),
                "pairs": str(Path(pairs).resolve()),
                "n": n,
                "projection": projection,
                "seed": seed,
            },
        )
        for name, rep in reps.items()
    ]
    log = Console(quiet=not progress).print
    log(f"embeddings grid: {len(cells)} panel(s) ({projection})")
    run_grid(cells, folder, grid, log=log)
    panels, failed = [], {}
    for c in cells:
        rec = read_cell(folder, c.key)
        if rec and rec["status"] == "done":
            panels.append(rec["result"])
        else:
            failed[c.kwargs["name"]] = rec["error"] if rec else "not run"
    if panels:
        draw(panels, folder / "fig15.png")
    summary = {
        "pairs": str(pairs),
        "projection": projection,
        "n": n,
        "panels": {p["name"]: {"rep": p["rep"], **p["separation"]} for p in panels},
        "failed": failed,
    }
    write_json(folder / "fig15.json", summary)
    return summary
