"""Benchmark of the russell2014 core: ms/frame on the CPU (2 threads) and stage shares.

Prints the median wall time per frame at 480×640, 256×512 and 512×1024 in float32, the ratio to
the original MATLAB reference under GNU Octave for the same case (the manifest's
``octave_seconds`` of the 480×640 reference test image), the share of each stage (from the
``avsm.*`` profiler labels the modules carry), and batch-8 figures on a GPU when one is present.
"""
from __future__ import annotations

import json
import os
import statistics
import sys
import time
from collections import defaultdict
from pathlib import Path

import torch

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

import avsm_torch  # noqa: E402

SIZES = [(480, 640), (256, 512), (512, 1024)]


def _shared() -> Path:
    return Path(os.environ.get("AVSM_SHARED", ROOT.parent / "shared"))


def _reference_seconds() -> dict:
    path = _shared() / "reference" / "visual" / "manifest.json"
    if not path.exists():
        return {}
    cases = json.loads(path.read_text())["cases"]
    return {tuple(v["shape"][:2]): (k, v["octave_seconds"]) for k, v in cases.items() if "octave_seconds" in v}


def _image(h: int, w: int, device: str = "cpu", batch: int = 1) -> torch.Tensor:
    g = torch.Generator().manual_seed(0)
    x = torch.rand(batch, 3, h // 8 + 1, w // 8 + 1, generator=g)
    x = torch.nn.functional.interpolate(x, size=(h, w), mode="bilinear", align_corners=False)
    return (x + 0.05 * torch.rand(batch, 3, h, w, generator=g)).to(device)


def time_model(model, x, repeats: int = 5, sync=None) -> float:
    """Median seconds per call (after one warm-up call)."""
    with torch.no_grad():
        model(x)
        times = []
        for _ in range(repeats):
            if sync:
                sync()
            t0 = time.perf_counter()
            model(x)
            if sync:
                sync()
            times.append(time.perf_counter() - t0)
    return statistics.median(times)


def stage_shares(model, x) -> dict:
    """Self CPU time per ``avsm.*`` stage label (ms), from torch.profiler."""
    from torch.profiler import ProfilerActivity, profile

    with torch.no_grad():
        model(x)
        with profile(activities=[ProfilerActivity.CPU]) as prof:
            model(x)
    totals = defaultdict(float)
    for evt in prof.key_averages():
        if evt.key.startswith("avsm."):
            totals[evt.key] += evt.cpu_time_total / 1000.0
    return dict(totals)


def run(threads: int = 2) -> None:
    torch.set_num_threads(threads)
    refs = _reference_seconds()
    model = avsm_torch.create_model("russell2014")
    print(f"== russell2014, float32, CPU, {threads} threads ==")
    for h, w in SIZES:
        x = _image(h, w)
        sec = time_model(model, x, repeats=3 if h * w > 400_000 else 5)
        line = f"{h}x{w}: {sec * 1000:8.1f} ms/frame ({1 / sec:5.2f} frames/s)"
        if (h, w) in refs:
            case, oct_s = refs[(h, w)]
            line += f"   reference (Octave, {case}): {oct_s:.2f} s -> speed-up x{oct_s / sec:.1f}"
        print(line, flush=True)
    x = _image(480, 640)
    shares = stage_shares(model, x)
    outer = {k: v for k, v in shares.items() if not k.startswith("avsm.bo.")}
    total = sum(outer.values())
    print("stage shares at 480x640 (profiler, inclusive ms):")
    for k, v in sorted(outer.items(), key=lambda kv: -kv[1]):
        print(f"  {k[5:]:<20} {v:8.1f} ms  {100 * v / total:5.1f} %")
    for k, v in sorted(shares.items()):
        if k.startswith("avsm.bo."):
            print(f"    {k[5:]:<18} {v:8.1f} ms")
    if torch.cuda.is_available():
        m = avsm_torch.create_model("russell2014").cuda()
        for h, w in SIZES:
            x = _image(h, w, "cuda", batch=8)
            sec = time_model(m, x, sync=torch.cuda.synchronize)
            print(f"GPU batch 8 {h}x{w}: {sec * 1000 / 8:.2f} ms/frame ({8 / sec:.1f} frames/s)")


if __name__ == "__main__":
    run(int(os.environ.get("AVSM_BENCH_THREADS", "2")))
