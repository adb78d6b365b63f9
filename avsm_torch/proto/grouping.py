"""Grouping cells: winner-take-all over orientations, annular integration with inhibition.

ALGORITHM.md §7. Each of the 2·n_orient grouping terms uses the *opposite* side kernel; the
excitatory input is replicate-padded and the inhibitory input padded with its own maximum. Both
are correlated with the same kernel, so the term is one valid correlation of
``pad_rep(E) − pad_const(I, max I)``; all terms of all sub-channels run as one grouped conv.

Fast path (large levels): away from the border every term is a correlation of a
non-negative input (the winner's |Δ|) with a non-negative kernel, so its rectification is a
no-op there and the 2·n_orient terms may be summed in the frequency domain (one inverse FFT
per sub-channel). Only the band of width R (the kernel radius) along the border, where the
padding enters, is computed exactly per term, with its own rectification.
"""
from __future__ import annotations

import math
from typing import Callable, List, Optional, Sequence, Tuple

import torch
import torch.nn.functional as F
from torch import Tensor, nn

from ..precision import register_fixed
from ..ops.conv import correlate2d
from ..ops.kernels import DEFAULT_R0, border_ownership_kernels
from ..ops.spectral import SpectralCorrelator
from ..ops.spectral_bank import SPECTRAL_BUFFER_BYTES
from ..ops.tracing import portable_ops

__all__ = ["Grouping"]


class Grouping(nn.Module):
    """Grouping activity G^k = Σ_o (G⁺_o + G⁻_o) of one level.

    Args:
        orientations_deg, r0, kappa, halfsize_factor: the von Mises side kernels (as in BO).
        w_b: weight of the opposite-direction BO inhibition (1).
        fft: ``"auto"`` (FFT fast path for levels of at least ``fft_min_side`` pixels per
            side; in float64 it reproduces the reference to ~1e-15 of the peak), ``"never"``
            (direct grouped correlation everywhere) or ``"always"``.
        fft_min_side: smallest level side for the FFT path under ``"auto"``.

    Shape:
        - bp, bm: (B, S, n_orient, H, W)
        - Output: (B, S, H, W), non-negative.

    Examples:
        >>> import torch
        >>> g = Grouping()(torch.rand(1, 2, 4, 32, 32), torch.rand(1, 2, 4, 32, 32))
        >>> g.shape, bool((g >= 0).all())
        (torch.Size([1, 2, 32, 32]), True)
    """

    def __init__(
        self,
        orientations_deg: Sequence[float] = (0.0, 45.0, 90.0, 135.0),
        r0: float = DEFAULT_R0,
        kappa: float = DEFAULT_R0,
        halfsize_factor: float = 3.0,
        w_b: float = 1.0,
        fft: str = "auto",
        fft_min_side: int = 48,
    ) -> None:
        super().__init__()
        half = int(round(halfsize_factor * r0))
        kp, km = border_ownership_kernels(tuple(math.radians(t) for t in orientations_deg), r0, kappa, half)
        # G⁺ (figure on the K⁺ side) integrates with K⁻, G⁻ with K⁺.
        w = torch.cat([torch.from_numpy(km), torch.from_numpy(kp)], 0)[:, None]
        register_fixed(self, "weight", w)
        self.n_orient = kp.shape[0]
        self.pad = half
        self.w_b = float(w_b)
        if fft not in ("auto", "never", "always"):
            raise ValueError(f"fft: expected 'auto', 'never' or 'always', got {fft!r}")
        self.fft = fft
        self.fft_min_side = max(int(fft_min_side), 4 * half)
        self.spectral = SpectralCorrelator(w[:, 0])
        self.spectral_buffer_bytes = SPECTRAL_BUFFER_BYTES

    def _use_fft(self, x: Tensor, h: int, w: int) -> bool:
        if self.fft == "never" or h < 4 * self.pad or w < 4 * self.pad:
            return False
        if portable_ops():  # ONNX has no complex FFT: the direct correlation (same values to rounding)
            return False
        if self.fft == "always":
            return True
        return min(h, w) >= self.fft_min_side

    def _exact(self, x: Tensor) -> Tensor:
        """Σ_c [X_c ⋆ K_c]₊ over the 2n planes of x (N, 2n, h', w'), valid mode.

        One depthwise correlation (plane c with kernel c). It gives the same bits as a dense
        correlation of every plane with all 2n kernels restricted to the matching pairs, at a
        fraction of the cost (1.5-7x less here, in float32 and float64).
        """
        y = correlate2d(x, self.weight, groups=x.shape[1])
        return torch.relu(y).sum(dim=1)

    def _terms(self, idx: Tensor, dw: Tensor, bpw: Tensor, bmw: Tensor, c: Tensor, pad: List[int]) -> Tensor:
        """Rectified sum of the terms on (a part of) the level: pad_rep(E) − pad_const(I, c), correlated.

        ``idx`` (B, S, 1, h, w) is the winning orientation, ``dw`` its δ and ``bpw``, ``bmw`` its
        B⁺, B⁻; the excitatory and inhibitory planes are the winner's B± where δ > 0 (G⁺ terms)
        or δ < 0 (G⁻ terms), else 0.
        """
        return self._exact(self._band_input(idx, dw, bpw, bmw, c, pad))

    def _band_input(self, idx: Tensor, dw: Tensor, bpw: Tensor, bmw: Tensor, c: Tensor, pad: List[int]) -> Tensor:
        """The padded input pad_rep(E) − (pad_0(I) + c·border) of :meth:`_terms`, (B·S, 2n, h', w')."""
        b, s, h, w = dw.shape[0], dw.shape[1], dw.shape[3], dw.shape[4]
        n = self.n_orient
        won = (idx == torch.arange(n, dtype=idx.dtype, device=idx.device).view(1, 1, n, 1, 1)).to(dw.dtype)
        pos = won * (dw > 0).to(dw.dtype)
        neg = won * (dw < 0).to(dw.dtype)
        # pos, neg: 0/1 masks in the maps' dtype (B± >= 0, so the product is the masked map)
        exc = torch.cat([bpw * pos, bmw * neg], 2).reshape(b * s, 2 * n, h, w)
        inh = torch.cat([bmw * pos, bpw * neg], 2).reshape(b * s, 2 * n, h, w)
        if self.w_b != 1.0:
            inh = inh * self.w_b
        border = F.pad(torch.zeros(1, 1, h, w, dtype=dw.dtype, device=dw.device), pad, value=1.0)
        return F.pad(exc, pad, mode="replicate") - (F.pad(inh, pad) + c * border)

    def _fast(self, idx: Tensor, dw: Tensor, bpw: Tensor, bmw: Tensor, c: Tensor) -> Tensor:
        b, s, h, w = dw.shape[0], dw.shape[1], dw.shape[3], dw.shape[4]
        n = self.n_orient
        # Interior planes: δ on the winner's G⁺ plane where δ > 0, −δ on its G⁻ plane where δ < 0,
        # written straight into the zero-padded transform buffer (no padded copy).
        fh, fw, off = self._buffer(h, w, dw.dtype == torch.float64)
        src = torch.cat([torch.relu(dw), torch.relu(-dw)], 2).reshape(b * s, 2, h, w)
        where = torch.cat([idx, idx + n], 2).reshape(b * s, 2, h, w)
        # in chunks of sub-channels whose transforms stay small: batched FFTs of many large
        # planes run at half the per-plane speed of a few (cache), and the zero fill stays warm
        step = self._chunk(b * s, fh, fw, dw)
        parts: List[Tensor] = []
        for i in range(0, b * s, step):
            j = min(b * s, i + step)
            buf = torch.zeros(j - i, 2 * n, fh, fw, dtype=dw.dtype, device=dw.device)
            if torch.is_grad_enabled() and src.requires_grad:
                planes = buf[:, :, off : off + h, off : off + w].scatter(1, where[i:j], src[i:j])
                buf = torch.nn.functional.pad(planes, [off, fw - w - off, off, fh - h - off])
            else:
                buf[:, :, off : off + h, off : off + w].scatter_(1, where[i:j], src[i:j])
            parts.append(self._interior(buf, h, w, off))
        g = torch.relu(parts[0] if len(parts) == 1 else torch.cat(parts, 0))
        del src, where, parts
        return self._with_border(g, idx, dw, bpw, bmw, c)

    def _buffer(self, h: int, w: int, double: bool = False) -> Tuple[int, int, int]:
        """(fh, fw, offset) of the interior planes' zero-padded buffer: the circular 'same'
        transform size with the planes at the origin, or, on levels large enough to be
        correlated tile by tile, the planes zero-padded by R on every side (valid mode)."""
        if h * w >= self.spectral.tile_min_points:
            return h + 2 * self.pad, w + 2 * self.pad, self.pad
        fh, fw = self.spectral.same_size(h, w, double)
        return fh, fw, 0

    def _interior(self, buf: Tensor, h: int, w: int, off: int) -> Tensor:
        """Σ_c X_c ⋆ K_c of the planes in ``buf`` (:meth:`_buffer`), (N, h, w)."""
        if off > 0:
            return self.spectral(buf)  # valid mode, tile by tile
        return self.spectral.same_embedded(buf, h, w)

    def _chunk(self, items: int, fh: int, fw: int, like: Tensor) -> int:
        """Sub-channels per chunk of the interior transforms (their spectra within the buffer bound)."""
        per_item = 2 * self.n_orient * fh * fw * like.element_size() * 2
        return max(1, min(items, self.spectral_buffer_bytes // max(per_item, 1)))

    def _with_border(self, g: Tensor, idx: Tensor, dw: Tensor, bpw: Tensor, bmw: Tensor, c: Tensor) -> Tensor:
        """The interior result ``g`` (B·S, h, w) with its band of width R along the border
        replaced by the exact, per-term rectified values."""
        h, w = dw.shape[3], dw.shape[4]
        p = self.pad
        q = 2 * p
        top = self._terms(idx[..., :q, :], dw[..., :q, :], bpw[..., :q, :], bmw[..., :q, :], c, [p, p, p, 0])
        bottom = self._terms(idx[..., h - q :, :], dw[..., h - q :, :], bpw[..., h - q :, :], bmw[..., h - q :, :], c, [p, p, 0, p])
        left = self._terms(idx[..., :q], dw[..., :q], bpw[..., :q], bmw[..., :q], c, [p, 0, p, p])
        right = self._terms(idx[..., w - q :], dw[..., w - q :], bpw[..., w - q :], bmw[..., w - q :], c, [0, p, p, p])
        return self._put_border(g, top, bottom, left, right)

    @torch.jit.unused
    def _with_border_by(self, g: Tensor, idx: Tensor, dw: Tensor, bpw: Tensor, bmw: Tensor, c: Tensor, band_fn: Callable) -> Tensor:
        """:meth:`_with_border` with the bands' padded inputs built by ``band_fn``
        (:func:`~avsm_torch.proto.native.band_input`: the same bits as :meth:`_band_input`, in
        one pass instead of a dozen small ones per band)."""
        h, w = dw.shape[3], dw.shape[4]
        p = self.pad
        q = 2 * p
        top = self._exact(band_fn(idx[..., :q, :], dw[..., :q, :], bpw[..., :q, :], bmw[..., :q, :], c, [p, p, p, 0], self.w_b))
        bottom = self._exact(
            band_fn(idx[..., h - q :, :], dw[..., h - q :, :], bpw[..., h - q :, :], bmw[..., h - q :, :], c, [p, p, 0, p], self.w_b)
        )
        left = self._exact(band_fn(idx[..., :q], dw[..., :q], bpw[..., :q], bmw[..., :q], c, [p, 0, p, p], self.w_b))
        right = self._exact(band_fn(idx[..., w - q :], dw[..., w - q :], bpw[..., w - q :], bmw[..., w - q :], c, [0, p, p, p], self.w_b))
        return self._put_border(g, top, bottom, left, right)

    def _put_border(self, g: Tensor, top: Tensor, bottom: Tensor, left: Tensor, right: Tensor) -> Tensor:
        """``g`` (B·S, h, w) with its bands of width R replaced by ``top`` .. ``right``."""
        h, w = g.shape[1], g.shape[2]
        p = self.pad
        if g.requires_grad:
            g = g.clone()  # relu's backward needs its own output intact
        g[:, :p, :] = top
        g[:, h - p :, :] = bottom
        g[:, :, :p] = left
        g[:, :, w - p :] = right
        return g

    def winners(self, bp: Tensor, bm: Tensor) -> Tuple[Tensor, Tensor, Tensor, Tensor]:
        """Winner-take-all over orientations, pixel by pixel (any block of rows on its own).

        Returns:
            idx (B, S, 1, H, W) int64, the winning orientation (ties: the lowest index);
            its δ = B⁺ − B⁻, B⁺ and B⁻, each (B, S, 1, H, W).
        """
        b, s, n, h, w = bp.shape[0], bp.shape[1], bp.shape[2], bp.shape[3], bp.shape[4]
        delta = bp - bm
        # Running comparisons (strict '>': ties keep the lowest orientation index); far cheaper
        # than argmax over a short middle axis.
        mag = delta.abs()
        best = mag[:, :, 0]
        won = torch.zeros(b, s, h, w, dtype=torch.uint8, device=bp.device)
        for o in range(1, n):
            m_o = mag[:, :, o]
            won.masked_fill_(m_o > best, o)
            best = torch.maximum(best, m_o)
        idx = won.unsqueeze(2).long()
        return idx, delta.gather(2, idx), bp.gather(2, idx), bm.gather(2, idx)

    def group(self, idx: Tensor, dw: Tensor, bpw: Tensor, bmw: Tensor) -> Tensor:
        """G of the level from the winners' planes (:meth:`winners`): (B, S, H, W)."""
        b, s, h, w = dw.shape[0], dw.shape[1], dw.shape[3], dw.shape[4]
        n = self.n_orient
        # Constant padding value of each inhibitory map: its maximum over the whole level, i.e.
        # per (orientation, sign) the maximum of the winner's B∓ where it wins with that sign
        # (0 where it never does; B± >= 0). One scatter-max over the pixels.
        sel = torch.where(dw > 0, idx, idx + n).reshape(b * s, h * w)
        val = torch.where(dw > 0, bmw, torch.where(dw < 0, bpw, torch.zeros_like(dw)))
        c = torch.zeros(b * s, 2 * n, dtype=dw.dtype, device=dw.device)
        c = c.scatter_reduce(1, sel, val.reshape(b * s, h * w), reduce="amax", include_self=True)
        c = (self.w_b * c).reshape(b * s, 2 * n, 1, 1)
        if self._use_fft(dw, h, w):
            g = self._fast(idx, dw, bpw, bmw, c)
        else:
            p = self.pad
            g = self._terms(idx, dw, bpw, bmw, c, [p, p, p, p])
        return g.reshape(b, s, h, w)

    @torch.jit.unused
    def group_fused(
        self, idx: Tensor, dw: Tensor, bpw: Tensor, bmw: Tensor, c: Tensor, planes_fn: Callable, band_fn: Optional[Callable] = None
    ) -> Tensor:
        """:meth:`group` with the padding values ``c`` (B·S, 2n) given and the interior planes
        built by ``planes_fn`` (:func:`~avsm_torch.proto.pixelwise.grouping_planes`, compiled, or
        :func:`~avsm_torch.proto.native.grouping_planes`):
        the same values, for the compiled path of the core."""
        b, s, h, w = dw.shape[0], dw.shape[1], dw.shape[3], dw.shape[4]
        n = self.n_orient
        c = (self.w_b * c).reshape(b * s, 2 * n, 1, 1)
        if not self._use_fft(dw, h, w):
            p = self.pad
            if band_fn is not None:
                return self._exact(band_fn(idx, dw, bpw, bmw, c, [p, p, p, p], self.w_b)).reshape(b, s, h, w)
            return self._terms(idx, dw, bpw, bmw, c, [p, p, p, p]).reshape(b, s, h, w)
        fh, fw, off = self._buffer(h, w, dw.dtype == torch.float64)
        step = self._chunk(b * s, fh, fw, dw)
        flat_idx = idx.reshape(1, b * s, 1, h, w)
        flat_dw = dw.reshape(1, b * s, 1, h, w)
        parts: List[Tensor] = []
        for i in range(0, b * s, step):
            j = min(b * s, i + step)
            buf = planes_fn(flat_idx[:, i:j], flat_dw[:, i:j], n, fh, fw, off)
            parts.append(self._interior(buf, h, w, off))
        g = torch.relu(parts[0] if len(parts) == 1 else torch.cat(parts, 0))
        del parts
        if band_fn is None:
            return self._with_border(g, idx, dw, bpw, bmw, c).reshape(b, s, h, w)
        return self._with_border_by(g, idx, dw, bpw, bmw, c, band_fn).reshape(b, s, h, w)

    def forward(self, bp: Tensor, bm: Tensor) -> Tensor:
        idx, dw, bpw, bmw = self.winners(bp, bm)
        return self.group(idx, dw, bpw, bmw)
