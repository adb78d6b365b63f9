"""Full-resolution feature images of the SaliencyToolbox (ITTI.md §4).

* Intensity: MATLAB ``rgb2gray`` luminance (first row of the inverse NTSC matrix), clipped to
  [0, 1]; not masked.
* Colour: two signed opponency maps RG = (r - g)/m and BY = (b - min(r, g))/m with
  m = max(r, g, b); where m < threshold (absolute, 0.1 by default) r = g = b = 0, and a
  division by m = 0 gives 0.
"""
from __future__ import annotations

import torch
from torch import Tensor, nn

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
        self.register_buffer("lum", torch.tensor(RGB2GRAY_WEIGHTS, dtype=torch.float64), persistent=False)

    def forward(self, x: Tensor) -> Tensor:
        r = x[:, 0:1]
        g = x[:, 1:2]
        b = x[:, 2:3]
        out = []
        if self.color:
            m = torch.maximum(torch.maximum(r, g), b)
            dark = m < self.color_threshold
            zero = torch.zeros_like(m)
            rc = torch.where(dark, zero, r)
            gc = torch.where(dark, zero, g)
            bc = torch.where(dark, zero, b)
            valid = m > 0.0
            den = torch.where(valid, m, torch.ones_like(m))
            rg = torch.where(valid, (rc - gc) / den, zero)
            by = torch.where(valid, (bc - torch.minimum(rc, gc)) / den, zero)
            out.append(rg)
            out.append(by)
        if self.intensity:
            lum = self.lum.to(dtype=x.dtype, device=x.device)
            i = r * lum[0] + g * lum[1] + b * lum[2]
            out.append(i.clamp(0.0, 1.0))
        return torch.cat(out, dim=1)
