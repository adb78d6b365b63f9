"""Spherical-harmonics beamforming (SHB): steered response power map over a frequency band.

For SH frames a_nm(t) (ambiX ACN/SN3D by default) and frequency-independent modal weights w_n,
the beam towards Ω is y(Ω, k) = Σ_n w_n Σ_m Y_nm(Ω) a_nm(k) (orthonormal SH, AUDIO.md §6) and

    SRP(Ω) = (2/T²) Σ_{k in band} |y(Ω, k)|² = v(Ω)ᵀ R v(Ω),   R = (2/T²) Σ_k Re(a(k) a(k)ᴴ),

the mean square of the band-limited beam signal over the frame. The band covariance R is formed
once per frame ((N+1)² × (N+1)², real) and the quadratic form is evaluated for all grid
directions at once as matrix products — exact, and ~10× cheaper than per-bin steering.

All beams have unit gain towards the look direction (Σ_n w_n (2n+1)/(4π) = 1), so a single plane
wave of mean square σ² peaks at ≈ σ² (exactly σ² for ideal SH input and the look direction on
the source).

Grid (AUDIO.md §1): azimuths φ_k = φ₀ + k·2π/n_az (φ₀ = 0 as in the paper, or π/n_az for pixel
centres), colatitudes at cell centres θ_j = (j + ½)·π/n_el; map rows are colatitudes (north pole
first), columns azimuths (increasing with the column index). See :meth:`AudioBeamformer.grid_metadata`.
"""
from __future__ import annotations

import math
from typing import Dict, Optional, Tuple, Union

import numpy as np
import torch
from torch import Tensor, nn

from ..precision import register_fixed
from ..ops.dft import band_dft
from ..ops.tracing import is_tracing, portable_ops
from .encoder import _check_band, _check_fs, band_bins
from .sh import NORMALIZATIONS, legendre, normalization_factors, sh_colatitude_factors

__all__ = ["AudioBeamformer", "BEAMS", "modal_weights", "beam_pattern"]

BEAMS = ("pwd", "maxre", "cardioid")
OUTPUTS = ("power", "db")


def modal_weights(order: int, beam: str = "pwd") -> Tensor:
    """Modal weights w_n (N + 1,) float64 with unit look-direction gain Σ w_n (2n+1)/(4π) = 1.

    * ``"pwd"``: plane-wave decomposition (hypercardioid, maximum directivity), w_n = 4π/(N+1)²;
    * ``"maxre"``: w_n ∝ P_n(r_E), r_E the largest root of P_{N+1} (exact max-rE);
    * ``"cardioid"``: in-phase, w_n ∝ (N!)² / ((N+n+1)! (N−n)!), no sidelobes.
    """
    if isinstance(order, bool) or not isinstance(order, int) or order < 0:
        raise ValueError(f"order: expected a non-negative int, got {order!r}")
    if beam not in BEAMS:
        raise ValueError(f"beam: expected one of {BEAMS}, got {beam!r}")
    n = torch.arange(order + 1, dtype=torch.float64)
    if beam == "pwd":
        w = torch.ones(order + 1, dtype=torch.float64)
    elif beam == "maxre":
        coeffs = np.zeros(order + 2)
        coeffs[-1] = 1.0
        r_e = float(np.max(np.polynomial.legendre.legroots(coeffs).real)) if order >= 0 else 1.0
        w = legendre(order, torch.tensor(r_e, dtype=torch.float64))
    else:
        w = torch.tensor(
            [math.exp(2 * math.lgamma(order + 1) - math.lgamma(order + k + 2) - math.lgamma(order - k + 1)) for k in range(order + 1)],
            dtype=torch.float64,
        )
    return w / (w * (2 * n + 1) / (4 * math.pi)).sum()


def beam_pattern(order: int, beam: str, gamma: Tensor) -> Tensor:
    """Ideal beam amplitude Σ_n w_n (2n+1)/(4π) P_n(cos γ) at angles ``gamma`` (radians) from the look direction."""
    w = modal_weights(order, beam)
    gamma = torch.as_tensor(gamma, dtype=torch.float64)
    n = torch.arange(order + 1, dtype=torch.float64)
    return (legendre(order, torch.cos(gamma)) * (w * (2 * n + 1) / (4 * math.pi))).sum(-1)


class AudioBeamformer(nn.Module):
    """SH frames (B, (N+1)², T) → steered-response-power map (B, 1, n_el, n_az).

    Args:
        order: SH order N of the input.
        fs: sample rate in Hz.
        n_az: number of azimuth columns (default 128, step 2π/128).
        n_el: number of colatitude rows (default 64, cell centres).
        band: (f_lo, f_hi) in Hz (default 300-6500; with T = 4410 at 44.1 kHz: bins 30..650).
        beam: ``"pwd"`` (default), ``"maxre"`` or ``"cardioid"``.
        output: ``"power"`` (linear mean square, default) or ``"db"`` (10·log10, floored).
        db_floor: floor in dB for ``output="db"`` (power below 10^(db_floor/10) is clamped).
        azimuth_origin: φ₀ in radians, azimuth of column 0 (0 default; π/n_az for pixel centres).
        window: ``None`` (default, no window: exact levels for periodic frames) or ``"hann"``
            (periodic Hann taper before the DFT to reduce leakage of non-periodic recordings;
            the map is divided by the window's mean square 3/8 so stationary levels are kept).
        normalization: SH normalisation of the input: ``"sn3d"`` (ambiX, default), ``"n3d"``
            or ``"orthonormal"``.
        dtype: buffer dtype (float32 default; float64 inputs use float64 copies).

    Buffers:
        azimuths (n_az,), colatitudes (n_el,), modal_weights (N+1,), and the factors of the
        steering vectors (row_factors, projection, trig_select, trig); :meth:`steering` gives the dense form.

    Shape:
        - Input: (B, (N+1)², T), real, T ≥ fs / f_lo (error otherwise).
        - Output: (B, 1, n_el, n_az), same dtype as the input.
    """

    def __init__(
        self,
        order: int,
        fs: float,
        n_az: int = 128,
        n_el: int = 64,
        band: Tuple[float, float] = (300.0, 6500.0),
        beam: str = "pwd",
        output: str = "power",
        db_floor: float = -120.0,
        azimuth_origin: float = 0.0,
        window: Optional[str] = None,
        normalization: str = "sn3d",
        dtype: torch.dtype = torch.float32,
    ) -> None:
        super().__init__()
        if isinstance(order, bool) or not isinstance(order, int) or order < 0:
            raise ValueError(f"order: expected a non-negative int, got {order!r}")
        fs = _check_fs(fs)
        f_lo, f_hi = _check_band(band, fs)
        for name, val in (("n_az", n_az), ("n_el", n_el)):
            if isinstance(val, bool) or not isinstance(val, int) or val < 1:
                raise ValueError(f"{name}: expected a positive int, got {val!r}")
        if beam not in BEAMS:
            raise ValueError(f"beam: expected one of {BEAMS}, got {beam!r}")
        if output not in OUTPUTS:
            raise ValueError(f"output: expected one of {OUTPUTS}, got {output!r}")
        if not isinstance(db_floor, (int, float)) or not math.isfinite(db_floor):
            raise ValueError(f"db_floor: expected a finite number of dB, got {db_floor!r}")
        if not isinstance(azimuth_origin, (int, float)) or not math.isfinite(azimuth_origin):
            raise ValueError(f"azimuth_origin: expected a finite angle in radians, got {azimuth_origin!r}")
        if window not in (None, "hann"):
            raise ValueError(f"window: expected None or 'hann', got {window!r}")
        if normalization not in NORMALIZATIONS:
            raise ValueError(f"normalization: expected one of {NORMALIZATIONS}, got {normalization!r}")

        self.order = order
        self.channels = (order + 1) ** 2
        self.fs = fs
        self.f_lo = f_lo
        self.f_hi = f_hi
        self.n_az = n_az
        self.n_el = n_el
        self.beam = beam
        self.output = output
        self.db_floor = float(db_floor)
        self.power_floor = 10.0 ** (float(db_floor) / 10.0)
        self.azimuth_origin = float(azimuth_origin)
        self.use_hann = window == "hann"
        self.normalization = normalization

        az = self.azimuth_origin + torch.arange(n_az, dtype=torch.float64) * (2 * math.pi / n_az)
        col = (torch.arange(n_el, dtype=torch.float64) + 0.5) * (math.pi / n_el)
        degree = torch.tensor([math.isqrt(a) for a in range(self.channels)], dtype=torch.int64)
        signed = torch.tensor([a - math.isqrt(a) ** 2 - math.isqrt(a) for a in range(self.channels)], dtype=torch.int64)
        w = modal_weights(order, beam)
        # Steering for SN3D input: v_a(Ω) = w_n (2n+1)/(4π) Y^SN3D_a(Ω); other input normalisations
        # divide by their factor. It separates on the product grid: v_a(θ_j, φ_k) = q_a(θ_j)·t_{u(a)}(φ_k)
        # with t = (1, cos φ .. cos Nφ, sin φ .. sin Nφ) and u(a) the trig function of channel a.
        gain = w[degree] * (2 * degree.to(torch.float64) + 1) / (4 * math.pi)
        gain = gain / normalization_factors(order, "sn3d", normalization)
        q = sh_colatitude_factors(order, col, "sn3d") * gain  # (n_el, C)
        n_trig = 2 * order + 1
        trig_index = torch.where(signed >= 0, signed, order - signed)  # cos m -> m, sin |m| -> N + |m|
        select = torch.zeros(self.channels, n_trig, dtype=torch.float64)
        select[torch.arange(self.channels), trig_index] = 1.0
        mult = torch.arange(order + 1, dtype=torch.float64)
        trig = torch.cat([torch.cos(az[:, None] * mult), torch.sin(az[:, None] * mult[1:])], dim=1)  # (n_az, 2N+1)
        # P (C, n_el * (2N+1)): P[a, j*(2N+1) + u] = q_j[a] [u == u(a)].
        proj = (q.t()[:, :, None] * select[:, None, :]).reshape(self.channels, n_el * n_trig)
        self.n_trig = n_trig
        register_fixed(self, "azimuths", az, dtype, persistent=True)
        register_fixed(self, "colatitudes", col, dtype, persistent=True)
        register_fixed(self, "modal_weights", w, dtype, persistent=True)
        register_fixed(self, "row_factors", q, dtype, persistent=True)  # (n_el, C)
        register_fixed(self, "projection", proj, dtype, persistent=True)  # (C, n_el * (2N+1))
        register_fixed(self, "trig_select", select.t().contiguous(), dtype, persistent=True)  # (2N+1, C)
        register_fixed(self, "trig", trig, dtype, persistent=True)  # (n_az, 2N+1)

    def extra_repr(self) -> str:
        return (f"order={self.order}, fs={self.fs:g}, grid={self.n_el}x{self.n_az}, band=({self.f_lo:g}, {self.f_hi:g}), "
                f"beam={self.beam!r}, output={self.output!r}, azimuth_origin={self.azimuth_origin:g}, "
                f"window={'hann' if self.use_hann else None!r}, normalization={self.normalization!r}")

    def grid_metadata(self) -> Dict[str, Union[float, int, str]]:
        """The grid and beam choices, to store with the maps."""
        return {
            "n_el": self.n_el, "n_az": self.n_az, "azimuth_origin_rad": self.azimuth_origin,
            "azimuth_step_rad": 2 * math.pi / self.n_az, "azimuth_direction": "increasing with column index",
            "colatitude": "cell centres (j + 0.5) * pi / n_el, row 0 at the zenith",
            "band_hz_lo": self.f_lo, "band_hz_hi": self.f_hi, "beam": self.beam, "output": self.output,
            "db_floor": self.db_floor, "window": "hann" if self.use_hann else "none", "input": "SH " + self.normalization,
        }

    @torch.jit.export
    def covariance(self, x: Tensor) -> Tensor:
        """Band covariance R (B, C, C) = (2/T²) Σ_k Re(a(k) a(k)ᴴ) of SH frames ``x`` (B, C, T)."""
        self._check_input(x)
        t = x.shape[-1]
        k_lo, k_hi = band_bins(t, self.fs, self.f_lo, self.f_hi)
        scale = 2.0 / float(t * t)
        if self.use_hann:
            win = torch.hann_window(t, periodic=True, dtype=x.dtype, device=x.device)
            x = x * win
            scale = scale / 0.375
        if portable_ops():  # ONNX has no complex tensors: the band of the DFT as a matrix product
            return self._real_band_covariance(band_dft(x, k_lo, k_hi), scale)
        spec = torch.fft.rfft(x, dim=-1)[:, :, k_lo:k_hi + 1]
        return self._band_covariance(spec, scale)

    @torch.jit.export
    def covariance_from_spectrum(self, spec: Tensor, k_lo: int, num_samples: int) -> Tensor:
        """Band covariance from rfft bins ``k_lo .. k_lo + K − 1`` (``spec`` (B, C, K) complex) of SH
        frames of ``num_samples`` samples whose other bins are zero — e.g. the output of
        :meth:`SphericalArrayEncoder.band_spectrum`. Equals :meth:`covariance` of those frames
        (the periodic Hann window, if on, is applied as its exact 3-tap spectral convolution)."""
        if spec.dim() != 3 or not spec.is_complex():
            raise ValueError("spec: expected complex band spectra (B, C, K), got " + str(spec.dtype) + " " + str(list(spec.shape)))
        if spec.shape[1] != self.channels:
            raise ValueError(
                "spec: expected " + str(self.channels) + " SH channels for order " + str(self.order) + ", got " + str(spec.shape[1])
            )
        t = num_samples
        kk = spec.shape[-1]
        if k_lo < 1 or k_lo + kk - 1 > t // 2:
            raise ValueError("k_lo: bins " + str(k_lo) + ".." + str(k_lo + kk - 1) + " do not fit frames of " + str(t) + " samples")
        b_lo, b_hi = band_bins(t, self.fs, self.f_lo, self.f_hi)
        pad_lo = max(0, k_lo - (b_lo - 1))
        pad_hi = max(0, (b_hi + 1) - (k_lo + kk - 1))
        ext = torch.nn.functional.pad(spec, (pad_lo, pad_hi))  # ext[..., i] is bin k_lo - pad_lo + i
        i0 = b_lo - (k_lo - pad_lo)
        nb = b_hi - b_lo + 1
        scale = 2.0 / float(t * t)
        if self.use_hann:  # periodic Hann: X_w[k] = X[k]/2 − (X[k−1] + X[k+1])/4
            band = 0.5 * ext[:, :, i0:i0 + nb] - 0.25 * (ext[:, :, i0 - 1:i0 - 1 + nb] + ext[:, :, i0 + 1:i0 + 1 + nb])
            scale = scale / 0.375
        else:
            band = ext[:, :, i0:i0 + nb]
        return self._band_covariance(band, scale)

    def _band_covariance(self, band: Tensor, scale: float) -> Tensor:
        b, c = band.shape[0], band.shape[1]
        return self._real_band_covariance(torch.view_as_real(band).reshape(b, c, -1), scale)

    def _real_band_covariance(self, z: Tensor, scale: float) -> Tensor:
        """R from the band's real and imaginary parts ``z`` (B, C, 2K)."""
        r = torch.matmul(z, z.transpose(1, 2)) * scale
        # Every DFT bin depends on every sample, so a NaN/inf anywhere in x makes R non-finite:
        # checking the small (B, C, C) matrix is as strict as checking x and far cheaper.
        if not is_tracing() and not bool(torch.isfinite(r).all()):
            raise ValueError("x: contains NaN or inf (or values so large that their power overflows)")
        return r

    @torch.jit.export
    def power_from_covariance(self, r: Tensor) -> Tensor:
        """Map (B, 1, n_el, n_az) from band covariances ``r`` (B, C, C): v(Ω)ᵀ R v(Ω) for all grid directions.

        Uses the separation v(θ_j, φ_k) = P_j t(φ_k): SRP = t(φ_k)ᵀ (P_jᵀ R P_j) t(φ_k), evaluated as
        three batched matrix products (exact; ≈ 5× fewer operations than the dense 8192-direction form).
        """
        b, c = r.shape[0], r.shape[1]
        proj, sel, trig, q = self.projection, self.trig_select, self.trig, self.row_factors
        if proj.dtype != r.dtype:
            proj, sel, trig, q = proj.to(r.dtype), sel.to(r.dtype), trig.to(r.dtype), q.to(r.dtype)
        nt = self.n_trig
        n_el = self.n_el
        xr = torch.matmul(r, proj).reshape(b, c, n_el, nt)  # X_j = R P_j: [b, a, j, v]
        y = xr * q.t().reshape(1, c, n_el, 1)  # q_j[a] X_j[a, v]
        g = torch.matmul(sel, y.reshape(b, c, n_el * nt))  # G_j = P_jᵀ R P_j: [b, u, (j, v)]
        h = torch.matmul(trig, g)  # [b, k, (j, v)] = Σ_u t_u(φ_k) G_j[u, v]
        p = (h.reshape(b, self.n_az, n_el, nt) * trig.reshape(1, self.n_az, 1, nt)).sum(-1)  # [b, k, j]
        p = p.transpose(1, 2).clamp_min(0.0).reshape(b, 1, n_el, self.n_az)
        if self.output == "db":
            p = 10.0 * torch.log10(p.clamp_min(self.power_floor))
        return p

    def steering(self) -> Tensor:
        """Dense steering matrix v (n_el·n_az, C) of the grid (row j·n_az + k), built on request."""
        q = self.row_factors
        v = q[:, None, :] * torch.matmul(self.trig, self.trig_select)[None, :, :]
        return v.reshape(self.n_el * self.n_az, self.channels)

    def forward(self, x: Tensor) -> Tensor:
        return self.power_from_covariance(self.covariance(x))

    def _check_input(self, x: Tensor) -> None:
        if x.dim() != 3:
            raise ValueError("x: expected SH frames (B, (N+1)^2, T), got shape " + str(list(x.shape)))
        if not x.is_floating_point():
            raise TypeError("x: expected a real floating-point tensor, got " + str(x.dtype))
        if x.shape[1] != self.channels:
            raise ValueError(
                "x: expected " + str(self.channels) + " SH channels for order " + str(self.order)
                + " ((N+1)^2, dim 1), got " + str(x.shape[1])
            )
