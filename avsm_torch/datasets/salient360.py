"""Salient360!-style fixation lists: head or eye fixations on equirectangular images and videos."""
from __future__ import annotations

from pathlib import Path
from typing import Dict, List, Optional, Tuple

import numpy as np
import torch

from ..metrics.fixations import fixation_map, points_to_pixels
from .images import IMAGE_SUFFIXES, find_with_stem
from .sample import FixationSample

__all__ = ["read_salient360_file", "read_salient360", "SUFFIX"]

#: file-name ending of a fixation list; the stimulus name is what stands before it.
SUFFIX = "_fixations"


def _load_rows(path: Path) -> np.ndarray:
    text = Path(path).read_text().splitlines()
    rows = []
    for k, line in enumerate(text):
        parts = [p for p in line.replace(",", " ").replace(";", " ").split() if p]
        if not parts:
            continue
        try:
            rows.append([float(p) for p in parts])
        except ValueError:
            if k == 0 or not rows:  # the header line
                continue
            raise ValueError(f"{path}: line {k + 1}: expected numbers, got {line.strip()!r}") from None
    if not rows:
        return np.zeros((0, 5))
    widths = {len(r) for r in rows}
    if len(widths) != 1 or min(widths) < 3:
        raise ValueError(f"{path}: expected rows of Idx, longitude, latitude[, start, duration[, start frame, "
                         f"end frame]] with one column count, got counts {sorted(widths)}")
    return np.asarray(rows, dtype=np.float64)


def read_salient360_file(path: Path, size: Tuple[int, int]) -> List[FixationSample]:
    """The samples of one Salient360! fixation list on a grid of ``size = (H, W)`` pixels.

    Format (Salient360!, Rai et al. 2017 for images, David et al. 2018 for videos): a text file
    with a header line and one fixation a row, comma- or space-separated: ``Idx, longitude,
    latitude, start time, duration`` and, for videos, ``start frame, end frame``; longitude and
    latitude are normalised to [0, 1] of the equirectangular width (0 at the left edge, i.e.
    −180°) and height (0 at the top, +90°). Several observers follow one another (Idx restarts).
    A video fixation belongs to every frame from its start to its end frame (inclusive); the
    frames with fixations become one sample each, named ``<stimulus>#<frame>``.
    """
    path = Path(path)
    h, w = int(size[0]), int(size[1])
    rows = _load_rows(path)
    stem = path.stem[: -len(SUFFIX)] if path.stem.endswith(SUFFIX) else path.stem
    if rows.shape[0] and (rows[:, 1:3].min() < 0 or rows[:, 1:3].max() > 1):
        raise ValueError(f"{path}: expected normalised longitude and latitude in [0, 1], got values in "
                         f"[{rows[:, 1:3].min():.4g}, {rows[:, 1:3].max():.4g}]")
    stimulus = find_with_stem(path.parent, stem, (*IMAGE_SUFFIXES, ".mp4", ".mkv", ".webm"))

    def sample(name: str, pts: np.ndarray, frame: Optional[int]) -> FixationSample:
        xy = torch.from_numpy(np.ascontiguousarray(pts, dtype=np.float64)).reshape(-1, 2)
        return FixationSample(name, fixation_map(xy, (h, w), "normalized"), None,
                              points_to_pixels(xy, (h, w), "normalized"), stimulus, frame)

    if rows.shape[1] < 7:
        return [sample(stem, rows[:, 1:3], None)]
    frames: Dict[int, List[np.ndarray]] = {}
    for r in rows:
        lo, hi = int(round(r[5])), int(round(r[6]))
        for k in range(lo, max(lo, hi) + 1):
            frames.setdefault(k, []).append(r[1:3])
    return [sample(f"{stem}#{k}", np.stack(frames[k]), k) for k in sorted(frames)]


def read_salient360(root: Path, size: Tuple[int, int]) -> List[FixationSample]:
    """Every fixation list (``*.csv`` or ``*.txt``) of a folder (or one file), sorted by name.

    See :func:`read_salient360_file` for the format; ``size`` is the grid the fixations are put on.
    """
    root = Path(root)
    if root.is_file():
        return read_salient360_file(root, size)
    files = sorted(p for p in root.iterdir() if p.is_file() and p.suffix.lower() in (".csv", ".txt"))
    if not files:
        raise FileNotFoundError(f"{root}: no Salient360! fixation list (*.csv or *.txt)")
    out: List[FixationSample] = []
    for f in files:
        out.extend(read_salient360_file(f, size))
    return out
