"""numba kernels of :mod:`avsm_torch.proto.native` (imported on first use: it imports numba)."""
import numba
import numpy as np
from numba import njit, prange

__all__ = ["bo_wta", "planes", "rescale_maxima"]


@njit(cache=True, nogil=True, boundscheck=False, inline="always")
def _responses(sa, sb, e, alpha, one, zero):  # pragma: no cover - compiled
    """B⁺, B⁻ of one pixel and orientation from its side sums (the side kernels carry the ½) and
    edge energy e, as BorderOwnership.responses computes them."""
    t1 = sa + sb
    t2 = sb - sa
    if alpha != one:
        t1 = t1 * alpha
        t2 = t2 * alpha
    p1 = (t1 + one) * e
    p2 = (t2 + one) * e
    m2 = (-t2 + one) * e
    m1 = (-t1 + one) * e
    # relu as torch's: NaN passes through
    p1 = zero if p1 <= zero else p1
    p2 = zero if p2 <= zero else p2
    m2 = zero if m2 <= zero else m2
    m1 = zero if m1 <= zero else m1
    return p1 + p2, m2 + m1


@njit(parallel=True, cache=True, nogil=True, boundscheck=False)
def bo_wta(table, first, bag, start, w, edge, source, alpha, one, zero, n, idx_out, dw_out, bp_out, bm_out, cpart):  # pragma: no cover - compiled
    """One level's cross-scale sums, BO responses, winner-take-all and padding values; with
    ``first`` (Q, H·W) non-empty, the level's own side products come from it (plane-major) and
    ``bag`` lists the coarser levels' table rows only."""
    use_first = first.shape[1] > 0
    b_n = idx_out.shape[0]
    s_n = idx_out.shape[1]
    q_n = table.shape[1]
    n_planes = 2 * n
    h = idx_out.shape[2] // w
    nb = bag.shape[1]
    for y in prange(h):
        acc = np.empty((w, q_n), table.dtype)
        acc_t = np.empty((q_n, w), table.dtype)
        best = np.empty(w, table.dtype)
        bpw = np.empty(w, table.dtype)
        bmw = np.empty(w, table.dtype)
        won = np.empty(w, np.int32)
        p0 = y * w
        # cross-scale sum: the bag of table rows of every pixel of the row, in level order
        if use_first:
            for q in range(q_n):
                for x in range(w):
                    acc[x, q] = first[q, p0 + x]
        for x in range(w):
            if use_first:
                for j in range(nb):
                    r = bag[p0 + x, j]
                    for q in range(q_n):
                        acc[x, q] += table[r, q]
            elif nb == 0:
                r = start + p0 + x
                for q in range(q_n):
                    acc[x, q] = table[r, q]
            else:
                r = bag[p0 + x, 0]
                for q in range(q_n):
                    acc[x, q] = table[r, q]
                for j in range(1, nb):
                    r = bag[p0 + x, j]
                    for q in range(q_n):
                        acc[x, q] += table[r, q]
        for q in range(q_n):
            for x in range(w):
                acc_t[q, x] = acc[x, q]
        for b in range(b_n):
            for s in range(s_n):
                base = (b * s_n + s) * n_planes
                m = source[s]
                for o in range(n):
                    sa = acc_t[base + o]
                    sb = acc_t[base + n + o]
                    ed = edge[b, m, o, p0 : p0 + w]
                    # the first orientation and the others in separate loops, with no branch
                    # on the orientation inside them: they vectorise (12.6 against 16.6 ms on
                    # the first level of 480x640)
                    if o == 0:
                        for x in range(w):
                            bp, bm = _responses(sa[x], sb[x], ed[x], alpha, one, zero)
                            best[x] = abs(bp - bm)
                            bpw[x] = bp
                            bmw[x] = bm
                            won[x] = 0
                    else:
                        for x in range(w):
                            bp, bm = _responses(sa[x], sb[x], ed[x], alpha, one, zero)
                            mag = abs(bp - bm)
                            # strict '>': ties keep the lowest orientation; the running
                            # maximum propagates NaN as torch.maximum does
                            gt = mag > best[x]
                            best[x] = mag if (gt or mag != mag) else best[x]
                            bpw[x] = bp if gt else bpw[x]
                            bmw[x] = bm if gt else bmw[x]
                            won[x] = o if gt else won[x]
                i = b * s_n + s
                for c in range(n_planes):
                    cpart[y, i, c] = zero
                for x in range(w):
                    d = bpw[x] - bmw[x]
                    idx_out[b, s, p0 + x] = won[x]
                    dw_out[b, s, p0 + x] = d
                    bp_out[b, s, p0 + x] = bpw[x]
                    bm_out[b, s, p0 + x] = bmw[x]
                    if d > zero:
                        if bmw[x] > cpart[y, i, won[x]]:
                            cpart[y, i, won[x]] = bmw[x]
                    elif d < zero:
                        if bpw[x] > cpart[y, i, n + won[x]]:
                            cpart[y, i, n + won[x]] = bpw[x]


@njit(parallel=True, cache=True, nogil=True, boundscheck=False)
def planes(idx, dw, n, off, zero, out):  # pragma: no cover - compiled
    items = dw.shape[0]
    h = dw.shape[1]
    w = dw.shape[2]
    fh = out.shape[2]
    fw = out.shape[3]
    for t in prange(items * fh):
        i = t // fh
        y = t - i * fh
        for c in range(2 * n):
            for x in range(fw):
                out[i, c, y, x] = zero
        r = y - off
        if r >= 0 and r < h:
            for x in range(w):
                d = dw[i, r, x]
                if d > zero:
                    out[i, idx[i, r, x], y, x + off] = d
                elif d < zero:
                    out[i, n + idx[i, r, x], y, x + off] = -d
                elif d != d:  # NaN reaches both planes, as relu(δ) and relu(−δ) do
                    out[i, idx[i, r, x], y, x + off] = d
                    out[i, n + idx[i, r, x], y, x + off] = d


@njit(parallel=True, cache=True, nogil=True, boundscheck=False)
def rescale_maxima(x, absolute, m, tenth, one, zero, nan_v, y_out, z_out, counts, ymax, xmax):  # pragma: no cover - compiled
    """Per map of x (N, H, W): y = Lin_[0,m]([x]₊ or |x|) into y_out, its interior 4-neighbour
    local maxima >= m/10 masked into z_out (N, H-2, W-2; 0 elsewhere), their count, max(y) and
    the largest rectified (or absolute) input."""
    n_maps = x.shape[0]
    h = x.shape[1]
    w = x.shape[2]
    for i in prange(n_maps):
        v0 = x[i, 0, 0]
        if absolute:
            v0 = abs(v0)
        elif v0 <= zero:
            v0 = zero
        mn = v0
        mx = v0
        nan = False
        for r in range(h):
            for c in range(w):
                v = x[i, r, c]
                if absolute:
                    v = abs(v)
                elif v <= zero:  # relu as torch's: NaN passes through
                    v = zero
                if v < mn:
                    mn = v
                if v > mx:
                    mx = v
                if v != v:
                    nan = True
        if nan:  # torch's min and max propagate NaN
            mn = nan_v
            mx = mn
        xmax[i] = mx
        rng = mx - mn
        flat = rng == zero
        safe = one if flat else rng
        const = zero if mx == zero else m * (one / (one + one))
        top = zero
        for r in range(h):
            for c in range(w):
                if flat:
                    yv = const
                else:
                    v = x[i, r, c]
                    if absolute:
                        v = abs(v)
                    elif v <= zero:
                        v = zero
                    yv = (v - mn) / safe * m + zero
                y_out[i, r, c] = yv
                if r == 0 and c == 0:
                    top = yv
                elif yv > top or yv != yv:  # amax propagates NaN
                    top = yv
        ymax[i] = top
        cnt = 0
        for r in range(1, h - 1):
            for c in range(1, w - 1):
                ctr = y_out[i, r, c]
                nb = max(max(y_out[i, r - 1, c], y_out[i, r + 1, c]), max(y_out[i, r, c - 1], y_out[i, r, c + 1]))
                if nb < tenth:
                    nb = tenth
                if ctr >= nb:
                    z_out[i, r - 1, c - 1] = ctr
                    cnt += 1
                else:
                    z_out[i, r - 1, c - 1] = zero
        counts[i] = cnt


@njit(parallel=True, cache=True, nogil=True, boundscheck=False)
def band_input(idx, dw, bpw, bmw, c, n, pt, pl, w_b, scaled, one, zero, out):  # pragma: no cover - compiled
    """The padded input pad_rep(E) − (pad_0(I) + c·border) of the grouping terms on a block
    (idx, dw, bpw, bmw: (N, h, w)), padded by pt rows above and pl columns left (and whatever
    ``out`` (N, 2n, ho, wo) leaves below and right): the torch expression of
    :meth:`~avsm_torch.proto.grouping.Grouping._terms`, operation for operation (masks as 0/1
    products, so NaN and inf reach every plane as they do there)."""
    items = out.shape[0]
    ho = out.shape[2]
    wo = out.shape[3]
    h = dw.shape[1]
    w = dw.shape[2]
    for t in prange(items * ho):
        i = t // ho
        y = t - i * ho
        sy = y - pt
        in_y = sy >= 0 and sy < h
        cy = min(max(sy, 0), h - 1)
        for x in range(wo):
            sx = x - pl
            inside = in_y and sx >= 0 and sx < w
            cx = min(max(sx, 0), w - 1)
            o_e = idx[i, cy, cx]
            d_e = dw[i, cy, cx]
            gt_e = one if d_e > zero else zero
            lt_e = one if d_e < zero else zero
            bp_e = bpw[i, cy, cx]
            bm_e = bmw[i, cy, cx]
            if inside:
                o_i = idx[i, sy, sx]
                d_i = dw[i, sy, sx]
                gt_i = one if d_i > zero else zero
                lt_i = one if d_i < zero else zero
                bp_i = bpw[i, sy, sx]
                bm_i = bmw[i, sy, sx]
            border = zero if inside else one
            for k in range(n):
                won_e = one if o_e == k else zero
                exc_p = bp_e * (won_e * gt_e)
                exc_m = bm_e * (won_e * lt_e)
                inh_p = zero
                inh_m = zero
                if inside:
                    won_i = one if o_i == k else zero
                    inh_p = bm_i * (won_i * gt_i)
                    inh_m = bp_i * (won_i * lt_i)
                    if scaled:
                        inh_p = inh_p * w_b
                        inh_m = inh_m * w_b
                out[i, k, y, x] = exc_p - (inh_p + c[i, k] * border)
                out[i, n + k, y, x] = exc_m - (inh_m + c[i, n + k] * border)
