"""What a frame pair and a flow field may be, and how frames become grey.

Every motion backend takes frames ``(B, 3, H, W)`` (RGB) or ``(B, 1, H, W)`` (grey), either
``uint8`` (0..255) or floating point in [0, 1] (:func:`check_flow_frame`), and returns flow
``(B, 2, H, W)``: channel 0 is u (pixels to the right), channel 1 is v (pixels down), in pixels
per frame at the frame's resolution. The helpers here check those promises at the door and do the grey conversion, so the
estimators only ever see clean ``(B, 1, H, W)`` float tensors. :func:`to_unit_range` brings a float
pair of any other range (the saliency models take "float, any range") into [0, 1] for them.
"""
from __future__ import annotations

import math
from typing import Optional, Tuple

import torch
from torch import Tensor

from ..ops.normalization import lin_rescale
from ..ops.tracing import is_tracing

__all__ = [
    "GREY_WEIGHTS",
    "FLOAT_RANGE_TOL",
    "check_flow_frame",
    "check_flow_frame_pair",
    "check_flow",
    "to_unit_range",
    "work_dtype",
    "to_grey",
]

#: ITU-R BT.601 luma weights for (R, G, B), the ones OpenCV's ``COLOR_RGB2GRAY`` uses.
GREY_WEIGHTS = (0.299, 0.587, 0.114)

#: Float frames must lie in [-tol, 1 + tol]; a wider range (e.g. 0..255 stored as float) is an error.
FLOAT_RANGE_TOL = 0.05


def check_flow_frame(x: Tensor, name: str = "frame") -> None:
    """Raise a ``ValueError``/``TypeError`` naming ``name`` unless ``x`` is a frame batch a flow backend takes.

    Valid: a 4-D tensor (B, C, H, W) with C in {1, 3}, B, H, W >= 1, dtype uint8 or floating point,
    float values finite and within [0, 1] (up to ``FLOAT_RANGE_TOL``).
    """
    if x.dim() != 4:
        raise ValueError(f"{name}: expected a 4-D tensor (B, C, H, W) with C = 1 or 3, got shape {list(x.shape)}")
    if x.shape[1] != 1 and x.shape[1] != 3:
        raise ValueError(f"{name}: expected 1 (grey) or 3 (RGB) channels in (B, C, H, W), got shape {list(x.shape)}")
    if x.numel() == 0:
        raise ValueError(f"{name}: expected a non-empty tensor, got shape {list(x.shape)}")
    if x.dtype == torch.uint8:
        return
    if not x.is_floating_point():
        raise TypeError(f"{name}: expected dtype uint8 (0..255) or floating point in [0, 1], got {x.dtype}")
    if is_tracing():  # the value checks are data-dependent branches: eager mode only
        return
    mn, mx = torch.aminmax(x)  # one pass; NaN propagates, inf shows as out of range
    lo = float(mn)
    hi = float(mx)
    if math.isnan(lo) or math.isnan(hi) or math.isinf(lo) or math.isinf(hi):  # (x != x is folded away in TorchScript)
        raise ValueError(f"{name}: expected finite values, got NaN or inf")
    if lo < -0.05 or hi > 1.05:  # FLOAT_RANGE_TOL (TorchScript reads no module globals)
        raise ValueError(
            f"{name}: expected float values in [0, 1] (pass uint8 for 0..255 images), got range [{lo}, {hi}]"
        )


def check_flow_frame_pair(frame0: Tensor, frame1: Tensor, name0: str = "frame0", name1: str = "frame1") -> None:
    """Check both frames (:func:`check_flow_frame`) and that they agree in shape, dtype and device."""
    check_flow_frame(frame0, name0)
    if frame1.shape != frame0.shape:
        raise ValueError(f"{name1}: expected the shape of {name0} {list(frame0.shape)}, got {list(frame1.shape)}")
    if frame1.dtype != frame0.dtype:
        raise TypeError(f"{name1}: expected the dtype of {name0} ({frame0.dtype}), got {frame1.dtype}")
    if frame1.device != frame0.device:
        raise ValueError(f"{name1}: expected the device of {name0} ({frame0.device}), got {frame1.device}")
    check_flow_frame(frame1, name1)


def to_unit_range(frame0: Tensor, frame1: Tensor) -> Tuple[Tensor, Tensor]:
    """A frame pair as the flow backends take it, per image of the batch.

    uint8 pairs, and float pairs whose values lie in [0, 1] (up to ``FLOAT_RANGE_TOL``), are
    returned as they are. A float pair of any other range (0..255 stored as float, a zero-mean
    frame, ...) is mapped to [0, 1] by one affine map shared by both frames, from their joint
    minimum and maximum, so brightness stays comparable between the two frames and the pair moves
    as the same pair in [0, 1] would.

    Shape:
        (B, C, H, W) each -> the same.
    """
    if not (frame0.is_floating_point() and frame1.is_floating_point()) or frame0.shape != frame1.shape:
        return frame0, frame1  # nothing to map (the backend's checks speak about what is wrong)
    b, c, h, w = frame0.shape[0], frame0.shape[1], frame0.shape[2], frame0.shape[3]
    pair = torch.stack([frame0, frame1], 1).reshape(b, 1, 2 * c * h, w)
    lo = pair.amin(dim=(1, 2, 3))
    hi = pair.amax(dim=(1, 2, 3))
    inside = (lo >= -0.05) & (hi <= 1.05)  # FLOAT_RANGE_TOL (TorchScript reads no module globals)
    if not is_tracing() and bool(inside.all()):  # a shortcut; the blend below gives the same values
        return frame0, frame1
    unit = lin_rescale(pair, 0.0, 1.0).reshape(b, 2, c, h, w)
    keep = inside.view(b, 1, 1, 1)
    return torch.where(keep, frame0, unit[:, 0]), torch.where(keep, frame1, unit[:, 1])


def check_flow(flow: Tensor, name: str = "flow", like: Optional[Tensor] = None) -> None:
    """Raise unless ``flow`` is a finite float (B, 2, H, W) field (matching ``like``'s B, H, W if given)."""
    if flow.dim() != 4 or flow.shape[1] != 2:
        raise ValueError(f"{name}: expected a (B, 2, H, W) flow field (u, v), got shape {list(flow.shape)}")
    if not flow.is_floating_point():
        raise TypeError(f"{name}: expected a floating-point flow field, got dtype {flow.dtype}")
    if like is not None:
        if flow.shape[0] != like.shape[0] or flow.shape[2] != like.shape[2] or flow.shape[3] != like.shape[3]:
            want = [like.shape[0], 2, like.shape[2], like.shape[3]]
            raise ValueError(f"{name}: expected shape {want} to match the frame, got {list(flow.shape)}")
    if not is_tracing() and not bool(torch.isfinite(flow).all()):
        raise ValueError(f"{name}: expected finite values, got NaN or inf")


def work_dtype(dtype: torch.dtype) -> torch.dtype:
    """The dtype the estimators compute in: float64 stays float64, everything else float32."""
    if dtype == torch.float64:
        return torch.float64
    return torch.float32


def to_grey(x: Tensor, dtype: torch.dtype) -> Tensor:
    """(B, 3 or 1, H, W) uint8/float frame -> (B, 1, H, W) grey in [0, 1] of ``dtype`` (BT.601 luma)."""
    if x.dtype == torch.uint8:
        y = x.to(dtype) * (1.0 / 255.0)
    else:
        y = x.to(dtype)
    if y.shape[1] == 3:
        y = y[:, 0:1] * 0.299 + y[:, 1:2] * 0.587 + y[:, 2:3] * 0.114  # GREY_WEIGHTS
    return y
