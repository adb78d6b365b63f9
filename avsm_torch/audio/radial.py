"""Mode strength b_n(kr) of spherical arrays and regularised radial (equalisation) filters.

Time convention (AUDIO.md §5): X(f) = Σ_t x(t) e^{−i2πft}; a plane wave from direction u has
spectrum S(f)·e^{+ik r·u}; outgoing waves use h_n = h_n^{(2)} = j_n − i·y_n. The pressure of a
unit plane wave from Ω_s on a sphere of radius a is

    p(Ω, k) = Σ_n b_n(ka) Σ_m Y_nm(Ω) Y_nm(Ω_s)      (orthonormal real SH)

with ``open``: b_n = 4π iⁿ j_n(ka) and ``rigid``: b_n = 4π iⁿ [j_n − j_n' h_n / h_n']
= 4π i^{n−1} / ((ka)² h_n'(ka)) (the Wronskian form used here: no cancellation, no zeros).

The radial filter d_n ≈ 1/b_n turns the SH coefficients of the sphere pressure into
plane-wave (ambisonic) coefficients. Its gain cap ``max_gain_db`` is **absolute** on |d_n| with
b_n as defined above (including 4π): 1/|b_0| ≈ −22 dB at low frequency, so a 20 dB cap allows
≈ 42 dB above the order-0 gain (the convention of sound-field-analysis and of the project's
reference data).

scipy is used here, at construction time only; the results are returned as torch tensors.
"""
from __future__ import annotations

import math

import numpy as np
import torch
from scipy import special
from torch import Tensor

__all__ = ["SPHERES", "RADIAL_FILTERS", "mode_strength", "radial_filter", "wavenumber_radius"]

SPHERES = ("rigid", "open")
RADIAL_FILTERS = ("softlimit", "tikhonov")


def wavenumber_radius(freqs_hz, radius: float, c: float = 343.0) -> np.ndarray:
    """ka = 2π f a / c as a float64 numpy array."""
    return 2.0 * math.pi * np.asarray(freqs_hz, dtype=np.float64) * float(radius) / float(c)


def mode_strength(order: int, kr, sphere: str = "rigid") -> Tensor:
    """Mode strength b_n(kr) for n = 0..order.

    Args:
        order: maximum order N ≥ 0.
        kr: wavenumber × radius, array-like or tensor of shape (K,), all > 0 (any value ≥ 0 for ``open``).
        sphere: ``"rigid"`` or ``"open"``.

    Returns:
        complex128 tensor of shape (N + 1, K), including the 4π factor.
    """
    if isinstance(order, bool) or not isinstance(order, int) or order < 0:
        raise ValueError(f"order: expected a non-negative int, got {order!r}")
    if sphere not in SPHERES:
        raise ValueError(f"sphere: expected one of {SPHERES}, got {sphere!r}")
    x = _as_kr(kr)
    if sphere == "rigid" and np.any(x <= 0):
        raise ValueError("kr: the rigid-sphere mode strength needs kr > 0 everywhere, got a value <= 0")
    n = np.arange(order + 1)[:, None]
    if sphere == "open":
        b = 4.0 * np.pi * (1j ** n) * special.spherical_jn(n, x[None, :])
    else:
        dh = special.spherical_jn(n, x[None, :], derivative=True) - 1j * special.spherical_yn(n, x[None, :], derivative=True)
        b = 4.0 * np.pi * (1j ** (n - 1)) / (x[None, :] ** 2 * dh)
    return torch.from_numpy(np.ascontiguousarray(b.astype(np.complex128)))


def radial_filter(order: int, kr, sphere: str = "rigid", max_gain_db: float = 20.0, kind: str = "softlimit") -> Tensor:
    """Regularised radial filter d_n(kr) ≈ 1/b_n(kr) with |d_n| ≤ 10^(max_gain_db/20).

    Args:
        order: maximum order N.
        kr: wavenumber × radius, shape (K,).
        sphere: ``"rigid"`` or ``"open"``.
        max_gain_db: cap A (dB, absolute on |d_n|, see the module docstring).
        kind: ``"softlimit"`` (Bernschütz: d = (2A/π)·atan(π/(2A|b|))·|b|/b, equals 1/b where
            |b| ≫ 1/A and saturates smoothly at A) or ``"tikhonov"`` (d = conj(b)/(|b|² + β²),
            β = 1/(2A) so that the maximum gain 1/(2β) is A).

    Returns:
        complex128 tensor (N + 1, K).
    """
    if kind not in RADIAL_FILTERS:
        raise ValueError(f"kind: expected one of {RADIAL_FILTERS}, got {kind!r}")
    if isinstance(max_gain_db, bool) or not isinstance(max_gain_db, (int, float)) or not math.isfinite(max_gain_db):
        raise ValueError(f"max_gain_db: expected a finite number, got {max_gain_db!r}")
    b = mode_strength(order, kr, sphere).numpy()
    amp = 10.0 ** (float(max_gain_db) / 20.0)
    mag = np.abs(b)
    if kind == "softlimit":
        with np.errstate(divide="ignore", invalid="ignore"):
            d = (2.0 * amp / np.pi) * np.arctan(np.pi / (2.0 * amp * mag)) * (np.conj(b) / mag)
        d = np.where(mag > 0, d, amp + 0j)  # exact zeros of j_n (open sphere): saturate at the cap
    else:
        beta = 1.0 / (2.0 * amp)
        d = np.conj(b) / (mag ** 2 + beta ** 2)
    return torch.from_numpy(np.ascontiguousarray(d.astype(np.complex128)))


def _as_kr(kr) -> np.ndarray:
    if torch.is_tensor(kr):
        kr = kr.detach().cpu().double().numpy()
    x = np.asarray(kr, dtype=np.float64).reshape(-1)
    if not np.all(np.isfinite(x)) or np.any(x < 0):
        raise ValueError("kr: expected finite values >= 0")
    return x
