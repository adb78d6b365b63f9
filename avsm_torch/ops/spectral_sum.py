"""Σ_c X̂_c·K̂_c over a bank of spectra in one pass: the frequency-domain sum of the correlations.

The grouping cells' interiors (and every tile of them on large levels) multiply the spectra of
their 2·n_orient input planes by the kernel spectra and sum over the planes before one inverse
transform. As torch operators that is a product of all planes (a temporary as large as the
spectra) and a reduction over it; :func:`product_sum` reads each spectrum once and writes only
the sum: 1.14 → 0.37 ms per sub-channel on the first level of a 480×640 frame (float32, 2 threads).

The native form is a numba kernel (compiled on first use, cached on disk), in the spectra's own
precision and without fast-math; its complex products round differently from torch's vectorised
ones (~1e-7 of the value in float32), so it serves every caller alike: the core's native and
torch paths keep giving the same bits. ``AVSM_NATIVE=0``, autograd, other devices, TorchScript and
captured graphs use the torch operators.
"""
from __future__ import annotations

from typing import Any, Dict

import torch
from torch import Tensor

from . import numba_pool
from .tracing import is_tracing

__all__ = ["product_sum"]

_KERNEL: Dict[str, Any] = {}


def _kernel() -> Any:
    if "psum" not in _KERNEL:
        import numba
        from numba import njit, prange

        @njit(parallel=True, cache=True, nogil=True, boundscheck=False)
        def psum(x, k, out):  # pragma: no cover - compiled
            # x (N, C, H, W'), k (C, H, W'), out (N, H, W'): the planes summed in order 0 .. C-1
            n_items = x.shape[0]
            c_n = k.shape[0]
            h = k.shape[1]
            w = k.shape[2]
            for t in prange(n_items * h):
                i = t // h
                y = t - i * h
                for j in range(w):
                    out[i, y, j] = x[i, 0, y, j] * k[0, y, j]
                for c in range(1, c_n):
                    for j in range(w):
                        out[i, y, j] += x[i, c, y, j] * k[c, y, j]

        _KERNEL["psum"] = psum
        _KERNEL["numba"] = numba
    return _KERNEL["psum"]


def _native_here(spec: Tensor, kernels: Tensor) -> bool:
    if spec.device.type != "cpu" or spec.dtype not in (torch.complex64, torch.complex128) or kernels.dtype != spec.dtype:
        return False
    if torch.is_grad_enabled() and (spec.requires_grad or kernels.requires_grad):
        return False
    if spec.dim() != 4 or kernels.dim() != 3 or spec.shape[1] != kernels.shape[0] or spec.shape[1] < 1:
        return False
    return not is_tracing() and numba_pool.available()


def product_sum(spec: Tensor, kernels: Tensor) -> Tensor:
    """Σ_c spec[:, c]·kernels[c]: (N, C, H, W') complex spectra and (C, H, W') kernel spectra
    to (N, H, W'), the same as ``(spec * kernels).sum(dim=1)`` up to the rounding of the products.

    Examples:
        >>> import torch
        >>> s = torch.randn(2, 3, 4, 5, dtype=torch.complex64)
        >>> k = torch.randn(3, 4, 5, dtype=torch.complex64)
        >>> bool(torch.allclose(product_sum(s, k), (s * k).sum(dim=1), atol=1e-5))
        True
    """
    if not _native_here(spec, kernels):
        return (spec * kernels).sum(dim=1)
    kernel = _kernel()
    out = torch.empty(spec.shape[0], spec.shape[2], spec.shape[3], dtype=spec.dtype)
    with numba_pool.LOCK, numba_pool.threads(_KERNEL["numba"]):
        kernel(spec.contiguous().numpy(), kernels.contiguous().numpy(), out.numpy())
    return out
