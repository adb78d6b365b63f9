"""The one numba thread pool the native kernels share: whether it is on, its lock, its size.

Every parallel kernel of the package (:mod:`avsm_torch.proto.native`,
:mod:`avsm_torch.ops.spectral_sum`, :mod:`avsm_torch.proposals.native`) runs inside
``with LOCK, threads(numba):``. numba's pool takes one caller at a time; it runs at torch's thread
count; and torch keeps that count, which numba's OpenMP layer resets for the whole process when it
starts its pool (a ``torch.set_num_threads(1)`` became 2 on a 2-core machine, all cores on a large
one).
"""
from __future__ import annotations

import importlib.util
import os
import threading
from contextlib import contextmanager
from typing import Any, Iterator

import torch

__all__ = ["available", "LOCK", "threads"]

#: one caller at a time in numba's thread pool
LOCK = threading.Lock()


def available() -> bool:
    """True where numba is installed and ``AVSM_NATIVE`` is not ``0``."""
    if os.environ.get("AVSM_NATIVE", "1").strip().lower() in ("0", "false", "no", "off"):
        return False
    return importlib.util.find_spec("numba") is not None


@contextmanager
def threads(numba: Any) -> Iterator[None]:
    """numba's pool at torch's thread count for one kernel call; torch's count kept."""
    n = torch.get_num_threads()
    numba.set_num_threads(max(1, min(n, numba.config.NUMBA_NUM_THREADS)))
    try:
        yield
    finally:
        if torch.get_num_threads() != n:
            torch.set_num_threads(n)
