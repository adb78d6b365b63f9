"""One dense correlation per pyramid level for every fixed kernel that reads the level's maps.

The centre-surround kernels (DoG, orientation Gabors) and the edge Gabors (even, odd) all read
the same replicate-padded input maps, so they run as output channels of a single correlation,
the kernels zero-padded to a common size (which changes no output). On the CPU, one
correlation with 13 output channels is several times faster than six with 1-4 outputs each.
The stage modules :class:`~avsm_torch.proto.centre_surround.CentreSurround` and
:class:`~avsm_torch.proto.edges.EdgeEnergy` define the kernels and compute the same maps one by one.
"""
from __future__ import annotations

from typing import Tuple

import torch
import torch.nn.functional as F
from torch import Tensor, nn

from .centre_surround import CentreSurround
from .edges import EdgeEnergy

__all__ = ["LevelFilterBank"]


class LevelFilterBank(nn.Module):
    """CS responses S and edge energies C of one level, from one correlation.

    Args:
        cs: the centre-surround bank (its DoG sub-channels and orientation map indices).
        edges: the edge bank.

    Shape:
        - Input: (B, U, H, W) maps of one level.
        - Output: S (B, n_dog + n_ori, H, W) as ``cs(p)``; C (B, U, n_orient, H, W) as ``edges(p)``.
    """

    def __init__(self, cs: CentreSurround, edges: EdgeEnergy) -> None:
        super().__init__()
        kernels = cs.kernel_list() + edges.kernel_list()
        kh = max(int(k.shape[0]) for k in kernels)
        kw = max(int(k.shape[1]) for k in kernels)
        bank = torch.zeros(len(kernels), 1, kh, kw, dtype=kernels[0].dtype)
        for i, k in enumerate(kernels):
            r0 = (kh - k.shape[0]) // 2
            c0 = (kw - k.shape[1]) // 2
            bank[i, 0, r0 : r0 + k.shape[0], c0 : c0 + k.shape[1]] = k
        self.register_buffer("weight", bank, persistent=False)
        self.register_buffer("dog_index", cs.dog_index.clone(), persistent=False)
        self.n_dog = cs.n_dog
        self.ori_map = cs.ori_map
        self.n_ori = cs.n_ori
        self.n_cs_kernels = 1 + int(cs.ori.shape[0])
        self.n_orient = edges.n_orient
        self.pad_h = kh // 2
        self.pad_w = kw // 2

    def forward(self, p: Tensor) -> Tuple[Tensor, Tensor]:
        b, u, h, w = p.shape[0], p.shape[1], p.shape[2], p.shape[3]
        x = F.pad(p.reshape(b * u, 1, h, w), [self.pad_w, self.pad_w, self.pad_h, self.pad_h], mode="replicate")
        r = F.conv2d(x, self.weight.to(p.dtype)).reshape(b, u, -1, h, w)
        parts = []
        if self.n_dog > 0:
            parts.append(r[:, :, 0].index_select(1, self.dog_index))
        if self.n_ori > 0:
            parts.append(r[:, self.ori_map, 1 : self.n_cs_kernels])
        s = torch.cat(parts, 1)
        n = self.n_orient
        e = r[:, :, self.n_cs_kernels : self.n_cs_kernels + n]
        o = r[:, :, self.n_cs_kernels + n : self.n_cs_kernels + 2 * n]
        return s, torch.hypot(e, o)
