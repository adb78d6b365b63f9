"""AUC-Judd: area under the ROC curve of fixated pixels against all other pixels."""
from __future__ import annotations

import torch
from torch import Tensor

from .inputs import check_pair, finish, match_size
from .roc import minmax, trapz
from .sphere import sphere_weights

__all__ = ["auc_judd"]


def auc_judd(saliency: Tensor, fixations: Tensor, *, sphere: bool = False) -> Tensor:
    """AUC-Judd of the MIT saliency benchmark (``AUC_Judd.m``; Bylinskii et al., TPAMI 2018).

    Definition: the saliency map is resized to the fixation grid (bicubic ``imresize``) and
    min-max normalised. The thresholds are the distinct saliency values at the fixated pixels,
    in descending order; at threshold t the true-positive rate is the fraction of fixated pixels
    with value ≥ t and the false-positive rate the fraction of non-fixated pixels with value ≥ t.
    The curve (0, 0) → points → (1, 1) is integrated by the trapezoid rule.

    Tie rule: the benchmark adds uniform noise of amplitude 1e-7 (``jitter``) to break ties at
    random; here tied values form one threshold (one point of the curve) instead, so the score is
    deterministic. Where the values at the fixations are distinct this is the benchmark's curve
    without jitter, point for point; a constant map gives exactly 0.5.

    The thresholds sit only at fixated values, so the first segment gives each non-fixated pixel
    above every fixation half a fixation's credit: AUC(S) + AUC(−S) = 1 + (1 − (n₀ + n₁)/(2N⁻))/N⁺
    for distinct values (N⁺ fixations, N⁻ other pixels, n₀ above and n₁ below all fixations),
    i.e. 1 − AUC up to O(1/N⁺).

    ``sphere=True`` (equirectangular maps): each non-fixated pixel counts with its solid angle
    (cos latitude) in the false-positive rate, so the negatives are uniform on the sphere; the
    fixated pixels count once each (they are samples of the viewers' distribution already).
    Salient360!'s toolbox scores AUC-Judd on the plain pixel grid (the planar form).

    Args:
        saliency: (H, W) or (B, H, W) saliency map, any real values; another size than
            ``fixations`` is resized to it.
        fixations: binary fixation map of the same layout; non-zero = fixated pixel.
        sphere: solid-angle weights for equirectangular maps.

    Returns:
        () for (H, W) input or (B,) for batched input; NaN for an image without fixations.

    Example:
        >>> s = torch.tensor([[0.9, 0.1], [0.5, 0.3]]); f = torch.tensor([[1, 0], [0, 0]])
        >>> float(auc_judd(s, f))
        1.0
    """
    s, f, batched = check_pair(saliency, fixations, "fixations")
    s = minmax(match_size(s, f.shape[-2:]))
    fix = f != 0
    w = sphere_weights(f.shape[-2], f.shape[-1], s.device, s.dtype) if sphere else torch.ones_like(s[0])
    scores = []
    for b in range(s.shape[0]):
        sv, m = s[b].reshape(-1), fix[b].reshape(-1)
        pos = sv[m]
        if pos.numel() == 0:
            scores.append(torch.full((), float("nan"), dtype=s.dtype, device=s.device))
            continue
        neg, wn = sv[~m], w.reshape(-1)[~m]
        thr = torch.unique(pos).flip(0)  # distinct fixated values, descending
        pos_sorted = torch.sort(pos).values
        tp = (pos.numel() - torch.searchsorted(pos_sorted, thr, right=False)).to(s.dtype) / pos.numel()
        if neg.numel() == 0:
            fp = torch.zeros_like(tp)
        else:
            order = torch.argsort(neg)
            neg_sorted, w_sorted = neg[order], wn[order]
            tail = torch.flip(torch.cumsum(torch.flip(w_sorted, [0]), 0), [0])  # Σ w of values ≥ neg_sorted[k]
            tail = torch.cat([tail, tail.new_zeros(1)])
            fp = tail[torch.searchsorted(neg_sorted, thr, right=False)] / tail[0]
        zero, one = tp.new_zeros(1), tp.new_ones(1)
        scores.append(trapz(torch.cat([zero, fp, one]), torch.cat([zero, tp, one])))
    return finish(torch.stack(scores), batched, saliency)
