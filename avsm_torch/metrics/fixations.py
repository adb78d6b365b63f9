"""Fixation maps and fixation densities from fixation points (pixels or longitude/latitude)."""
from __future__ import annotations

import math
from typing import Optional, Tuple

import torch
from torch import Tensor

from .sphere import great_circle, lonlat_to_pixel, pixel_to_lonlat

__all__ = ["points_to_pixels", "fixation_map", "fixation_density"]

UNITS = ("pixels", "lonlat", "lonlat_deg", "normalized")


def points_to_pixels(points: Tensor, size: Tuple[int, int], units: str = "pixels") -> Tensor:
    """Fixation points (N, 2) as continuous pixel coordinates (column x, row y), float64.

    ``units``: ``"pixels"`` (x, y) with pixel (i, j) centred at (j, i); ``"lonlat"`` (longitude,
    latitude) in radians and ``"lonlat_deg"`` in degrees (equirectangular: longitude −180° at
    the left edge, growing to the right, latitude +90° at the top); ``"normalized"``: Salient360!'s
    (x, y) in [0, 1] of the width and height (0 at the left and top edges).
    """
    if units not in UNITS:
        raise ValueError(f"units: expected one of {', '.join(UNITS)}, got {units!r}")
    p = torch.as_tensor(points, dtype=torch.float64)
    if p.dim() != 2 or p.shape[1] != 2:
        raise ValueError(f"points: expected a tensor of shape (N, 2), got shape {tuple(p.shape)}")
    if not bool(torch.isfinite(p).all()):
        raise ValueError("points: expected finite coordinates, got NaN or inf")
    h, w = int(size[0]), int(size[1])
    if units == "pixels":
        return p.clone()
    if units == "normalized":
        return torch.stack([p[:, 0] * w - 0.5, p[:, 1] * h - 0.5], 1)
    lonlat = p if units == "lonlat" else torch.deg2rad(p)
    x, y = lonlat_to_pixel(lonlat[:, 0], lonlat[:, 1], (h, w))
    return torch.stack([x, y], 1)


def fixation_map(points: Tensor, size: Tuple[int, int], units: str = "pixels", *,
                 wrap: Optional[bool] = None) -> Tensor:
    """Binary fixation map (H, W), float32: 1 at the pixel holding each fixation point.

    A point lands in the pixel whose centre is nearest (round half up); points outside the map
    are dropped, except that with ``wrap`` (default: on for longitude/latitude and normalised
    units) columns wrap around the panorama's seam.
    """
    h, w = int(size[0]), int(size[1])
    xy = points_to_pixels(points, (h, w), units)
    wrap = units != "pixels" if wrap is None else bool(wrap)
    col = torch.floor(xy[:, 0] + 0.5).long()
    row = torch.floor(xy[:, 1] + 0.5).long()
    if wrap:
        col = torch.remainder(col, w)
        row = row.clamp(0, h - 1)
    keep = (col >= 0) & (col < w) & (row >= 0) & (row < h)
    out = torch.zeros(h * w, dtype=torch.float32)
    out[row[keep] * w + col[keep]] = 1.0
    return out.reshape(h, w)


def fixation_density(points: Tensor, size: Tuple[int, int], sigma: float, units: str = "pixels", *,
                     sphere: bool = False) -> Tensor:
    """Continuous fixation density (H, W), float64, summing to 1: a Gaussian at every fixation point.

    Planar (``sphere=False``): isotropic Gaussians of standard deviation ``sigma`` pixels,
    evaluated at the pixel centres (the benchmark's ground-truth maps blur the fixation map with
    a Gaussian of about one degree of visual angle). ``sphere=True``: exp(−θ²/2σ²) with θ the
    great-circle angle from the fixation and ``sigma`` in degrees (Salient360!'s ground truth uses
    a Gaussian of 3.34°), evaluated on the sphere, so the blob widens towards the poles of the
    equirectangular map and wraps across the seam.
    """
    h, w = int(size[0]), int(size[1])
    if not (math.isfinite(float(sigma)) and float(sigma) > 0):
        raise ValueError(f"sigma: expected a positive width, got {sigma}")
    xy = points_to_pixels(points, (h, w), units)
    out = torch.zeros(h, w, dtype=torch.float64)
    if xy.shape[0] == 0:
        return out
    rows = torch.arange(h, dtype=torch.float64)
    cols = torch.arange(w, dtype=torch.float64)
    if not sphere:
        for chunk in torch.split(xy, 256):
            gx = torch.exp(-((cols[None, :] - chunk[:, :1]) ** 2) / (2 * float(sigma) ** 2))  # (n, W)
            gy = torch.exp(-((rows[None, :] - chunk[:, 1:]) ** 2) / (2 * float(sigma) ** 2))  # (n, H)
            out += gy.T @ gx
    else:
        lon_p, lat_p = pixel_to_lonlat(cols[None, :].expand(h, w), rows[:, None].expand(h, w), (h, w))
        lon_f, lat_f = pixel_to_lonlat(xy[:, 0], xy[:, 1], (h, w))
        s = math.radians(float(sigma))
        for k in range(xy.shape[0]):
            theta = great_circle(lon_f[k], lat_f[k], lon_p, lat_p)
            out += torch.exp(-theta ** 2 / (2 * s * s))
    total = out.sum()
    return out / total if float(total) > 0 else out
