"""Audio channel throughput: SHB beamformer and array encoder at the seed's settings.

Order 7, 64 x 128 (colatitude x azimuth) grid, 4410-sample frames at 44.1 kHz (10 frames/s of
video), band 300-6500 Hz (bins 30..650). Frames are batched the way a video pipeline feeds them:
one batch = one second of video (10 frames), plus batch 1 (frame-by-frame, lowest latency) and
batch 30 for reference. Targets on 2 CPU threads: beamformer >= 500 frames/s, encoder +
beamformer for 64 microphones >= 200 frames/s.

The baseline measured in the same run is the dense quadratic form v(Ω)ᵀ R v(Ω) over all 8192
directions (one (8192 x 64) steering matrix); the module uses its exact separable factorisation.

Run standalone (``python tools/bench_audio.py``) or through ``tools/bench.py`` (``run(threads=2)``).
"""
from __future__ import annotations

import os
import statistics
import sys
import time
from pathlib import Path
from typing import Callable

import torch

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from avsm_torch.audio import ArrayGeometry, AudioBeamformer, SphereToImage, SphericalArrayEncoder  # noqa: E402

FS, T, ORDER = 44100, 4410, 7


def _rate(fn: Callable[[], object], frames_per_call: int, min_time: float = 0.4, rounds: int = 5) -> float:
    """Median frames/s over ``rounds`` timing rounds of at least ``min_time`` seconds each."""
    fn()
    fn()
    rates = []
    for _ in range(rounds):
        n, t0 = 0, time.perf_counter()
        while True:
            fn()
            n += 1
            dt = time.perf_counter() - t0
            if dt >= min_time:
                break
        rates.append(n * frames_per_call / dt)
    return statistics.median(rates)


def run(threads: int = 2) -> None:
    torch.set_num_threads(threads)
    gen = torch.Generator().manual_seed(0)
    geom = ArrayGeometry.preset("visisonics64")
    enc = SphericalArrayEncoder(geom, ORDER, FS)
    bf = AudioBeamformer(ORDER, FS)
    warp = SphereToImage(256, 512, "equirectangular")
    dense_v = bf.steering()
    load = os.getloadavg()[0] if hasattr(os, "getloadavg") else float("nan")
    print(f"[audio] torch {torch.__version__}, {threads} threads, load average {load:.1f}; order {ORDER}, "
          f"grid {bf.n_el}x{bf.n_az}, frames {T} samples @ {FS} Hz, band bins 30..650")
    with torch.inference_mode():
        for batch in (1, 10, 30):
            sh = torch.randn(batch, (ORDER + 1) ** 2, T, generator=gen)
            mics = torch.randn(batch, geom.num_mics, T, generator=gen)
            r = bf.covariance(sh)

            def dense() -> torch.Tensor:
                rr = bf.covariance(sh)
                vr = torch.matmul(dense_v, rr.permute(1, 0, 2).reshape(rr.shape[1], -1)).reshape(dense_v.shape[0], batch, -1)
                return torch.matmul(vr, dense_v.unsqueeze(-1))

            fps_bf = _rate(lambda: bf(sh), batch)
            fps_dense = _rate(dense, batch)
            fps_quad = _rate(lambda: bf.power_from_covariance(r), batch)
            fps_enc = _rate(lambda: enc(mics), batch)
            fps_chain = _rate(lambda: bf(enc(mics)), batch)
            fps_full = _rate(lambda: warp(bf(enc(mics))), batch)
            tag = " (one second of video per batch)" if batch == 10 else ""
            print(f"[audio] batch {batch:2d}{tag}: beamformer {fps_bf:7.0f} frames/s (target 500; dense-steering baseline "
                  f"{fps_dense:6.0f}, x{fps_bf / fps_dense:.1f}; map from covariance alone {fps_quad:7.0f}/s) | "
                  f"encoder {fps_enc:6.0f}/s | encoder+beamformer 64 mics {fps_chain:6.0f} frames/s (target 200) | "
                  f"+ SphereToImage 256x512 {fps_full:6.0f}/s")


if __name__ == "__main__":
    run(int(sys.argv[1]) if len(sys.argv) > 1 else 2)
