"""OpenCV optical-flow backends (DIS, Farnebäck): fast CPU work outside the torch graph.

They take and return the same layout as the torch backend (frames (B, 3|1, H, W), uint8 or float
in [0, 1] -> flow (B, 2, H, W) on the frames' device), but run on the host with NumPy/OpenCV,
looping over the batch. They are **not** TorchScript-scriptable (``torch.jit.script`` of a module
holding one raises a clear error) and not differentiable.

Frames are converted to grey with the BT.601 weights and quantised to uint8 (both OpenCV methods
take 8-bit single-channel images); the threads OpenCV uses are OpenCV's own setting
(``cv2.setNumThreads``).
"""
from __future__ import annotations

from typing import Any

import numpy as np
import torch
from torch import Tensor, nn

from .frames import check_flow_frame_pair, to_grey, work_dtype

__all__ = ["OpenCVFlow", "DIS_PRESETS"]

#: DIS presets by name (``cv2.DISOPTICAL_FLOW_PRESET_*``).
DIS_PRESETS = ("ultrafast", "fast", "medium")


def _grey_u8(frame: Tensor) -> np.ndarray:
    """(B, C, H, W) frame -> (B, H, W) uint8 grey on the host."""
    g = to_grey(frame.detach(), torch.float32)[:, 0]
    return (g * 255.0).round_().clamp_(0, 255).to(torch.uint8).cpu().numpy()


class OpenCVFlow(nn.Module):
    """Dense optical flow with OpenCV's DIS or Farnebäck method (host side, not scriptable).

    Args:
        method: "dis" (Kroeger et al. 2016, ``cv2.DISOpticalFlow``) or "farneback"
            (``cv2.calcOpticalFlowFarneback``).
        preset: DIS preset, "ultrafast" | "fast" | "medium" (default "medium").
        pyr_scale, levels, winsize, iterations, poly_n, poly_sigma: Farnebäck parameters
            (defaults 0.5, 3, 15, 3, 5, 1.2: the values of OpenCV's own Farnebäck sample).

    Shape:
        frame0, frame1: (B, 3, H, W) RGB or (B, 1, H, W) grey; uint8 or float in [0, 1].
        Output: (B, 2, H, W) (u right, v down) in pixels per frame, float32 (float64 for float64
        input), on the frames' device.
    """

    def __init__(
        self,
        method: str = "dis",
        preset: str = "medium",
        pyr_scale: float = 0.5,
        levels: int = 3,
        winsize: int = 15,
        iterations: int = 3,
        poly_n: int = 5,
        poly_sigma: float = 1.2,
    ) -> None:
        super().__init__()
        if method not in ("dis", "farneback"):
            raise ValueError(f"method: expected 'dis' or 'farneback', got {method!r}")
        if preset not in DIS_PRESETS:
            raise ValueError(f"preset: expected one of {', '.join(DIS_PRESETS)}, got {preset!r}")
        if not 0.0 < float(pyr_scale) < 1.0:
            raise ValueError(f"pyr_scale: expected a value in (0, 1), got {pyr_scale}")
        for name, val in (("levels", levels), ("winsize", winsize), ("iterations", iterations), ("poly_n", poly_n)):
            if int(val) < 1:
                raise ValueError(f"{name}: expected >= 1, got {val}")
        self.method = method
        self.preset = preset
        self.farneback = (float(pyr_scale), int(levels), int(winsize), int(iterations), int(poly_n), float(poly_sigma))

    def __prepare_scriptable__(self) -> "OpenCVFlow":
        raise RuntimeError(
            f"the OpenCV flow backend ({self.method}) runs on the host outside the torch graph and is not "
            "TorchScript-scriptable; use backend='torch' for a scriptable model"
        )

    def _calc(self) -> Any:
        import cv2

        if self.method == "dis":
            preset = {
                "ultrafast": cv2.DISOPTICAL_FLOW_PRESET_ULTRAFAST,
                "fast": cv2.DISOPTICAL_FLOW_PRESET_FAST,
                "medium": cv2.DISOPTICAL_FLOW_PRESET_MEDIUM,
            }[self.preset]
            dis = cv2.DISOpticalFlow_create(preset)
            return lambda a, b: dis.calc(a, b, None)
        ps, lv, ws, it, pn, sg = self.farneback
        return lambda a, b: cv2.calcOpticalFlowFarneback(a, b, None, ps, lv, ws, it, pn, sg, 0)

    def forward(self, frame0: Tensor, frame1: Tensor) -> Tensor:
        check_flow_frame_pair(frame0, frame1, "frame0", "frame1")
        g0 = _grey_u8(frame0)
        g1 = _grey_u8(frame1)
        calc = self._calc()
        out = np.stack([calc(np.ascontiguousarray(g0[i]), np.ascontiguousarray(g1[i])) for i in range(g0.shape[0])])
        flow = torch.from_numpy(out).permute(0, 3, 1, 2).contiguous()
        return flow.to(device=frame0.device, dtype=work_dtype(frame0.dtype))

    def extra_repr(self) -> str:
        if self.method == "dis":
            return f"method='dis', preset={self.preset!r}"
        return "method='farneback', pyr_scale={}, levels={}, winsize={}, iterations={}, poly_n={}, poly_sigma={}".format(
            *self.farneback
        )
