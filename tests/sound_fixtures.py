"""Tiny dataset trees in the exact layouts of FSC, GSC, NSynth, UrbanSound8K and ESC-50.

Audio is generated (tones, noise bursts) at the rates and channel counts real datasets use,
with a few bad files mixed in (corrupt, empty, silent) and clips far longer than the window.
"""

from __future__ import annotations

import csv
import json
from pathlib import Path

import numpy as np
import soundfile as sf

CORRUPT = b"RIFF\x10\x00\x00\x00WAVEfmt garbage that is not audio" * 4


def tone(sr: int, seconds: float, freq: float, noise: float = 0.05, seed: int = 0) -> np.ndarray:
    """A decaying harmonic tone with a little noise, ``(n,)`` float32."""
    rng = np.random.default_rng(seed)
    t = np.arange(int(sr * seconds)) / sr
    y = sum(np.sin(2 * np.pi * h * freq * t) / h for h in (1, 2, 3))
    y = 0.4 * y * np.exp(-t / max(seconds, 0.1)) + noise * rng.standard_normal(len(t))
    return y.astype(np.float32)


def write(path: Path, y: np.ndarray, sr: int, stereo: bool = False) -> Path:
    path.parent.mkdir(parents=True, exist_ok=True)
    data = np.c_[y, 0.8 * y] if stereo else y
    sf.write(str(path), data, sr)
    return path


def write_bad(path: Path, kind: str) -> Path:
    """A bad file: ``corrupt``, ``empty`` or ``silent``."""
    path.parent.mkdir(parents=True, exist_ok=True)
    if kind == "corrupt":
        path.write_bytes(CORRUPT)
    elif kind == "empty":
        path.write_bytes(b"")
    else:
        sf.write(str(path), np.zeros(16000, np.float32), 16000)
    return path


def make_fsc(root: Path) -> dict[str, str]:
    """FSC: data/{train,valid,test}_data.csv + wavs/speakers/<spk>/<id>.wav.

    Returns the relative paths of the bad files by kind.
    """
    rows = {
        "train": [
            ("spkA", "Turn on the lights", "activate", "lights", "none", 16000, False, 0.8),
            ("spkA", "Switch off the lamp", "deactivate", "lamp", "none", 44100, True, 0.9),
            ("spkB", "Play the music", "activate", "music", "none", 8000, False, 0.7),
            ("spkB", "Stop the music", "deactivate", "music", "none", 22050, False, 0.6),
            ("spkB", "Bring me my shoes", "bring", "shoes", "none", 48000, True, 3.0),
            ("spkA", "Turn up the volume", "increase", "volume", "none", 16000, False, 0.8),
        ],
        "valid": [
            ("spkC", "Lights on", "activate", "lights", "kitchen", 16000, False, 0.5),
            ("spkC", "Lamp off", "deactivate", "lamp", "none", 16000, False, 0.5),
        ],
        "test": [
            ("spkD", "Put on the music", "activate", "music", "none", 16000, False, 0.9),
            ("spkD", "Pause music", "deactivate", "music", "none", 16000, False, 0.9),
            ("spkD", "Get me my shoes", "bring", "shoes", "none", 16000, False, 0.9),
        ],
    }
    bad = {
        "corrupt": ("train", "spkA", "activate", "lights"),
        "empty": ("test", "spkD", "bring", "shoes"),
        "silent": ("valid", "spkC", "activate", "music"),
    }
    (root / "data").mkdir(parents=True, exist_ok=True)
    bad_paths = {}
    n = 0
    for split, items in rows.items():
        table = []
        for spk, text, action, obj, loc, sr, stereo, secs in items:
            rel = f"wavs/speakers/{spk}/{split}-{n:03d}.wav"
            write(root / rel, tone(sr, secs, 200 + 40 * n, seed=n), sr, stereo)
            table.append([n, rel, spk, text, action, obj, loc])
            n += 1
        for kind, (bsplit, spk, action, obj) in bad.items():
            if bsplit == split:
                rel = f"wavs/speakers/{spk}/{kind}.wav"
                write_bad(root / rel, kind)
                table.append([n, rel, spk, f"{action} {obj}", action, obj, "none"])
                bad_paths[kind] = rel
                n += 1
        with (root / "data" / f"{split}_data.csv").open("w", newline="") as f:
            w = csv.writer(f)
            w.writerow(["", "path", "speakerId", "transcription", "action", "object", "location"])
            w.writerows(table)
    return bad_paths


def make_gsc(root: Path) -> None:
    """GSC: <word>/<speaker>_nohash_<k>.wav + validation_list.txt + testing_list.txt."""
    speakers = ["aaaa1111", "bbbb2222", "cccc3333", "dddd4444"]
    for wi, word in enumerate(["zero", "one", "two", "three", "house"]):
        for si, spk in enumerate(speakers):
            write(
                root / word / f"{spk}_nohash_0.wav", tone(16000, 1.0, 150 + 50 * wi, seed=si), 16000
            )
    write(root / "_background_noise_" / "white_noise.wav", tone(16000, 5.0, 0, 0.3), 16000)
    write_bad(root / "zero" / "eeee5555_nohash_0.wav", "corrupt")
    (root / "validation_list.txt").write_text(
        "\n".join(f"{w}/cccc3333_nohash_0.wav" for w in ["zero", "one", "two", "three", "house"])
    )
    (root / "testing_list.txt").write_text(
        "\n".join(f"{w}/dddd4444_nohash_0.wav" for w in ["zero", "one", "two", "three", "house"])
    )


def make_nsynth(root: Path) -> None:
    """NSynth: nsynth-{train,test}/examples.json + audio/<note_str>.wav (4 s, 16 kHz)."""
    parts = {"nsynth-train": ["guitar_acoustic_001", "keyboard_electronic_002"],
             "nsynth-test": ["flute_synthetic_003"]}  # fmt: skip
    for part, instruments in parts.items():
        meta = {}
        for inst in instruments:
            for pitch in (60, 62, 64, 65, 67):
                key = f"{inst}-{pitch:03d}-100"
                freq = 440.0 * 2 ** ((pitch - 69) / 12)
                write(root / part / "audio" / f"{key}.wav", tone(16000, 4.0, freq), 16000)
                meta[key] = {
                    "note_str": key,
                    "pitch": pitch,
                    "velocity": 100,
                    "instrument_str": inst,
                    "instrument_family_str": inst.split("_")[0],
                    "instrument_source_str": inst.split("_")[1],
                    "sample_rate": 16000,
                }
        (root / part / "examples.json").write_text(json.dumps(meta))


def make_us8k(root: Path) -> None:
    """UrbanSound8K: metadata/UrbanSound8K.csv + audio/fold<k>/<fsID>-<classID>-0-<k>.wav."""
    rows = []
    classes = {"dog_bark": 3, "jackhammer": 7, "siren": 8}
    for fold, fs_id in ((1, 100), (2, 200), (10, 300)):
        for cls, cid in classes.items():
            name = f"{fs_id + cid}-{cid}-0-0.wav"
            write(root / "audio" / f"fold{fold}" / name, tone(44100, 4.0, 100 * cid), 44100, True)
            rows.append([name, fs_id + cid, 0.0, 4.0, 1, fold, cid, cls])
    (root / "metadata").mkdir(parents=True, exist_ok=True)
    with (root / "metadata" / "UrbanSound8K.csv").open("w", newline="") as f:
        w = csv.writer(f)
        w.writerow(
            ["slice_file_name", "fsID", "start", "end", "salience", "fold", "classID", "class"]
        )
        w.writerows(rows)


def make_esc50(root: Path) -> None:
    """ESC-50: meta/esc50.csv + audio/<fold>-<src>-<take>-<target>.wav (5 s, 44.1 kHz)."""
    rows = []
    for fold, src in ((1, 1001), (3, 1002), (5, 1003)):
        for cat, target in (("clock_alarm", 38), ("dog", 0)):
            name = f"{fold}-{src}-A-{target}.wav"
            write(root / "audio" / name, tone(44100, 5.0, 2000 + target, 0.02), 44100)
            rows.append([name, fold, target, cat, "False", src, "A"])
    (root / "meta").mkdir(parents=True, exist_ok=True)
    with (root / "meta" / "esc50.csv").open("w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["filename", "fold", "target", "category", "esc10", "src_file", "take"])
        w.writerows(rows)
