"""The fixed correlations of one pyramid level: centre-surround and edge kernels together.

The centre-surround kernels (DoG, orientation Gabors) and the edge Gabors (even, odd) all read
the same replicate-padded input maps, so they run as output channels of shared correlations,
the kernels zero-padded to a common size (which changes no output). Every map needs the DoG and
the 2·n_orient edge kernels; only the orientation map needs the orientation Gabors, so those run
as a second correlation of that map alone. On the CPU, few correlations with many output
channels are several times faster than one per kernel family. On levels of at least
``fft_min_side`` pixels a side the correlations run through the FFT instead
(:class:`~avsm_torch.ops.spectral_bank.SpectralBank`: one transform per map shared by its kernels).
:class:`~avsm_torch.proto.centre_surround.CentreSurround` and
:class:`~avsm_torch.proto.edges.EdgeEnergy` hold the kernels and turn the correlations into the
CS responses S and the edge energies C.
"""
from __future__ import annotations

from typing import List, Tuple

import torch
import torch.nn.functional as F
from torch import Tensor, nn

from ..precision import register_fixed
from ..ops.conv import correlate2d
from ..ops.spectral_bank import SpectralBank
from ..ops.tracing import is_tracing, portable_ops
from .centre_surround import CentreSurround
from .edges import EdgeEnergy

__all__ = ["LevelFilterBank", "BANK_BYTES"]

#: Bound on the correlations held at once (bytes): levels whose maps' correlations (1 + 2·n_orient
#: planes per map) would exceed it run a group of maps at a time. At 3840×1920 the first level's
#: correlations of avsm1's seven maps take 1.9 GB in one piece, 0.26 GB a map.
BANK_BYTES = 512 * 2**20


def _centred_bank(kernels: List[Tensor], kh: int, kw: int) -> Tensor:
    bank = torch.zeros(len(kernels), 1, kh, kw, dtype=kernels[0].dtype)
    for i, k in enumerate(kernels):
        r0 = (kh - k.shape[0]) // 2
        c0 = (kw - k.shape[1]) // 2
        bank[i, 0, r0 : r0 + k.shape[0], c0 : c0 + k.shape[1]] = k
    return bank


class LevelFilterBank(nn.Module):
    """CS responses S and edge energies C of one level.

    Args:
        cs: the centre-surround stage (its kernels, DoG sub-channels and orientation map).
        edges: the edge stage (its kernels).
        fft: ``"auto"`` (FFT on levels of at least ``fft_min_side`` pixels a side), ``"never"``
            or ``"always"``; the same correlations up to rounding.
        fft_min_side: smallest level side for the FFT under ``"auto"`` (48).

    Shape:
        - Input: (B, U, H, W) maps of one level.
        - Output: S (B, n_dog + n_ori, H, W); C (B, U, n_orient, H, W).
    """

    def __init__(self, cs: CentreSurround, edges: EdgeEnergy, fft: str = "auto", fft_min_side: int = 48) -> None:
        super().__init__()
        if fft not in ("auto", "never", "always"):
            raise ValueError(f"fft: expected 'auto', 'never' or 'always', got {fft!r}")
        cs_kernels = cs.kernel_list()
        edge_kernels = edges.kernel_list()
        every = cs_kernels + edge_kernels
        kh = max(int(k.shape[0]) for k in every)
        kw = max(int(k.shape[1]) for k in every)
        # every map: the DoG, then the even and odd edge Gabors; the orientation map also the
        # orientation Gabors
        register_fixed(self, "weight", _centred_bank([cs_kernels[0]] + edge_kernels, kh, kw))
        register_fixed(self, "ori_weight", _centred_bank(cs_kernels[1:], kh, kw))
        self.spectral = SpectralBank(self.weight.transpose(0, 1))
        self.ori_spectral = SpectralBank(self.ori_weight.transpose(0, 1))
        self.fft = fft
        self.fft_min_side = int(fft_min_side)
        self.cs = cs
        self.edges = edges
        self.ori_map = cs.ori_map
        self.n_ori = cs.n_ori
        self.n_orient = edges.n_orient
        self.pad_h = kh // 2
        self.pad_w = kw // 2
        self.bank_bytes = BANK_BYTES

    def maps_per_group(self, p: Tensor) -> int:
        """Input maps whose correlations are held at once: all of them unless they would exceed
        ``bank_bytes`` (never while a graph is captured: one group, static shapes)."""
        u = p.shape[1]
        if is_tracing():
            return u
        per_map = p.shape[0] * self.weight.shape[0] * p.shape[2] * p.shape[3] * p.element_size()
        return max(1, min(u, int(self.bank_bytes // max(per_map, 1))))

    def _dog_and_edges(self, xs: Tensor, fft: bool) -> Tuple[Tensor, Tensor]:
        """DoG correlations (B, G, H, W) and edge energies (B, G, n_orient, H, W) of padded maps
        xs (B, G, H', W'). The DoG plane is copied out, so the correlations are freed on return."""
        b, g = xs.shape[0], xs.shape[1]
        x = xs.reshape(b * g, 1, xs.shape[-2], xs.shape[-1])
        r = self.spectral(x, "valid") if fft else correlate2d(x, self.weight)
        r = r.reshape(b, g, -1, xs.shape[-2] - 2 * self.pad_h, xs.shape[-1] - 2 * self.pad_w)
        return r[:, :, 0].contiguous(), self.edges(r[:, :, 1:])

    def forward(self, p: Tensor) -> Tuple[Tensor, Tensor]:
        b, u, h, w = p.shape[0], p.shape[1], p.shape[2], p.shape[3]
        x = F.pad(p.reshape(b * u, 1, h, w), [self.pad_w, self.pad_w, self.pad_h, self.pad_h], mode="replicate")
        fft = self.fft == "always" or (self.fft == "auto" and min(h, w) >= self.fft_min_side)
        fft = fft and not portable_ops()  # ONNX has no complex FFT: the direct correlation
        xs = x.reshape(b, u, x.shape[-2], x.shape[-1])
        step = self.maps_per_group(p)
        if step >= u:
            dog, c = self._dog_and_edges(xs, fft)
        else:
            # a group of maps at a time: at the sizes that need it the bank transforms plane by
            # plane in either case, so the values are the same, at a fraction of the memory
            dog = torch.empty(b, u, h, w, dtype=p.dtype, device=p.device)
            c = torch.empty(b, u, self.n_orient, h, w, dtype=p.dtype, device=p.device)
            for u0 in range(0, u, step):
                u1 = min(u, u0 + step)
                dog[:, u0:u1], c[:, u0:u1] = self._dog_and_edges(xs[:, u0:u1], fft)
        if self.n_ori > 0:
            xo = xs[:, self.ori_map : self.ori_map + 1]
            if fft:
                ori = self.ori_spectral(xo, "valid").reshape(b, -1, h, w)
            else:
                ori = correlate2d(xo, self.ori_weight)
        else:
            ori = dog[:, :0]
        return self.cs(dog, ori), c
