"""Reuse freed memory: glibc's allocator tuned for the model's large, short-lived temporaries.

A forward pass allocates and frees gigabytes of level-sized temporaries (about 1 GB at 480×640,
tens of GB at 3840×1920). By default glibc serves every block above its mmap threshold (at most
32 MiB) with fresh pages from the kernel and unmaps it on free, so each such block faults in and
zeroes its pages anew: 14 million page faults and 69 s of system time in one 3840×1920 frame on a
2-core x86 machine. :func:`tune_allocator` serves every block from the heap instead and never
gives the heap back, so freed blocks are reused. Measured on that machine (russell2014, float32,
2 threads, fresh processes): 3840×1920 from 141 s to 74-76 s a frame (system time 20 s to 1.5 s),
960×1920 from 30-33 s to 25-27 s, 480×640 5-15 % faster; peak RSS 6.9 → 7.5 GB at 3840×1920
(the heap's fragmentation), then steady from frame to frame.

The cost: the process keeps its peak heap until it exits. The ``avsm`` command applies it once at
start; a program that runs the models on large frames can do the same with :func:`tune_allocator`,
or with the environment variables ``MALLOC_MMAP_MAX_=0`` and ``MALLOC_TRIM_THRESHOLD_=-1`` set
before Python starts.
"""
from __future__ import annotations

import ctypes
import sys

__all__ = ["tune_allocator"]

# mallopt parameters (malloc.h)
_M_TRIM_THRESHOLD = -1
_M_TOP_PAD = -2
_M_MMAP_MAX = -4


def tune_allocator() -> bool:
    """Serve every block of this process from glibc's heap (no mmap) and never trim the heap.

    Returns:
        True where applied (Linux with glibc), False elsewhere (nothing changed).
    """
    if not sys.platform.startswith("linux"):
        return False
    try:
        libc = ctypes.CDLL("libc.so.6")
        mallopt = libc.mallopt
    except (OSError, AttributeError):
        return False
    ok = mallopt(_M_MMAP_MAX, 0) == 1  # blocks already mapped are still unmapped when freed
    ok = mallopt(_M_TRIM_THRESHOLD, -1) == 1 and ok  # -1: never return the heap's top to the kernel
    ok = mallopt(_M_TOP_PAD, 64 * 2**20) == 1 and ok  # grow the heap 64 MiB beyond each request
    return bool(ok)
