"""Normalisation operators: linear rescale Lin/R, Itti local-maxima N, and the CS-pyramid norm N₁.

All statistics are per map: reduced over the last two (spatial) axes only, never over the batch
or channel axes (ALGORITHM.md §0.4, §0.5, §5, pitfall 16). Division guards follow the reference
exactly; no epsilon is added anywhere.
"""
from __future__ import annotations

from typing import Tuple

import torch
from torch import Tensor, nn

__all__ = ["lin_rescale", "itti_normalize", "maxima_factor", "cs_gain", "cs_normalize", "Rescale", "IttiNorm", "CSNorm"]


def _spatial_minmax(x: Tensor) -> Tuple[Tensor, Tensor]:
    flat = x.reshape(x.shape[:-2] + (-1,))
    mn, mx = torch.aminmax(flat, dim=-1, keepdim=True)
    return mx.unsqueeze(-1), mn.unsqueeze(-1)


def lin_rescale(x: Tensor, lo: float = 0.0, hi: float = 1.0) -> Tensor:
    """Lin_[lo,hi]: per-map min-max stretch (§0.4).

    A constant map becomes all zeros if it is zero, else the mid value (lo + hi) / 2.

    Shape:
        (..., H, W) -> (..., H, W)
    """
    mx, mn = _spatial_minmax(x)
    rng = mx - mn
    flat = rng == 0
    safe = torch.where(flat, torch.ones_like(rng), rng)
    y = (x - mn) / safe * (hi - lo) + lo
    const = torch.where(mx == 0, torch.zeros_like(mx), torch.full_like(mx, 0.5 * (lo + hi)))
    return torch.where(flat, const.expand_as(x), y)


def _local_maxima_factor(y: Tensor, m: float) -> Tensor:
    """(M - m̄)² factor of N from the interior 4-neighbour local maxima of y (…, H, W)."""
    h, w = y.shape[-2], y.shape[-1]
    shape = list(y.shape[:-2]) + [1, 1]
    if h < 3 or w < 3:
        return torch.ones(shape, dtype=y.dtype, device=y.device)
    c = y[..., 1:-1, 1:-1]
    # c >= each of its 4 neighbours and >= M/10  <=>  c >= the largest of them (max is exact)
    nb = torch.maximum(torch.maximum(y[..., :-2, 1:-1], y[..., 2:, 1:-1]), torch.maximum(y[..., 1:-1, :-2], y[..., 1:-1, 2:]))
    is_max = c >= nb.clamp_min_(m / 10.0)
    n = is_max.sum(dim=(-2, -1), keepdim=True)
    s = torch.where(is_max, c, torch.zeros_like(c)).sum(dim=(-2, -1), keepdim=True)
    return maxima_factor(n, s, m)


def maxima_factor(n: Tensor, s: Tensor, m: float) -> Tensor:
    """(M - m̄)² from the count ``n`` (int) and the sum ``s`` of the local maxima, (…, 1, 1):
    M² for a single maximum, 1 for none."""
    mean = torch.where(s > 0, s / n.clamp(min=1).to(s.dtype), torch.zeros_like(s))
    many = (m - mean) * (m - mean)
    one = torch.full_like(mean, m * m)
    return torch.where(n > 1, many, torch.where(n == 1, one, torch.ones_like(mean)))


def itti_normalize(x: Tensor, m: float = 10.0) -> Tensor:
    """Itti local-maxima normalisation N(X) (§0.5): clamp, stretch to [0, M], weight by (M - m̄)².

    Shape:
        (..., H, W) -> (..., H, W)
    """
    y = lin_rescale(torch.relu(x), 0.0, m)
    return y * _local_maxima_factor(y, m)


def cs_gain(s: Tensor, m: float = 10.0) -> Tensor:
    """κ of the simultaneous light/dark normalisation N₁ of one CS level (§5), per map.

    κ = max N(|S|) / max |S| (0 when |S| ≡ 0): N₁ gives L = κ·[S]₊ and D = κ·[−S]₊.

    Shape:
        (..., H, W) -> (..., 1, 1)
    """
    t = s.abs()  # = [S]₊ + [−S]₊ exactly
    t_max = t.amax(dim=(-2, -1), keepdim=True)
    # max N(t) = max(Lin(t)) · factor: the factor is >= 0 and rounding is monotonic
    y = lin_rescale(t, 0.0, m)
    n_max = y.amax(dim=(-2, -1), keepdim=True) * _local_maxima_factor(y, m)
    return torch.where(t_max > 0, n_max / torch.where(t_max > 0, t_max, torch.ones_like(t_max)), torch.zeros_like(t_max))


def cs_normalize(s: Tensor, m: float = 10.0) -> Tuple[Tensor, Tensor]:
    """Simultaneous light/dark normalisation N₁ of one CS level (§5).

    κ = max N(|S|) / max |S| (0 when |S| ≡ 0) scales both L = [S]₊ and D = [-S]₊.

    Returns:
        (L, D), each shaped like ``s``.
    """
    kappa = cs_gain(s, m)
    return kappa * torch.relu(s), kappa * torch.relu(-s)


class Rescale(nn.Module):
    """R(X) = Lin_[0,1](X) per map (the seed paper's rescale). Shape: (..., H, W) -> same.

    Shape:
        (..., H, W) -> (..., H, W) in [0, 1].

    Examples:
        >>> import torch
        >>> Rescale()(torch.tensor([[[2.0, 4.0], [6.0, 10.0]]]))
        tensor([[[0.0000, 0.2500],
                 [0.5000, 1.0000]]])
    """

    def forward(self, x: Tensor) -> Tensor:
        return lin_rescale(x, 0.0, 1.0)


class IttiNorm(nn.Module):
    """Itti local-maxima normalisation layer N (ALGORITHM.md §0.5).

    Args:
        m: upper end M of the normalisation range (10).

    Shape:
        (..., H, W) -> (..., H, W), values in [0, 1000].

    Examples:
        >>> import torch
        >>> IttiNorm()(torch.rand(1, 1, 16, 16)).shape
        torch.Size([1, 1, 16, 16])
    """

    def __init__(self, m: float = 10.0) -> None:
        super().__init__()
        self.m = float(m)

    def forward(self, x: Tensor) -> Tensor:
        return itti_normalize(x, self.m)


class CSNorm(nn.Module):
    """CS-pyramid normalisation N₁: returns the scaled light and dark maps (ALGORITHM.md §5).

    Args:
        m: upper end M of the normalisation range (10).

    Shape:
        (B, S, H, W) CS responses -> (light, dark), each (B, S, H, W).

    Examples:
        >>> import torch
        >>> light, dark = CSNorm()(torch.randn(1, 2, 16, 16))
        >>> light.shape, dark.shape
        (torch.Size([1, 2, 16, 16]), torch.Size([1, 2, 16, 16]))
    """

    def __init__(self, m: float = 10.0) -> None:
        super().__init__()
        self.m = float(m)

    def forward(self, s: Tensor) -> Tuple[Tensor, Tensor]:
        return cs_normalize(s, self.m)
