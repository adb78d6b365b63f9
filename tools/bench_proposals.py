"""Proposal benchmark: ProtoObjectProposer beside Selective Search and random boxes on generated scenes.

    python tools/bench.py proposals                         # every setting, the reporting seeds
    python tools/bench_proposals.py --settings cluttered --scenes 30 --cache .bench_cache
    python tools/bench_proposals.py --settings cluttered --scenes 80 --cache .bench_cache --tuning

The scenes are :mod:`avsm_torch.synthetic.proposal_scenes` (settings plain, textured, cluttered at
240x320, 480x640 and 512x1024, and a 256x512 equirectangular panorama with objects across the
seam). Reporting seeds are 0, 1, ...; the proposer's defaults were tuned on seeds from
``TUNING_SEED0`` = 10000 on (``--tuning``), which this benchmark never reports by default.

Per setting and method it prints recall@{1, 5, 10, 20, 50, 100} at IoU >= 0.5 (objects with a
proposal among the first k), the average recall over IoU 0.5:0.95 (AR, first 100 proposals), the
average best overlap (ABO, first 100), proposals per image and the time per image. Panorama
overlaps are measured across the seam (boxes shifted by 0 and ±W). Methods:

- ``avsm``: ``ProtoObjectProposer.for_model(russell2014)`` (the YAML's ``proposals:`` section),
  100 proposals; its time is also given as a share of the model's forward (target <= 5 %);
- ``selective search``: OpenCV's ``cv2.ximgproc.segmentation`` Selective Search, fast mode, in
  its own order, first 100 boxes. It needs ``opencv-contrib-python-headless`` *instead of*
  ``opencv-python-headless`` (the same ``cv2`` with the contrib modules; never both in one
  environment). Without the contrib modules the column is skipped with a message;
- ``random``: 100 boxes per image, uniform positions, sizes drawn from the ground-truth boxes of
  the setting's tuning scenes (the same size distribution as the objects), random order.

``--cache DIR`` (or the environment variable ``AVSM_BENCH_CACHE``, e.g. through ``tools/bench.py``)
keeps the model's outputs per (setting, seed) so that reruns skip the forward; the forward is
then timed on the setting's first scene only.
"""
from __future__ import annotations

import argparse
import os
import statistics
import sys
import time
from pathlib import Path
from typing import Dict, List, Optional, Tuple

import numpy as np
import torch

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import avsm_torch  # noqa: E402
from avsm_torch.proposals import ProtoObjectProposer  # noqa: E402
from avsm_torch.synthetic.proposal_scenes import SETTINGS, box_iou_wrapped, make_scene  # noqa: E402

KS = (1, 5, 10, 20, 50, 100)
TUNING_SEED0 = 10000
REPORT_SEED0 = 0
#: Scenes per setting by default (the large frames cost seconds of forward each on a CPU).
DEFAULT_SCENES = {"cluttered": 24, "textured": 8, "plain": 6, "panorama": 6, "cluttered@480x640": 2, "cluttered@512x1024": 1}
DEFAULT_OTHER = 6


def selective_search():
    """OpenCV's Selective Search factory, or (None, reason) without the contrib modules."""
    import cv2

    seg = getattr(getattr(cv2, "ximgproc", None), "segmentation", None)
    if seg is None or not hasattr(seg, "createSelectiveSearchSegmentation"):
        return None, (f"cv2 {cv2.__version__} has no ximgproc.segmentation: install opencv-contrib-python-headless "
                      f"in place of opencv-python-headless (in a separate environment) for this column")
    return seg.createSelectiveSearchSegmentation, f"cv2 {cv2.__version__} with contrib (ximgproc)"


def run_selective_search(factory, img: np.ndarray, k: int = 100) -> np.ndarray:
    """First ``k`` Selective Search boxes (fast mode) of an RGB uint8 image, xyxy."""
    ss = factory()
    ss.setBaseImage(np.ascontiguousarray(img[..., ::-1]))
    ss.switchToSelectiveSearchFast()
    rects = ss.process()[:k].astype(np.float64)
    if len(rects) == 0:
        return np.zeros((0, 4))
    return np.stack([rects[:, 0], rects[:, 1], rects[:, 0] + rects[:, 2], rects[:, 1] + rects[:, 3]], axis=1)


def random_boxes(rng: np.random.Generator, sizes: np.ndarray, h: int, w: int, k: int = 100, wrap: bool = False) -> np.ndarray:
    """``k`` boxes with (width, height) drawn from ``sizes`` (n, 2), uniform positions inside the image."""
    wh = sizes[rng.integers(0, len(sizes), k)]
    bw = np.minimum(wh[:, 0], w)
    bh = np.minimum(wh[:, 1], h)
    x1 = rng.uniform(0, w, k) if wrap else rng.uniform(0, 1, k) * (w - bw)
    y1 = rng.uniform(0, 1, k) * (h - bh)
    return np.stack([x1, y1, x1 + bw, y1 + bh], axis=1)


def evaluate(props: List[np.ndarray], gts: List[np.ndarray], width: Optional[float]) -> Dict[str, float]:
    """Recall@k (IoU >= 0.5), AR over IoU 0.5:0.95 and ABO (first 100), proposals per image."""
    n = sum(len(g) for g in gts)
    hits = {k: 0 for k in KS}
    best: List[float] = []
    for p, g in zip(props, gts):
        if len(g) == 0:
            continue
        iou = box_iou_wrapped(g, p[:100], width) if len(p) else np.zeros((len(g), 1))
        for k in KS:
            hits[k] += int((iou[:, :k].max(axis=1) >= 0.5).sum())
        best.extend(iou.max(axis=1).tolist())
    b = np.asarray(best)
    out = {f"R@{k}": hits[k] / max(n, 1) for k in KS}
    out["AR"] = float(np.mean([(b >= t).mean() for t in np.arange(0.5, 0.951, 0.05)])) if len(b) else 0.0
    out["ABO"] = float(b.mean()) if len(b) else 0.0
    out["boxes/img"] = float(np.mean([min(len(p), 100) for p in props]))
    return out


def _outputs(model, setting, seeds, cache: Optional[Path]) -> Tuple[list, list, list, List[float]]:
    """Images, boxes, model outputs (saliency, grouping) and the forward times measured in this run."""
    imgs, gts, outs, times = [], [], [], []
    for seed in seeds:
        img, boxes = make_scene(setting, seed)
        path = cache / f"{setting.name.replace('@', '_')}_{seed}.pt" if cache is not None else None
        if path is not None and path.is_file():
            o = torch.load(path, weights_only=True)
        else:
            x = torch.from_numpy(img).permute(2, 0, 1)[None].float() / 255.0
            t0 = time.perf_counter()
            with torch.no_grad():
                out = model(x)
            times.append(time.perf_counter() - t0)
            o = {"saliency": out.saliency, "grouping": list(out.grouping)}
            if path is not None:
                torch.save(o, path)
        imgs.append(img)
        gts.append(boxes)
        outs.append(o)
    return imgs, gts, outs, times


def bench_setting(name: str, n_scenes: int, model, ss_factory, cache: Optional[Path], seed0: int = REPORT_SEED0) -> None:
    setting = SETTINGS[name]
    h, w = setting.size
    seeds = range(seed0, seed0 + n_scenes)
    imgs, gts, outs, fwd = _outputs(model, setting, seeds, cache)
    width = float(w) if setting.wrap else None
    n_obj = sum(len(g) for g in gts)
    print(f"\n-- {name}: {h}x{w}{' panorama' if setting.wrap else ''}, {len(imgs)} scenes (seeds {seeds.start}-{seeds.stop - 1}), {n_obj} objects")
    rows: List[Tuple[str, Dict[str, float], str]] = []
    proposer = ProtoObjectProposer.for_model(model, max_proposals=100, wrap=setting.wrap)
    props, t_prop = [], []
    for o in outs:
        proposer.propose(o["saliency"], o["grouping"], [h, w])  # warm
        t0 = time.perf_counter()
        r = proposer.propose(o["saliency"], o["grouping"], [h, w])[0]
        t_prop.append(time.perf_counter() - t0)
        props.append(r["boxes"].double().numpy())
    tp = statistics.median(t_prop)
    if not fwd:  # cached outputs: time one forward of this run
        x = torch.from_numpy(imgs[0]).permute(2, 0, 1)[None].float() / 255.0
        with torch.no_grad():
            t0 = time.perf_counter()
            model(x)
            fwd.append(time.perf_counter() - t0)
    tf = statistics.median(fwd)
    note = f"{1e3 * tp:.1f} ms = {100 * tp / tf:.2f} % of the forward ({1e3 * tf:.0f} ms; target <= 5 %)"
    rows.append(("avsm", evaluate(props, gts, width), note))
    if ss_factory is not None:
        ssp, t_ss = [], []
        for img in imgs:
            t0 = time.perf_counter()
            ssp.append(run_selective_search(ss_factory, img))
            t_ss.append(time.perf_counter() - t0)
        rows.append(("selective search", evaluate(ssp, gts, width), f"{1e3 * statistics.median(t_ss):.0f} ms"))
    # the random baseline's sizes: the ground truth of the tuning scenes
    sizes = np.concatenate([make_scene(setting, TUNING_SEED0 + i)[1] for i in range(20)])
    sizes = np.stack([sizes[:, 2] - sizes[:, 0], sizes[:, 3] - sizes[:, 1]], axis=1)
    rng = np.random.default_rng(0)
    rows.append(("random", evaluate([random_boxes(rng, sizes, h, w, 100, setting.wrap) for _ in imgs], gts, width), ""))
    cols = [f"R@{k}" for k in KS] + ["AR", "ABO", "boxes/img"]
    print("  " + f"{'method':<17}" + "".join(f"{c:>8}" for c in cols) + "  time/image")
    for label, res, note in rows:
        print("  " + f"{label:<17}" + "".join(f"{res[c]:>8.3f}" if c != "boxes/img" else f"{res[c]:>8.1f}" for c in cols) + f"  {note}")


def draw(path: str, setting_name: str = "cluttered", n: int = 6, top: int = 10, cache: Optional[str] = None) -> None:
    """A PNG of the first ``top`` proposals (cyan, rank 1 thickest) and the objects (white) on the
    first ``n`` reporting scenes of a setting, two per row, each with its rank labels."""
    import cv2

    setting = SETTINGS[setting_name]
    h, w = setting.size
    model = avsm_torch.create_model("russell2014")
    imgs, gts, outs, _ = _outputs(model, setting, range(REPORT_SEED0, REPORT_SEED0 + n), Path(cache) if cache else None)
    proposer = ProtoObjectProposer.for_model(model, max_proposals=top, wrap=setting.wrap)
    tiles = []
    for img, gt, o in zip(imgs, gts, outs):
        r = proposer.propose(o["saliency"], o["grouping"], [h, w])[0]
        t = cv2.resize(img, (2 * w, 2 * h), interpolation=cv2.INTER_NEAREST)
        for g in gt:
            cv2.rectangle(t, (int(2 * g[0]), int(2 * g[1])), (int(2 * g[2]), int(2 * g[3])), (255, 255, 255), 1)
        iou = box_iou_wrapped(gt, r["boxes"].double().numpy()) if len(r["boxes"]) and len(gt) else np.zeros((len(gt), 0))
        for i, b in enumerate(r["boxes"].tolist()):
            x1, y1, x2, y2 = (int(round(2 * v)) for v in b)
            hit = iou.shape[0] > 0 and float(iou[:, i].max()) >= 0.5
            col = (0, 255, 0) if hit else (0, 220, 255)
            cv2.rectangle(t, (x1, y1), (x2, y2), col, 2 if i == 0 else 1)
            cv2.putText(t, str(i + 1), (x1 + 3, y1 + 13), cv2.FONT_HERSHEY_SIMPLEX, 0.45, col, 1, cv2.LINE_AA)
        tiles.append(np.pad(t, ((3, 3), (3, 3), (0, 0)), constant_values=255))
    rows = [np.concatenate(tiles[i : i + 2], axis=1) for i in range(0, len(tiles), 2)]
    if len(rows) > 1 and rows[-1].shape != rows[0].shape:
        rows[-1] = np.pad(rows[-1], ((0, 0), (0, rows[0].shape[1] - rows[-1].shape[1]), (0, 0)), constant_values=255)
    cv2.imwrite(path, np.concatenate(rows, axis=0)[..., ::-1])
    print(f"drawing: top-{top} proposals on {n} {setting_name} scenes -> {path} (white: objects; green: a proposal "
          f"with IoU >= 0.5 to some object; cyan: the others; rank 1 drawn thick)")


def run(threads: int = 2, settings: Optional[List[str]] = None, scenes: Optional[int] = None, cache: Optional[str] = None,
        tuning: bool = False) -> None:
    torch.set_num_threads(threads)
    names = settings or list(SETTINGS)
    factory, why = selective_search()
    print(f"== proposals: ProtoObjectProposer (russell2014) vs Selective Search vs random boxes, {threads} threads "
          f"(load average {os.getloadavg()[0]:.1f}) ==")
    print(f"  selective search: {why if factory is not None else 'skipped: ' + why}")
    model = avsm_torch.create_model("russell2014")
    cache = cache or os.environ.get("AVSM_BENCH_CACHE") or None
    cdir = Path(cache) if cache else None
    if cdir is not None:
        cdir.mkdir(parents=True, exist_ok=True)
    for name in names:
        if name not in SETTINGS:
            raise ValueError(f"settings: unknown setting {name!r}; expected names from {sorted(SETTINGS)}")
        n = scenes if scenes is not None else DEFAULT_SCENES.get(name, DEFAULT_OTHER)
        bench_setting(name, n, model, factory, cdir, TUNING_SEED0 if tuning else REPORT_SEED0)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--settings", nargs="*", default=None, help=f"settings (default: all of {list(SETTINGS)})")
    ap.add_argument("--scenes", type=int, default=None, help="scenes per setting (default: 24 cluttered, 8 textured, 6 plain and panorama, 2 and 1 at the large sizes)")
    ap.add_argument("--cache", default=None, help="folder keeping the model outputs between runs")
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--tuning", action="store_true", help=f"the tuning scenes (seeds from {TUNING_SEED0}) instead of the reporting ones: choose settings here, never on the reporting seeds")
    ap.add_argument("--draw", default=None, metavar="PNG", help="instead: draw the top-10 proposals on six cluttered scenes")
    args = ap.parse_args(argv)
    torch.set_num_threads(args.threads)
    if args.draw:
        draw(args.draw, cache=args.cache)
        return 0
    run(args.threads, args.settings, args.scenes, args.cache, args.tuning)
    return 0


if __name__ == "__main__":
    sys.exit(main())
