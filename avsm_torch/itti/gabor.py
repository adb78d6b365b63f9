"""Orientation maps: the toolbox's Gabor filters and its ``conv2PreserveEnergy`` border rule (ITTI.md §6).

Each orientation θ has an even (phase 0°) and an odd (phase 90°) zero-mean, unit-energy Gabor
kernel; the map is ``|B(K_even * I)| + |B(K_odd * I)|`` with ``*`` the same-size zero-padded
convolution and ``B`` the toolbox's (defective) border rescaling: only the 4 top and 4 bottom rows,
interior columns 4 .. W - 5, are multiplied by ``S / partial row sum`` of the kernel, which are
ratios of rounding residues because the kernels have zero mass.  Those ratios cannot be recomputed
portably (the summation order changes them completely), so for the toolbox's default kernels the
values Octave 7.3 produced are applied as recorded constants (ITTI.md §6.3, manifest ``gabor``).
"""
from __future__ import annotations

import math
from typing import Dict, Sequence, Tuple

import torch
import torch.nn.functional as F
from torch import Tensor, nn

from ..precision import register_fixed

__all__ = ["TOOLBOX_ROW_FACTORS", "BORDERS", "gabor_kernel", "GaborOrientation"]

BORDERS = ("toolbox", "zero")

#: Row factors of the toolbox's default kernels (period 7, σ 2.3333, elongation 1, 9 × 9), as produced
#: by Octave 7.3: per angle, 8 rows (top rows 0-3, then bottom rows H-4 .. H-1) × (phase 0, phase 90).
TOOLBOX_ROW_FACTORS: Dict[int, Tuple[Tuple[float, float], ...]] = {
    0: (
        (7.820246942312324e-18, 1.2201561788595215e-18),
        (3.772340708487751e-18, 2.3573969143660008e-18),
        (4.911673073655232e-18, 2.0037187343339255e-17),
        (1.3139846083796978e-17, -1.8072382395265402e-17),
        (1.3139846083796978e-17, 1.8072382395265412e-17),
        (4.911673073655233e-18, -2.0037187343339258e-17),
        (3.772340708487751e-18, -2.3573969143660008e-18),
        (7.820246942312324e-18, -1.2201561788595215e-18),
    ),
    45: (
        (9.088998585545191e-16, 1.7270999563192403e-16),
        (3.958812686056671e-16, 2.5022070174348665e-16),
        (4.15329369416115e-16, 5.544669080764817e-16),
        (7.864597094433778e-16, 2.312161056096222e-15),
        (7.864597094433778e-16, -2.31216105609623e-15),
        (4.1532936941611494e-16, -5.544669080764817e-16),
        (3.958812686056671e-16, -2.5022070174348675e-16),
        (9.088998585545191e-16, -1.7270999563192403e-16),
    ),
    90: (
        (-7.969611338413939e-15, -1.7083333333333333),
        (-3.134106959748591e-15, -2.5625),
        (-2.7096165808386572e-15, 5.124999999999999),
        (-3.962796909811811e-15, 3.4166666666666665),
        (-3.962796909811811e-15, 3.4166666666666665),
        (-2.709616580838657e-15, 5.125),
        (-3.134106959748591e-15, 1.28125),
        (-7.969611338413939e-15, 2.05),
    ),
    135: (
        (-2.0356968917378784e-15, -1.6597821442248044e-16),
        (-8.866700334616272e-16, -2.4046775714958833e-16),
        (-9.302286697595759e-16, -5.328552468672356e-16),
        (-1.7614631259125952e-15, -2.2220391016969813e-15),
        (-1.7614631259125954e-15, 2.2220391016969675e-15),
        (-9.302286697595759e-16, 5.328552468672355e-16),
        (-8.86670033461627e-16, 2.4046775714958823e-16),
        (-2.0356968917378784e-15, 1.6597821442248044e-16),
    ),
}

#: The Gabor parameters for which the recorded factors hold.
TOOLBOX_GABOR = {"period": 7.0, "sigma": 2.3333, "elongation": 1.0, "size": 9, "phases": (0.0, 90.0)}


def gabor_kernel(
    angle: float, phase: float, period: float = 7.0, sigma: float = 2.3333, elongation: float = 1.0, size: int = 9
) -> Tensor:
    """The toolbox's zero-mean, unit-energy Gabor kernel (ITTI.md §6.1), float64.

    Args:
        angle: orientation θ in degrees (0° responds to horizontal bars, rows growing downward).
        phase: carrier phase ψ in degrees (0 even, 90 odd).
        period: carrier period in pixels (ω = 2π / period).
        sigma: major standard deviation σ₁; the minor one is ``sigma * elongation``.
        size: filter size; the kernel has ``2 * (size // 2) + 1`` taps per side.

    Returns:
        (K, K) float64 tensor indexed [row offset y, column offset x], y, x = -size//2 .. size//2.
    """
    half = int(size) // 2
    theta = math.pi / 180.0 * float(angle)
    psi = math.pi / 180.0 * float(phase)
    omega = 2.0 * math.pi / float(period)
    s1 = float(sigma)
    s2 = s1 * float(elongation)
    v = torch.arange(-half, half + 1, dtype=torch.float64)
    y = v.view(-1, 1)
    x = v.view(1, -1)
    co = math.cos(theta)
    si = math.sin(theta)
    xi = y * co - x * si
    eta = -y * si - x * co
    env = torch.exp(-(xi * xi) / (2.0 * s1 * s1) - (eta * eta) / (2.0 * s2 * s2))
    k = torch.cos(omega * xi + psi) * env
    k = k - k.mean()
    return k / torch.sqrt((k * k).sum())


class GaborOrientation(nn.Module):
    """Orientation maps ``|B(K_{θ,0} * I)| + |B(K_{θ,90} * I)|`` of an intensity batch.

    Args:
        angles: orientations in degrees (default 0, 45, 90, 135).
        period, sigma, elongation, size: Gabor parameters (ITTI.md §2).
        phases: the phases whose absolute responses are summed (default 0, 90).
        border: ``"toolbox"`` applies the recorded Octave row factors (ITTI.md §6.3; only for the
            default Gabor parameters and angles in {0, 45, 90, 135}); ``"zero"`` keeps the plain
            zero-padded convolution everywhere (no rescaling; not the toolbox's maps).

    Shape:
        - Input: (B, 1, h, w)
        - Output: (B, len(angles), h, w)
    """

    __annotations__ = {"_cache": Dict[str, Tensor]}

    def __init__(
        self,
        angles: Sequence[float] = (0.0, 45.0, 90.0, 135.0),
        period: float = 7.0,
        sigma: float = 2.3333,
        elongation: float = 1.0,
        size: int = 9,
        phases: Sequence[float] = (0.0, 90.0),
        border: str = "toolbox",
    ) -> None:
        super().__init__()
        if border not in BORDERS:
            raise ValueError(f"gabor_border: expected one of {BORDERS}, got {border!r}")
        if int(size) < 1 or int(size) != size:
            raise ValueError(f"gabor_size: expected a positive integer, got {size!r}")
        if len(angles) < 1 or len(phases) < 1:
            raise ValueError(
                f"orientations, gabor_phases: expected non-empty lists, got {list(angles)} and {list(phases)}"
            )
        self.n_angles = len(angles)
        self.n_phases = len(phases)
        self.half = int(size) // 2
        kernels = []
        factors = []
        for a in angles:
            for p in phases:
                kernels.append(gabor_kernel(float(a), float(p), period, sigma, elongation, int(size)))
        self.border = border
        if border == "toolbox":
            params = (float(period), float(sigma), float(elongation), int(size), tuple(float(p) for p in phases))
            default = (7.0, 2.3333, 1.0, 9, (0.0, 90.0))
            if params[:4] != default[:4] or not set(params[4]).issubset({0.0, 90.0}):
                raise ValueError(
                    "gabor_border: 'toolbox' uses the factors Octave recorded for the default Gabor "
                    "(period 7, sigma 2.3333, elongation 1, size 9, phases 0/90); got period "
                    f"{period}, sigma {sigma}, elongation {elongation}, size {size}, phases {list(phases)} "
                    "-- use gabor_border='zero' for other kernels"
                )
            for a in angles:
                if float(a) not in (0.0, 45.0, 90.0, 135.0):
                    raise ValueError(
                        f"orientations: gabor_border 'toolbox' has recorded factors for 0, 45, 90, 135 degrees, got {a}"
                    )
                rec = TOOLBOX_ROW_FACTORS[int(a)]
                for p in phases:
                    col = 0 if float(p) == 0.0 else 1
                    factors.append([row[col] for row in rec])
        else:
            factors = [[1.0] * 8 for _ in kernels]
        w = torch.stack(kernels).unsqueeze(1)  # (A*P, 1, K, K), indexed [y, x]
        # F.conv2d correlates; flipping the kernel gives the toolbox's true convolution.
        register_fixed(self, "weight", torch.flip(w, dims=(2, 3)))
        register_fixed(self, "row_factors", torch.tensor(factors, dtype=torch.float64))
        self._cache = torch.jit.annotate(Dict[str, Tensor], {})

    def _border_map(self, h: int, w: int, x: Tensor) -> Tensor:
        """(A*P, h, w) multiplicative border map of the toolbox rule (ITTI.md §6.3)."""
        key = str(h) + "_" + str(w) + "|" + str(x.dtype) + "|" + str(x.device)
        if key not in self._cache:
            n = self.row_factors.shape[0]
            rows = torch.ones(n, h, dtype=torch.float64)
            hf = self.half
            if self.border == "toolbox" and h >= hf and w >= 2 * hf + 1:
                f = self.row_factors.to(device=torch.device("cpu"), dtype=torch.float64)
                rows[:, 0:hf] = rows[:, 0:hf] * f[:, 0:hf]
                rows[:, h - hf : h] = rows[:, h - hf : h] * f[:, hf : 2 * hf]
            cols = torch.zeros(w, dtype=torch.bool)
            if w >= 2 * hf + 1:
                cols[hf : w - hf] = True
            full = torch.where(cols.view(1, 1, w), rows.view(n, h, 1), torch.ones(n, h, w, dtype=torch.float64))
            self._cache[key] = full.to(dtype=x.dtype, device=x.device)
        return self._cache[key]

    def forward(self, x: Tensor) -> Tensor:
        b, h, w = x.shape[0], x.shape[2], x.shape[3]
        wkey = "w|" + str(x.dtype) + "|" + str(x.device)
        if wkey not in self._cache:
            self._cache[wkey] = self.weight.to(dtype=x.dtype, device=x.device)
        y = F.conv2d(x, self._cache[wkey], padding=self.half)
        if self.border == "toolbox":
            y = y * self._border_map(h, w, x)
        return y.abs().view(b, self.n_angles, self.n_phases, h, w).sum(dim=2)
