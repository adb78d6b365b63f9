"""Export a zoo model at a fixed size: an ONNX file (``--onnx``) and/or a torch.export program (``--pt2``).

    python tools/export.py russell2014 --onnx russell.onnx --size 240x320
    python tools/export.py avsm1 --onnx avsm1.onnx --pt2 avsm1.pt2 --size 256x512 --audio ambix --order 1

Each file is checked against the eager model on random inputs of that size (ONNX run with
onnxruntime, from the ``export`` extra: ``pip install ".[export]"``) and the maximum absolute
difference, also relative to the map's peak, is printed; the exit status is 1 when it exceeds
``--tol`` × peak. The graphs take float32 inputs: ``x`` (B, 3, H, W) for the static models;
``frame``, ``next_frame`` and ``audio_map`` (B, 1, 64, 128) or ``audio`` (B, (N+1)², T) for the
AVSM models; they return the maps named in the ONNX file's outputs (saliency, the conspicuity
maps, and for AVSM models vsm, asm, avsm1-3). A graph holds one frame size: export one per size.
"""
from __future__ import annotations

import argparse
import sys
import time

import torch

import avsm_torch
from avsm_torch.models.export import AUDIO_INPUTS, example_inputs, export_onnx, export_program, max_abs_diff, run_onnx


def _size(text: str):
    try:
        h, w = (int(v) for v in text.lower().split("x"))
    except ValueError:
        raise argparse.ArgumentTypeError(f"--size: expected HxW (e.g. 240x320), got {text!r}")
    return h, w


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("model", help="zoo model name (" + ", ".join(avsm_torch.list_models()) + ")")
    p.add_argument("--size", type=_size, required=True, help="frame size HxW the graph is specialised to")
    p.add_argument("--onnx", help="write an ONNX file here")
    p.add_argument("--pt2", help="write a torch.export program here (torch.export.save)")
    p.add_argument("--audio", choices=AUDIO_INPUTS, default="audio_map", help="AVSM models: the audio input of the graph")
    p.add_argument("--order", type=int, default=1, help="ambiX order for --audio ambix (1)")
    p.add_argument("--samples", type=int, default=4410, help="audio frame length for --audio ambix (4410)")
    p.add_argument("--batch", type=int, default=1)
    p.add_argument("--tol", type=float, default=1e-5, help="bound on max |diff| / peak (1e-5)")
    args = p.parse_args(argv)
    if not (args.onnx or args.pt2):
        p.error("give --onnx FILE and/or --pt2 FILE")
    if not avsm_torch.is_model(args.model):
        p.error(f"model: unknown {args.model!r}; available: {avsm_torch.list_models()}")
    frame_size = {"frame_size": list(args.size)} if args.model in ("vsm", "asm", "avsm1", "avsm2", "avsm3") else {}
    model = avsm_torch.create_model(args.model, **frame_size)
    names, xs = example_inputs(model, args.size, args.audio, args.order, args.samples, args.batch)
    with torch.no_grad():
        from avsm_torch.models.export import FlatOutputs

        ref = FlatOutputs(model, names)(*xs)
    ok = True
    if args.pt2:
        t = time.perf_counter()
        ep = export_program(model, names, xs)
        torch.export.save(ep, args.pt2)
        out = torch.export.load(args.pt2).module()(*xs)
        d, r = max_abs_diff(out, ref)
        ok &= r <= args.tol
        print(f"pt2  {args.pt2}: {time.perf_counter() - t:.1f} s, max |diff| {d:.3g} ({r:.3g} x peak) vs eager")
    if args.onnx:
        t = time.perf_counter()
        outputs = export_onnx(model, args.onnx, names, xs)
        out = run_onnx(args.onnx, names, xs)
        d, r = max_abs_diff(out, ref)
        ok &= r <= args.tol
        print(f"onnx {args.onnx}: {time.perf_counter() - t:.1f} s, inputs {names}, outputs {outputs}; "
              f"onnxruntime max |diff| {d:.3g} ({r:.3g} x peak) vs eager")
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
