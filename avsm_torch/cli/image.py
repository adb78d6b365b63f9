"""``avsm image PATH``: saliency of one image file.

Writes into ``--out`` (default ``./avsm_out/<stem>``):

- ``saliency.npy``: the native level-8 map on the model's raw scale, float32, shape (h, w);
- ``heatmap.png``: the map as a heat map at the input's size;
- ``overlay.png``: the input with the heat map and the 0.75 isocontour of the [0, 1]-rescaled
  map (traced on the map upsampled to the input's size);
- ``summary.json``: input, size, model, map shape, peak value and location, timings.
"""
from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

from ..pipeline import analyse_image, read_image
from ..pipeline.image import check_model_name
from ..pipeline.outdir import out_path
from . import common

__all__ = ["add_parser", "run"]


def add_parser(subparsers: "argparse._SubParsersAction") -> argparse.ArgumentParser:
    """Register ``avsm image``."""
    p = subparsers.add_parser(
        "image",
        help="saliency map, heat map and 0.75-contour overlay of one image file",
        description=(
            "Run a zoo model on one image (PNG, JPEG, TIFF, ... anything OpenCV reads) and write "
            "saliency.npy (native level-8 map, raw scale, float32), heatmap.png and overlay.png "
            "(at the input's size; the overlay shows the 0.75 isocontour of the [0,1]-rescaled map, "
            "traced on the map upsampled to the input's size) and summary.json."
        ),
    )
    p.add_argument("path", metavar="PATH", help="the image file")
    p.add_argument(
        "--out",
        metavar="DIR",
        default=None,
        help="output folder (default: ./avsm_out/<file name without suffix>)",
    )
    common.add_model_options(p)
    p.set_defaults(func=run)
    return p


def run(args: argparse.Namespace) -> int:
    """Run ``avsm image``; returns the exit code."""
    check_model_name(args.model)  # before any work: a usage error
    path = Path(args.path)
    out_dir = out_path(args.out) if args.out is not None else Path("avsm_out") / path.stem
    warned = []

    def warn(msg: str) -> None:
        warned.append(msg)
        print(f"avsm image: warning: {msg}", file=sys.stderr, flush=True)

    t0 = time.perf_counter()
    image = read_image(path, warn=warn)
    t_read = time.perf_counter() - t0
    print(f"avsm image: read {path} ({image.shape[0]}x{image.shape[1]})")
    summary = analyse_image(image, out_dir, model=args.model, device=args.device, dtype=args.dtype,
                            compile=args.compile, input_label=str(path), timings={"read_s": round(t_read, 4)}, say=common.say,
                            extra_summary={"warnings": warned}, prog="avsm image")
    common.print_image_report(summary, out_dir)
    return 0
