"""Shuffled AUC: fixated pixels against the fixations of other images (centre bias cancels)."""
from __future__ import annotations

import torch
from torch import Tensor

from .inputs import as_batch, check_pair, finish, match_size
from .roc import minmax, sampled_auc

__all__ = ["auc_shuffled"]


def auc_shuffled(saliency: Tensor, fixations: Tensor, other_fixations: Tensor, *, splits: int = 100,
                 step: float = 0.1, seed: int = 0, sphere: bool = False) -> Tensor:
    """Shuffled AUC of the MIT saliency benchmark (``AUC_shuffled.m``; Bylinskii et al., TPAMI 2018).

    Definition: as :func:`~avsm_torch.metrics.auc_borji`, except that the negatives of each split
    are the saliency values at min(N⁺, N°) pixels drawn without replacement (a random permutation)
    from the N° pixels fixated in ``other_fixations`` (the union of other images' fixations), and
    FPR is divided by that count. A map that only encodes the centre bias scores about 0.5.

    Sampling: a CPU ``torch.Generator`` seeded with ``seed`` draws one permutation per split.

    ``sphere``: accepted for a uniform call signature and without effect: the negatives are
    fixations, which are already distributed over the sphere as viewers look, so the planar and
    the sphere-uniform forms coincide (Salient360!'s toolbox has no shuffled AUC).

    Args:
        saliency: (H, W) or (B, H, W) saliency map.
        fixations: binary fixation map of the same layout; non-zero = fixated pixel.
        other_fixations: binary map of other images' fixations, the shape of ``fixations``.
        splits, step, seed: as for :func:`~avsm_torch.metrics.auc_borji`.

    Returns:
        () for (H, W) input or (B,) for batched input; NaN where either map has no fixations.
    """
    if int(splits) < 1:
        raise ValueError(f"splits: expected a positive number of splits, got {splits}")
    if not (0.0 < float(step) <= 1.0):
        raise ValueError(f"step: expected a threshold step in (0, 1], got {step}")
    s, f, batched = check_pair(saliency, fixations, "fixations")
    o, _ = as_batch(other_fixations, "other_fixations")
    if o.shape != f.shape:
        raise ValueError(f"other_fixations: expected the shape of fixations {tuple(fixations.shape)}, "
                         f"got {tuple(other_fixations.shape)}")
    s = minmax(match_size(s, f.shape[-2:]))
    o = o.to(s.device)
    gen = torch.Generator().manual_seed(int(seed))
    scores = []
    for b in range(s.shape[0]):
        sv = s[b].reshape(-1)
        pos = sv[(f[b] != 0).reshape(-1)]
        others = torch.nonzero((o[b] != 0).reshape(-1)).reshape(-1)
        if pos.numel() == 0 or others.numel() == 0:
            scores.append(torch.full((), float("nan"), dtype=s.dtype, device=s.device))
            continue
        k = min(pos.numel(), others.numel())
        perm = torch.argsort(torch.rand(int(splits), others.numel(), generator=gen), dim=1)[:, :k]
        scores.append(sampled_auc(pos, sv[others[perm.to(others.device)]], float(step)))
    return finish(torch.stack(scores), batched, saliency)
