"""Proto-object proposals: recall and scale on synthetic scenes, exact geometry on analytic pyramids,
connected components against OpenCV, panoramas, the torchvision detector adapter, bad input."""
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
from avsm_torch.proposals import AVSMProposalStage, ProtoObjectProposer, connected_components, split_wrapped_boxes
from avsm_torch.proto.pyramid import pyramid_sizes

F07 = 0.7071
N_SCENES, BATCH, SIDE = 60, 10, 128
SEED = 7  # the defaults were calibrated on other seeds (0, 1); this set is held out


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


# -- synthetic scenes ---------------------------------------------------------------------------


def textured_background(g: torch.Generator, h: int, w: int) -> torch.Tensor:
    """A tinted base, low-frequency blotches, fine grain and faint oriented stripes."""
    base = torch.rand(3, generator=g) * 0.5 + 0.25
    low = torch.rand(1, 3, h // 16 + 2, w // 16 + 2, generator=g)
    low = F.interpolate(low, size=(h, w), mode="bilinear", align_corners=False)[0]
    fine = torch.rand(3, h, w, generator=g)
    freq = 2 * math.pi / (4 + 6 * torch.rand(1, generator=g).item())
    ang = math.pi * torch.rand(1, generator=g).item()
    yy, xx = torch.meshgrid(torch.arange(h, dtype=torch.float32), torch.arange(w, dtype=torch.float32), indexing="ij")
    stripes = torch.sin(freq * (xx * math.cos(ang) + yy * math.sin(ang)))
    return base[:, None, None] + 0.12 * (low - 0.5) + 0.06 * (fine - 0.5) + 0.03 * stripes


def synthetic_scene(g: torch.Generator, h: int = SIDE, w: int = SIDE, frac=(0.08, 0.25)):
    """1-5 non-overlapping objects (ellipses, rectangles, rounded squares) on a textured background.

    The longer side of an object is 8-25 % of the image side, its aspect 1-1.4; its colour is a
    random direction, its contrast to the local background 0.25-0.8, lighter or darker.

    Returns:
        image (3, h, w) in [0, 1], boxes (n, 4) xyxy (the objects' exact extents).
    """
    img = textured_background(g, h, w)
    n = int(torch.randint(1, 6, (1,), generator=g))
    yy, xx = torch.meshgrid(torch.arange(h, dtype=torch.float32) + 0.5, torch.arange(w, dtype=torch.float32) + 0.5, indexing="ij")
    boxes = []
    for _ in range(200):
        if len(boxes) == n:
            break
        s = (frac[0] + (frac[1] - frac[0]) * torch.rand(1, generator=g).item()) * min(h, w)
        aspect = 1.0 + 0.4 * torch.rand(1, generator=g).item()
        bw, bh = (s, s / aspect) if torch.rand(1, generator=g).item() < 0.5 else (s / aspect, s)
        cx = bw / 2 + 2 + (w - bw - 4) * torch.rand(1, generator=g).item()
        cy = bh / 2 + 2 + (h - bh - 4) * torch.rand(1, generator=g).item()
        box = (cx - bw / 2, cy - bh / 2, cx + bw / 2, cy + bh / 2)
        if not all(box[0] > b[2] + 3 or box[2] < b[0] - 3 or box[1] > b[3] + 3 or box[3] < b[1] - 3 for b in boxes):
            continue
        kind = int(torch.randint(0, 3, (1,), generator=g))
        u, v = (xx - cx) / (bw / 2), (yy - cy) / (bh / 2)
        if kind == 0:
            mask = u**2 + v**2 <= 1.0
        elif kind == 1:
            mask = (u.abs() <= 1.0) & (v.abs() <= 1.0)
        else:
            mask = u.abs() ** 4 + v.abs() ** 4 <= 1.0
        contrast = 0.25 + 0.55 * torch.rand(1, generator=g).item()
        colour = torch.rand(3, generator=g)
        colour = colour / colour.norm() * 0.9
        sign = 1.0 if torch.rand(1, generator=g).item() < 0.5 else -1.0
        target = (img[:, mask].mean(dim=1) + sign * contrast * colour).clamp(0.02, 0.98)
        img[:, mask] = target[:, None] + 0.04 * (torch.rand(3, int(mask.sum()), generator=g) - 0.5)
        boxes.append(box)
    return img.clamp(0, 1), torch.tensor(boxes, dtype=torch.float32)


@pytest.fixture(scope="module", autouse=True)
def _single_thread():
    with one_thread():
        yield


@pytest.fixture(scope="module")
def model():
    return avsm_torch.create_model("russell2014")


@pytest.fixture(scope="module")
def scenes(model):
    """60 scenes of 128x128, run through russell2014 in batches of 10 (the expensive part)."""
    g = torch.Generator().manual_seed(SEED)
    imgs, gts = zip(*[synthetic_scene(g) for _ in range(N_SCENES)])
    x = torch.stack(imgs)
    t0 = time.perf_counter()
    outs = []
    with torch.no_grad():
        for i in range(0, N_SCENES, BATCH):
            outs.append(model(x[i : i + BATCH]))
    print(f"\n[scenes] russell2014 on {N_SCENES} scenes of {SIDE}x{SIDE}: {time.perf_counter() - t0:.1f} s")
    return x, list(gts), outs


def _props(scenes, **kw):
    x, gts, outs = scenes
    p = ProtoObjectProposer(**kw)
    props = []
    for o in outs:
        props.extend(p(o, image_size=(SIDE, SIDE)))
    return props


def _side(b: torch.Tensor) -> torch.Tensor:
    return torch.sqrt((b[..., 2] - b[..., 0]) * (b[..., 3] - b[..., 1]))


def _pearson(a, b) -> float:
    a = torch.as_tensor(a, dtype=torch.float64)
    b = torch.as_tensor(b, dtype=torch.float64)
    a, b = a - a.mean(), b - b.mean()
    return float((a * b).sum() / (a.norm() * b.norm()))


# -- recall and scale on synthetic scenes ---------------------------------------------------------


def test_recall_on_synthetic_scenes(scenes):
    _, gts, _ = scenes
    props = _props(scenes, max_proposals=20)
    n_obj = sum(len(g) for g in gts)
    hits = {1: 0, 5: 0, 20: 0}
    best = []
    for pr, gt in zip(props, gts):
        assert pr["boxes"].shape[0] <= 20
        assert bool((pr["scores"][1:] <= pr["scores"][:-1]).all()), "scores are not sorted"
        iou = box_iou(gt, pr["boxes"]) if len(pr["boxes"]) else torch.zeros(len(gt), 1)
        for k in hits:
            hits[k] += int((iou[:, :k].max(dim=1).values >= 0.5).sum())
        best.extend(iou.max(dim=1).values.tolist())
    rec = {k: v / n_obj for k, v in hits.items()}
    n_prop = sum(len(p["boxes"]) for p in props) / len(props)
    print(
        f"\n[recall] {len(gts)} scenes, {n_obj} objects, {n_prop:.1f} proposals/image: "
        f"recall@1 {rec[1]:.3f}  recall@5 {rec[5]:.3f}  recall@20 {rec[20]:.3f} (IoU >= 0.5); "
        f"mean best IoU {sum(best) / len(best):.3f}; recall@1 can reach at most {len(gts) / n_obj:.3f} "
        f"(one box per scene)"
    )
    assert rec[20] >= 0.9
    assert rec[1] <= rec[5] <= rec[20]


def test_scale_tracks_object_size(scenes):
    _, gts, _ = scenes
    props = _props(scenes, max_proposals=20)
    obj_side, box_side, radius = [], [], []
    for pr, gt in zip(props, gts):
        if len(pr["boxes"]) == 0:
            continue
        iou = box_iou(gt, pr["boxes"])
        v, j = iou.max(dim=1)
        for i in range(len(gt)):
            if v[i] >= 0.5:
                obj_side.append(float(_side(gt[i])))
                box_side.append(float(_side(pr["boxes"][j[i]])))
                radius.append(float(pr["scale"][j[i]]))
    r_box = _pearson(box_side, obj_side)
    r_scale = _pearson(radius, obj_side)
    ratio = torch.tensor(radius) / (0.5 * torch.tensor(obj_side))
    print(
        f"\n[scale] {len(obj_side)} matched objects, sides {min(obj_side):.1f}-{max(obj_side):.1f} px: "
        f"Pearson(box side, object side) {r_box:.3f}, Pearson(scale, object side) {r_scale:.3f}, "
        f"median scale / (side/2) {float(ratio.median()):.2f}"
    )
    assert r_box >= 0.8 and r_scale >= 0.8
    assert 0.8 <= float(ratio.median()) <= 1.25  # the calibrated radius is the half side


def test_options_change_the_output_as_documented(scenes):
    props5 = _props(scenes, max_proposals=5)
    assert all(len(p["boxes"]) <= 5 for p in props5)
    big = _props(scenes, max_proposals=20, min_size=30.0)
    for p in big:
        wh = p["boxes"][:, 2:] - p["boxes"][:, :2]
        assert bool((wh >= 30.0).all())
    for p in _props(scenes, max_proposals=50, iou_threshold=0.3):
        iou = box_iou(p["boxes"], p["boxes"]).fill_diagonal_(0)
        assert (float(iou.max()) if iou.numel() else 0.0) <= 0.3 + 1e-6
    more = _props(scenes, max_proposals=200, thresholds=(0.75, 0.5))
    fewer = _props(scenes, max_proposals=200)
    n_more = sum(int((p["source"] == 1).sum()) for p in more)
    n_fewer = sum(int((p["source"] == 1).sum()) for p in fewer)
    assert n_more > n_fewer > 0


def test_scriptable_core_matches_eager(scenes):
    _, _, outs = scenes
    p = ProtoObjectProposer(max_proposals=20)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        sp = torch.jit.script(p)
    o = outs[0]
    a = p(o, image_size=(SIDE, SIDE))
    b = sp.propose(o.saliency, o.grouping, [SIDE, SIDE])
    for x, y in zip(a, b):
        for key in ("boxes", "scores", "scale", "source", "wrapped"):
            torch.testing.assert_close(x[key], y[key])
    # float64 maps: the same proposals (in float64)
    c = p.propose(o.saliency.double(), [g.double() for g in o.grouping], [SIDE, SIDE])
    for x, y in zip(a, c):
        assert y["boxes"].dtype == torch.float64
        torch.testing.assert_close(y["boxes"], x["boxes"].double(), atol=1e-3, rtol=0)


# -- exact geometry on analytic pyramids ---------------------------------------------------------


def _blob(h, w, cy, cx, sigma, period=None):
    """Gaussian of pixel-centre coordinates (cx, cy) on an h x w grid (columns periodic if period)."""
    yy = torch.arange(h, dtype=torch.float64).view(-1, 1) + 0.5
    xx = torch.arange(w, dtype=torch.float64).view(1, -1) + 0.5
    dx = xx - cx
    if period is not None:
        dx = torch.remainder(dx + period / 2, period) - period / 2
    return torch.exp(-((yy - cy) ** 2 + dx**2) / (2 * sigma**2))


def analytic_outputs(h, w, cy, cx, amp, sigma=1.2, wrap=False):
    """A grouping pyramid with one Gaussian blob per level, at the input-pixel centre (cx, cy).

    Level k (0-based) holds 1 + amp[k]·blob, the blob centred at (c·f^k) (the exact scale-form
    mapping of coordinates) with ``sigma`` level pixels. The saliency map is the level-8 blob.
    With ``wrap`` the columns are periodic with the panorama's period, w·f^k cells of level k.
    """
    sizes = pyramid_sizes(h, w)
    grouping = []
    for k, (hk, wk) in enumerate(sizes):
        s = F07**k
        per = w * s if wrap else None
        grouping.append((1.0 + amp[k] * _blob(hk, wk, cy * s, cx * s, sigma, per)).view(1, 1, hk, wk))
    h8, w8 = sizes[7]
    s8 = F07**7
    sal = _blob(h8, w8, cy * s8, cx * s8, 2.0, w * s8 if wrap else None).view(1, 1, h8, w8)
    return sal, grouping


@pytest.mark.parametrize("j_star", [2, 3, 4, 5])
def test_analytic_pyramid_gives_centre_and_scale(j_star):
    h, w, cy, cx = 240, 320, 101.3, 187.6
    amp = [1.0] * 10
    amp[j_star] = 40.0
    amp[j_star - 1] = amp[j_star + 1] = 12.0  # symmetric about j_star: the parabola vertex is j_star
    sal, grp = analytic_outputs(h, w, cy, cx, amp)
    p = ProtoObjectProposer(max_proposals=5, thresholds=())
    out = p.propose(sal, grp, [h, w])[0]
    top = out["boxes"][0]
    centre = 0.5 * (top[:2] + top[2:])
    r_expected = 2.0 * 2.0 / F07**j_star
    print(f"\n[analytic] level {j_star + 1}: centre {centre.tolist()} (truth {cx}, {cy}), radius {float(out['scale'][0]):.3f} (truth {r_expected:.3f})")
    torch.testing.assert_close(centre, torch.tensor([cx, cy], dtype=centre.dtype), atol=0.05 / F07**j_star, rtol=0)
    # the blob's mean raises the mean of small levels a little: the vertex stays within 0.1 level
    assert abs(math.log(float(out["scale"][0]) / r_expected) / math.log(1 / F07)) < 0.1
    assert float(top[2] - top[0]) == pytest.approx(2 * float(out["scale"][0]), rel=1e-6)


def test_region_box_is_the_bilinear_isocontour():
    # a Gaussian saliency map of sigma = 3 cells: the 0.75 level set has radius sigma·sqrt(2 ln 4/3)
    h, w = 256, 384
    sizes = pyramid_sizes(h, w)
    h8, w8 = sizes[7]
    c8x, c8y, sig = 16.2, 9.7, 3.0
    sal = _blob(h8, w8, c8y, c8x, sig).view(1, 1, h8, w8)
    p = ProtoObjectProposer(thresholds=(0.75, 0.5))
    out = p.propose(sal, [], [h, w])[0]
    assert bool((out["source"] == 1).all()) and out["boxes"].shape[0] == 2
    pix = F07 ** (-7)
    for t in (0.75, 0.5):
        r = sig * math.sqrt(2 * math.log(1 / t))
        truth = torch.tensor([c8x - r, c8y - r, c8x + r, c8y + r], dtype=torch.float64) * pix
        d = (out["boxes"] - truth).abs().max(dim=1).values
        print(f"\n[region] threshold {t}: box error {float(d.min()) / pix:.3f} cells")
        assert float(d.min()) < 0.15 * pix  # linear interpolation of a Gaussian between cell centres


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


# -- panoramas ----------------------------------------------------------------------------------


def test_panorama_box_across_the_seam():
    h, w, cy, cx = 128, 256, 60.0, 1.5  # the object's centre sits 1.5 px right of the seam
    amp = [1.0] * 10
    amp[3], amp[2], amp[4] = 40.0, 12.0, 12.0
    sal, grp = analytic_outputs(h, w, cy, cx, amp, wrap=True)
    r = 2.0 * 2.0 / F07**3
    pw = ProtoObjectProposer(wrap=True, max_proposals=5).propose(sal, grp, [h, w])[0]
    top = pw["boxes"][0]
    assert bool(pw["wrapped"][0])
    # reported unwrapped: x1 in [0, W), x2 > W, width 2r
    assert 0.0 <= float(top[0]) < w and float(top[2]) > w
    assert float(top[0]) == pytest.approx(w + cx - r, abs=0.3)
    assert float(top[2] - top[0]) == pytest.approx(2 * float(pw["scale"][0]), rel=1e-6)
    # the seam-aware NMS keeps one box for the object, although peaks exist on both sides
    shifted = pw["boxes"].clone()
    near = box_iou(top[None], shifted) + box_iou((top - torch.tensor([w, 0.0, w, 0.0], dtype=top.dtype))[None], shifted)
    assert int((near[0] > 0.5).sum()) == 1
    parts, idx = split_wrapped_boxes(pw["boxes"], float(w))
    assert idx.tolist()[:2] == [0, 0]
    torch.testing.assert_close(parts[0], torch.stack([top[0], top[1], top.new_tensor(float(w)), top[3]]))
    torch.testing.assert_close(parts[1], torch.stack([top.new_tensor(0.0), top[1], top[2] - w, top[3]]))
    assert bool((parts[:, 2] <= w).all()) and bool((parts[:, 0] >= 0).all())
    # without wrap the same maps give boxes clipped at the image border, never wrapped
    pn = ProtoObjectProposer(max_proposals=5).propose(sal, grp, [h, w])[0]
    assert not bool(pn["wrapped"].any())
    assert bool((pn["boxes"][:, 0] >= 0).all()) and bool((pn["boxes"][:, 2] <= w).all())


def test_panorama_region_across_the_seam():
    h, w = 128, 256
    h8, w8 = pyramid_sizes(h, w)[7]
    sal = _blob(h8, w8, 7.0, 0.3, 2.5, period=w * F07**7).view(1, 1, h8, w8)  # one region split by the seam
    pw = ProtoObjectProposer(wrap=True).propose(sal, [], [h, w])[0]
    pn = ProtoObjectProposer().propose(sal, [], [h, w])[0]
    assert pw["boxes"].shape[0] == 1 and bool(pw["wrapped"][0])
    assert pn["boxes"].shape[0] == 2  # two pieces when the columns are not circular
    # the wrapped box covers both pieces: its width equals the sum of theirs
    widths = pn["boxes"][:, 2] - pn["boxes"][:, 0]
    assert float(pw["boxes"][0, 2] - pw["boxes"][0, 0]) == pytest.approx(float(widths.sum()), rel=0.02)


# -- bad input ----------------------------------------------------------------------------------


def test_image_size_must_match_the_maps(scenes):
    _, _, outs = scenes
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
    with pytest.raises(ValueError, match="thresholds"):
        ProtoObjectProposer(thresholds=(1.5,))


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
