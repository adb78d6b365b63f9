"""One scored unit of an eye-tracking data set: an image or a video frame with its fixations."""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Optional

from torch import Tensor

__all__ = ["FixationSample"]


@dataclass
class FixationSample:
    """Fixations of one image (or one frame of a video) on a grid of ``fixations.shape`` pixels.

    Attributes:
        name: the stimulus name (file stem), with ``#frame`` appended for video frames.
        fixations: (H, W) float32 binary fixation map, 1 at fixated pixels.
        density: (H, W) fixation density shipped by the data set (MIT1003 ``_fixMap``, CAT2000
            ``FIXATIONMAPS``), or None when only points are known (the evaluation then blurs them).
        points: (N, 2) fixation points in pixels (column x, row y; pixel centres at integers),
            or None when the data set gives only a map.
        stimulus: path of the image (or video) file, when the data set has it.
        frame: frame index for video data, else None.
    """

    name: str
    fixations: Tensor
    density: Optional[Tensor] = None
    points: Optional[Tensor] = None
    stimulus: Optional[Path] = None
    frame: Optional[int] = None

    @property
    def size(self):
        """(H, W) of the fixation grid."""
        return tuple(int(n) for n in self.fixations.shape[-2:])
