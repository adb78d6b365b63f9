"""Border ownership: von Mises side activity, cross-scale accumulation and BO responses.

ALGORITHM.md §6. The light and dark CS maps are correlated (zero padding) with the side kernels
K⁺_o and K⁻_o; the side activity is summed across scales with weight base^(l-1) on the absolute
level l and nearest-neighbour resampling; each of the four BO terms is rectified separately.

With the default w_opp = 1 the four side products only ever appear as t₁ = L⋆K⁺ − D⋆K⁻ and
t₂ = D⋆K⁺ − L⋆K⁻ (and their negatives), and
    t₁ = ½[(L − D)⋆(K⁺ + K⁻) + (L + D)⋆(K⁺ − K⁻)],  t₂ = ½[(L + D)⋆(K⁺ − K⁻) − (L − D)⋆(K⁺ + K⁻)],
so two correlations per orientation replace four. Any other w_opp uses the four products.
The ½ is folded into those two kernels: scaling by a power of two is exact in floating point,
so (½A)⋆X + (½B)⋆Y gives the same bits as ½(A⋆X + B⋆Y) and saves two passes per level.
"""
from __future__ import annotations

import math
from typing import Dict, List, NamedTuple, Optional, Sequence, Tuple

import torch
import torch.nn.functional as F
from torch import Tensor, nn

from ..precision import register_fixed
from ..ops.conv import correlate2d
from ..ops.kernels import DEFAULT_R0, border_ownership_kernels
from ..ops.resize import MatlabResize
from ..ops.spectral_bank import SpectralBank
from ..ops.tracing import portable_ops

__all__ = ["BorderOwnership", "SideTable"]


class SideTable(NamedTuple):
    """Side products of every pyramid level, ready for the cross-scale sums.

    Attributes:
        table: (Σ_l H_l·W_l, B·S·P) one row per pixel of every level (level order), one
            column per plane.
        sizes: [H_l, W_l] of every level.
        lead: [B, S, P], the planes' leading shape.
        first: (B, S, P, H_0, W_0) the first level's products, plane-major, when the table
            holds only the levels from the second on (the native kernels' layout); else empty.
    """

    table: Tensor
    sizes: List[List[int]]
    lead: List[int]
    first: Tensor


class BorderOwnership(nn.Module):
    """BO responses B⁺_o, B⁻_o at every level from the CS pyramids and edge energies.

    Args:
        orientations_deg: edge orientations (0, 45, 90, 135).
        r0: zero-crossing radius R0 of the DoG (2); ring radius of the von Mises kernels.
        kappa: von Mises concentration (R0).
        halfsize_factor: kernel half-size = factor · R0 (3 → 13×13).
        scale_weight_base: cross-scale weight base (0.5).
        alpha: BO gain α_bo (1).
        w_opp: opposite-polarity inhibition w_opp (1).
        fft: side correlations through the FFT (:class:`~avsm_torch.ops.spectral_bank.SpectralBank`,
            the two input planes' spectra shared by their side kernels) on levels of at least
            ``fft_min_side`` pixels a side under ``"auto"``; ``"never"``: direct everywhere;
            ``"always"``: FFT everywhere. The same correlation up to rounding.
        fft_min_side: smallest level side for the FFT under ``"auto"`` (48).

    Use: ``side = bo.side_table(light, dark)`` once per frame, then ``bp, bm = bo(side, k, edge_k)``
    for each level k, so that only one level's responses exist at a time.

    Shape:
        - light, dark: lists over levels of (B, S, H_l, W_l)
        - edge_k: (B, S, n_orient, H_k, W_k)
        - Output: B⁺, B⁻ of level k, each (B, S, n_orient, H_k, W_k)

    Examples:
        >>> import torch
        >>> bo = BorderOwnership()
        >>> light = [torch.rand(1, 1, 32, 32), torch.rand(1, 1, 23, 23)]
        >>> dark = [torch.rand(1, 1, 32, 32), torch.rand(1, 1, 23, 23)]
        >>> bp, bm = bo(bo.side_table(light, dark), 0, torch.rand(1, 1, 4, 32, 32))
        >>> bp.shape, bm.shape
        (torch.Size([1, 1, 4, 32, 32]), torch.Size([1, 1, 4, 32, 32]))
    """

    __annotations__ = {"_cache": Dict[str, Tensor]}

    def __init__(
        self,
        orientations_deg: Sequence[float] = (0.0, 45.0, 90.0, 135.0),
        r0: float = DEFAULT_R0,
        kappa: float = DEFAULT_R0,
        halfsize_factor: float = 3.0,
        scale_weight_base: float = 0.5,
        alpha: float = 1.0,
        w_opp: float = 1.0,
        fft: str = "auto",
        fft_min_side: int = 48,
    ) -> None:
        super().__init__()
        if fft not in ("auto", "never", "always"):
            raise ValueError(f"fft: expected 'auto', 'never' or 'always', got {fft!r}")
        half = int(round(halfsize_factor * r0))
        kp, km = border_ownership_kernels(tuple(math.radians(t) for t in orientations_deg), r0, kappa, half)
        kp_t = torch.from_numpy(kp)[:, None]
        km_t = torch.from_numpy(km)[:, None]
        self.fast = float(w_opp) == 1.0
        # One dense correlation of the two input planes with all side kernels as output channels
        # (zero blocks where an output does not read a plane): many outputs suit CPU convolution.
        n = kp_t.shape[0]
        if self.fast:  # inputs (L - D, L + D); outputs (L-D)⋆½(K⁺+K⁻) then (L+D)⋆½(K⁺-K⁻)
            w_l = torch.zeros(2 * n, 2, kp.shape[1], kp.shape[2], dtype=torch.float64)
            w_l[:n, 0] = 0.5 * (kp_t + km_t)[:, 0]
            w_l[n:, 1] = 0.5 * (kp_t - km_t)[:, 0]
        else:  # inputs (L, D); outputs L⋆K⁺, L⋆K⁻, D⋆K⁺, D⋆K⁻
            w_l = torch.zeros(4 * n, 2, kp.shape[1], kp.shape[2], dtype=torch.float64)
            w_l[:n, 0] = kp_t[:, 0]
            w_l[n : 2 * n, 0] = km_t[:, 0]
            w_l[2 * n : 3 * n, 1] = kp_t[:, 0]
            w_l[3 * n :, 1] = km_t[:, 0]
        register_fixed(self, "weight", w_l)
        # the same kernels per input plane for the FFT: plane 0 reads outputs [:P/2], plane 1 [P/2:]
        # (fast) or both planes read (K⁺, K⁻) (general w_opp)
        if self.fast:
            bank = torch.stack([w_l[:n, 0], w_l[n:, 1]], 0)
        else:
            bank = torch.stack([w_l[: 2 * n, 0], w_l[2 * n :, 1]], 0)
        self.spectral = SpectralBank(bank)
        self.fft = fft
        self.fft_min_side = int(fft_min_side)
        self.n_orient = kp.shape[0]
        self.pad = half
        self.base = float(scale_weight_base)
        # a power of two (½ by default): its powers scale exactly
        self.base_is_pow2 = self.base > 0.0 and math.frexp(self.base)[0] == 0.5
        self.alpha = float(alpha)
        self.w_opp = float(w_opp)
        self.resize = MatlabResize()
        self._cache = torch.jit.annotate(Dict[str, Tensor], {})

    def side_activity(
        self, light: Tensor, dark: Tensor, scale: float = 1.0, out: Optional[Tensor] = None, gain: Optional[Tensor] = None
    ) -> Tensor:
        """Side products of one level times ``scale``, (B, S, P, H, W): P = 2·n_orient (fast)
        or 4·n_orient. A power-of-two scale (the cross-scale weights base^(l-1) with the
        default base ½) is applied to the two input planes instead of the P outputs: scaling
        by 2^k is exact, so the bits are those of scaling the outputs. ``out`` (B, S, P, H, W,
        any strides) receives the result when given.

        ``gain`` (B, S, 1, 1): ``light`` holds the CS responses S and ``dark`` is not read; the
        light and dark maps are κ·[S]₊ and κ·[−S]₊ with κ = ``gain``
        (:func:`~avsm_torch.ops.normalization.cs_gain`). The planes L ∓ D are then formed as
        κ·S and κ·|S|: the same bits (κ·0 = 0, and a product's sign is exact), in two passes
        instead of six."""
        b, s, h, w = light.shape[0], light.shape[1], light.shape[2], light.shape[3]
        if gain is not None and torch.is_grad_enabled() and (light.requires_grad or gain.requires_grad):
            if self.fast:
                x = torch.stack([light * gain, light.abs() * gain], 2)
            else:
                x = torch.stack([torch.relu(light) * gain, torch.relu(-light) * gain], 2)
        elif gain is not None:
            x = torch.empty(b, s, 2, h, w, dtype=light.dtype, device=light.device)
            if self.fast:
                torch.mul(light, gain, out=x[:, :, 0])
                torch.mul(light.abs(), gain, out=x[:, :, 1])
            else:
                torch.mul(torch.relu(light), gain, out=x[:, :, 0])
                torch.mul(torch.relu(-light), gain, out=x[:, :, 1])
        elif self.fast:
            x = torch.stack([light - dark, light + dark], 2)
        else:
            x = torch.stack([light, dark], 2)
        x = x.reshape(b * s, 2, h, w)
        on_input = scale != 1.0 and self.base_is_pow2 and scale == self.base ** round(math.log(scale) / math.log(self.base))
        if on_input:
            x = x.mul_(scale) if gain is not None and not x.requires_grad else x * scale
        p = self.weight.shape[0]
        if out is not None and self._use_fft(h, w) and (scale == 1.0 or on_input):
            # the bank writes its crops straight into the caller's layout
            self.spectral(x, "same", out.view(b * s, 2, p // 2, h, w))
            return out
        if self._use_fft(h, w):
            y = self.spectral(x, "same")
        else:
            y = correlate2d(x, self.weight, padding=self.pad)
        if scale != 1.0 and not on_input:
            y = y * scale
        y = y.reshape(b, s, p, h, w)
        if out is not None:
            out.copy_(y)
            return out
        return y

    def _use_fft(self, h: int, w: int) -> bool:
        if self.fft == "never" or portable_ops():  # ONNX has no complex FFT: the direct correlation
            return False
        return self.fft == "always" or min(h, w) >= self.fft_min_side

    def _bag_index_split(self, sizes: List[List[int]], k: int, device: torch.device) -> Tensor:
        """:meth:`_bag_index` for a table without the first level (``split_first``): the rows
        shifted by H_0·W_0, and for k = 0 without the first column (the level itself)."""
        tail = str(k) + ":" + ",".join([str(hw[0]) + "x" + str(hw[1]) for hw in sizes]) + str(device)
        key = "split" + tail
        if key not in self._cache:
            full = self._bag_index(sizes, k, device)
            shift = sizes[0][0] * sizes[0][1]
            idx = full[:, 1:] - shift if k == 0 else full - shift
            del self._cache["bag" + tail]  # only the shifted index is used from here on
            self._cache[key] = idx.contiguous()
        return self._cache[key]

    def _bag_index(self, sizes: List[List[int]], k: int, device: torch.device) -> Tensor:
        """(H_k·W_k, L − k) rows of the pixel table that feed each pixel of target level k."""
        key = "bag" + str(k) + ":" + ",".join([str(hw[0]) + "x" + str(hw[1]) for hw in sizes]) + str(device)
        if key not in self._cache:
            hk, wk = sizes[k][0], sizes[k][1]
            offset = 0
            for l in range(k):
                offset += sizes[l][0] * sizes[l][1]
            rows = 0
            for hw in sizes:
                rows += hw[0] * hw[1]
            # int32 (half the memory of int64) where the table's rows allow; built column by
            # column, so that only one level's int64 indices exist besides it
            idx = torch.empty(hk * wk, len(sizes) - k, dtype=torch.int32 if rows < 2**31 else torch.int64, device=device)
            like = torch.zeros(1, device=device)  # tells the resize cache the device
            for l in range(k, len(sizes)):
                hl, wl = sizes[l][0], sizes[l][1]
                r = self.resize._index(hl, hk, float(hk) / float(hl), like)
                c = self.resize._index(wl, wk, float(wk) / float(wl), like)
                idx[:, l - k] = (r.view(-1, 1) * wl + c.view(1, -1)).reshape(-1) + offset
                offset += hl * wl
            self._cache[key] = idx
        return self._cache[key]

    def side_table(
        self,
        light: List[Tensor],
        dark: List[Tensor],
        buffer: Optional[Tensor] = None,
        gain: Optional[List[Tensor]] = None,
        split_first: bool = False,
    ) -> SideTable:
        """Weighted side products base^(l-1) · V^l of every level, as one pixel table (a row per
        pixel of every level, in level order; a column per plane). Each level's products are
        computed and written into the table in turn, so only one level's worth exists outside
        it at a time. ``buffer``: the table of an earlier pass whose values are no longer needed;
        its memory is reused where large enough and no gradient is recorded (at 3840×1920 a
        fresh table is 0.5 GB of new pages per group of sub-channels). ``gain``: κ of every
        level, with ``light`` the CS responses themselves (:meth:`side_activity`).
        ``split_first``: the first level is written plane-major into ``first`` (a contiguous
        copy of the bank's crops, not a transposing one) and the table holds the other levels,
        for :mod:`~avsm_torch.proto.native` (the first level is half of all pixels)."""
        levels = len(light)
        lead = [int(d) for d in light[0].shape[:-2]]
        planes = lead[0] * lead[1] * self.weight.shape[0]
        sizes = [[int(v.shape[-2]), int(v.shape[-1])] for v in light]
        rows = 0
        for hw in sizes:
            rows += hw[0] * hw[1]
        p = int(self.weight.shape[0])
        first = torch.empty(0, dtype=light[0].dtype, device=light[0].device)
        l0 = 0
        if split_first:
            first = torch.empty(lead[0], lead[1], p, sizes[0][0], sizes[0][1], dtype=light[0].dtype, device=light[0].device)
            rows -= sizes[0][0] * sizes[0][1]
            l0 = 1
        if (
            buffer is not None
            and not torch.is_grad_enabled()
            and buffer.numel() >= rows * planes
            and buffer.dtype == light[0].dtype
            and buffer.device == light[0].device
        ):
            table = buffer.reshape(-1)[: rows * planes].view(rows, planes)
        else:
            table = torch.empty(rows, planes, dtype=light[0].dtype, device=light[0].device)
        if split_first:
            with torch.autograd.profiler.record_function("avsm.bo.side_activity"):
                if gain is None:
                    self.side_activity(light[0], dark[0], 1.0, first)
                else:
                    self.side_activity(light[0], light[0], 1.0, first, gain[0])
        offset = 0
        for l in range(l0, levels):
            n_px = sizes[l][0] * sizes[l][1]
            # written already weighted by base^(l-1), transposed into the table's pixel rows
            # (autograd-safe: CopySlices)
            dst = table[offset : offset + n_px].t().view(lead[0], lead[1], self.weight.shape[0], sizes[l][0], sizes[l][1])
            with torch.autograd.profiler.record_function("avsm.bo.side_activity"):
                if gain is None:
                    self.side_activity(light[l], dark[l], self.base**l, dst)
                else:
                    self.side_activity(light[l], light[l], self.base**l, dst, gain[l])
            offset += n_px
        return SideTable(table, sizes, lead + [p], first)

    def cross_scale(self, side: SideTable, k: int, r0: int = 0, r1: int = -1) -> Tensor:
        """Ṽ^k = Σ_{l>=k} base^(l-1) · Z_nn(V^l; size_k) on rows [r0, r1) of level k (all rows by
        default): (B, S, P, r1 − r0, W_k)."""
        hk, wk = side.sizes[k][0], side.sizes[k][1]
        if r1 < 0:
            r1 = hk
        return self.cross_scale_pixels(side, k, r0, r1).t().reshape(side.lead + [r1 - r0, wk])

    def cross_scale_pixels(self, side: SideTable, k: int, r0: int = 0, r1: int = -1) -> Tensor:
        """:meth:`cross_scale` pixel-major, as the sums produce it: ((r1 − r0)·W_k, B·S·P).

        Each target pixel is the sum (a bag) of the weighted table rows its nearest neighbours
        occupy on the levels l >= k: one ``embedding_bag`` per block of target rows, in level order.
        """
        sizes = side.sizes
        levels = len(sizes)
        table = side.table
        hk, wk = sizes[k][0], sizes[k][1]
        if r1 < 0:
            r1 = hk
        if k == levels - 1:
            start = table.shape[0] - hk * wk
            return table[start + r0 * wk : start + r1 * wk]
        idx = self._bag_index(sizes, k, table.device)[r0 * wk : r1 * wk]
        return F.embedding_bag(idx, table, mode="sum")

    def responses(self, acc: Tensor, edge: Tensor) -> Tuple[Tensor, Tensor]:
        """B⁺ and B⁻ of one level from accumulated side products and edge energy C."""
        n = self.n_orient
        a = self.alpha
        if self.fast:
            sa = acc[:, :, :n]
            sb = acc[:, :, n:]
            if not torch.is_grad_enabled() or not (acc.requires_grad or edge.requires_grad):
                # the same arithmetic in place (no temporaries): t·1 is exact, e·u = u·e
                t1 = sa + sb  # the side kernels carry the ½
                t2 = sb - sa
                if a != 1.0:
                    t1.mul_(a)
                    t2.mul_(a)
                p1 = (t1 + 1.0).mul_(edge).relu_()
                p2 = (t2 + 1.0).mul_(edge).relu_()
                # 1 − t written in place as (−t) + 1: the same value (negation is exact)
                m2 = t2.neg_().add_(1.0).mul_(edge).relu_()
                m1 = t1.neg_().add_(1.0).mul_(edge).relu_()
                return p1.add_(p2), m2.add_(m1)
            t1 = sa + sb  # L⋆K⁺ − D⋆K⁻ (the side kernels carry the ½)
            t2 = sb - sa  # D⋆K⁺ − L⋆K⁻
            bp = torch.relu(edge * (1.0 + a * t1)) + torch.relu(edge * (1.0 + a * t2))
            bm = torch.relu(edge * (1.0 - a * t2)) + torch.relu(edge * (1.0 - a * t1))
            return bp, bm
        w = self.w_opp
        lp, lm = acc[:, :, :n], acc[:, :, n : 2 * n]
        dp, dm = acc[:, :, 2 * n : 3 * n], acc[:, :, 3 * n :]
        bp = torch.relu(edge * (1.0 + a * (lp - w * dm))) + torch.relu(edge * (1.0 + a * (dp - w * lm)))
        bm = torch.relu(edge * (1.0 + a * (lm - w * dp))) + torch.relu(edge * (1.0 + a * (dm - w * lp)))
        return bp, bm

    def forward(self, side: SideTable, k: int, edge: Tensor, r0: int = 0) -> Tuple[Tensor, Tensor]:
        """B⁺, B⁻ of level ``k`` (0-based) from the side table and that level's edge energy, on
        the rows r0 .. r0 + edge.shape[-2] of the level (all of it by default)."""
        with torch.autograd.profiler.record_function("avsm.bo.cross_scale"):
            acc = self.cross_scale(side, k, r0, r0 + edge.shape[-2])
        with torch.autograd.profiler.record_function("avsm.bo.responses"):
            return self.responses(acc, edge)
