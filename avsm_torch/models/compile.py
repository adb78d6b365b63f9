"""Optional ``torch.compile`` of a zoo model's heavy part, with a clear eager fall-back.

The proto-object core (pyramid → CS → edges → border ownership → grouping → merge) is a long
chain of memory-bound elementwise passes between the correlations; inductor fuses them. Input
checks and the small per-frame parts (features, motion, audio, fusion) stay eager, so the checks'
data-dependent branches never enter the compiled graph. Compilation is per frame size
(``dynamic=False``): a video compiles once, on its first frame; each further frame size compiles
once more, and past torch's cache limit (``torch._dynamo.config.cache_size_limit``, 8 by default)
new sizes run eagerly.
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
    """Compile ``model.core`` (or the whole model when it has no core) with ``torch.compile``.

    Args:
        model: a zoo model.
        **options: passed to ``torch.compile`` (default ``dynamic=False``).

    Returns:
        The same model, its core compiled; unchanged, with one warning, when compilation is not
        possible here (no C++ compiler on the CPU, or ``torch.compile`` unavailable).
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
    opts = {"dynamic": False}
    opts.update(options)
    if hasattr(model, "core"):
        model.core = torch.compile(model.core, **opts)
    else:
        model.forward = torch.compile(model.forward, **opts)
    return model
