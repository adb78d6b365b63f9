"""Proto-object region proposals: boxes from the grouping pyramid and the saliency map.

A grouping cell of level k (1-based) integrates border-ownership signals on an annulus of radius
R0 = 2 pixels of that level, so a peak of the grouping activity marks the centre of a proto-object
whose size follows from the level where the peak is strongest (Russell et al. 2014, ALGORITHM.md
§7). Level-k coordinates map to input pixels through the pyramid's *scale form* resampling (§2.2):
the continuous coordinate c (pixel centres at i + 0.5) of level k is c / f^(k-1) in the input, with
f = 0.7071. This is the exact mapping; the size ratio H / H_k differs from it because of the
ceiling in the level sizes (the coarse levels overhang the image: 13 level-8 rows span 147 input
rows of a 128-row image).

Two candidate sources feed one non-maximum suppression:

- **grouping peaks** (``source`` 0). Per level k the grouping activity is normalised per channel by
  its mean over the level and summed over the channels: Â_k = Σ_c G_c / mean(G_c). (The model's
  per-level N has already stretched every level to the same peak range, so the raw peak value does
  not select a scale; relative to the level's mean activity it does, and dividing per channel lets
  a channel that sees an object weakly still count.) Peaks are 3×3 local maxima of Â_k above
  ``peak_threshold`` · max Â_k, refined to sub-pixel precision by a parabola per axis. A peak's
  scale is the level j where Â_j, sampled bilinearly at the peak's centre, is largest (a parabola
  in j refines it). Peaks whose scale lies more than ``scale_tolerance`` levels from the level they
  were found on are side lobes of other structures and are dropped. The proto-object radius is
  ``radius_factor`` · R0 / f^(ŝ-1) input pixels and the box is the square centre ± radius. The
  factor (default 2.0) is calibrated on synthetic scenes of known objects (median radius / half
  side = 1.0): the winning level is about two half-octaves finer than the annulus geometry alone
  predicts, because the border-ownership stage accumulates centre-surround activity of coarser
  levels (§6.3).
- **salient regions** (``source`` 1): 8-connected components of the rescaled saliency map
  Lin_[0,1](S) above each threshold of ``thresholds`` (> 0.75 by default, §10), at the map's native
  resolution. The box is the component's extent on the bilinear iso-contour: a boundary cell's edge
  is placed where the value interpolated between its centre and its outside neighbour's centre
  crosses the threshold. The radius is half the geometric mean of the box sides.

Scores combine the saliency with the grouping support: score = sqrt(s · g), with s the rescaled
saliency Lin_[0,1](S) at a peak's centre (bilinear) or a region's maximum, and g the candidate's
Â at its centre and scale divided by the largest such value in the image (g = 1 when the image has
no grouping activity). A peak whose Â is largest on the finest level has no scale-space maximum
inside the pyramid (on the synthetic scenes these are mostly the corners of larger objects, where
the smallest annulus sees a convex piece of contour; genuine objects of radius <= 5 pixels are
the rest): its score is multiplied by ``boundary_penalty`` (0.1), which ranks it after every
interior maximum without removing it.

The connected components are a label propagation in torch (iterated 3×3 max-pooling of labels
inside the mask; no host round trip; checked against OpenCV in the tests), so the whole proposer is
TorchScript-scriptable through :meth:`ProtoObjectProposer.propose` and runs on the maps' device.

Equirectangular panoramas (``wrap=True``): the columns are circular. Peaks and components see
across the 0/2π seam, NMS measures overlap across it, and a box that crosses the seam is reported
unwrapped: ``x1`` in [0, W) and ``x2`` > W (at most x1 + W), with ``wrapped`` True;
:func:`split_wrapped_boxes` cuts such boxes into their two parts at the seam. Because of the
ceiling in the level sizes, the coarse levels overhang the image (level 8 of a 256-wide panorama
has 24 columns spanning 271.5 input pixels, the overhang filled by the pyramid's mirror padding),
so in this mode each level keeps only its columns whose centres lie inside [0, W) and treats those
as circular; the seam then sits within one cell of its true place on every level. The models
themselves pad by mirroring, not circularly, so their maps near the seam are not seamless; this
option makes the proposer's own neighbourhoods, boxes and NMS periodic.
"""
from __future__ import annotations

import math
from typing import Any, Dict, List, Optional, Sequence, Tuple

import torch
import torch.nn.functional as F
from torch import Tensor, nn
from torchvision.ops import batched_nms

from ..ops.normalization import lin_rescale
from ..ops.kernels import DEFAULT_R0
from ..proto.pyramid import HALF_OCTAVE, pyramid_sizes

__all__ = ["ProtoObjectProposer", "split_wrapped_boxes", "connected_components"]


def _pad_hw(x: Tensor, wrap: bool, value: float) -> Tensor:
    """Pad (B, C, h, w) by one cell: rows with ``value``, columns circularly if ``wrap``."""
    if wrap:
        x = torch.cat([x[..., -1:], x, x[..., :1]], dim=-1)
        return F.pad(x, [0, 0, 1, 1], value=value)
    return F.pad(x, [1, 1, 1, 1], value=value)


def _max3x3(x: Tensor, wrap: bool) -> Tensor:
    """3×3 max filter of (B, 1, h, w) (outside the map counts as -inf; columns circular if wrap)."""
    if wrap:
        x = torch.cat([x[..., -1:], x, x[..., :1]], dim=-1)
        return F.max_pool2d(x, kernel_size=3, stride=1, padding=[1, 0])
    return F.max_pool2d(x, kernel_size=3, stride=1, padding=1)


def _gather(x: Tensor, b: Tensor, iy: Tensor, ix: Tensor, wrap: bool) -> Tensor:
    """x[b, 0, iy, ix] with rows clamped and columns clamped (or circular if wrap)."""
    h, w = x.shape[-2], x.shape[-1]
    iy = iy.clamp(0, h - 1)
    ix = torch.remainder(ix, w) if wrap else ix.clamp(0, w - 1)
    return x[b, 0, iy, ix]


def _bilinear(x: Tensor, b: Tensor, u: Tensor, v: Tensor, wrap: bool) -> Tensor:
    """Bilinear value of (B, 1, h, w) at continuous coordinates (u = column, v = row; centres i+0.5)."""
    u = u - 0.5
    v = v - 0.5
    u0 = torch.floor(u)
    v0 = torch.floor(v)
    du = u - u0
    dv = v - v0
    iu = u0.long()
    iv = v0.long()
    a = _gather(x, b, iv, iu, wrap)
    c = _gather(x, b, iv, iu + 1, wrap)
    d = _gather(x, b, iv + 1, iu, wrap)
    e = _gather(x, b, iv + 1, iu + 1, wrap)
    return (a * (1 - du) + c * du) * (1 - dv) + (d * (1 - du) + e * du) * dv


def _parabola_offset(lo: Tensor, mid: Tensor, hi: Tensor) -> Tensor:
    """Vertex offset in [-0.5, 0.5] of the parabola through (-1, lo), (0, mid), (1, hi)."""
    den = lo - 2.0 * mid + hi
    off = torch.where(den < 0, 0.5 * (lo - hi) / torch.where(den < 0, den, -torch.ones_like(den)), torch.zeros_like(den))
    return off.clamp(-0.5, 0.5)


def connected_components(mask: Tensor, wrap: bool = False) -> Tensor:
    """8-connected component labels of a (B, h, w) boolean mask.

    Each component's label is 1 + the largest flat index (within its image) of its pixels; the
    background is 0. Labels propagate by iterated 3×3 max-pooling inside the mask until they stop
    changing (as many iterations as the longest geodesic path of a component).

    Args:
        mask: (B, h, w) bool.
        wrap: columns are circular (equirectangular panoramas).

    Returns:
        (B, h, w) int64 labels.
    """
    b, h, w = mask.shape[0], mask.shape[1], mask.shape[2]
    # float labels: exact for up to 2^24 cells per image, max-pool works on every backend.
    dt = torch.float32 if h * w < (1 << 24) else torch.float64
    m = mask.unsqueeze(1).to(dt)
    lab = (torch.arange(1, h * w + 1, device=mask.device, dtype=dt).view(1, 1, h, w) * m).contiguous()
    while True:
        nxt = F.max_pool2d(_pad_hw(lab, wrap, 0.0), kernel_size=3, stride=1) * m
        if bool(torch.equal(nxt, lab)):
            break
        lab = nxt
    return lab.squeeze(1).long()


def split_wrapped_boxes(boxes: Tensor, width: float) -> Tuple[Tensor, Tensor]:
    """Cut boxes that cross the seam (x2 > width) into their two parts.

    Args:
        boxes: (K, 4) xyxy with x1 in [0, width) and x2 <= x1 + width.
        width: panorama width W.

    Returns:
        (boxes (K', 4) inside [0, W], index (K',) into the input rows): a wrapped box gives
        [x1, y1, W, y2] and [0, y1, x2 - W, y2], in this order.
    """
    if boxes.dim() != 2 or boxes.shape[-1] != 4:
        raise ValueError(f"boxes: expected shape (K, 4), got {list(boxes.shape)}")
    idx = torch.arange(boxes.shape[0], device=boxes.device)
    cross = boxes[:, 2] > width
    left = boxes.clone()
    left[:, 2] = torch.where(cross, torch.full_like(left[:, 2], width), left[:, 2])
    right = boxes[cross].clone()
    right[:, 0] = 0.0
    right[:, 2] = right[:, 2] - width
    out = torch.cat([left, right], dim=0)
    oidx = torch.cat([idx, idx[cross]], dim=0)
    order = torch.argsort(oidx * 2 + (torch.arange(out.shape[0], device=boxes.device) >= boxes.shape[0]).long())
    return out[order], oidx[order]


class ProtoObjectProposer(nn.Module):
    """Proposals (boxes, scores, scales) from a proto-object model's grouping pyramid and saliency.

    :meth:`for_model` builds one with a model's own R0, pyramid factor and collapse level.

    Args:
        max_proposals: at most this many boxes per image after NMS (highest scores first).
        iou_threshold: NMS overlap threshold (0.5).
        min_size: boxes narrower or lower than this many input pixels are dropped (2).
        thresholds: saliency levels of the connected regions on Lin_[0,1](S) (values > t).
        peak_threshold: a grouping peak must reach this fraction of its level's maximum of Â (0.1).
        peak_levels: 1-based pyramid levels searched for peaks (default: all).
        radius_factor: proto-object radius in units of the level's annulus radius (calibrated 2.0).
        r0: annulus radius R0 in pixels of a level (the default DoG's, 2).
        factor: pyramid factor f (half-octave 0.7071 by default; 0.5 full-octave).
        collapse_level: pyramid level of the saliency map (8).
        wrap: equirectangular panorama (circular columns; see the module notes).
        scale_tolerance: largest distance, in levels, between a peak's level and its scale (1.5).
        boundary_penalty: score factor of peaks whose scale is the finest level (0.1; 0 drops them).

    Call:
        ``proposer(out, image_size=(H, W))`` with ``out`` a zoo model's output (``.saliency``
        (B, 1, h, w) and ``.grouping``, a list of (B, C, H_k, W_k)); or
        ``proposer.propose(saliency, grouping, (H, W))`` (TorchScript). ``grouping`` may be
        empty, then only the salient regions are proposed.

    Returns:
        one dict per image: ``boxes`` (K, 4) xyxy float in input pixels, clipped to the image;
        ``scores`` (K,) in [0, 1], decreasing; ``scale`` (K,) proto-object radius in input pixels;
        ``source`` (K,) int64 (0 grouping peak, 1 salient region); ``wrapped`` (K,) bool.

    Example:
        >>> import torch, avsm_torch
        >>> out = avsm_torch.create_model("russell2014")(torch.rand(1, 3, 64, 64))
        >>> props = ProtoObjectProposer(max_proposals=20)(out, image_size=(64, 64))
        >>> props[0]["boxes"].shape[-1]
        4
    """

    def __init__(
        self,
        max_proposals: int = 100,
        iou_threshold: float = 0.5,
        min_size: float = 2.0,
        thresholds: Sequence[float] = (0.75,),
        peak_threshold: float = 0.1,
        peak_levels: Optional[Sequence[int]] = None,
        radius_factor: float = 2.0,
        r0: float = DEFAULT_R0,
        factor: float = HALF_OCTAVE,
        collapse_level: int = 8,
        wrap: bool = False,
        scale_tolerance: float = 1.5,
        boundary_penalty: float = 0.1,
    ) -> None:
        super().__init__()
        if int(max_proposals) < 1:
            raise ValueError(f"max_proposals: expected an integer >= 1, got {max_proposals}")
        if not 0.0 < float(iou_threshold) <= 1.0:
            raise ValueError(f"iou_threshold: expected a value in (0, 1], got {iou_threshold}")
        if float(min_size) < 0.0:
            raise ValueError(f"min_size: expected >= 0, got {min_size}")
        ths = [float(t) for t in thresholds]
        for t in ths:
            if not 0.0 <= t < 1.0:
                raise ValueError(f"thresholds: expected values in [0, 1), got {list(thresholds)}")
        if not 0.0 <= float(peak_threshold) < 1.0:
            raise ValueError(f"peak_threshold: expected a value in [0, 1), got {peak_threshold}")
        if not 0.0 < float(factor) < 1.0:
            raise ValueError(f"factor: expected 0 < factor < 1, got {factor}")
        if float(radius_factor) <= 0.0 or float(r0) <= 0.0:
            raise ValueError(f"radius_factor, r0: expected > 0, got {radius_factor}, {r0}")
        if int(collapse_level) < 1:
            raise ValueError(f"collapse_level: expected >= 1, got {collapse_level}")
        if float(scale_tolerance) < 0.0:
            raise ValueError(f"scale_tolerance: expected >= 0, got {scale_tolerance}")
        if not 0.0 <= float(boundary_penalty) <= 1.0:
            raise ValueError(f"boundary_penalty: expected a value in [0, 1], got {boundary_penalty}")
        levels = [int(k) for k in peak_levels] if peak_levels is not None else list(range(1, 65))
        for k in levels:
            if k < 1:
                raise ValueError(f"peak_levels: expected 1-based levels >= 1, got {list(levels)}")
        self.max_proposals = int(max_proposals)
        self.iou_threshold = float(iou_threshold)
        self.min_size = float(min_size)
        self.thresholds: List[float] = ths
        self.peak_threshold = float(peak_threshold)
        self.peak_levels: List[int] = levels
        self.radius_factor = float(radius_factor)
        self.r0 = float(r0)
        self.factor = float(factor)
        self.collapse_level = int(collapse_level)
        self.wrap = bool(wrap)
        self.scale_tolerance = float(scale_tolerance)
        self.boundary_penalty = float(boundary_penalty)

    @classmethod
    def for_model(cls, model: nn.Module, **options: Any) -> "ProtoObjectProposer":
        """A proposer with the geometry of a proto-object model: its R0, pyramid factor and collapse level.

        Args:
            model: a proto-object zoo model (eager or scripted), i.e. one with a ``core``
                (:class:`~avsm_torch.proto.core.ProtoObjectCore`).
            **options: the other arguments of :class:`ProtoObjectProposer` (they may also
                override the geometry).
        """
        core = getattr(model, "core", None)
        if core is None:
            raise TypeError(f"model: expected a proto-object model (with a .core), got {type(model).__name__}")
        geometry: Dict[str, Any] = dict(r0=core.r0, factor=core.pyramid.factor, collapse_level=core.merge.collapse_level)
        geometry.update(options)
        return cls(**geometry)

    # ------------------------------------------------------------------ checks
    def _check(self, saliency: Tensor, grouping: List[Tensor], image_size: List[int]) -> List[Tuple[int, int]]:
        if len(image_size) != 2 or image_size[0] < 1 or image_size[1] < 1:
            raise ValueError(f"image_size: expected (H, W) with H, W >= 1, got {image_size}")
        if saliency.dim() != 4 or saliency.shape[1] != 1:
            raise ValueError(f"saliency: expected shape (B, 1, h, w), got {list(saliency.shape)}")
        if not saliency.is_floating_point():
            raise TypeError(f"saliency: expected a floating-point tensor, got {saliency.dtype}")
        hh, ww = image_size[0], image_size[1]
        n = max(len(grouping), self.collapse_level)
        sizes = pyramid_sizes(hh, ww, n, self.factor)
        hs, ws = sizes[self.collapse_level - 1]
        if saliency.shape[2] != hs or saliency.shape[3] != ws:
            raise ValueError(
                f"image_size: a {hh}x{ww} image has a level-{self.collapse_level} saliency map of "
                f"{hs}x{ws}, but the saliency map is {saliency.shape[2]}x{saliency.shape[3]}; pass the size "
                f"of the image the model saw"
            )
        for k, g in enumerate(grouping):
            if not g.is_floating_point():
                raise TypeError(f"grouping: expected floating-point tensors, got {g.dtype} at level {k + 1}")
            if g.dim() != 4 or g.shape[0] != saliency.shape[0]:
                raise ValueError(
                    f"grouping: expected level {k + 1} of shape (B={saliency.shape[0]}, C, h, w), got {list(g.shape)}"
                )
            if g.shape[2] != sizes[k][0] or g.shape[3] != sizes[k][1]:
                raise ValueError(
                    f"image_size: a {hh}x{ww} image has a level-{k + 1} grouping map of {sizes[k][0]}x{sizes[k][1]}, "
                    f"but grouping[{k}] is {g.shape[2]}x{g.shape[3]}"
                )
        return sizes

    # ------------------------------------------------------------- candidates
    @staticmethod
    def _normalised(grouping: List[Tensor], dt: torch.dtype) -> List[Tensor]:
        """Â_k = Σ_c G_c / mean(G_c) per level: each channel relative to its level's mean activity."""
        out: List[Tensor] = []
        for g in grouping:
            g = g.to(dt)
            mean = g.mean(dim=(2, 3), keepdim=True)
            inv = torch.where(mean > 0, 1.0 / torch.where(mean > 0, mean, torch.ones_like(mean)), torch.zeros_like(mean))
            out.append((g * inv).sum(dim=1, keepdim=True))
        return out

    def _profile(self, norm: List[Tensor], b: Tensor, cx: Tensor, cy: Tensor) -> Tensor:
        """(N, levels) bilinear values of every Â_j at the candidate centres (input pixels)."""
        prof: List[Tensor] = []
        for j in range(len(norm)):
            s = self.factor ** j
            prof.append(_bilinear(norm[j], b, cx * s, cy * s, self.wrap))
        return torch.stack(prof, dim=1)

    def _peaks(self, norm: List[Tensor]) -> Tuple[Tensor, Tensor, Tensor, Tensor, Tensor, Tensor]:
        """Grouping-peak candidates: (batch idx, cx, cy, radius, strength, interior) in input pixels."""
        dev = norm[0].device
        dt = norm[0].dtype
        nl = len(norm)
        peak_b: List[Tensor] = []
        peak_x: List[Tensor] = []
        peak_y: List[Tensor] = []
        peak_k: List[Tensor] = []
        for k in range(nl):
            if (k + 1) not in self.peak_levels:
                continue
            a = norm[k]
            # the floor is > 0 even where the level is blank, so zeros are never peaks
            floor = (self.peak_threshold * a.amax(dim=(2, 3), keepdim=True)).clamp(min=1e-30)
            idx = ((a >= _max3x3(a, self.wrap)) & (a >= floor)).nonzero()
            if idx.shape[0] == 0:
                continue
            b, iy, ix = idx[:, 0], idx[:, 2], idx[:, 3]
            c = a[b, 0, iy, ix]
            left = _gather(a, b, iy, ix - 1, self.wrap)
            right = _gather(a, b, iy, ix + 1, self.wrap)
            up = _gather(a, b, iy - 1, ix, self.wrap)
            down = _gather(a, b, iy + 1, ix, self.wrap)
            # the interior of a plateau is not a peak: some 4-neighbour must be lower
            strict = c > torch.minimum(torch.minimum(left, right), torch.minimum(up, down))
            b, iy, ix, c = b[strict], iy[strict], ix[strict], c[strict]
            left, right, up, down = left[strict], right[strict], up[strict], down[strict]
            dx = _parabola_offset(left, c, right)
            dy = _parabola_offset(up, c, down)
            pix = self.factor ** (-k)
            peak_b.append(b)
            peak_x.append((ix.to(dt) + 0.5 + dx) * pix)
            peak_y.append((iy.to(dt) + 0.5 + dy) * pix)
            peak_k.append(torch.full_like(b, k))
        if len(peak_b) == 0:
            z = torch.zeros(0, dtype=dt, device=dev)
            return torch.zeros(0, dtype=torch.long, device=dev), z, z, z, z, torch.zeros(0, dtype=torch.bool, device=dev)
        b = torch.cat(peak_b)
        cx = torch.cat(peak_x)
        cy = torch.cat(peak_y)
        kk = torch.cat(peak_k)
        p = self._profile(norm, b, cx, cy)
        best = p.argmax(dim=1)
        lo = p.gather(1, (best - 1).clamp(min=0).unsqueeze(1)).squeeze(1)
        hi = p.gather(1, (best + 1).clamp(max=nl - 1).unsqueeze(1)).squeeze(1)
        mid = p.gather(1, best.unsqueeze(1)).squeeze(1)
        off = _parabola_offset(lo, mid, hi)
        off = torch.where((best == 0) | (best == nl - 1), torch.zeros_like(off), off)
        level = best.to(dt) + off
        # a peak found far from its own scale is a side lobe of another structure
        good = (level - kk.to(dt)).abs() <= self.scale_tolerance
        radius = self.radius_factor * self.r0 * torch.pow(torch.full_like(level, 1.0 / self.factor), level)
        interior = best > 0
        return b[good], cx[good], cy[good], radius[good], mid[good], interior[good]

    def _regions(self, sal: Tensor, width: float) -> Tuple[Tensor, Tensor, Tensor, Tensor, Tensor, Tensor]:
        """Salient-region candidates: (batch idx, x1, y1, x2, y2, score) in input pixels."""
        dev = sal.device
        dt = sal.dtype
        bsz, h, w = sal.shape[0], sal.shape[2], sal.shape[3]
        pix = self.factor ** (-(self.collapse_level - 1))
        period = width / pix
        s = sal[:, 0]
        out_b: List[Tensor] = []
        out_box: List[Tensor] = []
        out_s: List[Tensor] = []
        yy = torch.arange(h, device=dev, dtype=dt).view(1, h, 1).expand(bsz, h, w)
        xx = torch.arange(w, device=dev, dtype=dt).view(1, 1, w).expand(bsz, h, w)
        for t in self.thresholds:
            mask = s > t
            if not bool(mask.any()):
                continue
            lab = connected_components(mask, self.wrap)
            sel = lab > 0
            gid = torch.arange(bsz, device=dev).view(bsz, 1, 1) * (h * w + 1) + lab
            uniq, inv = torch.unique(gid[sel], return_inverse=True)
            k = uniq.shape[0]
            bidx = torch.div(uniq, h * w + 1, rounding_mode="floor")
            vals = s[sel]
            px = xx[sel]
            py = yy[sel]
            # sub-cell edges on the bilinear iso-contour: a cell whose outside neighbour is below
            # t has its edge where the interpolation between the two centres crosses t.
            sp = F.pad(s.unsqueeze(1), [0, 0, 1, 1], mode="replicate")
            sp = torch.cat([sp[..., -1:], sp, sp[..., :1]], dim=-1) if self.wrap else F.pad(sp, [1, 1, 0, 0], mode="replicate")
            sp = sp[:, 0]
            left = sp[:, 1:-1, :-2][sel]
            right = sp[:, 1:-1, 2:][sel]
            up = sp[:, :-2, 1:-1][sel]
            down = sp[:, 2:, 1:-1][sel]
            x1c = self._edge(px, vals, left, t, True, w, self.wrap)
            x2c = self._edge(px, vals, right, t, False, w, self.wrap)
            y1c = self._edge(py, vals, up, t, True, h, False)
            y2c = self._edge(py, vals, down, t, False, h, False)
            if self.wrap:
                # each component's columns are unwrapped after its largest circular gap
                occ = torch.zeros(k, w, dtype=torch.bool, device=dev)
                occ[inv, px.long()] = True
                start = self._arc_start(occ)
                # one period is the panorama width: W·f^(c-1) cells, not the (overhanging) map width
                shift = (px.long() < start[inv]).to(dt) * period
                x1c = x1c + shift
                x2c = x2c + shift
            x1 = torch.full((k,), math.inf, dtype=dt, device=dev).scatter_reduce(0, inv, x1c, "amin")
            x2 = torch.full((k,), -math.inf, dtype=dt, device=dev).scatter_reduce(0, inv, x2c, "amax")
            y1 = torch.full((k,), math.inf, dtype=dt, device=dev).scatter_reduce(0, inv, y1c, "amin")
            y2 = torch.full((k,), -math.inf, dtype=dt, device=dev).scatter_reduce(0, inv, y2c, "amax")
            if self.wrap:
                over = x1 >= period
                x1 = torch.where(over, x1 - period, x1)
                x2 = torch.where(over, x2 - period, x2)
            score = torch.zeros(k, dtype=dt, device=dev).scatter_reduce(0, inv, vals, "amax", include_self=False)
            out_b.append(bidx)
            out_box.append(torch.stack([x1, y1, x2, y2], dim=1) * pix)
            out_s.append(score.clamp(0.0, 1.0))
        if len(out_b) == 0:
            z = torch.zeros(0, dtype=dt, device=dev)
            return torch.zeros(0, dtype=torch.long, device=dev), z, z, z, z, z
        box = torch.cat(out_box)
        return torch.cat(out_b), box[:, 0], box[:, 1], box[:, 2], box[:, 3], torch.cat(out_s)

    @staticmethod
    def _edge(pos: Tensor, val: Tensor, nb: Tensor, t: float, low: bool, hi: int, wrap: bool) -> Tensor:
        """Edge coordinate (cell units) of each component cell towards one neighbour.

        A cell whose neighbour is also above ``t`` contributes its centre; one whose neighbour is
        below contributes the threshold crossing between the two centres; at the map border
        (without wrap) the border itself.
        """
        inside = nb > t
        frac = (val - t) / torch.where(val > nb, val - nb, torch.ones_like(val))
        frac = frac.clamp(0.0, 1.0)
        if low:
            edge = pos + 0.5 - frac
            centre = pos + 0.5
            border = pos == 0
            e = torch.where(inside, centre, edge)
            if not wrap:
                e = torch.where(border, torch.zeros_like(e), e)
        else:
            edge = pos + 0.5 + frac
            centre = pos + 0.5
            border = pos == hi - 1
            e = torch.where(inside, centre, edge)
            if not wrap:
                e = torch.where(border, torch.full_like(e, float(hi)), e)
        return e

    @staticmethod
    def _arc_start(occ: Tensor) -> Tensor:
        """First column after the largest circular run of unoccupied columns, per row of (K, w)."""
        k, w = occ.shape[0], occ.shape[1]
        occ2 = torch.cat([occ, occ], dim=1)
        idx = torch.arange(2 * w, device=occ.device).view(1, -1).expand(k, 2 * w)
        last = torch.where(occ2, idx, torch.full_like(idx, -1)).cummax(dim=1).values
        run = torch.where(occ2, torch.zeros_like(idx), idx - last)
        end = run.argmax(dim=1)
        gap = run.gather(1, end.unsqueeze(1)).squeeze(1)
        start = torch.remainder(end + 1, w)
        return torch.where(gap > 0, start, torch.zeros_like(start))

    # ------------------------------------------------------------------- main
    @torch.jit.export
    def propose(self, saliency: Tensor, grouping: List[Tensor], image_size: List[int]) -> List[Dict[str, Tensor]]:
        """Proposals from the maps themselves (the scriptable core; see the class notes)."""
        self._check(saliency, grouping, image_size)
        hh, ww = float(image_size[0]), float(image_size[1])
        bsz = saliency.shape[0]
        dev = saliency.device
        dt = saliency.dtype
        if not bool(torch.isfinite(saliency).all()):
            raise ValueError("saliency: expected finite values, got NaN or inf")
        if self.wrap:
            # the ceiling sizes make every coarse level overhang the image (mirror-padded content,
            # §2.1); only the columns whose centres lie inside [0, W) are circular
            grouping = [g[..., : self._seam_columns(ww, k, g.shape[-1])] for k, g in enumerate(grouping)]
            saliency = saliency[..., : self._seam_columns(ww, self.collapse_level - 1, saliency.shape[-1])]
        sal = lin_rescale(saliency)
        sc8 = self.factor ** (self.collapse_level - 1)
        nl = len(grouping)
        norm: List[Tensor] = self._normalised(grouping, dt) if nl > 0 else []
        if nl > 0:
            pb, cx, cy, rad, pstr, interior = self._peaks(norm)
        else:
            z = torch.zeros(0, dtype=dt, device=dev)
            pb, cx, cy, rad, pstr, interior = torch.zeros(0, dtype=torch.long, device=dev), z, z, z, z, z > 0
        rb, x1, y1, x2, y2, rsal = self._regions(sal, ww)
        psal = _bilinear(sal, pb, cx * sc8, cy * sc8, self.wrap).clamp(0.0, 1.0)
        rrad = 0.5 * torch.sqrt((x2 - x1) * (y2 - y1))
        boxes = torch.cat([torch.stack([cx - rad, cy - rad, cx + rad, cy + rad], dim=1), torch.stack([x1, y1, x2, y2], dim=1)])
        scale = torch.cat([rad, rrad])
        bidx = torch.cat([pb, rb])
        source = torch.cat([torch.zeros_like(pb), torch.ones_like(rb)])
        sal_c = torch.cat([psal, rsal])
        if nl > 0:
            # grouping support of a region: Â at its centre, interpolated at the level of its radius
            lev = torch.log(rrad.clamp(min=1e-6) / (self.radius_factor * self.r0)) / math.log(1.0 / self.factor)
            lev = lev.clamp(0.0, float(nl - 1))
            prof = self._profile(norm, rb, 0.5 * (x1 + x2), 0.5 * (y1 + y2))
            j0 = torch.floor(lev).long()
            j1 = (j0 + 1).clamp(max=nl - 1)
            t = lev - j0.to(dt)
            rstr = prof.gather(1, j0.unsqueeze(1)).squeeze(1) * (1 - t) + prof.gather(1, j1.unsqueeze(1)).squeeze(1) * t
            strength = torch.cat([pstr, rstr])
            smax = torch.zeros(bsz, dtype=dt, device=dev).scatter_reduce(0, bidx, strength, "amax", include_self=False)
            smax_c = smax[bidx]
            g = torch.where(smax_c > 0, strength / torch.where(smax_c > 0, smax_c, torch.ones_like(smax_c)), torch.ones_like(strength))
        else:
            g = torch.ones_like(sal_c)
        inner = torch.cat([interior, torch.ones_like(rb, dtype=torch.bool)])
        scores = torch.sqrt(sal_c * g) * torch.where(inner, torch.ones_like(g), torch.full_like(g, self.boundary_penalty))
        # clip: rows always; columns to [0, W] or, for panoramas, x1 into [0, W) and width <= W
        boxes[:, 1] = boxes[:, 1].clamp(0.0, hh)
        boxes[:, 3] = boxes[:, 3].clamp(0.0, hh)
        if self.wrap:
            wid = (boxes[:, 2] - boxes[:, 0]).clamp(max=ww)
            x1w = torch.remainder(boxes[:, 0], ww)
            boxes = torch.stack([x1w, boxes[:, 1], x1w + wid, boxes[:, 3]], dim=1)
        else:
            boxes[:, 0] = boxes[:, 0].clamp(0.0, ww)
            boxes[:, 2] = boxes[:, 2].clamp(0.0, ww)
        ok = ((boxes[:, 2] - boxes[:, 0]) >= max(self.min_size, 1e-6)) & ((boxes[:, 3] - boxes[:, 1]) >= max(self.min_size, 1e-6))
        ok = ok & (scores > 0)
        boxes, scores, scale, bidx, source = boxes[ok], scores[ok], scale[ok], bidx[ok], source[ok]
        keep = self._nms(boxes, scores, bidx, ww)
        res: List[Dict[str, Tensor]] = []
        kb = bidx[keep]
        for i in range(bsz):
            sel = keep[kb == i][: self.max_proposals]
            bx = boxes[sel]
            res.append(
                {
                    "boxes": bx,
                    "scores": scores[sel],
                    "scale": scale[sel],
                    "source": source[sel],
                    "wrapped": bx[:, 2] > ww,
                }
            )
        return res

    def _seam_columns(self, width: float, k: int, n: int) -> int:
        """Columns u of level k (0-based) whose centres (u + 0.5) / f^k lie inside [0, width)."""
        return max(1, min(n, int(math.ceil(width * self.factor**k - 0.5))))

    def _nms(self, boxes: Tensor, scores: Tensor, bidx: Tensor, width: float) -> Tensor:
        """Indices kept by per-image NMS, by decreasing score (overlap across the seam if wrap)."""
        if not self.wrap:
            return batched_nms(boxes, scores, bidx, self.iou_threshold)
        n = boxes.shape[0]
        sh = torch.tensor([width, 0.0, width, 0.0], dtype=boxes.dtype, device=boxes.device)
        allb = torch.cat([boxes - sh, boxes, boxes + sh])
        keep = batched_nms(allb, scores.repeat(3), bidx.repeat(3), self.iou_threshold)
        orig = torch.zeros(3 * n, dtype=torch.bool, device=boxes.device)
        orig[keep] = True
        # a box survives when none of its three copies was suppressed
        alive = orig.view(3, n).all(dim=0)
        kept = keep[(keep >= n) & (keep < 2 * n)] - n
        return kept[alive[kept]]

    @torch.jit.unused
    def forward(self, out, image_size: Tuple[int, int]) -> List[Dict[str, Tensor]]:
        """Proposals from a zoo model's output (``.saliency``, ``.grouping``); eager only."""
        sal = getattr(out, "saliency", None)
        if not isinstance(sal, torch.Tensor):
            raise TypeError(f"out: expected a zoo model output with a .saliency tensor, got {type(out).__name__}")
        grp = getattr(out, "grouping", None)
        grp = [] if grp is None else list(grp)
        if not isinstance(image_size, (tuple, list)) or len(image_size) != 2:
            raise ValueError(f"image_size: expected (H, W), got {image_size!r}")
        return self.propose(sal, grp, [int(image_size[0]), int(image_size[1])])

