"""Optional ``torch.compile`` of a zoo model's pixel-local chains, with a clear eager fall-back.

Between its correlations the proto-object core runs long chains of memory-bound elementwise
passes: the border-ownership responses, the winner-take-all over orientations and the grouping
cells' input planes (:mod:`~avsm_torch.proto.pixelwise`). ``compile=True`` runs those chains
through inductor, each as one loop over the pixels; the correlations (FFTs, oneDNN), the
cross-scale sums and the small per-frame parts stay eager, so the checks' data-dependent
branches never enter a graph. The chains are compiled with symbolic shapes: one compilation
(about 20-40 s on 2 cores, once per process; inductor's on-disk cache makes later processes
faster) serves every pyramid level and every frame size, so a video never recompiles per frame.
Compiling the whole core instead unrolls its loops over levels and row blocks into one graph per
frame size, which took over 15 minutes at 128×256 on 2 cores.

On the CPU the same chains run by default through the native kernels of
:mod:`~avsm_torch.proto.native` (numba), which are faster than inductor's loops (one pass per
level that also does the cross-scale sums: about half of inductor's time for those chains at 480×640,
46 against 96 ms) and need
no compilation per process; they take precedence, so ``compile=True`` changes nothing there. The
compiled chains serve where the native kernels do not apply: CUDA tensors, or a CPU without numba
(or with ``AVSM_NATIVE=0``).
"""
from __future__ import annotations

import os
import shutil
import warnings
from typing import Optional

import torch
from torch import nn

__all__ = ["compile_model", "cpp_compiler"]


def cpp_compiler() -> Optional[str]:
    """Path of the C++ compiler inductor's CPU backend would use (``$CXX``, c++, g++, clang++), or None."""
    for name in (os.environ.get("CXX"), "c++", "g++", "clang++"):
        if name:
            path = shutil.which(name)
            if path:
                return path
    return None


def compile_model(model: nn.Module, **options) -> nn.Module:
    """Switch the model's proto-object cores to their compiled pixel-local chains; a model
    without a core (``itti1998``) has its forward compiled with ``torch.compile(**options)``.

    Args:
        model: a zoo model.
        **options: passed to ``torch.compile`` for a model without a core (default ``dynamic=False``).

    Returns:
        The same model, compiled; unchanged, with one warning, when compilation is not possible
        here (no C++ compiler on the CPU, or ``torch.compile`` unavailable).
    """
    device = next((b.device for b in model.buffers()), torch.device("cpu"))
    if not hasattr(torch, "compile"):
        warnings.warn("compile=True: this torch has no torch.compile; running eagerly", RuntimeWarning, stacklevel=3)
        return model
    if device.type == "cpu" and cpp_compiler() is None:
        warnings.warn(
            "compile=True: no C++ compiler found (set CXX or install g++); running the model eagerly",
            RuntimeWarning,
            stacklevel=3,
        )
        return model
    cores = [m for m in model.modules() if hasattr(m, "fused") and hasattr(m, "_level_fused")]
    if cores:
        for core in cores:
            core.fused = True
        return model
    opts = {"dynamic": False}
    opts.update(options)
    model.forward = torch.compile(model.forward, **opts)
    return model
