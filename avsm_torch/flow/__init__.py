"""Optical-flow backends for the motion channel (see :mod:`avsm_torch.flow.motion` for the public front).

- :class:`ClassicFlow` (``backend="torch"``): torch-native Sun–Roth–Black-style coarse-to-fine
  robust flow with median filtering; batched, device-agnostic, TorchScript-scriptable.
- :class:`OpenCVFlow` (``"opencv-dis"``, ``"opencv-farneback"``): host-side OpenCV methods.
- :class:`RAFTFlow` (``"raft"``): torchvision RAFT from a local weights file.
"""
from .classic import ClassicFlow, classic_flow
from .frames import GREY_WEIGHTS, check_flow, check_flow_frame, check_flow_frame_pair, to_grey, to_unit_range
from .median import median3, median_exact, median_filter, median_separable5
from .opencv import OpenCVFlow
from .raft import RAFTFlow
from .sampling import bspline_smooth, decimate2, upsample_flow2, warp_bspline

__all__ = [
    "ClassicFlow",
    "OpenCVFlow",
    "RAFTFlow",
    "classic_flow",
    "GREY_WEIGHTS",
    "check_flow",
    "check_flow_frame",
    "check_flow_frame_pair",
    "to_grey",
    "to_unit_range",
    "median3",
    "median_exact",
    "median_filter",
    "median_separable5",
    "bspline_smooth",
    "decimate2",
    "upsample_flow2",
    "warp_bspline",
]
