"""Complex-cell edge bank: energy of even/odd Gabor pairs per orientation (ALGORITHM.md §4.2).

The module holds the even/odd Gabor kernels and turns their correlations into energies; the
correlations run in :class:`~avsm_torch.proto.level_bank.LevelFilterBank`, together with the
centre-surround kernels, because they all read the same replicate-padded maps.
"""
from __future__ import annotations

import math
from typing import List, Sequence

import numpy as np
import torch
from torch import Tensor, nn

from ..precision import register_fixed
from ..ops.kernels import gabor_kernel, pad_kernels
from ..ops.tracing import hypot

__all__ = ["EdgeEnergy"]


class EdgeEnergy(nn.Module):
    """C_o = sqrt(E_o² + O_o²) with E/O the even/odd Gabor correlations (replicate padding).

    Kernel shapes differ per orientation (11×19 for 0°, 19×11 for 90°, 15×15 for 45° and 135°);
    the ``weight`` buffer holds them zero-padded to a common size, centred (which changes no
    correlation), even θ_0..θ_{n-1} first, then odd.

    Args:
        orientations_deg: edge orientations θ_o in order (0, 45, 90, 135).
        wavelength, sigma_factor, gamma, nstds: Gabor parameters (λ 4, σ = 0.56 λ, γ 0.5, 2).

    Shape:
        - Input: (B, U, 2·n_orient, H, W) even then odd correlations of U maps.
        - Output: (B, U, n_orient, H, W)

    Examples:
        >>> import torch
        >>> EdgeEnergy()(torch.rand(1, 1, 8, 16, 16)).shape
        torch.Size([1, 1, 4, 16, 16])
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
        self.shapes = [[int(k.shape[0]), int(k.shape[1])] for k in even]
        bank = pad_kernels(even + odd)
        register_fixed(self, "weight", torch.from_numpy(np.ascontiguousarray(bank))[:, None])
        self.n_orient = len(even)

    @torch.jit.unused
    def kernel_list(self) -> List[Tensor]:
        """The 2·n_orient kernels at their own sizes: even θ_0..θ_{n-1}, then odd θ_0..θ_{n-1}."""
        kh, kw = int(self.weight.shape[2]), int(self.weight.shape[3])
        out: List[Tensor] = []
        for i in range(2 * self.n_orient):
            h, w = self.shapes[i % self.n_orient]
            r0, c0 = (kh - h) // 2, (kw - w) // 2
            out.append(self.weight[i, 0, r0 : r0 + h, c0 : c0 + w])
        return out

    def forward(self, r: Tensor) -> Tensor:
        n = self.n_orient
        return hypot(r[:, :, :n], r[:, :, n : 2 * n])
