"""Resident memory of this process (for the run's memory record)."""
from __future__ import annotations

import os
from typing import Optional

__all__ = ["rss_mb"]


def rss_mb() -> Optional[float]:
    """Resident set size of this process in MB (psutil if installed, else /proc/self/statm);
    None where neither can be read."""
    try:
        import psutil  # type: ignore[import-not-found]

        return psutil.Process().memory_info().rss / 2**20
    except ImportError:
        pass
    try:
        with open("/proc/self/statm") as f:
            return int(f.read().split()[1]) * os.sysconf("SC_PAGE_SIZE") / 2**20
    except (OSError, ValueError, IndexError):
        return None
