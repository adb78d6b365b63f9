"""Proto-object region proposals: boxes from the grouping pyramid, ranked by whole-object evidence.

The model's output holds, per pyramid level k and channel c, the normalised grouping activity
G_c^k = Σ_sub N(G^k_sub) (ALGORITHM.md §7); the saliency map is their across-scale sum at the
collapse level (level 8, cells of 1/f^7 = 11.3 input pixels), too coarse to outline objects a few
cells wide. On the finest levels the grouping activity traces each object's outline (a closed
ring for a uniform object), so the proposer cuts those levels into regions and ranks their boxes:

1. **Candidates.** For each of the finest ``levels`` levels, the candidate maps are the channel
   sum Σ_c G_c^k and, with ``channel_maps``, each G_c^k (an object salient in one channel only
   stays separate from its neighbours there), max-pooled by ``floor(short side / fine_cells)``
   (a 240-row frame: level 1 by 2, its cells 2 pixels) and divided by their maxima. Each map is
   cut at ``n_thresholds`` levels spaced geometrically over ``threshold_range``; every 8-connected
   component (:func:`component_boxes`: row runs joined by hooking and pointer jumping) gives the
   box of its cells, in input pixels. So does every region a cut *encloses* (with
   ``enclosed_grow`` > 0, on its lowest ``enclosed_cuts`` cuts): a component of the cut's
   complement that touches no image border is the inside of an outline ring, one per object even
   where touching objects share an edge (their outlines join into one component) and for dim
   objects on a textured ground (a quiet hole in the ground's activity); its box grows by
   ``enclosed_grow`` cells to take in the outline. So does every *quiet* region (with
   ``quiet_cuts``): the channel sum, box-filtered over ``quiet_smooth`` cells, below fractions of
   its mean, components off the border: the quiet inside of a large low-contrast object whose
   faint outline leaks into the ground's activity at every cut. Boxes narrower or lower than
   ``min_size`` are dropped.
2. **Evidence** of a box, the product of four factors in [0, 1], each with its exponent:
   *inside*, the mean of the region map F inside the box, where F is the across-scale sum of
   every level resampled onto the *region level* m (the level whose short side has about
   ``region_cells`` cells) through the pyramid's exact coordinate mapping (the continuous
   coordinate c of level k is c·f^(m-k) on level m, §2.2) with a tent kernel whose width follows
   the scale ratio, scaled to a maximum of 1; *contrast*, 1 − (mean of F on a ring of relative
   width ``ring`` around the box) / (mean inside), clamped to [0, 1]: a whole object is a salient
   plateau with low surround, a fragment of a larger one has salient surround; *tightness*, per
   side 1 − (mean of the finest level's channel sum on a strip just outside that side) / (mean on
   the strip just inside), strips of ``tight_frac`` of the box's side, averaged over the four
   sides: an object's outline ends at its box, a fragment's continues past the side where it was
   cut; *hollowness* (with ``hollow_power``), 1 − (mean of that map in the box's core, the box
   less those inside strips) / (mean on the strips), lifted by ``hollow_floor``: a uniform
   object is active along its outline only, a texture patch all over; its exponent ramps up with
   the box's shorter side to full at ``hollow_size`` input pixels (a small object's outline fills its
   box). The contrast factor of an enclosed or quiet region is lifted by ``contrast_floor`` (a
   quiet low-contrast object is darker than its surround on F). Boxes that reach into the
   padding beyond the image are measured on the map part inside.
3. **Vote.** A box's score is Σ_j IoU_ij · evidence_j over the candidates j of its image that
   overlap it by more than ``vote_iou`` (itself included): the box that many cuts of many levels
   and channels agree on wins over the fragments each single cut produces. Scores are divided by
   the image's largest.
4. **NMS** at ``iou_threshold`` (across the seam for panoramas), then the first
   ``max_proposals``.

Every tunable is a key of the zoo YAML's ``proposals:`` section; the defaults are the values the
benchmark (``python tools/bench.py proposals``) chose on its tuning seeds.

Equirectangular panoramas (``wrap=True``): the columns are circular. Components see across the
0/2π seam, NMS measures overlap across it, and a box that crosses the seam is reported unwrapped:
``x1`` in [0, W) and ``x2`` > W (at most x1 + W), with ``wrapped`` True; :func:`split_wrapped_boxes`
cuts such boxes into their two parts. Because of the ceiling in the level sizes the coarse levels
overhang the image (mirror-padded content, §2.1), so in this mode each level keeps only its columns
whose centres lie inside [0, W) and treats those as circular; the seam then sits within one cell of
its true place on every level. The models themselves pad by mirroring, not circularly, so their
maps near the seam are not seamless; this option makes the proposer's own neighbourhoods, boxes
and NMS periodic.

Everything runs in torch on the maps' device, and :meth:`ProtoObjectProposer.propose` is
TorchScript-scriptable.
"""
from __future__ import annotations

import math
from typing import Any, Dict, List, Sequence, Tuple

import torch
import torch.nn.functional as F
from torch import Tensor, nn
from torchvision.ops import batched_nms

from . import native as _native
from ..ops.kernels import DEFAULT_R0
from ..proto.pyramid import HALF_OCTAVE, pyramid_sizes

__all__ = ["ProtoObjectProposer", "split_wrapped_boxes", "connected_components", "component_boxes", "basins"]


@torch.jit.unused
def _set_cells_by_word(x: Tensor) -> Tensor:
    """``torch.nonzero(x).squeeze(1)`` of a flat bool tensor whose length is a multiple of 8, found
    word by word (8 cells an int64; the few words that hold a set cell, then their bytes): a
    third of the time on the CPU for sparse masks. Eager only (TorchScript has no view(dtype))."""
    words = torch.nonzero(x.view(torch.int64) != 0).squeeze(1)
    hit = torch.nonzero(x.view(-1, 8)[words]).t()
    return words[hit[0]] * 8 + hit[1]


def _run_roots(mask: Tensor, wrap: bool) -> Tuple[Tensor, Tensor, Tensor]:
    """Row runs of a (B, h, w) boolean mask and their 8-connected components.

    The runs come from one pass over the mask, each row padded by an unset cell (its set/unset
    transitions pair up as run start, run end + 1); a run's neighbours in the next row are the
    runs overlapping its columns widened by one, a contiguous range of the sorted runs found by
    binary search. The runs are the nodes of a graph whose edges join runs that touch in adjacent
    rows (and, with ``wrap``, across the seam); its components come from hooking and pointer
    jumping (Shiloach–Vishkin): a few dozen vectorised passes over the runs, whatever the shapes.

    Returns:
        (start (R,) flat index (over B·h·w) of each run's first cell, end (R,) flat index of its
        last cell, root (R,) index of the smallest run of its component); runs in flat order.
    """
    b, h, w = mask.shape[0], mask.shape[1], mask.shape[2]
    dev = mask.device
    m = mask.to(torch.bool)
    if w > 1 and not wrap and not bool(m[:, :, -1].any()):
        wp = w  # the last column is unset already: it is the padding (and the runs keep their columns)
        flat = m.reshape(-1)
    else:
        wp = w + 1
        pad = torch.zeros(b, h, wp, dtype=torch.bool, device=dev)
        pad[:, :, :w] = m
        flat = pad.reshape(-1)
    n = b * h * wp
    # x[i] = padded cell i ^ cell i - 1 marks the transitions (the length a multiple of 8, the tail unset)
    x = torch.empty((n + 7) // 8 * 8, dtype=torch.bool, device=dev)
    x[n:] = False
    x[0] = flat[0]
    torch.bitwise_xor(flat[1:], flat[:-1], out=x[1:n])
    if torch.jit.is_scripting():
        t = torch.nonzero(x).squeeze(1)  # TorchScript has no reinterpreting view(dtype)
    else:
        t = _set_cells_by_word(x)
    ps = t[0::2].contiguous()  # padded flat index of each run's first cell
    pe = t[1::2] - 1  # and of its last
    row = torch.div(ps, wp, rounding_mode="floor")  # row over the B·h rows
    xs = ps - row * wp
    xe = pe - row * wp
    starts = row * w + xs
    ends = row * w + xe
    n_runs = ps.shape[0]
    if n_runs == 0:
        return starts, ends, starts
    ar = torch.arange(n_runs, device=dev)
    us: List[Tensor] = []
    vs: List[Tensor] = []
    y = torch.remainder(row, h)
    has_next = y < h - 1
    base = (row + 1) * wp  # padded flat index of the next row's first cell
    if h > 1:
        # the runs of the next row that end at or after column xs - 1 and start at or before xe + 1
        lo = torch.searchsorted(pe, base + xs - 1)
        hi = torch.searchsorted(ps, base + xe + 1, right=True) - 1
        cnt = torch.where(has_next, (hi - lo + 1).clamp(min=0), torch.zeros_like(lo))
        src = torch.repeat_interleave(ar, cnt)
        first = torch.cumsum(cnt, dim=0) - cnt
        k = torch.arange(src.shape[0], device=dev) - torch.repeat_interleave(first, cnt)
        us.append(src)
        vs.append(torch.repeat_interleave(lo, cnt) + k)
    if wrap and w > 1:
        last = n_runs - 1
        # the run that ends at column w - 1 of the same row, for a run at column 0
        j = torch.searchsorted(pe, row * wp + w - 1).clamp(max=last)
        e = (xs == 0) & (pe[j] == row * wp + w - 1)
        us.append(ar[e])
        vs.append(j[e])
        if h > 1:
            # diagonals across the seam: column 0 to column w - 1 of the next row, and back
            j = torch.searchsorted(pe, base + w - 1).clamp(max=last)
            e = has_next & (xs == 0) & (pe[j] == base + w - 1)
            us.append(ar[e])
            vs.append(j[e])
            j = torch.searchsorted(ps, base).clamp(max=last)
            e = has_next & (xe == w - 1) & (ps[j] == base)
            us.append(ar[e])
            vs.append(j[e])
    if len(us) == 0:
        return starts, ends, ar
    u = torch.cat(us)
    v = torch.cat(vs)
    parent = torch.arange(n_runs, device=dev)
    while True:
        pu = parent[u]
        pv = parent[v]
        if bool(torch.equal(pu, pv)):
            break
        # hook: the larger root points to the smaller one (edges already inside one tree hook
        # a root to itself)
        parent = parent.scatter_reduce(0, torch.maximum(pu, pv), torch.minimum(pu, pv), "amin")
        while True:
            nxt = parent[parent]
            if bool(torch.equal(nxt, parent)):
                break
            parent = nxt
    return starts, ends, parent


def connected_components(mask: Tensor, wrap: bool = False) -> Tensor:
    """8-connected component labels of a (B, h, w) boolean mask.

    Each component's label is 1 + the largest flat index (within its image) of its pixels; the
    background is 0. Computed on the mask's row runs (see :func:`component_boxes`).

    Args:
        mask: (B, h, w) bool.
        wrap: columns are circular (equirectangular panoramas).

    Returns:
        (B, h, w) int64 labels.
    """
    b, h, w = mask.shape[0], mask.shape[1], mask.shape[2]
    m = mask.to(torch.bool)
    lab = torch.zeros(b * h * w, dtype=torch.long, device=mask.device)
    starts, ends, root = _run_roots(m, wrap)
    if starts.numel() == 0:
        return lab.view(b, h, w)
    big = torch.zeros_like(root).scatter_reduce(0, root, torch.remainder(ends, h * w), "amax", include_self=False)
    cells = torch.nonzero(m.reshape(-1)).squeeze(1)
    run = torch.searchsorted(starts, cells, right=True) - 1  # the run of every set cell
    return lab.index_put((cells,), big[root[run]] + 1).view(b, h, w)


@torch.jit.unused
def _native_integral_at(ii: Tensor, b: Tensor, x: Tensor, y: Tensor) -> Tensor:
    return _native.integral_at(ii, b, x, y)


@torch.jit.unused
def _native_vote(sb: Tensor, se: Tensor, lo: Tensor, hi: Tensor, t: float, wrap: bool, width: float) -> Tensor:
    """:func:`~avsm_torch.proposals.native.vote`: the votes of one image's area-sorted boxes in one
    pass (1.15 -> 0.5 ms an image on the cluttered scenes)."""
    return _native.vote(sb, se, lo, hi, t, wrap, width)


@torch.jit.unused
def _native_boxes(mask: Tensor, wrap: bool) -> Tuple[Tensor, Tensor, Tensor, Tensor, Tensor, Tensor]:
    return _native.component_boxes(mask, wrap)


def component_boxes(mask: Tensor, wrap: bool = False) -> Tuple[Tensor, Tensor, Tensor, Tensor, Tensor, Tensor]:
    """Bounding boxes of the 8-connected components of a (B, h, w) boolean mask.

    Args:
        mask: (B, h, w) bool.
        wrap: columns are circular: a component across the seam is unwrapped after its largest
            circular gap of columns (x1 in [0, w), x2 up to x1 + w).

    Returns:
        (plane (K,) int64, x1, y1, x2, y2 (K,) in cells (a cell i spans [i, i + 1)), area (K,)
        cells) per component, by increasing plane.
    """
    if not torch.jit.is_scripting():  # the native kernel: the same components and boxes
        if mask.device.type == "cpu" and _native.available():
            return _native_boxes(mask, wrap)
    b, h, w = mask.shape[0], mask.shape[1], mask.shape[2]
    dev = mask.device
    starts, ends, root = _run_roots(mask, wrap)
    if starts.numel() == 0:
        z = torch.zeros(0, dtype=torch.float32, device=dev)
        return torch.zeros(0, dtype=torch.long, device=dev), z, z, z, z, z
    plane = torch.div(starts, h * w, rounding_mode="floor")
    pos = torch.remainder(starts, h * w)
    y = torch.div(pos, w, rounding_mode="floor")
    xs = torch.remainder(pos, w)
    xe = torch.remainder(ends, w)
    is_root = root == torch.arange(root.shape[0], device=dev)
    ids = torch.nonzero(is_root).squeeze(1)
    k = ids.shape[0]
    # compact component index of every run
    comp = torch.zeros_like(root).index_put((ids,), torch.arange(k, device=dev))[root]
    if wrap:
        # occupied columns per component (a difference array over the runs), then each
        # component's runs left of the first column after its largest gap move by +w
        diff = torch.zeros(k, w + 1, dtype=torch.long, device=dev)
        one = torch.ones_like(xs)
        diff.index_put_((comp, xs), one, accumulate=True)
        diff.index_put_((comp, xe + 1), -one, accumulate=True)
        occ = torch.cumsum(diff, dim=1)[:, :w] > 0
        first = _arc_start(occ)
        shift = (xs < first[comp]).long() * w
        xs = xs + shift
        xe = xe + shift
    big = torch.full((k,), h * w + w, dtype=torch.long, device=dev)
    x1 = big.scatter_reduce(0, comp, xs, "amin")
    x2 = torch.full_like(big, -1).scatter_reduce(0, comp, xe, "amax") + 1
    y1 = big.scatter_reduce(0, comp, y, "amin")
    y2 = torch.full_like(big, -1).scatter_reduce(0, comp, y, "amax") + 1
    area = torch.zeros_like(big).scatter_add(0, comp, xe - xs + 1)
    f = torch.float32
    return plane[ids], x1.to(f), y1.to(f), x2.to(f), y2.to(f), area.to(f)


def basins(maps: Tensor, wrap: bool = False) -> Tensor:
    """Hill-climbing basins of (B, h, w) maps: each cell's flat index of the local maximum it climbs to.

    Every cell points to the largest of its 3×3 neighbourhood (itself on ties), and the pointers
    are followed (pointer jumping, doubling the reach each step) until they reach the maxima.

    Args:
        maps: (B, h, w) float.
        wrap: columns are circular.

    Returns:
        (B, h, w) int64 flat index (within its image) of each cell's local maximum.
    """
    b, h, w = maps.shape[0], maps.shape[1], maps.shape[2]
    x = maps.unsqueeze(1)
    if wrap:
        xp = torch.cat([x[..., -1:], x, x[..., :1]], dim=-1)
        xp = F.pad(xp, [0, 0, 1, 1], value=-math.inf)
    else:
        xp = F.pad(x, [1, 1, 1, 1], value=-math.inf)
    xp = xp[:, 0]
    best = x[:, 0].clone()
    dy_best = torch.zeros(b, h, w, dtype=torch.long, device=maps.device)
    dx_best = torch.zeros(b, h, w, dtype=torch.long, device=maps.device)
    for dy in range(-1, 2):
        for dx in range(-1, 2):
            if dy != 0 or dx != 0:
                v = xp[:, 1 + dy : 1 + dy + h, 1 + dx : 1 + dx + w]
                up = v > best
                best = torch.where(up, v, best)
                dy_best = torch.where(up, torch.full_like(dy_best, dy), dy_best)
                dx_best = torch.where(up, torch.full_like(dx_best, dx), dx_best)
    yy = torch.arange(h, device=maps.device).view(1, h, 1)
    xx = torch.arange(w, device=maps.device).view(1, 1, w)
    ny = yy + dy_best
    nx = xx + dx_best
    nx = torch.remainder(nx, w) if wrap else nx
    ptr = (ny * w + nx).view(b, h * w)
    while True:
        nxt = ptr.gather(1, ptr)
        if bool(torch.equal(nxt, ptr)):
            break
        ptr = nxt
    return ptr.view(b, h, w)


def _max_pool(x: Tensor, p: int) -> Tensor:
    """``F.max_pool2d(x, p, p, ceil_mode=True)`` of (B, C, h, w), as elementwise maxima of strided
    slices (the last partial windows padded with -inf): the same values, a fraction of the time on
    the CPU."""
    b, c, h, w = x.shape[0], x.shape[1], x.shape[2], x.shape[3]
    ho = (h + p - 1) // p
    wo = (w + p - 1) // p
    if ho * p != h or wo * p != w:
        x = F.pad(x, [0, wo * p - w, 0, ho * p - h], value=-math.inf)
    r = x[:, :, 0::p, :]
    for i in range(1, p):
        r = torch.maximum(r, x[:, :, i::p, :])
    out = r[:, :, :, 0::p]
    for i in range(1, p):
        out = torch.maximum(out, r[:, :, :, i::p])
    return out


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


def _tent_matrix(n_out: int, n_in: int, ratio: float, wrap: bool, dtype: torch.dtype, device: torch.device) -> Tensor:
    """(n_out, n_in) resampling weights from a level of ``n_in`` cells to one of ``n_out`` cells.

    Output cell i (centre i + 0.5) sits at input coordinate (i + 0.5)·ratio; the weights are a tent
    of half-width max(1, ratio) input cells around it (bilinear when upsampling, an area-like
    average when downsampling), over the input cells that exist (circular if ``wrap``), summing to 1.
    """
    c = (torch.arange(n_out, dtype=dtype, device=device) + 0.5) * ratio
    j = torch.arange(n_in, dtype=dtype, device=device) + 0.5
    d = c.view(-1, 1) - j.view(1, -1)
    if wrap:
        d = torch.remainder(d + 0.5 * n_in, float(n_in)) - 0.5 * n_in
    half = max(1.0, ratio)
    wgt = (1.0 - d.abs() / half).clamp(min=0.0)
    s = wgt.sum(dim=1, keepdim=True)
    return wgt / torch.where(s > 0, s, torch.ones_like(s))


_TENTS: Dict[Tuple[int, int, float, bool, str, str], Tensor] = {}


@torch.jit.unused
def _tent_matrix_cached(n_out: int, n_in: int, ratio: float, wrap: bool, dtype: torch.dtype, device: torch.device) -> Tensor:
    """:func:`_tent_matrix`, kept per geometry (the same frame size asks for the same matrices every
    frame; a third of the region maps' time). Eager only; at most 256 kept."""
    key = (n_out, n_in, ratio, wrap, str(dtype), str(device))
    m = _TENTS.get(key)
    if m is None:
        if len(_TENTS) >= 256:
            _TENTS.clear()
        m = _TENTS[key] = _tent_matrix(n_out, n_in, ratio, wrap, dtype, device)
    return m


def _integral(x: Tensor) -> Tensor:
    """(B, h + 1, w + 1) integral image of (B, h, w): I[y, x] = sum of x[:y, :x]."""
    return F.pad(x.cumsum(dim=1).cumsum(dim=2), [1, 0, 1, 0])


def _integral_at(ii: Tensor, b: Tensor, x: Tensor, y: Tensor) -> Tensor:
    """The integral image (B, h + 1, w + 1) at continuous corners (x, y), bilinear between its nodes
    (the four nodes of every corner gathered in one pass)."""
    if not torch.jit.is_scripting():  # the native kernel: the same arithmetic, the same bits
        if ii.device.type == "cpu" and _native.available() and x.dtype == ii.dtype and ii.dtype in (torch.float32, torch.float64):
            return _native_integral_at(ii, b, x, y)
    h, w = ii.shape[1] - 1, ii.shape[2] - 1
    x0 = torch.floor(x).clamp(max=float(w - 1))
    y0 = torch.floor(y).clamp(max=float(h - 1))
    fx = x - x0
    fy = y - y0
    flat = ii.reshape(-1)
    i = (b * (h + 1) + y0.long()) * (w + 1) + x0.long()  # flat index of the corner's node
    off = torch.tensor([0, 1, w + 1, w + 2], dtype=i.dtype, device=i.device)
    v = flat[(i.view(-1, 1) + off.view(1, 4)).view(-1)].view(-1, 4)
    a, c, d, e = v[:, 0], v[:, 1], v[:, 2], v[:, 3]
    return (a * (1 - fx) + c * fx) * (1 - fy) + (d * (1 - fx) + e * fx) * fy


def _box_sum(ii: Tensor, b: Tensor, x1: Tensor, y1: Tensor, x2: Tensor, y2: Tensor) -> Tensor:
    """Sums of the map over continuous boxes (cell units, clamped to the map), bilinear in the integral."""
    h, w = ii.shape[1] - 1, ii.shape[2] - 1
    x1 = x1.clamp(0.0, float(w))
    x2 = x2.clamp(0.0, float(w))
    y1 = y1.clamp(0.0, float(h))
    y2 = y2.clamp(0.0, float(h))
    n = x1.shape[0]
    # the four corners of every box in one lookup: (x2, y2), (x1, y2), (x2, y1), (x1, y1)
    c = _integral_at(ii, b.repeat(4), torch.cat([x2, x1, x2, x1]), torch.cat([y2, y2, y1, y1])).view(4, n)
    return c[0] - c[1] - c[2] + c[3]


def _pair_iou(a: Tensor, b: Tensor) -> Tensor:
    """(N, M) IoU of xyxy boxes a (N, 4) and b (M, 4): ``torchvision.ops.box_iou`` computed per
    axis on (N, M) planes (the same values, a fraction of its time on the CPU)."""
    ax1, ay1, ax2, ay2 = a[:, 0], a[:, 1], a[:, 2], a[:, 3]
    bx1, by1, bx2, by2 = b[:, 0], b[:, 1], b[:, 2], b[:, 3]
    iw = (torch.minimum(ax2.view(-1, 1), bx2.view(1, -1)) - torch.maximum(ax1.view(-1, 1), bx1.view(1, -1))).clamp_(min=0.0)
    ih = (torch.minimum(ay2.view(-1, 1), by2.view(1, -1)) - torch.maximum(ay1.view(-1, 1), by1.view(1, -1))).clamp_(min=0.0)
    inter = iw.mul_(ih)
    union = ((ax2 - ax1) * (ay2 - ay1)).view(-1, 1) + ((bx2 - bx1) * (by2 - by1)).view(1, -1) - inter
    return inter.div_(union)


class ProtoObjectProposer(nn.Module):
    """Proposals (boxes, scores, scales) from a proto-object model's grouping pyramid.

    :meth:`for_model` builds one with a model's own pyramid factor and collapse level and its
    YAML's ``proposals:`` section.

    Args:
        max_proposals: at most this many boxes per image after NMS (highest scores first).
        iou_threshold: NMS overlap threshold.
        min_size: boxes narrower or lower than this many input pixels are dropped.
        levels: the candidates come from the finest ``levels`` grouping levels.
        fine_cells: a candidate level whose short side has more than this many cells is
            max-pooled by ``floor(short / fine_cells)`` first.
        n_thresholds: cut levels per candidate map.
        threshold_range: (lowest, highest) cut level, as fractions of the map's maximum.
        channel_maps: also cut each channel's map, not only the channel sum.
        region_cells: the contrast map lives on the pyramid level whose short side is closest to
            this many cells.
        ring: relative width of the surround ring of the contrast score (each side grows by
            ``ring`` times the box's side).
        tight_frac: width of the strips of the tightness score, relative to the box's side.
        vote_iou: a candidate's score sums the evidence of the candidates overlapping it by more
            than this IoU (weighted by the IoU).
        inside_power, contrast_power, tight_power: exponents of the evidence's three factors.
        max_area: candidates covering more than this fraction of the frame's area are dropped
            before the vote (they are unions of objects and background, not objects).
        enclosed_grow: also take the regions each cut *encloses* (the components of its complement
            that touch no image border: the interior of an outline ring, one per object even where
            two objects touch and share an edge), their boxes grown by this many cells of their
            level on every side (out to the outline's outer side); 0 leaves them out.
        enclosed_cuts: the enclosed regions come from the lowest this many cuts of each map (0: none).
        enclosed_channels: also from each channel's map, not only the channel sum.
        hollow_power, hollow_floor: the evidence's fourth factor, (floor + (1 − floor)·hollowness)
            ^ hollow_power, hollowness = 1 − (mean of the finest level's channel sum in the box's
            core, the box less the tightness strips) / (mean on those strips), clamped to [0, 1]:
            a uniform object is active along its outline, a texture patch all over.
        contrast_floor: the contrast factor of an enclosed or quiet region is (floor + (1 −
            floor)·contrast)^contrast_power: a low-contrast object, whose quiet interior is darker
            on the region map than its surround, keeps some evidence (0: such boxes score 0 and
            are dropped).
        hollow_size: the hollowness exponent ramps from 0 to ``hollow_power`` with the box's
            shorter side, full from this many input pixels on (the outline's activity fills a
            smaller box: no core to measure); 0: the full exponent for every box.
        quiet_cuts: also the *quiet* regions of each level's channel sum: after a box filter of
            ``quiet_smooth`` cells, the components below these fractions of the map's mean that
            touch no border, boxes grown like the enclosed regions (needs ``enclosed_grow`` > 0;
            empty: none). The inside of a low-contrast object on a textured ground is quieter
            than the ground around it, even where the ground's own quiet spots break the ring
            of the lowest cut.
        quiet_smooth: the box filter's width in cells (odd; 1: none).
        quiet_sides: a quiet region may touch up to this many sides of the frame (an object the
            border cuts); the enclosed regions touch none.
        nms_prefix: NMS first runs over each image's this many best candidates, and over all only
            where that keeps fewer than ``max_proposals`` (the same result, less time; 0: all at once).
        factor: pyramid factor f (half-octave 0.7071 by default; 0.5 full-octave).
        collapse_level: pyramid level of the saliency map (8), to check the maps' sizes.
        wrap: equirectangular panorama (circular columns; see the module notes).
        r0: unused by the region method; kept for :meth:`for_model` geometry compatibility.

    Call:
        ``proposer(out, image_size=(H, W))`` with ``out`` a zoo model's output (``.saliency``
        (B, 1, h, w) and ``.grouping``, a list of (B, C, H_k, W_k)); or
        ``proposer.propose(saliency, grouping, (H, W))`` (TorchScript). Without grouping levels
        the saliency map itself is the only candidate and contrast map (at the collapse level).

    Returns:
        one dict per image: ``boxes`` (K, 4) xyxy float in input pixels, clipped to the image;
        ``scores`` (K,) in [0, 1], decreasing (1 for the first); ``scale`` (K,) proto-object
        radius in input pixels (half the geometric mean of the box's sides); ``source`` (K,) int64
        (0 the channel sum, 1 + c the map of channel c); ``level`` (K,) int64, the 0-based pyramid
        level the box was cut from; ``wrapped`` (K,) bool.

    Example:
        >>> import torch, avsm_torch
        >>> out = avsm_torch.create_model("russell2014")(torch.rand(1, 3, 64, 64))
        >>> props = ProtoObjectProposer(max_proposals=20)(out, image_size=(64, 64))
        >>> props[0]["boxes"].shape[-1]
        4
    """

    # list attributes: their TorchScript types, as objects (this module's annotations are
    # strings under ``from __future__ import annotations``)
    __annotations__ = {"threshold_range": List[float], "quiet_cuts": List[float]}

    def __init__(
        self,
        max_proposals: int = 100,
        iou_threshold: float = 0.45,
        min_size: float = 6.0,
        levels: int = 3,
        fine_cells: float = 85.0,
        n_thresholds: int = 4,
        threshold_range: Sequence[float] = (0.04, 0.5),
        channel_maps: bool = True,
        region_cells: float = 60.0,
        ring: float = 0.35,
        tight_frac: float = 0.2,
        vote_iou: float = 0.6,
        inside_power: float = 1.0,
        contrast_power: float = 0.5,
        tight_power: float = 1.0,
        max_area: float = 0.3,
        enclosed_grow: float = 3.0,
        enclosed_cuts: int = 2,
        enclosed_channels: bool = True,
        hollow_power: float = 2.0,
        hollow_floor: float = 0.1,
        contrast_floor: float = 0.1,
        hollow_size: float = 16.0,
        quiet_cuts: Sequence[float] = (0.3, 0.6),
        quiet_smooth: int = 3,
        quiet_sides: int = 1,
        nms_prefix: int = 400,
        factor: float = HALF_OCTAVE,
        collapse_level: int = 8,
        wrap: bool = False,
        r0: float = DEFAULT_R0,
    ) -> None:
        super().__init__()
        if int(max_proposals) < 1:
            raise ValueError(f"max_proposals: expected an integer >= 1, got {max_proposals}")
        if not 0.0 < float(iou_threshold) <= 1.0:
            raise ValueError(f"iou_threshold: expected a value in (0, 1], got {iou_threshold}")
        if float(min_size) < 0.0:
            raise ValueError(f"min_size: expected >= 0, got {min_size}")
        if int(levels) < 1:
            raise ValueError(f"levels: expected an integer >= 1, got {levels}")
        if float(fine_cells) < 2.0:
            raise ValueError(f"fine_cells: expected >= 2 cells, got {fine_cells}")
        if float(region_cells) < 2.0:
            raise ValueError(f"region_cells: expected >= 2 cells, got {region_cells}")
        if int(n_thresholds) < 1:
            raise ValueError(f"n_thresholds: expected an integer >= 1, got {n_thresholds}")
        tr = [float(v) for v in threshold_range]
        if len(tr) != 2 or not 0.0 < tr[0] <= tr[1] < 1.0:
            raise ValueError(f"threshold_range: expected (lo, hi) with 0 < lo <= hi < 1, got {list(threshold_range)}")
        if float(ring) <= 0.0:
            raise ValueError(f"ring: expected > 0, got {ring}")
        if not 0.0 < float(tight_frac) <= 0.5:
            raise ValueError(f"tight_frac: expected a value in (0, 0.5], got {tight_frac}")
        if not 0.0 <= float(vote_iou) < 1.0:
            raise ValueError(f"vote_iou: expected a value in [0, 1), got {vote_iou}")
        if min(float(inside_power), float(contrast_power), float(tight_power)) < 0.0:
            raise ValueError(
                f"inside_power, contrast_power, tight_power: expected >= 0, got {inside_power}, {contrast_power}, {tight_power}"
            )
        if not 0.0 < float(max_area) <= 1.0:
            raise ValueError(f"max_area: expected a fraction of the frame in (0, 1], got {max_area}")
        if float(enclosed_grow) < 0.0:
            raise ValueError(f"enclosed_grow: expected >= 0 cells (0: no enclosed regions), got {enclosed_grow}")
        if int(enclosed_cuts) < 0:
            raise ValueError(f"enclosed_cuts: expected an integer >= 0, got {enclosed_cuts}")
        if float(hollow_power) < 0.0:
            raise ValueError(f"hollow_power: expected >= 0, got {hollow_power}")
        if not 0.0 <= float(hollow_floor) < 1.0:
            raise ValueError(f"hollow_floor: expected a value in [0, 1), got {hollow_floor}")
        if not 0.0 <= float(contrast_floor) < 1.0:
            raise ValueError(f"contrast_floor: expected a value in [0, 1), got {contrast_floor}")
        qc = [float(v) for v in quiet_cuts]
        if any(not v > 0.0 for v in qc):
            raise ValueError(f"quiet_cuts: expected fractions of the map's mean > 0, got {list(quiet_cuts)}")
        if int(quiet_smooth) < 1 or int(quiet_smooth) % 2 != 1:
            raise ValueError(f"quiet_smooth: expected an odd number of cells >= 1, got {quiet_smooth}")
        if not 0.0 < float(factor) < 1.0:
            raise ValueError(f"factor: expected 0 < factor < 1, got {factor}")
        if int(collapse_level) < 1:
            raise ValueError(f"collapse_level: expected >= 1, got {collapse_level}")
        self.max_proposals = int(max_proposals)
        self.iou_threshold = float(iou_threshold)
        self.min_size = float(min_size)
        self.levels = int(levels)
        self.fine_cells = float(fine_cells)
        self.n_thresholds = int(n_thresholds)
        self.threshold_range: List[float] = tr
        self.channel_maps = bool(channel_maps)
        self.region_cells = float(region_cells)
        self.ring = float(ring)
        self.tight_frac = float(tight_frac)
        self.vote_iou = float(vote_iou)
        self.inside_power = float(inside_power)
        self.contrast_power = float(contrast_power)
        self.tight_power = float(tight_power)
        self.max_area = float(max_area)
        self.enclosed_grow = float(enclosed_grow)
        self.enclosed_cuts = int(enclosed_cuts)
        self.enclosed_channels = bool(enclosed_channels)
        self.hollow_power = float(hollow_power)
        self.hollow_floor = float(hollow_floor)
        self.contrast_floor = float(contrast_floor)
        if float(hollow_size) < 0.0:
            raise ValueError(f"hollow_size: expected >= 0 input pixels, got {hollow_size}")
        self.hollow_size = float(hollow_size)
        self.quiet_cuts: List[float] = qc
        self.quiet_smooth = int(quiet_smooth)
        if not 0 <= int(quiet_sides) <= 4:
            raise ValueError(f"quiet_sides: expected an integer in [0, 4], got {quiet_sides}")
        self.quiet_sides = int(quiet_sides)
        if int(nms_prefix) < 0:
            raise ValueError(f"nms_prefix: expected an integer >= 0 (0: all candidates at once), got {nms_prefix}")
        self.nms_prefix = int(nms_prefix)
        self.factor = float(factor)
        self.collapse_level = int(collapse_level)
        self.wrap = bool(wrap)
        self.r0 = float(r0)
        if _native.available():
            _native.warm_up()  # numba's cache load here, not inside the first frame

    @classmethod
    def for_model(cls, model: nn.Module, **options: Any) -> "ProtoObjectProposer":
        """A proposer with the geometry of a proto-object model (pyramid factor, collapse level)
        and the tunables of its YAML's ``proposals:`` section (``model.proposal_options``, set by
        :func:`~avsm_torch.create_model`; the class defaults where absent).

        Args:
            model: a proto-object zoo model (eager or scripted), i.e. one with a ``core``
                (:class:`~avsm_torch.proto.core.ProtoObjectCore`).
            **options: the other arguments of :class:`ProtoObjectProposer` (they override the
                model's values).
        """
        core = getattr(model, "core", None)
        if core is None:
            raise TypeError(f"model: expected a proto-object model (with a .core), got {type(model).__name__}")
        kw: Dict[str, Any] = dict(r0=core.r0, factor=core.pyramid.factor, collapse_level=core.merge.collapse_level)
        kw.update(dict(getattr(model, "proposal_options", {}) or {}))
        kw.update(options)
        return cls(**kw)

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

    # ------------------------------------------------------------- region maps
    def region_level(self, height: int, width: int, levels: int) -> int:
        """The 0-based region level m for an image (see ``region_cells``)."""
        short = float(min(height, width))
        m = int(round(math.log(max(short / self.region_cells, 1.0)) / math.log(1.0 / self.factor)))
        return max(0, min(levels - 1, m))

    def _seam_columns(self, width: float, k: int, n: int) -> int:
        """Columns u of level k (0-based) whose centres (u + 0.5) / f^k lie inside [0, width)."""
        return max(1, min(n, int(math.ceil(width * self.factor**k - 0.5))))

    def region_maps(self, grouping: List[Tensor], m: int, hm: int, wm: int, dt: torch.dtype) -> Tensor:
        """(B, C, hm, wm) per-channel across-scale sums on level m, each divided by its maximum."""
        acc = torch.zeros(0, dtype=dt, device=grouping[0].device)
        for k, g in enumerate(grouping):
            g = g.to(dt)
            ratio = self.factor ** (k - m)  # level-k cells per level-m cell
            if torch.jit.is_scripting():
                ry = _tent_matrix(hm, g.shape[2], ratio, False, dt, g.device)
                rx = _tent_matrix(wm, g.shape[3], ratio, self.wrap, dt, g.device)
            else:
                ry = _tent_matrix_cached(hm, g.shape[2], ratio, False, dt, g.device)
                rx = _tent_matrix_cached(wm, g.shape[3], ratio, self.wrap, dt, g.device)
            r = torch.matmul(torch.matmul(ry, g), rx.t())
            acc = r if acc.numel() == 0 else acc + r
        mx = acc.amax(dim=(2, 3), keepdim=True)
        return acc / torch.where(mx > 0, mx, torch.ones_like(mx))

    # ------------------------------------------------------------ candidates
    def _thresholds(self, dt: torch.dtype, dev: torch.device) -> Tensor:
        lo, hi = self.threshold_range[0], self.threshold_range[1]
        if self.n_thresholds > 1:
            return torch.exp(torch.linspace(math.log(lo), math.log(hi), self.n_thresholds, dtype=dt, device=dev))
        return torch.full((1,), lo, dtype=dt, device=dev)

    def _pooling(self, h: int, w: int) -> int:
        """Max-pooling factor of a candidate level of h × w cells (see ``fine_cells``)."""
        return max(1, int(math.floor(float(min(h, w)) / self.fine_cells)))

    def _level_maps(self, g: Tensor) -> Tensor:
        """(B, M, h', w') candidate maps of one level's (B, C, h, w) activity: the channel sum and,
        with ``channel_maps``, each channel; max-pooled (see ``fine_cells``), each divided by its maximum."""
        maps = g.sum(dim=1, keepdim=True)
        if self.channel_maps and g.shape[1] > 1:
            maps = torch.cat([maps, g], dim=1)
        p = self._pooling(g.shape[2], g.shape[3])
        if p > 1:
            maps = _max_pool(maps, p)
        mx = maps.amax(dim=(2, 3), keepdim=True)
        return maps / torch.where(mx > 0, mx, torch.ones_like(mx))

    def _cut_planes(self, maps: Tensor) -> Tuple[Tensor, Tensor, Tensor]:
        """The cuts of one level's (B, M, h, w) candidate maps and, with the enclosed regions, the
        complements of their lowest ``enclosed_cuts`` cuts.

        Returns:
            (planes (P, h, w) bool; cut (P,) int64, the index b·M·nt + map·nt + cut of the cut each
            plane comes from; hole (P,) bool, True for a complement).
        """
        b, nm, h, w = maps.shape[0], maps.shape[1], maps.shape[2], maps.shape[3]
        ts = self._thresholds(maps.dtype, maps.device)
        nt = ts.shape[0]
        s = maps.reshape(b * nm, 1, h, w).expand(b * nm, nt, h, w).reshape(b * nm * nt, h, w)
        tt = ts.view(1, nt, 1, 1).expand(b * nm, nt, 1, 1).reshape(b * nm * nt, 1, 1)
        above = s > tt
        n_planes = above.shape[0]
        cut = torch.arange(n_planes, device=maps.device)
        hole = torch.zeros(n_planes, dtype=torch.bool, device=maps.device)
        if self.enclosed_grow > 0.0 and self.enclosed_cuts > 0:
            # the regions the outlines enclose: components of the complement of the lowest
            # ``enclosed_cuts`` cuts (of the channel sum only, without ``enclosed_channels``)
            use = torch.remainder(cut, nt) < self.enclosed_cuts
            if not self.enclosed_channels:
                use = use & (torch.remainder(torch.div(cut, nt, rounding_mode="floor"), nm) == 0)
            sel = cut[use]
            above = torch.cat([above, ~above[sel]], dim=0)
            cut = torch.cat([cut, sel])
            hole = torch.cat([hole, torch.ones_like(sel, dtype=torch.bool)])
        return above, cut, hole

    def _quiet_planes(self, maps: Tensor) -> Tuple[Tensor, Tensor]:
        """The quiet regions of one level's (B, M, h, w) candidate maps: the channel sum,
        box-filtered over ``quiet_smooth`` cells, below the fractions ``quiet_cuts`` of its
        mean. The interior of a
        low-contrast object is quieter than a textured ground even where the ground's own quiet
        spots break the ring of the lowest cut.

        Returns:
            (planes (B·Q, h', w') bool, cut (B·Q,) int64 (the channel sum's first cut of each
            image, see :meth:`_cut_planes`)).
        """
        b, nm = maps.shape[0], maps.shape[1]
        nt = self.n_thresholds
        nq = len(self.quiet_cuts)
        s0 = maps[:, 0:1]
        r = self.quiet_smooth // 2
        if r > 0:
            if self.wrap:
                sm = F.avg_pool2d(F.pad(s0, [r, r, 0, 0], mode="circular"), self.quiet_smooth, 1, (r, 0), count_include_pad=False)
            else:
                sm = F.avg_pool2d(s0, self.quiet_smooth, 1, r, count_include_pad=False)
        else:
            sm = s0
        qa = torch.tensor(self.quiet_cuts, dtype=maps.dtype, device=maps.device).view(1, nq, 1, 1)
        quiet = (sm < qa * s0.mean(dim=(2, 3), keepdim=True)).reshape(b * nq, sm.shape[2], sm.shape[3])
        qcut = torch.arange(b, device=maps.device).repeat_interleave(nq) * (nm * nt)
        return quiet, qcut

    def _candidates(self, maps: List[Tensor], ks: List[int], cells: List[float]) -> Tuple[Tensor, Tensor, Tensor, Tensor, Tensor]:
        """Boxes of the connected components of the candidate maps of some levels at every cut level.

        Args:
            maps: per level, its (B, M, h, w) candidate maps (:meth:`_level_maps`).
            ks: the levels' 0-based pyramid indices.
            cells: the levels' input pixels per cell.

        Returns:
            (image index (N,), map index (N,), level (N,), boxes (N, 4) xyxy in input pixels,
            unclipped, hole (N,) bool: an enclosed or quiet region). Without wrap the planes of all levels are labelled in one pass, each level's
            planes zero-padded to the largest level (padding joins nothing); with wrap level by level
            (each level's columns are circular at its own width).
        """
        dev = maps[0].device
        nm = maps[0].shape[1]
        nt = self._thresholds(maps[0].dtype, dev).shape[0]
        planes: List[Tensor] = []
        cuts: List[Tensor] = []
        holes: List[Tensor] = []
        metas: List[Tensor] = []  # per plane: level index, h, w, cell, growth of an enclosed region (plane cells), quiet (1) or not
        for j in range(len(maps)):
            ab, cut, hole = self._cut_planes(maps[j])
            planes.append(ab)
            cuts.append(cut)
            holes.append(hole)
            meta = torch.tensor([float(ks[j]), float(ab.shape[1]), float(ab.shape[2]), cells[j], self.enclosed_grow, 0.0], dtype=maps[j].dtype, device=dev)
            metas.append(meta.view(1, 6).expand(ab.shape[0], 6))
            if self.enclosed_grow > 0.0 and len(self.quiet_cuts) > 0:
                q, qcut = self._quiet_planes(maps[j])
                planes.append(q)
                cuts.append(qcut)
                holes.append(torch.ones_like(qcut, dtype=torch.bool))
                meta = torch.tensor([float(ks[j]), float(q.shape[1]), float(q.shape[2]), cells[j], self.enclosed_grow, 1.0], dtype=maps[j].dtype, device=dev)
                metas.append(meta.view(1, 6).expand(q.shape[0], 6))
        cut_all = torch.cat(cuts)
        hole_all = torch.cat(holes)
        meta_all = torch.cat(metas, dim=0)
        if self.wrap or len(planes) == 1:
            ps: List[Tensor] = []
            bx: List[Tensor] = []
            off = 0
            for j in range(len(planes)):
                pl, a1, b1, a2, b2, _ = component_boxes(planes[j], self.wrap)
                ps.append(pl + off)
                bx.append(torch.stack([a1, b1, a2, b2], dim=1))
                off += planes[j].shape[0]
            plane = torch.cat(ps)
            box = torch.cat(bx, dim=0)
        else:
            hmax = max([p.shape[1] for p in planes])
            wmax = max([p.shape[2] for p in planes])
            # one unset column more: the row padding of the run search (no copy there)
            big = torch.empty(cut_all.shape[0], hmax, wmax + 1, dtype=torch.bool, device=dev)
            off = 0
            for j in range(len(planes)):
                n = planes[j].shape[0]
                ph, pw = planes[j].shape[1], planes[j].shape[2]
                big[off : off + n, :ph, :pw] = planes[j]
                big[off : off + n, :ph, pw:] = False
                big[off : off + n, ph:, :] = False
                off += n
            plane, a1, b1, a2, b2, _ = component_boxes(big, False)
            box = torch.stack([a1, b1, a2, b2], dim=1)
        box = box.to(meta_all.dtype)
        meta = meta_all[plane]
        hole = hole_all[plane]
        if self.enclosed_grow > 0.0 and (self.enclosed_cuts > 0 or len(self.quiet_cuts) > 0):
            # an enclosed (or quiet) region touches no border row (and, without wrap, no border column) of its level
            inner = (box[:, 1] > 0.0) & (box[:, 3] < meta[:, 1])
            if not self.wrap:
                inner = inner & (box[:, 0] > 0.0) & (box[:, 2] < meta[:, 2])
            # a quiet region may touch one side of the frame (an object cut by the border)
            sides = (box[:, 1] <= 0.0).long() + (box[:, 3] >= meta[:, 1]).long() + (box[:, 0] <= 0.0).long() + (box[:, 2] >= meta[:, 2]).long()
            inner = inner | ((meta[:, 5] > 0) & (sides <= self.quiet_sides))
            keep = ~hole | inner
            plane, box, meta, hole = plane[keep], box[keep], meta[keep], hole[keep]
            d = hole.to(box.dtype) * meta[:, 4]  # out to the outline's outer side
            box = box + torch.stack([-d, -d, d, d], dim=1)
        mi = torch.div(cut_all[plane], nt, rounding_mode="floor")
        boxes = box * meta[:, 3:4]
        return torch.div(mi, nm, rounding_mode="floor"), torch.remainder(mi, nm), meta[:, 0].long(), boxes, hole

    def _box_integral(self, fmap: Tensor, x1: Tensor, x2: Tensor, w_in: float, h_in: float) -> Tuple[Tensor, Tensor, Tensor, float]:
        """Integral image of (B, h, w) ``fmap`` cut to the image, with the boxes' x extents and the
        width limit to clamp them to; on a circular map three copies side by side, the boxes
        shifted into the middle one."""
        if self.wrap:
            w = fmap.shape[2]
            fmap = torch.cat([fmap, fmap, fmap], dim=2)
            x1 = x1 + float(w)
            x2 = x2 + float(w)
            w_lim = 3.0 * float(w)
        else:
            w_lim = w_in
        ii = _integral(fmap)
        return ii[:, : int(math.ceil(h_in)) + 1, : int(math.ceil(w_lim)) + 1], x1, x2, w_lim

    def _contrast(self, fmap: Tensor, b: Tensor, x1: Tensor, y1: Tensor, x2: Tensor, y2: Tensor, w_in: float, h_in: float) -> Tuple[Tensor, Tensor]:
        """(inside mean, 1 − ring mean / inside mean clamped to [0, 1]) of (B, h, w) ``fmap`` for
        boxes in cell units, both measured on the part of the map inside the image."""
        bw = x2 - x1
        bh = y2 - y1
        ii, x1, x2, w_lim = self._box_integral(fmap, x1, x2, w_in, h_in)
        n_box = x1.shape[0]
        xs1 = torch.cat([x1, x1 - self.ring * bw])
        xs2 = torch.cat([x2, x2 + self.ring * bw])
        ys1 = torch.cat([y1, y1 - self.ring * bh])
        ys2 = torch.cat([y2, y2 + self.ring * bh])
        sums = _box_sum(ii, b.repeat(2), xs1, ys1, xs2, ys2).view(2, n_box)
        areas = ((xs2.clamp(0.0, w_lim) - xs1.clamp(0.0, w_lim)) * (ys2.clamp(0.0, h_in) - ys1.clamp(0.0, h_in))).view(2, n_box)
        inner, outer = sums[0], sums[1]
        ia, oa = areas[0], areas[1]
        inside = inner / ia.clamp(min=1e-6)
        ring = (outer - inner).clamp(min=0.0) / (oa - ia).clamp(min=1e-6)
        c = 1.0 - ring / inside.clamp(min=1e-12)
        # a box that fills the image has no surround to compare with: no contrast evidence
        return inside, torch.where((oa - ia) > 1e-6, c, torch.zeros_like(c)).clamp(0.0, 1.0)

    def _tightness(self, fmap: Tensor, b: Tensor, x1: Tensor, y1: Tensor, x2: Tensor, y2: Tensor, w_in: float, h_in: float) -> Tuple[Tensor, Tensor]:
        """How tightly boxes (cell units of (B, h, w) ``fmap``) enclose their activity, in [0, 1].

        Per side, a strip just inside the box and one just outside it (``tight_frac`` of the
        box's side wide, at least one cell) give 1 − outside mean / inside mean, clamped to [0, 1];
        the score is the mean over the sides whose outside strip reaches into the image (0 when
        none does). A whole object's outline ends at its box; a
        fragment's continues beyond the side where it was cut.

        Returns:
            (tightness, hollowness) (K,) each: hollowness is 1 − (mean in the box's core, the box
            less the inside strips) / (mean on the inside strips), clamped to [0, 1] (0 for a box
            with no core).
        """
        bw = x2 - x1
        bh = y2 - y1
        ii, x1, x2, w_lim = self._box_integral(fmap, x1, x2, w_in, h_in)
        sw = (self.tight_frac * bw).clamp(min=1.0)
        sh = (self.tight_frac * bh).clamp(min=1.0)
        cx1, cx2 = x1 + sw, torch.maximum(x2 - sw, x1 + sw)
        cy1, cy2 = y1 + sh, torch.maximum(y2 - sh, y1 + sh)
        # per side its inside and outside strip (left, right, top, bottom), then the whole box and
        # its core (the box less the inside strips), all in one pass over the integral image
        xs1 = torch.cat([x1, x1 - sw, x2 - sw, x2, x1, x1, x1, x1, x1, cx1])
        xs2 = torch.cat([x1 + sw, x1, x2, x2 + sw, x2, x2, x2, x2, x2, cx2])
        ys1 = torch.cat([y1, y1, y1, y1, y1, y1 - sh, y2 - sh, y2, y1, cy1])
        ys2 = torch.cat([y2, y2, y2, y2, y1 + sh, y1, y2, y2 + sh, y2, cy2])
        n_box = x1.shape[0]
        sums = _box_sum(ii, b.repeat(10), xs1, ys1, xs2, ys2).view(10, n_box)
        areas = ((xs2.clamp(0.0, w_lim) - xs1.clamp(0.0, w_lim)) * (ys2.clamp(0.0, h_in) - ys1.clamp(0.0, h_in))).view(10, n_box)
        means = sums[:8] / areas[:8].clamp(min=1e-6)
        # a side on the image border has no outside strip: it says nothing either way
        seen = (areas[1:8:2] > 1e-6).to(x1.dtype)
        t = (seen * (1.0 - means[1:8:2] / means[0:8:2].clamp(min=1e-12)).clamp(0.0, 1.0)).sum(dim=0)
        n = seen.sum(dim=0)
        # hollowness: the core against the strips' band; a uniform object is active at its outline
        # only, a texture patch all over
        whole, core = sums[8], sums[9]
        whole_a, core_a = areas[8], areas[9]
        band = (whole - core).clamp(min=0.0) / (whole_a - core_a).clamp(min=1e-6)
        hollow = 1.0 - (core / core_a.clamp(min=1e-6)) / band.clamp(min=1e-12)
        hollow = torch.where(core_a > 1e-6, hollow, torch.zeros_like(hollow)).clamp(0.0, 1.0)
        return t / n.clamp(min=1.0), hollow

    def _vote(self, boxes: Tensor, base: Tensor, bidx: Tensor, bsz: int, width: float) -> Tensor:
        """Each candidate's score: Σ_j IoU_ij · base_j over the candidates j of its image with
        IoU_ij > ``vote_iou`` (itself included), divided by the image's largest such sum."""
        out = torch.zeros_like(base)
        for i in range(bsz):
            sel = torch.nonzero(bidx == i).squeeze(1)
            if sel.numel() == 0:
                continue
            # IoU_ij <= min(A_i, A_j) / max(A_i, A_j): by increasing area, a block of rows meets
            # only the columns whose areas lie within a factor vote_iou of its own (one band)
            bx = boxes[sel]
            area = (bx[:, 2] - bx[:, 0]) * (bx[:, 3] - bx[:, 1])
            order = torch.argsort(area)
            sb = bx[order]
            se = base[sel][order]
            sa = area[order].contiguous()
            n = sb.shape[0]
            v = torch.zeros_like(se)
            t = max(self.vote_iou, 1e-6)
            if not torch.jit.is_scripting():  # the native kernel: one pass over the bands
                if bx.device.type == "cpu" and _native.available() and bx.dtype in (torch.float32, torch.float64):
                    # each box's band: the areas within a factor t of its own (IoU <= area ratio)
                    lo_i = torch.searchsorted(sa, sa * t)
                    hi_i = torch.searchsorted(sa, sa / t, right=True)
                    v = _native_vote(sb, se, lo_i, hi_i, self.vote_iou, self.wrap, width)
                    n = 0  # no blocks left for the torch version below
            for r0 in range(0, n, 128):
                r1 = min(n, r0 + 128)
                lo = int(torch.searchsorted(sa, sa[r0 : r0 + 1] * t))
                hi = int(torch.searchsorted(sa, sa[r1 - 1 : r1] / t, right=True))
                iou = _pair_iou(sb[r0:r1], sb[lo:hi])
                if self.wrap:
                    sh = torch.tensor([width, 0.0, width, 0.0], dtype=bx.dtype, device=bx.device)
                    iou = torch.maximum(iou, torch.maximum(_pair_iou(sb[r0:r1], sb[lo:hi] + sh), _pair_iou(sb[r0:r1], sb[lo:hi] - sh)))
                # identical boxes (the same cut at several levels) each vote: the multiplicity counts
                v[r0:r1] = torch.mv(iou.masked_fill_(iou <= self.vote_iou, 0.0), se[lo:hi])
            mx = v.max()
            v = torch.zeros_like(v).index_put((order,), v)
            out[sel] = v / torch.where(mx > 0, mx, torch.ones_like(mx))
        return out

    # ------------------------------------------------------------------- main
    def _scored(self, saliency: Tensor, grouping: List[Tensor], image_size: List[int]) -> Tuple[Tensor, Tensor, Tensor, Tensor, Tensor]:
        """Every candidate before NMS: (boxes (N, 4), scores (N,), image index, source, level)."""
        self._check(saliency, grouping, image_size)
        hh, ww = float(image_size[0]), float(image_size[1])
        bsz = saliency.shape[0]
        dt = saliency.dtype
        if not bool(torch.isfinite(saliency).all()):
            raise ValueError("saliency: expected finite values, got NaN or inf")
        bidxs: List[Tensor] = []
        sources: List[Tensor] = []
        lvls: List[Tensor] = []
        cands: List[Tensor] = []
        holes: List[Tensor] = []
        if len(grouping) > 0:
            if self.wrap:
                grouping = [g[..., : self._seam_columns(ww, k, g.shape[-1])] for k, g in enumerate(grouping)]
            m = self.region_level(image_size[0], image_size[1], len(grouping))
            sizes = pyramid_sizes(image_size[0], image_size[1], m + 1, self.factor)
            hm, wm = sizes[m]
            if self.wrap:
                wm = self._seam_columns(ww, m, wm)
            total = self.region_maps(grouping, m, hm, wm, dt).sum(dim=1)
            lmaps: List[Tensor] = []
            ks: List[int] = []
            cells: List[float] = []
            for k in range(min(self.levels, len(grouping))):
                g = grouping[k].to(dt)
                lmaps.append(self._level_maps(g))
                ks.append(k)
                cells.append(float(self._pooling(g.shape[2], g.shape[3])) * self.factor ** (-k))  # input pixels per cell
            bi, so, lv, bx, ho = self._candidates(lmaps, ks, cells)
            bidxs.append(bi)
            holes.append(ho)
            sources.append(so)
            lvls.append(lv)
            cands.append(bx)
            g0 = grouping[0].to(dt)
            tight_map = lmaps[0][:, 0]  # the finest level's channel sum (pooled, divided by its maximum)
            tight_cell = float(self._pooling(g0.shape[2], g0.shape[3]))
        else:
            m = self.collapse_level - 1
            sal = saliency.to(dt)
            if self.wrap:
                sal = sal[..., : self._seam_columns(ww, m, sal.shape[-1])]
            sal = sal - sal.amin(dim=(2, 3), keepdim=True)
            bi, so, lv, bx, ho = self._candidates([self._level_maps(sal)], [m], [float(self._pooling(sal.shape[2], sal.shape[3])) * self.factor ** (-m)])
            bidxs.append(bi)
            holes.append(ho)
            sources.append(so)
            lvls.append(lv)
            cands.append(bx)
            total = sal[:, 0]
            tight_map = total
            tight_cell = self.factor ** (-m)
        tmax = total.amax(dim=(1, 2), keepdim=True)
        total = total / torch.where(tmax > 0, tmax, torch.ones_like(tmax))
        tm = tight_map.amax(dim=(1, 2), keepdim=True)
        tight_map = tight_map / torch.where(tm > 0, tm, torch.ones_like(tm))
        bidx = torch.cat(bidxs)
        source = torch.cat(sources)
        level = torch.cat(lvls)
        hole = torch.cat(holes)
        boxes = torch.cat(cands).reshape(-1, 4)
        # clip: rows always; columns to [0, W] or, for panoramas, x1 into [0, W) and width <= W
        y1 = boxes[:, 1].clamp(0.0, hh)
        y2 = boxes[:, 3].clamp(0.0, hh)
        if self.wrap:
            wid = (boxes[:, 2] - boxes[:, 0]).clamp(max=ww)
            x1 = torch.remainder(boxes[:, 0], ww)
            x2 = x1 + wid
        else:
            x1 = boxes[:, 0].clamp(0.0, ww)
            x2 = boxes[:, 2].clamp(0.0, ww)
        boxes = torch.stack([x1, y1, x2, y2], dim=1)
        ok = ((x2 - x1) >= max(self.min_size, 1e-6)) & ((y2 - y1) >= max(self.min_size, 1e-6))
        ok = ok & ((x2 - x1) * (y2 - y1) <= self.max_area * hh * ww)
        boxes, bidx, source, level, hole = boxes[ok], bidx[ok], source[ok], level[ok], hole[ok]
        # evidence: centre-surround contrast on the region map, tightness on the finest level
        pix = self.factor ** (-m)  # input pixels per region-level cell
        hm, wm = total.shape[1], total.shape[2]
        cb = boxes / pix
        inside, contrast = self._contrast(total, bidx, cb[:, 0], cb[:, 1], cb[:, 2], cb[:, 3], min(float(wm), ww / pix), min(float(hm), hh / pix))
        tb = boxes / tight_cell
        th, tw = tight_map.shape[1], tight_map.shape[2]
        tight, hollow = self._tightness(tight_map, bidx, tb[:, 0], tb[:, 1], tb[:, 2], tb[:, 3], min(float(tw), ww / tight_cell), min(float(th), hh / tight_cell))
        # an enclosed or quiet region is quiet inside: its contrast on F may be inverted
        cf = hole.to(contrast.dtype) * self.contrast_floor
        contrast = cf + (1.0 - cf) * contrast
        base = inside.clamp(0.0, 1.0).pow(self.inside_power) * contrast.pow(self.contrast_power) * tight.pow(self.tight_power)
        if self.hollow_power > 0.0:
            hp = torch.full_like(hollow, self.hollow_power)
            if self.hollow_size > 0.0:
                # a small box has no quiet core to measure (the outline's activity, of a width set
                # by the model's filters in input pixels, fills it): the exponent ramps up with its
                # shorter side, full from hollow_size input pixels on
                short = torch.minimum(boxes[:, 2] - boxes[:, 0], boxes[:, 3] - boxes[:, 1])
                hp = hp * (short / self.hollow_size).clamp(0.0, 1.0)
            base = base * (self.hollow_floor + (1.0 - self.hollow_floor) * hollow).pow(hp)
        scores = self._vote(boxes, base, bidx, bsz, ww)
        return boxes, scores, bidx, source, level

    @torch.jit.export
    def propose(self, saliency: Tensor, grouping: List[Tensor], image_size: List[int]) -> List[Dict[str, Tensor]]:
        """Proposals from the maps themselves (the scriptable core; see the class notes)."""
        hh, ww = float(image_size[0]), float(image_size[1])
        bsz = saliency.shape[0]
        boxes, scores, bidx, source, level = self._scored(saliency, grouping, image_size)
        keep_ok = scores > 0
        boxes, scores, bidx, source, level = boxes[keep_ok], scores[keep_ok], bidx[keep_ok], source[keep_ok], level[keep_ok]
        scale = 0.5 * torch.sqrt((boxes[:, 2] - boxes[:, 0]) * (boxes[:, 3] - boxes[:, 1]))
        keep = self._nms(boxes, scores, bidx, ww)
        res: List[Dict[str, Tensor]] = []
        kb = bidx[keep]
        for i in range(bsz):
            sel = keep[kb == i][: self.max_proposals]
            bx = boxes[sel]
            sc = scores[sel]
            top = sc[:1].max() if sc.numel() > 0 else torch.ones((), dtype=sc.dtype, device=sc.device)
            res.append(
                {
                    "boxes": bx,
                    "scores": sc / top,
                    "scale": scale[sel],
                    "source": source[sel],
                    "level": level[sel],
                    "wrapped": bx[:, 2] > ww,
                }
            )
        return res

    def _nms(self, boxes: Tensor, scores: Tensor, bidx: Tensor, width: float) -> Tensor:
        """Indices kept by per-image NMS, by decreasing score (overlap across the seam if wrap);
        at least the first ``max_proposals`` of each image exact.

        Greedy NMS decides each box from the boxes above it only, so NMS over each image's
        ``nms_prefix`` best candidates keeps exactly the full run's first boxes; when an image
        keeps fewer than ``max_proposals`` there while it has more candidates, every candidate
        goes through NMS."""
        n = scores.shape[0]
        if self.nms_prefix > 0 and n > self.nms_prefix:
            order = torch.argsort(scores, descending=True, stable=True)
            order = order[torch.argsort(bidx[order], stable=True)]  # by image, then decreasing score
            ib = bidx[order]
            cnt = torch.bincount(ib)
            first = torch.cumsum(cnt, dim=0) - cnt
            rank = torch.arange(n, device=scores.device) - first[ib]
            pre = order[rank < self.nms_prefix]
            kept = pre[self._nms_all(boxes[pre], scores[pre], bidx[pre], width)]
            nk = torch.bincount(bidx[kept], minlength=cnt.shape[0])
            if bool(((nk >= self.max_proposals) | (cnt <= self.nms_prefix)).all()):
                return kept
        return self._nms_all(boxes, scores, bidx, width)

    def _nms_all(self, boxes: Tensor, scores: Tensor, bidx: Tensor, width: float) -> Tensor:
        """Indices kept by per-image NMS over all the given boxes."""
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
