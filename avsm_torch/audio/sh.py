"""Real spherical harmonics (ACN order) in torch, with normalisation conversions.

Conventions (AUDIO.md §2-§4): azimuth φ counter-clockwise from +x (front) towards
+y (left), colatitude θ from +z (zenith). Real SH without the Condon-Shortley phase,

    Y_nm(θ, φ) = N_n^|m| · P_n^|m|(cos θ) · {cos(mφ) m > 0; 1 m = 0; sin(|m|φ) m < 0},

channel index ACN = n² + n + m. Normalisations:

* ``"sn3d"`` (Schmidt semi-normalised, ambiX): N = √[(2 − δ_m0)(n − |m|)!/(n + |m|)!], Y₀₀ = 1;
* ``"n3d"``: SN3D · √(2n + 1), ∫ Y² dΩ = 4π;
* ``"orthonormal"``: N3D / √(4π), ∫ Y² dΩ = 1 (acoustics textbooks).

FuMa (B-format, first order only here) is W X Y Z with W at −3 dB.

The associated Legendre functions are evaluated by the Schmidt-normalised three-term
recurrence, which is stable to high orders (no factorials are formed).
"""
from __future__ import annotations

import math
from typing import Tuple

import torch
from torch import Tensor

__all__ = [
    "NORMALIZATIONS",
    "num_channels",
    "order_from_channels",
    "acn_index",
    "acn_to_degree_order",
    "sh_degrees",
    "real_sh",
    "sh_azimuth_factors",
    "sh_colatitude_factors",
    "legendre",
    "normalization_factors",
    "convert_normalization",
    "fuma_to_ambix",
    "ambix_to_fuma",
]

NORMALIZATIONS = ("sn3d", "n3d", "orthonormal")


def num_channels(order: int) -> int:
    """Number of SH channels (N + 1)² of order ``order``."""
    _check_order(order)
    return (order + 1) ** 2


def order_from_channels(channels: int) -> int:
    """SH order N with (N + 1)² == ``channels``; ``ValueError`` if ``channels`` is not a square."""
    if isinstance(channels, bool) or not isinstance(channels, int) or channels < 1:
        raise ValueError(f"channels: expected a positive int, got {channels!r}")
    n = math.isqrt(channels)
    if n * n != channels:
        raise ValueError(f"channels: expected (N+1)^2 channels (1, 4, 9, 16, ...), got {channels}")
    return n - 1


def acn_index(n: int, m: int) -> int:
    """ACN channel index n² + n + m of degree n, order m (|m| ≤ n)."""
    if n < 0 or abs(m) > n:
        raise ValueError(f"(n, m): expected n >= 0 and |m| <= n, got ({n}, {m})")
    return n * n + n + m


def acn_to_degree_order(acn: int) -> Tuple[int, int]:
    """Inverse of :func:`acn_index`: n = ⌊√acn⌋, m = acn − n² − n."""
    if acn < 0:
        raise ValueError(f"acn: expected a non-negative int, got {acn}")
    n = math.isqrt(acn)
    return n, acn - n * n - n


def sh_degrees(order: int, device: torch.device | None = None) -> Tensor:
    """Degree n of every ACN channel, shape ((N+1)²,), int64."""
    _check_order(order)
    return torch.tensor([math.isqrt(a) for a in range((order + 1) ** 2)], dtype=torch.int64, device=device)


def real_sh(order: int, azimuth: Tensor, colatitude: Tensor, normalization: str = "sn3d") -> Tensor:
    """Real spherical harmonics of all orders up to ``order`` in ACN order.

    Args:
        order: maximum order N ≥ 0.
        azimuth: azimuths φ in radians, any shape.
        colatitude: colatitudes θ in radians, broadcastable with ``azimuth``.
        normalization: ``"sn3d"`` (ambiX, default), ``"n3d"`` or ``"orthonormal"``.

    Returns:
        Tensor of shape ``broadcast(azimuth, colatitude).shape + ((N+1)²,)`` in the dtype of the
        inputs (float64 recommended when building fixed weights).
    """
    _check_order(order)
    _check_normalization(normalization)
    azimuth, colatitude = _as_float_pair(azimuth, colatitude)
    azimuth, colatitude = torch.broadcast_tensors(azimuth, colatitude)
    return sh_colatitude_factors(order, colatitude, normalization) * sh_azimuth_factors(order, azimuth)


def sh_azimuth_factors(order: int, azimuth: Tensor) -> Tensor:
    """Azimuth part of every ACN channel: cos(mφ) (m > 0), 1 (m = 0), sin(|m|φ) (m < 0); shape ``azimuth.shape + ((N+1)²,)``."""
    _check_order(order)
    if not torch.is_tensor(azimuth):
        azimuth = torch.as_tensor(azimuth, dtype=torch.float64)
    signed = torch.tensor([a - math.isqrt(a) ** 2 - math.isqrt(a) for a in range((order + 1) ** 2)], device=azimuth.device)
    arg = azimuth[..., None] * signed.abs().to(azimuth.dtype)
    return torch.where(signed < 0, torch.sin(arg), torch.cos(arg))


def sh_colatitude_factors(order: int, colatitude: Tensor, normalization: str = "sn3d") -> Tensor:
    """Colatitude part N_n^|m| P_n^|m|(cos θ) of every ACN channel (so that Y = this × :func:`sh_azimuth_factors`).

    Shape ``colatitude.shape + ((N+1)²,)``. No Condon-Shortley phase.
    """
    _check_order(order)
    _check_normalization(normalization)
    if not torch.is_tensor(colatitude):
        colatitude = torch.as_tensor(colatitude, dtype=torch.float64)
    if not colatitude.is_floating_point():
        raise TypeError(f"colatitude: expected a floating-point tensor, got {colatitude.dtype}")
    x = torch.cos(colatitude)
    s = torch.sin(colatitude)
    # q[n][m] = sqrt((n-m)!/(n+m)!) P_n^m(x) (Schmidt without the 2-δ factor), three-term recurrence.
    q = [[x for _ in range(n + 1)] for n in range(order + 1)]
    q[0][0] = torch.ones_like(x)
    for m in range(1, order + 1):
        q[m][m] = q[m - 1][m - 1] * s * math.sqrt((2 * m - 1) / (2 * m))
    for m in range(0, order):
        q[m + 1][m] = x * q[m][m] * math.sqrt(2 * m + 1)
        for n in range(m + 2, order + 1):
            a = (2 * n - 1) / math.sqrt((n - m) * (n + m))
            b = math.sqrt((n + m - 1) * (n - m - 1) / ((n - m) * (n + m)))
            q[n][m] = a * x * q[n - 1][m] - b * q[n - 2][m]
    out = []
    for n in range(order + 1):
        scale = _norm_scale(n, normalization)
        for m in range(-n, n + 1):
            out.append(q[n][abs(m)] * (scale if m == 0 else math.sqrt(2.0) * scale))
    return torch.stack(out, dim=-1)


def legendre(n_max: int, x: Tensor) -> Tensor:
    """Legendre polynomials P_0..P_{n_max} at ``x``; shape ``x.shape + (n_max + 1,)``."""
    _check_order(n_max)
    if not torch.is_tensor(x):
        x = torch.as_tensor(x, dtype=torch.float64)
    out = [torch.ones_like(x)]
    if n_max >= 1:
        out.append(x.clone())
    for n in range(2, n_max + 1):
        out.append(((2 * n - 1) * x * out[n - 1] - (n - 1) * out[n - 2]) / n)
    return torch.stack(out, dim=-1)


def normalization_factors(order: int, source: str, target: str, dtype: torch.dtype = torch.float64) -> Tensor:
    """Per-channel factors g ((N+1)²,) such that ``Y_target = g · Y_source``."""
    _check_order(order)
    _check_normalization(source, "source")
    _check_normalization(target, "target")
    g = [_norm_scale(math.isqrt(a), target) / _norm_scale(math.isqrt(a), source) for a in range((order + 1) ** 2)]
    return torch.tensor(g, dtype=dtype)


def convert_normalization(x: Tensor, source: str, target: str, dim: int = -2) -> Tensor:
    """Convert SH signals ``x`` (channels along ``dim``) between normalisations.

    SH *signals* (ambisonic channels) scale like the SH themselves: a plane wave encoded as
    x = Y_source(Ω)·s becomes Y_target(Ω)·s.
    """
    if not torch.is_tensor(x):
        raise TypeError(f"x: expected a Tensor, got {type(x).__name__}")
    order = order_from_channels(x.shape[dim])
    g = normalization_factors(order, source, target).to(device=x.device, dtype=x.dtype if x.is_floating_point() else torch.float64)
    shape = [1] * x.dim()
    shape[dim] = g.numel()
    return x * g.reshape(shape)


def fuma_to_ambix(x: Tensor, dim: int = -2) -> Tensor:
    """First-order FuMa (W X Y Z, W at −3 dB) → ambiX (ACN W Y Z X, SN3D); channels along ``dim``."""
    _check_foa(x, dim)
    w, xx, y, z = x.unbind(dim)
    return torch.stack([w * math.sqrt(2.0), y, z, xx], dim=dim)


def ambix_to_fuma(x: Tensor, dim: int = -2) -> Tensor:
    """First-order ambiX (ACN W Y Z X, SN3D) → FuMa (W X Y Z, W at −3 dB); channels along ``dim``."""
    _check_foa(x, dim)
    w, y, z, xx = x.unbind(dim)
    return torch.stack([w / math.sqrt(2.0), xx, y, z], dim=dim)


# ----------------------------------------------------------------------------------------------
def _norm_scale(n: int, normalization: str) -> float:
    if normalization == "sn3d":
        return 1.0
    if normalization == "n3d":
        return math.sqrt(2 * n + 1)
    return math.sqrt((2 * n + 1) / (4 * math.pi))


def _check_order(order: int) -> None:
    if isinstance(order, bool) or not isinstance(order, int) or order < 0:
        raise ValueError(f"order: expected a non-negative int, got {order!r}")


def _check_normalization(normalization: str, name: str = "normalization") -> None:
    if normalization not in NORMALIZATIONS:
        raise ValueError(f"{name}: expected one of {NORMALIZATIONS}, got {normalization!r}")


def _as_float_pair(azimuth: Tensor, colatitude: Tensor) -> Tuple[Tensor, Tensor]:
    if not torch.is_tensor(azimuth):
        azimuth = torch.as_tensor(azimuth, dtype=torch.float64)
    if not torch.is_tensor(colatitude):
        colatitude = torch.as_tensor(colatitude, dtype=torch.float64, device=azimuth.device)
    if not azimuth.is_floating_point():
        raise TypeError(f"azimuth: expected a floating-point tensor, got {azimuth.dtype}")
    if not colatitude.is_floating_point():
        raise TypeError(f"colatitude: expected a floating-point tensor, got {colatitude.dtype}")
    dtype = torch.promote_types(azimuth.dtype, colatitude.dtype)
    return azimuth.to(dtype), colatitude.to(dtype)


def _check_foa(x: Tensor, dim: int) -> None:
    if not torch.is_tensor(x):
        raise TypeError(f"x: expected a Tensor, got {type(x).__name__}")
    if x.shape[dim] != 4:
        raise ValueError(f"x: FuMa <-> ambiX conversion is first order only: expected 4 channels along dim {dim}, got {x.shape[dim]}")
