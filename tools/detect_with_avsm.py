"""Faster R-CNN with the AVSM proposal stage: trained on generated scenes against its own RPN, or
run on an image or a video frame, drawing proposals and detections.

    python tools/detect_with_avsm.py                                      # train twice, print mAP@0.5
    python tools/detect_with_avsm.py --demo -o demo.png                   # a synthetic scene
    python tools/detect_with_avsm.py photo.jpg -o out.png
    python tools/detect_with_avsm.py clip.mp4 --time 2.5 -o out.png       # the frame shown at 2.5 s
    python tools/detect_with_avsm.py photo.jpg --weights frcnn_coco.pth   # a local state_dict

Without an input, the tool trains torchvision's ``fasterrcnn_mobilenet_v3_large_fpn(weights=None,
weights_backbone=None)`` twice on the same generated scenes (:mod:`avsm_torch.synthetic.proposal_scenes`,
one class "object"), for the same number of steps with the same seed and schedule: once with
``AVSMProposalStage(russell2014)`` as its ``rpn`` (the detector then learns its backbone and ROI
heads only; its proposals come from the saliency model) and once with its own RPN, then prints
mAP@0.5 of both on held-out scenes. The AVSM stage has no parameters and is deterministic, so
the tool keeps its boxes per training image (the model runs once per scene, not once per step).

Nothing is downloaded: the detector is built with ``weights=None, weights_backbone=None``. Without
``--weights`` its heads are untrained, so the detections only show the mechanics (every proposal
becomes a scored, class-labelled box); the proposals themselves come from the saliency model and
are meaningful either way. With a local torchvision Faster R-CNN state_dict (e.g. the COCO one,
``--num-classes 91``) the detections are real.

The PNG has two panels: left, the image with the proposals (cyan, the rank of the first ten
written next to them) and the detections (orange, ``class:score``); right, the rescaled saliency
map drawn with the pyramid's exact geometry (a level-8 cell spans 1/0.7071^7 = 11.31 input pixels
from the top-left corner, so the coarse grid overhangs the image's right and bottom edges) and the
proposals again.
"""
from __future__ import annotations

import argparse
import math
import sys
import time
from pathlib import Path
from typing import Dict, List, Tuple

import cv2
import numpy as np
import torch
import torch.nn.functional as F

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import avsm_torch  # noqa: E402
from avsm_torch.io import VideoReader, read_frame_rgb, save_image_atomic  # noqa: E402
from avsm_torch.ops.normalization import lin_rescale  # noqa: E402
from avsm_torch.proposals import AVSMProposalStage, ProtoObjectProposer  # noqa: E402
from avsm_torch.proto.pyramid import HALF_OCTAVE  # noqa: E402
from avsm_torch.viz import heatmap  # noqa: E402

PROPOSAL_RGB = (0, 220, 255)
DETECTION_RGB = (255, 140, 0)


def demo_scene(h: int = 288, w: int = 384, seed: int = 3) -> np.ndarray:
    """A textured background with a few objects of different size, colour and contrast (uint8 RGB)."""
    rng = np.random.default_rng(seed)
    y, x = np.mgrid[0:h, 0:w].astype(np.float32)
    low = cv2.resize(rng.random((h // 24 + 2, w // 24 + 2, 3)).astype(np.float32), (w, h), interpolation=cv2.INTER_LINEAR)
    img = 0.45 + 0.12 * (low - 0.5) + 0.05 * (rng.random((h, w, 3)) - 0.5) + 0.03 * np.sin(x / 3.1 + y / 5.7)[..., None]
    objects = [  # (cx, cy, half width, half height, kind, rgb offset)
        (80, 70, 30, 24, "ellipse", (0.35, -0.15, -0.2)),
        (290, 90, 18, 18, "rect", (-0.3, -0.3, 0.25)),
        (190, 200, 42, 34, "superellipse", (-0.2, 0.3, -0.1)),
        (320, 225, 12, 15, "ellipse", (0.4, 0.4, 0.4)),
        (70, 220, 22, 16, "rect", (0.0, -0.25, 0.3)),
    ]
    sx, sy = w / 384.0, h / 288.0  # the layout is drawn for 384 x 288 and scaled to (h, w)
    for cx, cy, a, b, kind, col in objects:
        u, v = (x - cx * sx) / (a * sx), (y - cy * sy) / (b * sy)
        if kind == "ellipse":
            m = u**2 + v**2 <= 1
        elif kind == "rect":
            m = (np.abs(u) <= 1) & (np.abs(v) <= 1)
        else:
            m = np.abs(u) ** 4 + np.abs(v) ** 4 <= 1
        img[m] = np.clip(img[m].mean(axis=0) + np.asarray(col, np.float32), 0.03, 0.97)
    return (np.clip(img, 0, 1) * 255 + 0.5).astype(np.uint8)


# -- training comparison ------------------------------------------------------------------------


class MemoStage(torch.nn.Module):
    """An ``rpn`` that returns a deterministic proposal stage's boxes, computed once per distinct image."""

    def __init__(self, stage: AVSMProposalStage) -> None:
        super().__init__()
        self.stage = stage
        self.memo: Dict[Tuple[int, int, int], torch.Tensor] = {}

    def forward(self, images, features, targets=None):
        out = []
        for i, (h, w) in enumerate(images.image_sizes):
            x = images.tensors[i : i + 1, :, :h, :w]
            key = (h, w, hash(x.numpy().tobytes()))
            if key not in self.memo:
                from torchvision.models.detection.image_list import ImageList

                self.memo[key] = self.stage(ImageList(x.contiguous(), [(h, w)]), {})[0][0]
            out.append(self.memo[key])
        return out, {}


def scenes(setting, seeds) -> List[Tuple[torch.Tensor, torch.Tensor]]:
    """(image (3, H, W) float in [0, 1], boxes (n, 4)) of generated scenes."""
    from avsm_torch.synthetic.proposal_scenes import make_scene

    out = []
    for s in seeds:
        img, boxes = make_scene(setting, s)
        out.append((torch.from_numpy(img).permute(2, 0, 1).float() / 255.0, torch.from_numpy(boxes).float()))
    return out


def average_precision(dets: List[Dict[str, torch.Tensor]], gts: List[torch.Tensor], iou: float = 0.5) -> float:
    """VOC-style AP (all-point interpolation) of one class at an IoU threshold."""
    from torchvision.ops import box_iou

    records = []  # (score, true positive)
    n_gt = sum(len(g) for g in gts)
    for d, g in zip(dets, gts):
        order = torch.argsort(d["scores"], descending=True)
        boxes, scores = d["boxes"][order], d["scores"][order]
        taken = torch.zeros(len(g), dtype=torch.bool)
        ov = box_iou(boxes, g) if len(g) and len(boxes) else torch.zeros(len(boxes), len(g))
        for j in range(len(boxes)):
            tp = False
            if len(g):
                o = ov[j].clone()
                o[taken] = -1.0
                k = int(o.argmax())
                if float(o[k]) >= iou:
                    taken[k] = True
                    tp = True
            records.append((float(scores[j]), tp))
    if n_gt == 0 or not records:
        return 0.0
    records.sort(key=lambda r: -r[0])
    tp = np.cumsum([r[1] for r in records])
    fp = np.cumsum([not r[1] for r in records])
    rec = tp / n_gt
    prec = tp / np.maximum(tp + fp, 1)
    mrec = np.concatenate([[0.0], rec, [1.0]])
    mpre = np.concatenate([[0.0], prec, [0.0]])
    for i in range(len(mpre) - 2, -1, -1):
        mpre[i] = max(mpre[i], mpre[i + 1])
    idx = np.nonzero(mrec[1:] != mrec[:-1])[0]
    return float(np.sum((mrec[idx + 1] - mrec[idx]) * mpre[idx + 1]))


def train_and_evaluate(use_avsm: bool, train, test, steps: int, batch: int, size: Tuple[int, int], model, seed: int = 0) -> Tuple[float, float]:
    """Train one detector for ``steps`` steps; (mAP@0.5 on ``test``, seconds)."""
    from torchvision.models.detection import fasterrcnn_mobilenet_v3_large_fpn

    torch.manual_seed(seed)
    det = fasterrcnn_mobilenet_v3_large_fpn(weights=None, weights_backbone=None, num_classes=2,
                                            min_size=min(size), max_size=max(size))
    if use_avsm:
        stage = AVSMProposalStage(model, max_proposals=100, image_mean=tuple(det.transform.image_mean),
                                  image_std=tuple(det.transform.image_std))
        det.rpn = MemoStage(stage)
    params = [p for p in det.parameters() if p.requires_grad]
    opt = torch.optim.SGD(params, lr=0.02, momentum=0.9, weight_decay=1e-4)
    sched = torch.optim.lr_scheduler.OneCycleLR(opt, max_lr=0.02, total_steps=steps, pct_start=0.1)
    g = torch.Generator().manual_seed(seed)
    t0 = time.perf_counter()
    det.train()
    for step in range(steps):
        idx = torch.randint(0, len(train), (batch,), generator=g).tolist()
        imgs = [train[i][0] for i in idx]
        targets = [{"boxes": train[i][1], "labels": torch.ones(len(train[i][1]), dtype=torch.int64)} for i in idx]
        losses = det(imgs, targets)
        loss = sum(losses.values())
        opt.zero_grad()
        loss.backward()
        opt.step()
        sched.step()
        if (step + 1) % 50 == 0:
            print(f"  [{'avsm' if use_avsm else 'rpn '}] step {step + 1}/{steps}: loss {float(loss.detach()):.3f} "
                  f"({time.perf_counter() - t0:.0f} s)", flush=True)
    det.eval()
    det.roi_heads.score_thresh = 0.0
    dets = []
    with torch.no_grad():
        for x, _ in test:
            dets.append(det([x])[0])
    return average_precision(dets, [b for _, b in test]), time.perf_counter() - t0


def compare(args) -> int:
    """The training comparison: mAP@0.5 with the AVSM stage and with the detector's own RPN."""
    from avsm_torch.synthetic.proposal_scenes import SETTINGS

    setting = SETTINGS[args.setting].at((args.train_size[0], args.train_size[1]))
    train = scenes(setting, range(50000, 50000 + args.train_scenes))
    test = scenes(setting, range(60000, 60000 + args.test_scenes))
    n_obj = sum(len(b) for _, b in test)
    print(f"training comparison: fasterrcnn_mobilenet_v3_large_fpn(weights=None, weights_backbone=None), one class, "
          f"{setting.name} scenes; {args.train_scenes} training scenes, {args.test_scenes} held-out scenes "
          f"({n_obj} objects); {args.steps} steps of batch {args.batch}, same seed and schedule", flush=True)
    model = avsm_torch.create_model(args.model)
    res = {}
    for use_avsm in (True, False):
        ap, sec = train_and_evaluate(use_avsm, train, test, args.steps, args.batch, tuple(args.train_size), model)
        res[use_avsm] = ap
        print(f"  {'AVSMProposalStage rpn' if use_avsm else 'own RPN':<22} mAP@0.5 {ap:.3f}  ({sec:.0f} s)", flush=True)
    print(f"mAP@0.5 after {args.steps} steps: AVSMProposalStage {res[True]:.3f}, own RPN {res[False]:.3f}")
    return 0


def load_input(path: str, t: float) -> Tuple[np.ndarray, str]:
    """(H, W, 3) uint8 RGB from an image, or the frame of a video shown at time ``t`` seconds."""
    if cv2.haveImageReader(path):
        return read_frame_rgb(path), Path(path).name
    for _, tk, frame in VideoReader(path, rate=10.0, start=t):
        return frame, f"{Path(path).name} @ {tk:.2f} s"
    raise ValueError(f"input: no frame at {t} s in '{path}'")


def build_detector(arch: str, num_classes: int, min_size: int, max_size: int, weights: str | None):
    from torchvision.models.detection import fasterrcnn_mobilenet_v3_large_fpn, fasterrcnn_resnet50_fpn

    build = {"mobilenet": fasterrcnn_mobilenet_v3_large_fpn, "resnet50": fasterrcnn_resnet50_fpn}[arch]
    det = build(weights=None, weights_backbone=None, num_classes=num_classes, min_size=min_size, max_size=max_size)
    if weights:
        state = torch.load(weights, map_location="cpu", weights_only=True)
        if isinstance(state, dict) and "model" in state and isinstance(state["model"], dict):
            state = state["model"]
        missing, unexpected = det.load_state_dict(state, strict=False)
        # the RPN's weights have nowhere to go: the AVSM stage replaces it
        missing = [k for k in missing if not k.startswith("rpn.")]
        unexpected = [k for k in unexpected if not k.startswith("rpn.")]
        if missing or unexpected:
            raise ValueError(f"--weights: the state_dict does not fit {arch} with {num_classes} classes "
                             f"(missing {missing[:4]}..., unexpected {unexpected[:4]}...)")
    return det


def exact_upsample(m: torch.Tensor, size: Tuple[int, int], level: int, factor: float = HALF_OCTAVE, zoom: int = 1) -> np.ndarray:
    """A level-``level`` map (h, w) on the (``zoom``-times enlarged) input grid.

    Input pixel centre x (continuous, pixel centres at i + 0.5) samples the map at u = x · f^(level-1):
    the pyramid's scale-form coordinate mapping (ALGORITHM.md §2.2).
    """
    h, w = m.shape[-2:]
    s = factor ** (level - 1) / zoom
    ys = (torch.arange(size[0], dtype=torch.float64) + 0.5) * s
    xs = (torch.arange(size[1], dtype=torch.float64) + 0.5) * s
    gy = ys / h * 2 - 1  # grid_sample, align_corners=False: -1 and 1 are the map's outer edges
    gx = xs / w * 2 - 1
    grid = torch.stack(torch.meshgrid(gy, gx, indexing="ij")[::-1], dim=-1)[None]
    return F.grid_sample(m.double().view(1, 1, h, w), grid, mode="bilinear", padding_mode="border", align_corners=False)[0, 0].numpy()


def draw_boxes(img: np.ndarray, boxes: np.ndarray, rgb, labels: List[str] | None = None, thick: int = 1) -> None:
    for i, b in enumerate(boxes):
        x1, y1, x2, y2 = (int(round(v)) for v in b)
        cv2.rectangle(img, (x1, y1), (x2, y2), rgb, thick, cv2.LINE_AA)
        if labels is not None and i < len(labels) and labels[i]:
            cv2.putText(img, labels[i], (x1 + 2, max(y1 - 4, 12)), cv2.FONT_HERSHEY_SIMPLEX, 0.45, rgb, 1, cv2.LINE_AA)


def run_detector(det, frame: np.ndarray, model) -> Dict[str, object]:
    captured: Dict[str, object] = {}

    def hook(mod, inp, out):
        captured["sizes"] = inp[0].image_sizes
        captured["proposals"] = out[0]

    handle = det.rpn.register_forward_hook(hook)
    x = torch.from_numpy(frame).permute(2, 0, 1).float() / 255.0
    t0 = time.perf_counter()
    with torch.no_grad():
        dets = det([x])[0]
    elapsed = time.perf_counter() - t0
    handle.remove()
    h, w = captured["sizes"][0]
    H, W = frame.shape[:2]
    props = captured["proposals"][0] * torch.tensor([W / w, H / h, W / w, H / h])  # back to the frame
    # the saliency map the stage saw (the transformed image, un-normalised by the stage)
    xt = det.transform.resize(det.transform.normalize(x.clone()), None)[0]
    xt = xt * torch.tensor(det.transform.image_std).view(3, 1, 1) + torch.tensor(det.transform.image_mean).view(3, 1, 1)
    with torch.no_grad():
        out = model(xt[None])
    return {"detections": dets, "proposals": props, "size": (h, w), "saliency": out.saliency[0, 0], "seconds": elapsed}


def render(frame: np.ndarray, res: Dict[str, object], title: str, max_det: int, score_thr: float, trained: bool) -> np.ndarray:
    H, W = frame.shape[:2]
    z = 2 if W < 640 else 1  # small inputs are drawn enlarged so that the labels stay legible
    props = res["proposals"].numpy() * z
    dets = res["detections"]
    keep = dets["scores"] >= score_thr
    dboxes = dets["boxes"][keep][:max_det].numpy() * z
    dlabels = [f"{int(c)}:{float(s):.2f}" for c, s in zip(dets["labels"][keep][:max_det], dets["scores"][keep][:max_det])]
    left = cv2.resize(frame, (W * z, H * z), interpolation=cv2.INTER_CUBIC)
    draw_boxes(left, props, PROPOSAL_RGB, [str(i + 1) if i < 10 else "" for i in range(len(props))])
    draw_boxes(left, dboxes, DETECTION_RGB, dlabels, thick=2)
    sal = lin_rescale(res["saliency"]).numpy()
    right = heatmap(exact_upsample(torch.from_numpy(sal), (H * z, W * z), 8, zoom=z))
    draw_boxes(right, props, PROPOSAL_RGB)
    img = np.concatenate([left, np.full((H * z, 6, 3), 255, np.uint8), right], axis=1)
    h, w = res["size"]
    lines = [
        f"{title}: {len(props)} AVSM proposals (cyan), {len(dboxes)} detections (orange); detector input {w}x{h}; {res['seconds']:.1f} s",
        "right: rescaled saliency (level 8, exact pyramid geometry) with the proposals",
    ]
    if not trained:
        lines.append("untrained detector heads (no --weights): the detections show the mechanics only")
    scale = 0.48 if z == 2 else 0.4
    bar = np.full((8 + 16 * len(lines), img.shape[1], 3), 30, np.uint8)
    for i, text in enumerate(lines):
        cv2.putText(bar, text, (6, 17 + 16 * i), cv2.FONT_HERSHEY_SIMPLEX, scale, (235, 235, 235), 1, cv2.LINE_AA)
    return np.concatenate([bar, img], axis=0)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("input", nargs="?", help="an image or a video file")
    ap.add_argument("--demo", action="store_true", help="synthesize a scene instead of reading a file")
    ap.add_argument("--time", type=float, default=0.0, help="video: the frame shown at this time in seconds (0)")
    ap.add_argument("-o", "--output", default="detect_with_avsm.png", help="output PNG (detect_with_avsm.png)")
    ap.add_argument("--model", default="russell2014", help="zoo model for the proposals (russell2014)")
    ap.add_argument("--arch", choices=("mobilenet", "resnet50"), default="mobilenet", help="Faster R-CNN backbone")
    ap.add_argument("--weights", default=None, help="a local torchvision Faster R-CNN state_dict (optional)")
    ap.add_argument("--num-classes", type=int, default=91, help="classes incl. background (91: COCO layout)")
    ap.add_argument("--min-size", type=int, default=288, help="detector transform min_size (288)")
    ap.add_argument("--max-size", type=int, default=512, help="detector transform max_size (512)")
    ap.add_argument("--max-proposals", type=int, default=50, help="AVSM proposals per image (50)")
    ap.add_argument("--max-detections", type=int, default=8, help="detections drawn (8)")
    ap.add_argument("--score-threshold", type=float, default=0.0, help="detections below are not drawn (0)")
    ap.add_argument("--threads", type=int, default=2, help="torch CPU threads (2)")
    ap.add_argument("--steps", type=int, default=200, help="training comparison: steps per detector (200)")
    ap.add_argument("--batch", type=int, default=2, help="training comparison: images per step (2)")
    ap.add_argument("--train-scenes", type=int, default=40, help="training comparison: training scenes (40)")
    ap.add_argument("--test-scenes", type=int, default=20, help="training comparison: held-out scenes (20)")
    ap.add_argument("--train-size", type=int, nargs=2, default=(144, 192), metavar=("H", "W"),
                    help="training comparison: scene size (144 192)")
    ap.add_argument("--setting", default="cluttered", help="training comparison: scene setting (cluttered)")
    args = ap.parse_args(argv)
    if args.demo and args.input is not None:
        ap.error("give an input file or --demo (not both)")
    torch.set_num_threads(args.threads)
    if not args.demo and args.input is None:
        return compare(args)
    torch.manual_seed(0)
    try:
        frame, title = (demo_scene(), "demo scene") if args.demo else load_input(args.input, args.time)
    except (FileNotFoundError, ValueError) as exc:
        ap.error(str(exc))
    model = avsm_torch.create_model(args.model)
    det = build_detector(args.arch, args.num_classes, args.min_size, args.max_size, args.weights)
    AVSMProposalStage.attach(det, model, max_proposals=args.max_proposals)
    if not args.weights:
        det.roi_heads.score_thresh = 0.0  # untrained heads score every class about 1/num_classes
    det.eval()
    res = run_detector(det, frame, model)
    img = render(frame, res, title, args.max_detections, args.score_threshold, bool(args.weights))
    save_image_atomic(args.output, img)
    props = res["proposals"]
    print(f"{title}: {frame.shape[1]}x{frame.shape[0]}, detector input {res['size'][1]}x{res['size'][0]}, "
          f"{len(props)} proposals, {len(res['detections']['boxes'])} detections, {res['seconds']:.1f} s -> {args.output}")
    for i, b in enumerate(props[:10].tolist()):
        print(f"  proposal {i + 1}: [{b[0]:.0f}, {b[1]:.0f}, {b[2]:.0f}, {b[3]:.0f}]")
    return 0


if __name__ == "__main__":
    sys.exit(main())
