"""Complex-cell edge bank: energy of even/odd Gabor pairs per orientation (ALGORITHM.md §4.2)."""
from __future__ import annotations

import math
from typing import Dict, List, Sequence, Tuple

import numpy as np
import torch
import torch.nn.functional as F
from torch import Tensor, nn

from ..ops.kernels import gabor_kernel

__all__ = ["EdgeEnergy"]


class _SameShapeGabors(nn.Module):
    """Even/odd Gabors of one kernel shape: (N, 1, H, W) -> energies (N, n, H, W)."""

    def __init__(self, even: List[np.ndarray], odd: List[np.ndarray]) -> None:
        super().__init__()
        bank = torch.from_numpy(np.stack(even + odd))[:, None].clone()
        self.register_buffer("weight", bank, persistent=False)
        self.n = len(even)
        self.pad_h = int(bank.shape[2]) // 2
        self.pad_w = int(bank.shape[3]) // 2

    def forward(self, x: Tensor) -> Tensor:
        x = F.pad(x, [self.pad_w, self.pad_w, self.pad_h, self.pad_h], mode="replicate")
        r = F.conv2d(x, self.weight.to(x.dtype))
        e = r[:, : self.n]
        o = r[:, self.n :]
        return torch.hypot(e, o)


class EdgeEnergy(nn.Module):
    """C_o = sqrt(E_o² + O_o²) with E/O the even/odd Gabor correlations (replicate padding).

    Kernels of the same shape (11×19 for 0°, 19×11 for 90°, 15×15 for 45° and 135°) share one
    correlation, with every input map folded into the batch and the kernels as output channels,
    so one call per shape serves every sub-channel of a level.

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
        groups: Dict[Tuple[int, int], List[int]] = {}
        kernels = []
        for o, t in enumerate(orientations_deg):
            even = gabor_kernel(math.radians(t), wavelength, sigma, gamma, "even", nstds)
            odd = gabor_kernel(math.radians(t), wavelength, sigma, gamma, "odd", nstds)
            kernels.append((even, odd))
            groups.setdefault(even.shape, []).append(o)
        self.n_orient = len(kernels)
        members = list(groups.values())
        self.banks = nn.ModuleList(
            [_SameShapeGabors([kernels[o][0] for o in m], [kernels[o][1] for o in m]) for m in members]
        )
        self.members: List[List[int]] = [list(m) for m in members]
        order = [o for m in members for o in m]
        self.register_buffer("order", torch.tensor([order.index(o) for o in range(self.n_orient)]), persistent=False)

    @torch.jit.unused
    def kernel_list(self) -> List[Tensor]:
        """The 2·n_orient kernels in output order: even θ_0..θ_{n-1}, then odd θ_0..θ_{n-1}."""
        even: Dict[int, Tensor] = {}
        odd: Dict[int, Tensor] = {}
        for bank, m in zip(self.banks, self.members):
            for j, o in enumerate(m):
                even[o] = bank.weight[j, 0]
                odd[o] = bank.weight[len(m) + j, 0]
        return [even[o] for o in range(self.n_orient)] + [odd[o] for o in range(self.n_orient)]

    def forward(self, p: Tensor) -> Tensor:
        b, u, h, w = p.shape[0], p.shape[1], p.shape[2], p.shape[3]
        x = p.reshape(b * u, 1, h, w)
        parts: List[Tensor] = []
        for bank in self.banks:
            parts.append(bank(x))
        c = torch.cat(parts, 1).index_select(1, self.order)
        return c.reshape(b, u, self.n_orient, h, w)
