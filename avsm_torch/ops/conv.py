"""Direct 2-D correlation laid out for speed and bounded memory at every frame size.

:func:`correlate2d` is ``F.conv2d`` (a correlation: no kernel flip) with two CPU fixes that the
plain call lacks, measured on a 2-core x86 CPU:

- **float32 / half on the CPU go through oneDNN in ``channels_last``.** In NCHW, a correlation
  such as (9, 2, H, W) with an (8, 2, 13, 13) bank runs at 20-40 GFLOP/s up to 680×905 and falls
  to 0.6 GFLOP/s at 960×1280 (a 200 s call); in ``channels_last`` the same call runs at
  100-130 GFLOP/s at every size from 240×320 to 4K.
- **float64 on the CPU is tiled.** float64 convolution does not use oneDNN; it unfolds the whole
  input into an im2col buffer of (kernel area × pixels × 8 bytes) per plane (28.7 GB for a
  19×19 bank on five 1411×1411 planes). Here the output is computed in bands of rows (and
  chunks of the batch) whose buffer stays under ``max_buffer_bytes``, so memory is O(pixels).
  Each output value is the same dot product as in the untiled call.
- **Large float32 outputs are computed in batch chunks** of at most ``max_buffer_bytes``, so the
  channels-last result and its NCHW copy exist for one chunk at a time, not for the whole batch.

Elsewhere (CUDA, other dtypes) it is ``F.conv2d`` as it is.
"""
from __future__ import annotations

import torch
import torch.nn.functional as F
from torch import Tensor

__all__ = ["correlate2d", "MAX_BUFFER_BYTES"]

#: Largest im2col buffer the tiled float64 path builds (bytes).
MAX_BUFFER_BYTES = 256 * 2**20


def _tiled(x: Tensor, weight: Tensor, groups: int, max_buffer_bytes: int) -> Tensor:
    """Valid correlation of the already padded ``x`` in batch chunks and row bands."""
    n, cin, hp, wp = x.shape[0], x.shape[1], x.shape[2], x.shape[3]
    kh, kw = weight.shape[2], weight.shape[3]
    ho, wo = hp - kh + 1, wp - kw + 1
    per_row = cin * kh * kw * wo * x.element_size()  # im2col bytes per output row and plane
    rows = max(1, max_buffer_bytes // max(per_row, 1))
    if rows >= ho * n:
        return F.conv2d(x, weight, groups=groups)
    # whole planes in batch chunks where a plane fits the buffer, else one plane in row bands
    chunk = max(1, min(n, rows // max(ho, 1)))
    band = ho if rows >= ho else rows
    out = torch.empty(n, weight.shape[0], ho, wo, dtype=x.dtype, device=x.device)
    for i in range(0, n, chunk):
        for r in range(0, ho, band):
            r1 = min(ho, r + band)
            out[i : i + chunk, :, r:r1] = F.conv2d(x[i : i + chunk, :, r : r1 + kh - 1], weight, groups=groups)
    return out


def correlate2d(
    x: Tensor,
    weight: Tensor,
    padding: int = 0,
    groups: int = 1,
    max_buffer_bytes: int = MAX_BUFFER_BYTES,
) -> Tensor:
    """``F.conv2d(x, weight, padding=padding, groups=groups)`` with a fast, memory-bounded CPU layout.

    Args:
        x: (N, C_in, H, W) input.
        weight: (C_out, C_in / groups, kh, kw) kernels (cast to ``x``'s dtype).
        padding: zero padding on every side.
        groups: as in ``F.conv2d``.
        max_buffer_bytes: bound on the im2col buffer of the tiled float64 CPU path.

    Returns:
        (N, C_out, H + 2·padding − kh + 1, W + 2·padding − kw + 1), contiguous (NCHW).
    """
    w = weight.to(x.dtype)
    if x.device.type != "cpu":
        return F.conv2d(x, w, padding=padding, groups=groups)
    if x.dtype == torch.float64:
        if padding > 0:
            x = F.pad(x, [padding, padding, padding, padding])
        return _tiled(x, w, groups, max_buffer_bytes)
    if x.dtype in (torch.float32, torch.float16, torch.bfloat16):
        wc = w.contiguous(memory_format=torch.channels_last)
        n = x.shape[0]
        ho = x.shape[2] + 2 * padding - w.shape[2] + 1
        wo = x.shape[3] + 2 * padding - w.shape[3] + 1
        per_item = w.shape[0] * ho * wo * x.element_size()
        chunk = max(1, min(n, max_buffer_bytes // max(per_item, 1)))
        if chunk >= n:
            y = F.conv2d(x.contiguous(memory_format=torch.channels_last), wc, padding=padding, groups=groups)
            return y.contiguous()
        # large outputs: batch chunks, so that the channels-last result and its NCHW copy
        # never both exist for the whole batch
        out = torch.empty(n, w.shape[0], ho, wo, dtype=x.dtype, device=x.device)
        for i in range(0, n, chunk):
            xi = x[i : i + chunk].contiguous(memory_format=torch.channels_last)
            out[i : i + chunk] = F.conv2d(xi, wc, padding=padding, groups=groups)
        return out
    return F.conv2d(x, w, padding=padding, groups=groups)
