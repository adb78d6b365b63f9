"""Eager-only checks of the models' inputs and outputs: finite maps, inputs the arithmetic can take.

The checks read tensor values (``bool(t.all())``), which a graph cannot hold: they run in eager
mode only and are skipped while TorchScript scripts, ``torch.jit.trace``/``torch.export``
traces or ``torch.compile`` compiles (:func:`checks_enabled`). Each costs one reduction per
checked tensor.
"""

from typing import Dict, List

import torch
from torch import Tensor

from ..ops.tracing import is_tracing

__all__ = ["checks_enabled", "MAP_LIMIT", "INPUTS_OF", "check_span", "check_magnitude", "check_finite_maps"]

#: Largest magnitude accepted in a ready motion or audio map and in a flow (the core's energies
#: square these values; 1e12 leaves float32 headroom for every stage).
MAP_LIMIT = 1e12
#: For each conspicuity channel, the inputs (and settings) its map is computed from.
INPUTS_OF: Dict[str, str] = {
    "intensity": "the frame",
    "color": "the frame",
    "orientation": "the frame",
    "motion": "the motion input (next_frame, flow or motion_map)",
    "audio": "the audio input (audio, mics or audio_map)",
}


def checks_enabled() -> bool:
    """True in eager mode; False under TorchScript and whenever a graph is captured
    (:func:`~avsm_torch.ops.tracing.is_tracing`: ``jit.trace``, ``torch.export``, ONNX,
    ``torch.compile``)."""
    if torch.jit.is_scripting():
        return False
    return not is_tracing()


@torch.jit.unused
def check_span(x: Tensor, name: str, dtype: torch.dtype) -> None:
    """Raise ``ValueError`` if the min–max normalisation of ``x`` would overflow in ``dtype``.

    The frame is normalised by ``(x - min) / (max - min)``; ``max - min`` (and every ``x``) must be
    finite in the compute dtype ``dtype``. ``x`` is assumed finite (checked before).
    """
    if x.dtype == torch.uint8:
        return
    lo, hi = torch.aminmax(x.detach())
    lo_c, hi_c = lo.to(dtype), hi.to(dtype)
    if not bool(torch.isfinite(hi_c - lo_c)):
        limit = torch.finfo(dtype).max
        raise ValueError(
            f"{name}: values from {float(lo):.6g} to {float(hi):.6g} span more than {dtype} can hold "
            f"(max {limit:.4g}); the model normalises the frame by its own min and max, so scale it down "
            f"(e.g. to [0, 1]) without loss"
        )


@torch.jit.unused
def check_magnitude(x: Tensor, name: str, unit: str) -> None:
    """Raise ``ValueError`` if any ``|x|`` exceeds :data:`MAP_LIMIT` (beyond what the core's arithmetic takes)."""
    m = float(x.detach().abs().amax()) if x.numel() > 0 else 0.0
    if m > MAP_LIMIT:
        raise ValueError(f"{name}: expected values with magnitude <= {MAP_LIMIT:g} {unit}, got {m:.6g}")


@torch.jit.unused
def check_finite_maps(model: str, maps: Tensor, channels: List[str], fused: Dict[str, Tensor]) -> None:
    """Raise ``ValueError`` naming the map (and the inputs it comes from) if an output is not finite.

    Args:
        model: the model's name for the message.
        maps: (B, C, h, w) conspicuity maps, one channel per name of ``channels``.
        channels: the channel names.
        fused: the fusion maps (name → tensor), checked after the conspicuity maps.
    """
    if not bool(torch.isfinite(maps).all()):
        for i, c in enumerate(channels):
            if not bool(torch.isfinite(maps[:, i]).all()):
                raise ValueError(
                    f"{model}: the {c} conspicuity map came out NaN or inf from finite inputs: "
                    f"{INPUTS_OF.get(c, 'its input')} or a setting of the model (e.g. edge.lambda, bo.alpha) "
                    f"puts the arithmetic beyond what {maps.dtype} can hold"
                )
    for n, t in fused.items():
        if not bool(torch.isfinite(t).all()):
            raise ValueError(f"{model}: the {n} map is not finite (NaN or inf); check the fusion settings (fusion.*)")
