"""I/O and display throughput at 512 x 256 (W x H): decode, encode, overlay, panel, map stacks.

These are the non-model parts of ``avsm run``'s end-to-end frame time. Run standalone
(``python tools/bench_io.py``) or through ``tools/bench.py`` (``run(threads=2)``).
"""
from __future__ import annotations

import statistics
import sys
import tempfile
import time
from pathlib import Path

import cv2
import numpy as np

H, W, FPS, N = 256, 512, 30.0, 240


def _frames(n: int):
    """A textured panorama drifting to the right (compresses like real footage, not noise)."""
    y, x = np.mgrid[0:H, 0:W].astype(np.float32)
    base = np.stack(
        [
            127 + 100 * np.sin(x / 17.0) * np.cos(y / 23.0),
            127 + 90 * np.sin((x + y) / 31.0),
            127 + 80 * np.cos(x / 9.0 - y / 13.0),
        ],
        axis=-1,
    ).astype(np.uint8)
    for j in range(n):
        yield np.ascontiguousarray(np.roll(base, 2 * j, axis=1))


def _level8_map(h: int = 23, w: int = 46) -> np.ndarray:
    """A level-8 sized map (of 256 x 512) like a saliency map: a few blobs and mild texture."""
    rng = np.random.default_rng(0)
    y, x = np.mgrid[0:h, 0:w].astype(np.float64)
    m = 0.04 * rng.random((h, w))
    for cy, cx, s, a in ((7, 10, 2.5, 1.0), (15, 33, 3.5, 0.8), (12, 22, 1.5, 0.5)):
        m += a * np.exp(-((y - cy) ** 2 + (x - cx) ** 2) / (2 * s * s))
    return (m / m.max()).astype(np.float32)


def _rate(fn, n: int, reps: int = 3) -> float:
    """Items per second of ``fn`` (which handles ``n`` items), best of ``reps`` runs."""
    best = float("inf")
    for _ in range(reps):
        t0 = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t0)
    return n / best


def _ms(fn, reps: int) -> float:
    fn()
    times = []
    for _ in range(reps):
        t0 = time.perf_counter()
        fn()
        times.append((time.perf_counter() - t0) * 1e3)
    return statistics.median(times)


def run(threads: int = 2) -> None:
    import torch

    from avsm_torch import viz
    from avsm_torch.io import MapStackWriter, VideoReader, VideoWriter

    cv2.setNumThreads(threads)
    torch.set_num_threads(threads)
    frames = list(_frames(N))
    print(f"bench_io: {W}x{H} frames, {N} frames at {FPS:g} fps, {threads} threads, OpenCV {cv2.__version__}")
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "clip.mp4"

        def encode():
            with VideoWriter(path, FPS, (H, W)) as w:
                for f in frames:
                    w.write(f)

        enc = _rate(encode, N)
        size_kb = path.stat().st_size / 1024

        def decode_raw():
            cap = cv2.VideoCapture(str(path), cv2.CAP_FFMPEG)
            n = 0
            while cap.read()[0]:
                n += 1
            cap.release()
            assert n == N

        raw = _rate(decode_raw, N)
        every = _rate(lambda: sum(1 for _ in VideoReader(path, rate=FPS)), N)
        n10 = VideoReader(path, rate=10.0).n_frames
        at10 = _rate(lambda: sum(1 for _ in VideoReader(path, rate=10.0)), n10)

        print(f"  encode  VideoWriter mp4v      : {enc:7.1f} frames/s  ({size_kb:.0f} KiB for {N} frames)")
        print(f"  decode  cv2 read (baseline)   : {raw:7.1f} frames/s")
        print(f"  decode  VideoReader, all      : {every:7.1f} frames/s  ({every / raw:.2f} x cv2 read: timestamps + RGB)")
        print(f"  decode  VideoReader @10 of 30 : {at10:7.1f} analysis frames/s  ({at10 * FPS / 10.0:.1f} source frames/s)")

        m8 = _level8_map()
        frame = frames[0]
        names = ["I", "C", "O", "M", "A", "VSM", "ASM", "AVSM1"]
        maps = {n: np.roll(m8, i, axis=1) for i, n in enumerate(names)}
        t_heat = _ms(lambda: viz.heatmap(m8, size=(H, W)), 30)
        t_over = _ms(lambda: viz.overlay(frame, m8, vmin=0.0, vmax=1.0), 30)
        t_panel = _ms(lambda: viz.panel(frame, maps, ncols=3, tile_width=320, contours=["VSM", "ASM", "AVSM1"]), 15)
        print(f"  viz     heatmap 23x46 -> {W}x{H}: {t_heat:7.2f} ms/frame")
        print(f"  viz     overlay + 0.75 contour : {t_over:7.2f} ms/frame")
        print(f"  viz     panel 3x3 (tile 320)   : {t_panel:7.2f} ms/frame")

        def stack():
            with MapStackWriter(Path(tmp) / "m.npy", (23, 46)) as w:
                for _ in range(1000):
                    w.write(m8)

        t_stack = _ms(stack, 3) / 1000.0
        print(f"  write   MapStackWriter 23x46   : {t_stack * 1e3:7.1f} us/frame")

        big = viz.panel(frame, maps, ncols=3, tile_width=320)
        n_big = 60

        def encode_panel():
            with VideoWriter(Path(tmp) / "panel.mp4", 10.0, big.shape[:2]) as w:
                for _ in range(n_big):
                    w.write(big)

        enc_panel = _rate(encode_panel, n_big, reps=2)
        print(f"  encode  panel {big.shape[1]}x{big.shape[0]} mp4v     : {enc_panel:7.1f} frames/s")
        parts = {
            "decode": 1e3 / at10,
            "overlay": t_over,
            "panel": t_panel,
            "encode overlay.mp4": 1e3 / enc,
            "encode panel.mp4": 1e3 / enc_panel,
            "5 map stacks": 5 * t_stack,
        }
        total = sum(parts.values())
        print(
            f"  total   I/O + display per analysis frame: {total:.1f} ms -> at most {1e3 / total:.1f} frames/s "
            "before the model; shares: " + ", ".join(f"{k} {100 * v / total:.0f} %" for k, v in parts.items())
        )


if __name__ == "__main__":
    sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # run from a checkout
    run()
