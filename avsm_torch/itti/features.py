"""Full-resolution feature images of the SaliencyToolbox (ITTI.md §4).

* Intensity: MATLAB ``rgb2gray`` luminance (first row of the inverse NTSC matrix), clipped to
  [0, 1]; not masked.
* Colour: two signed opponency maps RG = (r - g)/m and BY = (b - min(r, g))/m with
  m = max(r, g, b); where m < threshold (absolute, 0.1 by default) r = g = b = 0, and a
  division by m = 0 gives 0.
"""
from __future__ import annotations

from typing import List

import torch
from torch import Tensor, nn

from ..precision import register_fixed

__all__ = ["RGB2GRAY_WEIGHTS", "IttiFeatures"]

#: MATLAB rgb2gray weights (ITTI.md §4).
RGB2GRAY_WEIGHTS = (0.298936021293775, 0.587043074451121, 0.114020904255103)


class IttiFeatures(nn.Module):
    """Feature images of a (B, 3, H, W) RGB batch in [0, 1].

    Args:
        color: compute the RG and BY opponency maps.
        intensity: compute the luminance map.
        color_threshold: luminance threshold on max(r, g, b) below which colour is zeroed.

    Shape:
        - Input: (B, 3, H, W)
        - Output: (B, C, H, W) with channels [RG, BY] (if ``color``) then [I] (if ``intensity``).
    """

    def __init__(self, color: bool = True, intensity: bool = True, color_threshold: float = 0.1) -> None:
        super().__init__()
        if not (color or intensity):
            raise ValueError("color, intensity: expected at least one feature image, got neither")
        self.color = color
        self.intensity = intensity
        self.color_threshold = float(color_threshold)
        register_fixed(self, "lum", torch.tensor(RGB2GRAY_WEIGHTS, dtype=torch.float64))

    def forward(self, x: Tensor) -> Tensor:
        b, h, w = x.shape[0], x.shape[2], x.shape[3]
        lum = self.lum.to(dtype=x.dtype, device=x.device)
        parts: List[Tensor] = []
        if self.color:
            m = x.amax(dim=1, keepdim=True)
            keep = m >= self.color_threshold
            if self.color_threshold <= 0.0:
                keep = keep & (m > 0.0)
            xm = x * keep.to(x.dtype)  # r = g = b = 0 below the threshold; m itself is kept
            r = xm[:, 0:1]
            g = xm[:, 1:2]
            num = torch.cat([r - g, xm[:, 2:3] - torch.minimum(r, g)], dim=1)
            parts.append(num / torch.where(keep, m, torch.ones_like(m)))  # 0 / 1 where masked or m = 0
        if self.intensity:
            i = torch.matmul(lum.view(1, 3), x.reshape(b, 3, h * w)).view(b, 1, h, w)
            parts.append(i.clamp(0.0, 1.0))
        if len(parts) == 1:
            return parts[0]
        return torch.cat(parts, dim=1)
