"""Reading ambiX / multichannel audio files and cutting them into frames aligned to a video rate.

* :func:`read_ambix` — a WAV/FLAC file (soundfile) as ambiX (ACN/SN3D, (N+1)² channels), or
  first-order FuMa (W X Y Z, W at −3 dB) converted to ambiX.
* :func:`read_multichannel` — any multichannel file (e.g. a microphone-array recording).
  (FLAC holds at most 8 channels: higher-order ambiX and array recordings come as WAV/RF64/CAF.)
* :func:`frame_bounds`, :func:`num_frames`, :func:`frames`, :func:`stack_frames` — video-aligned
  framing. With hop = fs/fps (4410 samples at 44.1 kHz and 10 fps), frame k covers samples
  [round(k·fs/fps), round((k+1)·fs/fps)), computed from k with exact rational arithmetic, so a
  non-integer hop (e.g. 44100/29.97) never drifts: frames are 1471 or 1472 samples long and
  frame k always starts at the sample nearest to k/fps seconds. ``round`` is round-half-up.
  Frames are produced while their start lies inside the signal; the last, partial frame is
  padded with zeros to its full length (so every frame has the length its bounds say, or
  ``frame_len`` when given).
"""
from __future__ import annotations

import math
import numbers
import os
from fractions import Fraction
from typing import Iterator, Optional, Tuple, Union

import numpy as np
import torch
from torch import Tensor

from .sh import fuma_to_ambix

__all__ = ["read_ambix", "read_multichannel", "frame_bounds", "num_frames", "frames", "stack_frames", "round_half_up"]

Rate = Union[int, float, Fraction]


def read_multichannel(path: Union[str, os.PathLike], expected_fs: Optional[int] = None) -> Tuple[Tensor, int]:
    """Read a multichannel WAV/FLAC (anything soundfile reads) as float32 (C, T) and its sample rate.

    Raises:
        FileNotFoundError: ``path`` does not exist.
        ValueError: the file cannot be decoded, or its sample rate differs from ``expected_fs``.
    """
    import soundfile as sf  # local: soundfile needs libsndfile, only the readers depend on it

    p = os.fspath(path)
    if not os.path.isfile(p):
        raise FileNotFoundError(f"path: audio file not found: {p!r}")
    try:
        data, fs = sf.read(p, dtype="float32", always_2d=True)
    except Exception as exc:  # soundfile raises its own LibsndfileError / RuntimeError types
        raise ValueError(f"path: cannot read audio file {p!r}: {exc}") from exc
    fs = int(fs)
    if expected_fs is not None and fs != int(expected_fs):
        raise ValueError(f"path: sample rate of {p!r} is {fs} Hz, expected {int(expected_fs)} Hz")
    return torch.from_numpy(np.ascontiguousarray(data.T)), fs


def read_ambix(
    path: Union[str, os.PathLike], expected_fs: Optional[int] = None, normalization: str = "sn3d"
) -> Tuple[Tensor, int]:
    """Read an ambisonic file as ambiX (ACN/SN3D) float32 (C, T) and its sample rate.

    Args:
        path: WAV/FLAC file with (N+1)² channels.
        expected_fs: if given, the sample rate the caller expects (ValueError otherwise).
        normalization: ``"sn3d"`` (the file is ambiX: ACN order, SN3D) or ``"fuma"`` (first-order
            B-format W X Y Z with W at −3 dB, converted to ambiX W Y Z X).

    Raises:
        ValueError: channel count is not (N+1)² (e.g. 6 = FOA plus a head-locked stereo pair: drop
            those two first), FuMa with other than 4 channels, wrong sample rate, unreadable file.
    """
    if normalization not in ("sn3d", "fuma"):
        raise ValueError(f"normalization: expected 'sn3d' or 'fuma', got {normalization!r}")
    x, fs = read_multichannel(path, expected_fs)
    c = x.shape[0]
    n = math.isqrt(c)
    if n * n != c:
        raise ValueError(
            f"path: {os.fspath(path)!r} has {c} channels; ambiX needs (N+1)^2 channels (1, 4, 9, 16, ...)"
            + (" (6 channels: first order plus a head-locked stereo pair? keep channels 0-3)" if c == 6 else "")
        )
    if normalization == "fuma":
        if c != 4:
            raise ValueError(f"path: FuMa conversion is implemented for first order (4 channels) only, got {c} channels")
        x = fuma_to_ambix(x, dim=0)
    return x.contiguous(), fs


# ---------------------------------------------------------------------- framing
def _rate(x: Rate, name: str) -> Fraction:
    if isinstance(x, bool) or not isinstance(x, numbers.Real):
        raise TypeError(f"{name}: expected a number, got {type(x).__name__}")
    if isinstance(x, numbers.Rational):
        f = Fraction(int(x.numerator), int(x.denominator))
    else:
        if not math.isfinite(float(x)):
            raise ValueError(f"{name}: expected a finite positive rate, got {x!r}")
        f = Fraction(float(x)).limit_denominator(1_000_000)  # 29.97002997... -> 30000/1001
    if f <= 0:
        raise ValueError(f"{name}: expected a positive rate, got {x!r}")
    return f


def round_half_up(q: Fraction) -> int:
    """The nearest integer to ``q``, halves rounded up (exact: ``q`` is a Fraction)."""
    return math.floor(q + Fraction(1, 2))


def frame_bounds(k: int, fs: Rate, fps: Rate) -> Tuple[int, int]:
    """Sample range [start, stop) of video-aligned frame ``k``: [round(k·fs/fps), round((k+1)·fs/fps)).

    ``fps`` may be a float (a float like 29.97002997 is read as 30000/1001) or a ``Fraction``.
    """
    if isinstance(k, bool) or not isinstance(k, numbers.Integral) or k < 0:
        raise ValueError(f"k: expected a non-negative int frame index, got {k!r}")
    k = int(k)
    hop = _rate(fs, "fs") / _rate(fps, "fps")
    return round_half_up(k * hop), round_half_up((k + 1) * hop)


def num_frames(num_samples: int, fs: Rate, fps: Rate) -> int:
    """Number of frames whose start lies inside a signal of ``num_samples`` samples."""
    if isinstance(num_samples, bool) or not isinstance(num_samples, int) or num_samples < 0:
        raise ValueError(f"num_samples: expected a non-negative int, got {num_samples!r}")
    hop = _rate(fs, "fs") / _rate(fps, "fps")
    # start(k) = floor(k*hop + 1/2) < n  <=>  k*hop + 1/2 < n  <=>  k < (n - 1/2)/hop
    if num_samples == 0:
        return 0
    bound = (num_samples - Fraction(1, 2)) / hop
    return math.ceil(bound)


def frames(x: Tensor, fs: Rate, fps: Rate, frame_len: Optional[int] = None) -> Iterator[Tensor]:
    """Iterate over video-aligned frames of ``x`` (C, T) (or (T,)).

    Frame k starts at round(k·fs/fps); it is ``x[..., start:stop]`` from :func:`frame_bounds`, or
    ``x[..., start:start + frame_len]`` when ``frame_len`` is given (e.g. a fixed length for
    batching when the hop is not an integer). The last frame is zero-padded to its full length.
    """
    if not torch.is_tensor(x):
        raise TypeError(f"x: expected a Tensor (C, T), got {type(x).__name__}")
    if frame_len is not None and (isinstance(frame_len, bool) or not isinstance(frame_len, int) or frame_len < 1):
        raise ValueError(f"frame_len: expected a positive int or None, got {frame_len!r}")
    t = x.shape[-1]
    for k in range(num_frames(t, fs, fps)):
        start, stop = frame_bounds(k, fs, fps)
        if frame_len is not None:
            stop = start + frame_len
        seg = x[..., start:min(stop, t)]
        if stop > t:
            seg = torch.nn.functional.pad(seg, (0, stop - t))
        yield seg


def stack_frames(x: Tensor, fs: Rate, fps: Rate, frame_len: int, start_frame: int = 0, count: Optional[int] = None) -> Tensor:
    """Frames ``start_frame .. start_frame + count − 1`` of ``x`` (C, T) stacked as a batch (count, C, frame_len)."""
    total = num_frames(x.shape[-1], fs, fps)
    if count is None:
        count = total - start_frame
    out = []
    for k in range(start_frame, start_frame + count):
        start, _ = frame_bounds(k, fs, fps)
        seg = x[..., start:start + frame_len]
        if seg.shape[-1] < frame_len:
            seg = torch.nn.functional.pad(seg, (0, frame_len - seg.shape[-1]))
        out.append(seg)
    if not out:
        return x.new_zeros((0,) + tuple(x.shape[:-1]) + (frame_len,))
    return torch.stack(out)
