"""KLD: Kullback-Leibler divergence of the fixation density from the saliency map."""
from __future__ import annotations

import torch
from torch import Tensor

from .inputs import MATLAB_EPS, check_pair, finish, match_size
from .sphere import sphere_weights

__all__ = ["kld", "as_distribution"]


def as_distribution(x: Tensor, weights: Tensor) -> Tensor:
    """Each map of (B, H, W) times ``weights`` (H, W), divided by its sum (an all-zero map stays 0)."""
    x = x * weights
    total = x.sum(dim=(-2, -1), keepdim=True)
    return torch.where(total > 0, x / torch.where(total > 0, total, torch.ones_like(total)), x)


def kld(saliency: Tensor, density: Tensor, *, sphere: bool = False) -> Tensor:
    """KL divergence of the MIT saliency benchmark (``KLdiv.m``; Bylinskii et al., TPAMI 2018).

    Definition: the saliency map is resized to the density's grid (bicubic ``imresize``); both
    maps are divided by their sums, Q = S/ΣS and P = D/ΣD (a map that is zero everywhere is left
    as it is), and the score is KL(P ‖ Q) = Σ P · log(ε + P/(Q + ε)) with ε = 2.220446049250313e-16
    (MATLAB's ``eps``), natural logarithm (nats). ≥ 0, 0 when the normalised maps agree.
    Negative saliency values (the cubic resize can overshoot below 0 at sharp edges) are set to 0
    before the normalisation; the benchmark would return NaN or a complex number there.

    ``sphere=True`` (equirectangular maps): both maps are multiplied by the solid-angle weight of
    each pixel (cos latitude) before the normalisation, so P and Q are probabilities of the
    pixels' patches of the sphere: the weighted KLD of Salient360!'s toolbox (weights at the row
    centres; the toolbox: sin(linspace(0, π, H))), with the benchmark's ε and argument order.

    Args:
        saliency: (H, W) or (B, H, W) non-negative saliency map (the prediction Q).
        density: (H, W) or (B, H, W) non-negative fixation density (the truth P).
        sphere: solid-angle weights for equirectangular maps.

    Returns:
        () for (H, W) input or (B,) for batched input.
    """
    s, d, batched = check_pair(saliency, density, "density")
    if bool((d < 0).any()):
        raise ValueError(f"density: expected non-negative values, got a minimum of {float(d.min()):.4g}")
    s = match_size(s, d.shape[-2:]).clamp_min(0.0)
    h, w = d.shape[-2:]
    wt = sphere_weights(h, w, s.device, s.dtype) if sphere else torch.ones(h, w, device=s.device, dtype=s.dtype)
    q = as_distribution(s, wt)
    p = as_distribution(d, wt)
    score = (p * torch.log(MATLAB_EPS + p / (q + MATLAB_EPS))).sum(dim=(-2, -1))
    return finish(score, batched, saliency)
