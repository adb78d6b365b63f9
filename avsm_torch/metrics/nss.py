"""NSS: the mean of the standardised saliency map at the fixated pixels."""
from __future__ import annotations

import torch
from torch import Tensor

from .inputs import check_pair, finish, match_size
from .sphere import sphere_weights

__all__ = ["nss"]


def nss(saliency: Tensor, fixations: Tensor, *, sphere: bool = False) -> Tensor:
    """Normalized Scanpath Saliency of the MIT saliency benchmark (``NSS.m``; Peters et al. 2005).

    Definition: the saliency map is resized to the fixation grid (bicubic ``imresize``) and
    standardised, z = (S − mean S)/std S with the unbiased standard deviation (MATLAB's ``std``,
    N − 1); the score is the mean of z over the fixated pixels (each fixated pixel once). A
    constant map has z = 0 everywhere and scores 0 (the benchmark divides 0 by 0 there).

    ``sphere=True`` (equirectangular maps): mean and variance are taken over the sphere, each
    pixel weighted by its solid angle w = cos latitude: μ = Σ w S / Σ w,
    σ² = Σ w (S − μ)² / Σ w · N/(N − 1) (the planar factor, so that equal weights give the planar
    form); the fixated pixels are averaged unweighted (they are samples on the sphere already).
    Salient360!'s toolbox standardises on the plain pixel grid (the planar form).

    Args:
        saliency: (H, W) or (B, H, W) saliency map.
        fixations: binary fixation map of the same layout; non-zero = fixated pixel.
        sphere: solid-angle weights for equirectangular maps.

    Returns:
        () for (H, W) input or (B,) for batched input; NaN for an image without fixations.

    Example:
        >>> s = torch.tensor([[0., 0.], [0., 4.]]); f = torch.tensor([[0, 0], [0, 1]])
        >>> float(nss(s, f))
        1.5
    """
    s, f, batched = check_pair(saliency, fixations, "fixations")
    s = match_size(s, f.shape[-2:])
    h, w = f.shape[-2:]
    n = h * w
    wt = sphere_weights(h, w, s.device, s.dtype) if sphere else torch.ones(h, w, device=s.device, dtype=s.dtype)
    wsum = wt.sum()
    mu = (s * wt).sum(dim=(-2, -1), keepdim=True) / wsum
    var = ((s - mu) ** 2 * wt).sum(dim=(-2, -1), keepdim=True) / wsum * (n / max(n - 1, 1))
    sd = var.sqrt()
    varies = (s.amax(dim=(-2, -1), keepdim=True) > s.amin(dim=(-2, -1), keepdim=True)) & (sd > 0)
    z = torch.where(varies, (s - mu) / torch.where(varies, sd, torch.ones_like(sd)), torch.zeros_like(s))
    m = (f != 0).to(s.dtype)
    count = m.sum(dim=(-2, -1))
    score = (z * m).sum(dim=(-2, -1)) / count
    score = torch.where(count > 0, score, torch.full_like(score, float("nan")))
    return finish(score, batched, saliency)
