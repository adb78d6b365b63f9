"""Across-scale merge of per-level maps to the collapse level (ALGORITHM.md §8.1-§8.2)."""
from __future__ import annotations

from typing import List

from torch import Tensor, nn

from ..ops.resize import MatlabResize

__all__ = ["AcrossScaleMerge"]


class AcrossScaleMerge(nn.Module):
    """CM = Σ_k Z(F^k; (H_c, W_c)) with the cubic size form (antialiased when shrinking).

    Args:
        collapse_level: 1-based level whose size is the common grid (8).

    Shape:
        - Input: list over levels of (B, C, H_k, W_k)
        - Output: (B, C, H_c, W_c)

    Examples:
        >>> import torch
        >>> from avsm_torch.proto.pyramid import ImagePyramid
        >>> levels = ImagePyramid(10)(torch.rand(1, 2, 64, 64))
        >>> AcrossScaleMerge(8)(levels).shape
        torch.Size([1, 2, 8, 8])
    """

    def __init__(self, collapse_level: int = 8) -> None:
        super().__init__()
        if collapse_level < 1:
            raise ValueError(f"collapse_level: expected >= 1, got {collapse_level}")
        self.collapse_level = int(collapse_level)
        self.resize = MatlabResize()

    def forward(self, maps: List[Tensor]) -> Tensor:
        if self.collapse_level > len(maps):
            raise ValueError(
                f"maps: expected at least collapse_level={self.collapse_level} levels, got {len(maps)}"
            )
        target = maps[self.collapse_level - 1]
        hc, wc = target.shape[-2], target.shape[-1]
        out = target
        for k in range(len(maps)):
            if k != self.collapse_level - 1:
                out = out + self.resize.to_size(maps[k], hc, wc, "cubic")
        return out
