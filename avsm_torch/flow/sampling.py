"""Resampling for the coarse-to-fine flow: B-spline warping, factor-2 pyramid steps.

Warping uses cubic B-spline *quasi-interpolation*: the warped image is the image convolved with
the cubic B-spline kernel β₃ evaluated at the displaced positions, and the reference frame gets the
same β₃ kernel at the grid positions (``bspline_smooth``), so both frames of a pair carry one and
the same blur whatever the sub-pixel part of the displacement. Bilinear warping does not have that
property (its blur changes with the fractional offset, which biases sub-pixel flow towards whole
pixels), and ``grid_sample``'s bicubic mode (Keys, a = -0.75) does not reproduce linear ramps, which
shifts a sub-pixel translation by several hundredths of a pixel. β₃ is evaluated with four bilinear
fetches (two per axis, at offsets that fold the four positive weights into two), i.e. one
``grid_sample`` call on a 4x larger grid.

Pyramid steps are exact factors of 2 with the [1, 3, 3, 1] / 8 filter (the antialiased bilinear
kernel at factor 2) and replicate borders; odd sizes are padded by one replicated row/column. A
pixel i of the coarse level sits at 2i + 0.5 on the fine level, which is exactly the geometry of
bilinear x2 upsampling with ``align_corners=False`` used for the flow.
"""
from __future__ import annotations

from typing import Optional, Tuple

import torch
import torch.nn.functional as F
from torch import Tensor

__all__ = ["bspline_smooth", "warp_bspline", "decimate2", "upsample_flow2"]


def bspline_smooth(x: Tensor) -> Tensor:
    """Separable [1, 4, 1] / 6 smoothing (β₃ sampled at the integers), replicate borders.

    Shape: (B, C, H, W) -> (B, C, H, W).
    """
    p = torch.cat([x[..., :1], x, x[..., -1:]], -1)
    h = torch.add(p[..., :-2], p[..., 2:]).add_(p[..., 1:-1], alpha=4.0)
    p = torch.cat([h[..., :1, :], h, h[..., -1:, :]], -2)
    return torch.add(p[..., :-2, :], p[..., 2:, :]).add_(p[..., 1:-1, :], alpha=4.0).mul_(1.0 / 36.0)


def _bspline_taps(c: Tensor, to_norm: Tensor) -> Tuple[Tensor, Tensor, Tensor]:
    """Weights and positions of the two linear fetches per axis that sum to β₃ interpolation.

    For t = c - floor(c) the four β₃ weights w0..w3 at floor(c) - 1 .. floor(c) + 2 are folded
    into g0 = w0 + w1 at floor(c) - 1 + w1 / g0 and g1 = w2 + w3 at floor(c) + 1 + w3 / g1.

    Args:
        c: (B, 2, H, W) sample positions (x, y) in pixels.
        to_norm: (1, 2, 1, 1) factors 2 / (size - 1) that map pixels to ``grid_sample`` units.

    Returns:
        g0 (weight of the first fetch; the second has 1 - g0), p0, p1 in [-1, 1] units.
    """
    c0 = torch.floor(c)
    t = c - c0
    t2 = t * t
    g0 = ((t * (1.0 / 3.0) - 0.5) * t - 0.5) * t + (5.0 / 6.0)
    w1 = (t * 0.5 - 1.0) * t2 + (2.0 / 3.0)
    w3 = t2 * t * (1.0 / 6.0)
    base = c0 * to_norm - 1.0
    p0 = (w1 / g0 - 1.0) * to_norm + base
    p1 = (w3 / (1.0 - g0) + 1.0) * to_norm + base
    return g0, p0, p1


def warp_bspline(img: Tensor, coords: Tensor, to_norm: Optional[Tensor] = None) -> Tensor:
    """Sample ``img`` at ``coords`` with cubic B-spline quasi-interpolation (replicate border).

    Args:
        img: (B, 1, H, W) image.
        coords: (B, 2, H, W) positions (x, y) in pixels of ``img`` (pixel centres at integers).
        to_norm: optional (1, 2, 1, 1) = (2 / max(W - 1, 1), 2 / max(H - 1, 1)) on the device,
            to avoid building it from host numbers on every call.

    Returns:
        (B, 1, H, W) the β₃-smoothed image at ``coords``.
    """
    b, h, w = coords.shape[0], coords.shape[2], coords.shape[3]
    if to_norm is None:
        ih, iw = img.shape[2], img.shape[3]
        to_norm = torch.tensor([2.0 / max(iw - 1, 1), 2.0 / max(ih - 1, 1)], dtype=coords.dtype, device=coords.device)
        to_norm = to_norm.view(1, 2, 1, 1)
    g0, p0, p1 = _bspline_taps(coords, to_norm)
    p = torch.stack([p0, p1], 1)  # (B, 2 fetch, 2 axis, H, W)
    px = p[:, :, 0].unsqueeze(1).expand(b, 2, 2, h, w)  # x fetch varies along dim 2
    py = p[:, :, 1].unsqueeze(2).expand(b, 2, 2, h, w)  # y fetch varies along dim 1
    grid = torch.stack([px, py], -1).reshape(b, 4 * h, w, 2)
    s = F.grid_sample(img, grid, mode="bilinear", padding_mode="border", align_corners=True).view(b, 2, 2, h, w)
    sx = torch.lerp(s[:, :, 1], s[:, :, 0], g0[:, 0:1])  # (B, 2 y-fetch, H, W)
    return torch.lerp(sx[:, 1:2], sx[:, 0:1], g0[:, 1:2])


def decimate2(x: Tensor) -> Tensor:
    """Halve H and W (rounding up) with the [1, 3, 3, 1] / 8 filter, replicate borders.

    Shape: (B, C, H, W) -> (B, C, ceil(H / 2), ceil(W / 2)).
    """
    if x.shape[-1] % 2 == 1:
        x = torch.cat([x, x[..., -1:]], -1)
    p = torch.cat([x[..., :1], x, x[..., -1:]], -1)
    h = torch.add(p[..., 0:-3:2], p[..., 3::2]).mul_(0.125).add_(torch.add(p[..., 1:-2:2], p[..., 2:-1:2]), alpha=0.375)
    if h.shape[-2] % 2 == 1:
        h = torch.cat([h, h[..., -1:, :]], -2)
    p = torch.cat([h[..., :1, :], h, h[..., -1:, :]], -2)
    return torch.add(p[..., 0:-3:2, :], p[..., 3::2, :]).mul_(0.125).add_(
        torch.add(p[..., 1:-2:2, :], p[..., 2:-1:2, :]), alpha=0.375
    )


def upsample_flow2(flow: Tensor, h: int, w: int) -> Tensor:
    """Bilinear x2 upsampling of a flow field (vectors doubled), cropped to (h, w) <= (2H, 2W).

    Inverse geometry of ``decimate2``. Shape: (B, 2, H, W) -> (B, 2, h, w).
    """
    up = F.interpolate(flow * 2.0, size=(2 * flow.shape[-2], 2 * flow.shape[-1]), mode="bilinear", align_corners=False)
    return up[..., :h, :w]
