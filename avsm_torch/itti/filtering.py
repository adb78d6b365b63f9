"""Energy-preserving 1-D filtering along one image axis (the toolbox's ``sepConv2PreserveEnergy``).

Zero-padded correlation whose border samples are rescaled so that the taps falling outside the
array are replaced by the full kernel mass (ITTI.md §5.1, §8.2):

    y[i] = (sum over t with 0 <= i + t < n of a_t x[i + t]) * A / (sum over the same t of a_t)

with ``A`` the sum of all taps.  Samples whose taps all fall inside keep the plain weighted sum
(factor exactly 1).  This also works when the kernel is longer than the array.

Each axis is a dense (n, n) correlation matrix plus a vector of border factors: the normalisation
applies it to the small level-5 maps, and the pyramid's REDUCE uses its even rows.

Note: the taps are tensors, never Python float lists: under TorchScript ``torch.tensor(List[float])``
and item assignment of a float round through float32.
"""
from __future__ import annotations

from typing import Tuple

import torch
from torch import Tensor

__all__ = ["energy_factors", "axis_filter_matrix"]


def energy_factors(n: int, taps: Tensor) -> Tensor:
    """Border factors ``A / partial`` (1 in the interior) for an axis of length ``n``.

    Args:
        n: axis length (>= 1).
        taps: (2r + 1,) correlation weights at offsets ``-r .. r``.

    Returns:
        tensor of shape (n,), in ``taps``' dtype and device.
    """
    k = taps.shape[0]
    r = (k - 1) // 2
    dev = taps.device
    idx = torch.arange(n, dtype=torch.int64, device=dev).unsqueeze(1) + torch.arange(
        -r, r + 1, dtype=torch.int64, device=dev
    ).unsqueeze(0)
    inside = (idx >= 0) & (idx < n)
    partial = (taps.unsqueeze(0) * inside.to(taps.dtype)).sum(dim=1)
    interior = inside.all(dim=1)
    return torch.where(interior, torch.ones_like(partial), taps.sum() / partial)


def axis_filter_matrix(n: int, taps: Tensor) -> Tuple[Tensor, Tensor]:
    """Dense zero-padded correlation matrix (n, n) and its border factors (n,) for (2r + 1,) ``taps``.

    ``y = (A @ x) * f`` along the axis is the energy-preserving filtering of ``x``.
    """
    k = taps.shape[0]
    r = (k - 1) // 2
    dev = taps.device
    i = torch.arange(n, dtype=torch.int64, device=dev).unsqueeze(1)
    j = torch.arange(n, dtype=torch.int64, device=dev).unsqueeze(0)
    off = j - i + r
    valid = (off >= 0) & (off < k)
    a = torch.where(valid, taps[off.clamp(0, k - 1)], torch.zeros((n, n), dtype=taps.dtype, device=dev))
    return a, energy_factors(n, taps)
