"""Spherical microphone array → ambiX (ACN/SN3D) encoder.

Per frame of T samples and per DFT bin in the band (AUDIO.md §5):

1. X_q(k) = rfft of each capsule signal (T points, no window);
2. p_nm(k) = Y⁺ X(k), Y (M × (N+1)²) the orthonormal real SH matrix at the capsules and Y⁺ its
   least-squares pseudo-inverse;
3. a_nm(k) = d_n(k) p_nm(k) with the regularised radial filter d_n ≈ 1/b_n (soft-limit or
   Tikhonov, cap ``max_gain_db``, see :mod:`avsm_torch.audio.radial`);
4. SN3D scaling √(4π)/√(2n+1) and inverse rfft of the band bins only.

A unit plane wave from Ω_s therefore comes out as Y^{SN3D}(Ω_s)·s(t), band-limited to the band,
i.e. the output is interchangeable with ambiX audio and can be fed to :class:`AudioBeamformer`.
:meth:`SphericalArrayEncoder.band_spectrum` returns the band bins before step 4 for the fused path
``AudioBeamformer.covariance_from_spectrum`` (same map, two DFTs fewer).

The radial filter is tabulated once (scipy, at construction) on a 1 Hz grid anchored at 0 Hz
over the band, and linearly interpolated at the bin frequencies k·fs/T of each frame length T:
for 4410-sample frames at 44.1 kHz the bins (10 Hz apart) fall on the table exactly; elsewhere
the relative interpolation error is below 1e-6. The DFT treats each frame as periodic (exact
for periodic test signals; recorded frames see a small circular wrap of the radial filters'
impulse responses, as in any block-wise frequency-domain encoder).
"""
from __future__ import annotations

import math
from typing import Tuple

import torch
from torch import Tensor, nn

from ..precision import register_fixed
from ..ops.tracing import is_tracing
from .arrays import ArrayGeometry
from .radial import RADIAL_FILTERS, wavenumber_radius
from .radial import radial_filter as _radial_filter

__all__ = ["SphericalArrayEncoder", "band_bins"]


def band_bins(num_samples: int, fs: float, f_lo: float, f_hi: float) -> Tuple[int, int]:
    """First and last rfft bin k with f_lo ≤ k·fs/T ≤ f_hi for frames of ``num_samples`` samples.

    Raises ``ValueError`` (naming ``x``) when the frame is too short for the band, i.e. shorter
    than one period of f_lo (T < fs/f_lo: the lowest band frequency is not resolved).
    """
    t = num_samples
    if t * f_lo < fs * (1.0 - 1e-9):
        need = int(math.ceil(fs / f_lo - 1e-9))
        raise ValueError(
            "x: frame of " + str(t) + " samples is too short for the band " + str(f_lo) + "-" + str(f_hi)
            + " Hz at fs=" + str(fs) + " Hz (need at least " + str(need) + " samples, one period of the lowest band frequency)"
        )
    k_lo = int(math.ceil(f_lo * t / fs - 1e-9))
    k_hi = int(math.floor(f_hi * t / fs + 1e-9))
    k_hi = min(k_hi, (t - 1) // 2)  # strictly below Nyquist
    if k_hi < k_lo:
        raise ValueError("x: frame of " + str(t) + " samples has no DFT bin in the band " + str(f_lo) + "-" + str(f_hi) + " Hz")
    return k_lo, k_hi


def _check_band(band: Tuple[float, float], fs: float) -> Tuple[float, float]:
    if not isinstance(band, (tuple, list)) or len(band) != 2:
        raise ValueError(f"band: expected (f_lo, f_hi) in Hz, got {band!r}")
    f_lo, f_hi = float(band[0]), float(band[1])
    if not (0.0 < f_lo < f_hi < fs / 2.0):
        raise ValueError(f"band: expected 0 < f_lo < f_hi < fs/2 = {fs / 2:g} Hz, got ({f_lo:g}, {f_hi:g})")
    return f_lo, f_hi


def _check_fs(fs: float) -> float:
    if isinstance(fs, bool) or not isinstance(fs, (int, float)) or not math.isfinite(fs) or fs <= 0:
        raise ValueError(f"fs: expected a positive sample rate in Hz, got {fs!r}")
    return float(fs)


class SphericalArrayEncoder(nn.Module):
    """Microphone frames (B, M, T) → ambiX SH frames (B, (N+1)², T), ACN/SN3D, band-limited.

    Args:
        geometry: the array (:class:`ArrayGeometry`); needs M ≥ (N + 1)² capsules.
        order: SH order N.
        fs: sample rate in Hz.
        band: (f_lo, f_hi) in Hz kept in the output (default the seed's 300-6500 Hz).
        radial_filter: ``"softlimit"`` (default, Bernschütz) or ``"tikhonov"``.
        max_gain_db: cap on |d_n| in dB (absolute, b_n including 4π; default 20 dB as in the
            project's reference data).
        c: speed of sound in m/s.
        table_step_hz: frequency step of the radial-filter table.
        dtype: dtype of the buffers (float32 default; float64 inputs use float64 copies).

    Shape:
        - Input: (B, M, T), real, T ≥ fs / f_lo.
        - Output: (B, (N+1)², T), same dtype as the input.
    """

    def __init__(
        self,
        geometry: ArrayGeometry,
        order: int,
        fs: float,
        band: Tuple[float, float] = (300.0, 6500.0),
        radial_filter: str = "softlimit",
        max_gain_db: float = 20.0,
        c: float = 343.0,
        table_step_hz: float = 1.0,
        dtype: torch.dtype = torch.float32,
    ) -> None:
        super().__init__()
        if not isinstance(geometry, ArrayGeometry):
            raise TypeError(f"geometry: expected an ArrayGeometry, got {type(geometry).__name__}")
        if isinstance(order, bool) or not isinstance(order, int) or order < 0:
            raise ValueError(f"order: expected a non-negative int, got {order!r}")
        channels = (order + 1) ** 2
        if geometry.num_mics < channels:
            raise ValueError(
                f"order: {geometry.num_mics} microphones support SH order <= {geometry.max_order} "
                f"(need M >= (N+1)^2 = {channels}), got order {order}"
            )
        fs = _check_fs(fs)
        f_lo, f_hi = _check_band(band, fs)
        if radial_filter not in RADIAL_FILTERS:
            raise ValueError(f"radial_filter: expected one of {RADIAL_FILTERS}, got {radial_filter!r}")
        if not (isinstance(c, (int, float)) and c > 0):
            raise ValueError(f"c: expected a positive speed of sound in m/s, got {c!r}")
        if not (isinstance(table_step_hz, (int, float)) and 0 < table_step_hz <= f_lo):
            raise ValueError(f"table_step_hz: expected a step in (0, f_lo] Hz, got {table_step_hz!r}")

        self.order = order
        self.fs = fs
        self.f_lo = f_lo
        self.f_hi = f_hi
        self.num_mics = geometry.num_mics
        self.table_step = float(table_step_hz)
        self.geometry = geometry
        self.radial_filter_kind = radial_filter
        self.max_gain_db = float(max_gain_db)
        self.c = float(c)

        y = geometry.sh_matrix(order, "orthonormal")  # (M, C) float64
        pinv = torch.linalg.pinv(y)  # (C, M)
        self.condition_number = float(torch.linalg.cond(y))

        i0 = max(int(math.floor(f_lo / self.table_step)), 1)
        i1 = int(math.ceil(f_hi / self.table_step))
        self.table_start = i0
        freqs = torch.arange(i0, i1 + 1, dtype=torch.float64) * self.table_step
        kr = wavenumber_radius(freqs.numpy(), geometry.radius, self.c)
        d = _radial_filter(order, kr, geometry.sphere, max_gain_db, radial_filter)  # (N+1, F) complex128
        degree = torch.tensor([math.isqrt(a) for a in range(channels)], dtype=torch.int64)
        sn3d = torch.sqrt(4.0 * math.pi / (2.0 * degree.to(torch.float64) + 1.0))
        d = d[degree] * sn3d[:, None]  # (C, F): radial filter and orthonormal -> SN3D in one
        register_fixed(self, "pinv", pinv, dtype, persistent=True)
        register_fixed(self, "radial_table", torch.stack([d.real, d.imag], dim=0), dtype, persistent=True)  # (2, C, F)

    def extra_repr(self) -> str:
        return (f"order={self.order}, fs={self.fs:g}, mics={self.num_mics}, band=({self.f_lo:g}, {self.f_hi:g}), "
                f"radial_filter={self.radial_filter_kind!r}, max_gain_db={self.max_gain_db:g}")

    def radial_response(self, num_samples: int) -> Tuple[int, Tensor]:
        """First band bin and the per-channel filter (C, K) complex for frames of ``num_samples``."""
        k_lo, k_hi = band_bins(num_samples, self.fs, self.f_lo, self.f_hi)
        k = torch.arange(k_lo, k_hi + 1, dtype=torch.float64, device=self.radial_table.device)
        pos = k * (self.fs / (num_samples * self.table_step)) - float(self.table_start)
        n_tab = self.radial_table.shape[-1]
        i = torch.floor(pos).clamp(0, n_tab - 2)
        w = (pos - i).clamp(0.0, 1.0).to(self.radial_table.dtype)
        i = i.to(torch.int64)
        lo = self.radial_table.index_select(2, i)
        hi = self.radial_table.index_select(2, i + 1)
        tab = lo + (hi - lo) * w
        return k_lo, torch.complex(tab[0], tab[1])

    @torch.jit.export
    def band_spectrum(self, x: Tensor) -> Tuple[Tensor, int]:
        """The encoder's output before its inverse DFT: (a (B, C, K) complex, first band bin k_lo), the
        rfft bins k_lo .. k_lo + K − 1 of the ambiX frames (all other bins are zero).

        ``AudioBeamformer.covariance_from_spectrum(*enc.band_spectrum(x), T)`` gives the same map
        as ``bf(enc(x))`` without the inverse/forward DFT pair.
        """
        if x.dim() != 3:
            raise ValueError("x: expected microphone frames (B, M, T), got shape " + str(list(x.shape)))
        if not x.is_floating_point():
            raise TypeError("x: expected a real floating-point tensor, got " + str(x.dtype))
        if x.shape[1] != self.num_mics:
            raise ValueError("x: expected " + str(self.num_mics) + " microphone channels (dim 1), got " + str(x.shape[1]))
        if not is_tracing() and not bool(torch.isfinite(x.sum(-1)).all()):  # one reduction pass; NaN/inf propagate through the sum
            raise ValueError("x: contains NaN or inf (or values so large that they overflow)")
        b, m, t = x.shape
        k_lo, d = self.radial_response(t)
        kk = d.shape[-1]
        pinv = self.pinv
        if pinv.dtype != x.dtype:
            pinv = pinv.to(x.dtype)
            d = d.to(torch.complex128 if x.dtype == torch.float64 else torch.complex64)
        spec = torch.fft.rfft(x, dim=-1)[:, :, k_lo:k_lo + kk]  # (B, M, K)
        ri = torch.view_as_real(spec).reshape(b, m, kk * 2)
        p = torch.matmul(pinv, ri).reshape(b, -1, kk, 2)  # (B, C, K, 2): least-squares SHT per bin
        return torch.view_as_complex(p.contiguous()) * d, k_lo  # radial filter and SN3D scaling

    def forward(self, x: Tensor) -> Tensor:
        a, k_lo = self.band_spectrum(x)
        t = x.shape[-1]
        full = torch.nn.functional.pad(a, (k_lo, t // 2 + 1 - k_lo - a.shape[-1]))  # zero outside the band
        return torch.fft.irfft(full, n=t, dim=-1)
