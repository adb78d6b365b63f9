"""FFT correlation with cached kernel spectra, for the large kernels of the fast float32 path.

:class:`SpectralCorrelator` computes Σ_c (X_c ⋆ K_c) in 'valid' mode (``forward``) or in 'same'
mode with zero padding (``same``): one forward transform per input plane, the products summed in
the frequency domain, one inverse transform per output. The 'same' form needs no padded copy of
the input: the kernel spectrum is that of the kernel centred circularly on the origin, and a
transform length of n + kh//2 keeps the wrap-around inside the zeros.
Transform sizes are rounded up to 2·3·5-smooth lengths, where pocketfft/MKL are fastest.
Correlation (no flip) is the product with the conjugate kernel spectrum.
"""
from __future__ import annotations

from typing import Dict, Tuple

import torch
from torch import Tensor, nn

from ..precision import register_fixed

__all__ = ["smooth_size", "irfft2", "SpectralCorrelator", "SPECTRUM_CACHE_BYTES", "keep_spectrum"]

#: Bound on the kernel spectra one module keeps between calls (bytes). The spectra of a level
#: are as large as its planes times the number of kernels (540 MB for the level bank at the
#: first level of a 4K panorama): larger levels recompute theirs on every call (~10-20 % more
#: transforms there) instead of holding gigabytes for the life of the model.
SPECTRUM_CACHE_BYTES = 256 * 2**20


def keep_spectrum(cache: Dict[str, Tensor], key: str, spec: Tensor, budget: int = SPECTRUM_CACHE_BYTES) -> Tensor:
    """Store ``spec`` in ``cache`` under ``key`` if the cache stays within ``budget`` bytes; return it."""
    held = 0
    for v in cache.values():
        held += v.numel() * v.element_size()
    if held + spec.numel() * spec.element_size() <= budget:
        cache[key] = spec
    return spec


def irfft2(spec: Tensor, fh: int, fw: int) -> Tensor:
    """``torch.fft.irfft2(spec, s=[fh, fw])`` as a complex inverse along the rows followed by a
    real inverse along the last axis: the same transforms in the same order (the same bits, as
    measured), without the copies the 2-D real inverse makes of its input; 1.1-1.5x faster on
    the planes of 240×320 to 480×640 levels in float32, equal elsewhere."""
    return torch.fft.irfft(torch.fft.ifft(spec, dim=-2), n=fw, dim=-1)


def smooth_size(n: int) -> int:
    """Smallest m >= n whose only prime factors are 2, 3 and 5."""
    m = max(int(n), 1)
    found = False
    while not found:
        r = m
        for p in [2, 3, 5]:
            while r % p == 0:
                r = r // p
        if r == 1:
            found = True
        else:
            m += 1
    return m


class SpectralCorrelator(nn.Module):
    """Valid-mode correlation of padded planes with a fixed kernel bank, through the FFT.

    Args:
        kernels: (C, kh, kw) real kernel bank (one kernel per input plane).

    Shape:
        - Input: (N, C, Hp, Wp) padded planes.
        - Output: (N, Hp - kh + 1, Wp - kw + 1) = Σ_c X_c ⋆ K_c.
    """

    __annotations__ = {"_cache": Dict[str, Tensor]}

    def __init__(self, kernels: Tensor) -> None:
        super().__init__()
        register_fixed(self, "kernels", kernels)
        self.kh = int(kernels.shape[-2])
        self.kw = int(kernels.shape[-1])
        self._cache = torch.jit.annotate(Dict[str, Tensor], {})

    def _spectrum(self, fh: int, fw: int, x: Tensor) -> Tensor:
        key = str(fh) + "x" + str(fw) + str(x.dtype) + str(x.device)
        if key in self._cache:
            return self._cache[key]
        k = self.kernels.to(device=x.device, dtype=torch.float64)
        spec = torch.conj(torch.fft.rfft2(k, s=[fh, fw])).to(torch.complex64 if x.dtype != torch.float64 else torch.complex128)
        return keep_spectrum(self._cache, key, spec)

    def _centred_spectrum(self, fh: int, fw: int, x: Tensor) -> Tensor:
        key = "c" + str(fh) + "x" + str(fw) + str(x.dtype) + str(x.device)
        if key in self._cache:
            return self._cache[key]
        real = torch.float64 if x.dtype == torch.float64 else torch.float32
        k = self.kernels.to(device=x.device, dtype=real)
        spec = torch.empty(k.shape[0], fh, fw // 2 + 1, dtype=torch.complex128 if real == torch.float64 else torch.complex64, device=x.device)
        plane = torch.zeros(fh, fw, dtype=real, device=x.device)
        for c in range(k.shape[0]):  # one kernel at a time: no (C, fh, fw) transient
            plane.zero_()
            plane[: self.kh, : self.kw] = k[c]
            spec[c] = torch.conj(torch.fft.rfft2(torch.roll(plane, shifts=[-(self.kh // 2), -(self.kw // 2)], dims=[0, 1])))
        return keep_spectrum(self._cache, key, spec)

    @torch.jit.export
    def same_size(self, h: int, w: int) -> Tuple[int, int]:
        """Transform size (fh, fw) of :meth:`same` for (h, w) planes."""
        return smooth_size(h + self.kh // 2), smooth_size(w + self.kw // 2)

    @torch.jit.export
    def same_embedded(self, x: Tensor, h: int, w: int) -> Tensor:
        """:meth:`same` of (h, w) planes held in the top-left corner of a zero buffer
        (N, C, fh, fw) of the size :meth:`same_size` gives (no padded copy is made)."""
        return self._same_from_spectrum(torch.fft.rfft2(x), x.shape[-2], x.shape[-1], h, w, x)

    @torch.jit.export
    def same(self, x: Tensor) -> Tensor:
        """Σ_c X_c ⋆ K_c of unpadded planes (N, C, H, W) zero-padded by (kh//2, kw//2): (N, H, W)."""
        h, w = x.shape[-2], x.shape[-1]
        fh, fw = self.same_size(h, w)
        return self._same_from_spectrum(torch.fft.rfft2(x, s=[fh, fw]), fh, fw, h, w, x)

    def _same_from_spectrum(self, spec: Tensor, fh: int, fw: int, h: int, w: int, x: Tensor) -> Tensor:
        """Σ_c of the planes' spectra times the centred kernel spectra, back to (N, h, w)."""
        acc = (spec * self._centred_spectrum(fh, fw, x)).sum(dim=1)
        return irfft2(acc, fh, fw)[..., :h, :w]

    def forward(self, x: Tensor) -> Tensor:
        hp, wp = x.shape[-2], x.shape[-1]
        fh = smooth_size(hp)
        fw = smooth_size(wp)
        spec = torch.fft.rfft2(x, s=[fh, fw])
        acc = (spec * self._spectrum(fh, fw, x)).sum(dim=1)
        y = irfft2(acc, fh, fw)
        return y[..., : hp - self.kh + 1, : wp - self.kw + 1]
