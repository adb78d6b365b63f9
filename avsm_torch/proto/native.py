"""The pixel-local chains of border ownership and grouping as native (numba) kernels.

Between its correlations each level runs, per sub-channel and pixel, the cross-scale sum of the
side products, the BO responses B± of four orientations, the winner-take-all over them, the
inhibitory padding values of the grouping cells and the cells' input planes. As torch operators
that is about thirty passes over 9 sub-channels × 8 planes of every level, each reading and
writing memory (≈ 40 % of a frame's time). :func:`bo_winners` does all of it in one pass over
the level's pixels, a row at a time per thread, with the row's values in cache;
:func:`grouping_planes` writes the cells' input planes into their zero-padded transform buffer.

The arithmetic is the torch path's operation for operation, in the maps' own precision
(:meth:`~avsm_torch.proto.border_ownership.BorderOwnership.cross_scale_pixels` sums the levels in
the same order, :meth:`~avsm_torch.proto.border_ownership.BorderOwnership.responses`,
:meth:`~avsm_torch.proto.grouping.Grouping.winners` and ``group``), with no fast-math, so the
results are the same bits in float32 and float64 (tested): ties of the winner-take-all break the
same way.

The kernels need numba (a dependency of the package); they are compiled on first use (a few
seconds per precision, cached on disk for later processes). ``AVSM_NATIVE=0`` in the environment,
or ``core.native = False`` on a :class:`~avsm_torch.proto.core.ProtoObjectCore`, keeps the torch
operators. They run on CPU tensors without autograd; CUDA, gradients, TorchScript and exported
graphs use the torch path.
"""
from __future__ import annotations

from typing import Any, ContextManager, Dict, List, Optional, Tuple

import numpy as np
import torch
from torch import Tensor

from ..ops import normalization, numba_pool
from ..ops.spectral_sum import product_sum

__all__ = ["available", "warm_up", "bo_winners", "grouping_planes", "band_input", "itti_normalize", "cs_gain"]

_KERNELS: Dict[str, Any] = {}
#: one caller at a time in numba's thread pool (:mod:`~avsm_torch.ops.numba_pool`)
_LOCK = numba_pool.LOCK


def available() -> bool:
    """True where numba is installed and ``AVSM_NATIVE`` is not ``0``."""
    return numba_pool.available()


def _build() -> Dict[str, Any]:
    """Compile (or load from numba's cache) the kernels; once per process."""
    if _KERNELS:
        return _KERNELS
    from . import _native_kernels

    _KERNELS["bo_wta"] = _native_kernels.bo_wta
    _KERNELS["planes"] = _native_kernels.planes
    _KERNELS["rescale_maxima"] = _native_kernels.rescale_maxima
    _KERNELS["band_input"] = _native_kernels.band_input
    _KERNELS["numba"] = _native_kernels.numba
    return _KERNELS


def warm_up(dtype: torch.dtype = torch.float32) -> None:
    """Import numba and load (or compile) the kernels for ``dtype`` now, on a one-pixel problem,
    so that a model's first frame does not pay for it (≈ 0.3 s from numba's on-disk cache)."""
    n = 4
    idx, dw, _, _, _ = bo_winners(
        torch.zeros(1, 2 * n, dtype=dtype),
        torch.empty(1, 0, dtype=torch.int32),
        0,
        1,
        torch.zeros(1, 1, n, 1, 1, dtype=dtype),
        torch.zeros(1, dtype=torch.int64),
        [1, 1],
        n,
        1.0,
    )
    grouping_planes(idx, dw, n, 2, 2)
    band_input(idx, dw, dw, dw, torch.zeros(1, 2 * n, 1, 1, dtype=dtype), [1, 1, 1, 1], 1.0)
    itti_normalize(torch.zeros(1, 1, 3, 3, dtype=dtype), 10.0)
    cplx = torch.complex128 if dtype == torch.float64 else torch.complex64
    product_sum(torch.zeros(1, 1, 1, 1, dtype=cplx), torch.zeros(1, 1, 1, dtype=cplx))
    cs_gain(torch.zeros(1, 1, 3, 3, dtype=dtype), 10.0)


def _threads(kernels: Dict[str, Any]) -> ContextManager[None]:
    """numba's pool at torch's thread count for one call, torch's count kept
    (:func:`~avsm_torch.ops.numba_pool.threads`)."""
    return numba_pool.threads(kernels["numba"])


def bo_winners(
    table: Tensor,
    bag: Tensor,
    start: int,
    w: int,
    edge: Tensor,
    source: Tensor,
    lead: List[int],
    n: int,
    alpha: float,
    first: Optional[Tensor] = None,
) -> Tuple[Tensor, Tensor, Tensor, Tensor, Tensor]:
    """Cross-scale sums, BO responses, winner-take-all and inhibitory padding values of a level.

    Args:
        table: (R, B·S·2n) the side table (:class:`~avsm_torch.proto.border_ownership.SideTable`),
            pixel-major, contiguous; per plane (b, s) first ½(K⁺+K⁻)⋆(L−D) per orientation,
            then ½(K⁺−K⁻)⋆(L+D).
        bag: (H·W, L − k) int32/int64 table rows summed for each pixel of the level, in level
            order; (H·W, 0) for the last level, whose pixels are the rows ``start ..``.
        start: first table row of the level (used when ``bag`` has no columns).
        w: the level's width W.
        edge: (B, U, n, H, W) edge energy of every input map.
        source: (S,) input map of each sub-channel.
        lead: [B, S].
        n: orientations.
        alpha: BO gain.
        first: (B, S, 2n, H, W) the level's own side products, plane-major (the first level of a
            :class:`~avsm_torch.proto.border_ownership.SideTable` held apart); ``bag`` then
            lists only the coarser levels' rows.

    Returns:
        idx (B, S, 1, H, W) int64 winning orientation (ties: lowest index); its δ, B⁺ and B⁻,
        each (B, S, 1, H, W); c (B·S, 2n): per orientation the largest B⁻ where it wins with
        δ > 0, then the largest B⁺ where it wins with δ < 0 (0 where it never does).
    """
    kernels = _build()
    b, s = lead[0], lead[1]
    h = edge.shape[-2]
    dtype = table.dtype
    np_dtype = np.float64 if dtype == torch.float64 else np.float32
    e = edge.contiguous().view(edge.shape[0], edge.shape[1], n, h * w)
    idx = torch.empty(b, s, 1, h, w, dtype=torch.int64)
    dw = torch.empty(b, s, 1, h, w, dtype=dtype)
    bpw = torch.empty_like(dw)
    bmw = torch.empty_like(dw)
    cpart = torch.empty(h, b * s, 2 * n, dtype=dtype)
    flat = [b, s, h * w]
    if first is None:
        own = torch.empty(table.shape[1], 0, dtype=dtype)
    else:
        own = first.contiguous().view(table.shape[1], h * w)
    with _LOCK, _threads(kernels):  # numba's thread pool takes one caller at a time
        kernels["bo_wta"](
            table.contiguous().numpy(),
            own.numpy(),
            bag.contiguous().numpy(),
            int(start),
            int(w),
            e.numpy(),
            source.contiguous().numpy(),
            np_dtype(alpha),
            np_dtype(1.0),
            np_dtype(0.0),
            int(n),
            idx.view(flat).numpy(),
            dw.view(flat).numpy(),
            bpw.view(flat).numpy(),
            bmw.view(flat).numpy(),
            cpart.numpy(),
        )
    return idx, dw, bpw, bmw, cpart.amax(0)


def grouping_planes(idx: Tensor, dw: Tensor, n: int, fh: int, fw: int, off: int = 0) -> Tensor:
    """The grouping cells' interior input planes in a zero-padded transform buffer.

    Args:
        idx, dw: (B, S, 1, h, w) winning orientation (int64) and its δ.
        n: orientations.
        fh, fw: buffer size (>= h + off, w + off).
        off: rows and columns of zeros before the planes.

    Returns:
        (B·S, 2n, fh, fw): δ on the winner's G⁺ plane where δ > 0, −δ on its G⁻ plane where
        δ < 0, zero elsewhere and in the padding; the planes at rows and columns off ..
        (:func:`~avsm_torch.proto.pixelwise.grouping_planes`).
    """
    kernels = _build()
    b, s, h, w = dw.shape[0], dw.shape[1], dw.shape[-2], dw.shape[-1]
    out = torch.empty(b * s, 2 * n, fh, fw, dtype=dw.dtype)
    zero = np.float64(0.0) if dw.dtype == torch.float64 else np.float32(0.0)
    with _LOCK, _threads(kernels):
        kernels["planes"](
            idx.reshape(b * s, h, w).contiguous().numpy(),
            dw.reshape(b * s, h, w).contiguous().numpy(),
            int(n),
            int(off),
            zero,
            out.numpy(),
        )
    return out


def band_input(idx: Tensor, dw: Tensor, bpw: Tensor, bmw: Tensor, c: Tensor, pad: List[int], w_b: float) -> Tensor:
    """The padded input of the grouping terms on a block of a level:
    ``F.pad(E, pad, mode="replicate") − (F.pad(I, pad) + c·border)`` as
    :meth:`~avsm_torch.proto.grouping.Grouping._terms` builds it, in one pass (the same bits).

    Args:
        idx, dw, bpw, bmw: (B, S, 1, h, w) the block's winners (any strides).
        c: (B·S, 2n, 1, 1) the padding values (w_b applied).
        pad: [left, right, top, bottom].
        w_b: the inhibition weight (applied to I where it is not 1).

    Returns:
        (B·S, 2n, h + top + bottom, w + left + right).
    """
    kernels = _build()
    b, s, h, w = dw.shape[0], dw.shape[1], dw.shape[-2], dw.shape[-1]
    n2 = c.shape[1]
    out = torch.empty(b * s, n2, h + pad[2] + pad[3], w + pad[0] + pad[1], dtype=dw.dtype)
    real = np.float64 if dw.dtype == torch.float64 else np.float32
    with _LOCK, _threads(kernels):
        kernels["band_input"](
            idx.reshape(b * s, h, w).contiguous().numpy(),
            dw.reshape(b * s, h, w).contiguous().numpy(),
            bpw.reshape(b * s, h, w).contiguous().numpy(),
            bmw.reshape(b * s, h, w).contiguous().numpy(),
            c.reshape(b * s, n2).contiguous().numpy(),
            int(n2 // 2),
            int(pad[2]),
            int(pad[0]),
            real(w_b),
            bool(w_b != 1.0),
            real(1.0),
            real(0.0),
            out.numpy(),
        )
    return out


def _rescale_maxima(x: Tensor, absolute: bool, m: float) -> Tuple[Tensor, Tensor, Tensor, Tensor, Tensor]:
    """y = Lin_[0,M]([x]₊ or |x|) per map of x (..., H >= 3, W >= 3); the masked interior
    local maxima of y (..., H-2, W-2), their count, max y and max of the rectified input."""
    kernels = _build()
    lead = list(x.shape[:-2])
    h, w = x.shape[-2], x.shape[-1]
    flat = x.contiguous().view(-1, h, w)
    y = torch.empty(lead + [h, w], dtype=x.dtype)
    z = torch.empty(lead + [h - 2, w - 2], dtype=x.dtype)
    counts = torch.empty(lead + [1, 1], dtype=torch.int64)
    ymax = torch.empty(lead + [1, 1], dtype=x.dtype)
    xmax = torch.empty(lead + [1, 1], dtype=x.dtype)
    real = np.float64 if x.dtype == torch.float64 else np.float32
    with _LOCK, _threads(kernels):
        kernels["rescale_maxima"](
            flat.numpy(),
            bool(absolute),
            real(m),
            real(m / 10.0),
            real(1.0),
            real(0.0),
            real(np.nan),
            y.view(-1, h, w).numpy(),
            z.view(-1, h - 2, w - 2).numpy(),
            counts.view(-1).numpy(),
            ymax.view(-1).numpy(),
            xmax.view(-1).numpy(),
        )
    return y, z, counts, ymax, xmax


def itti_normalize(x: Tensor, m: float = 10.0) -> Tensor:
    """:func:`~avsm_torch.ops.normalization.itti_normalize` of CPU maps (..., H, W): the
    rectification, the stretch to [0, M] and the local-maxima search in one pass per map, the
    same bits (the maxima's sum is torch's reduction of the same masked plane)."""
    h, w = x.shape[-2], x.shape[-1]
    if h < 3 or w < 3:
        return normalization.itti_normalize(x, m)
    y, z, counts, _, _ = _rescale_maxima(x, False, m)
    s = z.sum(dim=(-2, -1), keepdim=True)
    return y * normalization.maxima_factor(counts, s, m)


def cs_gain(s: Tensor, m: float = 10.0) -> Tensor:
    """:func:`~avsm_torch.ops.normalization.cs_gain` of CPU CS maps (..., H, W), (..., 1, 1): the
    same bits, the stretch and the local-maxima search in one pass per map."""
    h, w = s.shape[-2], s.shape[-1]
    if h < 3 or w < 3:
        return normalization.cs_gain(s, m)
    _, z, counts, y_max, t_max = _rescale_maxima(s, True, m)
    n_max = y_max * normalization.maxima_factor(counts, z.sum(dim=(-2, -1), keepdim=True), m)
    return torch.where(t_max > 0, n_max / torch.where(t_max > 0, t_max, torch.ones_like(t_max)), torch.zeros_like(t_max))
