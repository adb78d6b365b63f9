"""The SaliencyToolbox's dyadic Gaussian pyramid (ITTI.md §5).

REDUCE filters each axis with the toolbox's skewed 7-tap kernel (1, 5, 10, 10, 5, 1, 1)/33
(correlation weights (1, 1, 5, 10, 10, 5, 1)/33 at offsets -3 .. 3), energy-preserving at the
borders, and keeps the even samples.  Levels with a side of 3 or less use the toolbox's special
rules per axis (1: unchanged, 2: mean, 3: (1, 2, 1)/4).  Levels are numbered from 1 (the input),
and reducing stops at the first level whose shorter side is 1.
"""
from __future__ import annotations

from typing import Dict, List, Tuple

import torch
from torch import Tensor, nn

from .filtering import energy_factors, filter_axis_conv

__all__ = ["TOOLBOX_REDUCE_KERNEL", "pyramid_sizes", "DyadicPyramid"]

#: The toolbox's convolution kernel (applied by true convolution, i.e. flipped).
TOOLBOX_REDUCE_KERNEL: Tuple[float, ...] = (1.0, 5.0, 10.0, 10.0, 5.0, 1.0, 1.0)


def pyramid_sizes(h: int, w: int) -> List[Tuple[int, int]]:
    """Sizes of all levels 1 .. L of an ``h`` × ``w`` image (ITTI.md §5.2)."""
    sizes = [(h, w)]
    while min(h, w) > 1:
        h = max(1, h // 2)
        w = max(1, w // 2)
        sizes.append((h, w))
    return sizes


class DyadicPyramid(nn.Module):
    """Dyadic pyramid of each channel of a (B, C, H, W) batch.

    Shape:
        - Input: (B, C, H, W)
        - Output: list of ``n_levels`` tensors, entry ``l - 1`` being level ``l`` of shape
          (B, C, H_l, W_l) as given by :func:`pyramid_sizes`.
    """

    __annotations__ = {"_cache": Dict[str, Tensor]}

    def __init__(self) -> None:
        super().__init__()
        conv = torch.tensor(TOOLBOX_REDUCE_KERNEL, dtype=torch.float64) / 33.0
        # correlation weights at offsets -3 .. 3 (the convolution kernel flipped)
        self.register_buffer("weight", torch.flip(conv, dims=(0,)), persistent=False)
        self._cache = torch.jit.annotate(Dict[str, Tensor], {})

    def _factors(self, n: int, x: Tensor) -> Tensor:
        key = str(n) + "|" + str(x.dtype) + "|" + str(x.device)
        if key not in self._cache:
            f = energy_factors(n, self.weight)[0::2][: n // 2]
            self._cache[key] = f.to(dtype=x.dtype, device=x.device)
        return self._cache[key]

    def _small_axis(self, x: Tensor, weight: Tensor, dim: int) -> Tensor:
        n = x.shape[dim]
        if n == 1:
            return x
        if n == 2:
            return (x.narrow(dim, 0, 1) + x.narrow(dim, 1, 1)) / 2.0
        if n == 3:
            return (x.narrow(dim, 0, 1) + 2.0 * x.narrow(dim, 1, 1) + x.narrow(dim, 2, 1)) / 4.0
        return filter_axis_conv(x, weight, self._factors(n, x), dim, 2)

    @torch.jit.export
    def reduce(self, x: Tensor) -> Tensor:
        """One REDUCE step of a (B, C, h, w) batch (ITTI.md §5.1)."""
        b, c, h, w = x.shape[0], x.shape[1], x.shape[2], x.shape[3]
        weight = self.weight.to(dtype=x.dtype, device=x.device)
        y = x.reshape(b * c, 1, h, w)
        if min(h, w) >= 4:
            y = filter_axis_conv(y, weight, self._factors(h, x), -2, 2)
            y = filter_axis_conv(y, weight, self._factors(w, x), -1, 2)
        else:
            y = self._small_axis(y, weight, -1)
            y = self._small_axis(y, weight, -2)
        return y.reshape(b, c, y.shape[2], y.shape[3])

    def forward(self, x: Tensor, n_levels: int) -> List[Tensor]:
        levels = [x]
        for _ in range(n_levels - 1):
            levels.append(self.reduce(levels[-1]))
        return levels
