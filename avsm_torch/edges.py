"""Complex-cell edge bank: energy of even/odd Gabor pairs per orientation (ALGORITHM.md §4.2)."""
from __future__ import annotations

import math
from typing import Sequence

import torch
import torch.nn.functional as F
from torch import Tensor, nn

from .filters import gabor_kernel, pad_kernels

__all__ = ["EdgeEnergy"]


class EdgeEnergy(nn.Module):
    """C_o = sqrt(E_o² + O_o²) with E/O the even/odd Gabor correlations (replicate padding).

    All 2·n_orient kernels run as output channels of one correlation; every map of the input
    is folded into the batch, so one call serves every sub-channel of a level.

    Args:
        orientations_deg: edge orientations θ_o in order (0, 45, 90, 135).
        wavelength, sigma_factor, gamma, nstds: Gabor parameters (λ 4, σ = 0.56 λ, γ 0.5, 2).

    Shape:
        - Input: (B, U, H, W)
        - Output: (B, U, n_orient, H, W)
    """

    def __init__(
        self,
        orientations_deg: Sequence[float] = (0.0, 45.0, 90.0, 135.0),
        wavelength: float = 4.0,
        sigma_factor: float = 0.56,
        gamma: float = 0.5,
        nstds: float = 2.0,
    ) -> None:
        super().__init__()
        sigma = sigma_factor * wavelength
        even = [gabor_kernel(math.radians(t), wavelength, sigma, gamma, "even", nstds) for t in orientations_deg]
        odd = [gabor_kernel(math.radians(t), wavelength, sigma, gamma, "odd", nstds) for t in orientations_deg]
        bank = pad_kernels(even + odd)
        self.register_buffer("weight", torch.from_numpy(bank)[:, None].clone(), persistent=False)
        self.n_orient = len(even)
        self.pad_h = bank.shape[1] // 2
        self.pad_w = bank.shape[2] // 2

    def forward(self, p: Tensor) -> Tensor:
        b, u, h, w = p.shape[0], p.shape[1], p.shape[2], p.shape[3]
        x = F.pad(p.reshape(b * u, 1, h, w), [self.pad_w, self.pad_w, self.pad_h, self.pad_h], mode="replicate")
        r = F.conv2d(x, self.weight.to(p.dtype))
        e = r[:, : self.n_orient]
        o = r[:, self.n_orient :]
        return torch.sqrt(e * e + o * o).reshape(b, u, self.n_orient, h, w)
