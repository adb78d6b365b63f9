"""Gray-level maps of eye-tracking data sets from image files (fixation maps and densities)."""
from __future__ import annotations

from pathlib import Path
from typing import Iterable, Optional

import numpy as np
import torch
from torch import Tensor

__all__ = ["IMAGE_SUFFIXES", "read_gray", "read_binary", "find_with_stem"]

IMAGE_SUFFIXES = (".png", ".jpg", ".jpeg", ".bmp", ".tif", ".tiff")


def read_gray(path: Path) -> Tensor:
    """(H, W) float64 gray levels of an image (or ``.npy``) file, in the file's own units."""
    path = Path(path)
    if path.suffix.lower() == ".npy":
        a = np.load(path)
    else:
        import cv2

        a = cv2.imread(str(path), cv2.IMREAD_UNCHANGED)
        if a is None:
            raise ValueError(f"{path}: not an image file OpenCV can read")
        if a.ndim == 3:
            a = a[..., :3].mean(axis=2)
    a = np.asarray(a, dtype=np.float64)
    if a.ndim != 2:
        raise ValueError(f"{path}: expected a single 2-D map, got shape {a.shape}")
    return torch.from_numpy(a)


def read_binary(path: Path) -> Tensor:
    """(H, W) float32 binary fixation map of a file: 1 where the value is above half the maximum.

    The half-maximum threshold undoes JPEG ringing around the points (MIT1003 ships its
    ``_fixPts`` maps as JPEG); a map of 0 and 1 stays as it is.
    """
    g = read_gray(path)
    top = float(g.max()) if g.numel() else 0.0
    return (g > top / 2).to(torch.float32) if top > 0 else torch.zeros_like(g, dtype=torch.float32)


def find_with_stem(folder: Path, stem: str, suffixes: Iterable[str] = IMAGE_SUFFIXES) -> Optional[Path]:
    """The file ``folder/stem.<suffix>`` for the first suffix that exists (any case), or None."""
    for suf in suffixes:
        for cand in (folder / f"{stem}{suf}", folder / f"{stem}{suf.upper()}"):
            if cand.is_file():
                return cand
    return None
