"""Graph capture: is the model being traced, and should it use its portable (ONNX) operators?

Two questions the models ask at the few places where eager code and an exported graph differ:

- :func:`is_tracing`: True while ``torch.compile``, ``torch.export``, ``torch.jit.trace`` or an ONNX
  export records the model. Input checks that read tensor values (``bool(torch.isfinite(x).all())``)
  are data-dependent branches a graph cannot hold; they run in eager mode and under TorchScript,
  and are left out of a captured graph (its input was checked by nothing: check it before the call).
- :func:`portable_ops`: True inside :func:`portable` (what ``tools/export.py --onnx`` uses) or a
  legacy ONNX export. Operators ONNX lacks are then replaced by equivalent ones (``hypot`` by
  ``sqrt(a² + b²)``, the complex FFT of the grouping fast path by its direct correlation). Eager,
  scripted and ``torch.export`` runs never take this path, so their bits are unchanged.
"""
from __future__ import annotations

from contextlib import contextmanager
from typing import Iterator, List

import torch
from torch import Tensor

__all__ = ["is_tracing", "portable", "portable_ops", "hypot"]

_PORTABLE: List[bool] = [False]


def is_tracing() -> bool:
    """True while a graph is captured (``torch.compile``, ``torch.export``, ``jit.trace``, ONNX).

    Returns:
        False in eager mode and inside TorchScript (where value checks work as in eager mode).

    Examples:
        >>> is_tracing()
        False
    """
    if torch.jit.is_scripting():
        return False
    return _capturing()


@torch.jit.unused
def _capturing() -> bool:
    return bool(torch.compiler.is_compiling() or torch.jit.is_tracing() or torch.onnx.is_in_onnx_export())


def portable_ops() -> bool:
    """True where the models must use operators every ONNX runtime has (see :func:`portable`).

    Examples:
        >>> portable_ops()
        False
        >>> with portable():
        ...     portable_ops()
        True
    """
    if torch.jit.is_scripting():
        return False
    return _portable()


@torch.jit.unused
def _portable() -> bool:
    return bool(_PORTABLE[0] or torch.onnx.is_in_onnx_export())


@contextmanager
def portable() -> Iterator[None]:
    """Within the block the models trace with ONNX-friendly operators (for ``torch.onnx.export``).

    Examples:
        >>> import torch, avsm_torch
        >>> m = avsm_torch.create_model("russell2014")
        >>> x = torch.rand(1, 3, 48, 64)
        >>> with portable():
        ...     y = m(x).saliency
        >>> bool((y - m(x).saliency).abs().max() <= 1e-5 * y.abs().max())
        True
    """
    previous = _PORTABLE[0]
    _PORTABLE[0] = True
    try:
        yield
    finally:
        _PORTABLE[0] = previous


def hypot(a: Tensor, b: Tensor) -> Tensor:
    """√(a² + b²): ``torch.hypot`` (eager bits), or its plain form under :func:`portable_ops`.

    Shape:
        a, b: broadcastable tensors -> their broadcast shape.

    Examples:
        >>> hypot(torch.tensor([3.0]), torch.tensor([4.0]))
        tensor([5.])
    """
    if portable_ops():
        return torch.sqrt(a * a + b * b)
    return torch.hypot(a, b)
