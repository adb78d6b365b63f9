"""Benchmark of ``avsm run`` end to end on the audio-visual demo scene at 512×256.

Decode (OpenCV) + audio hops (64-microphone WAV read hop by hop) + AVSM1 (features, motion,
SH encoder/beamformer, proto-object core, fusion) + proposals + rendering (overlay and panel) +
encoding (two MP4s, five NPY stacks, JSONL), as ``avsm run VIDEO --audio mics64.wav
--audio-format mics --array layout.json --save-maps --proposals`` does it. Prints frames/s of the
streaming loop and each part's share of the loop time, plus the one-off costs (model build,
writing timeline and summary). A few frames only, so it finishes in a couple of minutes.

    python tools/bench_run.py            # or: from tools.bench_run import run; run(threads=2)
"""
from __future__ import annotations

import os
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

SIZE = (256, 512)
SECONDS = 0.8  # 8 analysis frames at 10 frames/s
PARTS = ("decode", "audio_read", "model", "proposals", "render", "encode")


def run(threads: int = 2, with_baseline: bool = True) -> None:
    """Print ``avsm run`` end-to-end frames/s and the share of each part (``threads`` torch threads),
    then the same figure for the code before the speed work (:func:`baseline`)."""
    import torch

    from avsm_torch.synthetic.av_scene import make_av_demo
    from avsm_torch.pipeline import run_video

    torch.set_num_threads(int(threads))
    load = os.getloadavg()[0] if hasattr(os, "getloadavg") else float("nan")
    with tempfile.TemporaryDirectory(prefix="bench_run_") as tmp:
        t0 = time.perf_counter()
        demo = make_av_demo(Path(tmp) / "input", *SIZE, seconds=SECONDS)
        t_gen = time.perf_counter() - t0
        c0 = time.process_time()
        s = run_video(demo.video, Path(tmp) / "out", audio=demo.mics, audio_format="mics", array=str(demo.layout),
                      model="avsm1", save_maps=True, proposals=True, progress=False, say=lambda m: None)
        cpu = time.process_time() - c0
        stages = _model_stages(demo)
    tm = s["timings_s"]
    loop = tm["loop"]
    n = s["frames"]
    print(f"bench_run: avsm run end to end, demo scene {SIZE[1]}x{SIZE[0]}, {n} frames, avsm1, 64-mic audio, "
          f"--save-maps --proposals, batch 1, {threads} torch thread(s), load average {load:.2f}")
    print(f"  end-to-end loop: {n / loop:.3f} frames/s ({1000 * loop / n:.0f} ms/frame; CPU {cpu:.1f} s for "
          f"{tm['total']:.1f} s wall incl. setup)")
    for part in PARTS:
        print(f"  {part:<11} {1000 * tm[part] / n:8.1f} ms/frame  {100 * tm[part] / loop:5.1f} %")
    other = loop - sum(tm[p] for p in PARTS)
    print(f"  {'other':<11} {1000 * other / n:8.1f} ms/frame  {100 * other / loop:5.1f} %  (stream bookkeeping, progress)")
    total = sum(stages.values())
    print("  inside the model (one frame under torch.profiler): " + ", ".join(
        f"{k} {100 * v / total:.1f} %" for k, v in stages.items()))
    print(f"  one-off: build model {tm['build_model']:.2f} s, open inputs {tm['open_inputs']:.2f} s, "
          f"timeline+summary+commit {tm['finish']:.2f} s; (scene synthesis {t_gen:.1f} s, not part of avsm run)")
    _compiled_line(threads)
    if with_baseline:
        baseline(threads=threads)


def _compiled_line(threads: int) -> None:
    """``avsm run --compile`` on the same scene, twice in this process: the first run pays the
    compilation of the pixel-local chains, the second shows the steady state a long video gets.
    With ``AVSM_NATIVE=0``: on the CPU the numba kernels take precedence over the compiled chains,
    which serve where those do not apply (CUDA, no numba)."""
    from avsm_torch.models.compile import cpp_compiler
    from avsm_torch.synthetic.av_scene import make_av_demo

    if cpp_compiler() is None:
        print("  --compile: skipped (no C++ compiler)")
        return
    with tempfile.TemporaryDirectory(prefix="bench_run_c_") as tmp:
        demo = make_av_demo(Path(tmp) / "input", *SIZE, seconds=SECONDS)
        saved = os.environ.get("AVSM_NATIVE")
        os.environ["AVSM_NATIVE"] = "0"
        try:
            figures = _compiled_runs(demo, tmp)
        finally:
            if saved is None:
                del os.environ["AVSM_NATIVE"]
            else:
                os.environ["AVSM_NATIVE"] = saved
    print(f"  --compile (AVSM_NATIVE=0: inductor's chains instead of the numba kernels): {figures[0][0]:.3f} frames/s with the "
          f"compilation in the first frame; {figures[1][0]:.3f} frames/s once compiled (model {1000 * figures[1][1]:.0f} ms/frame)")


def _compiled_runs(demo, tmp: str) -> list:
    """(frames/s of the loop, model s/frame) of two ``--compile`` runs in this process."""
    from avsm_torch.pipeline import run_video

    figures = []
    for i in range(2):
        s = run_video(demo.video, Path(tmp) / f"out{i}", audio=demo.mics, audio_format="mics", array=str(demo.layout),
                      model="avsm1", save_maps=True, proposals=True, compile=True, progress=False, say=lambda m: None)
        figures.append((s["frames"] / s["timings_s"]["loop"], s["timings_s"]["model"] / s["frames"]))
    return figures


def _model_stages(demo) -> dict:
    """Seconds of the model's stages on frame 0 (audio = 64-mic SH encoding + beamforming + warp)."""
    import torch
    from torch.profiler import profile

    from avsm_torch import create_model
    from avsm_torch.io import VideoReader
    from avsm_torch.audio import read_multichannel

    net = create_model("avsm1", audio={"array": str(demo.layout), "fs": demo.fs}).eval()
    frames = []
    for k, _, rgb in VideoReader(demo.video):
        frames.append(torch.from_numpy(rgb).permute(2, 0, 1).unsqueeze(0))
        if k == 1:
            break
    mics, _ = read_multichannel(demo.mics)
    hop = mics[None, :, :4410].contiguous()
    with torch.inference_mode():
        net(frames[0], next_frame=frames[1], mics=hop)  # warm-up (warps, caches)
        t0 = time.perf_counter()
        with profile() as prof:
            net(frames[0], next_frame=frames[1], mics=hop)
        wall = time.perf_counter() - t0
    names = {"avsm.features": "features", "avsm.motion": "motion (flow)", "avsm.audio": "audio (encoder+beamformer)",
             "avsm.fusion": "fusion"}
    out = {v: 0.0 for v in names.values()}
    for ev in prof.key_averages():
        if ev.key in names:
            out[names[ev.key]] += ev.cpu_time_total / 1e6
    out["proto-object core"] = max(0.0, wall - sum(out.values()))
    return out


def baseline(rev: str = "21736d4", threads: int = 2) -> None:
    """Run this benchmark as git revision ``rev`` had it (a temporary worktree, its own code) and
    print its end-to-end line, so that both figures come from one run on one machine state."""
    import subprocess

    root = Path(__file__).resolve().parents[1]
    with tempfile.TemporaryDirectory(prefix="avsm-bench-run-") as tmp:
        tree = Path(tmp) / "baseline"
        subprocess.run(["git", "-C", str(root), "worktree", "add", "--detach", "--quiet", str(tree), rev], check=True)
        try:
            res = subprocess.run([sys.executable, str(tree / "tools" / "bench_run.py"), str(threads)],
                                 capture_output=True, text=True, env=dict(os.environ, PYTHONPATH=str(tree)))
        finally:
            subprocess.run(["git", "-C", str(root), "worktree", "remove", "--force", str(tree)], check=False)
    lines = [ln for ln in res.stdout.splitlines() if "end-to-end loop" in ln]
    print(f"  baseline {rev}: " + (lines[0].strip() if lines else "failed: " + (res.stderr.strip().splitlines() or ["?"])[-1]))


if __name__ == "__main__":
    run(int(sys.argv[1]) if len(sys.argv) > 1 and sys.argv[1].isdigit() else 2, with_baseline="--no-baseline" not in sys.argv)
