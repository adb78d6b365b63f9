"""A band of the real DFT as one matrix product: the complex-free form of ``torch.fft.rfft``.

ONNX runtimes have no complex tensors; under :func:`~avsm_torch.ops.tracing.portable_ops` the
audio beamformer takes its band spectrum from :func:`band_dft` instead of ``torch.fft.rfft``.
"""
from __future__ import annotations

import math

import torch
from torch import Tensor

__all__ = ["band_dft_basis", "band_dft"]


def band_dft_basis(num_samples: int, k_lo: int, k_hi: int, dtype: torch.dtype = torch.float64, device: torch.device = torch.device("cpu")) -> Tensor:
    """Real basis B (T, 2K) with x @ B = (Re X[k], Im X[k]) interleaved for k = k_lo..k_hi.

    Built in float64 (angles reduced modulo T exactly in integers), then cast to ``dtype``.

    Examples:
        >>> b = band_dft_basis(8, 1, 2)
        >>> b.shape
        torch.Size([8, 4])
    """
    n = torch.arange(num_samples, dtype=torch.int64)
    k = torch.arange(k_lo, k_hi + 1, dtype=torch.int64)
    phase = (n[:, None] * k[None, :]) % num_samples  # exact integer reduction of k·n mod T
    ang = phase.to(torch.float64) * (2.0 * math.pi / num_samples)
    basis = torch.stack([torch.cos(ang), -torch.sin(ang)], dim=-1).reshape(num_samples, 2 * (k_hi - k_lo + 1))
    return basis.to(dtype=dtype, device=device)


def band_dft(x: Tensor, k_lo: int, k_hi: int) -> Tensor:
    """``torch.view_as_real(torch.fft.rfft(x)[..., k_lo:k_hi + 1])`` flattened, without complex numbers.

    Shape:
        x: (..., T) real -> (..., 2K), K = k_hi - k_lo + 1, (Re, Im) of each bin in turn.

    Examples:
        >>> x = torch.randn(2, 16, dtype=torch.float64)
        >>> ref = torch.view_as_real(torch.fft.rfft(x)[:, 2:5]).reshape(2, -1)
        >>> bool(torch.allclose(band_dft(x, 2, 4), ref))
        True
    """
    return torch.matmul(x, band_dft_basis(x.shape[-1], k_lo, k_hi, x.dtype, x.device))
