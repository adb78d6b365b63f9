"""Scaling benchmark of the proto-object models: time and memory from thumbnails to 4K panoramas.

    python tools/bench.py core                               # russell2014 + avsm1, float32, 2 threads
    python tools/bench_core.py --models russell2014 --sizes 480x640,960x1280 --dtype float64
    python tools/bench_core.py --baseline 21736d4 --baseline-max-mp 1.3   # old code beside the new

For every model and frame size it prints ms/frame (the fastest of a few calls after a warm-up:
on a shared machine, noise only ever adds time; two calls from 1 MP: on the largest frames the
first call after the warm-up still grows the heap, the second runs as a video's frames do),
ms per megapixel, the peak resident memory of a fresh process that ran only that size, and, where
``../shared/reference/visual/manifest.json`` records ``octave_seconds`` for that size, the speed-up
over the original MATLAB reference under GNU Octave. Each size runs in its own subprocess, so the
peak memory is that size's own. ``--baseline REV`` runs the same measurement on another git
revision (checked out into a temporary worktree) in the same run, up to ``--baseline-max-mp``
megapixels (the code before the speed work takes minutes per frame beyond ~1 MP), and prints the
ratio. The per-stage shares come from the ``avsm.*`` profiler labels the modules carry.
``torch-ops ms`` is the same size with ``AVSM_NATIVE=0``: the core's pixel-local chains as torch
operators instead of the numba kernels (``avsm_torch.proto.native``), with the ratio.
The ``torch.compile`` path (``--no-compile`` leaves it out) gets two columns: its first call
(compile time included) and its steady state; it runs with ``AVSM_NATIVE=0``, because on the CPU
the native kernels take precedence over the compiled chains (``compile=True`` serves CUDA and
machines without numba).
avsm1 runs on a frame, the next frame (the panorama turned by 3 pixels) and 64-microphone audio.
"""
from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Dict, List, Optional, Tuple

ROOT = Path(__file__).resolve().parents[1]
SIZES = "128x256,240x320,256x512,480x640,512x1024,960x1280,960x1920,1920x3840"
#: The last commit before the speed work (the first complete version), the default baseline.
BASELINE = "21736d4"
#: Each worker tunes glibc's allocator as its revision's own ``avsm`` command does at start
#: (:func:`avsm_torch.pipeline.allocator.tune_allocator`, where that revision has it);
#: ``--no-tune-allocator`` leaves glibc's defaults everywhere.
TUNE_ALLOCATOR = True

WORKER = r'''
import json, resource, statistics, sys, time
sys.path.insert(0, sys.argv[1])
tuned = False
if sys.argv[10] == "1":  # the allocator as that revision's own `avsm` command sets it, where it does
    try:
        from avsm_torch.pipeline.allocator import tune_allocator
        tuned = bool(tune_allocator())
    except ImportError:
        pass
import torch
import avsm_torch
name, h, w, dtype, threads, repeats, compile_ = sys.argv[2], int(sys.argv[3]), int(sys.argv[4]), sys.argv[5], int(sys.argv[6]), int(sys.argv[7]), sys.argv[8] == "1"
shares_wanted = sys.argv[9] == "1"
torch.set_num_threads(threads)
dt = getattr(torch, dtype)
kw = {"compile": True} if compile_ else {}
m = avsm_torch.create_model(name, **kw).to(dt)
g = torch.Generator().manual_seed(0)
x = torch.rand(1, 3, h // 8 + 1, w // 8 + 1, generator=g)
x = torch.nn.functional.interpolate(x, size=(h, w), mode="bilinear", align_corners=False)
x = (x + 0.05 * torch.rand(1, 3, h, w, generator=g)).clamp(0, 1).to(dt)
if name.startswith("russell") or name.startswith("itti"):
    call = lambda: m(x)
else:
    nxt = torch.roll(x, shifts=3, dims=-1)
    mics = torch.randn(1, 64, 4410, generator=g).to(dt)
    call = lambda: m(x, next_frame=nxt, mics=mics)
out = {"tuned": tuned}
with torch.no_grad():
    t0 = time.perf_counter(); call(); out["first_s"] = time.perf_counter() - t0
    ts = []
    for _ in range(repeats):
        t0 = time.perf_counter(); call(); ts.append(time.perf_counter() - t0)
    out["seconds"] = min(ts)
    if shares_wanted:
        from collections import defaultdict
        from torch.profiler import ProfilerActivity, profile
        with profile(activities=[ProfilerActivity.CPU]) as prof:
            call()
        tot = defaultdict(float)
        for e in prof.key_averages():
            if e.key.startswith("avsm."):
                tot[e.key[5:]] += e.cpu_time_total / 1000.0
        out["shares"] = dict(tot)
out["rss_mb"] = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0
print("RESULT " + json.dumps(out))
'''


def _image(h: int, w: int, device: str = "cpu", batch: int = 1):
    """The benchmark frame: smooth random colour texture plus a little noise, (B, 3, H, W) in [0, 1]."""
    import torch

    g = torch.Generator().manual_seed(0)
    x = torch.rand(batch, 3, h // 8 + 1, w // 8 + 1, generator=g)
    x = torch.nn.functional.interpolate(x, size=(h, w), mode="bilinear", align_corners=False)
    return (x + 0.05 * torch.rand(batch, 3, h, w, generator=g)).clamp(0, 1).to(device)


def time_model(model, x, repeats: int = 5, sync=None) -> float:
    """Seconds of the fastest of ``repeats`` calls of ``model(x)`` (after one warm-up call)."""
    import torch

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
    return min(times)


def _reference_seconds() -> Dict[Tuple[int, int], Tuple[str, float]]:
    shared = Path(os.environ.get("AVSM_SHARED", ROOT.parent / "shared"))
    path = shared / "reference" / "visual" / "manifest.json"
    if not path.exists():
        return {}
    cases = json.loads(path.read_text())["cases"]
    return {tuple(v["shape"][:2]): (k, v["octave_seconds"]) for k, v in cases.items() if "octave_seconds" in v}


def measure(tree: Path, name: str, h: int, w: int, dtype: str, threads: int, compile_: bool = False,
            shares: bool = False, timeout: Optional[float] = None, native: bool = True) -> Optional[dict]:
    """One size in a fresh subprocess on the package in ``tree``; None if it failed or timed out.
    ``native=False`` runs it with ``AVSM_NATIVE=0`` (the torch operators, or inductor's chains
    with ``compile_``, instead of the numba kernels)."""
    px = h * w
    # two timed calls at least: the first call after the warm-up still grows the heap on the
    # largest frames (3840x1920: 830 thousand page faults and 2.8 s of system time in it, none
    # in the next), and a video's frames run in that steady state
    repeats = 5 if px <= 200_000 else 3 if px <= 1_000_000 else 2
    args = [sys.executable, "-c", WORKER, str(tree), name, str(h), str(w), dtype, str(threads), str(repeats),
            "1" if compile_ else "0", "1" if shares else "0", "1" if TUNE_ALLOCATOR else "0"]
    try:
        env = dict(os.environ)
        if not native:
            env["AVSM_NATIVE"] = "0"
        res = subprocess.run(args, capture_output=True, text=True, timeout=timeout, env=env)
    except subprocess.TimeoutExpired:
        return {"error": f"timed out after {timeout:.0f} s"}
    for line in res.stdout.splitlines():
        if line.startswith("RESULT "):
            return json.loads(line[7:])
    tail = (res.stderr.strip().splitlines() or ["?"])[-1]
    return {"error": tail[:120]}


def _sizes(text: str) -> List[Tuple[int, int]]:
    out = []
    for item in text.split(","):
        h, w = item.lower().split("x")
        out.append((int(h), int(w)))
    return out


def _worktree(rev: str, where: Path) -> Path:
    tree = where / "baseline"
    subprocess.run(["git", "-C", str(ROOT), "worktree", "add", "--detach", "--quiet", str(tree), rev], check=True)
    return tree


def report(models: List[str], sizes: List[Tuple[int, int]], dtype: str, threads: int, baseline: Optional[str],
           baseline_max_mp: float, compile_: bool, timeout: float) -> None:
    refs = _reference_seconds()
    with tempfile.TemporaryDirectory(prefix="avsm-bench-") as tmp:
        old_tree = _worktree(baseline, Path(tmp)) if baseline else None
        try:
            for name in models:
                print(f"== {name}, {dtype}, CPU, {threads} threads"
                      + (f"; baseline {baseline} up to {baseline_max_mp} MP" if baseline else "")
                      + ("; glibc allocator tuned as each revision's `avsm` does" if TUNE_ALLOCATOR else "; glibc allocator defaults") + " ==")
                head = f"{'size':>10} {'MP':>6} {'ms/frame':>10} {'ms/MP':>8} {'peak RSS':>9}"
                if baseline:
                    head += f" {'baseline ms':>12} {'speed-up':>9}"
                head += f" {'torch-ops ms':>12} {'native x':>8}"
                if compile_:
                    head += f" {'compile s':>10} {'compiled ms':>12}"
                print(head + "   vs reference (Octave)")
                per_mp = []
                for h, w in sizes:
                    mp = h * w / 1e6
                    r = measure(ROOT, name, h, w, dtype, threads, timeout=timeout)
                    if r is None or "error" in r:
                        print(f"{h}x{w:<5} {mp:6.2f}  failed: {r.get('error') if r else '?'}", flush=True)
                        continue
                    ms = 1000 * r["seconds"]
                    per_mp.append((mp, ms / mp))
                    line = f"{h:>4}x{w:<5} {mp:6.2f} {ms:10.1f} {ms / mp:8.1f} {r['rss_mb']:7.0f}MB"
                    if baseline:
                        if mp <= baseline_max_mp:
                            b = measure(old_tree, name, h, w, dtype, threads, timeout=timeout)
                            if b is not None and "error" not in b:
                                line += f" {1000 * b['seconds']:12.1f} {b['seconds'] / r['seconds']:8.2f}x"
                            else:
                                line += f" {'(' + (b or {}).get('error', 'failed')[:10] + ')':>12} {'':>9}"
                        else:
                            line += f" {'-':>12} {'':>9}"
                    t = measure(ROOT, name, h, w, dtype, threads, timeout=timeout, native=False)
                    if t is not None and "error" not in t:
                        line += f" {1000 * t['seconds']:12.1f} {t['seconds'] / r['seconds']:7.2f}x"
                    else:
                        line += f" {'failed':>12} {'':>8}"
                    if compile_:
                        c = measure(ROOT, name, h, w, dtype, threads, compile_=True, timeout=timeout, native=False)
                        if c is not None and "error" not in c:
                            line += f" {c['first_s']:10.1f} {1000 * c['seconds']:12.1f}"
                        else:
                            line += f" {'failed':>10} {'':>12}"
                    if (h, w) in refs and name == "russell2014":
                        case, sec = refs[(h, w)]
                        line += f"   {case}: {sec:.1f} s -> x{sec / r['seconds']:.1f}"
                    print(line, flush=True)
                if per_mp:
                    lo = min(v for _, v in per_mp)
                    hi = max(v for _, v in per_mp)
                    big = [v for mp, v in per_mp if mp >= 0.3]
                    print(f"ms per MP: {lo:.0f} .. {hi:.0f}"
                          + (f"; from 0.3 MP up: {min(big):.0f} .. {max(big):.0f} (ratio {max(big) / min(big):.2f})" if big else ""))
                shares_size = (480, 640) if name == "russell2014" else (256, 512)
                r = measure(ROOT, name, *shares_size, dtype, threads, shares=True, timeout=timeout)
                if r and "shares" in r:
                    outer = {k: v for k, v in r["shares"].items() if not k.startswith("bo.")}
                    total = sum(outer.values())
                    print(f"stage shares at {shares_size[0]}x{shares_size[1]} (profiler, inclusive CPU ms):")
                    for k, v in sorted(outer.items(), key=lambda kv: -kv[1]):
                        print(f"  {k:<20} {v:8.1f} ms  {100 * v / total:5.1f} %")
                    for k, v in sorted(r["shares"].items()):
                        if k.startswith("bo."):
                            print(f"    {k:<18} {v:8.1f} ms")
                print(flush=True)
        finally:
            if old_tree is not None:
                subprocess.run(["git", "-C", str(ROOT), "worktree", "remove", "--force", str(old_tree)], check=False)


def gpu_report() -> None:
    import torch

    if not torch.cuda.is_available():
        print("GPU: none (CUDA not available); batch-8 figures skipped")
        return
    sys.path.insert(0, str(ROOT))
    import avsm_torch

    for name in ("russell2014", "avsm1"):
        m = avsm_torch.create_model(name).cuda()
        for h, w in ((512, 1024), (960, 1920)):
            x = torch.rand(8, 3, h, w, device="cuda")
            nxt = torch.roll(x, 3, -1)
            mics = torch.randn(8, 64, 4410, device="cuda")
            call = (lambda: m(x)) if name == "russell2014" else (lambda: m(x, next_frame=nxt, mics=mics))
            with torch.no_grad():
                call()
                torch.cuda.synchronize()
                ts = []
                for _ in range(3):
                    t0 = time.perf_counter()
                    call()
                    torch.cuda.synchronize()
                    ts.append(time.perf_counter() - t0)
            sec = statistics.median(ts)
            print(f"GPU {torch.cuda.get_device_name()} {name} batch 8 {w}x{h}: {8 / sec:.1f} frames/s")


def run(threads: int = 2, argv: Optional[List[str]] = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--models", default="russell2014,avsm1")
    ap.add_argument("--sizes", default=SIZES, help=f"HxW list (default {SIZES})")
    ap.add_argument("--dtype", default="float32", choices=["float32", "float64"])
    ap.add_argument("--threads", type=int, default=threads)
    ap.add_argument("--baseline", default=BASELINE, help=f"git revision to compare with (default {BASELINE}; '' for none)")
    ap.add_argument("--baseline-max-mp", type=float, default=0.35, help="largest size (MP) the baseline runs at (default 0.35)")
    ap.add_argument("--compile", action=argparse.BooleanOptionalAction, default=True,
                    help="also time create_model(..., compile=True): compile time (first call) and steady state (default on)")
    ap.add_argument("--tune-allocator", action=argparse.BooleanOptionalAction, default=True,
                    help="tune glibc's allocator in each worker as that revision's `avsm` command does (default: on)")
    ap.add_argument("--timeout", type=float, default=900.0, help="seconds allowed per size and code version")
    a = ap.parse_args(argv if argv is not None else [])
    global TUNE_ALLOCATOR
    TUNE_ALLOCATOR = bool(a.tune_allocator)
    report([m for m in a.models.split(",") if m], _sizes(a.sizes), a.dtype, a.threads, a.baseline or None,
           a.baseline_max_mp, a.compile, a.timeout)
    gpu_report()


if __name__ == "__main__":
    run(int(os.environ.get("AVSM_BENCH_THREADS", "2")), sys.argv[1:])
