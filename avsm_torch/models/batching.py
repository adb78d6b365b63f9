"""Mixed-size batches: a list of (3, H, W) images in, a list of per-image outputs out.

The models' pyramids, kernels and normalisations are per image, so zero-padding images of
different sizes to one tensor would change their maps. :func:`run_image_list` groups the images
by size, runs one batched call per size, and returns, in input order, for each image exactly the
output of the model on that image alone (batch dimension 1).
"""
from __future__ import annotations

from typing import Any, Callable, Dict, List, Mapping, Optional, Sequence, Tuple

import torch
from torch import Tensor

__all__ = ["run_image_list", "select_batch"]


def select_batch(out: Any, i: int) -> Any:
    """Element ``i`` of a batched output (tensors, dicts, lists and NamedTuples of them), batch dim kept.

    Examples:
        >>> select_batch({"a": torch.zeros(3, 1, 2)}, 1)["a"].shape
        torch.Size([1, 1, 2])
    """
    if isinstance(out, Tensor):
        return out[i : i + 1]
    if isinstance(out, tuple) and hasattr(out, "_fields"):
        return type(out)(*[select_batch(v, i) for v in out])
    if isinstance(out, Mapping):
        return {k: select_batch(v, i) for k, v in out.items()}
    if isinstance(out, (list, tuple)):
        return type(out)(select_batch(v, i) for v in out)
    return out


def _check_image(x: Any, name: str) -> Tensor:
    if not isinstance(x, Tensor):
        raise TypeError(f"{name}: expected a torch.Tensor (3, H, W), got {type(x).__name__}")
    if x.dim() != 3:
        raise ValueError(f"{name}: expected an image (3, H, W) in a list input, got shape {list(x.shape)}")
    return x


def run_image_list(
    fn: Callable[..., Any], images: Sequence[Any], extras: Optional[Mapping[str, Optional[Sequence[Any]]]] = None, name: str = "x"
) -> List[Any]:
    """Run ``fn`` on images of mixed sizes, one batched call per size.

    Args:
        fn: the model's batched forward, ``fn(batch, **extras_batch)``.
        images: a non-empty list of (3, H, W) tensors.
        extras: per-image companions (e.g. ``next_frame``): name → list as long as ``images``
            (each element a tensor without batch dimension), or None (not given).
        name: the argument's name in error messages.

    Returns:
        A list of ``len(images)`` outputs, each the output of ``fn`` on that image alone.
    """
    if len(images) == 0:
        raise ValueError(f"{name}: expected a non-empty list of (3, H, W) images, got an empty list")
    imgs = [_check_image(x, f"{name}[{i}]") for i, x in enumerate(images)]
    given: Dict[str, Sequence[Any]] = {}
    for key, seq in (extras or {}).items():
        if seq is None:
            continue
        if isinstance(seq, Tensor) or not isinstance(seq, (list, tuple)) or len(seq) != len(imgs):
            raise ValueError(f"{key}: with a list {name}, expected a list of {len(imgs)} per-image tensors, got {type(seq).__name__}")
        given[key] = seq
    groups: Dict[Tuple[Any, ...], List[int]] = {}
    for i, x in enumerate(imgs):
        key = (tuple(x.shape), x.dtype, x.device) + tuple(tuple(given[k][i].shape) for k in sorted(given))
        groups.setdefault(key, []).append(i)
    results: List[Any] = [None] * len(imgs)
    for idx in groups.values():
        batch = torch.stack([imgs[i] for i in idx])
        kwargs = {k: torch.stack([seq[i] for i in idx]) for k, seq in given.items()}
        out = fn(batch, **kwargs)
        for j, i in enumerate(idx):
            results[i] = select_batch(out, j)
    return results
