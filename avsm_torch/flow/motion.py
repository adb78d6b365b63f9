"""Motion channel of the seed paper: dense optical flow and its magnitude (ALGORITHM.md §1.6).

M_t(i, j) = sqrt(u² + v²), where (u, v) is the dense optical flow from frame t to frame t + 1 at
frame resolution (pixels per frame; u to the right, v down).

Backends (``backend=``):

- ``"torch"`` (default): :class:`~avsm_torch.flow.ClassicFlow`, the Sun, Roth & Black (2010)
  family the seed used: coarse-to-fine warping, Charbonnier data and smoothness terms solved by
  IRLS with block-Jacobi sweeps, a median filter after every warp. Torch-native, batched,
  device-agnostic, TorchScript-scriptable.
- ``"opencv-dis"`` / ``"opencv-farneback"``: :class:`~avsm_torch.flow.OpenCVFlow` (DIS with the
  "medium" preset by default / Farnebäck); fast on the CPU, outside the graph, not scriptable.
- ``"raft"``: :class:`~avsm_torch.flow.RAFTFlow`, torchvision's RAFT from a local weights file
  (``weights_path=``, required; nothing is downloaded).

Keyword options are passed to the backend's constructor.

**The last frame of a sequence** has no t + 1 (the seed paper says nothing about it).
:class:`MotionStream` and :func:`motion_sequence` make it an option, ``last_frame``:

- ``"reuse"`` (default): the last frame gets the magnitude of the flow from t − 1 to t;
- ``"zero"``: the last frame gets a zero map (no motion).

A one-frame sequence has no flow at all and always gets a zero map.

Example:
    >>> import torch
    >>> from avsm_torch.flow.motion import OpticalFlow, MotionMagnitude
    >>> f0 = torch.rand(1, 3, 64, 96); f1 = torch.roll(f0, 2, dims=-1)
    >>> OpticalFlow()(f0, f1).shape
    torch.Size([1, 2, 64, 96])
    >>> MotionMagnitude()(f0, next_frame=f1).shape
    torch.Size([1, 1, 64, 96])
"""
from __future__ import annotations

from typing import Any, List, Optional

import torch
from torch import Tensor, nn

from .classic import ClassicFlow
from ..ops.tracing import hypot
from .frames import check_flow, check_flow_frame, check_flow_frame_pair
from .opencv import OpenCVFlow
from .raft import RAFTFlow

__all__ = [
    "BACKENDS",
    "LAST_FRAME_OPTIONS",
    "OpticalFlow",
    "MotionMagnitude",
    "MotionStream",
    "flow_magnitude",
    "motion_sequence",
]

#: Names accepted by ``backend=``.
BACKENDS = ("torch", "opencv-dis", "opencv-farneback", "raft")

#: Values of ``last_frame`` (see the module doc).
LAST_FRAME_OPTIONS = ("reuse", "zero")


def _build_backend(backend: str, options: Any) -> nn.Module:
    if backend == "torch":
        return ClassicFlow(**options)
    if backend == "opencv-dis":
        return OpenCVFlow(method="dis", **options)
    if backend == "opencv-farneback":
        return OpenCVFlow(method="farneback", **options)
    if backend == "raft":
        return RAFTFlow(**options)
    raise ValueError(f"backend: expected one of {', '.join(BACKENDS)}, got {backend!r}")


class OpticalFlow(nn.Module):
    """Dense optical flow from ``frame0`` to ``frame1`` with a chosen backend.

    Args:
        backend: "torch" (default, scriptable), "opencv-dis", "opencv-farneback" or "raft".
        **options: constructor arguments of the backend (:class:`~avsm_torch.flow.ClassicFlow`,
            :class:`~avsm_torch.flow.OpenCVFlow`, :class:`~avsm_torch.flow.RAFTFlow`).

    Shape:
        frame0, frame1: (B, 3, H, W) RGB or (B, 1, H, W) grey, uint8 (0..255) or float in [0, 1].
        Output: (B, 2, H, W) float, (u, v) = (right, down), pixels per frame at frame resolution.
    """

    def __init__(self, backend: str = "torch", **options: Any) -> None:
        super().__init__()
        self.backend = str(backend)
        self.estimator = _build_backend(self.backend, options)

    def forward(self, frame0: Tensor, frame1: Tensor) -> Tensor:
        return self.estimator(frame0, frame1)

    def extra_repr(self) -> str:
        return f"backend={self.backend!r}"


def flow_magnitude(flow: Tensor) -> Tensor:
    """M = sqrt(u² + v²). Shape: (B, 2, H, W) -> (B, 1, H, W)."""
    check_flow(flow, "flow")
    return hypot(flow[:, 0:1], flow[:, 1:2])


class MotionMagnitude(nn.Module):
    """Motion map M = |flow(frame -> next_frame)|, or the magnitude of a ready flow.

    Args:
        backend, **options: as :class:`OpticalFlow` (the estimator is ``self.flow``).

    Call with exactly one of ``next_frame`` (the frame t + 1) or ``flow`` (a ready (B, 2, H, W)
    flow from t to t + 1 at the frame's size).

    Shape:
        frame: (B, 3, H, W) or (B, 1, H, W), uint8 or float in [0, 1].
        Output: (B, 1, H, W) float, pixels per frame.
    """

    def __init__(self, backend: str = "torch", **options: Any) -> None:
        super().__init__()
        self.flow = OpticalFlow(backend, **options)

    def forward(self, frame: Tensor, next_frame: Optional[Tensor] = None, flow: Optional[Tensor] = None) -> Tensor:
        if next_frame is not None and flow is not None:
            raise ValueError("next_frame, flow: expected exactly one of them, got both")
        if flow is not None:
            check_flow_frame(frame, "frame")
            check_flow(flow, "flow", frame)
            return hypot(flow[:, 0:1], flow[:, 1:2])
        if next_frame is None:
            raise ValueError("next_frame, flow: expected exactly one of them, got neither")
        check_flow_frame_pair(frame, next_frame, "frame", "next_frame")
        uv = self.flow(frame, next_frame)
        return hypot(uv[:, 0:1], uv[:, 1:2])


def _check_last_frame(last_frame: str) -> str:
    if last_frame not in LAST_FRAME_OPTIONS:
        raise ValueError(f"last_frame: expected one of {', '.join(LAST_FRAME_OPTIONS)}, got {last_frame!r}")
    return last_frame


class MotionStream:
    """Push frames one by one; get each frame's motion map once the next frame has arrived.

    ``push(frame_t)`` returns the map of frame t − 1 (``None`` for the first frame);
    ``flush()`` returns the map of the last pushed frame according to ``last_frame`` ("reuse":
    the magnitude of the flow t − 1 -> t, the default; "zero": zeros) and resets the stream.

    Args:
        magnitude: a :class:`MotionMagnitude` to use (default: a new one with ``backend`` and
            ``options``).
        last_frame: "reuse" (default) or "zero" (see the module doc).

    Example:
        >>> s = MotionStream(); maps = []
        >>> for f in frames:                       # doctest: +SKIP
        ...     m = s.push(f)
        ...     if m is not None: maps.append(m)
        >>> maps.append(s.flush())                 # doctest: +SKIP
    """

    def __init__(
        self,
        magnitude: Optional[MotionMagnitude] = None,
        last_frame: str = "reuse",
        backend: str = "torch",
        **options: Any,
    ) -> None:
        self.last_frame = _check_last_frame(last_frame)
        self.magnitude = magnitude if magnitude is not None else MotionMagnitude(backend, **options)
        self._prev: Optional[Tensor] = None
        self._last_map: Optional[Tensor] = None
        self.last_flow: Optional[Tensor] = None  #: flow of the latest pair, (B, 2, H, W)

    def reset(self) -> None:
        """Forget the buffered frame and flow."""
        self._prev = None
        self._last_map = None
        self.last_flow = None

    def push(self, frame: Tensor) -> Optional[Tensor]:
        """Add frame t; return the (B, 1, H, W) motion map of frame t − 1, or ``None`` for t = 0."""
        check_flow_frame(frame, "frame")
        prev = self._prev
        self._prev = frame
        if prev is None:
            return None
        check_flow_frame_pair(prev, frame, "previous frame", "frame")
        uv = self.magnitude.flow(prev, frame)
        self.last_flow = uv
        self._last_map = hypot(uv[:, 0:1], uv[:, 1:2])
        return self._last_map

    def flush(self) -> Optional[Tensor]:
        """Map of the last pushed frame (per ``last_frame``); ``None`` if nothing was pushed. Resets."""
        prev = self._prev
        if prev is None:
            return None
        if self.last_frame == "reuse" and self._last_map is not None:
            out = self._last_map
        else:
            out = torch.zeros(
                (prev.shape[0], 1, prev.shape[2], prev.shape[3]),
                dtype=self._last_map.dtype if self._last_map is not None else _map_dtype(prev),
                device=prev.device,
            )
        self.reset()
        return out


def _map_dtype(frame: Tensor) -> torch.dtype:
    return torch.float64 if frame.dtype == torch.float64 else torch.float32


def motion_sequence(
    frames: Tensor,
    magnitude: Optional[MotionMagnitude] = None,
    last_frame: str = "reuse",
    batch_size: int = 8,
) -> Tensor:
    """Motion maps of a whole clip, computing the T − 1 frame pairs in batches.

    Args:
        frames: (T, C, H, W) clip, C = 1 or 3, uint8 or float in [0, 1].
        magnitude: the :class:`MotionMagnitude` to use (default: the torch backend).
        last_frame: "reuse" (default) or "zero" for the last frame (see the module doc).
        batch_size: frame pairs per call of the estimator.

    Returns:
        (T, 1, H, W): map t is |flow(t -> t + 1)|; the last one follows ``last_frame``
        (identical to pushing the frames through :class:`MotionStream`).
    """
    _check_last_frame(last_frame)
    check_flow_frame(frames, "frames")
    if int(batch_size) < 1:
        raise ValueError(f"batch_size: expected >= 1, got {batch_size}")
    mag = magnitude if magnitude is not None else MotionMagnitude()
    t = frames.shape[0]
    maps: List[Tensor] = []
    for s in range(0, t - 1, int(batch_size)):
        e = min(s + int(batch_size), t - 1)
        uv = mag.flow(frames[s:e], frames[s + 1:e + 1])
        maps.append(hypot(uv[:, 0:1], uv[:, 1:2]))
    if maps and last_frame == "reuse":
        maps.append(maps[-1][-1:])
    else:
        dtype = maps[0].dtype if maps else _map_dtype(frames)
        maps.append(torch.zeros((1, 1, frames.shape[2], frames.shape[3]), dtype=dtype, device=frames.device))
    return torch.cat(maps, 0)
