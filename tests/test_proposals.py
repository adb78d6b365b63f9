"""Proto-object proposals: recall on generated scenes, exact geometry on analytic pyramids,
connected components and their boxes against OpenCV, basins, panoramas (the seam), the torchvision detector
adapter (eval, train, TorchScript), bad input."""
from __future__ import annotations

import math
import time
import warnings
from contextlib import contextmanager

import cv2
import numpy as np
import pytest
import torch
import torch.nn.functional as F
from torchvision.models.detection import fasterrcnn_mobilenet_v3_large_fpn, fasterrcnn_resnet50_fpn
from torchvision.models.detection.image_list import ImageList
from torchvision.ops import box_iou

import avsm_torch
from avsm_torch.proposals import AVSMProposalStage, ProtoObjectProposer, basins, component_boxes, connected_components, split_wrapped_boxes
from avsm_torch.proto.pyramid import pyramid_sizes
from avsm_torch.synthetic.proposal_scenes import SETTINGS, box_iou_wrapped, make_scene

F07 = 0.7071
SIZE = (120, 160)
# held out: the proposer's defaults were tuned on seeds >= 10000 of tools/bench_proposals.py,
# which reports seeds 0, 1, ...; these tests use seeds from 30000 on
SEEDS = range(30000, 30012)


@contextmanager
def one_thread():
    # These workloads are small: on a shared 2-core runner two threads oversubscribe the cores and
    # run up to 10x slower than one (measured), so the whole module runs single-threaded.
    old = torch.get_num_threads()
    torch.set_num_threads(1)
    try:
        yield
    finally:
        torch.set_num_threads(old)


def synthetic_scene(g: torch.Generator, h: int, w: int):
    """A textured scene of :mod:`proposal_scenes` (image (3, h, w) in [0, 1], boxes (n, 4))."""
    seed = int(torch.randint(0, 2**31 - 1, (1,), generator=g))
    img, boxes = make_scene(SETTINGS["textured"].at((h, w)), seed)
    return torch.from_numpy(img).permute(2, 0, 1).float() / 255.0, torch.from_numpy(boxes).float()


@pytest.fixture(scope="module", autouse=True)
def _single_thread():
    with one_thread():
        yield


@pytest.fixture(scope="module")
def model():
    return avsm_torch.create_model("russell2014")


@pytest.fixture(scope="module")
def scenes(model):
    """12 textured and 12 cluttered scenes of 120x160 through russell2014 (the expensive part)."""
    out = {}
    t0 = time.perf_counter()
    for name in ("textured", "cluttered"):
        setting = SETTINGS[name].at(SIZE)
        imgs, gts = zip(*[make_scene(setting, s) for s in SEEDS])
        x = torch.from_numpy(np.stack(imgs)).permute(0, 3, 1, 2).float() / 255.0
        with torch.no_grad():
            outs = [model(x[i : i + 6]) for i in range(0, len(imgs), 6)]
        out[name] = (x, [torch.from_numpy(g).float() for g in gts], outs)
    print(f"\n[scenes] russell2014 on 2 x {len(SEEDS)} scenes of {SIZE[0]}x{SIZE[1]}: {time.perf_counter() - t0:.1f} s")
    return out


def _props(outs, **kw):
    p = ProtoObjectProposer.for_model(avsm_torch.create_model("russell2014"), **kw)
    props = []
    for o in outs:
        props.extend(p(o, image_size=SIZE))
    return props


def _recall(props, gts, ks=(1, 5, 20)):
    n = sum(len(g) for g in gts)
    hits = {k: 0 for k in ks}
    best = []
    for pr, gt in zip(props, gts):
        iou = box_iou(gt, pr["boxes"]) if len(pr["boxes"]) else torch.zeros(len(gt), 1)
        for k in ks:
            hits[k] += int((iou[:, :k].max(dim=1).values >= 0.5).sum())
        best.extend(iou.max(dim=1).values.tolist())
    return {k: v / n for k, v in hits.items()}, sum(best) / len(best), n


# -- recall on generated scenes -------------------------------------------------------------------


# regression bounds below the measured 0.83 / 0.40 (textured) and 0.58 / 0.22 (cluttered) at this
# small frame size (objects of 6-54 px); the benchmark measures the targets at 240x320
@pytest.mark.parametrize("name, bound20, bound5", [("textured", 0.72, 0.32), ("cluttered", 0.48, 0.16)])
def test_recall_on_generated_scenes(scenes, name, bound20, bound5):
    _, gts, outs = scenes[name]
    props = _props(outs, max_proposals=20)
    for pr in props:
        assert pr["boxes"].shape[0] <= 20
        assert bool((pr["scores"][1:] <= pr["scores"][:-1]).all()), "scores are not sorted"
        assert set(pr) == {"boxes", "scores", "scale", "source", "level", "wrapped"}
    rec, abo, n = _recall(props, gts)
    print(f"\n[recall {name}] {len(gts)} scenes, {n} objects: recall@1 {rec[1]:.3f} @5 {rec[5]:.3f} @20 {rec[20]:.3f}; mean best IoU {abo:.3f}")
    assert rec[20] >= bound20 and rec[5] >= bound5
    assert rec[1] <= rec[5] <= rec[20]


def test_boxes_follow_object_size(scenes):
    _, gts, outs = scenes["textured"]
    props = _props(outs, max_proposals=20)
    obj, box = [], []
    for pr, gt in zip(props, gts):
        if len(pr["boxes"]) == 0:
            continue
        v, j = box_iou(gt, pr["boxes"]).max(dim=1)
        for i in range(len(gt)):
            if v[i] >= 0.5:
                obj.append(float((gt[i, 2] - gt[i, 0]) * (gt[i, 3] - gt[i, 1])) ** 0.5)
                b = pr["boxes"][j[i]]
                box.append(float((b[2] - b[0]) * (b[3] - b[1])) ** 0.5)
                assert float(pr["scale"][j[i]]) == pytest.approx(0.5 * box[-1], rel=1e-5)
    a, b = torch.tensor(obj).log(), torch.tensor(box).log()
    r = float(torch.corrcoef(torch.stack([a, b]))[0, 1])
    print(f"\n[size] {len(obj)} matched objects of {min(obj):.0f}-{max(obj):.0f} px: Pearson(log box side, log object side) {r:.3f}")
    assert r >= 0.8


def test_options_change_the_output_as_documented(scenes):
    _, _, outs = scenes["cluttered"]
    props5 = _props(outs, max_proposals=5)
    assert all(len(p["boxes"]) <= 5 for p in props5)
    for p in _props(outs, max_proposals=20, min_size=30.0):
        wh = p["boxes"][:, 2:] - p["boxes"][:, :2]
        assert bool((wh >= 30.0).all())
    for p in _props(outs, max_proposals=50, iou_threshold=0.3):
        iou = box_iou(p["boxes"], p["boxes"]).fill_diagonal_(0)
        assert (float(iou.max()) if iou.numel() else 0.0) <= 0.3 + 1e-6
    only_sum = _props(outs, max_proposals=100, channel_maps=False)
    assert all(bool((p["source"] == 0).all()) for p in only_sum)
    both = _props(outs, max_proposals=100)
    assert any(bool((p["source"] > 0).any()) for p in both)
    fine = _props(outs, max_proposals=100, levels=1)
    assert all(bool((p["level"] == 0).all()) for p in fine)
    assert any(bool((p["level"] > 0).any()) for p in both)
    side = lambda ps: float(torch.cat([p["scale"] for p in ps]).median())  # noqa: E731
    assert side(_props(outs, max_proposals=100, min_size=20.0)) > side(both)


def test_scriptable_core_matches_eager(scenes):
    _, _, outs = scenes["cluttered"]
    p = ProtoObjectProposer(max_proposals=20)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        sp = torch.jit.script(p)
    o = outs[0]
    a = p(o, image_size=SIZE)
    b = sp.propose(o.saliency, o.grouping, list(SIZE))
    for x, y in zip(a, b):
        for key in ("boxes", "scores", "scale", "source", "wrapped"):
            torch.testing.assert_close(x[key], y[key])
    # float64 maps: the same proposals (in float64), up to near-ties: a map value at a cut level
    # can fall on the other side in the other precision and give a neighbouring box of the same
    # object (scores 0.0962 and 0.0968 for two boxes of IoU 0.72 in one image here)
    c = p.propose(o.saliency.double(), [g.double() for g in o.grouping], list(SIZE))
    exact = 0
    for x, y in zip(a, c):
        assert y["boxes"].dtype == torch.float64
        n = min(5, len(x["boxes"]))
        torch.testing.assert_close(y["scores"][:n], x["scores"][:n].double(), atol=1e-2, rtol=0)
        iou = box_iou(y["boxes"][:n], x["boxes"][:n].double()).diagonal()
        assert bool((iou >= 0.7).all()), iou
        exact += int(torch.allclose(y["boxes"][:n], x["boxes"][:n].double(), atol=1e-2, rtol=0))
    assert exact >= len(a) - 1


# -- exact geometry on analytic pyramids ---------------------------------------------------------


def _blob(h, w, cy, cx, sigma, period=None):
    """Gaussian of pixel-centre coordinates (cx, cy) on an h x w grid (columns periodic if period)."""
    yy = torch.arange(h, dtype=torch.float64).view(-1, 1) + 0.5
    xx = torch.arange(w, dtype=torch.float64).view(1, -1) + 0.5
    dx = xx - cx
    if period is not None:
        dx = torch.remainder(dx + period / 2, period) - period / 2
    return torch.exp(-((yy - cy) ** 2 + dx**2) / (2 * sigma**2))


def analytic_outputs(h, w, blobs, wrap=False):
    """A grouping pyramid of Gaussian blobs of fixed extent in input pixels.

    ``blobs``: (cx, cy, sigma) in input pixels. Level k (0-based) holds the blobs at the exact
    scale-form coordinates c·f^k with sigma·f^k level cells (the columns periodic with the
    panorama's period w·f^k if ``wrap``). The saliency map is level 8's.
    """
    sizes = pyramid_sizes(h, w)
    grouping = []
    for k, (hk, wk) in enumerate(sizes):
        s = F07**k
        per = w * s if wrap else None
        g = sum(_blob(hk, wk, cy * s, cx * s, sg * s, per) for cx, cy, sg in blobs)
        grouping.append(g.view(1, 1, hk, wk))
    return grouping[7].clone(), grouping


def test_analytic_blob_gives_centre_and_extent():
    h, w, cx, cy, sigma = 240, 320, 187.6, 101.3, 14.0
    sal, grp = analytic_outputs(h, w, [(cx, cy, sigma)])
    p = ProtoObjectProposer(max_proposals=5)
    out = p.propose(sal, grp, [h, w])[0]
    top = out["boxes"][0]
    centre = 0.5 * (top[:2] + top[2:])
    half = 0.5 * (top[2:] - top[:2])
    print(f"\n[analytic] centre {centre.tolist()} (truth {cx}, {cy}), half sides {half.tolist()} (sigma {sigma})")
    cell = float(p._pooling(h, w))  # the finest candidate level's cells, in input pixels
    torch.testing.assert_close(centre, torch.tensor([cx, cy], dtype=centre.dtype), atol=0.5 * cell, rtol=0)
    # the box is a component of the Gaussian cut at a level t of threshold_range (of its peak):
    # its half side is sigma·sqrt(2 ln(1/t)), within a cell
    t_lo, t_hi = p.threshold_range
    lo = sigma * math.sqrt(2 * math.log(1 / t_hi)) - cell
    hi = sigma * math.sqrt(2 * math.log(1 / t_lo)) + cell
    assert bool((half >= lo).all() and (half <= hi).all()), (half.tolist(), lo, hi)
    assert float(half[0]) == pytest.approx(float(half[1]), rel=0.1)  # a round blob gives a square


def test_touching_blobs_give_one_box_each():
    # two blobs whose footprints touch: the higher cuts split them where the lower ones merge
    h, w = 240, 320
    a, b = (120.0, 120.0, 16.0), (170.0, 120.0, 10.0)
    sal, grp = analytic_outputs(h, w, [a, b])
    out = ProtoObjectProposer(max_proposals=10).propose(sal, grp, [h, w])[0]
    for cx, cy, sg in (a, b):
        truth = torch.tensor([[cx - 1.5 * sg, cy - 1.5 * sg, cx + 1.5 * sg, cy + 1.5 * sg]], dtype=out["boxes"].dtype)
        iou = box_iou(truth, out["boxes"])[0]
        print(f"\n[touching] blob at {cx}: best IoU with its 3-sigma square {float(iou.max()):.2f} (rank {int(iou.argmax())})")
        assert float(iou.max()) >= 0.5


def outline_outputs(h, w, rects, width=1.0):
    """A grouping pyramid of rectangle *outlines* (what the fine levels show of uniform objects).

    ``rects``: (x1, y1, x2, y2) in input pixels. Level k holds, for each rectangle at the exact
    coordinates c·f^k, exp(-d² / 2·width²) of the distance d (level cells) to its outline; the
    maximum over the rectangles. The saliency map is level 8's.
    """
    sizes = pyramid_sizes(h, w)
    grouping = []
    for k, (hk, wk) in enumerate(sizes):
        s = F07**k
        yy = torch.arange(hk, dtype=torch.float64).view(-1, 1) + 0.5
        xx = torch.arange(wk, dtype=torch.float64).view(1, -1) + 0.5
        g = torch.zeros(hk, wk, dtype=torch.float64)
        for x1, y1, x2, y2 in rects:
            x1, y1, x2, y2 = x1 * s, y1 * s, x2 * s, y2 * s
            dx = torch.maximum(torch.maximum(x1 - xx, xx - x2), torch.zeros_like(xx))
            dy = torch.maximum(torch.maximum(y1 - yy, yy - y2), torch.zeros_like(yy))
            outside = torch.sqrt(dx**2 + dy**2)
            inside = torch.minimum(torch.minimum(xx - x1, x2 - xx), torch.minimum(yy - y1, y2 - yy)).clamp(min=0.0)
            d = torch.where(outside > 0, outside, inside)
            g = torch.maximum(g, torch.exp(-(d**2) / (2 * width**2)))
        grouping.append(g.view(1, 1, hk, wk))
    return grouping[7].clone(), grouping


def test_enclosed_regions_split_touching_outlines():
    # two rectangles sharing an edge: their outlines form one component at every cut, so the cut
    # components give only the union's box (IoU 0.42 with the smaller one); the regions the
    # outlines enclose give each rectangle its own box
    h, w = 240, 320
    rects = [(80.0, 90.0, 150.0, 150.0), (150.0, 90.0, 200.0, 150.0)]
    sal, grp = outline_outputs(h, w, rects, width=2.0)
    truth = torch.tensor(rects, dtype=torch.float64)
    best = {}
    for grow in (0.0, 3.0):
        out = ProtoObjectProposer(max_proposals=20, enclosed_grow=grow).propose(sal, grp, [h, w])[0]
        best[grow] = box_iou(truth, out["boxes"]).max(dim=1).values
    print(f"\n[enclosed] best IoU per rectangle: without {best[0.0].tolist()}, with {best[3.0].tolist()}")
    assert float(best[0.0].min()) < 0.5
    assert float(best[3.0].min()) >= 0.75


def quiet_outputs(h, w, rect, seed):
    """A grouping pyramid of a sparse random *ground* (each level cell active with probability 0.3,
    uniform in [0, 1]) with no activity inside the rectangle ``rect`` (x1, y1, x2, y2, input
    pixels, at the exact coordinates c·f^k of each level): a low-contrast object with no outline
    on a textured ground. The saliency map is level 8's."""
    gen = torch.Generator().manual_seed(seed)
    grouping = []
    for k, (hk, wk) in enumerate(pyramid_sizes(h, w)):
        s = F07**k
        yy = torch.arange(hk, dtype=torch.float64).view(-1, 1) + 0.5
        xx = torch.arange(wk, dtype=torch.float64).view(1, -1) + 0.5
        u = torch.rand(hk, wk, generator=gen, dtype=torch.float64)
        ground = torch.where(torch.rand(hk, wk, generator=gen, dtype=torch.float64) < 0.3, u, torch.zeros_like(u))
        x1, y1, x2, y2 = (v * s for v in rect)
        inside = (xx > x1) & (xx < x2) & (yy > y1) & (yy < y2)
        grouping.append(torch.where(inside, torch.zeros_like(ground), ground).view(1, 1, hk, wk))
    return grouping[7].clone(), grouping


def test_quiet_regions_find_a_silent_object_on_a_busy_ground():
    # the ground's own silent cells join the rectangle's inside at every low cut, so neither the
    # cut components nor the enclosed regions give its box; the quiet regions (the box-filtered
    # map below a fraction of its mean) do, grown back by enclosed_grow cells
    h, w = 240, 320
    rect = (100.0, 70.0, 190.0, 140.0)
    truth = torch.tensor([rect], dtype=torch.float64)
    for seed in range(3):
        sal, grp = quiet_outputs(h, w, rect, seed)
        best = {}
        for q in ((), (0.3, 0.6)):
            boxes = ProtoObjectProposer(quiet_cuts=q)._scored(sal, grp, [h, w])[0]
            iou = box_iou(truth, boxes)[0]
            best[q] = (float(iou.max()), boxes[int(iou.argmax())])
        print(f"\n[quiet] seed {seed}: best IoU without {best[()][0]:.2f}, with {best[(0.3, 0.6)][0]:.2f}")
        assert best[()][0] < 0.55
        iou, box = best[(0.3, 0.6)]
        assert iou >= 0.65
        # centred on the rectangle within two finest-level cells (4 px), larger by at most 5 cells a side
        centre = 0.5 * (box[:2] + box[2:])
        torch.testing.assert_close(centre, torch.tensor([145.0, 105.0], dtype=box.dtype), atol=4.0, rtol=0)
        assert bool((box[:2] <= truth[0, :2] + 2.0).all() and (box[2:] >= truth[0, 2:] - 2.0).all())
        assert bool((box[:2] >= truth[0, :2] - 10.0).all() and (box[2:] <= truth[0, 2:] + 10.0).all())


def test_quiet_region_may_touch_one_side_of_the_frame():
    # the rectangle cut by the right border: its quiet inside touches that side
    h, w = 240, 320
    rect = (250.0, 70.0, 320.0, 140.0)
    truth = torch.tensor([rect], dtype=torch.float64)
    sal, grp = quiet_outputs(h, w, rect, 0)
    best = {}
    for sides in (0, 1):
        boxes = ProtoObjectProposer(quiet_sides=sides)._scored(sal, grp, [h, w])[0]
        best[sides] = float(box_iou(truth, boxes)[0].max())
    print(f"\n[quiet border] best IoU with quiet_sides 0: {best[0]:.2f}, 1: {best[1]:.2f}")
    assert best[0] < 0.55 and best[1] >= 0.65


def test_strided_max_pool_equals_torch():
    from avsm_torch.proposals.proposer import _max_pool

    g = torch.Generator().manual_seed(3)
    for shape, p in [((1, 4, 240, 320), 2), ((2, 3, 170, 227), 2), ((1, 2, 341, 453), 4), ((1, 1, 7, 5), 3), ((1, 1, 4, 4), 1)]:
        x = torch.randn(shape, generator=g)
        assert torch.equal(_max_pool(x, p), F.max_pool2d(x, p, p, ceil_mode=True))


def test_nms_prefix_keeps_the_full_nms_result(scenes):
    # greedy NMS decides each box from the boxes above it only: the prefix run gives the full run's
    # boxes; a prefix too short for max_proposals falls back to all candidates
    _, _, outs = scenes["cluttered"]
    for k, prefix in ((100, 30), (20, 60)):  # the fallback; the prefix alone (20 of 60 kept)
        ref = _props(outs, max_proposals=k, nms_prefix=0)
        got = _props(outs, max_proposals=k, nms_prefix=prefix)
        for a, b in zip(ref, got):
            assert torch.equal(a["boxes"], b["boxes"]) and torch.equal(a["scores"], b["scores"])


def test_max_area_drops_frame_sized_candidates():
    # a blob whose cuts cover about half of the frame: kept with max_area=1, dropped at 0.3,
    # while a small blob beside it keeps its box either way
    h, w = 240, 320
    big, small = (160.0, 120.0, 45.0), (290.0, 30.0, 6.0)
    sal, grp = analytic_outputs(h, w, [big, small])
    frac = {}
    for area in (1.0, 0.3):
        out = ProtoObjectProposer(max_proposals=20, max_area=area).propose(sal, grp, [h, w])[0]
        b = out["boxes"]
        frac[area] = ((b[:, 2] - b[:, 0]) * (b[:, 3] - b[:, 1]) / (h * w)).tolist()
        near_small = box_iou(torch.tensor([[281.0, 21.0, 299.0, 39.0]], dtype=b.dtype), b)[0]
        assert float(near_small.max()) >= 0.5
    assert max(frac[1.0]) > 0.3
    assert max(frac[0.3]) <= 0.3 + 1e-6


def test_basins_climb_to_the_local_maxima():
    m = torch.zeros(1, 7, 9)
    m[0, 2, 2], m[0, 4, 6] = 3.0, 2.0
    lab = basins(m)  # cells of the zero plateau next to a peak climb to it
    assert int(lab[0, 2, 2]) == 2 * 9 + 2 and int(lab[0, 4, 6]) == 4 * 9 + 6
    assert int(lab[0, 1, 1]) == 2 * 9 + 2 and int(lab[0, 5, 7]) == 4 * 9 + 6
    # a ramp climbs to its top cell; circular columns climb across the seam
    r = torch.tensor([[0.0, 1.0, 2.0, 3.0, 4.0, 5.0]]).view(1, 1, 6).expand(1, 3, 6).clone()
    r[0, 1, 0] = 6.0  # the maximum sits right of the seam
    lw = basins(r, wrap=True)
    assert int(lw[0, 1, 5]) == 1 * 6 + 0 and int(lw[0, 1, 4]) == 1 * 6 + 0
    ln = basins(r, wrap=False)
    assert int(ln[0, 1, 5]) == 1 * 6 + 5


def test_connected_components_match_opencv():
    rng = np.random.default_rng(3)
    for wrap in (False, True):
        m = rng.random((3, 23, 31)) < 0.45
        lab = connected_components(torch.from_numpy(m), wrap=wrap).numpy()
        for b in range(3):
            n, ref = cv2.connectedComponents(m[b].astype(np.uint8), connectivity=8)
            if wrap:  # join the labels that touch across the seam (8-neighbourhood)
                parent = list(range(n))

                def find(a):
                    while parent[a] != a:
                        a = parent[a]
                    return a

                for i in range(m.shape[1]):
                    for di in (-1, 0, 1):
                        j = i + di
                        if 0 <= j < m.shape[1] and ref[i, -1] and ref[j, 0]:
                            parent[find(ref[i, -1])] = find(ref[j, 0])
                ref = np.vectorize(find)(ref)
            assert ((lab[b] > 0) == (ref > 0)).all()
            pairs = set(zip(lab[b][ref > 0].tolist(), ref[ref > 0].tolist()))
            assert len(pairs) == len({a for a, _ in pairs}) == len({c for _, c in pairs})  # a bijection


def test_component_boxes_match_opencv():
    rng = np.random.default_rng(4)
    m = rng.random((3, 29, 37)) < 0.4
    plane, x1, y1, x2, y2, area = component_boxes(torch.from_numpy(m))
    for b in range(3):
        _, _, st, _ = cv2.connectedComponentsWithStats(m[b].astype(np.uint8), connectivity=8)
        ref = sorted((int(s[0]), int(s[1]), int(s[0] + s[2]), int(s[1] + s[3]), int(s[4])) for s in st[1:])
        got = sorted((int(x1[i]), int(y1[i]), int(x2[i]), int(y2[i]), int(area[i])) for i in range(len(plane)) if int(plane[i]) == b)
        assert got == ref
    # across the seam: one component, unwrapped after its largest gap of columns
    m = np.zeros((1, 6, 10), dtype=bool)
    m[0, 1:3, 8:] = True
    m[0, 2:4, :2] = True
    plane, x1, y1, x2, y2, area = component_boxes(torch.from_numpy(m), wrap=True)
    assert [float(v) for v in (x1[0], y1[0], x2[0], y2[0], area[0])] == [8.0, 1.0, 12.0, 4.0, 8.0]
    assert component_boxes(torch.from_numpy(m), wrap=False)[0].shape[0] == 2
    assert component_boxes(torch.zeros(2, 4, 4, dtype=torch.bool))[0].shape[0] == 0



@pytest.mark.parametrize("wrap", [False, True])
def test_native_component_boxes_equal_the_torch_passes(monkeypatch, wrap):
    """The numba union-find gives the torch version's components, in its order, with its boxes,
    on masks of every density, shape and plane count (and across the seam)."""
    from avsm_torch.proposals import native, proposer

    if not native.available():
        pytest.skip("numba is not installed (or AVSM_NATIVE=0)")
    g = torch.Generator().manual_seed(12)
    cases = [torch.rand(int(torch.randint(1, 4, (1,), generator=g)), int(torch.randint(1, 25, (1,), generator=g)),
                        int(torch.randint(1, 33, (1,), generator=g)), generator=g) < float(torch.rand(1, generator=g))
             for _ in range(60)]
    cases += [torch.ones(2, 3, 5, dtype=torch.bool), torch.zeros(1, 4, 4, dtype=torch.bool)]
    got = [native.component_boxes(m, wrap) for m in cases]
    monkeypatch.setattr(native, "available", lambda: False)
    for m, a in zip(cases, got):
        b = proposer.component_boxes(m, wrap)
        for x, y in zip(a, b):
            assert x.dtype == y.dtype and torch.equal(x, y)


def test_components_of_full_rows_and_single_rows():
    # a run that fills a whole circular row still joins the rows above and below it
    m = torch.ones(1, 5, 2, dtype=torch.bool)
    for wrap in (False, True):
        lab = connected_components(m, wrap=wrap)
        assert (lab == 10).all()
        plane, x1, y1, x2, y2, area = component_boxes(m, wrap=wrap)
        assert plane.shape[0] == 1 and float(area[0]) == 10.0 and float(y2[0] - y1[0]) == 5.0
    m = torch.zeros(2, 1, 7, dtype=torch.bool)  # one row: runs are the components
    m[0, 0, 1:3] = True
    m[0, 0, 5] = True
    m[1, 0, 0] = True
    m[1, 0, 6] = True
    assert component_boxes(m)[0].tolist() == [0, 0, 1, 1]
    assert component_boxes(m, wrap=True)[0].tolist() == [0, 0, 1]  # across the seam in one row


# -- panoramas ----------------------------------------------------------------------------------


def test_panorama_box_across_the_seam():
    h, w, cy, cx, sigma = 128, 256, 60.0, 1.5, 8.0  # the object's centre sits 1.5 px right of the seam
    sal, grp = analytic_outputs(h, w, [(cx, cy, sigma)], wrap=True)
    pw = ProtoObjectProposer(wrap=True, max_proposals=5).propose(sal, grp, [h, w])[0]
    top = pw["boxes"][0]
    assert bool(pw["wrapped"][0])
    # reported unwrapped: x1 in [0, W), x2 > W, centred on the object
    assert 0.0 <= float(top[0]) < w and float(top[2]) > w
    cell = 1.0 / F07 ** ProtoObjectProposer().region_level(h, w, 10)
    assert float(0.5 * (top[0] + top[2])) == pytest.approx(w + cx, abs=0.5 * cell)
    assert float(0.5 * (top[1] + top[3])) == pytest.approx(cy, abs=0.5 * cell)
    # the seam-aware NMS keeps one box for the object among the boxes around it
    shifts = torch.tensor([[-w, 0.0, -w, 0.0], [0.0, 0.0, 0.0, 0.0]], dtype=top.dtype)
    near = sum(box_iou((top + s)[None], pw["boxes"]) for s in shifts)
    assert int((near[0] > 0.6).sum()) == 1
    parts, idx = split_wrapped_boxes(pw["boxes"], float(w))
    assert idx.tolist()[:2] == [0, 0]
    torch.testing.assert_close(parts[0], torch.stack([top[0], top[1], top.new_tensor(float(w)), top[3]]))
    torch.testing.assert_close(parts[1], torch.stack([top.new_tensor(0.0), top[1], top[2] - w, top[3]]))
    assert bool((parts[:, 2] <= w).all()) and bool((parts[:, 0] >= 0).all())
    # the wrapped IoU of the benchmark matches the box to the object across the seam
    truth = np.array([[w + cx - 2 * sigma, cy - 2 * sigma, w + cx + 2 * sigma, cy + 2 * sigma]]) - np.array([w, 0, w, 0])
    assert box_iou_wrapped(truth, top[None].numpy(), float(w))[0, 0] > 0.3
    assert box_iou_wrapped(truth, top[None].numpy(), None)[0, 0] < box_iou_wrapped(truth, top[None].numpy(), float(w))[0, 0]
    # without wrap the same maps give boxes clipped at the image border, never wrapped
    pn = ProtoObjectProposer(max_proposals=5).propose(sal, grp, [h, w])[0]
    assert not bool(pn["wrapped"].any())
    assert bool((pn["boxes"][:, 0] >= 0).all()) and bool((pn["boxes"][:, 2] <= w).all())


def test_panorama_scene_boxes_cross_the_seam():
    img, boxes = make_scene("panorama", 30000)
    h, w = SETTINGS["panorama"].size
    assert img.shape == (h, w, 3)
    assert bool((boxes[:, 0] >= 0).all() and (boxes[:, 0] < w).all()) and bool((boxes[:, 2] > w).any())
    assert bool((boxes[:, 2] - boxes[:, 0] < w).all())


# -- bad input ----------------------------------------------------------------------------------


def test_image_size_must_match_the_maps(scenes):
    _, _, outs = scenes["textured"]
    SIDE = SIZE[0]
    p = ProtoObjectProposer()
    with pytest.raises(ValueError, match="image_size"):
        p(outs[0], image_size=(SIDE, 2 * SIDE))
    with pytest.raises(ValueError, match="image_size"):
        p(outs[0], image_size=(SIDE,))
    with pytest.raises(TypeError, match="out"):
        p(torch.zeros(1, 1, 13, 13), image_size=(SIDE, SIDE))
    with pytest.raises(ValueError, match="saliency"):
        p.propose(torch.zeros(1, 13, 13), [], [SIDE, SIDE])
    with pytest.raises(ValueError, match="max_proposals"):
        ProtoObjectProposer(max_proposals=0)
    with pytest.raises(ValueError, match="threshold_range"):
        ProtoObjectProposer(threshold_range=(0.5, 1.5))
    with pytest.raises(ValueError, match="levels"):
        ProtoObjectProposer(levels=0)
    with pytest.raises(ValueError, match="tight_frac"):
        ProtoObjectProposer(tight_frac=0.0)
    with pytest.raises(ValueError, match="vote_iou"):
        ProtoObjectProposer(vote_iou=1.0)
    with pytest.raises(ValueError, match="max_area"):
        ProtoObjectProposer(max_area=0.0)
    with pytest.raises(ValueError, match="enclosed_grow"):
        ProtoObjectProposer(enclosed_grow=-1.0)
    with pytest.raises(ValueError, match="quiet_cuts"):
        ProtoObjectProposer(quiet_cuts=(0.0,))
    with pytest.raises(ValueError, match="quiet_smooth"):
        ProtoObjectProposer(quiet_smooth=2)
    with pytest.raises(ValueError, match="contrast_floor"):
        ProtoObjectProposer(contrast_floor=1.0)
    with pytest.raises(ValueError, match="hollow_size"):
        ProtoObjectProposer(hollow_size=-1.0)
    with pytest.raises(ValueError, match="quiet_sides"):
        ProtoObjectProposer(quiet_sides=5)
    with pytest.raises(ValueError, match="nms_prefix"):
        ProtoObjectProposer(nms_prefix=-1)


def test_empty_maps_give_no_proposals(model):
    h, w = 64, 96
    sizes = pyramid_sizes(h, w)
    sal = torch.zeros(2, 1, *sizes[7])
    grp = [torch.zeros(2, 3, hk, wk) for hk, wk in sizes]
    out = ProtoObjectProposer().propose(sal, grp, [h, w])
    assert len(out) == 2 and all(o["boxes"].shape == (0, 4) and o["scores"].shape == (0,) for o in out)
    with torch.no_grad():
        o = model(torch.zeros(1, 3, h, w))  # a blank frame: the model's maps are all zero
    res = ProtoObjectProposer()(o, image_size=(h, w))
    assert res[0]["boxes"].shape == (0, 4)


# -- the detector adapter -----------------------------------------------------------------------


def _detector(kind: str):
    kw = dict(weights=None, weights_backbone=None, num_classes=4, min_size=128, max_size=192)
    det = fasterrcnn_mobilenet_v3_large_fpn(**kw) if kind == "mobilenet" else fasterrcnn_resnet50_fpn(**kw)
    return det


def test_frame_normalisation_needs_the_imagenet_unnormalisation(model):
    g = torch.Generator().manual_seed(11)
    x, _ = synthetic_scene(g, 96, 96)
    x = x[None]
    mean = torch.tensor([0.485, 0.456, 0.406]).view(1, 3, 1, 1)
    std = torch.tensor([0.229, 0.224, 0.225]).view(1, 3, 1, 1)
    with torch.no_grad():
        ref = model(x).saliency
        affine = model(2.5 * x - 0.7).saliency  # one affine change of all planes
        normed = model((x - mean) / std).saliency  # the detector transform: per-plane affine
        back = model(((x - mean) / std) * std + mean).saliency
    rel = lambda a: float((a - ref).abs().max() / ref.abs().max())  # noqa: E731
    print(f"\n[normalisation] max rel. change of the saliency: global affine {rel(affine):.1e}, ImageNet per-plane {rel(normed):.1e}, un-normalised {rel(back):.1e}")
    assert rel(affine) < 1e-4 and rel(back) < 1e-4
    assert rel(normed) > 1e-2  # not invariant: the stage must undo the per-plane normalisation


@pytest.mark.parametrize("kind", ["mobilenet", "resnet50"])
def test_adapter_eval_mode(model, kind):
    torch.manual_seed(0)
    det = _detector(kind)
    det.rpn = AVSMProposalStage(model, max_proposals=50)
    det.eval()
    g = torch.Generator().manual_seed(5)
    a, _ = synthetic_scene(g, 150, 200)
    b, _ = synthetic_scene(g, 200, 150)
    captured = {}
    det.rpn.register_forward_hook(lambda mod, inp, out: captured.update(images=inp[0], boxes=out[0], losses=out[1]))
    with torch.no_grad():
        dets = det([a, b])
    images = captured["images"]
    sizes = images.image_sizes
    assert captured["losses"] == {}
    assert images.tensors.shape[-2:] != tuple(sizes[0]) or images.tensors.shape[-2:] != tuple(sizes[1])  # padded
    for i, (img, boxes) in enumerate(zip((a, b), captured["boxes"])):
        h, w = sizes[i]
        assert 0 < boxes.shape[0] <= 50
        assert bool((boxes[:, 0] >= 0).all() and (boxes[:, 1] >= 0).all() and (boxes[:, 2] <= w).all() and (boxes[:, 3] <= h).all())
        # the same boxes as the proposer on the un-normalised, un-padded transformed image
        raw = det.transform.resize(det.transform.normalize(img.clone()), None)[0]  # what the transform does
        raw = raw * torch.tensor(det.transform.image_std).view(3, 1, 1) + torch.tensor(det.transform.image_mean).view(3, 1, 1)
        assert tuple(raw.shape[-2:]) == (h, w)
        with torch.no_grad():
            direct = ProtoObjectProposer(max_proposals=50)(model(raw[None]), image_size=(h, w))[0]["boxes"]
        torch.testing.assert_close(boxes, direct, atol=1e-3, rtol=1e-4)
        # detections come back in the original image's coordinates
        d = dets[i]["boxes"]
        H0, W0 = img.shape[-2:]
        assert d.shape[0] > 0
        assert bool((d[:, 2] <= W0 + 1e-3).all() and (d[:, 3] <= H0 + 1e-3).all() and (d >= 0).all())
        print(f"\n[adapter {kind} eval] image {i}: original {H0}x{W0}, transformed {h}x{w}, {boxes.shape[0]} proposals, "
              f"{d.shape[0]} detections, max detection corner ({float(d[:, 2].max()):.1f}, {float(d[:, 3].max()):.1f})")


@pytest.mark.parametrize("kind", ["mobilenet", "resnet50"])
def test_adapter_train_mode(model, kind):
    torch.manual_seed(0)
    det = _detector(kind)
    AVSMProposalStage.attach(det, model, max_proposals=30)
    det.train()
    g = torch.Generator().manual_seed(6)
    imgs, targets = [], []
    for hw in ((140, 180), (160, 160)):
        x, boxes = synthetic_scene(g, *hw)
        imgs.append(x)
        targets.append({"boxes": boxes, "labels": torch.randint(1, 4, (len(boxes),), generator=g)})
    losses = det(imgs, targets)
    total = sum(losses.values())
    total.backward()
    print(f"\n[adapter {kind} train] losses " + ", ".join(f"{k} {float(v.detach()):.4f}" for k, v in losses.items()))
    assert set(losses) == {"loss_classifier", "loss_box_reg"}  # no RPN losses
    assert all(bool(torch.isfinite(v)) for v in losses.values())
    grads = [p.grad for p in det.roi_heads.parameters() if p.requires_grad]
    assert grads and all(gr is not None and bool(torch.isfinite(gr).all()) for gr in grads)
    assert any(float(gr.abs().sum()) > 0 for gr in grads)


def test_adapter_scripts_with_the_detector(model):
    torch.manual_seed(0)
    det = _detector("mobilenet")
    det.rpn = AVSMProposalStage(model, max_proposals=20)
    det.eval()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        sdet = torch.jit.script(det)
    g = torch.Generator().manual_seed(8)
    x, _ = synthetic_scene(g, 120, 160)
    with torch.no_grad():
        eager = det([x])
        _, scripted = sdet([x])
    torch.testing.assert_close(scripted[0]["boxes"], eager[0]["boxes"])
    torch.testing.assert_close(scripted[0]["scores"], eager[0]["scores"])


def test_adapter_blank_image_and_bad_input(model):
    det = _detector("mobilenet")
    det.rpn = AVSMProposalStage(model)
    det.eval()
    captured = []
    det.rpn.register_forward_hook(lambda mod, inp, out: captured.append(out[0]))
    with torch.no_grad():
        out = det([torch.zeros(3, 100, 120), torch.full((3, 90, 110), 0.5)])
    # blank frames: no proposals, no detections, no error
    assert [b.shape[0] for b in captured[0]] == [0, 0]
    assert out[0]["boxes"].shape == (0, 4) and out[1]["boxes"].shape == (0, 4)
    stage = AVSMProposalStage(model)
    il = ImageList(torch.zeros(1, 3, 64, 64), [(80, 64)])
    with pytest.raises(ValueError, match="image_sizes"):
        stage(il, {})
    with pytest.raises(TypeError, match="model"):
        AVSMProposalStage("russell2014")


def test_native_integral_lookup_equals_the_torch_arithmetic(monkeypatch):
    """Box sums read the integral image at continuous corners: the numba loop gives the torch
    version's bits in float32 and float64, corners on the last node and the first included."""
    from avsm_torch.proposals import native, proposer

    if not native.available():
        pytest.skip("numba is not installed (or AVSM_NATIVE=0)")
    g = torch.Generator().manual_seed(13)
    for dt in (torch.float32, torch.float64):
        ii = proposer._integral(torch.rand(3, 30, 41, generator=g, dtype=dt))
        b = torch.randint(0, 3, (4000,), generator=g)
        x = torch.rand(4000, generator=g, dtype=dt) * 41
        y = torch.rand(4000, generator=g, dtype=dt) * 30
        x[:40], y[:40], x[40:80], y[40:80] = 41.0, 30.0, 0.0, 0.0
        got = native.integral_at(ii, b, x, y)
        monkeypatch.setattr(native, "available", lambda: False)
        want = proposer._integral_at(ii, b, x, y)
        monkeypatch.undo()
        assert got.dtype == dt and torch.equal(got, want)


@pytest.mark.parametrize("wrap", [False, True])
def test_native_votes_equal_the_torch_blocks(monkeypatch, wrap):
    """The numba vote (one pass over each box's band of areas) gives the torch version's scores
    up to the rounding of its matrix-vector sums, on a few hundred boxes of two images with
    duplicates, nested and seam-crossing boxes."""
    from avsm_torch.proposals import native

    if not native.available():
        pytest.skip("numba is not installed (or AVSM_NATIVE=0)")
    g = torch.Generator().manual_seed(13)
    n = 300
    xy = torch.rand(n, 2, generator=g) * torch.tensor([300.0, 200.0])
    wh = 4.0 + torch.rand(n, 2, generator=g) * 80.0
    boxes = torch.cat([xy, xy + wh], 1)
    boxes[10:20] = boxes[0:10]  # identical boxes each vote
    base = torch.rand(n, generator=g)
    bidx = (torch.arange(n) >= 170).long()
    p = ProtoObjectProposer(wrap=wrap)
    got = p._vote(boxes, base, bidx, 2, 320.0)
    monkeypatch.setattr(native, "available", lambda: False)
    want = p._vote(boxes, base, bidx, 2, 320.0)
    assert got.shape == want.shape and float(want.max()) == pytest.approx(1.0)
    torch.testing.assert_close(got, want, rtol=1e-5, atol=1e-6)
    assert float((want > 0).float().mean()) == 1.0  # every box votes for itself
