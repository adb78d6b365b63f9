"""torchvision RAFT (Teed & Deng 2020) as a flow backend, from a local weights file only.

``RAFTFlow`` builds ``torchvision.models.optical_flow.raft_small`` or ``raft_large`` with
``weights=None`` and loads the state dict the user points to with ``weights_path``; it never
downloads anything. (torchvision's published checkpoints are such state dicts: fetch one yourself
and pass its path.) The network always runs in eval mode, without autograd, and the backend is not
TorchScript-scriptable.
"""
from __future__ import annotations

import os
from typing import Optional, Union

import torch
import torch.nn.functional as F
from torch import Tensor, nn

from .frames import check_flow_frame_pair, work_dtype

__all__ = ["RAFTFlow", "RAFT_MODELS"]

RAFT_MODELS = ("raft_small", "raft_large")


class RAFTFlow(nn.Module):
    """Dense optical flow with torchvision's RAFT and user-supplied local weights.

    Args:
        weights_path: path of a saved ``state_dict`` (``torch.save(model.state_dict(), path)``)
            of the chosen architecture. Required; nothing is downloaded.
        model: "raft_small" (default) or "raft_large".
        num_flow_updates: recurrent refinement steps (default 12, torchvision's default).

    Shape:
        frame0, frame1: (B, 3, H, W) RGB or (B, 1, H, W) grey (repeated to RGB); uint8 or float in
        [0, 1]. Frames are padded (replicate) to sides that are multiples of 8 and at least 128, and
        the flow is cropped back.
        Output: (B, 2, H, W) (u right, v down) in pixels per frame, float32 (float64 for float64
        input).
    """

    def __init__(
        self,
        weights_path: Optional[Union[str, "os.PathLike[str]"]] = None,
        model: str = "raft_small",
        num_flow_updates: int = 12,
    ) -> None:
        super().__init__()
        if model not in RAFT_MODELS:
            raise ValueError(f"model: expected one of {', '.join(RAFT_MODELS)}, got {model!r}")
        if weights_path is None:
            raise ValueError(
                "weights_path: the 'raft' backend needs a local state_dict file for "
                f"torchvision's {model} (nothing is ever downloaded); pass weights_path=..."
            )
        path = os.fspath(weights_path)
        if not os.path.isfile(path):
            raise FileNotFoundError(f"weights_path: no such file {path!r}")
        if int(num_flow_updates) < 1:
            raise ValueError(f"num_flow_updates: expected >= 1, got {num_flow_updates}")
        from torchvision.models import optical_flow

        net = getattr(optical_flow, model)(weights=None, progress=False)
        state = torch.load(path, map_location="cpu", weights_only=True)
        if isinstance(state, dict) and "state_dict" in state and isinstance(state["state_dict"], dict):
            state = state["state_dict"]
        try:
            net.load_state_dict(state)
        except (RuntimeError, TypeError, AttributeError) as err:
            raise ValueError(f"weights_path: {path!r} is not a state_dict of torchvision's {model}: {err}") from None
        self.net = net.eval()
        self.model = model
        self.weights_path = path
        self.num_flow_updates = int(num_flow_updates)

    def __prepare_scriptable__(self) -> "RAFTFlow":
        raise RuntimeError(
            "the RAFT flow backend is not TorchScript-scriptable (host-side padding and weight loading); "
            "use backend='torch' for a scriptable model"
        )

    def train(self, mode: bool = True) -> "RAFTFlow":
        """Fixed weights: the network stays in eval mode whatever ``mode`` says."""
        super().train(mode)
        self.net.eval()
        return self

    def forward(self, frame0: Tensor, frame1: Tensor) -> Tensor:
        check_flow_frame_pair(frame0, frame1, "frame0", "frame1")
        h, w = frame0.shape[2], frame0.shape[3]
        # RAFT needs sides that are multiples of 8 and at least 128 (its 4-level correlation
        # pyramid at 1/8 resolution): pad with replicated borders, crop the flow back.
        ph, pw = max(128, -(-h // 8) * 8) - h, max(128, -(-w // 8) * 8) - w
        dtype = next(self.net.parameters()).dtype

        def prep(x: Tensor) -> Tensor:
            y = x.to(dtype) / 255.0 if x.dtype == torch.uint8 else x.to(dtype)
            if y.shape[1] == 1:
                y = y.expand(-1, 3, -1, -1)
            y = y * 2.0 - 1.0  # torchvision's RAFT takes images in [-1, 1]
            if ph or pw:
                y = F.pad(y, (0, pw, 0, ph), mode="replicate")
            return y

        with torch.no_grad():
            flows = self.net(prep(frame0), prep(frame1), num_flow_updates=self.num_flow_updates)
        return flows[-1][:, :, :h, :w].to(work_dtype(frame0.dtype))

    def extra_repr(self) -> str:
        return f"model={self.model!r}, weights_path={self.weights_path!r}, num_flow_updates={self.num_flow_updates}"
