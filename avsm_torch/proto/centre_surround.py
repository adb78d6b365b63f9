"""Centre-surround bank: DoG for non-orientation sub-channels, even Gabors for orientation ones.

ALGORITHM.md §3 and §4.3. The module holds the kernels and assembles the signed CS responses
S^l of the sub-channels; the correlations themselves run in
:class:`~avsm_torch.proto.level_bank.LevelFilterBank`, together with the edge kernels, because
they all read the same replicate-padded maps.
"""
from __future__ import annotations

import math
from typing import List, Sequence

import torch
from torch import Tensor, nn

from ..precision import register_fixed
from ..ops.kernels import dog_kernel, gabor_kernel, pad_kernels

__all__ = ["CentreSurround"]


class CentreSurround(nn.Module):
    """Signed centre-surround responses S^l of one pyramid level (replicate padding).

    Args:
        dog_maps: indices (into the input's channel axis) of the maps that are DoG sub-channels.
        ori_map: index of the map that feeds the orientation sub-channels (-1: none).
        orientations_deg: orientation-channel Gabor angles, in sub-channel order.
        zero_cross_radius, surround_ratio, halfsize_factor: DoG parameters (§3.1-§3.2).
        ori_lambda, ori_sigma_factor, ori_gamma, nstds: orientation Gabor parameters (§4.3).

    Shape:
        - dog: (B, U, H, W) DoG correlations of the level's maps; ori: (B, n_orient, H, W).
        - Output: (B, len(dog_maps) + n_orient, H, W): DoG sub-channels first, then orientations.

    Examples:
        >>> import torch
        >>> cs = CentreSurround([0, 1], 0)
        >>> cs(torch.rand(1, 2, 16, 16), torch.rand(1, 4, 16, 16)).shape
        torch.Size([1, 6, 16, 16])
    """

    def __init__(
        self,
        dog_maps: Sequence[int],
        ori_map: int = -1,
        orientations_deg: Sequence[float] = (0.0, 45.0, 90.0, 135.0),
        zero_cross_radius: float = 2.0,
        surround_ratio: float = 3.0,
        halfsize_factor: float = 3.0,
        ori_lambda: float = 8.0,
        ori_sigma_factor: float = 0.4,
        ori_gamma: float = 0.8,
        nstds: float = 2.0,
    ) -> None:
        super().__init__()
        dog = dog_kernel(zero_cross_radius, surround_ratio, halfsize_factor)
        register_fixed(self, "dog", torch.from_numpy(dog)[None, None])
        self.register_buffer("dog_index", torch.tensor(list(dog_maps), dtype=torch.long), persistent=False)
        self.n_dog = len(dog_maps)
        self.dog_pad = dog.shape[0] // 2
        self.ori_map = int(ori_map)
        gabors = [
            gabor_kernel(math.radians(a), ori_lambda, ori_sigma_factor * ori_lambda, ori_gamma, "even", nstds)
            for a in orientations_deg
        ]
        bank = pad_kernels(gabors)
        register_fixed(self, "ori", torch.from_numpy(bank)[:, None])
        self.n_ori = len(gabors) if ori_map >= 0 else 0
        self.ori_pad_h = bank.shape[1] // 2
        self.ori_pad_w = bank.shape[2] // 2

    @torch.jit.unused
    def kernel_list(self) -> List[Tensor]:
        """The DoG kernel, then the orientation Gabors (zero-padded to a common size)."""
        return [self.dog[0, 0]] + [self.ori[i, 0] for i in range(self.ori.shape[0])]

    def forward(self, dog: Tensor, ori: Tensor) -> Tensor:
        """S^l of one level from the level bank's correlations (:class:`~.level_bank.LevelFilterBank`).

        Args:
            dog: (B, U, H, W) the DoG correlation of every input map.
            ori: (B, n_orient, H, W) the orientation Gabors on the orientation map (any
                size-0 channel axis when there is no orientation channel).

        Returns:
            (B, len(dog_maps) + n_orient, H, W): DoG sub-channels first, then orientations.
        """
        parts: List[Tensor] = []
        if self.n_dog > 0:
            parts.append(dog.index_select(1, self.dog_index))
        if self.n_ori > 0:
            parts.append(ori)
        return torch.cat(parts, dim=1)
