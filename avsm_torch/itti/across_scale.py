"""Centre-surround feature maps as across-scale differences |X_c − X_s| (ITTI.md §7).

Not to be confused with :class:`avsm_torch.proto.centre_surround.CentreSurround`, the DoG / Gabor
correlation of one pyramid level in the proto-object model.

Every pyramid level in use is resampled to the map level's size by MATLAB ``imresize(.., 'nearest')``
(indices computed once per size on the host in float64, exactly as MATLAB does; the centre levels
are decimated, the surround levels replicated), and each pair (c, s = c + δ) gives
``A(|X_c - X_s|)`` with ``A`` the toolbox's linear border attenuation over
``round(max(H, W) / 20)`` map pixels.
"""
from __future__ import annotations

import math
from typing import Dict, List, Sequence, Tuple

import torch
from torch import Tensor, nn

from ..ops.resize import MatlabResize

__all__ = ["cs_pairs", "attenuation_width", "AcrossScaleDifference"]


def cs_pairs(center_levels: List[int], deltas: List[int], n_levels: int) -> List[Tuple[int, int]]:
    """The (c, s) pairs with ``s <= n_levels``, in the toolbox's order (c outer, δ inner)."""
    out: List[Tuple[int, int]] = []
    for c in center_levels:
        for d in deltas:
            if c + d <= n_levels:
                out.append((c, c + d))
    return out


def attenuation_width(h: int, w: int) -> int:
    """Border width b of the attenuation (ITTI.md §7.3), with MATLAB's half-away-from-zero round."""
    b = int(math.floor(float(max(h, w)) / 20.0 + 0.5))
    if 2 * b > h:
        b = h // 2
    if 2 * b > w:
        b = w // 2
    return b


def _ramp(n: int, b: int) -> Tensor:
    """(n,) float64: (j + 1)/(b + 1) at distance j < b from either end, else 1."""
    i = torch.arange(n, dtype=torch.float64)
    d = torch.minimum(i, float(n - 1) - i)
    return torch.where(d < float(b), (d + 1.0) / float(b + 1), torch.ones_like(d))


class AcrossScaleDifference(nn.Module):
    """Across-scale differences of pyramid levels at the map level.

    Args:
        center_levels: centre levels c (toolbox ``minLevel .. maxLevel``, default 3, 4, 5).
        deltas: surround offsets δ (``minDelta .. maxDelta``, default 3, 4).

    Shape:
        - Input: ``levels``, a list whose entry ``i`` is pyramid level ``first + i``, each (B, C, h_l, w_l)
        - Output: (B, C, P, H_map, W_map) with P the number of valid pairs, in the toolbox's order
    """

    __annotations__ = {"_cache": Dict[str, Tensor]}

    def __init__(self, center_levels: Sequence[int] = (3, 4, 5), deltas: Sequence[int] = (3, 4)) -> None:
        super().__init__()
        self.center_levels: List[int] = [int(c) for c in center_levels]
        self.deltas: List[int] = [int(d) for d in deltas]
        self.resize = MatlabResize()
        self._cache = torch.jit.annotate(Dict[str, Tensor], {})

    @torch.jit.export
    def pairs(self, n_levels: int) -> List[Tuple[int, int]]:
        """The valid (c, s) pairs for an image with ``n_levels`` pyramid levels."""
        return cs_pairs(self.center_levels, self.deltas, n_levels)

    def _ramps(self, h: int, w: int, x: Tensor) -> Tuple[Tensor, Tensor]:
        key = str(h) + "_" + str(w) + "|" + str(x.dtype) + "|" + str(x.device)
        if key not in self._cache:
            b = attenuation_width(h, w)
            self._cache[key + "r"] = _ramp(h, b).view(h, 1).to(dtype=x.dtype, device=x.device)
            self._cache[key] = _ramp(w, b).to(dtype=x.dtype, device=x.device)
        return self._cache[key + "r"], self._cache[key]

    @torch.jit.export
    def attenuate(self, x: Tensor) -> Tensor:
        """Border attenuation A of maps (..., H, W): rows first, then columns (ITTI.md §7.3)."""
        wr, wc = self._ramps(x.shape[-2], x.shape[-1], x)
        return x * wr * wc

    def forward(self, levels: List[Tensor], first: int, n_levels: int, out_h: int, out_w: int) -> Tensor:
        resampled: Dict[int, Tensor] = {}
        maps: List[Tensor] = []
        for cs in self.pairs(n_levels):
            for lev in [cs[0], cs[1]]:
                if lev not in resampled:
                    resampled[lev] = self.resize.to_size(levels[lev - first], out_h, out_w, "nearest")
            maps.append((resampled[cs[0]] - resampled[cs[1]]).abs())
        return self.attenuate(torch.stack(maps, dim=2))
