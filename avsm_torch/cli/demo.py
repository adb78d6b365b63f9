"""``avsm demo``: the models on built-in synthetic input (no data files needed).

``avsm demo`` (the default) is the audio-visual demo: :func:`avsm_torch.synthetic.av_scene.make_av_demo`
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

from ..pipeline import analyse_image, run_video
from ..pipeline.outdir import out_path
from ..pipeline.runtime import prepare_out_dir
from ..synthetic.still_scene import DEFAULT_SIZE, OBJECTS, make_demo_scene
from . import common
from .run import print_report

__all__ = ["add_parser", "run", "run_av"]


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
    out_dir = out_path(args.out)
    scene = make_demo_scene(h, w, args.seed)
    label = f"built-in demo scene (make_demo_scene, {h}x{w}, seed {args.seed})"
    print(f"avsm demo: synthesized {label}")
    summary = analyse_image(
        scene,
        out_dir,
        model=args.model,
        device=args.device,
        dtype=args.dtype,
        compile=args.compile,
        input_label=label,
        extra_files={"scene.png": f"the synthetic input scene, {h}x{w}"},
        extra_images={"scene.png": scene},
        extra_summary={"scene": {"generator": "avsm_torch.synthetic.still_scene.make_demo_scene", "height": h, "width": w,
                                 "seed": args.seed, "objects_xy_fraction": OBJECTS,
                                 "file": "scene.png"}},
        say=common.say,
        prog="avsm demo",
    )
    common.print_image_report(summary, out_dir)
    return 0


def run_av(args: argparse.Namespace) -> int:
    """``avsm demo`` without ``--image``: synthesize the audio-visual clip and run ``avsm run`` on it."""
    from ..io import save_json_atomic
    from ..synthetic.av_scene import RATE, make_av_demo

    h, w = args.size
    seconds = float(args.seconds)
    if not (math.isfinite(seconds) and 1.0 / RATE <= seconds <= 600.0):
        raise common.UsageError(f"--seconds: expected a duration between {1.0 / RATE:g} and 600 s, got {args.seconds}")
    model = args.model or "avsm1"
    out_dir = out_path(args.out)
    prepare_out_dir(out_dir)
    in_dir = out_dir / "input"
    print(f"avsm demo: synthesizing a {seconds:g} s audio-visual 360-degree clip ({h}x{w}, {RATE:g} frames/s; "
          f"loudspeaker on/off, silent moving ball, humming moving drone; 64-microphone rigid-sphere recording) "
          f"into {in_dir}{os.sep}", flush=True)
    demo = make_av_demo(in_dir, h, w, seconds=seconds, seed=args.seed)
    save_json_atomic(in_dir / "truth.json", {"size": [h, w], "rate": demo.rate, "fs": demo.fs, "frames": demo.truth})
    print(f"avsm demo: avsm run {demo.video} --audio {demo.mics} --audio-format mics --array {demo.layout} "
          f"--model {model} --out {out_dir} --save-maps --proposals", flush=True)
    summary = run_video(demo.video, out_dir, audio=demo.mics, audio_format="mics", array=str(demo.layout), model=model,
                        device=args.device, save_maps=True, proposals=True, dtype=args.dtype, compile=args.compile,
                        progress=True, say=common.say, prog="avsm demo")
    print_report(summary, out_dir, "avsm demo")
    print(f"avsm demo: done. Watch {out_dir / 'overlay.mp4'} and {out_dir / 'panel.mp4'}, see {out_dir / 'timeline.png'}; "
          f"the input clip, its audio and the ground truth (truth.json) are in {in_dir}{os.sep}")
    return 0


if __name__ == "__main__":  # pragma: no cover
    from . import main

    sys.exit(main(["demo", *sys.argv[1:]]))
