"""Half-/full-octave image pyramid with MATLAB-exact cubic resampling (ALGORITHM.md §2)."""
from __future__ import annotations

import math
from typing import List, Optional, Tuple

from torch import Tensor, nn

from ..ops.resize import MatlabResize, resize_scaled, resize_to

__all__ = ["HALF_OCTAVE", "FULL_OCTAVE", "pyramid_sizes", "level_of", "frame_scale", "to_frame", "ImagePyramid"]

#: The half-octave factor, the reference's literal value (not 1/sqrt(2)); YAML ``pyramid.factor_half``.
HALF_OCTAVE = 0.7071
#: The full-octave factor; YAML ``pyramid.factor_full``.
FULL_OCTAVE = 0.5


def pyramid_sizes(height: int, width: int, levels: int = 10, factor: float = HALF_OCTAVE) -> List[Tuple[int, int]]:
    """Level sizes: H_{l+1} = ceil(factor · H_l) in float64 (level 1 = the input)."""
    sizes = [(int(height), int(width))]
    for _ in range(levels - 1):
        h, w = sizes[-1]
        sizes.append((int(math.ceil(factor * h)), int(math.ceil(factor * w))))
    return sizes


def level_of(frame_size: Tuple[int, int], map_size: Tuple[int, int], factor: float = HALF_OCTAVE, levels: int = 16) -> Optional[int]:
    """The 1-based level of the frame's pyramid whose size is ``map_size``, or None."""
    sizes = pyramid_sizes(int(frame_size[0]), int(frame_size[1]), levels, factor)
    want = (int(map_size[0]), int(map_size[1]))
    return sizes.index(want) + 1 if want in sizes else None


def frame_scale(frame_size: Tuple[int, int], map_size: Tuple[int, int], factor: float = HALF_OCTAVE) -> Tuple[float, float]:
    """Frame pixels per map pixel on each axis, (s_h, s_w): 1 / factor^(k−1) for level k of the
    frame's pyramid (map pixel centre i + ½ lies at frame coordinate s·(i + ½)); H/h, W/w for a
    map that is no level of it."""
    k = level_of(frame_size, map_size, factor)
    if k is None:
        return float(frame_size[0]) / float(map_size[0]), float(frame_size[1]) / float(map_size[1])
    s = (1.0 / factor) ** (k - 1)
    return s, s


def to_frame(
    x: Tensor,
    size: Tuple[int, int],
    factor: float = HALF_OCTAVE,
    kernel: str = "cubic",
    frame_size: Optional[Tuple[int, int]] = None,
) -> Tensor:
    """Resample a pyramid-level map (..., h, w) onto the frame grid ``size = (H, W)``.

    Level k is k − 1 scale-form steps from the frame, so its pixel centre i + ½ lies at frame
    coordinate (i + ½) / factor^(k−1); the ceiling in the level sizes makes the coarse levels
    overhang the frame (25 level-8 rows span 283 rows of a 256-row frame), so the size form's
    ratio H / h would pull everything towards the top-left corner by up to 1/10 of the frame.
    The level is recognised from the sizes (:func:`level_of`); a map that is no level of the
    frame's pyramid is resized with the size form of Z.

    Args:
        x: the map, (..., h, w) float.
        size: output grid (H', W').
        factor: the pyramid's factor (:data:`HALF_OCTAVE`).
        kernel: "cubic" or "nearest".
        frame_size: the frame whose pyramid ``x`` belongs to, when the output grid is a
            rescaled view of it (e.g. a panel tile); default ``size``.

    Shape:
        (..., h, w) -> (..., H', W')
    """
    frame = size if frame_size is None else frame_size
    k = level_of(frame, (x.shape[-2], x.shape[-1]), factor)
    if k is None:
        return resize_to(x, size, kernel)
    s = (1.0 / factor) ** (k - 1)
    return resize_scaled(x, size, (s * size[0] / frame[0], s * size[1] / frame[1]), kernel)


class ImagePyramid(nn.Module):
    """Each level is the previous one resized by ``factor`` (never from the input directly).

    Args:
        levels: number of levels (10).
        factor: :data:`HALF_OCTAVE` (0.7071, the literal value) or :data:`FULL_OCTAVE` (0.5).
        boundary, variant, antialias: resampling options of :class:`~avsm_torch.ops.resize.MatlabResize`.

    Shape:
        (B, C, H, W) -> list of ``levels`` tensors (B, C, H_l, W_l).

    Examples:
        >>> import torch
        >>> [tuple(p.shape[-2:]) for p in ImagePyramid(4)(torch.rand(1, 1, 64, 64))]
        [(64, 64), (46, 46), (33, 33), (24, 24)]
    """

    def __init__(
        self,
        levels: int = 10,
        factor: float = HALF_OCTAVE,
        boundary: str = "mirror",
        variant: str = "matlab",
        antialias: bool = True,
    ) -> None:
        super().__init__()
        if levels < 1:
            raise ValueError(f"levels: expected >= 1, got {levels}")
        if not 0.0 < factor < 1.0:
            raise ValueError(f"factor: expected 0 < factor < 1, got {factor}")
        self.levels = int(levels)
        self.factor = float(factor)
        self.resize = MatlabResize(boundary=boundary, variant=variant, antialias=bool(antialias))

    def forward(self, x: Tensor) -> List[Tensor]:
        out = [x]
        for _ in range(self.levels - 1):
            out.append(self.resize.by_scale(out[-1], self.factor, "cubic"))
        return out
