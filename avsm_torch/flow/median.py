"""Median filters for flow fields (the median step of Sun, Roth & Black 2010 after each warp).

``median_separable5`` (the default of the torch flow) is a 5-tap median along the columns followed
by a 5-tap median along the rows: the separable approximation of the 5x5 median, built from 10
elementwise min/max per pass (a median-of-5 selection network), so it costs a few dozen
vectorised ops instead of a sort of 25 values per pixel. ``median3`` is the exact 3x3 median
(columns sorted, then the median of the row-maxima of the minima, row-medians of the middles and
row-minima of the maxima). ``median_exact`` is the exact k x k median by ``unfold`` (slow; for
reference and for users who want the exact 5x5). All use replicate borders and act on every
channel separately. Shape: (B, C, H, W) -> (B, C, H, W).
"""
from __future__ import annotations

import torch
import torch.nn.functional as F
from torch import Tensor

__all__ = ["median_separable5", "median3", "median_exact", "median_filter", "MEDIANS"]

#: Names accepted by ``median_filter``.
MEDIANS = ("separable5", "exact3", "exact5", "none")


def _med3(a: Tensor, b: Tensor, c: Tensor) -> Tensor:
    return torch.maximum(torch.minimum(a, b), torch.minimum(torch.maximum(a, b), c))


def _med5(p0: Tensor, p1: Tensor, p2: Tensor, p3: Tensor, p4: Tensor) -> Tensor:
    """Median of five tensors with a 7-comparator selection network (10 min/max)."""
    a0 = torch.minimum(p0, p1)
    a1 = torch.maximum(p0, p1)
    b3 = torch.minimum(p3, p4)
    b4 = torch.maximum(p3, p4)
    c3 = torch.maximum(a0, b3)
    c1 = torch.minimum(a1, b4)
    d1 = torch.minimum(c1, p2)
    d2 = torch.maximum(c1, p2)
    return torch.maximum(d1, torch.minimum(d2, c3))


def median_separable5(x: Tensor) -> Tensor:
    """5x1 median then 1x5 median (separable approximation of the 5x5 median)."""
    h, w = x.shape[-2], x.shape[-1]
    t = x[..., :1, :]
    b = x[..., -1:, :]
    p = torch.cat([t, t, x, b, b], -2)
    v = _med5(p[..., 0:h, :], p[..., 1:h + 1, :], p[..., 2:h + 2, :], p[..., 3:h + 3, :], p[..., 4:h + 4, :])
    left = v[..., :1]
    right = v[..., -1:]
    p = torch.cat([left, left, v, right, right], -1)
    return _med5(p[..., 0:w], p[..., 1:w + 1], p[..., 2:w + 2], p[..., 3:w + 3], p[..., 4:w + 4])


def median3(x: Tensor) -> Tensor:
    """Exact 3x3 median."""
    h, w = x.shape[-2], x.shape[-1]
    p = torch.cat([x[..., :1, :], x, x[..., -1:, :]], -2)
    a, b, c = p[..., 0:h, :], p[..., 1:h + 1, :], p[..., 2:h + 2, :]
    mn = torch.minimum(a, b)
    mx = torch.maximum(a, b)
    lo = torch.minimum(mn, c)
    hi = torch.maximum(mx, c)
    mid = torch.maximum(mn, torch.minimum(mx, c))
    lo = torch.cat([lo[..., :1], lo, lo[..., -1:]], -1)
    hi = torch.cat([hi[..., :1], hi, hi[..., -1:]], -1)
    mid = torch.cat([mid[..., :1], mid, mid[..., -1:]], -1)
    lmax = torch.maximum(torch.maximum(lo[..., 0:w], lo[..., 1:w + 1]), lo[..., 2:w + 2])
    hmin = torch.minimum(torch.minimum(hi[..., 0:w], hi[..., 1:w + 1]), hi[..., 2:w + 2])
    mmed = _med3(mid[..., 0:w], mid[..., 1:w + 1], mid[..., 2:w + 2])
    return _med3(lmax, mmed, hmin)


def median_exact(x: Tensor, k: int = 5) -> Tensor:
    """Exact k x k median (k odd) via ``unfold``; memory k² times the input."""
    if k % 2 != 1 or k < 1:
        raise ValueError(f"k: expected an odd window size >= 1, got {k}")
    b, c, h, w = x.shape[0], x.shape[1], x.shape[2], x.shape[3]
    r = k // 2
    cols = F.unfold(F.pad(x, (r, r, r, r), mode="replicate"), k)
    return cols.view(b, c, k * k, h * w).median(dim=2).values.view(b, c, h, w)


def median_filter(x: Tensor, kind: str) -> Tensor:
    """Dispatch by name: "separable5" | "exact3" | "exact5" | "none"."""
    if kind == "separable5":
        return median_separable5(x)
    if kind == "exact3":
        return median3(x)
    if kind == "exact5":
        return median_exact(x, 5)
    if kind == "none":
        return x
    raise ValueError(f"median: expected one of separable5, exact3, exact5, none, got '{kind}'")
