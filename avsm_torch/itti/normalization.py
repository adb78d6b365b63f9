"""The toolbox's map normalisations N (ITTI.md §8.1, §8.2, §8.5).

* :func:`range_rescale` — R(M; [lo, hi]): min-max stretch to [lo, hi]; unchanged for [0, 0];
  a constant map becomes (lo + hi)/2.
* :class:`IterativeNormalization` — the default operator (Itti & Koch 2000): R([M]₊), then
  ``num_iter`` times M ← [M + G_e(M) − G_i(M) − 0.02·max M]₊ with energy-preserving separable
  Gaussian excitation / inhibition whose widths are fractions of the map's longer side.
* :class:`LocalMaxNormalization` — the non-default ``'LocalMax'`` operator.

Every map of a (B, C, h, w) batch is normalised on its own; all maps of a batch share a size.
"""
from __future__ import annotations

import math
from typing import Dict, Tuple

import torch
from torch import Tensor, nn

from .filtering import axis_filter_matrix

__all__ = ["range_rescale", "gaussian_taps", "IterativeNormalization", "LocalMaxNormalization"]


def range_rescale(x: Tensor, lo: float, hi: float) -> Tensor:
    """R(M; [lo, hi]) per map over the last two dims (ITTI.md §8.1)."""
    if lo == 0.0 and hi == 0.0:
        return x
    mn = x.amin(dim=(-2, -1), keepdim=True)
    mx = x.amax(dim=(-2, -1), keepdim=True)
    flat = mx == mn
    den = torch.where(flat, torch.ones_like(mx), mx - mn)
    out = (x - mn) / den * (hi - lo) + lo
    return torch.where(flat, torch.full_like(x, (lo + hi) / 2.0), out)


def gaussian_taps(peak: float, sigma: float, max_hw: int) -> Tensor:
    """Taps ``peak·exp(−t²/(2σ²))`` (float64, host) for t = −hw .. hw, hw = ⌊σ·√(−2 ln 0.01)⌋
    capped at ``max_hw`` when ``max_hw > 0``; not renormalised."""
    hw = int(math.floor(sigma * math.sqrt(-2.0 * math.log(0.01))))
    if max_hw > 0 and hw > max_hw:
        hw = max_hw
    t = torch.arange(-hw, hw + 1, dtype=torch.float64)
    return peak * torch.exp(-(t * t) / (2.0 * sigma * sigma))


class IterativeNormalization(nn.Module):
    """Iterative DoG normalisation N(M; [lo, hi]) (ITTI.md §8.2).

    Args:
        num_iter: number of iterations (toolbox default 3).
        c_ex, c_inh: excitation / inhibition peak gains (0.5, 1.5).
        sigma_ex, sigma_inh: excitation / inhibition σ as fractions of the longer map side (0.02, 0.25).
        global_inh: global inhibition, a fraction of the current maximum (0.02).

    Shape:
        - Input: (B, C, h, w), plus the range ``lo``, ``hi`` of the first rescale
        - Output: (B, C, h, w)
    """

    __annotations__ = {"_cache": Dict[str, Tensor]}

    def __init__(
        self,
        num_iter: int = 3,
        c_ex: float = 0.5,
        c_inh: float = 1.5,
        sigma_ex: float = 0.02,
        sigma_inh: float = 0.25,
        global_inh: float = 0.02,
    ) -> None:
        super().__init__()
        if int(num_iter) != num_iter or num_iter < 0:
            raise ValueError(f"num_iter: expected a non-negative integer, got {num_iter!r}")
        self.num_iter = int(num_iter)
        self.c_ex = float(c_ex)
        self.c_inh = float(c_inh)
        self.sigma_ex = float(sigma_ex)
        self.sigma_inh = float(sigma_inh)
        self.global_inh = float(global_inh)
        self._cache = torch.jit.annotate(Dict[str, Tensor], {})

    @torch.jit.export
    def kernels(self, h: int, w: int) -> Tuple[Tensor, Tensor]:
        """1-D excitation and inhibition taps for an h × w map."""
        z = float(max(h, w))
        q = max(0, min(h, w) // 2 - 1)
        s_e = self.sigma_ex * z
        s_i = self.sigma_inh * z
        ex = gaussian_taps(self.c_ex / (s_e * math.sqrt(2.0 * math.pi)), s_e, q)
        inh = gaussian_taps(self.c_inh / (s_i * math.sqrt(2.0 * math.pi)), s_i, q)
        return ex, inh

    def _operators(self, h: int, w: int, x: Tensor) -> Tuple[Tensor, Tensor, Tensor]:
        """Row matrix [G_e; G_i] (2h, h) and column matrices G_e^T, G_i^T (w, w), border factors folded in."""
        key = str(h) + "_" + str(w) + "|" + str(x.dtype) + "|" + str(x.device)
        if key + "r" not in self._cache:
            ex, inh = self.kernels(h, w)
            ae_h, fe_h = axis_filter_matrix(h, ex)
            ai_h, fi_h = axis_filter_matrix(h, inh)
            ae_w, fe_w = axis_filter_matrix(w, ex)
            ai_w, fi_w = axis_filter_matrix(w, inh)
            rows = torch.cat([ae_h * fe_h.unsqueeze(1), ai_h * fi_h.unsqueeze(1)], dim=0)
            self._cache[key + "r"] = rows.to(dtype=x.dtype, device=x.device)
            self._cache[key + "e"] = (ae_w * fe_w.unsqueeze(1)).t().contiguous().to(dtype=x.dtype, device=x.device)
            self._cache[key + "i"] = (ai_w * fi_w.unsqueeze(1)).t().contiguous().to(dtype=x.dtype, device=x.device)
        return self._cache[key + "r"], self._cache[key + "e"], self._cache[key + "i"]

    def forward(self, x: Tensor, lo: float, hi: float) -> Tensor:
        b, c, h, w = x.shape[0], x.shape[1], x.shape[2], x.shape[3]
        m = range_rescale(x.clamp(min=0.0), lo, hi)
        if self.num_iter == 0:
            return m
        rows, cols_e, cols_i = self._operators(h, w, x)
        n = b * c
        # (h, n, w) layout: the row filtering is one (2h, h) @ (h, n·w) product and each column
        # filtering one (h·n, w) @ (w, w) product, with no copies inside the loop.
        mt = m.reshape(n, h, w).permute(1, 0, 2).contiguous()
        for _ in range(self.num_iter):
            r = torch.mm(rows, mt.view(h, n * w)).view(2, h * n, w)
            e = torch.mm(r[0], cols_e).view(h, n, w)
            j = torch.mm(r[1], cols_i).view(h, n, w)
            g = self.global_inh * mt.amax(dim=(0, 2), keepdim=True)
            mt = (mt + e - j - g).clamp(min=0.0)
        return mt.permute(1, 0, 2).reshape(b, c, h, w)


class LocalMaxNormalization(nn.Module):
    """The toolbox's non-default ``'LocalMax'`` normalisation N_L(M; [lo, hi]) (ITTI.md §8.5).

    Like the toolbox, it stops with an error when a map has no local maximum at or above the
    threshold (e.g. the all-zero colour maps of a grey image given as RGB).

    Shape:
        - Input: (B, C, h, w), plus ``lo``, ``hi``
        - Output: (B, C, h, w)
    """

    def forward(self, x: Tensor, lo: float, hi: float) -> Tensor:
        m = range_rescale(x.clamp(min=0.0), lo, hi)
        h, w = m.shape[-2], m.shape[-1]
        if lo == 0.0 and hi == 0.0:
            thr = torch.ones_like(m[..., :1, :1])
            top = m.amax(dim=(-2, -1), keepdim=True)
        else:
            thr = torch.full_like(m[..., :1, :1], lo + (hi - lo) / 10.0)
            top = torch.full_like(m[..., :1, :1], hi)
        is_max = torch.zeros_like(m, dtype=torch.bool)
        if h >= 3 and w >= 3:
            cen = m[..., 1 : h - 1, 1 : w - 1]
            peak = (
                (cen >= m[..., 0 : h - 2, 1 : w - 1])
                & (cen >= m[..., 2:h, 1 : w - 1])
                & (cen >= m[..., 1 : h - 1, 0 : w - 2])
                & (cen >= m[..., 1 : h - 1, 2:w])
                & (cen >= thr)
            )
            is_max[..., 1 : h - 1, 1 : w - 1] = peak
        n = is_max.sum(dim=(-2, -1), keepdim=True)
        if bool((n == 0).any()):
            raise RuntimeError(
                "LocalMax normalisation: a map has no local maximum at or above its threshold "
                "(the SaliencyToolbox stops here too: 'Could not find any local maxima')"
            )
        nf = n.to(m.dtype)
        mean = (m * is_max.to(m.dtype)).sum(dim=(-2, -1), keepdim=True) / nf
        gain = torch.where(n > 1, (top - mean) * (top - mean), top * top)
        return m * gain
