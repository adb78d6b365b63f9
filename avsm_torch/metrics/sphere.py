"""Equirectangular geometry of the 360° metrics: solid-angle weights and fixation coordinates.

Convention (the panorama of ``avsm run``): row 0 is the top; pixel (row i, column j) of an H×W
equirectangular map has its centre at latitude φ_i = π/2 − (i + ½)·π/H and longitude
λ_j = −π + (j + ½)·2π/W (longitude grows to the right, the left edge is −π). Normalised
coordinates (Salient360!'s files) are x = (λ + π)/2π and y = (π/2 − φ)/π in [0, 1].
"""
from __future__ import annotations

import math
from typing import Optional, Tuple

import torch
from torch import Tensor

__all__ = [
    "sphere_weights",
    "pixel_latitudes",
    "lonlat_to_pixel",
    "pixel_to_lonlat",
    "great_circle",
]


def pixel_latitudes(height: int, device: Optional[torch.device] = None, dtype: torch.dtype = torch.float64) -> Tensor:
    """Latitude (radians) of each row centre, (H,): π/2 − (i + ½)·π/H."""
    i = torch.arange(int(height), device=device, dtype=dtype)
    return math.pi / 2 - (i + 0.5) * (math.pi / int(height))


def sphere_weights(height: int, width: int, device: Optional[torch.device] = None,
                   dtype: torch.dtype = torch.float64) -> Tensor:
    """Solid-angle weight of each pixel of an equirectangular map, (H, W): cos(latitude of its centre).

    The solid angle of a pixel is (2π/W)·(π/H)·cos φ to first order in the pixel size; the constant
    factor cancels in every metric, so the weights are cos φ_i (all positive: row centres never
    lie on a pole). Salient360!'s toolbox uses sin(linspace(0, π, H)), the same function sampled
    with the first and last rows on the poles.
    """
    if int(height) < 1 or int(width) < 1:
        raise ValueError(f"height, width: expected positive sizes, got {height}x{width}")
    return torch.cos(pixel_latitudes(height, device, dtype))[:, None].expand(int(height), int(width))


def lonlat_to_pixel(lon: Tensor, lat: Tensor, size: Tuple[int, int]) -> Tuple[Tensor, Tensor]:
    """(column, row) pixel coordinates (continuous, centre of pixel (i, j) at (j, i)) of (lon, lat) radians.

    Longitudes wrap (any value is taken modulo 2π); latitudes must lie in [−π/2, π/2].
    """
    h, w = int(size[0]), int(size[1])
    lon = torch.as_tensor(lon, dtype=torch.float64)
    lat = torch.as_tensor(lat, dtype=torch.float64)
    if bool((lat.abs() > math.pi / 2 + 1e-12).any()):
        raise ValueError(f"lat: expected latitudes in [-pi/2, pi/2] radians, got range "
                         f"[{float(lat.min()):.4g}, {float(lat.max()):.4g}]")
    x = torch.remainder(lon + math.pi, 2 * math.pi) / (2 * math.pi) * w - 0.5
    y = (math.pi / 2 - lat) / math.pi * h - 0.5
    return x, y


def pixel_to_lonlat(x: Tensor, y: Tensor, size: Tuple[int, int]) -> Tuple[Tensor, Tensor]:
    """Inverse of :func:`lonlat_to_pixel`: (lon in [−π, π), lat) radians of pixel coordinates (column, row)."""
    h, w = int(size[0]), int(size[1])
    x = torch.as_tensor(x, dtype=torch.float64)
    y = torch.as_tensor(y, dtype=torch.float64)
    lon = torch.remainder((x + 0.5) / w * (2 * math.pi), 2 * math.pi) - math.pi
    lat = math.pi / 2 - (y + 0.5) / h * math.pi
    return lon, lat


def great_circle(lon1: Tensor, lat1: Tensor, lon2: Tensor, lat2: Tensor) -> Tensor:
    """Great-circle angle (radians) between directions, broadcast; the haversine form (exact near 0)."""
    dlat = lat2 - lat1
    dlon = lon2 - lon1
    a = torch.sin(dlat / 2) ** 2 + torch.cos(lat1) * torch.cos(lat2) * torch.sin(dlon / 2) ** 2
    return 2 * torch.asin(torch.sqrt(a.clamp(0.0, 1.0)))
