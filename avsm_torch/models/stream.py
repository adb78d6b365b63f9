"""Streaming front ends for AVSMNet: push frames (and their audio hops) one at a time.

:class:`AVSMStream` returns one output per pushed frame; :class:`BatchedAVSMStream` gives the
same outputs with N frames per model call (what ``avsm run --batch N`` uses).
"""
from __future__ import annotations

from typing import Any, Dict, List, Optional, Sequence, Tuple

import torch
from torch import Tensor, nn

from ..flow.motion import LAST_FRAME_OPTIONS
from .avsm import AVSMOutput

__all__ = ["AVSMStream", "BatchedAVSMStream"]

AudioKwargs = Dict[str, Tensor]


def _audio_kwargs(audio: Optional[Tensor], mics: Optional[Tensor], audio_map: Optional[Tensor]) -> AudioKwargs:
    given = {k: v for k, v in (("audio", audio), ("mics", mics), ("audio_map", audio_map)) if v is not None}
    if len(given) > 1:
        raise ValueError(f"audio, mics, audio_map: expected at most one audio input, got {sorted(given)}")
    return given


def _signature(kwargs: AudioKwargs) -> Tuple[Tuple[str, Tuple[int, ...]], ...]:
    """What must agree for frames to share a model call: the audio input and its shape past the batch."""
    return tuple(sorted((k, tuple(v.shape[1:])) for k, v in kwargs.items()))


def _cat(tensors: Sequence[Tensor]) -> Tensor:
    return tensors[0] if len(tensors) == 1 else torch.cat(list(tensors))


def _rows(value: Any, rows: slice) -> Any:
    """``value`` (a tensor, or a dict / list of them) restricted to the batch rows ``rows``."""
    if isinstance(value, Tensor):
        return value[rows]
    if isinstance(value, dict):
        return {k: _rows(v, rows) for k, v in value.items()}
    if isinstance(value, list):
        return [_rows(v, rows) for v in value]
    return value


def _split_output(out: AVSMOutput, parts: int) -> List[AVSMOutput]:
    """Split a batched output into ``parts`` outputs of equal batch size, field by field."""
    if parts == 1:
        return [out]
    n = out.saliency.shape[0] // parts
    fields = out._asdict()
    return [type(out)(**{k: _rows(v, slice(p * n, (p + 1) * n)) for k, v in fields.items()}) for p in range(parts)]


class BatchedAVSMStream:
    """Frames in, per-frame outputs out, in order, with N frames per model call.

    The outputs are those of :class:`AVSMStream`: frame t runs with ``next_frame`` = frame t+1
    (one frame of latency) and the sequence's last frame gets its motion per ``last_frame``.
    Up to N + 1 frames are buffered; once N + 1 are in, frames ``t..t+N−1`` run in one call
    with ``next_frame`` = ``t+1..t+N`` and the last one is kept for the next call. Frames whose
    audio differs in kind or shape (e.g. hops of a non-integer fs/rate) run in separate calls.

    Args:
        model: an :class:`~avsm_torch.models.avsm.AVSMNet` (or a scripted one).
        last_frame: ``"reuse"`` or ``"zero"``, as for :class:`AVSMStream` (default: the model's).
        batch: frames per model call (>= 1).

    Examples:
        >>> import torch, avsm_torch
        >>> stream = BatchedAVSMStream(avsm_torch.create_model("avsm1"), batch=2)
        >>> frames = [torch.rand(1, 3, 48, 64) for _ in range(3)]
        >>> hops = [0.01 * torch.randn(1, 4, 441) for _ in range(3)]   # first-order ambiX
        >>> outs = []
        >>> for frame, hop in zip(frames, hops):
        ...     outs += stream.push(frame, audio=hop)   # [] or the outputs now complete
        >>> outs += stream.flush()
        >>> len(outs), outs[0].avsm1.shape
        (3, torch.Size([1, 1, 6, 8]))
    """

    def __init__(self, model: nn.Module, last_frame: Optional[str] = None, batch: int = 1) -> None:
        if last_frame is None:
            last_frame = str(getattr(model, "last_frame", "reuse"))
        if last_frame not in LAST_FRAME_OPTIONS:
            raise ValueError(f"last_frame: expected one of {LAST_FRAME_OPTIONS}, got {last_frame!r}")
        if isinstance(batch, bool) or not isinstance(batch, int) or batch < 1:
            raise ValueError(f"batch: expected an integer >= 1, got {batch!r}")
        self.model = model
        self.last_frame = last_frame
        self.batch = batch
        self._frames: List[Tensor] = []
        self._audio: List[AudioKwargs] = []
        self._motion: Optional[Tensor] = None

    def push(
        self, frame: Tensor, audio: Optional[Tensor] = None, mics: Optional[Tensor] = None, audio_map: Optional[Tensor] = None
    ) -> List[AVSMOutput]:
        """Add a frame (with its audio); returns the outputs now complete (possibly none)."""
        kwargs = _audio_kwargs(audio, mics, audio_map)
        if self._frames and frame.shape != self._frames[0].shape:
            raise ValueError(f"frame: expected the stream's frame shape {tuple(self._frames[0].shape)}, got {tuple(frame.shape)}")
        self._frames.append(frame)
        self._audio.append(kwargs)
        if len(self._frames) <= self.batch:
            return []
        outs = self._run(self._frames[:-1], self._frames[1:], self._audio[:-1])
        self._frames, self._audio = self._frames[-1:], self._audio[-1:]
        return outs

    def flush(self) -> List[AVSMOutput]:
        """Outputs of the frames still buffered (motion of the last one per ``last_frame``); resets the stream."""
        if not self._frames:
            return []
        outs = self._run(self._frames[:-1], self._frames[1:], self._audio[:-1]) if len(self._frames) > 1 else []
        kwargs = dict(self._audio[-1])
        if self.last_frame == "reuse" and self._motion is not None:
            kwargs["motion_map"] = self._motion
        outs.append(self.model(self._frames[-1], **kwargs))
        self._frames, self._audio, self._motion = [], [], None
        return outs

    def _run(self, frames: List[Tensor], nexts: List[Tensor], audio: List[AudioKwargs]) -> List[AVSMOutput]:
        outs: List[AVSMOutput] = []
        i = 0
        while i < len(frames):
            j = i + 1
            while j < len(frames) and _signature(audio[j]) == _signature(audio[i]):
                j += 1
            kwargs = {k: _cat([a[k] for a in audio[i:j]]) for k in audio[i]}
            out = self.model(_cat(frames[i:j]), next_frame=_cat(nexts[i:j]), **kwargs)
            self._motion = out.motion[-frames[i].shape[0] :]
            outs.extend(_split_output(out, j - i))
            i = j
        return outs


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

    Examples:
        >>> import torch, avsm_torch
        >>> stream = AVSMStream(avsm_torch.create_model("avsm1"))
        >>> frames = [torch.rand(1, 3, 48, 64) for _ in range(3)]
        >>> hops = [0.01 * torch.randn(1, 4, 441) for _ in range(3)]   # first-order ambiX
        >>> outs = [stream.push(f, audio=a) for f, a in zip(frames, hops)]
        >>> outs[0] is None, outs[1].avsm1.shape          # one frame of latency
        (True, torch.Size([1, 1, 6, 8]))
        >>> stream.flush().avsm1.shape                    # the last frame
        torch.Size([1, 1, 6, 8])
    """

    def __init__(self, model: nn.Module, last_frame: Optional[str] = None) -> None:
        self._stream = BatchedAVSMStream(model, last_frame, batch=1)

    @property
    def model(self) -> nn.Module:
        return self._stream.model

    @property
    def last_frame(self) -> str:
        return self._stream.last_frame

    def push(
        self, frame: Tensor, audio: Optional[Tensor] = None, mics: Optional[Tensor] = None, audio_map: Optional[Tensor] = None
    ) -> Optional[AVSMOutput]:
        """Add frame t+1 (with its audio); returns the output for frame t, or None for the first frame."""
        outs = self._stream.push(frame, audio, mics, audio_map)
        return outs[0] if outs else None

    def flush(self) -> Optional[AVSMOutput]:
        """Output for the last pushed frame (motion per ``last_frame``); resets the stream."""
        outs = self._stream.flush()
        return outs[0] if outs else None
