"""MIT1003-style folders: stimuli with fixation densities and fixation-point maps."""
from __future__ import annotations

from pathlib import Path
from typing import List

from .images import IMAGE_SUFFIXES, find_with_stem, read_binary, read_gray
from .sample import FixationSample

__all__ = ["read_mit1003", "is_mit1003"]

STIMULI = "ALLSTIMULI"
MAPS = "ALLFIXATIONMAPS"


def is_mit1003(root: Path) -> bool:
    """Whether ``root`` has the MIT1003 layout (an ``ALLFIXATIONMAPS`` folder)."""
    return (Path(root) / MAPS).is_dir()


def read_mit1003(root: Path) -> List[FixationSample]:
    """Read a folder laid out as MIT1003 (Judd et al. 2009), sorted by stimulus name.

    Layout: ``ALLSTIMULI/<name>.jpeg`` (the images; optional), ``ALLFIXATIONMAPS/<name>_fixPts.jpg``
    (binary fixation points, non-zero at fixated pixels) and ``ALLFIXATIONMAPS/<name>_fixMap.jpg``
    (the fixations blurred into a density; optional). Any image suffix (or ``.npy``) is accepted.

    Raises:
        FileNotFoundError: when ``root/ALLFIXATIONMAPS`` is missing or holds no ``_fixPts`` file.
    """
    root = Path(root)
    maps = root / MAPS
    if not maps.is_dir():
        raise FileNotFoundError(f"{root}: expected an MIT1003-style folder with {MAPS}/, found none")
    suffixes = (*IMAGE_SUFFIXES, ".npy")
    pts = sorted(p for p in maps.iterdir() if p.stem.endswith("_fixPts") and p.suffix.lower() in suffixes)
    if not pts:
        raise FileNotFoundError(f"{maps}: no <name>_fixPts file (binary fixation points)")
    out: List[FixationSample] = []
    for p in pts:
        name = p.stem[: -len("_fixPts")]
        fix = read_binary(p)
        dens_path = find_with_stem(maps, f"{name}_fixMap", suffixes)
        density = read_gray(dens_path) if dens_path is not None else None
        if density is not None and tuple(density.shape) != tuple(fix.shape):
            raise ValueError(f"{dens_path}: density of shape {tuple(density.shape)} does not match the "
                             f"fixation points {p.name} of shape {tuple(fix.shape)}")
        out.append(FixationSample(name, fix, density, None, find_with_stem(root / STIMULI, name)))
    return out
