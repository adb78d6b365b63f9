"""Benchmark of the motion channel's optical flow: ms per frame pair on the CPU.

For 512x256 and 1024x512 (W x H) RGB float32 frame pairs (a smooth random texture and the same
texture rotated by 2 degrees), prints the best-of-N wall time per pair of

- ``torch``: the default backend (``OpticalFlow()``, eager call through its compiled core),
- ``torch (scripted)``: ``torch.jit.script(OpticalFlow())``,
- ``DIS``: ``OpticalFlow("opencv-dis")`` (preset "medium"),
- ``Farneback``: ``OpticalFlow("opencv-farneback")``,

the ratios torch / DIS and torch / Farnebäck measured in the same run, the single-thread CPU time
per pair and the load average (other work on the machine inflates wall times, most of all for
many small multi-threaded torch ops; the single-thread CPU times and the ratios are steadier).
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

from avsm_torch.flow.motion import OpticalFlow  # noqa: E402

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


def _time(fn, f0, f1, repeats: int, warmup: int = 3) -> tuple:
    """(best wall seconds, best process CPU seconds) over ``repeats`` calls after ``warmup`` calls."""
    with torch.no_grad():
        for _ in range(warmup):  # (TorchScript's profiling executor optimises on the 2nd/3rd call)
            fn(f0, f1)
        wall, cpu = math.inf, math.inf
        for _ in range(repeats):
            c0, t0 = time.process_time(), time.perf_counter()
            fn(f0, f1)
            t1, c1 = time.perf_counter(), time.process_time()
            wall, cpu = min(wall, t1 - t0), min(cpu, c1 - c0)
    return wall, cpu


def _set_threads(n: int) -> None:
    torch.set_num_threads(n)
    try:
        import cv2

        cv2.setNumThreads(n if n > 1 else 0)  # 0: OpenCV runs in the calling thread
    except ImportError:  # pragma: no cover
        pass


def run(threads: int = 2) -> None:
    load = os.getloadavg()[0] if hasattr(os, "getloadavg") else float("nan")
    print(
        f"== motion: optical flow per frame pair, float32 RGB, CPU (load average {load:.1f}) ==\n"
        f"   wall: best of N with {threads} threads; cpu1: best CPU time of one call on 1 thread "
        "(steadier than wall time on a busy machine)"
    )
    methods = [
        ("torch", OpticalFlow()),
        ("torch (scripted)", torch.jit.script(OpticalFlow())),
        ("DIS", OpticalFlow("opencv-dis")),
        ("Farneback", OpticalFlow("opencv-farneback")),
    ]
    for h, w in SIZES:
        f0, f1 = _pair(h, w)
        repeats = 10 if h * w <= 256 * 512 else 5
        _set_threads(threads)
        wall = {name: _time(m, f0, f1, repeats)[0] for name, m in methods}
        _set_threads(1)
        cpu1 = {name: _time(m, f0, f1, repeats)[1] for name, m in methods}
        _set_threads(threads)
        print(f"{w}x{h}:")
        for name, _ in methods:
            print(f"  {name:<17} wall {wall[name] * 1e3:7.1f} ms/pair ({1 / wall[name]:5.1f} pairs/s)   cpu1 {cpu1[name] * 1e3:7.1f} ms")
        print(
            f"  ratios torch / DIS: wall {wall['torch'] / wall['DIS']:.2f}, cpu1 {cpu1['torch'] / cpu1['DIS']:.2f};  "
            f"torch / Farneback: wall {wall['torch'] / wall['Farneback']:.2f}, cpu1 {cpu1['torch'] / cpu1['Farneback']:.2f}",
            flush=True,
        )


if __name__ == "__main__":
    run(int(os.environ.get("AVSM_BENCH_THREADS", "2")))
