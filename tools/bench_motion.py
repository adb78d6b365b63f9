"""Benchmark of the motion channel's optical flow: ms per frame pair on the CPU.

For 512x256 and 1024x512 (W x H) RGB float32 frame pairs (a smooth random texture and the same
texture rotated by 2 degrees), prints the best-of-N wall time per pair of

- ``torch``: the default backend (``OpticalFlow()``, eager call through its compiled core),
- ``torch (scripted)``: ``torch.jit.script(OpticalFlow())``,
- ``DIS``: ``OpticalFlow("opencv-dis")`` (preset "medium"),
- ``Farneback``: ``OpticalFlow("opencv-farneback")``,

the ratios torch / DIS and torch / Farnebäck measured in the same run, the CPU time per pair and
the load average (other work on the machine inflates wall times; the ratios are steadier).
Budget of the torch flow inside the 10 frames/s AVSM1 model at 512x256: about 25 ms per pair.
"""
from __future__ import annotations

import math
import os
import sys
import time
from pathlib import Path

import torch
import torch.nn.functional as F

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from avsm_torch.motion import OpticalFlow  # noqa: E402

SIZES = [(256, 512), (512, 1024)]  # (H, W)


def _pair(h: int, w: int) -> tuple:
    g = torch.Generator().manual_seed(0)
    tex = torch.rand(1, 3, h // 6 + 1, w // 6 + 1, generator=g)
    f0 = F.interpolate(tex, size=(h, w), mode="bicubic", align_corners=False)
    f0 = (f0 + 0.05 * torch.rand(1, 3, h, w, generator=g)).clamp(0, 1)
    a = math.radians(2.0)
    theta = torch.tensor([[math.cos(a), -math.sin(a) * h / w, 0.0], [math.sin(a) * w / h, math.cos(a), 0.0]])
    grid = F.affine_grid(theta[None], (1, 3, h, w), align_corners=False)
    f1 = F.grid_sample(f0, grid, mode="bilinear", padding_mode="border", align_corners=False)
    return f0.contiguous(), f1.contiguous()


def _time(fn, f0, f1, repeats: int) -> tuple:
    """(best wall seconds, CPU seconds of that call) over ``repeats`` calls after one warm-up."""
    with torch.no_grad():
        fn(f0, f1)
        best, cpu = math.inf, math.inf
        for _ in range(repeats):
            c0, t0 = time.process_time(), time.perf_counter()
            fn(f0, f1)
            t1, c1 = time.perf_counter(), time.process_time()
            if t1 - t0 < best:
                best, cpu = t1 - t0, c1 - c0
    return best, cpu


def run(threads: int = 2) -> None:
    torch.set_num_threads(threads)
    try:
        import cv2

        cv2.setNumThreads(threads)
    except ImportError:  # pragma: no cover
        pass
    load = os.getloadavg()[0] if hasattr(os, "getloadavg") else float("nan")
    print(f"== motion: optical flow per frame pair, float32 RGB, CPU, {threads} threads (load average {load:.1f}) ==")
    methods = [
        ("torch", OpticalFlow()),
        ("torch (scripted)", torch.jit.script(OpticalFlow())),
        ("DIS", OpticalFlow("opencv-dis")),
        ("Farneback", OpticalFlow("opencv-farneback")),
    ]
    for h, w in SIZES:
        f0, f1 = _pair(h, w)
        repeats = 10 if h * w <= 256 * 512 else 5
        res = {name: _time(m, f0, f1, repeats) for name, m in methods}
        print(f"{w}x{h}:")
        for name, (sec, cpu) in res.items():
            print(f"  {name:<17} {sec * 1e3:8.1f} ms/pair  (CPU {cpu * 1e3:7.1f} ms)  {1 / sec:6.1f} pairs/s")
        t = res["torch"][0]
        print(
            f"  ratios: torch / DIS = {t / res['DIS'][0]:.2f}, torch / Farneback = {t / res['Farneback'][0]:.2f}, "
            f"scripted / torch = {res['torch (scripted)'][0] / t:.2f}",
            flush=True,
        )


if __name__ == "__main__":
    run(int(os.environ.get("AVSM_BENCH_THREADS", "2")))
