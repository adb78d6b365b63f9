"""SIM: the histogram intersection of the saliency map and the fixation density."""
from __future__ import annotations

import torch
from torch import Tensor

from .inputs import check_pair, finish, match_size
from .kld import as_distribution
from .roc import minmax
from .sphere import sphere_weights

__all__ = ["sim"]


def sim(saliency: Tensor, density: Tensor, *, sphere: bool = False) -> Tensor:
    """Similarity (histogram intersection) of the MIT saliency benchmark (``similarity.m``).

    Definition (Bylinskii et al., TPAMI 2018): the saliency map is resized to the density's grid
    (bicubic ``imresize``); each map is min-max normalised to [0, 1] and then divided by its sum;
    the score is Σ min(P, Q). In [0, 1]; 1 when the normalised maps agree. A constant map
    becomes the uniform distribution (the benchmark divides 0 by 0 there).

    ``sphere=True`` (equirectangular maps): Salient360!'s toolbox definition: each map is first
    multiplied by the solid-angle weight of each pixel (cos latitude; the toolbox's weights are
    sin(linspace(0, π, H))), then min-max normalised, divided by its sum and intersected.

    Args:
        saliency: (H, W) or (B, H, W) saliency map.
        density: continuous fixation density of the same layout.
        sphere: solid-angle weights for equirectangular maps.

    Returns:
        () for (H, W) input or (B,) for batched input.
    """
    s, d, batched = check_pair(saliency, density, "density")
    s = match_size(s, d.shape[-2:])
    h, w = d.shape[-2:]
    if sphere:
        wt = sphere_weights(h, w, s.device, s.dtype)
        s, d = s * wt, d * wt
    ones = torch.ones(h, w, device=s.device, dtype=s.dtype)

    def normalise(x: Tensor) -> Tensor:
        x = minmax(x)
        flat = (x.amax(dim=(-2, -1), keepdim=True) == 0).expand_as(x)
        return as_distribution(torch.where(flat, torch.ones_like(x), x), ones)

    score = torch.minimum(normalise(s), normalise(d)).sum(dim=(-2, -1))
    return finish(score, batched, saliency)
