"""Grouping cells: winner-take-all over orientations, annular integration with inhibition.

ALGORITHM.md §7. Each of the 2·n_orient grouping terms uses the *opposite* side kernel; the
excitatory input is replicate-padded and the inhibitory input padded with its own maximum. Both
are correlated with the same kernel, so the term is one valid correlation of
``pad_rep(E) − pad_const(I, max I)``; all terms of all sub-channels run as one grouped conv.

Fast path (float32, large levels): away from the border every term is a correlation of a
non-negative input with a non-negative kernel, so its rectification is a no-op there and the
2·n_orient terms may be summed before the inverse FFT (one inverse transform per sub-channel).
Only the band of width R (the kernel radius) along the border, where the padding enters, is
computed exactly per term with its own rectification.
"""
from __future__ import annotations

import math
from typing import Sequence

import torch
import torch.nn.functional as F
from torch import Tensor, nn

from .filters import border_ownership_kernels
from .spectral import SpectralCorrelator

__all__ = ["Grouping"]


class Grouping(nn.Module):
    """Grouping activity G^k = Σ_o (G⁺_o + G⁻_o) of one level.

    Args:
        orientations_deg, r0, kappa, halfsize_factor: the von Mises side kernels (as in BO).
        w_b: weight of the opposite-direction BO inhibition (1).
        fft: ``"auto"`` (FFT fast path for non-float64 levels of at least ``fft_min_side``
            pixels per side), ``"never"`` or ``"always"``.
        fft_min_side: smallest level side for the FFT path under ``"auto"``.

    Shape:
        - bp, bm: (B, S, n_orient, H, W)
        - Output: (B, S, H, W), non-negative.
    """

    def __init__(
        self,
        orientations_deg: Sequence[float] = (0.0, 45.0, 90.0, 135.0),
        r0: float = 2.0,
        kappa: float = 2.0,
        halfsize_factor: float = 3.0,
        w_b: float = 1.0,
        fft: str = "auto",
        fft_min_side: int = 48,
    ) -> None:
        super().__init__()
        half = int(round(halfsize_factor * r0))
        kp, km = border_ownership_kernels(tuple(math.radians(t) for t in orientations_deg), r0, kappa, half)
        # G⁺ (figure on the K⁺ side) integrates with K⁻, G⁻ with K⁺.
        w = torch.cat([torch.from_numpy(km), torch.from_numpy(kp)], 0)[:, None]
        self.register_buffer("weight", w.clone(), persistent=False)
        self.n_orient = kp.shape[0]
        self.pad = half
        self.w_b = float(w_b)
        if fft not in ("auto", "never", "always"):
            raise ValueError(f"fft: expected 'auto', 'never' or 'always', got {fft!r}")
        self.fft = fft
        self.fft_min_side = max(int(fft_min_side), 4 * half)
        self.spectral = SpectralCorrelator(w[:, 0])

    def _use_fft(self, x: Tensor, h: int, w: int) -> bool:
        if self.fft == "never" or h < 4 * self.pad or w < 4 * self.pad:
            return False
        if self.fft == "always":
            return True
        return x.dtype != torch.float64 and min(h, w) >= self.fft_min_side

    def _exact(self, x: Tensor) -> Tensor:
        g = F.conv2d(x, self.weight.to(x.dtype), groups=x.shape[1])
        return torch.relu(g).sum(dim=1)

    def _fast(self, x: Tensor, h: int, w: int) -> Tensor:
        p = self.pad
        g = torch.relu(self.spectral(x))
        g[:, :p, :] = self._exact(x[:, :, : 3 * p, :])
        g[:, h - p :, :] = self._exact(x[:, :, h - p :, :])
        g[:, :, :p] = self._exact(x[:, :, :, : 3 * p])
        g[:, :, w - p :] = self._exact(x[:, :, :, w - p :])
        return g

    def forward(self, bp: Tensor, bm: Tensor) -> Tensor:
        b, s, n, h, w = bp.shape[0], bp.shape[1], bp.shape[2], bp.shape[3], bp.shape[4]
        delta = bp - bm
        winner = delta.abs().argmax(dim=2, keepdim=True)  # ties → lowest orientation index
        orient = torch.arange(n, device=bp.device).view(1, 1, n, 1, 1)
        won = orient == winner
        pos = (won & (delta > 0)).to(bp.dtype)
        neg = (won & (delta < 0)).to(bp.dtype)
        exc = torch.cat([pos * bp, neg * bm], 2).reshape(b * s, 2 * n, h, w)
        inh = (self.w_b * torch.cat([pos * bm, neg * bp], 2)).reshape(b * s, 2 * n, h, w)
        c = inh.amax(dim=(-2, -1), keepdim=True)
        p = self.pad
        pad = [p, p, p, p]
        border = F.pad(torch.zeros(1, 1, h, w, dtype=bp.dtype, device=bp.device), pad, value=1.0)
        x = F.pad(exc, pad, mode="replicate") - (F.pad(inh, pad) + c * border)
        g = self._fast(x, h, w) if self._use_fft(x, h, w) else self._exact(x)
        return g.reshape(b, s, h, w)
