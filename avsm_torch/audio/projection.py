"""Sphere (φ, θ) maps → panorama images (equirectangular, Mercator), and the pixel ↔ direction maps.

Image convention (AUDIO.md §7): continuous pixel coordinates (u, v) with pixel centres at
integers, u to the right, v down. A 360° image is seen from inside: the image centre is the
direction φ = ψ (the yaw offset; the front when ψ = 0), the left and right edges are the back.

* ``azimuth_direction="left"`` (default, the usual panorama): azimuth grows to the left, moving
  right in the image turns right: u = W·frac((π − (φ − ψ))/(2π)) − ½.
* ``azimuth_direction="right"``: azimuth grows to the right: u = W·frac((π + (φ − ψ))/(2π)) − ½.

Vertically:

* ``"equirectangular"``: v = H·θ/π − ½ (H = W/2 covers the whole sphere).
* ``"mercator"``: conformal, s = W/(2π) pixels per radian, y(λ) = asinh(tan λ) with latitude
  λ = π/2 − θ, v = s·(y(λ_top) − y(λ)) − ½. By default the image is centred on the equator,
  λ_top = atan(sinh(πH/W)) (H/W = 1/2 → ±66.5°); directions beyond the top/bottom rows do not
  appear. ``mercator_lat_top`` sets the latitude of the top edge for off-centre crops.
"""
from __future__ import annotations

import math
from typing import Optional, Tuple, Union

import torch
from torch import Tensor, nn

from ..precision import register_fixed

__all__ = [
    "PROJECTIONS",
    "SphereToImage",
    "direction_to_pixel",
    "pixel_to_direction",
    "mercator_lat_range",
]

PROJECTIONS = ("equirectangular", "mercator")
DIRECTIONS = ("left", "right")
Number = Union[float, Tensor]


def mercator_lat_range(height: int, width: int, lat_top: Optional[float] = None) -> Tuple[float, float]:
    """Latitudes (radians) of the top and bottom edges of a conformal H × W Mercator image."""
    _check_size(height, width)
    y_top = math.pi * height / width if lat_top is None else _mercator_y_scalar(lat_top)
    y_bottom = y_top - 2.0 * math.pi * height / width
    return math.atan(math.sinh(y_top)), math.atan(math.sinh(y_bottom))


def direction_to_pixel(
    azimuth: Number,
    colatitude: Number,
    height: int,
    width: int,
    projection: str = "equirectangular",
    yaw: float = 0.0,
    azimuth_direction: str = "left",
    mercator_lat_top: Optional[float] = None,
) -> Tuple[Tensor, Tensor]:
    """Continuous pixel coordinates (u, v) (pixel centres at integers) of directions (radians).

    Args:
        azimuth, colatitude: direction(s) in radians (floats or tensors, broadcastable).
        height, width: panorama size H × W.
        projection: ``"equirectangular"`` or ``"mercator"``.
        yaw: azimuth ψ (radians) shown at the image centre.
        azimuth_direction: ``"left"`` (default, azimuth grows to the left) or ``"right"``.
        mercator_lat_top: latitude of the top edge for Mercator (default: centred on the equator).

    Returns:
        (u, v) float64 tensors (or the input dtype); u in [−½, W − ½). For Mercator, v can lie
        outside [−½, H − ½) for directions outside the latitude crop.
    """
    _check_size(height, width)
    _check_options(projection, azimuth_direction)
    az, col = _pair(azimuth, colatitude)
    sign = -1.0 if azimuth_direction == "left" else 1.0
    u = width * torch.remainder((math.pi + sign * (az - yaw)) / (2 * math.pi), 1.0) - 0.5
    if projection == "equirectangular":
        v = height * col / math.pi - 0.5
    else:
        s = width / (2 * math.pi)
        y_top = math.pi * height / width if mercator_lat_top is None else _mercator_y_scalar(mercator_lat_top)
        lat = (math.pi / 2 - col).clamp(-math.pi / 2 + 1e-12, math.pi / 2 - 1e-12)
        v = s * (y_top - torch.asinh(torch.tan(lat))) - 0.5
    return u, v


def pixel_to_direction(
    u: Number,
    v: Number,
    height: int,
    width: int,
    projection: str = "equirectangular",
    yaw: float = 0.0,
    azimuth_direction: str = "left",
    mercator_lat_top: Optional[float] = None,
) -> Tuple[Tensor, Tensor]:
    """Inverse of :func:`direction_to_pixel`: (azimuth in [0, 2π), colatitude in [0, π]) of pixels (u, v)."""
    _check_size(height, width)
    _check_options(projection, azimuth_direction)
    uu, vv = _pair(u, v)
    if azimuth_direction == "left":
        az = yaw + math.pi - 2 * math.pi * (uu + 0.5) / width
    else:
        az = yaw - math.pi + 2 * math.pi * (uu + 0.5) / width
    az = torch.remainder(az, 2 * math.pi)
    if projection == "equirectangular":
        col = (math.pi * (vv + 0.5) / height).clamp(0.0, math.pi)
    else:
        s = width / (2 * math.pi)
        y_top = math.pi * height / width if mercator_lat_top is None else _mercator_y_scalar(mercator_lat_top)
        lat = torch.atan(torch.sinh(y_top - (vv + 0.5) / s))
        col = math.pi / 2 - lat
    return az, col


class SphereToImage(nn.Module):
    """Resample a (φ, θ) map (B, C, n_el, n_az) to a panorama (B, C, H, W) by inverse mapping.

    The input grid is the beamformer's: azimuths φ_k = φ₀ + k·2π/n_az (``azimuth_origin`` = φ₀),
    colatitude rows at cell centres (j + ½)·π/n_el. Every output pixel is mapped to its direction
    (:func:`pixel_to_direction`) and sampled bilinearly with wrap-around in azimuth (no seam at
    0/2π) and clamping in colatitude. Both projections are separable (azimuth from the column,
    colatitude from the row), so the bilinear weights are two small matrices built once as
    buffers in ``__init__``: ``row_weights`` (H, n_el) and ``col_weights_t`` (n_az, W), and the
    warp is ``row_weights @ map @ col_weights_t``.

    Args:
        height, width: output size H × W.
        projection: ``"equirectangular"`` or ``"mercator"``.
        yaw: azimuth ψ (radians) at the image centre.
        azimuth_direction: ``"left"`` (default, panorama convention) or ``"right"``.
        in_height, in_width: input grid n_el × n_az (default 64 × 128).
        azimuth_origin: φ₀ of the input grid (radians, default 0).
        mercator_lat_top: latitude of the top edge for Mercator (default centred on the equator).
        dtype: buffer dtype.

    Shape:
        - Input: (B, C, in_height, in_width).
        - Output: (B, C, height, width).

    With H, W = n_el, n_az, ``azimuth_direction="left"``, ψ = 0 and φ₀ = π/n_az the warp is an exact
    column reversal (AUDIO.md §7).
    """

    def __init__(
        self,
        height: int,
        width: int,
        projection: str = "equirectangular",
        yaw: float = 0.0,
        azimuth_direction: str = "left",
        in_height: int = 64,
        in_width: int = 128,
        azimuth_origin: float = 0.0,
        mercator_lat_top: Optional[float] = None,
        dtype: torch.dtype = torch.float32,
    ) -> None:
        super().__init__()
        _check_size(height, width)
        _check_options(projection, azimuth_direction)
        for name, val in (("in_height", in_height), ("in_width", in_width)):
            if isinstance(val, bool) or not isinstance(val, int) or val < 1:
                raise ValueError(f"{name}: expected a positive int, got {val!r}")
        for name, val in (("yaw", yaw), ("azimuth_origin", azimuth_origin)):
            if isinstance(val, bool) or not isinstance(val, (int, float)) or not math.isfinite(val):
                raise ValueError(f"{name}: expected a finite angle in radians, got {val!r}")
        self.height, self.width = height, width
        self.in_height, self.in_width = in_height, in_width
        self.projection = projection
        self.yaw = float(yaw)
        self.azimuth_direction = azimuth_direction
        self.azimuth_origin = float(azimuth_origin)
        self.mercator_lat_top = mercator_lat_top

        # Both projections are separable: a pixel's azimuth depends on u only, its colatitude on v
        # only. Bilinear sampling is then out = Wr · map · Wcᵀ with Wr (H, n_el) and Wc (W, n_az)
        # holding the two linear-interpolation weights of each row / column (2 non-zeros each).
        u = torch.arange(width, dtype=torch.float64)
        v = torch.arange(height, dtype=torch.float64)
        az, _ = pixel_to_direction(u, torch.zeros_like(u), height, width, projection, yaw, azimuth_direction, mercator_lat_top)
        _, col = pixel_to_direction(torch.zeros_like(v), v, height, width, projection, yaw, azimuth_direction, mercator_lat_top)
        c = torch.remainder((az - self.azimuth_origin) * (in_width / (2 * math.pi)), float(in_width))
        c0 = torch.floor(c)
        wc = c - c0
        c0 = c0.to(torch.int64) % in_width  # wrap-around in azimuth: no seam at 0/2π
        c1 = (c0 + 1) % in_width
        r = (col * (in_height / math.pi) - 0.5).clamp(0.0, float(in_height - 1))  # clamp in colatitude
        r0 = torch.floor(r)
        wr = r - r0
        r0 = r0.to(torch.int64)
        r1 = (r0 + 1).clamp(max=in_height - 1)
        col_w = torch.zeros(width, in_width, dtype=torch.float64)
        col_w.index_put_((torch.arange(width), c0), 1.0 - wc, accumulate=True)
        col_w.index_put_((torch.arange(width), c1), wc, accumulate=True)
        row_w = torch.zeros(height, in_height, dtype=torch.float64)
        row_w.index_put_((torch.arange(height), r0), 1.0 - wr, accumulate=True)
        row_w.index_put_((torch.arange(height), r1), wr, accumulate=True)
        register_fixed(self, "row_weights", row_w, dtype, persistent=True)  # (H, n_el)
        register_fixed(self, "col_weights_t", col_w.t().contiguous(), dtype, persistent=True)  # (n_az, W)

    @classmethod
    def for_beamformer(cls, beamformer: nn.Module, height: int, width: int, **kwargs) -> "SphereToImage":
        """A warp whose input grid (size and φ₀) is that of ``beamformer`` (an :class:`AudioBeamformer`)."""
        return cls(height, width, in_height=beamformer.n_el, in_width=beamformer.n_az,
                   azimuth_origin=beamformer.azimuth_origin, **kwargs)

    def extra_repr(self) -> str:
        return (f"{self.in_height}x{self.in_width} -> {self.height}x{self.width}, projection={self.projection!r}, "
                f"yaw={self.yaw:g}, azimuth_direction={self.azimuth_direction!r}, azimuth_origin={self.azimuth_origin:g}")

    def forward(self, x: Tensor) -> Tensor:
        if x.dim() != 4:
            raise ValueError("x: expected a map (B, C, n_el, n_az), got shape " + str(list(x.shape)))
        if x.shape[2] != self.in_height or x.shape[3] != self.in_width:
            raise ValueError(
                "x: expected a " + str(self.in_height) + " x " + str(self.in_width)
                + " (n_el x n_az) map, got " + str(x.shape[2]) + " x " + str(x.shape[3])
            )
        if not x.is_floating_point():
            raise TypeError("x: expected a floating-point map, got " + str(x.dtype))
        wr, wc = self.row_weights, self.col_weights_t
        if wr.dtype != x.dtype:
            wr, wc = wr.to(x.dtype), wc.to(x.dtype)
        return torch.matmul(wr, torch.matmul(x, wc))


# ---------------------------------------------------------------------- helpers
def _mercator_y_scalar(lat: float) -> float:
    if not isinstance(lat, (int, float)) or not (-math.pi / 2 < lat < math.pi / 2):
        raise ValueError(f"mercator_lat_top: expected a latitude in (-pi/2, pi/2) radians, got {lat!r}")
    return math.asinh(math.tan(lat))


def _check_size(height: int, width: int) -> None:
    for name, val in (("height", height), ("width", width)):
        if isinstance(val, bool) or not isinstance(val, int) or val < 1:
            raise ValueError(f"{name}: expected a positive int, got {val!r}")


def _check_options(projection: str, azimuth_direction: str) -> None:
    if projection not in PROJECTIONS:
        raise ValueError(f"projection: expected one of {PROJECTIONS}, got {projection!r}")
    if azimuth_direction not in DIRECTIONS:
        raise ValueError(f"azimuth_direction: expected one of {DIRECTIONS}, got {azimuth_direction!r}")


def _pair(a: Number, b: Number) -> Tuple[Tensor, Tensor]:
    ta = a if torch.is_tensor(a) else torch.as_tensor(a, dtype=torch.float64)
    tb = b if torch.is_tensor(b) else torch.as_tensor(b, dtype=torch.float64, device=ta.device)
    if not ta.is_floating_point():
        ta = ta.to(torch.float64)
    if not tb.is_floating_point():
        tb = tb.to(torch.float64)
    dtype = torch.promote_types(ta.dtype, tb.dtype)
    return torch.broadcast_tensors(ta.to(dtype), tb.to(dtype))
