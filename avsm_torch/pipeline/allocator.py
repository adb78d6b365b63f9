"""Reuse freed memory: glibc's allocator tuned for the model's large, short-lived temporaries.

A forward pass allocates and frees gigabytes of level-sized temporaries (about 1 GB at 480×640,
tens of GB at 3840×1920). By default glibc serves every block above its mmap threshold (at most
32 MiB) with fresh pages from the kernel and unmaps it on free, so each such block faults in and
zeroes its pages anew: 14 million page faults and 69 s of system time in one 3840×1920 frame on a
2-core x86 machine. :func:`tune_allocator` serves every block up to 256 MiB from the heap instead
and never gives the heap back, so freed blocks are reused; only the few larger ones (whole-level
tables of 2K and 4K frames) are still mapped, which keeps them out of the heap's fragmentation.
Measured (float32, 2 threads, fresh processes, second call): on the first machine, russell2014
at 3840×1920 from 141 s to 74-76 s a frame (system time 20 s to 1.5 s), 960×1920 from 30-33 s to
25-27 s, 480×640 5-15 % faster. On a faster one (AMD EPYC), against serving *every* block from
the heap: russell2014 at 3840×1920 16.8 s / 7.6 GB peak RSS → 16.2 s / 6.6 GB, avsm1 19.3 s /
8.6 GB → 21.2 s / 7.9 GB; a 64 MiB bound brought avsm1 back to 29 s (5.5 million faults a frame),
512 MiB kept 8.5 GB.

The cost: the process keeps its peak heap until it exits. The ``avsm`` command applies it once at
start; a program that runs the models on large frames can do the same with :func:`tune_allocator`,
or with the environment variables ``MALLOC_MMAP_THRESHOLD_=268435456`` and
``MALLOC_TRIM_THRESHOLD_=-1`` set before Python starts.
"""
from __future__ import annotations

import ctypes
import sys

__all__ = ["tune_allocator"]

# mallopt parameters (malloc.h)
_M_TRIM_THRESHOLD = -1
_M_TOP_PAD = -2
_M_MMAP_THRESHOLD = -3
#: Blocks above this many bytes are still mapped (and unmapped when freed).
MMAP_THRESHOLD = 256 * 2**20


def tune_allocator() -> bool:
    """Serve every block of this process up to :data:`MMAP_THRESHOLD` from glibc's heap and
    never trim the heap.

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
    # a fixed threshold (glibc's own adapts up to 32 MiB); blocks already mapped are still unmapped
    ok = mallopt(_M_MMAP_THRESHOLD, MMAP_THRESHOLD) == 1
    ok = mallopt(_M_TRIM_THRESHOLD, -1) == 1 and ok  # -1: never return the heap's top to the kernel
    ok = mallopt(_M_TOP_PAD, 64 * 2**20) == 1 and ok  # grow the heap 64 MiB beyond each request
    return bool(ok)
