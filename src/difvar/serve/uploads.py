"""Uploads, validated by decoding them: images (PNG/JPEG/...) and recordings (wav/webm/ogg/...).

Nothing here trusts a file name or a MIME type. An image is whatever Pillow decodes fully; a
recording is whatever libsndfile (wav, flac, ogg) or FFmpeg through PyAV (webm/opus from a
browser's MediaRecorder, mp4/aac from phones) decodes into finite samples. Every refusal is an
:class:`UploadError` with an HTTP status and one plain sentence for the page.
"""

from __future__ import annotations

import io

import numpy as np

from difvar.config import MFCCConfig
from difvar.serve.settings import ServeConfig

HTTP_BAD_REQUEST = 400
HTTP_TOO_LARGE = 413
HTTP_UNSUPPORTED = 415
HTTP_UNPROCESSABLE = 422


class UploadError(ValueError):
    """An upload that cannot be used: ``status`` (HTTP code) and ``message`` (one sentence)."""

    def __init__(self, status: int, message: str) -> None:
        super().__init__(message)
        self.status = status
        self.message = message


def check_size(data: bytes, what: str, cfg: ServeConfig) -> None:
    """Refuse empty uploads and uploads over ``cfg.max_upload_bytes``."""
    if not data:
        raise UploadError(
            HTTP_BAD_REQUEST, f"the {what} is empty (0 bytes); record or pick it again"
        )
    if len(data) > cfg.max_upload_bytes:
        mb = cfg.max_upload_bytes / 1e6
        raise UploadError(
            HTTP_TOO_LARGE, f"the {what} is larger than {mb:.0f} MB; send a smaller one"
        )


def decode_image(data: bytes, size: int, cfg: ServeConfig) -> np.ndarray:
    """Decode an image upload into the robot's view.

    Args:
        data: the uploaded bytes (any format Pillow reads).
        size: the robot camera's resolution ``n`` (pixels).

    Returns:
        ``(3, n, n)`` uint8 RGB, resized bilinearly like :func:`difvar.representation.user_pairs.load_image`.
    """
    from PIL import Image

    check_size(data, "image", cfg)
    try:
        with Image.open(io.BytesIO(data)) as im:
            w, h = im.size  # from the header, before any pixel is decoded
            if w * h > cfg.max_image_pixels:
                raise UploadError(
                    HTTP_TOO_LARGE,
                    f"the image has {w}x{h} pixels; send one under {cfg.max_image_pixels:,}",
                )
            im.load()  # decodes every pixel: a truncated or corrupt file fails here
            rgb = im.convert("RGB")
    except UploadError:
        raise
    except Exception as exc:  # Pillow raises many types for broken or foreign files
        raise UploadError(
            HTTP_UNSUPPORTED, f"the image could not be read as a picture ({type(exc).__name__})"
        ) from exc
    if rgb.size != (size, size):
        rgb = rgb.resize((size, size), Image.BILINEAR)
    return np.asarray(rgb, dtype=np.uint8).transpose(2, 0, 1).copy()


def _decode_soundfile(data: bytes) -> tuple[np.ndarray, int] | None:
    import soundfile as sf

    try:
        y, sr = sf.read(io.BytesIO(data), dtype="float32", always_2d=True)
    except Exception:  # not a libsndfile format: try FFmpeg
        return None
    return y.mean(axis=1), int(sr)


def _decode_pyav(data: bytes, rate: int) -> tuple[np.ndarray, int] | None:
    import av

    try:
        with av.open(io.BytesIO(data), mode="r") as box:
            if not box.streams.audio:
                return None
            stream = box.streams.audio[0]
            resampler = av.AudioResampler(format="flt", layout="mono", rate=rate)
            chunks = []
            for frame in box.decode(stream):
                for out in resampler.resample(frame):
                    chunks.append(out.to_ndarray().reshape(-1))
            for out in resampler.resample(None):
                chunks.append(out.to_ndarray().reshape(-1))
    except Exception:  # FFmpeg could not demux or decode it
        return None
    if not chunks:
        return np.zeros(0, np.float32), rate
    return np.concatenate(chunks).astype(np.float32), rate


def decode_audio(data: bytes, mfcc_cfg: MFCCConfig, cfg: ServeConfig) -> np.ndarray:
    """Decode a recording into mono float32 at ``mfcc_cfg.sample_rate`` Hz.

    Refuses empty, undecodable, sample-less, non-finite, too long and silent recordings (peak
    below ``cfg.min_speech_peak``): a pair that means "nothing here" is made with ``nothing``,
    not by sending silence. The silence before and after the words is cut (``cfg.trim_db``).

    Returns:
        ``(n_samples,)`` float32 in [-1, 1].
    """
    check_size(data, "recording", cfg)
    rate = mfcc_cfg.sample_rate
    got = _decode_soundfile(data) or _decode_pyav(data, rate)
    if got is None:
        raise UploadError(
            HTTP_UNSUPPORTED,
            "the recording could not be decoded as sound (wav, webm/opus, ogg, flac, mp4 work)",
        )
    y, sr = got
    if y.size == 0:
        raise UploadError(HTTP_UNPROCESSABLE, "the recording has no sound samples; record again")
    if not np.all(np.isfinite(y)):
        raise UploadError(HTTP_UNPROCESSABLE, "the recording contains broken (NaN) samples")
    if len(y) / sr > cfg.max_audio_seconds:
        raise UploadError(
            HTTP_UNPROCESSABLE,
            f"the recording is {len(y) / sr:.0f} s long; keep it under {cfg.max_audio_seconds:.0f} s",
        )
    peak = float(np.max(np.abs(y)))
    if peak < cfg.min_speech_peak:
        raise UploadError(
            HTTP_UNPROCESSABLE,
            "the recording is silent; speak closer to the microphone, or press 'nothing here' "
            "for a view with nothing to say",
        )
    import librosa

    if sr != rate:
        y = librosa.resample(y, orig_sr=sr, target_sr=rate, res_type="soxr_hq")
    if cfg.trim_db is not None:
        win = int(round(rate * mfcc_cfg.win_ms / 1000))
        hop = int(round(rate * mfcc_cfg.hop_ms / 1000))
        _, (start, end) = librosa.effects.trim(
            y, top_db=cfg.trim_db, frame_length=win, hop_length=hop
        )
        margin = int(round(rate * cfg.trim_margin_ms / 1000))
        y = y[max(0, start - margin) : min(len(y), end + margin)]
    return np.ascontiguousarray(np.clip(y, -1.0, 1.0), dtype=np.float32)
