"""Pairing analysis frames with audio hops, and the audio track of a video file.

Analysis frame ``k`` (time ``start + k / rate``) pairs with the audio samples
``[o + round(k·fs/rate), o + round((k+1)·fs/rate))``, ``o = round(start·fs)``. Both bounds are
computed from ``k`` (exact rational arithmetic, halves rounded up), never by adding a rounded
hop length, so a non-integer hop (48 kHz at 7 frames/s) does not drift: the hops are
contiguous, and after ``K`` frames exactly ``round(K·fs/rate)`` samples are consumed.

Policy when audio and video lengths differ (:class:`AudioHopper` with ``n_frames`` given):

* audio **shorter** than the video: the missing samples are padded with silence (zeros) and,
  when more than ``tolerance`` seconds (default one analysis hop, ``1 / rate``) are missing, one
  ``RuntimeWarning`` says how many seconds;
* audio **longer** than the video: the hops stop at the video's end (``hop(k)`` for
  ``k >= n_frames`` raises ``IndexError``) and, when more than ``tolerance`` seconds are left
  over, one ``RuntimeWarning`` says how many seconds are ignored.

A difference under ``tolerance`` is normal (the video's end falls inside its last analysis
frame, audio codecs pad to whole packets) and is padded or ignored silently.
"""
from __future__ import annotations

import math
import os
import warnings
from fractions import Fraction
from pathlib import Path
from typing import Iterator, Optional, Tuple, Union

import numpy as np
import torch
from torch import Tensor

from ..audio.ambix import frame_bounds, round_half_up

__all__ = ["hop_bounds", "AudioHopper", "read_container_audio"]

PathLike = Union[str, "os.PathLike[str]"]


#: Sample bounds ``[a, b)`` of the audio hop of analysis frame ``k`` at ``rate`` frames per second:
#: ``hop_bounds(k, fs, rate) = (round(k·fs/rate), round((k+1)·fs/rate))``, halves rounded up, in exact
#: rational arithmetic. The pairing's name for the project's one definition,
#: :func:`avsm_torch.audio.ambix.frame_bounds` (a float rate such as 29.97002997 is read as 30000/1001).
hop_bounds = frame_bounds


def _check_positive(name: str, value: float) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)):
        raise TypeError(f"{name}: expected a positive number, got {type(value).__name__}")
    v = float(value)
    if not (math.isfinite(v) and v > 0.0):
        raise ValueError(f"{name}: expected a positive finite number, got {v}")
    return v


class AudioHopper:
    """The audio hop of each analysis frame, with the short/long-audio policy.

    Args:
        signal: (C, T) audio, a float tensor or array (one row per channel).
        fs: sample rate in Hz.
        rate: analysis frames per second (the video reader's ``rate``).
        start: time of analysis frame 0 in seconds on the audio's time axis (sample 0 at
            0 s, aligned with the video's first frame); default 0.
        n_frames: number of analysis frames of the video (``VideoReader.n_frames``). When
            given, the length policy of the module docstring applies. When None, the audio
            alone sets the length: the hops whose first sample lies inside the signal, the
            last one padded with zeros.
        end: the video's end in seconds (``VideoReader.end``), used to measure how much audio
            is missing or left over; default ``start + n_frames / rate``.
        tolerance: length difference in seconds that passes without a warning (default
            ``1 / rate``).

    Shape:
        - ``hop(k)``: (C, b - a), same dtype and device as ``signal``.

    Example:
        >>> hopper = AudioHopper(torch.zeros(4, 48000), 48000, 10.0)
        >>> hopper.hop(3).shape
        torch.Size([4, 4800])
    """

    def __init__(
        self,
        signal: Union[Tensor, np.ndarray],
        fs: float,
        rate: float,
        start: float = 0.0,
        n_frames: Optional[int] = None,
        end: Optional[float] = None,
        tolerance: Optional[float] = None,
    ) -> None:
        if isinstance(signal, np.ndarray):
            signal = torch.from_numpy(signal)
        if not isinstance(signal, Tensor):
            raise TypeError(f"signal: expected a (C, T) tensor or array, got {type(signal).__name__}")
        if signal.dim() != 2:
            raise ValueError(f"signal: expected shape (C, T), got {tuple(signal.shape)}")
        if not signal.is_floating_point():
            raise TypeError(f"signal: expected a floating-point signal, got {signal.dtype}")
        if signal.shape[0] < 1:
            raise ValueError(f"signal: expected at least one channel, got shape {tuple(signal.shape)}")
        self.signal = signal
        self.fs = _check_positive("fs", fs)
        self.rate = _check_positive("rate", rate)
        if self.fs < self.rate:
            raise ValueError(f"fs: expected a sample rate >= rate = {self.rate}, got {self.fs}")
        if isinstance(start, bool) or not isinstance(start, (int, float, np.integer, np.floating)):
            raise TypeError(f"start: expected a number of seconds, got {type(start).__name__}")
        if not (math.isfinite(float(start)) and float(start) >= 0.0):
            raise ValueError(f"start: expected a time >= 0 s, got {start}")
        self.start = float(start)
        self.offset = round_half_up(Fraction(self.start) * Fraction(self.fs))
        total = int(signal.shape[1])
        tol = 1.0 / self.rate if tolerance is None else float(tolerance)
        if not (math.isfinite(tol) and tol >= 0.0):
            raise ValueError(f"tolerance: expected a time >= 0 s, got {tolerance}")

        if n_frames is None:
            if end is not None:
                raise ValueError("end: only meaningful together with n_frames")
            # the frames whose first sample, round(k·fs/rate), lies inside the signal
            avail = max(0, total - self.offset)
            n = 0
            if avail > 0:
                hop = Fraction(self.fs) / Fraction(self.rate)
                n = int(math.ceil((avail - Fraction(1, 2)) / hop))
                while n > 0 and hop_bounds(n - 1, self.fs, self.rate)[0] >= avail:
                    n -= 1  # guard against a rate the shared definition reads differently
                while hop_bounds(n, self.fs, self.rate)[0] < avail:
                    n += 1
            self._n = n
            self.missing_s = 0.0
            self.ignored_s = 0.0
            return

        if isinstance(n_frames, bool) or not isinstance(n_frames, (int, np.integer)) or n_frames < 1:
            raise ValueError(f"n_frames: expected a frame count >= 1, got {n_frames!r}")
        self._n = int(n_frames)
        video_end = self.start + self._n / self.rate if end is None else float(end)
        if not (math.isfinite(video_end) and video_end > self.start):
            raise ValueError(f"end: expected a time after start = {self.start} s, got {end}")
        audio_end = total / self.fs
        self.missing_s = max(0.0, video_end - audio_end)
        self.ignored_s = max(0.0, audio_end - video_end)
        if self.missing_s > tol:
            warnings.warn(
                f"audio is {self.missing_s:.3f} s shorter than the video (audio ends at {audio_end:.3f} s, "
                f"video at {video_end:.3f} s): the missing samples are padded with silence",
                RuntimeWarning,
                stacklevel=2,
            )
        elif self.ignored_s > tol:
            warnings.warn(
                f"audio is {self.ignored_s:.3f} s longer than the video (audio ends at {audio_end:.3f} s, "
                f"video at {video_end:.3f} s): the audio after the video's end is ignored",
                RuntimeWarning,
                stacklevel=2,
            )

    @classmethod
    def for_video(cls, signal: Union[Tensor, np.ndarray], fs: float, reader, **kwargs) -> "AudioHopper":
        """Hopper matched to a :class:`~avsm_torch.io.video.VideoReader` (rate, start, frames, end)."""
        return cls(signal, fs, reader.rate, start=reader.start, n_frames=reader.n_frames, end=reader.end, **kwargs)

    @property
    def n_frames(self) -> int:
        """Number of hops served."""
        return self._n

    def __len__(self) -> int:
        return self._n

    def bounds(self, k: int) -> Tuple[int, int]:
        """Absolute sample bounds ``[a, b)`` in ``signal`` of the hop of frame ``k``."""
        if isinstance(k, bool) or not isinstance(k, (int, np.integer)):
            raise TypeError(f"k: expected an integer frame index, got {type(k).__name__}")
        if not 0 <= k < self._n:
            raise IndexError(f"k: frame index {k} outside the {self._n} frames paired with this audio")
        a, b = hop_bounds(int(k), self.fs, self.rate)
        return self.offset + a, self.offset + b

    def hop(self, k: int) -> Tensor:
        """Audio of analysis frame ``k``: (C, b - a); samples past the signal's end are zeros."""
        a, b = self.bounds(k)
        total = self.signal.shape[1]
        if b <= total:
            return self.signal[:, a:b]
        out = self.signal.new_zeros((self.signal.shape[0], b - a))
        if a < total:
            out[:, : total - a] = self.signal[:, a:]
        return out

    __getitem__ = hop

    def __iter__(self) -> Iterator[Tensor]:
        for k in range(self._n):
            yield self.hop(k)


def _to_float(arr: np.ndarray) -> np.ndarray:
    if arr.dtype == np.float32:
        return arr
    if arr.dtype == np.float64:
        return arr.astype(np.float32)
    if arr.dtype == np.int16:
        return arr.astype(np.float32) / 32768.0
    if arr.dtype == np.int32:
        return (arr.astype(np.float64) / 2147483648.0).astype(np.float32)
    if arr.dtype == np.uint8:
        return (arr.astype(np.float32) - 128.0) / 128.0
    raise ValueError(f"unsupported audio sample type {arr.dtype}")


def read_container_audio(
    path: PathLike, stream: int = 0, expected_fs: Optional[int] = None
) -> Tuple[Tensor, int]:
    """Decode the audio track of a video container (MP4, MKV, MOV, ...) through PyAV.

    Sample 0 of the result is aligned with the first video frame (the time origin of
    :class:`~avsm_torch.io.video.VideoReader`): an audio stream that starts later is preceded by
    zeros, one that starts earlier loses its leading samples. Channels are returned in the
    file's order (for an ambiX track: ACN, as stored); no remixing is done. The whole track is
    decoded into memory (as ``read_ambix`` does for WAV files).

    Args:
        path: the container file.
        stream: index among the file's audio streams (default the first).
        expected_fs: when given, the sample rate the caller needs; a different rate raises.

    Returns:
        ``(signal, fs)``: (C, T) float32 tensor in [-1, 1] and the sample rate in Hz.

    Raises:
        ImportError: PyAV is not installed (``pip install 'avsm_torch[av]'``).
        FileNotFoundError: ``path`` does not exist.
        ValueError: not a readable container, no such audio stream, wrong sample rate.
    """
    try:
        import av  # type: ignore[import-not-found]
    except ImportError as exc:
        raise ImportError(
            "reading the audio track of a video file needs PyAV, the optional 'av' extra: "
            "pip install 'avsm_torch[av]' (or pip install av); or pass the audio as a separate "
            "WAV/FLAC file"
        ) from exc
    p = Path(path)
    if not p.exists():
        raise FileNotFoundError(f"path: no such file: '{p}'")
    try:
        container = av.open(str(p))
    except Exception as exc:  # PyAV raises its own error classes
        raise ValueError(f"path: could not open '{p}' as a media container: {exc}") from exc
    with container:
        audio = container.streams.audio
        if len(audio) == 0:
            raise ValueError(f"path: '{p}' has no audio stream")
        if isinstance(stream, bool) or not isinstance(stream, int) or not 0 <= stream < len(audio):
            raise ValueError(f"stream: expected an audio stream index in [0, {len(audio)}), got {stream!r}")
        st = audio[stream]
        video_t0 = 0.0
        if len(container.streams.video) > 0:
            vs = container.streams.video[0]
            if vs.start_time is not None and vs.time_base is not None:
                video_t0 = float(vs.start_time * vs.time_base)
        chunks = []
        fs: Optional[int] = None
        first_t: Optional[float] = None
        for frame in container.decode(st):
            if fs is None:
                fs = int(frame.sample_rate)
                first_t = float(frame.time) if frame.time is not None else video_t0
            elif int(frame.sample_rate) != fs:
                raise ValueError(f"path: the sample rate of '{p}' changes mid-stream ({fs} -> {frame.sample_rate} Hz)")
            arr = frame.to_ndarray()
            channels = len(frame.layout.channels)
            if not frame.format.is_planar:
                arr = arr.reshape(-1, channels).T
            chunks.append(_to_float(np.ascontiguousarray(arr)))
    if fs is None or not chunks:
        raise ValueError(f"path: the audio stream of '{p}' holds no samples")
    if expected_fs is not None and int(expected_fs) != fs:
        raise ValueError(f"expected_fs: expected {expected_fs} Hz, but '{p}' is sampled at {fs} Hz")
    signal = np.concatenate(chunks, axis=1)
    shift = int(round((first_t - video_t0) * fs))
    if shift > 0:
        signal = np.concatenate([np.zeros((signal.shape[0], shift), np.float32), signal], axis=1)
    elif shift < 0:
        signal = signal[:, -shift:]
    return torch.from_numpy(np.ascontiguousarray(signal)), fs
