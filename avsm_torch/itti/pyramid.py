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
import torch.nn.functional as F
from torch import Tensor, nn

from ..precision import register_fixed
from .filtering import energy_factors

__all__ = [
    "TOOLBOX_REDUCE_KERNEL",
    "BAND_MIN",
    "BLOCK",
    "dyadic_sizes",
    "reduce_matrix",
    "banded_blocks",
    "DyadicPyramid",
]

#: The toolbox's convolution kernel (applied by true convolution, i.e. flipped).
TOOLBOX_REDUCE_KERNEL: Tuple[float, ...] = (1.0, 5.0, 10.0, 10.0, 5.0, 1.0, 1.0)


def dyadic_sizes(h: int, w: int) -> List[Tuple[int, int]]:
    """Sizes of all levels 1 .. L of an ``h`` × ``w`` image (ITTI.md §5.2)."""
    sizes = [(h, w)]
    while min(h, w) > 1:
        h = max(1, h // 2)
        w = max(1, w // 2)
        sizes.append((h, w))
    return sizes


#: Axes at least this long are reduced blockwise (:func:`banded_blocks`) instead of by one dense product.
BAND_MIN = 256
#: Output samples per block of the blockwise REDUCE.
BLOCK = 32


def reduce_matrix(n: int, taps: Tensor) -> Tensor:
    """The REDUCE step of one axis of length ``n`` as a (max(1, n // 2), n) matrix, ``taps``' dtype.

    n >= 4: energy-preserving filtering kept at the even samples (border factors folded into the
    border rows; interior rows are the plain taps); n = 3: (1, 2, 1)/4; n = 2: the mean; n = 1: identity.
    """
    dt = taps.dtype
    dev = taps.device
    if n == 1:
        return torch.ones(1, 1, dtype=dt, device=dev)
    if n == 2:
        return torch.full((1, 2), 0.5, dtype=dt, device=dev)
    if n == 3:
        q = torch.full((1, 3), 0.25, dtype=dt, device=dev)
        return torch.where(torch.arange(3, device=dev).view(1, 3) == 1, torch.full_like(q, 0.5), q)
    k = taps.shape[0]
    r = (k - 1) // 2
    m = n // 2
    f = energy_factors(n, taps)[0::2][:m]
    cols = (2 * torch.arange(m, dtype=torch.int64, device=dev)).view(m, 1) + torch.arange(
        -r, r + 1, dtype=torch.int64, device=dev
    ).view(1, k)
    inside = (cols >= 0) & (cols < n)
    vals = torch.where(inside, taps.view(1, k) * f.view(m, 1), torch.zeros((m, k), dtype=dt, device=dev))
    out = torch.zeros((m, n + 2 * r), dtype=dt, device=dev)
    out.scatter_(1, cols + r, vals)
    return out[:, r : r + n]


def banded_blocks(n: int, taps: Tensor, block: int) -> Tensor:
    """The REDUCE matrix of an axis of length ``n`` (n >= 4) cut into diagonal blocks.

    Block ``k`` maps the padded input samples ``2·k·block .. 2·k·block + span - 1`` (the input is
    padded with ``r`` zeros in front, r = len(taps) // 2, span = 2·block + 2r) to the outputs
    ``k·block .. (k + 1)·block - 1``.  Returns (n_blocks, block, span) in ``taps``' dtype.
    """
    a = reduce_matrix(n, taps)
    m = a.shape[0]
    r = (taps.shape[0] - 1) // 2
    nb = (m + block - 1) // block
    span = 2 * block + 2 * r
    need = 2 * block * (nb - 1) + span
    ap = torch.zeros((nb * block, need), dtype=a.dtype, device=a.device)
    ap[:m, r : r + n] = a
    out = []
    for k in range(nb):
        out.append(ap[k * block : (k + 1) * block, 2 * k * block : 2 * k * block + span])
    return torch.stack(out)


class DyadicPyramid(nn.Module):
    """Dyadic pyramid of each channel of a (B, C, H, W) batch.

    Each REDUCE step multiplies by cached per-size axis matrices (:func:`reduce_matrix`), which is
    faster on CPU than 1-channel strided convolutions; axes of ``BAND_MIN`` samples or more use the
    same matrix cut into diagonal blocks (:func:`banded_blocks`), so the cost stays linear.

    Shape:
        - Input: (B, C, H, W)
        - Output: list of ``n_levels`` tensors, entry ``l - 1`` being level ``l`` of shape
          (B, C, H_l, W_l) as given by :func:`dyadic_sizes`.
    """

    __annotations__ = {"_cache": Dict[str, Tensor]}

    def __init__(self) -> None:
        super().__init__()
        conv = torch.tensor(TOOLBOX_REDUCE_KERNEL, dtype=torch.float64) / 33.0
        # correlation weights at offsets -3 .. 3 (the convolution kernel flipped)
        register_fixed(self, "weight", torch.flip(conv, dims=(0,)))
        self.band_min = BAND_MIN
        self.block = BLOCK
        self._cache = torch.jit.annotate(Dict[str, Tensor], {})

    def _host_taps(self) -> Tensor:
        return self.weight.to(device=torch.device("cpu"), dtype=torch.float64)

    def _matrix(self, n: int, x: Tensor) -> Tensor:
        key = "m" + str(n) + "|" + str(x.dtype) + "|" + str(x.device)
        if key not in self._cache:
            self._cache[key] = reduce_matrix(n, self._host_taps()).to(dtype=x.dtype, device=x.device)
        return self._cache[key]

    def _blocks(self, n: int, x: Tensor) -> Tensor:
        key = "b" + str(n) + "|" + str(x.dtype) + "|" + str(x.device)
        if key not in self._cache:
            self._cache[key] = banded_blocks(n, self._host_taps(), self.block).to(dtype=x.dtype, device=x.device)
        return self._cache[key]

    def _axis(self, x: Tensor, dim: int) -> Tensor:
        """REDUCE along ``dim`` (-2 rows, -1 columns) of (B, C, h, w)."""
        n = x.shape[dim]
        if n < self.band_min:
            if dim == -2:
                return torch.matmul(self._matrix(n, x), x)
            return torch.matmul(x, self._matrix(n, x).t())
        blocks = self._blocks(n, x)  # (nb, block, span)
        nb, bs, span = blocks.shape[0], blocks.shape[1], blocks.shape[2]
        r = (span - 2 * bs) // 2
        pad_end = 2 * bs * (nb - 1) + span - n - r
        b, c = x.shape[0], x.shape[1]
        if dim == -2:
            xb = F.pad(x, (0, 0, r, pad_end)).unfold(2, span, 2 * bs)  # (b, c, nb, w, span)
            y = torch.matmul(blocks, xb.transpose(-1, -2))  # (b, c, nb, bs, w)
            return y.reshape(b, c, nb * bs, x.shape[3])[:, :, : n // 2]
        xb = F.pad(x, (r, pad_end)).unfold(3, span, 2 * bs).permute(0, 1, 3, 2, 4)  # (b, c, nb, h, span)
        y = torch.matmul(xb, blocks.transpose(-1, -2))  # (b, c, nb, h, bs)
        return y.permute(0, 1, 3, 2, 4).reshape(b, c, x.shape[2], nb * bs)[:, :, :, : n // 2]

    @torch.jit.export
    def reduce(self, x: Tensor) -> Tensor:
        """One REDUCE step of a (B, C, h, w) batch (ITTI.md §5.1)."""
        h, w = x.shape[-2], x.shape[-1]
        if min(h, w) >= 4:
            return self._axis(self._axis(x, -2), -1)
        # small levels: each axis on its own, horizontal first
        return self._axis(self._axis(x, -1), -2)

    def forward(self, x: Tensor, n_levels: int) -> List[Tensor]:
        levels = [x]
        for _ in range(n_levels - 1):
            levels.append(self.reduce(levels[-1]))
        return levels
