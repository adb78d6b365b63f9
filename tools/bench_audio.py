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
import sys
import time
from pathlib import Path
from typing import Callable, Tuple

import torch

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from avsm_torch.audio import ArrayGeometry, AudioBeamformer, SphereToImage, SphericalArrayEncoder  # noqa: E402

FS, T, ORDER = 44100, 4410, 7


def _rate(fn: Callable[[], object], frames_per_call: int, min_time: float = 0.25, rounds: int = 9) -> Tuple[float, float]:
    """(wall-clock frames/s, frames per CPU-second of this process) of the best of ``rounds`` rounds
    of at least ``min_time`` s each (best-of-N: the round least disturbed by other load on the
    machine; with T threads, wall rate <= T x CPU rate)."""
    fn()
    fn()
    rates, cpu_rates = [], []
    for _ in range(rounds):
        n, t0, c0 = 0, time.perf_counter(), time.process_time()
        while True:
            fn()
            n += 1
            dt = time.perf_counter() - t0
            if dt >= min_time:
                break
        rates.append(n * frames_per_call / dt)
        cpu_rates.append(n * frames_per_call / max(time.process_time() - c0, 1e-9))
    best = max(range(rounds), key=lambda i: rates[i])
    return rates[best], cpu_rates[best]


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
    if load > (os.cpu_count() or 1) - 0.5:
        print(f"[audio] note: the machine is busy (load {load:.1f} on {os.cpu_count()} CPUs): wall-clock rates are "
              "lower bounds; the per-CPU-second rates are the cost of the work itself")
    with torch.inference_mode():
        for batch in (1, 10, 30):
            sh = torch.randn(batch, (ORDER + 1) ** 2, T, generator=gen)
            mics = torch.randn(batch, geom.num_mics, T, generator=gen)
            r = bf.covariance(sh)

            def dense() -> torch.Tensor:
                rr = bf.covariance(sh)
                vr = torch.matmul(dense_v, rr.permute(1, 0, 2).reshape(rr.shape[1], -1)).reshape(dense_v.shape[0], batch, -1)
                return torch.matmul(vr, dense_v.unsqueeze(-1))

            fps_bf, cpu_bf = _rate(lambda: bf(sh), batch)
            fps_dense, _ = _rate(dense, batch)
            fps_quad, _ = _rate(lambda: bf.power_from_covariance(r), batch)
            fps_enc, _ = _rate(lambda: enc(mics), batch)
            fps_chain, cpu_chain = _rate(lambda: bf(enc(mics)), batch)
            fps_fused, cpu_fused = _rate(lambda: bf.power_from_covariance(bf.covariance_from_spectrum(*enc.band_spectrum(mics), T)), batch)
            fps_full, _ = _rate(lambda: warp(bf(enc(mics))), batch)
            tag = " (= one second of video)" if batch == 10 else ""
            print(f"[audio] batch {batch:2d}{tag}: beamformer {fps_bf:6.0f} frames/s (target 500; {cpu_bf:5.0f} per CPU-s; "
                  f"dense-steering baseline {fps_dense:5.0f}/s -> x{fps_bf / fps_dense:.1f}; map from R alone {fps_quad:6.0f}/s)")
            print(f"[audio] batch {batch:2d}{tag}: encoder 64 mics {fps_enc:6.0f}/s | encoder+beamformer {fps_chain:6.0f} frames/s "
                  f"(target 200; {cpu_chain:5.0f} per CPU-s; fused spectrum path {fps_fused:6.0f}/s, {cpu_fused:5.0f} per CPU-s) | "
                  f"+ SphereToImage 256x512 {fps_full:6.0f}/s")

if __name__ == "__main__":
    run(int(sys.argv[1]) if len(sys.argv) > 1 else 2)
