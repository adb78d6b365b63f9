"""What the ``avsm`` subcommands share: options, errors, printing.

The work itself is :mod:`avsm_torch.pipeline`; its errors are the command's: :class:`CLIError`
(exit code 1) is :class:`avsm_torch.pipeline.PipelineError`, :class:`UsageError` (exit code 2)
is :class:`avsm_torch.pipeline.UsageError`.
"""
from __future__ import annotations

import argparse
import os
from pathlib import Path
from typing import Any, Callable, Mapping, Tuple

from ..pipeline.errors import PipelineError as CLIError
from ..pipeline.errors import UsageError
from ..pipeline.runtime import CONTOUR_LEVEL, DEVICES, DTYPES

__all__ = [
    "CLIError",
    "UsageError",
    "CONTOUR_LEVEL",
    "DEVICES",
    "DTYPES",
    "add_model_options",
    "parse_size",
    "say",
    "print_files",
    "print_image_report",
]


def say(message: str) -> None:
    """A note of a command on stdout."""
    print(message, flush=True)


def parse_size(text: str) -> Tuple[int, int]:
    """``"256x512"`` → ``(256, 512)`` (argparse type)."""
    parts = text.lower().replace("×", "x").split("x")
    try:
        h, w = (int(p) for p in parts)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected HEIGHTxWIDTH in pixels such as 256x512, got {text!r}") from None
    if h < 16 or w < 16:
        raise argparse.ArgumentTypeError(f"expected both sides >= 16 pixels, got {text!r}")
    return h, w


def add_model_options(p: argparse.ArgumentParser) -> None:
    """``--model``, ``--device``, ``--dtype`` (shared by image and demo)."""
    p.add_argument(
        "--model",
        metavar="NAME",
        default="russell2014",
        help="zoo model to run (default: russell2014; 'avsm models' lists them)",
    )
    p.add_argument(
        "--device",
        choices=DEVICES,
        default="cpu",
        help="where the model runs (default: cpu); 'cuda' needs a CUDA build of torch and a GPU",
    )
    p.add_argument(
        "--dtype",
        choices=DTYPES,
        default="float32",
        help="compute precision (default: float32); float64 reproduces the MATLAB reference to rounding, about 2-4x slower",
    )
    p.add_argument(
        "--compile",
        action="store_true",
        help="run the core's pixel-local chains through torch.compile (needs a C++ compiler; the first call "
        "compiles them, 15-45 s once per process, for every frame size; same maps; falls back to eager with a warning)",
    )


def print_files(out_dir: Path, files: Mapping[str, str], out: Callable[[str], Any] = print) -> None:
    """``wrote DIR/`` and one line per file with its description (``summary.json`` last)."""
    out(f"  wrote {out_dir}{os.sep}")
    width = max(len(n) for n in files)
    for name in sorted(files, key=lambda n: (n == "summary.json", n)):
        out(f"    {name:<{width}}  {files[name]}")


def print_image_report(summary: Mapping[str, Any], out_dir: Path) -> None:
    """What ``avsm image`` and ``avsm demo --image`` print once the outputs are written."""
    (H, W), (h, w) = summary["size"], summary["map_shape"]
    level, peak, times = summary["map_level"], summary["peak"], summary["timings"]
    at_level = f"level {level}" if level is not None else "native resolution"
    if summary["map_max"] <= summary["map_min"]:
        print(f"  the saliency map is constant ({summary['map_max']:g}): nothing stands out, so no contour is drawn")
    print(
        f"  saliency map {h}x{w} ({at_level}), peak {peak['value']:.4g} at x={peak['x']:.0f}, y={peak['y']:.0f} "
        f"(input pixels); {summary['contour']['count']} contour(s) at {CONTOUR_LEVEL} "
        f"(traced on the map upsampled to {H}x{W})"
    )
    print(f"  time: model {times['model_s']:.2f} s, outputs {times['write_outputs_s']:.2f} s")
    print_files(out_dir, summary["files"])
