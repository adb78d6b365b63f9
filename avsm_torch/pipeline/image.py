"""The image pipeline: a zoo model on one RGB image, its map written with a heat map and an overlay.

:func:`analyse_image` is the analysis of ``avsm image`` (and ``avsm demo --image``) once the
image is in memory; :func:`read_image` reads an image file with errors that name ``PATH``.
"""
from __future__ import annotations

import sys
import time
import warnings
from pathlib import Path
from typing import Any, Callable, Dict, List, Mapping, Optional, Tuple

import numpy as np

from .errors import PipelineError, UsageError, one_line
from .outdir import OutputFolder, out_path
from .runtime import CONTOUR_LEVEL, resolve_device, versions

__all__ = ["analyse_image", "read_image", "check_model_name", "build_model", "map_level", "peak_of", "IMAGE_OUTPUTS"]

#: The files ``avsm image`` writes (``summary.json`` last).
IMAGE_OUTPUTS = ("saliency.npy", "heatmap.png", "overlay.png", "summary.json")


def check_model_name(name: str) -> None:
    """Raise :class:`UsageError` naming the available models if ``name`` is not in the zoo."""
    from ..models import list_models

    names = list_models()
    if name not in names:
        raise UsageError(f"--model: unknown model {name!r}; available models: {', '.join(names)} (see 'avsm models')")


def build_model(name: str, dtype: str, device: Any, compile: bool = False) -> Tuple[Any, Dict[str, Any]]:
    """Zoo model ``name`` in ``dtype`` on ``device`` (through ``torch.compile`` if ``compile``), and its configuration.

    Where the model's configuration has a ``dtype`` key the model is built in that precision
    (its fixed weights are then cast once from float64, not float32 → float64).
    """
    import torch

    from ..models import create_model, get_config

    check_model_name(name)
    try:
        cfg = get_config(name)
        if "dtype" in cfg:
            model = create_model(name, dtype=dtype, compile=compile)
        else:
            model = create_model(name, compile=compile).to(getattr(torch, dtype))
        model = model.to(device).eval()
    except (ImportError, ValueError, TypeError, KeyError, OSError, RuntimeError) as e:
        raise PipelineError(f"--model {name}: the model could not be built ({type(e).__name__}: {e})") from None
    return model, cfg


def map_level(cfg: Mapping[str, Any]) -> Optional[int]:
    """Pyramid level of a model's output map from its configuration (None when not stated)."""
    merge = cfg.get("merge")
    if isinstance(merge, Mapping) and "collapse_level" in merge:
        return int(merge["collapse_level"])
    if "map_level" in cfg:
        return int(cfg["map_level"])
    return None


def peak_of(sal: np.ndarray, size: Tuple[int, int]) -> Dict[str, Any]:
    """Peak of the native map and its location in input pixels (pixel centres at integers).

    The location is where the peak cell lands on the heat map and the overlay, which put the map
    on the input with the pyramid's geometry (:func:`avsm_torch.proto.pyramid.to_frame`): the cell
    (i, j) of a level-k map is centred at ``x = (j + 0.5)·s - 0.5``, ``y = (i + 0.5)·s - 0.5``
    with ``s = 0.7071^-(k-1)`` (a map that is no pyramid level: ``s = W/w``, ``H/h``), clamped
    to the input (the coarse levels overhang a small input: a cell centre can lie beyond its
    last row or column; the peak is then reported at the input's border). Ties go to the first
    cell in row-major order.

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
        "x": round(min(max(float((j + 0.5) * sw - 0.5), 0.0), float(size[1] - 1)), 2),
        "y": round(min(max(float((i + 0.5) * sh - 0.5), 0.0), float(size[0] - 1)), 2),
    }


def read_image(path: Any, warn: Optional[Callable[[str], None]] = None) -> np.ndarray:
    """(H, W, 3) uint8 RGB of an image file, with errors that name ``PATH``.

    ``warn`` receives what the reading changed (an alpha channel composited on black); default:
    printed to stderr as ``avsm image: warning: ...``. A truncated JPEG is an error.
    """
    from ..io import read_frame_rgb

    p = Path(path)
    try:
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            img = read_frame_rgb(p)
        for w in caught:
            msg = "PATH: " + one_line(w.message).removeprefix("path: ")
            if warn is not None:
                warn(msg)
            else:
                print(f"avsm image: warning: {msg}", file=sys.stderr, flush=True)
        return img
    except FileNotFoundError:
        raise PipelineError(f"PATH: no such file: '{p}'") from None
    except ValueError as e:
        if p.is_dir():
            raise PipelineError(f"PATH: '{p}' is a folder, expected an image file") from None
        raise PipelineError("PATH: " + str(e).removeprefix("path: ")) from None


def analyse_image(
    image: np.ndarray,
    out_dir: Any,
    *,
    model: str = "russell2014",
    device: str = "cpu",
    dtype: str = "float32",
    compile: bool = False,
    input_label: str = "image",
    extra_files: Optional[Mapping[str, str]] = None,
    extra_images: Optional[Mapping[str, np.ndarray]] = None,
    extra_summary: Optional[Mapping[str, Any]] = None,
    timings: Optional[Mapping[str, float]] = None,
    say: Optional[Callable[[str], None]] = None,
    prog: str = "avsm image",
) -> Dict[str, Any]:
    """Run zoo model ``model`` on one RGB image and write the outputs of ``avsm image``.

    Writes into ``out_dir`` (created if needed) ``saliency.npy`` (the native map on the model's
    raw scale, float32), ``heatmap.png`` and ``overlay.png`` (at the input's size; the overlay
    shows the 0.75 isocontour of the [0, 1]-rescaled map, traced on the map upsampled to the
    input's size) and ``summary.json``, all or nothing, through
    :class:`~avsm_torch.pipeline.outdir.OutputFolder` (locked, staged, committed by renames with
    a manifest; only files an earlier avsm run provably wrote are replaced).

    Args:
        image: (H, W, 3) uint8 RGB.
        out_dir: the output folder.
        model, device, dtype: as the options of ``avsm image``.
        compile: run the model through ``torch.compile`` (``--compile``).
        input_label: what the input was (a path or a description), for the summary.
        extra_files: descriptions of more files (name → description), listed in the summary.
        extra_images: more (H, W, 3) uint8 RGB images to write with the outputs, name → image
            (e.g. ``avsm demo --image``'s ``scene.png``).
        extra_summary: more keys for ``summary.json``.
        timings: timings measured before (e.g. ``{"read_s": ...}``), merged into the summary.
        say: receives a note before the model runs; default: dropped.
        prog: the name in that note.

    Returns:
        The summary written to ``summary.json``.

    Raises:
        UsageError: an unknown model or an empty ``out_dir``; PipelineError: CUDA unavailable, a
            model that cannot be built or cannot run on this input, an output folder in use or
            holding files avsm did not write under an output's name. Either way (and on Ctrl-C or
            SIGTERM) ``out_dir`` holds what it held before.
    """
    t_start = time.perf_counter()
    H, W = int(image.shape[0]), int(image.shape[1])
    dev = resolve_device(device)
    check_model_name(model)
    planned = list(IMAGE_OUTPUTS[:-1]) + list(extra_images or {}) + [IMAGE_OUTPUTS[-1]]
    with OutputFolder(out_path(out_dir), planned, f"{prog} {input_label}", note=say) as folder:
        return _analyse(image, folder, model, dev, dtype, compile, input_label, extra_files, extra_images,
                        extra_summary, timings, say, prog, t_start)


def _analyse(image: np.ndarray, folder: OutputFolder, model: str, dev: Any, dtype: str, compile: bool, input_label: str,
             extra_files: Optional[Mapping[str, str]], extra_images: Optional[Mapping[str, np.ndarray]],
             extra_summary: Optional[Mapping[str, Any]], timings: Optional[Mapping[str, float]],
             say: Optional[Callable[[str], None]], prog: str, t_start: float) -> Dict[str, Any]:
    """:func:`analyse_image` once its output folder is held."""
    import torch

    from .. import viz
    from ..io import save_image_atomic, save_json_atomic, save_npy_atomic

    H, W = int(image.shape[0]), int(image.shape[1])
    t0 = time.perf_counter()
    net, cfg = build_model(model, dtype, dev, compile)
    level = map_level(cfg)
    at_level = f"level {level}" if level is not None else "native resolution"
    t_build = time.perf_counter() - t0
    if say is not None:
        say(f"{prog}: model {model} ({dtype}, {dev.type}) on {H}x{W} input ...")

    x = torch.from_numpy(np.ascontiguousarray(image)).permute(2, 0, 1).unsqueeze(0).to(dev)
    t0 = time.perf_counter()
    try:
        with torch.inference_mode():
            sal_t = net(x).saliency
        if dev.type == "cuda":
            torch.cuda.synchronize()
    except (ValueError, TypeError) as e:  # e.g. an image too small for the pyramid
        raise PipelineError(f"the model cannot run on this {H}x{W} input: {one_line(e)}") from None
    t_model = time.perf_counter() - t0
    sal = sal_t[0, 0].detach().to("cpu", torch.float32).numpy()
    h, w = sal.shape

    t0 = time.perf_counter()
    for name, img in (extra_images or {}).items():
        save_image_atomic(folder.path(name), img)
    sal_path = save_npy_atomic(folder.path("saliency.npy"), sal)
    heat_path = save_image_atomic(folder.path("heatmap.png"), viz.heatmap(sal, size=(H, W), vmin=None, vmax=None))
    contours = viz.isocontours(sal, CONTOUR_LEVEL, size=(H, W))
    # = viz.overlay(image, sal, threshold=CONTOUR_LEVEL), reusing the traced contours
    over = viz.draw_contours(viz.overlay(image, sal, threshold=CONTOUR_LEVEL, contour=False), contours)
    over_path = save_image_atomic(folder.path("overlay.png"), over)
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
        "model": model,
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
        "versions": versions(),
    }
    if extra_summary:
        summary.update(extra_summary)
    save_json_atomic(folder.path("summary.json"), summary)
    folder.commit()
    return summary
