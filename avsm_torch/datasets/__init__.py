"""Readers of eye-tracking data in the data sets' own folder formats (local files; nothing downloads).

- :func:`read_mit1003`: MIT1003 style (``ALLSTIMULI/``, ``ALLFIXATIONMAPS/<n>_fixPts``, ``_fixMap``);
- :func:`read_cat2000`: CAT2000 style (``Stimuli/<Cat>/``, ``FIXATIONMAPS/<Cat>/``,
  ``FIXATIONLOCS/<Cat>/<n>.mat``);
- :func:`read_salient360`: Salient360! style fixation lists (normalised longitude/latitude,
  per frame for videos) on equirectangular frames;
- :func:`read_dataset`: whichever of these a folder is.

Each returns a list of :class:`FixationSample` (name, binary fixation map, optional density,
points, stimulus path, frame).
"""
from pathlib import Path
from typing import List, Optional, Tuple

from .cat2000 import is_cat2000, read_cat2000
from .mit1003 import is_mit1003, read_mit1003
from .salient360 import read_salient360, read_salient360_file
from .sample import FixationSample

__all__ = [
    "FixationSample",
    "read_mit1003",
    "read_cat2000",
    "read_salient360",
    "read_salient360_file",
    "read_dataset",
    "dataset_format",
]


def dataset_format(root: Path) -> str:
    """``"mit1003"``, ``"cat2000"`` or ``"salient360"`` for a data-set folder (or fixation-list file)."""
    root = Path(root)
    if root.is_dir() and is_mit1003(root):
        return "mit1003"
    if root.is_dir() and is_cat2000(root):
        return "cat2000"
    return "salient360"


def read_dataset(root: Path, size: Optional[Tuple[int, int]] = None) -> List[FixationSample]:
    """The samples of a data-set folder of any supported format.

    ``size`` (H, W) is needed for Salient360! lists (their coordinates are normalised); the
    MIT1003 and CAT2000 maps carry their own size.
    """
    fmt = dataset_format(root)
    if fmt == "mit1003":
        return read_mit1003(root)
    if fmt == "cat2000":
        return read_cat2000(root)
    if size is None:
        raise ValueError(f"size: a Salient360! fixation list ({root}) needs the grid size (H, W) of the maps")
    return read_salient360(root, size)
