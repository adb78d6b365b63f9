"""The threshold-sweep ROC of AUC-Borji and shuffled AUC (shared by both)."""
from __future__ import annotations

import torch
from torch import Tensor

__all__ = ["minmax", "trapz", "sampled_auc"]


def minmax(s: Tensor) -> Tensor:
    """Each map of (B, H, W) rescaled to [0, 1]; a constant map becomes zeros (the benchmark: NaN)."""
    lo = s.amin(dim=(-2, -1), keepdim=True)
    span = s.amax(dim=(-2, -1), keepdim=True) - lo
    safe = torch.where(span > 0, span, torch.ones_like(span))
    return torch.where(span > 0, (s - lo) / safe, torch.zeros_like(s))


def trapz(x: Tensor, y: Tensor) -> Tensor:
    """Trapezoid-rule area under y(x) along the last dimension."""
    return ((x[..., 1:] - x[..., :-1]) * (y[..., 1:] + y[..., :-1]) / 2).sum(-1)


def sampled_auc(pos: Tensor, neg: Tensor, step: float) -> Tensor:
    """Mean AUC over splits: positives ``pos`` (P,) against each row of ``neg`` (S, N).

    Thresholds 0, step, 2·step, … up to 1 (the maps are in [0, 1]), swept from high to low;
    TPR(t) = #{pos ≥ t}/P and FPR(t) = #{neg ≥ t}/N; curve (0,0) → points → (1,1), trapezoid.
    The benchmark stops the grid at the largest sampled value; the thresholds above it give
    the point (0, 0) again and add no area, so the full grid gives the same number.
    """
    n = int(torch.floor(torch.tensor(1.0 / step, dtype=torch.float64) + 1e-9).item()) + 1
    thr = (torch.arange(n, dtype=pos.dtype, device=pos.device) * step).flip(0)  # descending
    tp = (pos[None, :] >= thr[:, None]).sum(-1).to(pos.dtype) / pos.numel()  # (K,)
    fp = (neg[:, None, :] >= thr[None, :, None]).sum(-1).to(pos.dtype) / neg.shape[-1]  # (S, K)
    s = neg.shape[0]
    zero, one = pos.new_zeros(s, 1), pos.new_ones(s, 1)
    tp = torch.cat([zero, tp.expand(s, -1), one], 1)
    fp = torch.cat([zero, fp, one], 1)
    return trapz(fp, tp).mean()
