"""``avsm demo``: the models on built-in synthetic input (no data files needed).

``avsm demo`` (the default) is the audio-visual demo: :func:`avsm_torch.av_demo.make_av_demo`
synthesizes a short 360° clip (a textured equirectangular room, a loudspeaker that switches on
and off, a silent moving ball, a humming moving drone) with a 64-microphone rigid-sphere
recording and its layout JSON into ``DIR/input/``, and the same code as
``avsm run VIDEO --audio mics64.wav --audio-format mics --array layout.json --save-maps
--proposals`` writes its outputs into ``DIR`` (default ``./avsm_out/demo``).

``avsm demo --image`` is the still-image demo: :func:`make_demo_scene` draws a textured, panorama-like (2:1, equirectangular-looking) room
with three distinct objects, each salient for a different reason:

- a bright **disk** on the left (intensity contrast),
- a saturated red **colour pop-out** square in the middle, among muted blobs (colour),
- a dark **oriented bar** at 45° on the right, on a vertically striped wall (orientation).

``avsm demo --image`` runs the same analysis as ``avsm image`` on it and writes the same
files, plus ``scene.png`` (the input).
"""
from __future__ import annotations

import argparse
import math
import os
import sys
from pathlib import Path
from typing import Tuple

import numpy as np

from . import common

__all__ = ["make_demo_scene", "OBJECTS", "add_parser", "run", "run_av"]

#: Objects of :func:`make_demo_scene`: name → (x, y) centre as fractions of (width, height).
OBJECTS = {
    "bright_disk": (0.18, 0.52),
    "colour_popout": (0.50, 0.55),
    "oriented_bar": (0.80, 0.50),
}

DEFAULT_SIZE = (256, 512)


def _smooth_noise(rng: np.random.Generator, h: int, w: int, cell: float) -> np.ndarray:
    """Zero-mean, unit-ish smooth noise: a coarse random grid upsampled bilinearly."""
    import cv2

    gh, gw = max(2, int(math.ceil(h / cell)) + 1), max(2, int(math.ceil(w / cell)) + 1)
    coarse = rng.standard_normal((gh, gw)).astype(np.float32)
    return cv2.resize(coarse, (w, h), interpolation=cv2.INTER_LINEAR).astype(np.float64)


def make_demo_scene(height: int = DEFAULT_SIZE[0], width: int = DEFAULT_SIZE[1], seed: int = 0) -> np.ndarray:
    """A synthetic panorama-like scene with three salient objects (see :data:`OBJECTS`).

    The background is a room unrolled to an equirectangular-looking image: a pale ceiling, a
    wall band of low-contrast vertical panels with faint texture, and a tiled floor. Object
    sizes and positions scale with the image, so any size from about 48×96 up works; the
    background texture depends on ``seed``, the objects do not.

    Args:
        height: image height H in pixels (>= 16).
        width: image width W in pixels (>= 16; 2·H gives the panorama's 2:1 aspect).
        seed: seed of the background texture.

    Returns:
        (H, W, 3) uint8 RGB array.
    """
    for name, v in (("height", height), ("width", width)):
        if isinstance(v, bool) or not isinstance(v, (int, np.integer)):
            raise TypeError(f"{name}: expected an integer, got {type(v).__name__}")
        if v < 16:
            raise ValueError(f"{name}: expected at least 16 pixels, got {v}")
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)):
        raise TypeError(f"seed: expected an integer, got {type(seed).__name__}")
    h, w = int(height), int(width)
    rng = np.random.default_rng(int(seed))
    yy, xx = np.mgrid[0:h, 0:w].astype(np.float64)
    v = (yy + 0.5) / h  # 0 at the top, 1 at the bottom
    u = (xx + 0.5) / w

    # --- background: ceiling / wall / floor, all in muted tones
    img = np.empty((h, w, 3), np.float64)
    ceiling = v < 0.25
    floor = v >= 0.75
    wall = ~(ceiling | floor)
    img[ceiling] = (0.74, 0.76, 0.80)
    img[wall] = (0.55, 0.53, 0.50)
    img[floor] = (0.42, 0.38, 0.34)
    # ceiling brightens towards the top (a lamp-lit ceiling)
    img += (np.clip(0.25 - v, 0.0, None) * 0.35)[..., None]
    # wall: eight low-contrast vertical panels (seams), periodic in azimuth like a panorama
    seam = np.cos(2.0 * math.pi * 8.0 * u) ** 16
    img -= (wall * seam * 0.06)[..., None]
    # floor: tiles whose rows get denser towards the horizon (a hint of perspective)
    depth = np.clip((v - 0.75) / 0.25, 1e-3, 1.0)
    tiles = (np.floor(u * 24.0) + np.floor(6.0 / (depth + 0.35))) % 2
    img += (floor * (tiles - 0.5) * 0.05)[..., None]
    # faint texture everywhere (seeded)
    texture = 0.025 * _smooth_noise(rng, h, w, cell=max(2.0, h / 24.0)) + 0.012 * rng.standard_normal((h, w))
    img += texture[..., None]

    s = float(h)  # object sizes follow the height

    # --- 1. bright disk (intensity)
    cx, cy = OBJECTS["bright_disk"][0] * w, OBJECTS["bright_disk"][1] * h
    r = 0.085 * s
    d = np.hypot(xx - cx, yy - cy)
    a = np.clip(r + 0.5 - d, 0.0, 1.0)  # one-pixel anti-aliased edge
    img = img * (1 - a[..., None]) + a[..., None] * np.array([0.99, 0.98, 0.93])

    # --- 2. colour pop-out: one saturated red square among muted grey-green blobs
    cx, cy = OBJECTS["colour_popout"][0] * w, OBJECTS["colour_popout"][1] * h
    for k, (dx, dy) in enumerate([(-0.16, -0.10), (0.15, -0.12), (-0.13, 0.13), (0.17, 0.12)]):
        bx, by = cx + dx * s, cy + dy * s
        a = np.clip(0.045 * s + 0.5 - np.hypot(xx - bx, yy - by), 0.0, 1.0)
        img = img * (1 - a[..., None]) + a[..., None] * np.array([0.50, 0.55, 0.48])
    half = 0.065 * s
    a = np.clip(half + 0.5 - np.maximum(np.abs(xx - cx), np.abs(yy - cy)), 0.0, 1.0)
    img = img * (1 - a[..., None]) + a[..., None] * np.array([0.86, 0.10, 0.08])

    # --- 3. dark oriented bar at 45 degrees on a vertically striped patch of wall
    cx, cy = OBJECTS["oriented_bar"][0] * w, OBJECTS["oriented_bar"][1] * h
    patch = (np.abs(xx - cx) < 0.30 * s) & (np.abs(yy - cy) < 0.22 * s)
    stripes = 0.5 + 0.5 * np.cos(2.0 * math.pi * (xx - cx) / max(4.0, 0.06 * s))
    img -= (patch * stripes * 0.05)[..., None]
    ang = math.radians(45.0)
    along = (xx - cx) * math.cos(ang) - (yy - cy) * math.sin(ang)  # image y points down
    across = (xx - cx) * math.sin(ang) + (yy - cy) * math.cos(ang)
    length, thick = 0.36 * s, 0.055 * s
    a = np.clip(np.minimum(length / 2 + 0.5 - np.abs(along), thick / 2 + 0.5 - np.abs(across)), 0.0, 1.0)
    img = img * (1 - a[..., None]) + a[..., None] * np.array([0.12, 0.12, 0.15])

    return np.rint(np.clip(img, 0.0, 1.0) * 255.0).astype(np.uint8)


def add_parser(subparsers: "argparse._SubParsersAction") -> argparse.ArgumentParser:
    """Register ``avsm demo``."""
    p = subparsers.add_parser(
        "demo",
        help="the audio-visual demo on a built-in synthetic 360-degree clip (no input files needed)",
        description=(
            "Synthesize a short 360-degree clip (a textured room, a loudspeaker switching on and off, a silent "
            "moving ball, a humming moving drone) with a 64-microphone rigid-sphere recording into DIR/input/, "
            "run 'avsm run' on it (--save-maps --proposals) and write its outputs into DIR. With --image: the "
            "still-image demo (a bright disk, a red colour pop-out and a 45-degree bar in a textured room) "
            "through the saliency model, writing the same files as 'avsm image' plus scene.png."
        ),
    )
    p.add_argument("--image", action="store_true",
                   help="the still-image demo instead of the audio-visual one (model default: russell2014)")
    p.add_argument("--out", metavar="DIR", default=str(Path("avsm_out") / "demo"), help="output folder (default: ./avsm_out/demo)")
    p.add_argument(
        "--size",
        metavar="HxW",
        type=common.parse_size,
        default=DEFAULT_SIZE,
        help="size of the synthetic scene in pixels, HEIGHTxWIDTH (default: 256x512)",
    )
    p.add_argument("--seed", type=int, default=0, help="seed of the scene's background texture (default: 0)")
    p.add_argument("--seconds", type=float, default=3.5,
                   help="length of the audio-visual clip in seconds, at 10 frames/s (default: 3.5)")
    common.add_model_options(p)
    for action in p._actions:  # the model default depends on the demo
        if action.dest == "model":
            action.default = None
            action.help = "zoo model to run (default: avsm1, with --image russell2014; 'avsm models' lists them)"
    p.set_defaults(func=run)
    return p


def run(args: argparse.Namespace) -> int:
    """Run ``avsm demo``; returns the exit code."""
    if not getattr(args, "image", False):
        return run_av(args)
    if args.model is None:
        args.model = "russell2014"
    h, w = args.size
    out_dir = Path(args.out)
    common.prepare_out_dir(out_dir)
    scene = make_demo_scene(h, w, args.seed)
    label = f"built-in demo scene (make_demo_scene, {h}x{w}, seed {args.seed})"
    print(f"avsm demo: synthesized {label}")
    scene_path = common.save_image(out_dir / "scene.png", scene)
    common.analyse(
        scene,
        input_label=label,
        out_dir=out_dir,
        model_name=args.model,
        device=args.device,
        dtype=args.dtype,
        extra_files={"scene.png": f"the synthetic input scene, {h}x{w}"},
        extra_summary={"scene": {"generator": "avsm_torch.cli.demo.make_demo_scene", "height": h, "width": w,
                                 "seed": args.seed, "objects_xy_fraction": OBJECTS,
                                 "file": scene_path.name}},
        prog="avsm demo",
    )
    return 0


def run_av(args: argparse.Namespace) -> int:
    """``avsm demo`` without ``--image``: synthesize the audio-visual clip and run ``avsm run`` on it."""
    from ..av_demo import RATE, make_av_demo
    from ..io import save_json_atomic
    from .run import run_video

    h, w = args.size
    seconds = float(args.seconds)
    if not (math.isfinite(seconds) and 1.0 / RATE <= seconds <= 600.0):
        raise common.UsageError(f"--seconds: expected a duration between {1.0 / RATE:g} and 600 s, got {args.seconds}")
    model = args.model or "avsm1"
    out_dir = Path(args.out)
    common.prepare_out_dir(out_dir)
    in_dir = out_dir / "input"
    print(f"avsm demo: synthesizing a {seconds:g} s audio-visual 360-degree clip ({h}x{w}, {RATE:g} frames/s; "
          f"loudspeaker on/off, silent moving ball, humming moving drone; 64-microphone rigid-sphere recording) "
          f"into {in_dir}{os.sep}", flush=True)
    demo = make_av_demo(in_dir, h, w, seconds=seconds, seed=args.seed)
    save_json_atomic(in_dir / "truth.json", {"size": [h, w], "rate": demo.rate, "fs": demo.fs, "frames": demo.truth})
    print(f"avsm demo: avsm run {demo.video} --audio {demo.mics} --audio-format mics --array {demo.layout} "
          f"--model {model} --out {out_dir} --save-maps --proposals", flush=True)
    run_video(demo.video, out_dir, audio=demo.mics, audio_format="mics", array=str(demo.layout), model=model,
              device=args.device, save_maps=True, proposals=True, dtype=args.dtype, prog="avsm demo")
    print(f"avsm demo: done. Watch {out_dir / 'overlay.mp4'} and {out_dir / 'panel.mp4'}, see {out_dir / 'timeline.png'}; "
          f"the input clip, its audio and the ground truth (truth.json) are in {in_dir}{os.sep}")
    return 0


if __name__ == "__main__":  # pragma: no cover
    from . import main

    sys.exit(main(["demo", *sys.argv[1:]]))
