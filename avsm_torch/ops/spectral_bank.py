"""FFT correlation of input planes with banks of kernels: one forward transform per input plane
shared by all of its kernels, one inverse transform per output plane.

Where one input plane feeds many kernels (the level bank: a map read by the DoG and eight edge
Gabors of 19×19; border ownership: a CS plane read by four von Mises side kernels of 13×13) the
direct correlation costs kh·kw multiply-adds per output value, the FFT a few per value and
transform. Measured on a 2-core x86 CPU in float32 (nine sub-channels, 13×13 side kernels, against
:func:`~avsm_torch.ops.conv.correlate2d` in ``channels_last``): 2.2× faster at 60×80, 2–2.5×
at 240×320 and 480×640, 1.5× at 960×1280; slower below ~40 pixels a side. In float64 (no oneDNN)
the gain is larger still. The result is the same correlation up to rounding (≈1e-16 of the peak
in float64, ≈1e-7 in float32).

Spectra are computed (:func:`~avsm_torch.ops.spectral.kernel_spectra`, in the input's precision) from the kernel buffer and cached per transform size, dtype and
device (up to :data:`~avsm_torch.ops.spectral.SPECTRUM_CACHE_BYTES` per module); transform lengths are 2·3·5-smooth. Work runs in chunks of items (and, on very large
planes, of kernels) whose spectra stay under ``max_buffer_bytes``, so memory is O(pixels).
"""
from __future__ import annotations

from typing import Dict, Optional

import torch.nn.functional as F

import torch
from torch import Tensor, nn

from ..precision import register_fixed
from . import spectral
from .spectral import irfft2, kernel_spectra, keep_spectrum, fft_size, tile_spans

__all__ = ["SpectralBank", "SPECTRAL_BUFFER_BYTES"]

#: Bound on the spectra (products and inverse transforms) of one chunk (bytes). Batched
#: transforms of many large planes run at a fraction of the per-plane speed of a few (cache):
#: on a 2-core AVX-512 CPU in float32 a (3, 8, 360, 241) inverse took 16.8 ms against 3 × 1.5 ms
#: one item at a time. At 2 MiB the large levels go one item (and one or two kernels) at a time and
#: the small levels stay batched: whole frames 7-13 % faster than with 32 MiB from 128×256 to
#: 480×640 (russell2014, avsm1), 3 % at 960×1920, with less memory.
SPECTRAL_BUFFER_BYTES = 2 * 2**20
#: Bound on the contiguous scratch through which a strided ``out`` receives all its planes in one
#: copy (bytes): 44 MB for the second level of a 480×640 frame's side table; larger levels write
#: group by group as before.
SCRATCH_BYTES = 128 * 2**20


class SpectralBank(nn.Module):
    """Correlation of each input plane with its own bank of kernels, through the FFT.

    Args:
        kernels: (C, M, kh, kw) real kernels: plane c of the input is correlated with
            ``kernels[c, 0..M-1]`` (no sum over planes).
        max_buffer_bytes: bound on the spectra of one chunk.

    Shape:
        - Input: (N, C, H, W)
        - Output: (N, C, M, H', W') with, for ``mode="same"``, zero padding of (kh//2, kw//2)
          and H' = H, W' = W; for ``mode="valid"`` (the input already padded),
          H' = H − kh + 1, W' = W − kw + 1.

    Example:
        >>> bank = SpectralBank(torch.ones(1, 2, 3, 3, dtype=torch.float64))
        >>> bank(torch.ones(1, 1, 5, 5, dtype=torch.float64), "valid").shape
        torch.Size([1, 1, 2, 3, 3])
    """

    __annotations__ = {"_cache": Dict[str, Tensor]}

    def __init__(self, kernels: Tensor, max_buffer_bytes: int = SPECTRAL_BUFFER_BYTES) -> None:
        super().__init__()
        if kernels.dim() != 4:
            raise ValueError(f"kernels: expected (C, M, kh, kw), got shape {list(kernels.shape)}")
        register_fixed(self, "kernels", kernels)
        self.n_in = int(kernels.shape[0])
        self.n_out = int(kernels.shape[1])
        self.kh = int(kernels.shape[2])
        self.kw = int(kernels.shape[3])
        self.max_buffer_bytes = int(max_buffer_bytes)
        self.scratch_bytes = int(SCRATCH_BYTES)
        self.dft_min_points = int(spectral.DFT_MIN_POINTS)
        self.tile = int(spectral.TILE)
        self.tile_min_points = int(spectral.TILE_MIN_POINTS)
        self._cache = torch.jit.annotate(Dict[str, Tensor], {})

    def _spectrum(self, fh: int, fw: int, centred: bool, x: Tensor) -> Tensor:
        """conj(rfft2(kernel)) of every kernel, (C, M, fh, fw//2 + 1); centred kernels (for
        'same' mode) sit circularly on the origin."""
        key = ("c" if centred else "v") + str(fh) + "x" + str(fw) + str(x.dtype) + str(x.device)
        if key in self._cache:
            return self._cache[key]
        real = torch.float64 if x.dtype == torch.float64 else torch.float32
        k = self.kernels.to(device=x.device).reshape(self.n_in * self.n_out, self.kh, self.kw)
        spec = kernel_spectra(k, fh, fw, centred, real, self.dft_min_points).view(self.n_in, self.n_out, fh, fw // 2 + 1)
        return keep_spectrum(self._cache, key, spec)

    def forward(self, x: Tensor, mode: str = "same", out: Optional[Tensor] = None) -> Tensor:
        """Correlations of ``x``; written into ``out`` (N, C, M, H', W', any strides) when given,
        so that a caller's layout (e.g. a pixel-major table) costs no second copy."""
        if x.dim() != 4 or x.shape[1] != self.n_in:
            raise ValueError(f"x: expected (N, {self.n_in}, H, W), got shape {list(x.shape)}")
        n, h, w = x.shape[0], x.shape[2], x.shape[3]
        if mode == "same" and h * w >= self.tile_min_points:
            # large planes: zero-padded explicitly, then valid tile by tile (below)
            x = F.pad(x, [self.kw // 2, self.kw // 2, self.kh // 2, self.kh // 2])
            mode = "valid"
            h, w = x.shape[2], x.shape[3]
        if mode == "valid" and (h - self.kh + 1) * (w - self.kw + 1) >= self.tile_min_points:
            ho, wo = h - self.kh + 1, w - self.kw + 1
            if out is None:
                out = torch.empty(n, self.n_in, self.n_out, ho, wo, dtype=x.dtype, device=x.device)
            elif list(out.shape) != [n, self.n_in, self.n_out, ho, wo]:
                raise ValueError(f"out: expected shape {[n, self.n_in, self.n_out, ho, wo]}, got {list(out.shape)}")
            # overlap-save: each block of outputs from its own tile of inputs (the same sums)
            for rs in tile_spans(ho, self.tile, self.kh):
                for cs in tile_spans(wo, self.tile, self.kw):
                    part = x[:, :, rs[0] : rs[1] + self.kh - 1, cs[0] : cs[1] + self.kw - 1]
                    self._correlate(part, "valid", out[:, :, :, rs[0] : rs[1], cs[0] : cs[1]])
            return out
        return self._correlate(x, mode, out)

    def _correlate(self, x: Tensor, mode: str, out: Optional[Tensor]) -> Tensor:
        """The correlations of whole planes (one transform each)."""
        n, h, w = x.shape[0], x.shape[2], x.shape[3]
        if mode == "same":
            double = x.dtype == torch.float64
            fh, fw = fft_size(h + self.kh // 2, double), fft_size(w + self.kw // 2, double)
            ho, wo = h, w
        elif mode == "valid":
            if h < self.kh or w < self.kw:
                raise ValueError(f"x: 'valid' mode needs planes of at least {self.kh}x{self.kw}, got {h}x{w}")
            fh, fw = fft_size(h, x.dtype == torch.float64), fft_size(w, x.dtype == torch.float64)
            ho, wo = h - self.kh + 1, w - self.kw + 1
        else:
            raise ValueError("mode: expected 'same' or 'valid', got '" + mode + "'")
        spec = self._spectrum(fh, fw, mode == "same", x)
        if out is None:
            out = torch.empty(n, self.n_in, self.n_out, ho, wo, dtype=x.dtype, device=x.device)
        elif list(out.shape) != [n, self.n_in, self.n_out, ho, wo]:
            raise ValueError(f"out: expected shape {[n, self.n_in, self.n_out, ho, wo]}, got {list(out.shape)}")
        # bytes of one input plane's products and inverse transforms for one kernel
        per_kernel = fh * (fw // 2 + 1) * 2 * x.element_size() * 2
        per_item = self.n_in * self.n_out * per_kernel
        if per_item <= self.max_buffer_bytes:
            items = max(1, min(n, self.max_buffer_bytes // per_item))
            kernels = self.n_out
        else:
            items = 1
            kernels = max(1, min(self.n_out, self.max_buffer_bytes // (self.n_in * per_kernel)))
        # A strided ``out`` (the pixel-major side table) whose planes fit in ``scratch_bytes``
        # receives them in one copy from a contiguous scratch: each of its rows is then written
        # once, not once per kernel group and input (level 2 of 480x640, 9 sub-channels: 26.8
        # -> 20 ms).
        whole = n * self.n_in * self.n_out * ho * wo * x.element_size()
        strided = out.stride(-1) != 1 and whole <= self.scratch_bytes and not (torch.is_grad_enabled() and x.requires_grad)
        dst = torch.empty(n, self.n_in, self.n_out, ho, wo, dtype=x.dtype, device=x.device) if strided else out
        for i in range(0, n, items):
            i1 = min(n, i + items)
            xs = torch.fft.rfft2(x[i:i1], s=[fh, fw]).unsqueeze(2)  # (n_i, C, 1, fh, fw')
            for j in range(0, self.n_out, kernels):
                y = irfft2(xs * spec[:, j : j + kernels], fh, fw)
                dst[i:i1, :, j : j + kernels] = y[..., :ho, :wo]
        if strided:
            out.copy_(dst)
        return out
