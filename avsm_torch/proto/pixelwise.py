"""The pixel-local chains of border ownership and grouping, as pure functions for ``torch.compile``.

Between the correlations, each level runs a chain of about thirty elementwise passes over
9 sub-channels × 8 planes: the BO responses B± from the accumulated side products and the edge
energy, the winner-take-all over orientations, the inhibitory padding values and the grouping
cells' input planes. Eagerly every pass reads and writes memory; compiled (inductor, shapes
symbolic so that every level and frame size shares one graph) each chain is one loop over the
pixels. The arithmetic is the eager path's, operation for operation
(:meth:`~avsm_torch.proto.border_ownership.BorderOwnership.responses`,
:meth:`~avsm_torch.proto.grouping.Grouping.winners` and ``group``), so the maps agree to
rounding (bitwise, as measured in float32 and float64 on this project's test frames).

:func:`compiled` returns the compiled functions, built once per process.
"""
from __future__ import annotations

from typing import Callable, Dict, List, Tuple

import torch
import torch.nn.functional as F
from torch import Tensor

__all__ = ["bo_winners", "grouping_planes", "compiled"]


def bo_winners(
    acc: Tensor, edge: Tensor, source: Tensor, lead: List[int], n: int, alpha: float
) -> Tuple[Tensor, Tensor, Tensor, Tensor, Tensor]:
    """BO responses, winner-take-all and the inhibitory padding values of a block of rows.

    Args:
        acc: (h·w, B·S·2n) accumulated side products, pixel-major (a row per pixel, as the
            cross-scale sums produce them): for each plane (b, s) first ½(K⁺+K⁻)⋆(L−D) per
            orientation, then ½(K⁺−K⁻)⋆(L+D) (the fast w_opp = 1 form).
        edge: (B, U, n, h, w) edge energy of every input map.
        source: (S,) input map of each sub-channel.
        lead: [B, S].
        n: orientations.
        alpha: BO gain.

    Returns:
        idx (B, S, 1, h, w) int64 winning orientation (ties: lowest index); its δ, B⁺ and B⁻,
        each (B, S, 1, h, w); and c (B·S, 2n), per orientation the largest B⁻ where it wins with
        δ > 0, then the largest B⁺ where it wins with δ < 0 (0 where it never does).
    """
    b, s = lead[0], lead[1]
    h, w = edge.shape[-2], edge.shape[-1]
    side = acc.t().reshape(b, s, 2 * n, h, w)
    e = edge.index_select(1, source)
    sa = side[:, :, :n]
    sb = side[:, :, n:]
    t1 = sa + sb
    t2 = sb - sa
    if alpha != 1.0:
        t1 = t1 * alpha
        t2 = t2 * alpha
    bp = torch.relu((t1 + 1.0) * e) + torch.relu((t2 + 1.0) * e)
    bm = torch.relu((-t2 + 1.0) * e) + torch.relu((-t1 + 1.0) * e)
    delta = bp - bm
    mag = delta.abs()
    best = mag[:, :, 0]
    won = torch.zeros_like(best, dtype=torch.int64)
    for o in range(1, n):
        m_o = mag[:, :, o]
        won = torch.where(m_o > best, o, won)
        best = torch.maximum(best, m_o)
    idx = won.unsqueeze(2)
    dw = delta.gather(2, idx)
    bpw = bp.gather(2, idx)
    bmw = bm.gather(2, idx)
    orient = torch.arange(n, device=idx.device).view(1, 1, n, 1, 1)
    wins = idx == orient  # (B, S, n, h, w)
    zero = torch.zeros((), dtype=dw.dtype, device=dw.device)
    c_pos = torch.where(wins & (dw > 0), bmw, zero).amax(dim=(-2, -1))
    c_neg = torch.where(wins & (dw < 0), bpw, zero).amax(dim=(-2, -1))
    c = torch.cat([c_pos, c_neg], 2).reshape(b * s, 2 * n)
    return idx, dw, bpw, bmw, c


def grouping_planes(idx: Tensor, dw: Tensor, n: int, fh: int, fw: int, off: int = 0) -> Tensor:
    """The grouping cells' interior input planes in a zero-padded transform buffer.

    Args:
        idx, dw: (B, S, 1, h, w) winning orientation and its δ.
        n: orientations.
        fh, fw: buffer size (>= h + off, w + off).
        off: rows and columns of zeros before the planes.

    Returns:
        (B·S, 2n, fh, fw): δ on the winner's G⁺ plane where δ > 0, −δ on its G⁻ plane where
        δ < 0, zero elsewhere and in the padding; the planes at rows and columns off ...
    """
    b, s, h, w = dw.shape[0], dw.shape[1], dw.shape[-2], dw.shape[-1]
    orient = torch.arange(n, device=idx.device).view(1, 1, n, 1, 1)
    wins = idx == orient
    zero = torch.zeros((), dtype=dw.dtype, device=dw.device)
    pos = torch.where(wins & (dw > 0), dw, zero)
    neg = torch.where(wins & (dw < 0), -dw, zero)
    planes = torch.cat([pos, neg], 2).reshape(b * s, 2 * n, h, w)
    return F.pad(planes, [off, fw - w - off, off, fh - h - off])


_COMPILED: Dict[str, Callable] = {}


def compiled() -> Dict[str, Callable]:
    """``{"bo_winners": ..., "grouping_planes": ...}`` compiled with symbolic shapes (built on first use)."""
    if not _COMPILED:
        _COMPILED["bo_winners"] = torch.compile(bo_winners, dynamic=True)
        _COMPILED["grouping_planes"] = torch.compile(grouping_planes, dynamic=True)
    return _COMPILED
