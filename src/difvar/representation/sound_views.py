"""Training views of a sound: MFCC-domain augmentation and acoustic variants of the waveform.

* :func:`augment_mfcc`: one random view of a batch of MFCC (rate, shift, SpecAugment-style
  masks, loudness, noise), with :func:`spectral_view`'s vocal-tract-length warp and telephone
  band through the log-mel envelope; used by the proxies (:mod:`.generalisation`) and by
  Dif-VAR's training (``RepTrainConfig.sound_augment``).
* :class:`AcousticVariants`: the MFCC of each training clip heard in simulated rooms and down
  a telephone line (:mod:`difvar.audio.rooms`), computed once from the waveforms and swapped
  into a batch with the proxy's probabilities (``ProxyConfig.room_p``, ``phone_p``).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
import torch
import torch.nn.functional as F

from difvar.audio.features import DEFAULT_MFCC, mfcc
from difvar.audio.rooms import TELEPHONE_BAND, reverberate, room_impulse_responses, telephone_line
from difvar.config import MFCCConfig

if TYPE_CHECKING:  # the proxy's config names the views' settings; it imports this module
    from difvar.representation.generalisation import ProxyConfig


def augment_mfcc(
    x: torch.Tensor, mean: torch.Tensor, std: torch.Tensor, gen: torch.Generator, cfg: ProxyConfig
) -> torch.Tensor:
    """One random view of a batch of MFCC ``(N, l, m)`` float32: rate, shift, masks, gain, noise.

    Works in standardised units (the encoder standardises again with the same statistics).
    A hybrid input's word columns (those beyond ``mean``'s ``m``) are kept as they are, but in
    a ``cfg.branch_dropout`` share of the clips one of the two parts is blanked, half of them
    each: the words zeroed (heard as nothing) or the MFCC set to its mean (a constant for the
    CNN), so that each branch alone must carry the intent.
    """
    m = mean.numel()
    if x.shape[-1] > m:
        words, heard = x[..., m:], augment_mfcc(x[..., :m], mean, std, gen, cfg)
        if cfg.branch_dropout > 0:
            r = torch.rand(len(x), generator=gen)
            no_words = r < cfg.branch_dropout / 2
            no_mfcc = (r >= cfg.branch_dropout / 2) & (r < cfg.branch_dropout)
            words = words * (~no_words).to(x.dtype)[:, None, None]
            heard = torch.where(no_mfcc[:, None, None], mean.expand_as(heard), heard)
        return torch.cat([heard, words], dim=-1)
    n, frames, coefs = x.shape
    if cfg.vtlp > 0 or cfg.band_limit_p > 0:
        x = spectral_view(x, gen, cfg)
    z = (x - mean) / std
    rate = float(torch.empty(1).uniform_(*cfg.stretch_range, generator=gen))
    stretched = F.interpolate(z.transpose(1, 2), scale_factor=rate, mode="linear")
    pad = (z[:, -1:, :].transpose(1, 2)).expand(n, coefs, max(0, frames - stretched.shape[2]))
    z = torch.cat([stretched, pad], dim=2)[:, :, :frames].transpose(1, 2)
    ms = cfg.max_shift_frames
    shifts = torch.randint(-ms, ms + 1, (n,), generator=gen)
    idx = (torch.arange(frames)[None, :] - shifts[:, None]).clamp(0, frames - 1)
    z = torch.gather(z, 1, idx[:, :, None].expand(n, frames, coefs))
    if cfg.time_mask_frames > 0:
        t0 = torch.randint(0, frames - cfg.time_mask_frames, (n,), generator=gen)
        tw = torch.randint(0, cfg.time_mask_frames + 1, (n,), generator=gen)
        t = torch.arange(frames)[None, :]
        z = z.masked_fill(((t >= t0[:, None]) & (t < (t0 + tw)[:, None]))[:, :, None], 0.0)
    if cfg.coef_mask > 0:
        c0 = torch.randint(1, coefs - cfg.coef_mask, (n,), generator=gen)
        cw = torch.randint(0, cfg.coef_mask + 1, (n,), generator=gen)
        c = torch.arange(coefs)[None, :]
        z = z.masked_fill(((c >= c0[:, None]) & (c < (c0 + cw)[:, None]))[:, None, :], 0.0)
    z[:, :, 0] += cfg.c0_gain_std * torch.randn(n, 1, generator=gen)
    z = z + cfg.noise_std * torch.randn(z.shape, generator=gen)
    return z * std + mean


def _dct(n_mfcc: int, n_mels: int) -> torch.Tensor:
    """The orthonormal DCT-II rows librosa's MFCC uses, ``(n_mfcc, n_mels)``."""
    k = torch.arange(n_mfcc, dtype=torch.float64)[:, None]
    m = torch.arange(n_mels, dtype=torch.float64)[None, :]
    d = torch.cos(torch.pi * k * (2 * m + 1) / (2 * n_mels)) * (2.0 / n_mels) ** 0.5
    d[0] /= 2**0.5
    return d.float()


def spectral_view(x: torch.Tensor, gen: torch.Generator, cfg: ProxyConfig) -> torch.Tensor:
    """VTLP and telephone band-limiting of MFCC ``(N, l, m)`` through their log-mel envelope.

    The MFCC are taken back to the (smoothed) log-mel envelope by the transposed DCT, warped
    and / or band-limited there, and brought back; silent (all-zero) frames stay zero.
    """
    import librosa

    n, _, coefs = x.shape
    d = _dct(coefs, cfg.n_mels)
    mel = x @ d  # (N, l, n_mels): the envelope the coefficients describe
    if cfg.vtlp > 0:
        alpha = 1 + cfg.vtlp * (2 * torch.rand(n, generator=gen) - 1)
        src = torch.arange(cfg.n_mels, dtype=torch.float32)[None, :] / alpha[:, None]
        src = src.clamp(0, cfg.n_mels - 1)
        lo = src.floor().long()
        hi = (lo + 1).clamp(max=cfg.n_mels - 1)
        w = (src - lo)[:, None, :]
        mel = (
            torch.gather(mel, 2, lo[:, None, :].expand_as(mel)) * (1 - w)
            + torch.gather(mel, 2, hi[:, None, :].expand_as(mel)) * w
        )
    if cfg.band_limit_p > 0:
        freqs = torch.as_tensor(librosa.mel_frequencies(cfg.n_mels, fmax=cfg.sample_rate / 2))
        outside = (freqs < TELEPHONE_BAND[0]) | (freqs > TELEPHONE_BAND[1])
        pick = torch.rand(n, generator=gen) < cfg.band_limit_p
        floor = mel.amin(dim=2, keepdim=True)
        limited = torch.where(outside[None, None, :].float().bool(), floor, mel)
        mel = torch.where(pick[:, None, None], limited, mel)
    out = mel @ d.T
    return torch.where((x != 0).any(dim=2, keepdim=True), out, torch.zeros_like(out))


@dataclass(frozen=True)
class AcousticVariants:
    """The MFCC of N training clips heard in rooms and down a telephone line.

    Attributes:
        room: ``(N, V, l, m)`` float32, each clip through ``V`` rooms drawn for it (None: off).
        phone: ``(N, l, m)`` float32, each clip down a telephone line (None: off).
        room_phone: ``(N, V, l, m)`` float32, the room variants down the line (None unless
            both are on).
    """

    room: np.ndarray | None
    phone: np.ndarray | None
    room_phone: np.ndarray | None

    @classmethod
    def build(
        cls,
        waves: Sequence[np.ndarray],
        *,
        rooms: bool,
        phone: bool,
        variants: int = 2,
        n_rooms: int = 32,
        seed: int = 0,
        mfcc_cfg: MFCCConfig = DEFAULT_MFCC,
    ) -> AcousticVariants:
        """From the clips' waveforms ``(n_samples,)`` float32 at ``mfcc_cfg.sample_rate``:
        ``n_rooms`` rooms are simulated once (seeded), and each clip is heard in ``variants``
        of them drawn at random."""
        if rooms and (n_rooms < 1 or variants < 1):
            raise ValueError(
                f"rooms need n_rooms >= 1 and variants >= 1, got {n_rooms}, {variants}"
            )
        sr = mfcc_cfg.sample_rate
        rirs = room_impulse_responses(n_rooms, sr, seed) if rooms else []
        rng = np.random.default_rng(seed)
        room_f, phone_f, both_f = [], [], []
        for y in waves:
            if rooms:
                heard = [reverberate(y, rirs[k]) for k in rng.choice(len(rirs), variants)]
                room_f.append(np.stack([mfcc(h, mfcc_cfg) for h in heard]))
                if phone:
                    both_f.append(np.stack([mfcc(telephone_line(h, sr), mfcc_cfg) for h in heard]))
            if phone:
                phone_f.append(mfcc(telephone_line(y, sr), mfcc_cfg))
        return cls(
            room=np.stack(room_f) if room_f else None,
            phone=np.stack(phone_f) if phone_f else None,
            room_phone=np.stack(both_f) if both_f else None,
        )

    def apply(
        self,
        x: torch.Tensor,
        idx: torch.Tensor,
        gen: torch.Generator,
        room_p: float,
        phone_p: float,
    ) -> torch.Tensor:
        """A batch ``x`` ``(B, l, m')`` of the clips ``idx`` ``(B,)`` with each row heard in a
        room with probability ``room_p`` and down the line with ``phone_p`` (independently);
        columns beyond the MFCC (a hybrid input's words) are kept."""
        n = len(idx)
        if self.room is None and self.phone is None:
            return x
        in_room = torch.rand(n, generator=gen) < room_p if self.room is not None else None
        on_line = torch.rand(n, generator=gen) < phone_p if self.phone is not None else None
        pick = torch.randint(
            0, self.room.shape[1] if self.room is not None else 1, (n,), generator=gen
        )
        out = x.clone()
        m = (self.room if self.room is not None else self.phone).shape[-1]
        for r in range(n):
            i, room, line = (
                int(idx[r]),
                bool(in_room is not None and in_room[r]),
                bool(on_line is not None and on_line[r]),
            )
            if room and line and self.room_phone is not None:
                src = self.room_phone[i, int(pick[r])]
            elif room:
                src = self.room[i, int(pick[r])]
            elif line:
                src = self.phone[i]
            else:
                continue
            out[r, :, :m] = torch.as_tensor(src)
        return out
