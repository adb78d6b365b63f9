"""FFT correlation with cached kernel spectra, for the large kernels of the fast float32 path.

:class:`SpectralCorrelator` computes Σ_c (X_c ⋆ K_c) in 'valid' mode (``forward``) or in 'same'
mode with zero padding (``same``): one forward transform per input plane, the products summed in
the frequency domain, one inverse transform per output. The 'same' form needs no padded copy of
the input: the kernel spectrum is that of the kernel centred circularly on the origin, and a
transform length of n + kh//2 keeps the wrap-around inside the zeros.
Transform sizes are rounded up to fast lengths (:func:`fft_size`): 7-smooth and, from 64 up, a
multiple of 8; MKL's real transforms of odd length cost about three times as much per point.
Correlation (no flip) is the product with the conjugate kernel spectrum.
"""
from __future__ import annotations

import math
from typing import Dict, List, Tuple

import torch
from torch import Tensor, nn

from ..precision import register_fixed
from .spectral_sum import product_sum

__all__ = ["smooth_size", "fft_size", "irfft2", "kernel_spectra", "tile_spans", "SpectralCorrelator", "SPECTRUM_CACHE_BYTES", "keep_spectrum", "TILE", "TILE_MIN_POINTS"]

#: Bound on the kernel spectra one module keeps between calls (bytes). The spectra of a level
#: are as large as its planes times the number of kernels (540 MB for the level bank at the
#: first level of a 4K panorama): larger levels recompute theirs on every call (~10-20 % more
#: transforms there) instead of holding gigabytes for the life of the model.
SPECTRUM_CACHE_BYTES = 256 * 2**20
#: Transform grids of at least this many points get their kernel spectra by a direct DFT
#: (:func:`kernel_spectra`) instead of the FFT of the zero-padded kernel.
DFT_MIN_POINTS = 2**20
#: Valid-mode outputs of at least this many points per plane are computed tile by tile
#: (overlap-save): a transform of the whole plane costs O(log n) more per point as the plane
#: grows and leaves the cache, and its kernel spectra are too large to keep. Tiles of ``TILE``
#: points a side cost the same per point at every frame size, with spectra of a few MB, cached.
TILE_MIN_POINTS = 2**20
#: Transform side of a full tile (2-smooth): each tile gives TILE − k + 1 outputs a side.
TILE = 512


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


def _twiddles(n: int, length: int, first: int, half: bool, dtype: torch.dtype, device: torch.device) -> Tensor:
    """exp(+2πi·d·f/length) for kernel offsets d = first .. first + n - 1 (rows) and frequencies
    f = 0 .. length - 1 (or length//2 with ``half``), (n, F): the phase d·f is reduced modulo
    ``length`` in integers, so every factor is exact to the last bit of float64."""
    freqs = length // 2 + 1 if half else length
    d = torch.arange(first, first + n, dtype=torch.int64).unsqueeze(1)
    f = torch.arange(freqs, dtype=torch.int64).unsqueeze(0)
    angle = torch.remainder(d * f, length).to(torch.float64) * (2.0 * math.pi / float(length))
    return torch.polar(torch.ones_like(angle), angle).to(dtype=dtype, device=device)


def kernel_spectra(kernels: Tensor, fh: int, fw: int, centred: bool, real: torch.dtype, dft_min_points: int) -> Tensor:
    """conj(rfft2) of small kernels (N, kh, kw) embedded in an (fh, fw) grid, (N, fh, fw//2 + 1),
    in the complex type of ``real`` (float32 or float64).

    ``centred``: the kernel sits circularly on the origin (its centre tap at (0, 0)), as for
    'same'-mode correlation; otherwise its first tap is at (0, 0).

    Grids below ``dft_min_points`` (:data:`DFT_MIN_POINTS` in the modules) take the FFT of the
    zero-padded kernel, one kernel at a time; their spectra are built once and cached. Larger
    grids (the first levels of 2K and 4K panoramas) have spectra too large to keep, rebuilt on
    every call, so there the DFT of the kh·kw taps is taken directly by two small matrix
    products, K·E_w then E_h·(K·E_w): O(kh·fh·fw) work with no zero plane and no transform. Both
    give the same spectrum up to rounding (1e-13 of the peak in float64); the size rule keeps each
    frame size on one fixed arithmetic, and every frame below 1 MP on the FFT spectra as before.
    """
    cplx = torch.complex128 if real == torch.float64 else torch.complex64
    kh, kw = int(kernels.shape[-2]), int(kernels.shape[-1])
    k = kernels.to(dtype=real)
    if fh * fw >= dft_min_points:
        e_h = _twiddles(kh, fh, -(kh // 2) if centred else 0, False, cplx, kernels.device)  # (kh, fh)
        e_w = _twiddles(kw, fw, -(kw // 2) if centred else 0, True, cplx, kernels.device)  # (kw, fw')
        return torch.matmul(e_h.t(), torch.matmul(k.to(cplx), e_w))
    spec = torch.empty(k.shape[0], fh, fw // 2 + 1, dtype=cplx, device=kernels.device)
    plane = torch.zeros(fh, fw, dtype=real, device=kernels.device)
    for c in range(k.shape[0]):  # one kernel at a time: no (N, fh, fw) transient
        plane.zero_()
        plane[:kh, :kw] = k[c]
        if centred:
            spec[c] = torch.conj(torch.fft.rfft2(torch.roll(plane, shifts=[-(kh // 2), -(kw // 2)], dims=[0, 1])))
        else:
            spec[c] = torch.conj(torch.fft.rfft2(plane))
    return spec


def tile_spans(n: int, tile: int, k: int) -> List[List[int]]:
    """[start, stop) of the output blocks of an overlap-save split of n valid outputs of a
    k-tap kernel into tiles of at most ``tile`` inputs: as few blocks as fit, of equal size
    (±1), so that no thin last tile wastes a transform."""
    step = max(1, tile - k + 1)
    count = (n + step - 1) // step
    size = (n + count - 1) // count
    spans: List[List[int]] = []
    start = 0
    while start < n:
        spans.append([start, min(n, start + size)])
        start += size
    return spans


def fft_size(n: int, double: bool = False) -> int:
    """Smallest transform length m >= n that MKL's (and pocketfft's) transforms take fast: only
    prime factors 2, 3, 5 and 7, and a multiple of 8 from 64 up (a multiple of 2 below).
    ``double``: the planes are float64, which keep the 2·3·5-smooth lengths
    (:func:`smooth_size`) their reference figures were measured with: another length changes
    the last bits, and on frames with exact ties between orientations (synth_small's blocky
    texture) that decides a winner-take-all differently from the reference (6e-6 of the peak).

    Real transforms of odd length cost about 3x as much per point as even ones, and lengths with
    a small power of two 1.2-1.5x (measured in float32 on 2 threads: 675 → 2.4 ns per point forward
    and back, 672 → 0.8; 486 → 1.15, 504 → 0.83). Over the levels of 240×320 to 480×640 frames
    this rule gives planes 30 % cheaper to transform than the smallest 2·3·5-smooth lengths,
    within 3 % of the best length pair found by timing every candidate. The length is a fixed
    function of n, so a frame size always takes the same arithmetic.
    """
    if double:
        return smooth_size(n)
    m = max(int(n), 1)
    step = 8 if m >= 64 else 2
    while not (m % step == 0 and _smooth(m, [2, 3, 5, 7])):
        m += 1
    return m


def _smooth(m: int, primes: List[int]) -> bool:
    """True where m has no prime factors but ``primes``."""
    for p in primes:
        while m % p == 0:
            m = m // p
    return m == 1


def smooth_size(n: int) -> int:
    """Smallest m >= n whose only prime factors are 2, 3 and 5."""
    m = max(int(n), 1)
    while not _smooth(m, [2, 3, 5]):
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
        self.dft_min_points = int(DFT_MIN_POINTS)
        self.tile = int(TILE)
        self.tile_min_points = int(TILE_MIN_POINTS)
        self._cache = torch.jit.annotate(Dict[str, Tensor], {})

    def _spectrum(self, fh: int, fw: int, x: Tensor) -> Tensor:
        key = str(fh) + "x" + str(fw) + str(x.dtype) + str(x.device)
        if key in self._cache:
            return self._cache[key]
        cplx = torch.complex128 if x.dtype == torch.float64 else torch.complex64
        spec = kernel_spectra(self.kernels.to(device=x.device), fh, fw, False, torch.float64, self.dft_min_points).to(cplx)
        return keep_spectrum(self._cache, key, spec)

    def _centred_spectrum(self, fh: int, fw: int, x: Tensor) -> Tensor:
        key = "c" + str(fh) + "x" + str(fw) + str(x.dtype) + str(x.device)
        if key in self._cache:
            return self._cache[key]
        real = torch.float64 if x.dtype == torch.float64 else torch.float32
        spec = kernel_spectra(self.kernels.to(device=x.device), fh, fw, True, real, self.dft_min_points)
        return keep_spectrum(self._cache, key, spec)

    @torch.jit.export
    def same_size(self, h: int, w: int, double: bool = False) -> Tuple[int, int]:
        """Transform size (fh, fw) of :meth:`same` for (h, w) planes (``double``: float64)."""
        return fft_size(h + self.kh // 2, double), fft_size(w + self.kw // 2, double)

    @torch.jit.export
    def same_embedded(self, x: Tensor, h: int, w: int) -> Tensor:
        """:meth:`same` of (h, w) planes held in the top-left corner of a zero buffer
        (N, C, fh, fw) of the size :meth:`same_size` gives (no padded copy is made)."""
        return self._same_from_spectrum(torch.fft.rfft2(x), x.shape[-2], x.shape[-1], h, w, x)

    @torch.jit.export
    def same(self, x: Tensor) -> Tensor:
        """Σ_c X_c ⋆ K_c of unpadded planes (N, C, H, W) zero-padded by (kh//2, kw//2): (N, H, W)."""
        h, w = x.shape[-2], x.shape[-1]
        fh, fw = self.same_size(h, w, x.dtype == torch.float64)
        return self._same_from_spectrum(torch.fft.rfft2(x, s=[fh, fw]), fh, fw, h, w, x)

    @torch.jit.unused
    def _native_sum(self, spec: Tensor, kspec: Tensor) -> Tensor:
        return product_sum(spec, kspec)

    def _sum(self, spec: Tensor, kspec: Tensor) -> Tensor:
        """Σ_c spec[:, c]·kspec[c] (:func:`~avsm_torch.ops.spectral_sum.product_sum` outside
        TorchScript)."""
        if not torch.jit.is_scripting():
            return self._native_sum(spec, kspec)
        return (spec * kspec).sum(dim=1)

    def _same_from_spectrum(self, spec: Tensor, fh: int, fw: int, h: int, w: int, x: Tensor) -> Tensor:
        """Σ_c of the planes' spectra times the centred kernel spectra, back to (N, h, w)."""
        acc = self._sum(spec, self._centred_spectrum(fh, fw, x))
        return irfft2(acc, fh, fw)[..., :h, :w]

    def _valid(self, x: Tensor) -> Tensor:
        hp, wp = x.shape[-2], x.shape[-1]
        fh = fft_size(hp, x.dtype == torch.float64)
        fw = fft_size(wp, x.dtype == torch.float64)
        spec = torch.fft.rfft2(x, s=[fh, fw])
        acc = self._sum(spec, self._spectrum(fh, fw, x))
        y = irfft2(acc, fh, fw)
        return y[..., : hp - self.kh + 1, : wp - self.kw + 1]

    def forward(self, x: Tensor) -> Tensor:
        ho, wo = x.shape[-2] - self.kh + 1, x.shape[-1] - self.kw + 1
        if ho * wo < self.tile_min_points:
            return self._valid(x)
        # overlap-save: each block of outputs from its own tile of inputs (the same sums)
        out = torch.empty(x.shape[0], ho, wo, dtype=x.dtype, device=x.device)
        for rs in tile_spans(ho, self.tile, self.kh):
            for cs in tile_spans(wo, self.tile, self.kw):
                part = x[:, :, rs[0] : rs[1] + self.kh - 1, cs[0] : cs[1] + self.kw - 1]
                out[:, rs[0] : rs[1], cs[0] : cs[1]] = self._valid(part)
        return out
