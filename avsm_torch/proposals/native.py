"""The proposer's connected components as a native (numba) kernel.

:func:`~avsm_torch.proposals.proposer.component_boxes` finds the 8-connected components of every
candidate cut with vectorised torch passes (row runs, binary search for the touching runs,
hooking and pointer jumping): about half of the proposer's time on the CPU, in a few hundred small
operator calls. :func:`component_boxes` does the same in one sequential pass over the runs with a
union-find (rows scanned and planes joined in parallel), giving the same components in the same
order and the same integer boxes. It runs in
eager CPU calls where numba is available (:func:`avsm_torch.proto.native.available`; not with
``AVSM_NATIVE=0``); TorchScript and other devices use the torch version.
"""
from __future__ import annotations

from typing import Any, Dict, Tuple

import numpy as np
import torch
from torch import Tensor

from ..proto import native as _core_native

__all__ = ["available", "warm_up", "component_boxes", "integral_at", "vote"]

_KERNEL: Dict[str, Any] = {}


def available() -> bool:
    """True where the native kernels are enabled (numba installed, ``AVSM_NATIVE`` not ``0``)."""
    return _core_native.available()


def _load() -> None:
    if not _KERNEL:
        from . import _native_components

        _KERNEL["boxes"] = _native_components.component_boxes
        _KERNEL["integral_at"] = _native_components.integral_at
        _KERNEL["vote"] = _native_components.vote


def warm_up() -> None:
    """Load (or compile) the kernels now, on tiny inputs, so that a run's first frame neither pays
    for it nor takes a signal inside numba's loading of them."""
    component_boxes(torch.ones(1, 2, 2, dtype=torch.bool), False)
    ii = torch.zeros(1, 3, 3)
    integral_at(ii, torch.zeros(1, dtype=torch.int64), torch.zeros(1), torch.zeros(1))
    box = torch.tensor([[0.0, 0.0, 1.0, 1.0]])
    vote(box, torch.ones(1), torch.zeros(1, dtype=torch.int64), torch.ones(1, dtype=torch.int64), 0.5, False, 1.0)


def vote(boxes: Tensor, base: Tensor, lo: Tensor, hi: Tensor, t: float, wrap: bool, width: float) -> Tensor:
    """The IoU-weighted votes of :meth:`~avsm_torch.proposals.proposer.ProtoObjectProposer._vote`
    for one image: Σ_j IoU_ij · base_j over j in [lo_i, hi_i) with IoU_ij > t, boxes (N, 4) sorted
    by area. The IoUs are :func:`~avsm_torch.proposals.proposer._pair_iou`'s arithmetic; the sum runs
    in index order (the torch version's matrix-vector product rounds differently, ~1e-7)."""
    _load()
    real = np.float64 if boxes.dtype == torch.float64 else np.float32
    out = torch.empty(boxes.shape[0], dtype=boxes.dtype)
    _KERNEL["vote"](
        boxes.contiguous().numpy(),
        base.to(boxes.dtype).contiguous().numpy(),
        lo.to(torch.int64).contiguous().numpy(),
        hi.to(torch.int64).contiguous().numpy(),
        real(t),
        bool(wrap),
        real(width),
        real(0.0),
        out.numpy(),
    )
    return out


def integral_at(ii: Tensor, b: Tensor, x: Tensor, y: Tensor) -> Tensor:
    """:func:`~avsm_torch.proposals.proposer._integral_at` on the CPU (the same bits): integral
    images ii (B, h + 1, w + 1) at continuous corners x, y (N,) of images b (N,) int64, (N,)."""
    _load()
    real = np.float64 if ii.dtype == torch.float64 else np.float32
    h, w = ii.shape[1] - 1, ii.shape[2] - 1
    out = torch.empty(x.shape[0], dtype=ii.dtype)
    # a serial kernel: no thread pool, no lock
    _KERNEL["integral_at"](
        ii.contiguous().numpy(),
        b.contiguous().numpy(),
        x.to(ii.dtype).contiguous().numpy(),
        y.to(ii.dtype).contiguous().numpy(),
        real(w - 1),
        real(h - 1),
        real(1.0),
        out.numpy(),
    )
    return out


def component_boxes(mask: Tensor, wrap: bool = False) -> Tuple[Tensor, Tensor, Tensor, Tensor, Tensor, Tensor]:
    """:func:`~avsm_torch.proposals.proposer.component_boxes` of a CPU mask (B, h, w): (plane (K,)
    int64, x1, y1, x2, y2, area (K,) float32 in cells), by increasing first run."""
    _load()
    m = mask.to(torch.bool).contiguous().view(torch.uint8)
    kernels = _core_native._build()
    with _core_native._LOCK, _core_native._threads(kernels):  # numba's thread pool takes one caller at a time
        plane, x1, y1, x2, y2, area = _KERNEL["boxes"](m.numpy(), bool(wrap))
    f = torch.float32
    return (
        torch.from_numpy(plane),
        torch.from_numpy(x1).to(f),
        torch.from_numpy(y1).to(f),
        torch.from_numpy(x2).to(f),
        torch.from_numpy(y2).to(f),
        torch.from_numpy(area).to(f),
    )
