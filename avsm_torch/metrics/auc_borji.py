"""AUC-Borji: fixated pixels against pixels drawn uniformly from the image (or the sphere)."""
from __future__ import annotations

import torch
from torch import Tensor

from .inputs import check_pair, finish, match_size
from .roc import minmax, sampled_auc
from .sphere import sphere_weights

__all__ = ["auc_borji"]


def auc_borji(saliency: Tensor, fixations: Tensor, *, splits: int = 100, step: float = 0.1, seed: int = 0,
              sphere: bool = False) -> Tensor:
    """AUC-Borji of the MIT saliency benchmark (``AUC_Borji.m``; Bylinskii et al., TPAMI 2018).

    Definition: the saliency map is resized to the fixation grid (bicubic ``imresize``) and
    min-max normalised to [0, 1] (a constant map becomes 0 everywhere; the benchmark returns NaN
    there, this gives 0.5). With N⁺ fixated pixels, each of ``splits`` splits draws N⁺ pixels
    uniformly from the whole image, with replacement (fixated pixels included), as negatives; the
    thresholds are 0, ``step``, 2·``step``, … ≤ 1 from high to low; TPR = fraction of fixated
    values ≥ t, FPR = fraction of drawn values ≥ t; the curve (0, 0) → points → (1, 1) is
    integrated by the trapezoid rule, and the score is the mean over the splits. Ties count as
    above the threshold (≥), as in the benchmark.

    Sampling: a CPU ``torch.Generator`` seeded with ``seed`` draws the indices for each image in
    turn, so a score is the same on every device and run (not MATLAB's ``randi`` stream).

    ``sphere=True`` (equirectangular maps): the negatives are drawn with probability proportional
    to each pixel's solid angle (cos latitude), i.e. uniformly on the sphere; Salient360!'s toolbox
    has no AUC-Borji of its own (its sphere-aware metrics are CC, KLD and SIM).

    Args:
        saliency: (H, W) or (B, H, W) saliency map.
        fixations: binary fixation map of the same layout; non-zero = fixated pixel.
        splits: number of random negative sets (benchmark: 100).
        step: threshold step on the [0, 1] map (benchmark: 0.1).
        seed: seed of the negative sampling.
        sphere: solid-angle sampling for equirectangular maps.

    Returns:
        () for (H, W) input or (B,) for batched input; NaN for an image without fixations.
    """
    if int(splits) < 1:
        raise ValueError(f"splits: expected a positive number of splits, got {splits}")
    if not (0.0 < float(step) <= 1.0):
        raise ValueError(f"step: expected a threshold step in (0, 1], got {step}")
    s, f, batched = check_pair(saliency, fixations, "fixations")
    s = minmax(match_size(s, f.shape[-2:]))
    h, w = f.shape[-2:]
    gen = torch.Generator().manual_seed(int(seed))
    prob = sphere_weights(h, w, dtype=torch.float64).reshape(-1) if sphere else None
    scores = []
    for b in range(s.shape[0]):
        sv = s[b].reshape(-1)
        pos = sv[(f[b] != 0).reshape(-1)]
        n = pos.numel()
        if n == 0:
            scores.append(torch.full((), float("nan"), dtype=s.dtype, device=s.device))
            continue
        if prob is None:
            idx = torch.randint(0, sv.numel(), (int(splits), n), generator=gen)
        else:
            idx = torch.multinomial(prob, int(splits) * n, replacement=True, generator=gen).reshape(int(splits), n)
        scores.append(sampled_auc(pos, sv[idx.to(sv.device)], float(step)))
    return finish(torch.stack(scores), batched, saliency)
