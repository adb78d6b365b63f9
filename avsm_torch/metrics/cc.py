"""CC: Pearson's linear correlation between the saliency map and the fixation density."""
from __future__ import annotations

import torch
from torch import Tensor

from .inputs import check_pair, finish, match_size
from .sphere import sphere_weights

__all__ = ["cc"]


def cc(saliency: Tensor, density: Tensor, *, sphere: bool = False) -> Tensor:
    """Correlation coefficient of the MIT saliency benchmark (``CC.m``; Bylinskii et al., TPAMI 2018).

    Definition: the saliency map is resized to the density's grid (bicubic ``imresize``); both
    maps are standardised and the score is Pearson's r between them (MATLAB ``corr2``):
    r = Σ (S − S̄)(D − D̄) / √(Σ (S − S̄)² Σ (D − D̄)²). In [−1, 1]; symmetric; invariant to
    an affine rescaling a·S + b with a > 0 of either map. A constant map (no variance) scores 0.

    ``sphere=True`` (equirectangular maps): the weighted Pearson coefficient with each pixel
    weighted by its solid angle (cos latitude), means and (co)variances all weighted: the
    definition of Salient360!'s toolbox (its weighted CC, after statsmodels' ``DescrStatsW``),
    with the weights at the row centres (the toolbox: sin(linspace(0, π, H))).

    Args:
        saliency: (H, W) or (B, H, W) saliency map.
        density: continuous fixation density of the same layout (e.g. blurred fixations).
        sphere: solid-angle weights for equirectangular maps.

    Returns:
        () for (H, W) input or (B,) for batched input.
    """
    s, d, batched = check_pair(saliency, density, "density")
    s = match_size(s, d.shape[-2:])
    h, w = d.shape[-2:]
    wt = sphere_weights(h, w, s.device, s.dtype) if sphere else torch.ones(h, w, device=s.device, dtype=s.dtype)
    wsum = wt.sum()
    varies = (s.amax(dim=(-2, -1)) > s.amin(dim=(-2, -1))) & (d.amax(dim=(-2, -1)) > d.amin(dim=(-2, -1)))
    s = s - (s * wt).sum(dim=(-2, -1), keepdim=True) / wsum
    d = d - (d * wt).sum(dim=(-2, -1), keepdim=True) / wsum
    cov = (s * d * wt).sum(dim=(-2, -1))
    norm = torch.sqrt((s * s * wt).sum(dim=(-2, -1)) * (d * d * wt).sum(dim=(-2, -1)))
    ok = varies & (norm > 0)
    score = torch.where(ok, cov / torch.where(ok, norm, torch.ones_like(norm)), torch.zeros_like(cov))
    return finish(score.clamp(-1.0, 1.0), batched, saliency)
