"""Deployment: ``torch.export`` programs and ONNX files of the zoo's models at a fixed input size.

The graphs are specialised to one frame size (and audio frame length): the pyramid's level sizes,
the MATLAB resampling matrices and the kernels' placement are computed in Python from (H, W),
so a graph does not generalise to another size; export one per size. The exported graphs hold
no input checks (they read tensor values); check inputs before calling them.

ONNX: the export runs inside :func:`~avsm_torch.ops.tracing.portable`, where ``hypot`` becomes
``sqrt(a² + b²)``, the grouping's FFT fast path its direct correlation and the beamformer's
``rfft`` a real DFT matrix product (ONNX has no complex tensors). Eager, TorchScript and
``torch.export`` keep the original operators and bits.
"""
from __future__ import annotations

from typing import Any, Dict, List, Optional, Sequence, Tuple

import torch
from torch import Tensor, nn

from ..ops.tracing import portable

__all__ = ["AUDIO_INPUTS", "FlatOutputs", "example_inputs", "export_program", "export_onnx", "run_onnx", "max_abs_diff"]

#: How an AVSM model's audio is given to an exported graph.
AUDIO_INPUTS = ("audio_map", "ambix", "none")


def _is_avsm(model: nn.Module) -> bool:
    from .avsm import AVSMNet

    return isinstance(model, AVSMNet)


class FlatOutputs(nn.Module):
    """A zoo model with positional tensor inputs and a flat tuple of tensor outputs (for graphs).

    Args:
        model: a zoo model.
        inputs: the names of the model's inputs, in the order the graph takes them
            (``("x",)`` for the static models, ``("frame", "next_frame", "audio_map")`` …).

    Shape:
        - Output: ``(saliency, *conspicuity maps in channel order)`` and, for AVSM models,
          ``vsm, asm, avsm1, avsm2, avsm3`` after them; every map (B, 1, h, w). :attr:`output_names`
          names them (conspicuity maps ``cm_<channel>``).

    Examples:
        >>> import avsm_torch
        >>> flat = FlatOutputs(avsm_torch.create_model("russell2014"), ("x",))
        >>> flat.output_names
        ['saliency', 'cm_intensity', 'cm_color', 'cm_orientation']
    """

    def __init__(self, model: nn.Module, inputs: Sequence[str]) -> None:
        super().__init__()
        self.model = model
        self.input_names: List[str] = list(inputs)
        channels = list(getattr(model, "channels", getattr(model, "feature_names", [])))
        self.channels = channels
        self.avsm = _is_avsm(model)
        # conspicuity maps as "cm_<channel>": an output may not share a name with an input ("audio")
        self.output_names: List[str] = ["saliency"] + ["cm_" + c for c in channels] + (["vsm", "asm", "avsm1", "avsm2", "avsm3"] if self.avsm else [])

    def forward(self, *tensors: Tensor) -> Tuple[Tensor, ...]:
        if len(tensors) != len(self.input_names):
            raise ValueError(f"inputs: expected {len(self.input_names)} tensors {self.input_names}, got {len(tensors)}")
        if self.input_names[0] == "x":
            out = self.model(tensors[0])
        else:
            out = self.model(**dict(zip(self.input_names, tensors)))
        maps = [out.saliency] + [out.conspicuity[c] for c in self.channels]
        if self.avsm:
            maps += [out.vsm, out.asm, out.avsm1, out.avsm2, out.avsm3]
        return tuple(maps)


def example_inputs(
    model: nn.Module, size: Tuple[int, int], audio: str = "audio_map", order: int = 1, samples: int = 4410, batch: int = 1, seed: int = 0
) -> Tuple[List[str], Tuple[Tensor, ...]]:
    """Input names and random example tensors of the model's graph at frame size ``size``.

    Args:
        model: a zoo model.
        size: (H, W) of the frames.
        audio: AVSM models only: ``"audio_map"`` (a ready (B, 1, n_el, n_az) sphere map),
            ``"ambix"`` ((B, (order+1)², samples) SH frames) or ``"none"``.
        order, samples: the ambiX order and audio frame length.
        batch: batch size B.
        seed: seed of the random values.

    Returns:
        (names, tensors): e.g. ``(["frame", "next_frame", "audio_map"], (…))``.

    Examples:
        >>> import avsm_torch
        >>> names, xs = example_inputs(avsm_torch.create_model("avsm1"), (48, 64))
        >>> names, [tuple(x.shape) for x in xs]
        (['frame', 'next_frame', 'audio_map'], [(1, 3, 48, 64), (1, 3, 48, 64), (1, 1, 64, 128)])
    """
    if audio not in AUDIO_INPUTS:
        raise ValueError(f"audio: expected one of {AUDIO_INPUTS}, got {audio!r}")
    g = torch.Generator().manual_seed(int(seed))
    h, w = int(size[0]), int(size[1])
    dtype = torch.float64 if next(iter(model.buffers()), torch.zeros(0)).dtype == torch.float64 else torch.float32
    frame = torch.rand(batch, 3, h, w, generator=g, dtype=dtype)
    if not _is_avsm(model):
        return ["x"], (frame,)
    names: List[str] = ["frame"]
    tensors: List[Tensor] = [frame]
    if getattr(model, "use_motion", False):
        shift = torch.roll(frame, shifts=(1, 2), dims=(2, 3))
        names.append("next_frame")
        tensors.append((0.8 * shift + 0.2 * torch.rand(batch, 3, h, w, generator=g, dtype=dtype)).clamp(0, 1))
    if getattr(model, "use_audio", False):
        if audio == "audio_map":
            names.append("audio_map")
            tensors.append(torch.rand(batch, 1, model.n_el, model.n_az, generator=g, dtype=dtype))
        elif audio == "ambix":
            names.append("audio")
            tensors.append(0.1 * torch.randn(batch, (order + 1) ** 2, samples, generator=g, dtype=dtype))
    return names, tuple(tensors)


def export_program(model: nn.Module, names: Sequence[str], tensors: Sequence[Tensor]) -> "torch.export.ExportedProgram":
    """``torch.export.export`` of :class:`FlatOutputs` of ``model`` at the example inputs' sizes.

    One eager call first fills the model's per-size caches (resampling matrices, kernel
    spectra), so the program holds them as constants instead of recomputing them per call.

    Examples:
        >>> import torch, avsm_torch
        >>> m = avsm_torch.create_model("itti1998")
        >>> names, xs = example_inputs(m, (64, 64))
        >>> ep = export_program(m, names, xs)
        >>> bool(torch.equal(ep.module()(*xs)[0], m(*xs).saliency))
        True
    """
    flat = FlatOutputs(model, names).eval()
    with torch.no_grad():
        flat(*tensors)
        return torch.export.export(flat, tuple(tensors))


def export_onnx(model: nn.Module, path: str, names: Sequence[str], tensors: Sequence[Tensor], opset: int = 18) -> List[str]:
    """Write an ONNX file of ``model`` at the example inputs' sizes (the dynamo exporter).

    Args:
        model: a zoo model (float32).
        path: the ``.onnx`` file to write.
        names, tensors: from :func:`example_inputs`.
        opset: ONNX opset version (18).

    Returns:
        The graph's output names (:attr:`FlatOutputs.output_names`).
    """
    flat = FlatOutputs(model, names).eval()
    with torch.no_grad(), portable():
        flat(*tensors)
        torch.onnx.export(
            flat, tuple(tensors), path, input_names=list(names), output_names=flat.output_names,
            opset_version=opset, dynamo=True, external_data=False, verbose=False,
        )
    return flat.output_names


def run_onnx(path: str, names: Sequence[str], tensors: Sequence[Tensor]) -> List[Tensor]:
    """Run an ONNX file with onnxruntime (CPU) on the given inputs; the outputs as tensors."""
    import onnxruntime as ort

    sess = ort.InferenceSession(path, providers=["CPUExecutionProvider"])
    feeds = {n: t.detach().cpu().numpy() for n, t in zip(names, tensors)}
    return [torch.from_numpy(o) for o in sess.run(None, feeds)]


def max_abs_diff(ours: Sequence[Tensor], ref: Sequence[Tensor]) -> Tuple[float, float]:
    """(max |ours − ref| over all maps, relative to the peak |ref| of the same map: the worst ratio)."""
    worst_abs, worst_rel = 0.0, 0.0
    for a, b in zip(ours, ref):
        d = float((a.double() - b.double()).abs().max())
        peak = float(b.double().abs().max())
        worst_abs = max(worst_abs, d)
        worst_rel = max(worst_rel, d / peak if peak > 0 else (0.0 if d == 0 else float("inf")))
    return worst_abs, worst_rel
