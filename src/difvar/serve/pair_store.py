"""The pairs folder the Teach page fills: ``NAME.png`` + ``NAME.wav``, as ``difvar finetune`` reads.

* Names are made here (``pair-<UTC time>-<random hex>``); nothing a client sends becomes a
  path: every name from a request must match :data:`NAME_PATTERN` or it is "not found".
* A pair is written atomically: both files go to hidden temporary files in the same folder
  (``load_user_pairs`` and the listing skip dot files), then the sound is renamed into place,
  then the image. The image is the commit mark: a ``NAME.wav`` without ``NAME.png`` is a pair
  whose writer died between the two renames, and :meth:`PairStore.recover` (run at start)
  removes it with any temporary left by a killed server.
* Names carry 64 random bits, so two browsers teaching at once never collide, and there is no
  shared counter to lose an update on.
"""

from __future__ import annotations

import os
import re
import secrets
import shutil
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import soundfile as sf

from difvar.utils import atomic_path

NAME_PATTERN = re.compile(r"^pair-\d{8}T\d{6}-[0-9a-f]{16}$")
IMAGE_SUFFIX = ".png"
SOUND_SUFFIX = ".wav"
SOUND_SUBTYPE = "PCM_16"


@dataclass(frozen=True)
class PairInfo:
    """One complete pair: its name, creation time (UNIX s) and whether its sound is silence."""

    name: str
    created: float
    nothing: bool


def valid_name(name: str) -> bool:
    """True when ``name`` is a server-made pair name (the only names a request may use)."""
    return bool(NAME_PATTERN.match(name))


def new_name() -> str:
    """A fresh pair name, unique across processes."""
    return f"pair-{time.strftime('%Y%m%dT%H%M%S', time.gmtime())}-{secrets.token_hex(8)}"


class PairStore:
    """The pairs folder.

    Args:
        root: the folder (created if missing).
        sample_rate: rate of the stored wav files (Hz).
    """

    def __init__(self, root: Path, sample_rate: int) -> None:
        self.root = Path(root)
        self.root.mkdir(parents=True, exist_ok=True)
        self.sample_rate = int(sample_rate)
        self._nothing: dict[str, bool] = {}  # name -> silent sound (pairs never change)

    def recover(self) -> list[str]:
        """Remove temporaries and half-written pairs of a killed server; returns what went."""
        removed = []
        for p in sorted(self.root.iterdir()):
            if not p.is_file():
                continue
            orphan_sound = (
                p.suffix == SOUND_SUFFIX
                and valid_name(p.stem)
                and not (self.root / f"{p.stem}{IMAGE_SUFFIX}").is_file()
            )
            temporary = p.name.startswith(".pair-")
            if orphan_sound or temporary:
                p.unlink(missing_ok=True)
                removed.append(p.name)
        return removed

    def add(self, image: np.ndarray, sound: np.ndarray | None, silent_seconds: float) -> str:
        """Write one pair atomically; returns its name.

        Args:
            image: ``(3, n, n)`` uint8 RGB, the robot's view.
            sound: ``(n_samples,)`` float32 at :attr:`sample_rate` Hz, or ``None`` for "nothing
                here" (a silent wav of ``silent_seconds``, read as S = 0).
        """
        from PIL import Image

        name = new_name()
        if sound is None:
            sound = np.zeros(int(round(silent_seconds * self.sample_rate)), np.float32)
        img_path = self.root / f"{name}{IMAGE_SUFFIX}"
        snd_path = self.root / f"{name}{SOUND_SUFFIX}"
        with atomic_path(img_path) as img_tmp, atomic_path(snd_path) as snd_tmp:
            Image.fromarray(np.ascontiguousarray(image.transpose(1, 2, 0))).save(
                img_tmp, format="PNG"
            )
            sf.write(snd_tmp, sound, self.sample_rate, subtype=SOUND_SUBTYPE, format="WAV")
            _fsync(img_tmp)
            _fsync(snd_tmp)
        # atomic_path renames the inner one (the sound) first, then the image: the commit mark.
        return name

    def path(self, name: str, kind: str) -> Path | None:
        """The image (``kind="image"``) or sound file of a complete pair, else ``None``."""
        if not valid_name(name) or kind not in ("image", "sound"):
            return None
        img = self.root / f"{name}{IMAGE_SUFFIX}"
        snd = self.root / f"{name}{SOUND_SUFFIX}"
        if not (img.is_file() and snd.is_file()):
            return None
        return img if kind == "image" else snd

    def list(self) -> list[PairInfo]:
        """The complete pairs, oldest first."""
        out = []
        for img in self.root.glob(f"pair-*{IMAGE_SUFFIX}"):
            name = img.stem
            snd = self.root / f"{name}{SOUND_SUFFIX}"
            if not valid_name(name) or not snd.is_file():
                continue
            try:
                if name not in self._nothing:
                    y, _ = sf.read(str(snd), dtype="float32")
                    self._nothing[name] = not np.any(y)
                out.append(PairInfo(name, img.stat().st_mtime, self._nothing[name]))
            except (OSError, RuntimeError):  # removed meanwhile, or unreadable
                continue
        return sorted(out, key=lambda p: (p.created, p.name))

    def delete(self, name: str) -> bool:
        """Delete a pair (image first, so a half-deleted pair is an orphan sound). False if absent."""
        if self.path(name, "image") is None:
            return False
        (self.root / f"{name}{IMAGE_SUFFIX}").unlink(missing_ok=True)
        (self.root / f"{name}{SOUND_SUFFIX}").unlink(missing_ok=True)
        return True

    def snapshot(self, dest: Path) -> int:
        """Copy every complete pair into ``dest`` (a job's own input); returns how many."""
        dest.mkdir(parents=True, exist_ok=True)
        n = 0
        for p in self.list():
            for suffix in (SOUND_SUFFIX, IMAGE_SUFFIX):
                src = self.root / f"{p.name}{suffix}"
                try:
                    os.link(src, dest / src.name)
                except OSError:
                    shutil.copy2(src, dest / src.name)
            n += 1
        return n


def _fsync(path: Path) -> None:
    fd = os.open(path, os.O_RDONLY)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)
