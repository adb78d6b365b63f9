"""Streaming front end for AVSMNet: push frames (and their audio hops) one at a time."""
from __future__ import annotations

from typing import Optional

from torch import Tensor, nn

from ..flow.motion import LAST_FRAME_OPTIONS
from .avsm import AVSMOutput

__all__ = ["AVSMStream"]


class AVSMStream:
    """Keeps the previous frame so a caller can push a video frame by frame.

    Motion for frame t needs frame t+1, so the output for frame t is returned when frame t+1 is
    pushed (one frame of latency); each frame's audio (SH frames, microphone frames or a sphere
    map) travels with its own frame. :meth:`flush` returns the last frame's output.

    Args:
        model: an :class:`~avsm_torch.models.avsm.AVSMNet` (or a scripted one).
        last_frame: how the last frame of a sequence gets its motion map (ALGORITHM.md §1.6):
            ``"reuse"`` reuses the flow magnitude of t−1 → t; ``"zero"`` uses a zero map (no
            motion). Default: the model's ``last_frame`` (YAML ``motion.last_frame``), else
            ``"reuse"``. A one-frame sequence always gets zero motion.

    Example:
        >>> stream = AVSMStream(avsm_torch.create_model("avsm1"))
        >>> for frame, hop in zip(frames, hops):
        ...     out = stream.push(frame, audio=hop)     # None for the first frame
        >>> last = stream.flush()
    """

    def __init__(self, model: nn.Module, last_frame: Optional[str] = None) -> None:
        if last_frame is None:
            last_frame = str(getattr(model, "last_frame", "reuse"))
        if last_frame not in LAST_FRAME_OPTIONS:
            raise ValueError(f"last_frame: expected one of {LAST_FRAME_OPTIONS}, got {last_frame!r}")
        self.model = model
        self.last_frame = last_frame
        self._frame: Optional[Tensor] = None
        self._audio: dict = {}
        self._motion: Optional[Tensor] = None

    @staticmethod
    def _audio_kwargs(audio: Optional[Tensor], mics: Optional[Tensor], audio_map: Optional[Tensor]) -> dict:
        given = {k: v for k, v in (("audio", audio), ("mics", mics), ("audio_map", audio_map)) if v is not None}
        if len(given) > 1:
            raise ValueError(f"audio, mics, audio_map: expected at most one audio input, got {sorted(given)}")
        return given

    def push(
        self, frame: Tensor, audio: Optional[Tensor] = None, mics: Optional[Tensor] = None, audio_map: Optional[Tensor] = None
    ) -> Optional[AVSMOutput]:
        """Add frame t+1 (with its audio); returns the output for frame t, or None for the first frame."""
        kwargs = self._audio_kwargs(audio, mics, audio_map)
        out: Optional[AVSMOutput] = None
        if self._frame is not None:
            if frame.shape != self._frame.shape:
                raise ValueError(
                    f"frame: expected the stream's frame shape {tuple(self._frame.shape)}, got {tuple(frame.shape)}"
                )
            out = self.model(self._frame, next_frame=frame, **self._audio)
            self._motion = out.motion
        self._frame = frame
        self._audio = kwargs
        return out

    def flush(self) -> Optional[AVSMOutput]:
        """Output for the last pushed frame (motion per ``last_frame``); resets the stream."""
        if self._frame is None:
            return None
        motion = self._motion if (self.last_frame == "reuse" and self._motion is not None) else None
        if motion is None:
            out = self.model(self._frame, **self._audio)
        else:
            out = self.model(self._frame, motion_map=motion, **self._audio)
        self._frame, self._audio, self._motion = None, {}, None
        return out
