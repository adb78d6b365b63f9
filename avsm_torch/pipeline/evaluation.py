"""What ``avsm eval`` does: score saliency maps against eye-tracking data with the standard metrics.

- :func:`load_maps`: saved maps (an ``.npy`` stack of ``avsm run``, one ``.npy``, a folder of
  PNG/``.npy`` files) as named (h, w) tensors;
- :func:`load_fixations`: fixations from a data-set folder (MIT1003, CAT2000, Salient360!), a
  Salient360! list, an ``.npy`` stack of binary maps or a folder of binary map images;
- :func:`pair_maps`: which map scores against which fixations;
- :func:`evaluate`: per-image scores and their mean;
- :func:`predict_dataset`: a zoo model's maps for the stimuli of a data set (``--model``).
"""
from __future__ import annotations

import math
import sys
from pathlib import Path
from typing import Any, Callable, Dict, List, Optional, Sequence, Tuple

import numpy as np
import torch
from torch import Tensor

from .errors import PipelineError, UsageError

__all__ = ["load_maps", "load_fixations", "pair_maps", "evaluate", "predict_dataset", "BASELINES",
           "REGISTRATIONS", "default_sigma"]

MAP_SUFFIXES = (".npy", ".png", ".jpg", ".jpeg", ".bmp", ".tif", ".tiff")
BASELINES = ("others", "uniform")
REGISTRATIONS = ("size", "pyramid")


def default_sigma(size: Tuple[int, int], sphere: bool) -> float:
    """Width of the Gaussian that turns fixation points into a density when the data has none.

    Sphere: 3.34 degrees (Salient360!'s ground-truth maps). Planar: 2.5 % of the width (about
    one degree of visual angle on MIT1003's 1024-pixel-wide images, the benchmark's blur).
    """
    return 3.34 if sphere else 0.025 * int(size[1])


def _read_map(path: Path) -> List[Tuple[str, Tensor]]:
    from ..datasets.images import read_gray

    if path.suffix.lower() == ".npy":
        a = np.load(path)
        if a.ndim == 3:
            return [(f"{path.stem}#{k}", torch.from_numpy(np.asarray(a[k], dtype=np.float64))) for k in range(a.shape[0])]
        if a.ndim != 2:
            raise PipelineError(f"--maps: {path}: expected an array (H, W) or (T, H, W), got shape {a.shape}")
        return [(path.stem, torch.from_numpy(np.asarray(a, dtype=np.float64)))]
    try:
        return [(path.stem, read_gray(path))]
    except ValueError as e:
        raise PipelineError(f"--maps: {e}") from None


def load_maps(path: Any) -> List[Tuple[str, Tensor]]:
    """Named (h, w) float64 maps: frames of a stack are ``<stem>#<k>``, files of a folder ``<stem>``."""
    p = Path(path)
    if not p.exists():
        raise PipelineError(f"--maps: no such file or folder: '{p}'")
    if p.is_file():
        if p.suffix.lower() not in MAP_SUFFIXES:
            raise PipelineError(f"--maps: expected a .npy or image file, got '{p.name}'")
        return _read_map(p)
    files = sorted(f for f in p.iterdir() if f.is_file() and f.suffix.lower() in MAP_SUFFIXES)
    if not files:
        raise PipelineError(f"--maps: '{p}' holds no map file ({', '.join(MAP_SUFFIXES)})")
    out: List[Tuple[str, Tensor]] = []
    for f in files:
        out.extend(_read_map(f))
    return out


def load_fixations(path: Any, size: Optional[Tuple[int, int]] = None) -> List[Any]:
    """Fixation samples (:class:`~avsm_torch.datasets.FixationSample`) of a file or folder.

    ``.npy``: binary fixation maps (H, W) or (T, H, W) (frame k of a stack is sample ``#k``);
    ``.csv``/``.txt``: a Salient360! fixation list on a grid of ``size``; a folder: an MIT1003,
    CAT2000 or Salient360! data set, or else binary fixation-map images named like the maps.
    """
    from ..datasets import FixationSample, dataset_format, read_dataset
    from ..datasets.images import read_binary

    p = Path(path)
    if not p.exists():
        raise PipelineError(f"--fixations: no such file or folder: '{p}'")
    try:
        if p.is_file() and p.suffix.lower() == ".npy":
            a = np.load(p)
            if a.ndim not in (2, 3):
                raise PipelineError(f"--fixations: {p}: expected binary maps (H, W) or (T, H, W), got shape {a.shape}")
            a = a[None] if a.ndim == 2 else a
            return [FixationSample(f"{p.stem}#{k}" if a.shape[0] > 1 else p.stem,
                                   torch.from_numpy((a[k] != 0).astype(np.float32)), frame=k if a.shape[0] > 1 else None)
                    for k in range(a.shape[0])]
        if p.is_file() and p.suffix.lower() in (".csv", ".txt"):
            if size is None:
                raise UsageError("--size: a Salient360! fixation list needs the grid size HxW of its frames")
            return read_dataset(p, size)
        if p.is_file():
            return [FixationSample(p.stem, read_binary(p))]
        if dataset_format(p) != "salient360" or any(f.suffix.lower() in (".csv", ".txt") for f in p.iterdir()):
            if dataset_format(p) == "salient360" and size is None:
                raise UsageError("--size: a Salient360! fixation list needs the grid size HxW of its frames")
            return read_dataset(p, size)
        files = sorted(f for f in p.iterdir() if f.is_file() and f.suffix.lower() in MAP_SUFFIXES)
        if not files:
            raise PipelineError(f"--fixations: '{p}' is no data-set folder and holds no fixation map")
        return [FixationSample(f.stem, read_binary(f)) for f in files]
    except (FileNotFoundError, ValueError) as e:
        raise PipelineError(f"--fixations: {e}") from None


def pair_maps(maps: Sequence[Tuple[str, Tensor]], samples: Sequence[Any]) -> List[Tuple[Tensor, Any]]:
    """(map, sample) pairs: by frame index for video samples against a stack, else by name, else by order."""
    by_name = {n: m for n, m in maps}
    if samples and all(s.frame is not None for s in samples) and len({n.rsplit("#", 1)[0] for n, _ in maps}) == 1:
        missing = [s.frame for s in samples if s.frame >= len(maps)]
        if missing:
            raise PipelineError(f"--fixations: frames {missing[:5]} have fixations but the maps have {len(maps)} frames")
        return [(maps[s.frame][1], s) for s in samples]
    if samples and all(s.name in by_name for s in samples):
        return [(by_name[s.name], s) for s in samples]
    if len(maps) == len(samples):
        return [(m, s) for (_, m), s in zip(maps, samples)]
    unmatched = [s.name for s in samples if s.name not in by_name][:5]
    raise PipelineError(f"--fixations: {len(samples)} fixation samples do not match {len(maps)} maps by frame, "
                        f"name or count (unmatched: {', '.join(unmatched)})")


def _points(sample: Any) -> Tensor:
    if sample.points is not None:
        return sample.points
    rc = torch.nonzero(sample.fixations != 0).to(torch.float64)
    return torch.stack([rc[:, 1], rc[:, 0]], 1) if rc.numel() else torch.zeros(0, 2, dtype=torch.float64)


def _rescale_points(pts: Tensor, src: Tuple[int, int], dst: Tuple[int, int]) -> Tensor:
    sx, sy = dst[1] / src[1], dst[0] / src[0]
    return torch.stack([(pts[:, 0] + 0.5) * sx - 0.5, (pts[:, 1] + 0.5) * sy - 0.5], 1)


def evaluate(
    pairs: Sequence[Tuple[Tensor, Any]],
    metrics: Sequence[str],
    *,
    sphere: bool = False,
    sigma: Optional[float] = None,
    baseline: str = "others",
    registration: str = "size",
    seed: int = 0,
    progress: Optional[Callable[[int], None]] = None,
) -> Dict[str, Any]:
    """Score each (map, sample) pair with ``metrics``; returns per-image scores and their means.

    Density (CC, KLD, SIM, EMD): the sample's own density where the data set ships one, else its
    fixation points blurred by :func:`~avsm_torch.metrics.fixation_density` (``sigma``: pixels,
    or degrees with ``sphere``; default :func:`default_sigma`). Shuffled AUC takes as negatives
    the fixations of all other samples (rescaled to this grid); information gain is measured
    against the mean density of all other samples (``baseline="others"``, leave-one-out; a single
    sample falls back to uniform) or a uniform map (``"uniform"``). ``registration="pyramid"``
    places a level-8 map on the fixation grid the way the overlays do
    (:func:`avsm_torch.upsample_to_frame`); ``"size"`` leaves the resizing to the metrics (the
    benchmark's ``imresize`` to the fixation grid). AUC-Borji and shuffled AUC of the i-th pair
    draw their negatives with seed ``seed + i``.

    Returns:
        ``{"metrics", "sphere", "sigma", "baseline", "registration", "images": [{"name", <metric>:
        score, ...}], "mean": {<metric>: mean over images, NaN scores left out}, "count"}``.
    """
    from .. import metrics as M
    from ..metrics.fixations import fixation_density, fixation_map
    from ..metrics.inputs import match_size
    from ..metrics.registry import METRICS

    if baseline not in BASELINES:
        raise UsageError(f"--baseline: expected one of {', '.join(BASELINES)}, got {baseline!r}")
    if registration not in REGISTRATIONS:
        raise UsageError(f"--registration: expected one of {', '.join(REGISTRATIONS)}, got {registration!r}")
    unknown = [m for m in metrics if m not in METRICS]
    if unknown:
        raise UsageError(f"--metrics: unknown metric {', '.join(unknown)}")
    samples = [s for _, s in pairs]
    densities: List[Tensor] = []
    sigmas: List[float] = []
    for s in samples:
        sg = float(sigma) if sigma is not None else default_sigma(s.size, sphere)
        sigmas.append(sg)
        if s.density is not None:
            densities.append(s.density.to(torch.float64))
        else:
            densities.append(fixation_density(_points(s), s.size, sg, "pixels", sphere=sphere))
    need_other = "auc_shuffled" in metrics
    need_base = "information_gain" in metrics
    rows: List[Dict[str, Any]] = []
    for i, (sal, s) in enumerate(pairs):
        sal = torch.as_tensor(sal, dtype=torch.float64)
        if registration == "pyramid" and tuple(sal.shape) != s.size:
            from ..models.avsm import upsample_to_frame

            sal = upsample_to_frame(sal[None, None], s.size, clip=False)[0, 0]
        fix = s.fixations
        row: Dict[str, Any] = {"name": s.name, "fixations": int((fix != 0).sum())}
        other = None
        if need_other:
            pts = [_rescale_points(_points(o), o.size, s.size) for j, o in enumerate(samples) if j != i]
            pts = torch.cat(pts) if pts else torch.zeros(0, 2, dtype=torch.float64)
            other = fixation_map(pts, s.size, "pixels", wrap=sphere) if pts.numel() else torch.zeros(s.size)
        base = None
        if need_base:
            others = [densities[j] for j in range(len(samples)) if j != i]
            if baseline == "others" and others:
                base = torch.stack([match_size(d[None], s.size)[0] for d in others]).mean(0)
            else:
                base = torch.ones(s.size, dtype=torch.float64)
        for m in metrics:
            if m == "auc_shuffled":
                v = M.auc_shuffled(sal, fix, other, seed=seed + i, sphere=sphere)
            elif m == "auc_borji":
                v = M.auc_borji(sal, fix, seed=seed + i, sphere=sphere)
            elif m == "information_gain":
                v = M.information_gain(sal, fix, base, sphere=sphere)
            elif METRICS[m] == "density":
                v = getattr(M, m)(sal, densities[i], sphere=sphere)
            else:
                v = getattr(M, m)(sal, fix, sphere=sphere)
            row[m] = float(v)
        rows.append(row)
        if progress is not None:
            progress(1)
    mean: Dict[str, float] = {}
    for m in metrics:
        vals = [r[m] for r in rows if not math.isnan(r[m])]
        mean[m] = float(np.mean(vals)) if vals else float("nan")
    return {
        "metrics": list(metrics),
        "sphere": bool(sphere),
        "sigma": sigmas[0] if sigmas and len(set(sigmas)) == 1 else sigmas,
        "sigma_units": "degrees" if sphere else "pixels",
        "baseline": baseline,
        "registration": registration,
        "seed": int(seed),
        "count": len(rows),
        "images": rows,
        "mean": mean,
    }


def predict_dataset(samples: Sequence[Any], model: str, *, device: str = "cpu", dtype: str = "float32",
                    progress: bool = True, prog: str = "avsm eval") -> List[Tuple[Tensor, Any]]:
    """(map, sample) pairs from zoo model ``model`` run on each sample's stimulus image, with a progress bar."""
    from tqdm import tqdm

    from .image import build_model, read_image
    from .runtime import resolve_device

    missing = [s.name for s in samples if s.stimulus is None or s.stimulus.suffix.lower() in (".mp4", ".mkv", ".webm")]
    if missing:
        raise PipelineError(f"--dataset: no stimulus image for {', '.join(missing[:5])}"
                            f"{' ...' if len(missing) > 5 else ''} (--model needs the images beside the fixations)")
    dev = resolve_device(device)
    net, _ = build_model(model, dtype, dev)
    out: List[Tuple[Tensor, Any]] = []
    with tqdm(total=len(samples), desc=prog, unit="image", file=sys.stderr, disable=not progress) as bar:
        for s in samples:
            img = read_image(s.stimulus)
            x = torch.from_numpy(np.ascontiguousarray(img)).permute(2, 0, 1).unsqueeze(0).to(dev)
            try:
                with torch.inference_mode():
                    sal = net(x).saliency[0, 0].detach().to("cpu", torch.float64)
            except (ValueError, TypeError) as e:
                raise PipelineError(f"--model {model}: cannot run on {s.stimulus.name}: {e}") from None
            out.append((sal, s))
            bar.update(1)
    return out
