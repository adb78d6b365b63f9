"""Proto-object proposals on top of the russell2014 forward pass at 512 x 256 (W x H).

Prints the model's forward time, the proposer's time (grouping peaks + salient regions + NMS),
the proposals per image and per second, and the proposer's share of the forward time (target
< 10 %), all measured in this run. Run standalone (``python tools/bench_proposals.py``) or through
``tools/bench.py`` (``run(threads=2)``).
"""
from __future__ import annotations

import os
import statistics
import sys
import time
from pathlib import Path

import torch
import torch.nn.functional as F

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import avsm_torch  # noqa: E402
from avsm_torch.proposals import ProtoObjectProposer  # noqa: E402

H, W = 256, 512


def _scene(batch: int = 1) -> torch.Tensor:
    """A textured panorama with a dozen objects of different size, colour and contrast."""
    g = torch.Generator().manual_seed(0)
    low = F.interpolate(torch.rand(batch, 3, H // 16, W // 16, generator=g), size=(H, W), mode="bilinear", align_corners=False)
    img = 0.45 + 0.12 * (low - 0.5) + 0.05 * (torch.rand(batch, 3, H, W, generator=g) - 0.5)
    yy, xx = torch.meshgrid(torch.arange(H) + 0.5, torch.arange(W) + 0.5, indexing="ij")
    for _ in range(12):
        cx, cy = float(torch.rand(1, generator=g)) * W, float(torch.rand(1, generator=g)) * H
        r = 8 + 30 * float(torch.rand(1, generator=g))
        col = (torch.rand(3, generator=g) - 0.5) * 0.8
        m = ((xx - cx) ** 2 + (yy - cy) ** 2) <= r * r
        img[:, :, m] = (img[:, :, m] + col.view(1, 3, 1)).clamp(0.02, 0.98)
    return img.clamp(0, 1)


def _median_time(fn, repeat: int) -> float:
    ts = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        ts.append(time.perf_counter() - t0)
    return statistics.median(ts)


def run(threads: int = 2) -> None:
    torch.set_num_threads(threads)
    print(f"== proposals: ProtoObjectProposer on russell2014 at {W}x{H}, {threads} threads "
          f"(load average {os.getloadavg()[0]:.1f}) ==")
    model = avsm_torch.create_model("russell2014")
    proposer = ProtoObjectProposer(max_proposals=100)
    with torch.no_grad():
        for batch, repeat in ((1, 2), (2, 1)):  # the forward is seconds per image: few repeats
            x = _scene(batch)
            out = model(x)  # warm-up: builds the resampling matrices of this size
            t_fwd = _median_time(lambda: model(x), repeat)
            proposer(out, image_size=(H, W))
            t_prop = _median_time(lambda: proposer(out, image_size=(H, W)), 11)
            props = proposer(out, image_size=(H, W))
            k = sum(len(p["boxes"]) for p in props) / batch
            print(
                f"  batch {batch}: forward {1e3 * t_fwd / batch:8.1f} ms/image | proposer {1e3 * t_prop / batch:6.2f} ms/image "
                f"({k:.0f} proposals/image, {k * batch / t_prop:8.0f} proposals/s) | "
                f"share of the forward {100 * t_prop / t_fwd:5.2f} % (target < 10 %) | "
                f"end to end {k * batch / (t_fwd + t_prop):6.1f} proposals/s"
            )
        # what each candidate source costs (on the batch-2 maps)
        only_peaks = ProtoObjectProposer(max_proposals=100, thresholds=())
        only_regions = ProtoObjectProposer(max_proposals=100, thresholds=(0.75, 0.5))
        t_peaks = _median_time(lambda: only_peaks(out, image_size=(H, W)), 11)
        t_regions = _median_time(lambda: only_regions.propose(out.saliency, [], [H, W]), 11)
        t_peaks, t_regions = t_peaks / 2, t_regions / 2
        print(f"  parts (per image): grouping peaks + NMS {1e3 * t_peaks:.2f} ms, salient regions at two thresholds "
              f"(connected components in torch) {1e3 * t_regions:.2f} ms")


if __name__ == "__main__":
    run(int(sys.argv[1]) if len(sys.argv) > 1 else 2)
