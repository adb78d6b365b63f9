"""Information gain: bits per fixation that the saliency map adds to a baseline density."""
from __future__ import annotations

import torch
from torch import Tensor

from .inputs import MATLAB_EPS, as_batch, check_pair, finish, match_size
from .kld import as_distribution
from .roc import minmax
from .sphere import sphere_weights

__all__ = ["information_gain"]


def information_gain(saliency: Tensor, fixations: Tensor, baseline: Tensor, *, sphere: bool = False,
                     rescale: bool = True) -> Tensor:
    """Information gain over a baseline (Kümmerer et al., PNAS 2015; the MIT benchmark's ``InfoGain.m``).

    Definition: the saliency map and the baseline are resized to the fixation grid (bicubic
    ``imresize``); with ``rescale=True`` (the benchmark) each is min-max normalised to [0, 1]
    (a constant map becomes uniform), then divided by its sum, giving pixel probabilities p and
    b; the score is the mean over fixated pixels of log₂(ε + p) − log₂(ε + b), ε = MATLAB's
    ``eps`` (2.220446049250313e-16): bits per fixation. ``rescale=False`` skips the min-max step,
    for maps that already are densities (pysaliency's form, with the same ε).

    ``sphere=True`` (equirectangular maps): p and b are the probabilities of each pixel's patch
    of the sphere, map × solid angle (cos latitude) normalised to sum 1. The solid angle cancels
    in log p − log b, so the score is that of densities per steradian (Salient360!'s toolbox has
    no information gain).

    Args:
        saliency: (H, W) or (B, H, W) saliency map.
        fixations: binary fixation map of the same layout; non-zero = fixated pixel.
        baseline: baseline map with the batch layout of ``saliency`` and any size (e.g. a centre
            bias or the fixations of all other images, blurred); resized to the fixation grid like
            the saliency map (best given on that grid: a coarser one blurs the baseline).
        sphere: solid-angle weights for equirectangular maps.
        rescale: min-max normalise both maps first (the benchmark).

    Returns:
        () for (H, W) input or (B,) for batched input; NaN for an image without fixations.
    """
    s, f, batched = check_pair(saliency, fixations, "fixations")
    b, b_batched = as_batch(baseline, "baseline")
    if b_batched != batched or b.shape[0] != s.shape[0]:
        raise ValueError(f"baseline: expected the batch layout of saliency {tuple(saliency.shape)}, "
                         f"got shape {tuple(baseline.shape)}")
    b = b.to(device=s.device, dtype=s.dtype)
    size = f.shape[-2:]
    s, b = match_size(s, size), match_size(b, size)
    h, w = size
    wt = sphere_weights(h, w, s.device, s.dtype) if sphere else torch.ones(h, w, device=s.device, dtype=s.dtype)

    def probabilities(x: Tensor) -> Tensor:
        if rescale:
            x = minmax(x)
            flat = (x.amax(dim=(-2, -1), keepdim=True) == 0).expand_as(x)
            x = torch.where(flat, torch.ones_like(x), x)
        elif bool((x < 0).any()):
            raise ValueError("saliency, baseline: expected non-negative densities with rescale=False, "
                             f"got a minimum of {float(x.min()):.4g}")
        return as_distribution(x, wt)

    gain = torch.log2(MATLAB_EPS + probabilities(s)) - torch.log2(MATLAB_EPS + probabilities(b))
    m = (f != 0).to(s.dtype)
    count = m.sum(dim=(-2, -1))
    score = (gain * m).sum(dim=(-2, -1)) / count
    score = torch.where(count > 0, score, torch.full_like(score, float("nan")))
    return finish(score, batched, saliency)
