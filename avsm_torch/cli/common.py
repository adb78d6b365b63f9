"""Helpers shared by the ``avsm`` subcommands: options, errors, and the single-image analysis.

:func:`analyse` is the whole of ``avsm image`` once the image is in memory: it runs a zoo model
on one RGB image and writes ``saliency.npy``, ``heatmap.png``, ``overlay.png`` and
``summary.json``. ``avsm demo`` calls it on the synthetic scene.
"""
from __future__ import annotations

import argparse
import os
import platform
import time
from pathlib import Path
from typing import Any, Dict, Mapping, Optional, Tuple

import numpy as np

__all__ = [
    "CLIError",
    "UsageError",
    "CONTOUR_LEVEL",
    "add_model_options",
    "map_level",
    "peak_of",
    "parse_size",
    "check_model_name",
    "resolve_device",
    "build_model",
    "prepare_out_dir",
    "save_image",
    "analyse",
]

#: Level of the drawn isocontour in the [0, 1]-rescaled map (ALGORITHM.md §10).
CONTOUR_LEVEL = 0.75
DTYPES = ("float32", "float64")
DEVICES = ("cpu", "cuda")


class CLIError(Exception):
    """A runtime failure with a message for the user (exit code 1)."""


class UsageError(CLIError):
    """A bad command line found after parsing, e.g. an unknown model (exit code 2)."""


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


def check_model_name(name: str) -> None:
    """Raise :class:`UsageError` naming the available models if ``name`` is not in the zoo."""
    from ..models import list_models

    names = list_models()
    if name not in names:
        raise UsageError(f"--model: unknown model {name!r}; available models: {', '.join(names)} (see 'avsm models')")


def resolve_device(device: str) -> "Any":
    """The torch device for ``--device``; a clear :class:`CLIError` when CUDA is unavailable."""
    import torch

    if device == "cuda" and not torch.cuda.is_available():
        why = "this torch build has no CUDA support" if torch.version.cuda is None else "no CUDA GPU is visible"
        raise CLIError(f"--device cuda: CUDA is not available ({why}); use --device cpu")
    return torch.device(device)


def map_level(cfg: Mapping[str, Any]) -> Optional[int]:
    """Pyramid level of a model's output map from its configuration (None when not stated)."""
    merge = cfg.get("merge")
    if isinstance(merge, Mapping) and "collapse_level" in merge:
        return int(merge["collapse_level"])
    if "map_level" in cfg:
        return int(cfg["map_level"])
    return None


def build_model(name: str, dtype: str, device: "Any") -> Tuple["Any", Dict[str, Any]]:
    """Zoo model ``name`` in ``dtype`` on ``device``, and its configuration.

    Where the model's configuration has a ``dtype`` key the model is built in that precision
    (its fixed weights are then cast once from float64, not float32 → float64).
    """
    import torch

    from ..models import create_model, get_config

    check_model_name(name)
    try:
        cfg = get_config(name)
        if "dtype" in cfg:
            model = create_model(name, dtype=dtype)
        else:
            model = create_model(name).to(getattr(torch, dtype))
        model = model.to(device).eval()
    except (ImportError, ValueError, TypeError, KeyError, OSError, RuntimeError) as e:
        raise CLIError(f"--model {name}: the model could not be built ({type(e).__name__}: {e})") from None
    return model, cfg


def prepare_out_dir(out_dir: Path) -> Path:
    """Create the output folder (and parents); a clear error if it cannot be."""
    if out_dir.exists() and not out_dir.is_dir():
        raise CLIError(f"--out: '{out_dir}' exists and is not a folder")
    try:
        out_dir.mkdir(parents=True, exist_ok=True)
    except OSError as e:
        raise CLIError(f"--out: cannot create the folder '{out_dir}': {e.strerror or e}") from None
    return out_dir


def save_image(path: Path, image: np.ndarray) -> Path:
    from ..io import save_image_atomic

    return save_image_atomic(path, image)


def peak_of(sal: np.ndarray, size: Tuple[int, int]) -> Dict[str, Any]:
    """Peak of the native map and its location in input pixels (pixel centres at integers).

    The location is where the peak cell lands on the heat map and the overlay, which put the map
    on the input with the pyramid's geometry (:func:`avsm_torch.proto.pyramid.to_frame`): the cell
    (i, j) of a level-k map is centred at ``x = (j + 0.5)·s - 0.5``, ``y = (i + 0.5)·s - 0.5``
    with ``s = 0.7071^-(k-1)`` (a map that is no pyramid level: ``s = W/w``, ``H/h``). Ties go
    to the first cell in row-major order.

    Returns:
        ``value``, ``map_row``, ``map_col``, ``x``, ``y``.
    """
    from ..proto.pyramid import frame_scale

    sh, sw = frame_scale(size, sal.shape)
    i, j = np.unravel_index(int(np.argmax(sal)), sal.shape)
    return {
        "value": float(sal[i, j]),
        "map_row": int(i),
        "map_col": int(j),
        "x": round(float((j + 0.5) * sw - 0.5), 2),
        "y": round(float((i + 0.5) * sh - 0.5), 2),
    }


def analyse(
    image: np.ndarray,
    input_label: str,
    out_dir: Path,
    model_name: str = "russell2014",
    device: str = "cpu",
    dtype: str = "float32",
    extra_files: Optional[Mapping[str, str]] = None,
    extra_summary: Optional[Mapping[str, Any]] = None,
    prog: str = "avsm image",
    timings: Optional[Dict[str, float]] = None,
) -> Dict[str, Any]:
    """Run ``model_name`` on one RGB image and write the four outputs into ``out_dir``.

    Args:
        image: (H, W, 3) uint8 RGB.
        input_label: what the input was (a path or a description), for the summary.
        out_dir: an existing folder.
        model_name, device, dtype: as the command-line options.
        extra_files: more files already written into ``out_dir``, name → description, listed
            in the printout and the summary.
        extra_summary: more keys for ``summary.json``.
        prog: name used in the printout.
        timings: timings measured before (e.g. ``{"read_s": ...}``), merged into the summary.

    Returns:
        The summary written to ``summary.json``.
    """
    import torch

    from .. import viz
    from ..io import save_json_atomic, save_npy_atomic

    t_start = time.perf_counter()
    H, W = int(image.shape[0]), int(image.shape[1])
    dev = resolve_device(device)
    t0 = time.perf_counter()
    model, cfg = build_model(model_name, dtype, dev)
    level = map_level(cfg)
    at_level = f"level {level}" if level is not None else "native resolution"
    t_build = time.perf_counter() - t0
    print(f"{prog}: model {model_name} ({dtype}, {dev.type}) on {H}x{W} input ...", flush=True)

    x = torch.from_numpy(np.ascontiguousarray(image)).permute(2, 0, 1).unsqueeze(0).to(dev)
    t0 = time.perf_counter()
    try:
        with torch.inference_mode():
            out = model(x)
        sal_t = out.saliency
        if dev.type == "cuda":
            torch.cuda.synchronize()
    except (ValueError, TypeError) as e:  # e.g. an image too small for the pyramid
        raise CLIError(f"the model cannot run on this {H}x{W} input: {e}") from None
    t_model = time.perf_counter() - t0
    sal = sal_t[0, 0].detach().to("cpu", torch.float32).numpy()
    h, w = sal.shape

    t0 = time.perf_counter()
    sal_path = save_npy_atomic(out_dir / "saliency.npy", sal)
    heat = viz.heatmap(sal, size=(H, W), vmin=None, vmax=None)
    heat_path = save_image(out_dir / "heatmap.png", heat)
    contours = viz.isocontours(sal, CONTOUR_LEVEL, size=(H, W))
    # = viz.overlay(image, sal, threshold=CONTOUR_LEVEL), reusing the traced contours
    over = viz.draw_contours(viz.overlay(image, sal, threshold=CONTOUR_LEVEL, contour=False), contours)
    over_path = save_image(out_dir / "overlay.png", over)
    t_write = time.perf_counter() - t0

    peak = peak_of(sal, (H, W))
    lo, hi = float(sal.min()), float(sal.max())
    # share of the native map above the level, as ALGORITHM.md §10 thresholds it
    unit = (sal - lo) / (hi - lo) if hi > lo else np.zeros_like(sal)
    frac_above = float(np.mean(unit > CONTOUR_LEVEL)) if hi > lo else 0.0

    files = {
        sal_path.name: f"saliency map at {at_level}, the model's raw scale, float32, shape ({h}, {w})",
        heat_path.name: f"heat map at the input size {H}x{W} (inferno, scaled by the map's min..max)",
        over_path.name: (
            f"input with the heat map and the {CONTOUR_LEVEL} isocontour of the [0,1]-rescaled map, "
            "traced on the map upsampled (cubic, pyramid geometry) to the input size"
        ),
        "summary.json": "this summary",
    }
    if extra_files:
        files.update(extra_files)
    times = dict(timings or {})
    times.update(
        build_model_s=round(t_build, 4),
        model_s=round(t_model, 4),
        write_outputs_s=round(t_write, 4),
    )
    times["total_s"] = round(times.get("read_s", 0.0) + time.perf_counter() - t_start, 4)
    summary: Dict[str, Any] = {
        "input": input_label,
        "size": [H, W],
        "model": model_name,
        "dtype": dtype,
        "device": str(dev),
        "map_shape": [h, w],
        "map_level": level,
        "map_min": lo,
        "map_max": hi,
        "peak": peak,
        "contour": {
            "level": CONTOUR_LEVEL,
            "of": "map rescaled to [0,1] by its own min and max",
            "traced_on": f"the map upsampled (MATLAB-exact cubic, pyramid geometry) to {H}x{W}",
            "count": len(contours),
            "native_fraction_above": round(frac_above, 6),
        },
        "timings": times,
        "files": files,
        "versions": _versions(),
    }
    if extra_summary:
        summary.update(extra_summary)
    save_json_atomic(out_dir / "summary.json", summary)

    if hi <= lo:
        print(f"  the saliency map is constant ({hi:g}): nothing stands out, so no contour is drawn")
    print(
        f"  saliency map {h}x{w} ({at_level}), peak {peak['value']:.4g} at x={peak['x']:.0f}, y={peak['y']:.0f} "
        f"(input pixels); {len(contours)} contour(s) at {CONTOUR_LEVEL} "
        f"(traced on the map upsampled to {H}x{W})"
    )
    print(f"  time: model {t_model:.2f} s, outputs {t_write:.2f} s")
    print(f"  wrote {out_dir}{os.sep}")
    width = max(len(n) for n in files)
    for name in sorted(files, key=lambda n: (n == "summary.json", n)):
        print(f"    {name:<{width}}  {files[name]}")
    return summary


def _versions() -> Dict[str, str]:
    import torch

    from .. import __version__

    return {"avsm_torch": __version__, "torch": torch.__version__, "numpy": np.__version__,
            "python": platform.python_version()}
