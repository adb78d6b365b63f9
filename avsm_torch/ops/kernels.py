"""Kernel builders of the proto-object model: pure functions returning float64 numpy arrays.

Every kernel is built on the host in float64 exactly as ALGORITHM.md §3-§6 describes and is
cast once by the module that registers it as a buffer. All kernels are used in *correlation*
(``torch.nn.functional.conv2d``, no flip); rows run downward for Gabors and upward for von Mises.
"""
from __future__ import annotations

import math
from fractions import Fraction
from functools import lru_cache
from typing import Tuple

import numpy as np

__all__ = [
    "cs_sigmas",
    "dog_kernel",
    "zero_crossing_radius",
    "DEFAULT_R0",
    "gabor_kernel",
    "von_mises_kernel",
    "border_ownership_kernels",
]


def cs_sigmas(zero_cross_radius: float = 2.0, surround_ratio: float = 3.0) -> Tuple[float, float]:
    """Centre and surround sigmas of a DoG crossing zero at ``zero_cross_radius`` (§3.1)."""
    r, x = float(zero_cross_radius), float(surround_ratio)
    if r <= 0 or x <= 1:
        raise ValueError(
            f"zero_cross_radius, surround_ratio: expected r > 0 and ratio > 1, got {r} and {x}"
        )
    sigma_i = math.sqrt(r * r * (1.0 - 1.0 / (x * x)) / (4.0 * math.log(x)))
    return sigma_i, x * sigma_i


def _libm(fn, *args: np.ndarray) -> np.ndarray:
    """``fn`` (a :mod:`math` function) tap by tap, in float64.

    numpy's own ``exp``/``cos``/``sin``/``arctan2`` run vectorised code chosen by the CPU (AVX-512
    routines where the CPU has them, libm's elsewhere), which round some taps differently; kernels
    built through libm have the same bits on every machine (a last-bit change in a kernel flips
    the exact ties the reference cases are built from). Kernels have at most a few hundred taps,
    built once.
    """
    return np.frompyfunc(fn, len(args), 1)(*args).astype(np.float64)


@lru_cache(maxsize=None)
def _bessel_i0(x: float) -> float:
    """Modified Bessel function I₀(x), correctly rounded: its power series Σ_k ((x/2)^k / k!)² in
    exact rational arithmetic (x is a binary fraction) until the remaining terms fall below 2⁻⁸⁰
    of the sum. The same bits on every machine, unlike ``numpy.i0``, which calls numpy's
    CPU-dispatched ``exp``. A kernel's taps take a few dozen distinct values (cached)."""
    q = Fraction(x) ** 2 / 4
    term = Fraction(1)
    total = Fraction(1)
    k = 0
    # after k > q the terms shrink by at least q/k² < 1/2 per step, so the tail is below 2·term
    while k <= q or term * 2**80 > total:
        k += 1
        term = term * q / (k * k)
        total += term
    return float(total)


def _gauss(half: int, sigma: float) -> np.ndarray:
    ax = np.arange(-half, half + 1, dtype=np.float64)
    u, v = np.meshgrid(ax, ax, indexing="ij")
    return _libm(math.exp, -(u * u + v * v) / (2.0 * sigma * sigma)) / (2.0 * math.pi * sigma * sigma)


def dog_kernel(
    zero_cross_radius: float = 2.0, surround_ratio: float = 3.0, halfsize_factor: float = 3.0
) -> np.ndarray:
    """Zero-sum centre-surround kernel K_cs (§3.2): 19×19 for the defaults, centre 0.1748476."""
    sigma_i, sigma_o = cs_sigmas(zero_cross_radius, surround_ratio)
    a_c = int(math.ceil(halfsize_factor * sigma_i))
    a_s = int(math.ceil(halfsize_factor * sigma_o))
    k = -_gauss(a_s, sigma_o)
    k[a_s - a_c : a_s + a_c + 1, a_s - a_c : a_s + a_c + 1] += _gauss(a_c, sigma_i)
    return k - k.mean()


def zero_crossing_radius(kernel: np.ndarray) -> int:
    """R0: first offset d >= 1 along the centre row where the sign strictly flips (§3.4)."""
    c = kernel.shape[0] // 2
    row = kernel[c, c:]
    for d in range(1, row.shape[0]):
        if np.sign(row[d]) != 0 and np.sign(row[d]) == -np.sign(row[d - 1]):
            return d
    raise ValueError("kernel: the centre row never changes sign, so R0 is undefined")


#: R0 of the default DoG (:func:`dog_kernel` with its defaults): 2 pixels. A model derives its own
#: R0 from its ``cs`` parameters (ProtoObjectCore.r0); this is the default of the stages that take one.
DEFAULT_R0 = float(zero_crossing_radius(dog_kernel()))


def gabor_kernel(
    theta: float, wavelength: float, sigma: float, gamma: float, phase: str = "even", nstds: float = 2.0
) -> np.ndarray:
    """Mean-free Gabor of §4.1 (rows: y downward; the carrier runs along x·sinθ + y·cosθ).

    Args:
        theta: orientation in radians (0, π/4, π/2, 3π/4 in the model).
        wavelength: carrier wavelength λ in pixels.
        sigma: envelope std σ_x; σ_y = σ/γ.
        gamma: aspect ratio γ.
        phase: ``"even"`` (cosine) or ``"odd"`` (sine).
        nstds: window half-size in envelope stds.
    """
    if phase not in ("even", "odd"):
        raise ValueError(f"phase: expected 'even' or 'odd', got {phase!r}")
    sx, sy = float(sigma), float(sigma) / float(gamma)
    c, s = math.cos(math.pi / 2 - theta), math.sin(math.pi / 2 - theta)
    xmax = int(math.ceil(max(1.0, abs(nstds * sx * c), abs(nstds * sy * s))))
    ymax = int(math.ceil(max(1.0, abs(nstds * sx * s), abs(nstds * sy * c))))
    y, x = np.meshgrid(
        np.arange(-ymax, ymax + 1, dtype=np.float64), np.arange(-xmax, xmax + 1, dtype=np.float64), indexing="ij"
    )
    xi = x * c + y * s
    eta = -x * s + y * c
    env = _libm(math.exp, -0.5 * (xi * xi / (sx * sx) + eta * eta / (sy * sy))) / (2.0 * math.pi * sx * sy)
    carrier = _libm(math.cos if phase == "even" else math.sin, 2.0 * math.pi * xi / wavelength)
    g = env * carrier
    return g - g.mean()


def von_mises_kernel(beta: float, r0: float = DEFAULT_R0, kappa: float = DEFAULT_R0, halfsize: int = 6) -> np.ndarray:
    """Max-normalised von Mises side kernel V_β (§6.1), (2h+1)², rows running upward (dy = h - i)."""
    ax = np.arange(-halfsize, halfsize + 1, dtype=np.float64)
    dy, dx = np.meshgrid(-ax, ax, indexing="ij")
    rho = np.sqrt(dx * dx + dy * dy)
    phi = _libm(math.atan2, dy, dx)  # atan2(0, 0) = 0 at the centre, kept on purpose
    v = _libm(math.exp, kappa * _libm(math.cos, phi - beta)) / _libm(_bessel_i0, rho - r0)
    return v / v.max()


def border_ownership_kernels(
    orientations: Tuple[float, ...], r0: float = DEFAULT_R0, kappa: float = DEFAULT_R0, halfsize: int = 6
) -> Tuple[np.ndarray, np.ndarray]:
    """Side kernels K⁺_o = V_{θo+π/2} and K⁻_o = V_{θo+3π/2}, each (n_orient, 2h+1, 2h+1)."""
    kp = np.stack([von_mises_kernel(t + math.pi / 2, r0, kappa, halfsize) for t in orientations])
    km = np.stack([von_mises_kernel(t + 3 * math.pi / 2, r0, kappa, halfsize) for t in orientations])
    return kp, km


def pad_kernels(kernels: list) -> np.ndarray:
    """Stack odd-sized 2-D kernels into (n, Hmax, Wmax), centred, with zeros around.

    Correlating with a zero-padded kernel (and a correspondingly wider input padding) gives the
    same result as the original kernel, so kernels of several shapes can share one convolution.
    """
    hmax = max(k.shape[0] for k in kernels)
    wmax = max(k.shape[1] for k in kernels)
    out = np.zeros((len(kernels), hmax, wmax), dtype=np.float64)
    for i, k in enumerate(kernels):
        r0 = (hmax - k.shape[0]) // 2
        c0 = (wmax - k.shape[1]) // 2
        out[i, r0 : r0 + k.shape[0], c0 : c0 + k.shape[1]] = k
    return out
