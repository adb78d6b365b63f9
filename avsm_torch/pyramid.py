"""Half-/full-octave image pyramid with MATLAB-exact cubic resampling (ALGORITHM.md §2)."""
from __future__ import annotations

import math
from typing import List, Tuple

from torch import Tensor, nn

from .resize import MatlabResize

__all__ = ["pyramid_sizes", "ImagePyramid"]


def pyramid_sizes(height: int, width: int, levels: int = 10, factor: float = 0.7071) -> List[Tuple[int, int]]:
    """Level sizes: H_{l+1} = ceil(factor · H_l) in float64 (level 1 = the input)."""
    sizes = [(int(height), int(width))]
    for _ in range(levels - 1):
        h, w = sizes[-1]
        sizes.append((int(math.ceil(factor * h)), int(math.ceil(factor * w))))
    return sizes


class ImagePyramid(nn.Module):
    """Each level is the previous one resized by ``factor`` (never from the input directly).

    Args:
        levels: number of levels (10).
        factor: 0.7071 (half-octave, the literal value) or 0.5 (full-octave).
        boundary, variant: resampling options of :class:`~avsm_torch.resize.MatlabResize`.

    Shape:
        (B, C, H, W) -> list of ``levels`` tensors (B, C, H_l, W_l).
    """

    def __init__(self, levels: int = 10, factor: float = 0.7071, boundary: str = "mirror", variant: str = "matlab") -> None:
        super().__init__()
        if levels < 1:
            raise ValueError(f"levels: expected >= 1, got {levels}")
        if not 0.0 < factor < 1.0:
            raise ValueError(f"factor: expected 0 < factor < 1, got {factor}")
        self.levels = int(levels)
        self.factor = float(factor)
        self.resize = MatlabResize(boundary=boundary, variant=variant)

    def forward(self, x: Tensor) -> List[Tensor]:
        out = [x]
        for _ in range(self.levels - 1):
            out.append(self.resize.by_scale(out[-1], self.factor, "cubic"))
        return out
