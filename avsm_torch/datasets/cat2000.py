"""CAT2000-style folders: categories of stimuli with fixation maps and fixation locations (.mat)."""
from __future__ import annotations

from pathlib import Path
from typing import List

import numpy as np
import torch

from .images import IMAGE_SUFFIXES, find_with_stem, read_gray
from .sample import FixationSample

__all__ = ["read_cat2000", "is_cat2000"]

STIMULI = "Stimuli"
MAPS = "FIXATIONMAPS"
LOCS = "FIXATIONLOCS"


def is_cat2000(root: Path) -> bool:
    """Whether ``root`` has the CAT2000 layout (a ``FIXATIONLOCS`` folder)."""
    return (Path(root) / LOCS).is_dir()


def _read_locs(path: Path) -> torch.Tensor:
    from scipy.io import loadmat

    data = {k: v for k, v in loadmat(str(path)).items() if not k.startswith("__")}
    arrays = [np.asarray(v) for v in data.values() if np.asarray(v).ndim == 2]
    if "fixLocs" in data:
        arrays = [np.asarray(data["fixLocs"])]
    if len(arrays) != 1:
        raise ValueError(f"{path}: expected one 2-D array (fixLocs) in the .mat file, found {sorted(data)}")
    return (torch.from_numpy(arrays[0].astype(np.float64)) != 0).to(torch.float32)


def read_cat2000(root: Path) -> List[FixationSample]:
    """Read a folder laid out as CAT2000 (Borji & Itti 2015), sorted by category then name.

    Layout: ``FIXATIONLOCS/<Category>/<n>.mat`` (a binary map ``fixLocs``, non-zero at fixated
    pixels), ``FIXATIONMAPS/<Category>/<n>.jpg`` (the density; optional) and
    ``Stimuli/<Category>/<n>.jpg`` (optional). Sample names are ``<Category>/<n>``.

    Raises:
        FileNotFoundError: when ``root/FIXATIONLOCS`` is missing or holds no ``.mat`` file.
    """
    root = Path(root)
    locs = root / LOCS
    if not locs.is_dir():
        raise FileNotFoundError(f"{root}: expected a CAT2000-style folder with {LOCS}/, found none")
    files = sorted(locs.rglob("*.mat"))
    if not files:
        raise FileNotFoundError(f"{locs}: no .mat fixation-location file")
    out: List[FixationSample] = []
    for f in files:
        rel = f.relative_to(locs).with_suffix("")
        fix = _read_locs(f)
        dens_path = find_with_stem(root / MAPS / rel.parent, rel.name, (*IMAGE_SUFFIXES, ".npy"))
        density = read_gray(dens_path) if dens_path is not None else None
        if density is not None and tuple(density.shape) != tuple(fix.shape):
            raise ValueError(f"{dens_path}: density of shape {tuple(density.shape)} does not match the "
                             f"fixation locations {f.name} of shape {tuple(fix.shape)}")
        out.append(FixationSample(rel.as_posix(), fix, density, None, find_with_stem(root / STIMULI / rel.parent, rel.name)))
    return out
