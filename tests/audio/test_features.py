from pathlib import Path

import numpy as np
import pytest
import soundfile as sf

from difvar.audio import AudioError, file_mfcc, is_silence, load_audio, mfcc
from difvar.config import MFCCConfig


def _tone(sr: int, seconds: float, freq: float = 440.0) -> np.ndarray:
    t = np.arange(int(sr * seconds)) / sr
    return (0.5 * np.sin(2 * np.pi * freq * t)).astype(np.float32)


@pytest.mark.parametrize("sr", [8000, 16000, 22050, 44100, 48000])
def test_load_audio_resamples_to_16k(tmp_path: Path, sr: int) -> None:
    path = tmp_path / f"t{sr}.wav"
    sf.write(path, _tone(sr, 0.5), sr)
    y = load_audio(path, 16000)
    assert y.dtype == np.float32
    assert abs(len(y) - 8000) <= 2


def test_load_audio_stereo_to_mono(tmp_path: Path) -> None:
    y = _tone(16000, 0.3)
    sf.write(tmp_path / "s.wav", np.c_[y, 0.5 * y], 16000)
    mono = load_audio(tmp_path / "s.wav")
    assert mono.ndim == 1
    np.testing.assert_allclose(mono, 0.75 * y, atol=1e-3)


@pytest.mark.parametrize(
    "content,reason",
    [(b"", "empty"), (b"RIFF\x00\x00garbage-not-audio" * 3, "cannot decode"), (None, "silent")],
)
def test_bad_files_raise_with_name(tmp_path: Path, content: bytes | None, reason: str) -> None:
    path = tmp_path / "bad.wav"
    if content is None:
        sf.write(path, np.zeros(1600, np.float32), 16000)
    else:
        path.write_bytes(content)
    with pytest.raises(AudioError) as e:
        load_audio(path)
    assert "bad.wav" in str(e.value) and reason in str(e.value)


def test_mfcc_shape_padding_and_truncation() -> None:
    cfg = MFCCConfig()
    short = mfcc(_tone(16000, 0.2))
    assert short.shape == (cfg.n_frames, cfg.n_mfcc) and short.dtype == np.float32
    assert not short[30:].any(), "frames after a 0.2 s clip are zero padding"
    assert short[:15].any()
    long = mfcc(_tone(16000, 3.0))
    assert long.shape == (100, 40) and long[-1].any()
    assert not is_silence(short) and is_silence(np.zeros((100, 40), np.float32))


def test_one_silence_predicate_for_arrays_and_tensors() -> None:
    import torch

    batch = np.zeros((3, 100, 40), np.float32)
    batch[1, 99, 39] = -1e-6  # one non-zero coefficient is a sound
    assert is_silence(batch).tolist() == [True, False, True]
    assert is_silence(torch.as_tensor(batch)).tolist() == [True, False, True]
    assert is_silence(batch[:0]).shape == (0,)  # no sounds: no decisions
    assert is_silence(torch.zeros(2, 5, 100, 40)).shape == (2, 5)


def test_file_mfcc_of_real_tts(wordset: Path) -> None:
    wav = next((wordset / "clips").rglob("*.wav"))
    m = file_mfcc(wav)
    assert m.shape == (100, 40) and np.isfinite(m).all() and m.any()
