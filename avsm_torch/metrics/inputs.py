"""Shared input handling of the saliency metrics: shape checks, batching, resizing, precision.

Every metric takes a saliency map (H, W) or (B, H, W) first and a fixation map or density of the
benchmark's grid second. The saliency map is resized to the fixation grid the MIT benchmark's way
(MATLAB ``imresize(saliencyMap, size(fixationMap))``: bicubic, a = −0.5, antialiased when
shrinking), by :func:`avsm_torch.ops.resize.resize_to`, which reproduces that call.
"""
from __future__ import annotations

from typing import Tuple

import torch
from torch import Tensor

from ..ops.resize import resize_to

__all__ = ["MATLAB_EPS", "compute_dtype", "as_batch", "check_pair", "match_size", "finish"]

#: MATLAB's ``eps`` (2^-52), the epsilon of the benchmark's KLD and information gain.
MATLAB_EPS = 2.220446049250313e-16


def compute_dtype(device: torch.device) -> torch.dtype:
    """float64 for the arithmetic of the metrics, except on devices without it (Apple MPS)."""
    return torch.float32 if device.type == "mps" else torch.float64


def as_batch(x: Tensor, name: str) -> Tuple[Tensor, bool]:
    """``x`` as (B, H, W) and whether it came batched; checks type, rank and finiteness."""
    if not isinstance(x, torch.Tensor):
        raise TypeError(f"{name}: expected a torch.Tensor of shape (H, W) or (B, H, W), got {type(x).__name__}")
    if x.dim() not in (2, 3):
        raise ValueError(f"{name}: expected a tensor of shape (H, W) or (B, H, W), got shape {tuple(x.shape)}")
    if x.numel() == 0:
        raise ValueError(f"{name}: expected a non-empty map, got shape {tuple(x.shape)}")
    if x.is_complex():
        raise TypeError(f"{name}: expected a real tensor, got {x.dtype}")
    if x.is_floating_point() and not bool(torch.isfinite(x).all()):
        raise ValueError(f"{name}: expected finite values, got NaN or inf")
    batched = x.dim() == 3
    return (x if batched else x.unsqueeze(0)), batched


def check_pair(saliency: Tensor, other: Tensor, other_name: str) -> Tuple[Tensor, Tensor, bool]:
    """Both maps as (B, H, W) with the same batch size; the saliency map in the compute dtype.

    The second map keeps its own grid (the saliency map is resized to it by :func:`match_size`).
    """
    s, batched = as_batch(saliency, "saliency")
    o, o_batched = as_batch(other, other_name)
    if o_batched != batched or o.shape[0] != s.shape[0]:
        raise ValueError(
            f"{other_name}: expected the same batch layout as saliency {tuple(saliency.shape)} "
            f"((H, W) with (H, W), (B, H, W) with (B, H', W')), got shape {tuple(other.shape)}"
        )
    dt = compute_dtype(s.device)
    return s.to(dt), o.to(device=s.device, dtype=dt), batched


def match_size(saliency: Tensor, size: Tuple[int, int]) -> Tensor:
    """Saliency (B, h, w) resized to ``size`` as the benchmark does (MATLAB bicubic imresize)."""
    if tuple(saliency.shape[-2:]) == tuple(size):
        return saliency
    return resize_to(saliency, (int(size[0]), int(size[1])), "cubic")


def finish(score: Tensor, batched: bool, like: Tensor) -> Tensor:
    """Scores (B,) in the floating dtype of ``like`` (float32 for integer input); () if unbatched."""
    out_dtype = like.dtype if like.is_floating_point() else torch.float32
    score = score.to(out_dtype)
    return score if batched else score[0]
