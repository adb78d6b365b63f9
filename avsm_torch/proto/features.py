"""Feature channels of the proto-object model: frame normalisation, intensity, colour opponency.

ALGORITHM.md §1.1-§1.4. The orientation sub-channels carry the intensity map itself; they differ
only in their centre-surround kernel (see :mod:`avsm_torch.proto.centre_surround`).
"""
from __future__ import annotations

from typing import Tuple

import torch
from torch import Tensor, nn

from ..ops.normalization import lin_rescale
from ..ops.tracing import is_tracing

__all__ = ["normalize_frame", "intensity", "color_opponency", "FeatureExtractor", "check_frame"]


def check_frame(x: Tensor, name: str = "x") -> None:
    """Validate a (B, 3, H, W) float or uint8 frame batch; raise a clear error otherwise."""
    if x.dim() != 4:
        raise ValueError(f"{name}: expected a 4-D tensor (B, 3, H, W), got shape {list(x.shape)}")
    if x.shape[1] != 3:
        raise ValueError(f"{name}: expected 3 colour channels (B, 3, H, W), got shape {list(x.shape)}")
    if x.numel() == 0:
        raise ValueError(f"{name}: expected a non-empty tensor, got shape {list(x.shape)}")
    if not (x.is_floating_point() or x.dtype == torch.uint8):
        raise TypeError(f"{name}: expected a float or uint8 tensor, got dtype {x.dtype}")
    if x.is_floating_point() and not is_tracing() and not bool(torch.isfinite(x).all()):
        raise ValueError(f"{name}: expected finite values, got NaN or inf")


def normalize_frame(x: Tensor, dtype: torch.dtype) -> Tensor:
    """uint8 → /255, then one global min-max over all three planes per image (§1.1).

    Shape:
        (B, 3, H, W) -> (B, 3, H, W) in [0, 1] of ``dtype``.
    """
    if x.dtype == torch.uint8:
        x = x.to(dtype) / 255.0
    else:
        x = x.to(dtype)
    b = x.shape[0]
    flat = x.reshape(b, 1, 3 * x.shape[2], x.shape[3])
    return lin_rescale(flat, 0.0, 1.0).reshape(x.shape)


def intensity(im: Tensor) -> Tensor:
    """I = (r + g + b) / 3. Shape: (B, 3, H, W) -> (B, 1, H, W)."""
    return (im[:, 0:1] + im[:, 1:2] + im[:, 2:3]) / 3.0


def color_opponency(im: Tensor, inten: Tensor, lum_mask_frac: float = 0.1) -> Tensor:
    """Four opponency maps RG, GR, BY, YB (§1.3), each in [0, 3].

    Shape:
        im (B, 3, H, W), inten (B, 1, H, W) -> (B, 4, H, W)
    """
    i_max = inten.amax(dim=(-2, -1), keepdim=True)
    mask = (inten >= lum_mask_frac * i_max) & (inten != 0)
    safe = torch.where(inten != 0, inten, torch.ones_like(inten))
    rgb = torch.where(mask, im / safe, torch.zeros_like(im))
    r, g, b = rgb[:, 0:1], rgb[:, 1:2], rgb[:, 2:3]
    red = torch.relu(r - (g + b) / 2.0)
    green = torch.relu(g - (r + b) / 2.0)
    blue = torch.relu(b - (r + g) / 2.0)
    yellow = torch.relu((r + g) / 2.0 - (r - g).abs() / 2.0 - b)
    return torch.cat(
        [torch.relu(red - green), torch.relu(green - red), torch.relu(blue - yellow), torch.relu(yellow - blue)], dim=1
    )


class FeatureExtractor(nn.Module):
    """Frame → intensity and colour-opponency maps.

    Args:
        lum_mask_frac: colour is computed only where I >= frac · max I (0.1).

    Shape:
        - Input: (B, 3, H, W) float (any range) or uint8.
        - Output: (I (B, 1, H, W), C (B, 4, H, W)) in the given dtype.

    Examples:
        >>> import torch
        >>> inten, color = FeatureExtractor()(torch.rand(1, 3, 16, 16), torch.float32)
        >>> inten.shape, color.shape
        (torch.Size([1, 1, 16, 16]), torch.Size([1, 4, 16, 16]))
    """

    def __init__(self, lum_mask_frac: float = 0.1) -> None:
        super().__init__()
        self.lum_mask_frac = float(lum_mask_frac)

    def forward(self, x: Tensor, dtype: torch.dtype) -> Tuple[Tensor, Tensor]:
        im = normalize_frame(x, dtype)
        inten = intensity(im)
        return inten, color_opponency(im, inten, self.lum_mask_frac)
