"""Precision that follows the module: fixed kernels kept in float64 and re-cast on every dtype change.

The fixed weights of every stage are built in float64 on the host. :func:`register_fixed`
registers such a tensor as a buffer (cast to the stage's working dtype) and keeps its float64
*master* beside it. :class:`FixedPrecision`, mixed into the top-level models, re-casts every
fixed buffer of the module tree from its master whenever ``.to(dtype)``, ``.double()``,
``.float()``, ``.half()`` … change its dtype, so ``create_model(name).double()`` holds the same
bits as ``create_model(name, dtype="float64")`` (casting float32-rounded kernels to float64
would keep the float32 rounding).

Half precision: the arithmetic of the proto-object core does not hold in float16/bfloat16
(min–max normalisation, DoG and Gabor energies, the iterative normalisations overflow or lose
the map). A model moved to ``torch.float16`` or ``torch.bfloat16`` therefore keeps its fixed
buffers in float32 and computes in float32 (:func:`compute_dtype`); it takes half inputs and
returns its maps in the half dtype (:func:`interface_dtype` is the dtype of the outputs).

Example:
    >>> import torch
    >>> from torch import nn
    >>> class Blur(FixedPrecision, nn.Module):
    ...     def __init__(self):
    ...         super().__init__()
    ...         register_fixed(self, "weight", torch.full((3,), 1.0 / 3.0, dtype=torch.float64), dtype=torch.float32)
    >>> Blur().double().weight.dtype
    torch.float64
"""
from __future__ import annotations

from typing import Callable, Dict, Optional

import torch
from torch import Tensor, nn

__all__ = ["HALF_DTYPES", "register_fixed", "fixed_buffers", "compute_dtype", "FixedPrecision"]

#: Dtypes a model accepts as its interface but computes in float32.
HALF_DTYPES = (torch.float16, torch.bfloat16)
_MASTERS = "_fixed_masters"


def register_fixed(module: nn.Module, name: str, value: Tensor, dtype: Optional[torch.dtype] = None,
                   persistent: bool = False) -> None:
    """Register ``value`` as the fixed buffer ``name`` of ``module`` and keep its float64 master.

    Args:
        module: the stage that owns the buffer.
        name: the buffer's attribute name.
        value: the weights, built in float64 (any floating dtype is promoted to float64 for the master).
        dtype: dtype of the buffer as registered (default: ``value``'s own dtype).
        persistent: whether the buffer is part of the ``state_dict`` (default False: it is rebuilt
            from the configuration).
    """
    if not isinstance(value, Tensor) or not value.is_floating_point():
        raise TypeError(f"value: expected a floating-point tensor for the fixed buffer {name!r}, got "
                        f"{type(value).__name__ if not isinstance(value, Tensor) else value.dtype}")
    master = value.detach().to("cpu", torch.float64).clone()
    masters: Dict[str, Tensor] = module.__dict__.setdefault(_MASTERS, {})
    masters[name] = master
    module.register_buffer(name, value.detach().clone().to(value.dtype if dtype is None else dtype), persistent=persistent)


def fixed_buffers(module: nn.Module) -> Dict[str, Tensor]:
    """The float64 masters of ``module``'s own fixed buffers, name → (host) tensor."""
    return dict(module.__dict__.get(_MASTERS, {}))


def compute_dtype(dtype: torch.dtype) -> torch.dtype:
    """The dtype a stage computes in when its interface dtype is ``dtype`` (float32 for half dtypes).

    TorchScript-compatible.
    """
    if dtype == torch.float16 or dtype == torch.bfloat16:
        return torch.float32
    return dtype


class FixedPrecision:
    """Mixin for a top-level ``nn.Module``: dtype changes re-cast fixed buffers from their float64 masters.

    Put it before ``nn.Module`` in the bases (``class Model(FixedPrecision, nn.Module)``). After the
    ordinary ``_apply`` (which ``.to()``, ``.double()``, ``.half()``, ``.cuda()`` … use), every
    fixed buffer of the tree whose dtype changed is replaced by its master cast to the new dtype
    (to float32 for float16/bfloat16) on the buffer's device, and the per-size caches of the
    stages (``_cache`` dicts) are emptied, so nothing computed from the old weights survives.
    """

    def _apply(self, fn: Callable[[Tensor], Tensor], *args, **kwargs):  # type: ignore[override]
        mods = list(self.modules())  # type: ignore[attr-defined]
        before = [{n: m._buffers[n].dtype for n in m.__dict__.get(_MASTERS, {}) if m._buffers.get(n) is not None}
                  for m in mods]
        out = super()._apply(fn, *args, **kwargs)  # type: ignore[misc]
        changed = False
        for m, old in zip(mods, before):
            for name, master in m.__dict__.get(_MASTERS, {}).items():
                buf = m._buffers.get(name)
                if buf is None:
                    continue
                want = compute_dtype(buf.dtype)
                if buf.dtype != old.get(name) or want != buf.dtype:
                    m._buffers[name] = master.to(want).to(buf.device)
                    changed = True
        if changed:
            for m in mods:
                cache = m.__dict__.get("_cache")
                if isinstance(cache, dict):
                    cache.clear()
        return out
