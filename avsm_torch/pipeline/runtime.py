"""What the video and the image pipeline share: the device, the output folder, the versions record."""
from __future__ import annotations

import platform
from pathlib import Path
from typing import Any, Dict

import numpy as np

from .errors import PipelineError

__all__ = ["CONTOUR_LEVEL", "DEVICES", "DTYPES", "resolve_device", "prepare_out_dir", "versions", "jsonable"]

#: Level of the drawn isocontour in the [0, 1]-rescaled map (ALGORITHM.md §10).
CONTOUR_LEVEL = 0.75
#: Values of the ``device`` and ``dtype`` options.
DEVICES = ("cpu", "cuda")
DTYPES = ("float32", "float64")


def resolve_device(device: str) -> Any:
    """The torch device for ``device``; a clear :class:`PipelineError` when CUDA is unavailable."""
    import torch

    if device == "cuda" and not torch.cuda.is_available():
        why = "this torch build has no CUDA support" if torch.version.cuda is None else "no CUDA GPU is visible"
        raise PipelineError(f"--device cuda: CUDA is not available ({why}); use --device cpu")
    return torch.device(device)


def prepare_out_dir(out_dir: Path) -> Path:
    """Create the output folder (and parents); a clear error if it cannot be."""
    if out_dir.exists() and not out_dir.is_dir():
        raise PipelineError(f"--out: '{out_dir}' exists and is not a folder")
    try:
        out_dir.mkdir(parents=True, exist_ok=True)
    except OSError as e:
        raise PipelineError(f"--out: cannot create the folder '{out_dir}': {e.strerror or e}") from None
    return out_dir


def versions(opencv: bool = False) -> Dict[str, str]:
    """Versions of this package, torch, numpy (and OpenCV) and Python, for a summary."""
    import torch

    from .. import __version__

    out = {"avsm_torch": __version__, "torch": torch.__version__, "numpy": np.__version__}
    if opencv:
        import cv2

        out["opencv"] = cv2.__version__
    out["python"] = platform.python_version()
    return out


def jsonable(obj: Any) -> Any:
    """``obj`` if JSON can hold it, else its ``repr``."""
    import json

    try:
        json.dumps(obj)
        return obj
    except (TypeError, ValueError):
        return repr(obj)
