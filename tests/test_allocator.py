"""glibc allocator tuning: a frame's freed temporaries are reused by the next frame."""
from __future__ import annotations

import subprocess
import sys

import pytest

CHILD = r"""
import resource, sys
import torch
if sys.argv[1] == "1":
    from avsm_torch.pipeline.allocator import tune_allocator
    assert tune_allocator()
import avsm_torch
torch.set_num_threads(1)
model = avsm_torch.create_model("russell2014").float().eval()
x = torch.rand(1, 3, 360, 480, generator=torch.Generator().manual_seed(0))
def faults():
    return resource.getrusage(resource.RUSAGE_SELF).ru_minflt
with torch.no_grad():
    for _ in range(3):  # the first frames: caches, and the heap grows to its working size
        model(x)
    counts = []
    for _ in range(3):  # the steady state: the fewest faults of three frames (a one-off page-in
        f0 = faults()   # by the system, e.g. after memory reclaim, is not the allocator's doing)
        model(x)
        counts.append(faults() - f0)
print(min(counts))
"""


def _faults(tuned: bool) -> int:
    out = subprocess.run([sys.executable, "-c", CHILD, "1" if tuned else "0"], capture_output=True, text=True, timeout=300)
    assert out.returncode == 0, out.stderr
    return int(out.stdout.split()[-1])


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="glibc tuning applies on Linux only")
def test_tuned_allocator_reuses_freed_temporaries():
    # glibc maps every block above its mmap threshold afresh and unmaps it on free, so each frame
    # faults in (and zeroes) its large temporaries again; the tuned heap keeps them mapped
    untuned = _faults(False)
    tuned = _faults(True)
    assert untuned > 5000, untuned  # the frame does allocate blocks above the mmap threshold
    assert tuned < 0.1 * untuned, (tuned, untuned)
