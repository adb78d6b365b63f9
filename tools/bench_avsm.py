"""Benchmark of AVSM1 end to end: five channels, torch-native flow, order-7 audio from 64 mics.

Prints frames/s at 512×256 and 1024×512 on the CPU (2 threads by default) and the share of each
stage (from the ``avsm.*`` profiler labels of the modules), against the camera's 10 frames/s.
"""
from __future__ import annotations

import os
import sys
from collections import defaultdict
from pathlib import Path

import torch

sys.path.insert(0, str(Path(__file__).resolve().parent))
sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import avsm_torch  # noqa: E402
from bench_core import _image, time_model  # noqa: E402

SIZES = [(256, 512), (512, 1024)]


def _inputs(h: int, w: int):
    f0 = _image(h, w)
    f1 = torch.roll(f0, shifts=3, dims=-1)  # the whole panorama turns by 3 pixels
    g = torch.Generator().manual_seed(1)
    mics = torch.randn(1, 64, 4410, generator=g)
    return f0, f1, mics


def run(threads: int = 2) -> None:
    torch.set_num_threads(threads)
    model = avsm_torch.create_model("avsm1")
    print(f"== avsm1 end to end (I, C, O, M torch flow, A from 64 mics at order 7), float32, {threads} threads ==")
    for h, w in SIZES:
        f0, f1, mics = _inputs(h, w)
        sec = time_model(lambda x: model(x, next_frame=f1, mics=mics), f0, repeats=3)
        print(f"{w}x{h}: {sec * 1000:8.1f} ms/frame = {1 / sec:5.2f} frames/s (camera: 10 frames/s -> x{1 / sec / 10:.2f})", flush=True)
    from torch.profiler import ProfilerActivity, profile

    f0, f1, mics = _inputs(256, 512)
    with torch.no_grad():
        model(f0, next_frame=f1, mics=mics)
        with profile(activities=[ProfilerActivity.CPU]) as prof:
            model(f0, next_frame=f1, mics=mics)
    totals = defaultdict(float)
    for evt in prof.key_averages():
        if evt.key.startswith("avsm.") and not evt.key.startswith("avsm.bo."):
            totals[evt.key[5:]] += evt.cpu_time_total / 1000.0
    total = sum(totals.values())
    print("stage shares at 512x256 (profiler, inclusive ms):")
    for k, v in sorted(totals.items(), key=lambda kv: -kv[1]):
        print(f"  {k:<20} {v:8.1f} ms  {100 * v / total:5.1f} %")


if __name__ == "__main__":
    run(int(os.environ.get("AVSM_BENCH_THREADS", "2")))
