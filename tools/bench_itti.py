"""Benchmark of the itti1998 zoo model (SaliencyToolbox default saliency) on the CPU.

Prints ms/frame at 480 × 640 (float32, batch 1, eager and TorchScript; float64 and a batch of 8
for reference) on ``threads`` CPU threads, and the speed-up over the SaliencyToolbox's own time for
its 480 × 640 reference case (Octave 7.3 ``makeSaliencyMap``, median of fresh processes on a 2-core
machine, read from the reference manifest), measured ratios in the same run.

Run standalone: ``python tools/bench_itti.py [threads]``.
"""
from __future__ import annotations

import json
import os
import statistics
import sys
import time
import warnings
from pathlib import Path
from typing import Callable, Optional, Tuple

import torch

REPO = Path(__file__).resolve().parents[1]
if str(REPO) not in sys.path:
    sys.path.insert(0, str(REPO))

from avsm_torch.itti import Itti1998  # noqa: E402

H, W = 480, 640


def _reference_seconds() -> Tuple[Optional[float], str]:
    """Octave seconds of makeSaliencyMap for the manifest's 480 × 640 case (None if unavailable)."""
    shared = Path(os.environ.get("AVSM_SHARED", REPO.parent / "shared"))
    path = shared / "reference" / "itti" / "manifest.json"
    if not path.exists():
        return None, f"reference manifest not found at {path} (set AVSM_SHARED)"
    man = json.loads(path.read_text())
    for name, case in man.get("cases", {}).items():
        d = case.get("default", {})
        if list(case.get("input_shape", [])[:2]) == [H, W] and d.get("status") == "ok":
            return float(d["seconds"]), f"{name}, Octave {man['variants']['default']['parameters'].get('octave', '?')}"
    return None, "no 480 x 640 case in the reference manifest"


def _time(fn: Callable[[], object], repeats: int, warmup: int = 3) -> Tuple[float, float, float]:
    """Median and best wall time and mean process CPU time (all threads) per call, in ms."""
    for _ in range(warmup):
        fn()
    ts = []
    cpu0 = time.process_time()
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        ts.append(time.perf_counter() - t0)
    cpu = (time.process_time() - cpu0) / repeats
    return statistics.median(ts) * 1e3, min(ts) * 1e3, cpu * 1e3


def run(threads: int = 2) -> None:
    """Print ms/frame of itti1998 at 480 × 640 on ``threads`` CPU threads and the ratio to the reference."""
    old = torch.get_num_threads()
    torch.set_num_threads(threads)
    try:
        gen = torch.Generator().manual_seed(0)
        x32 = torch.rand(1, 3, H, W, generator=gen)
        x64 = x32.double()
        x8 = torch.rand(8, 3, H, W, generator=gen)
        model = Itti1998().eval()
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            scripted = torch.jit.script(model)
        ref_s, ref_what = _reference_seconds()
        load = os.getloadavg()[0] if hasattr(os, "getloadavg") else float("nan")
        print(
            f"itti1998 @ {H}x{W}, {threads} CPU thread(s) of {os.cpu_count()}, torch {torch.__version__}, "
            f"load average {load:.1f} (wall times are only meaningful on an idle machine)"
        )
        rows = []
        with torch.inference_mode():
            rows.append(("float32 eager, batch 1",) + _time(lambda: model(x32), 30))
            rows.append(("float32 TorchScript, batch 1",) + _time(lambda: scripted(x32), 30))
            rows.append(("float64 eager, batch 1",) + _time(lambda: model(x64), 15))
            med8, min8, cpu8 = _time(lambda: model(x8), 5, warmup=1)
            rows.append(("float32 eager, batch 8 (per frame)", med8 / 8, min8 / 8, cpu8 / 8))
        for name, med, best, cpu in rows:
            line = f"  {name:36s} {med:8.2f} ms/frame median, {best:8.2f} best, {cpu:8.2f} CPU"
            if ref_s is not None:
                line += f"   toolbox/ours = {ref_s * 1e3 / med:6.1f}x (median), {ref_s * 1e3 / best:6.1f}x (best)"
            print(line)
        if ref_s is not None:
            print(
                f"  reference: SaliencyToolbox makeSaliencyMap {ref_s * 1e3:.0f} ms/frame "
                f"({ref_what}, 2-core machine)"
            )
        else:
            print(f"  reference: unavailable ({ref_what})")
    finally:
        torch.set_num_threads(old)


if __name__ == "__main__":
    run(int(sys.argv[1]) if len(sys.argv) > 1 else 2)
