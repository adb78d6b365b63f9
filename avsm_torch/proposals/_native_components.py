"""numba kernel of :mod:`avsm_torch.proposals.native` (imported on first use: it imports numba)."""
import numpy as np
from numba import njit, prange

__all__ = ["component_boxes", "integral_at"]


@njit(cache=True, nogil=True, boundscheck=False)
def _find(parent, i):  # pragma: no cover - compiled
    root = i
    while parent[root] != root:
        root = parent[root]
    while parent[i] != root:  # path compression
        nxt = parent[i]
        parent[i] = root
        i = nxt
    return root


@njit(cache=True, nogil=True, boundscheck=False)
def _union(parent, a, b):  # pragma: no cover - compiled
    ra = _find(parent, a)
    rb = _find(parent, b)
    if ra < rb:
        parent[rb] = ra
    elif rb < ra:
        parent[ra] = rb


@njit(cache=True, nogil=True, boundscheck=False)
def _offsets(counts):  # pragma: no cover - compiled
    """Exclusive prefix sums of counts (n,), with the total appended: (n + 1,)."""
    out = np.empty(counts.shape[0] + 1, np.int64)
    total = 0
    for i in range(counts.shape[0]):
        out[i] = total
        total += counts[i]
    out[counts.shape[0]] = total
    return out


@njit(parallel=True, cache=True, nogil=True, boundscheck=False)
def component_boxes(mask, wrap):  # pragma: no cover - compiled
    """Boxes of the 8-connected components of mask (B, h, w) uint8, by increasing first run.

    Returns (plane, x1, y1, x2, y2, area) int64 arrays, one entry per component, in the order of
    each component's first row run in raster order (the torch version's smallest root). Rows are
    scanned in parallel, and the planes (never connected to each other) are joined in parallel."""
    b_n, h, w = mask.shape
    rows = b_n * h
    row_cnt = np.zeros(rows, np.int64)
    for r in prange(rows):
        b = r // h
        y = r - b * h
        prev = False
        cnt = 0
        for x in range(w):
            v = mask[b, y, x] != 0
            if v and not prev:
                cnt += 1
            prev = v
        row_cnt[r] = cnt
    row_first = _offsets(row_cnt)
    n = row_first[rows]
    ry = np.empty(n, np.int64)
    rxs = np.empty(n, np.int64)
    rxe = np.empty(n, np.int64)
    for r in prange(rows):
        b = r // h
        y = r - b * h
        k = row_first[r]
        x = 0
        while x < w:
            if mask[b, y, x] != 0:
                x0 = x
                while x < w and mask[b, y, x] != 0:
                    x += 1
                ry[k] = y
                rxs[k] = x0
                rxe[k] = x - 1
                k += 1
            else:
                x += 1
    parent = np.arange(n)
    for b in prange(b_n):
        for y in range(h):
            r = b * h + y
            a0 = row_first[r]
            a1 = row_first[r + 1]
            if a1 == a0:
                continue
            if wrap and w > 1:
                # a run at column 0 and the run that ends at column w - 1 of the same row
                if rxs[a0] == 0 and rxe[a1 - 1] == w - 1:
                    _union(parent, a0, a1 - 1)
            if y == h - 1:
                continue
            c0 = row_first[r + 1]
            c1 = row_first[r + 2]
            if c1 == c0:
                continue
            j = c0
            for i in range(a0, a1):
                # the next row's runs that end at or after xs - 1 and start at or before xe + 1
                while j < c1 and rxe[j] < rxs[i] - 1:
                    j += 1
                t = j
                while t < c1 and rxs[t] <= rxe[i] + 1:
                    _union(parent, i, t)
                    t += 1
            if wrap and w > 1:
                # diagonals across the seam
                if rxs[a0] == 0 and rxe[c1 - 1] == w - 1:
                    _union(parent, a0, c1 - 1)
                if rxe[a1 - 1] == w - 1 and rxs[c0] == 0:
                    _union(parent, a1 - 1, c0)
    # components numbered plane by plane, by their first run
    plane_cnt = np.zeros(b_n, np.int64)
    for b in prange(b_n):
        cnt = 0
        for i in range(row_first[b * h], row_first[(b + 1) * h]):
            if _find(parent, i) == i:
                cnt += 1
        plane_cnt[b] = cnt
    plane_first = _offsets(plane_cnt)
    count = plane_first[b_n]
    comp = np.empty(n, np.int64)
    for b in prange(b_n):
        c = plane_first[b]
        for i in range(row_first[b * h], row_first[(b + 1) * h]):
            root = _find(parent, i)
            if root == i:
                comp[i] = c
                c += 1
            else:
                comp[i] = comp[root]
    plane = np.empty(count, np.int64)
    x1 = np.full(count, h * w + w, np.int64)
    y1 = np.full(count, h * w + w, np.int64)
    x2 = np.full(count, -1, np.int64)
    y2 = np.full(count, -1, np.int64)
    area = np.zeros(count, np.int64)
    shift = np.zeros(count, np.int64)
    occ = np.zeros((count if wrap else 0, w), np.bool_)
    for b in prange(b_n):
        i0 = row_first[b * h]
        i1 = row_first[(b + 1) * h]
        if wrap:
            # each component's runs left of the first column after its largest circular gap
            # move by +w
            for i in range(i0, i1):
                for x in range(rxs[i], rxe[i] + 1):
                    occ[comp[i], x] = True
            for c in range(plane_first[b], plane_first[b + 1]):
                last = -1
                best = -1
                end = 0
                for t in range(2 * w):
                    if occ[c, t % w]:
                        last = t
                        run = 0
                    else:
                        run = t - last
                    if run > best:
                        best = run
                        end = t
                shift[c] = (end + 1) % w if best > 0 else 0
        for i in range(i0, i1):
            c = comp[i]
            plane[c] = b
            s = w if (wrap and rxs[i] < shift[c]) else 0
            xs = rxs[i] + s
            xe = rxe[i] + s
            if xs < x1[c]:
                x1[c] = xs
            if xe + 1 > x2[c]:
                x2[c] = xe + 1
            if ry[i] < y1[c]:
                y1[c] = ry[i]
            if ry[i] + 1 > y2[c]:
                y2[c] = ry[i] + 1
            area[c] += rxe[i] - rxs[i] + 1
    return plane, x1, y1, x2, y2, area


@njit(cache=True, nogil=True, boundscheck=False)
def integral_at(ii, b, x, y, xlim, ylim, one, out):  # pragma: no cover - compiled
    """The integral images ii (B, h + 1, w + 1) at continuous corners (x, y) of image b, bilinear
    between their nodes: the torch version's arithmetic, operation for operation. Serial: a few
    tens of thousands of corners take microseconds, less than waking a thread pool."""
    for t in range(x.shape[0]):
        x0 = np.floor(x[t])
        if x0 > xlim:
            x0 = xlim
        y0 = np.floor(y[t])
        if y0 > ylim:
            y0 = ylim
        fx = x[t] - x0
        fy = y[t] - y0
        bb = b[t]
        xi = int(x0)
        yi = int(y0)
        a = ii[bb, yi, xi]
        c = ii[bb, yi, xi + 1]
        d = ii[bb, yi + 1, xi]
        e = ii[bb, yi + 1, xi + 1]
        gx = one - fx
        out[t] = (a * gx + c * fx) * (one - fy) + (d * gx + e * fx) * fy


@njit(cache=True, nogil=True, boundscheck=False)
def _iou(b, i, j, shift, zero):  # pragma: no cover - compiled
    # the arithmetic of proposer._pair_iou, with box j moved by ``shift`` columns
    ax1, ay1, ax2, ay2 = b[i, 0], b[i, 1], b[i, 2], b[i, 3]
    bx1, by1, bx2, by2 = b[j, 0] + shift, b[j, 1], b[j, 2] + shift, b[j, 3]
    iw = min(ax2, bx2) - max(ax1, bx1)
    iw = zero if iw < zero else iw
    ih = min(ay2, by2) - max(ay1, by1)
    ih = zero if ih < zero else ih
    inter = iw * ih
    union = (ax2 - ax1) * (ay2 - ay1) + (bx2 - bx1) * (by2 - by1) - inter
    return inter / union


@njit(cache=True, nogil=True, boundscheck=False)
def vote(boxes, base, lo, hi, t, wrap, width, zero, out):  # pragma: no cover - compiled
    """out[i] = Σ_j IoU_ij · base[j] over j in [lo[i], hi[i]) with IoU_ij > t (boxes sorted by
    area; with ``wrap`` the IoU is the largest over the box j and its copies one width left and
    right)."""
    for i in range(boxes.shape[0]):
        acc = zero
        for j in range(lo[i], hi[i]):
            iou = _iou(boxes, i, j, zero, zero)
            if wrap:
                a = _iou(boxes, i, j, width, zero)
                c = _iou(boxes, i, j, -width, zero)
                m = a if a > c else c
                iou = iou if iou > m else m
            if iou > t:
                acc += iou * base[j]
        out[i] = acc
