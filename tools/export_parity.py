"""Parity of every deployment path with eager mode, for every zoo model: a markdown table.

    python tools/export_parity.py                       # all models, 64x96, ONNX for russell2014, itti1998, avsm1
    python tools/export_parity.py --models avsm1 --size 128x256 --onnx-models avsm1

Columns: eager (a second eager call), ``torch.jit.script``, ``torch.export`` (the program's
module), ONNX run with onnxruntime (``--onnx-models``; needs the ``export`` extra) and a list
input (the image in a list with an image of another size, compared with the single run). Each
cell is the maximum absolute difference from the eager maps over saliency, the conspicuity maps
and (AVSM models) vsm, asm, avsm1-3, with the ratio to the peak in brackets; float32. AVSM
models take a frame, a next frame and a ready sphere map ``audio_map`` (``--audio ambix``: a
first-order ambiX frame instead).
"""
from __future__ import annotations

import argparse
import os
import sys
import tempfile
import time

import torch

import avsm_torch
from avsm_torch.models.export import FlatOutputs, example_inputs, export_onnx, export_program, max_abs_diff, run_onnx

COLUMNS = ("eager", "jit.script", "torch.export", "ONNX+onnxruntime", "list input")


def _cell(d: float, r: float) -> str:
    return f"{d:.2g} ({r:.1g})" if d > 0 else "0"


def row(name: str, size, onnx: bool, audio: str, tmp: str):
    frame_size = {"frame_size": list(size)} if name in ("vsm", "asm", "avsm1", "avsm2", "avsm3") else {}
    m = avsm_torch.create_model(name, **frame_size)
    names, xs = example_inputs(m, size, audio)
    flat = FlatOutputs(m, names).eval()
    cells = {}
    times = {}
    with torch.no_grad():
        ref = flat(*xs)
        cells["eager"] = max_abs_diff(flat(*xs), ref)
        t = time.perf_counter()
        scripted = FlatOutputs(torch.jit.script(m), names)
        scripted.channels, scripted.avsm = flat.channels, flat.avsm
        cells["jit.script"] = max_abs_diff(scripted(*xs), ref)
        times["jit.script"] = time.perf_counter() - t
    t = time.perf_counter()
    ep = export_program(m, names, xs)
    with torch.no_grad():
        cells["torch.export"] = max_abs_diff(ep.module()(*xs), ref)
    times["torch.export"] = time.perf_counter() - t
    if onnx:
        t = time.perf_counter()
        path = os.path.join(tmp, name + ".onnx")
        export_onnx(m, path, names, xs)
        cells["ONNX+onnxruntime"] = max_abs_diff(run_onnx(path, names, xs), ref)
        times["ONNX+onnxruntime"] = time.perf_counter() - t
    # list input: this image beside one of another size
    framelike = ("x", "frame", "next_frame")
    other = [torch.rand(3, size[0] + 8, size[1] - 8) if n in framelike else torch.rand_like(x[0]) for n, x in zip(names, xs)]
    with torch.no_grad():
        if names[0] == "x":
            outs = m([xs[0][0], other[0]])
        else:
            kw = {n: [x[0], o] for n, x, o in zip(names[1:], xs[1:], other[1:])}
            outs = m([xs[0][0], other[0]], **kw)
        got = [outs[0].saliency] + [outs[0].conspicuity[c] for c in flat.channels]
        if flat.avsm:
            got += [outs[0].vsm, outs[0].asm, outs[0].avsm1, outs[0].avsm2, outs[0].avsm3]
    cells["list input"] = max_abs_diff(got, ref)
    return cells, times


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--models", default=",".join(avsm_torch.list_models()))
    p.add_argument("--size", default="64x96")
    p.add_argument("--onnx-models", default="russell2014,itti1998,avsm1")
    p.add_argument("--audio", default="audio_map", choices=["audio_map", "ambix"])
    args = p.parse_args(argv)
    size = tuple(int(v) for v in args.size.split("x"))
    onnx_models = set(filter(None, args.onnx_models.split(",")))
    print(f"float32, frame {size[0]}x{size[1]}, AVSM audio: {args.audio}; cells: max |diff| vs eager (ratio to peak)")
    print("| model | " + " | ".join(COLUMNS) + " |")
    print("| --- " * (len(COLUMNS) + 1) + "|")
    worst = 0.0
    with tempfile.TemporaryDirectory() as tmp:
        for name in args.models.split(","):
            cells, times = row(name, size, name in onnx_models, args.audio, tmp)
            worst = max([worst] + [r for _, r in cells.values()])
            print(f"| {name} | " + " | ".join(_cell(*cells[c]) if c in cells else "–" for c in COLUMNS) + " |", flush=True)
            print("  (s: " + ", ".join(f"{k} {v:.0f}" for k, v in times.items()) + ")", file=sys.stderr, flush=True)
    print(f"worst ratio to peak: {worst:.2g}")
    return 0 if worst <= 1e-5 else 1


if __name__ == "__main__":
    sys.exit(main())
