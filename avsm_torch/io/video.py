"""Video frames through OpenCV, resampled in time by timestamp to the analysis rate.

Resampling rule (the one thing to know). Source frame ``j`` has the presentation time ``tau_j``
reported by the decoder (``CAP_PROP_POS_MSEC``), measured from the first frame, so
``tau_0 = 0``. Its presentation interval is ``[tau_j, tau_{j+1})``; the last frame's interval
ends at ``tau_last + 1 / fps``. Analysis frame ``k`` has the time ``t_k = start + k / rate``
and takes the source frame whose interval contains ``t_k``: the last frame with
``tau_j <= t_k``. A timestamp within ``time_tolerance`` (0.5 ms, or 5 % of a frame period
when that is shorter) of ``t_k`` counts as ``<= t_k``, to absorb container rounding. Because
the decoder's own timestamps are used, variable-frame-rate files resample correctly too; a
constant-rate file gives ``j = floor(t_k * fps)``.

The analysis frames are those with ``t_k < end`` (``end`` defaults to, and is clipped to,
the duration ``frame_count / fps`` as the container announces it). Frames are decoded one
after the other (``grab``) and only the ones that can be yielded are converted, so memory does
not depend on the video's length. A ``start`` more than a few seconds in is reached by a seek
that lands before ``start`` and is then refined by decoding forward, so the rule above holds
exactly after a seek as well.
"""
from __future__ import annotations

import math
import os
import warnings
from pathlib import Path
from typing import Iterator, Optional, Tuple, Union

import cv2
import numpy as np

__all__ = ["VideoReader", "read_frame_rgb"]

PathLike = Union[str, "os.PathLike[str]"]

# A start further in than this is reached by seeking instead of decoding every frame.
_SEEK_MIN_S = 4.0
# How far before ``start`` the first seek aims (doubled while the seek overshoots).
_SEEK_MARGIN_S = 1.0


def _check_path(path: PathLike, name: str = "path") -> Path:
    if not isinstance(path, (str, os.PathLike)):
        raise TypeError(f"{name}: expected a file path (str or os.PathLike), got {type(path).__name__}")
    p = Path(path)
    if not p.exists():
        raise FileNotFoundError(f"{name}: no such file: '{p}'")
    if not p.is_file():
        raise ValueError(f"{name}: expected a file, got a directory or special file: '{p}'")
    return p


def read_frame_rgb(path: PathLike) -> np.ndarray:
    """Read an image file as RGB.

    Args:
        path: an image file OpenCV can decode (PNG, JPEG, TIFF, ...).

    Returns:
        (H, W, 3) uint8 RGB array. Grey images are expanded to three channels, 16-bit images
        are scaled to 8 bits, and an image with an alpha channel is composited on black
        (a transparent pixel is black, a half-transparent one half as bright), with a
        ``UserWarning`` saying so.

    Raises:
        FileNotFoundError: the file does not exist.
        ValueError: the file is not an image OpenCV can read, or a JPEG whose data end before
            the image does (OpenCV would decode it half, grey below the cut).
    """
    p = _check_path(path)
    img = cv2.imread(str(p), cv2.IMREAD_UNCHANGED)
    if img is None or img.size == 0:
        raise ValueError(f"path: could not read '{p}' as an image (not an image format OpenCV can decode)")
    _check_complete(p)
    if img.dtype == np.uint16:
        img = (img.astype(np.float32) * (255.0 / 65535.0) + 0.5).astype(np.uint8)
    elif img.dtype != np.uint8:
        raise ValueError(f"path: expected an 8- or 16-bit image, got pixel type {img.dtype} in '{p}'")
    if img.ndim == 2:
        return np.ascontiguousarray(np.repeat(img[:, :, None], 3, axis=2))
    if img.shape[2] == 4:
        alpha = img[:, :, 3:4].astype(np.float32) / 255.0
        if bool((alpha < 1.0).any()):
            warnings.warn(f"path: '{p.name}' has transparent pixels; the image is composited on black "
                          f"(min alpha {float(alpha.min()):.3g})", UserWarning, stacklevel=2)
        rgb = cv2.cvtColor(img[:, :, :3], cv2.COLOR_BGR2RGB).astype(np.float32) * alpha
        return np.ascontiguousarray(np.clip(np.rint(rgb), 0, 255).astype(np.uint8))
    if img.shape[2] == 3:
        return cv2.cvtColor(img, cv2.COLOR_BGR2RGB)
    if img.shape[2] == 1:
        return np.ascontiguousarray(np.repeat(img, 3, axis=2))
    raise ValueError(f"path: expected 1, 3 or 4 image channels, got {img.shape[2]} in '{p}'")


def _check_complete(p: Path) -> None:
    """Raise ``ValueError`` for a JPEG file whose data end before its image does."""
    with open(p, "rb") as fh:
        magic = fh.read(2)
    if magic != b"\xff\xd8":
        return
    try:
        from PIL import Image
    except ImportError:  # pragma: no cover - Pillow comes with matplotlib
        with open(p, "rb") as fh:
            data = fh.read()
        truncated = data.rfind(b"\xff\xd9") < 0
    else:
        try:
            with Image.open(p) as im:
                im.load()
            truncated = False
        except OSError as e:
            truncated = "truncated" in str(e)
    if truncated:
        raise ValueError(f"path: '{p}' is truncated (the JPEG data end before the image does); "
                         "re-export or re-download the file")


def _why_unopenable(p: Path) -> str:
    """Best explanation of why OpenCV could not open ``p`` (uses PyAV when it is installed)."""
    try:
        import av  # type: ignore[import-not-found]
    except ImportError:
        return "not a video OpenCV can decode, or a zero-length video with no frames"
    try:
        with av.open(str(p)) as c:
            streams = c.streams.video
            if len(streams) == 0:
                return "the file has no video stream (zero-length video or audio only)"
            if streams[0].frames == 0:
                return "zero-length video: the video stream holds no frames"
            return f"its video codec '{streams[0].codec_context.name}' is not supported by OpenCV"
    except Exception:  # PyAV could not read it either
        return "not a video file (no decoder recognises it)"


class VideoReader:
    """Iterate the analysis frames of a video, resampled in time by timestamp.

    Args:
        path: a video file OpenCV (FFmpeg backend) can decode.
        rate: analysis frames per second (default 10, the seed's 100 ms frames).
        start: time of analysis frame 0 in seconds from the first frame (default 0).
        end: analysis stops before this time in seconds (default: the end of the video;
            a later ``end`` is clipped to the duration).

    Yields:
        ``(k, t_k, frame)``: the analysis index, its time ``start + k / rate`` in seconds and
        the (H, W, 3) uint8 RGB source frame whose presentation interval contains ``t_k``
        (see the module docstring for the rule). A source frame that serves several analysis
        frames (``rate`` above the source rate) is yielded as separate copies.

    Raises:
        FileNotFoundError: ``path`` does not exist.
        ValueError: ``path`` is not a readable video, or has no frames; ``rate <= 0``;
            ``start`` at or beyond the end; ``end <= start``.

    Example:
        >>> for k, t, frame in VideoReader("clip.mp4", rate=10.0):  # doctest: +SKIP
        ...     pass
    """

    def __init__(
        self,
        path: PathLike,
        rate: float = 10.0,
        start: Optional[float] = None,
        end: Optional[float] = None,
    ) -> None:
        self.path = _check_path(path)
        self.rate = self._check_time("rate", rate, positive=True)
        if self.path.stat().st_size == 0:
            raise ValueError(f"path: '{self.path}' is empty (0 bytes): zero-length video")
        if cv2.haveImageReader(str(self.path)):
            raise ValueError(f"path: '{self.path}' is an image, not a video (use read_frame_rgb for images)")
        cap = self._open_capture()
        try:
            fps = float(cap.get(cv2.CAP_PROP_FPS))
            count = float(cap.get(cv2.CAP_PROP_FRAME_COUNT))
            if not cap.grab():
                raise ValueError(f"path: '{self.path}' holds no decodable video frames (zero-length video)")
            self._tau0_ms = float(cap.get(cv2.CAP_PROP_POS_MSEC))
            ok, first = cap.retrieve()
            if not ok or first is None:
                raise ValueError(f"path: could not decode the first frame of '{self.path}'")
        finally:
            cap.release()
        if not (math.isfinite(fps) and fps > 0.0):
            raise ValueError(f"path: '{self.path}' does not announce a frame rate (got {fps}); cannot time its frames")
        self._fps = fps
        self._shape = (int(first.shape[0]), int(first.shape[1]))
        if math.isfinite(count) and 0 < count < 1e12:
            self._count = int(round(count))
        else:  # the container announces no length: count the frames once (constant memory)
            self._count = self._count_frames()
        if self._count <= 0:
            raise ValueError(f"path: '{self.path}' holds no video frames (zero-length video)")
        self._duration = self._count / self._fps
        self._tol = min(5e-4, 0.05 / self._fps)

        s = 0.0 if start is None else self._check_time("start", start)
        if s < 0.0:
            raise ValueError(f"start: expected a time >= 0 s, got {s}")
        if s >= self._duration:
            raise ValueError(
                f"start: {s} s is at or beyond the end of '{self.path.name}' (duration {self._duration:.3f} s)"
            )
        if end is None:
            e = self._duration
        else:
            e = self._check_time("end", end)
            if e <= s:
                raise ValueError(f"end: expected a time after start = {s} s, got {e} s")
            e = min(e, self._duration)
        self.start = s
        self.end = e
        # Analysis frames: t_k = s + k / rate < e.
        self._n = max(1, int(math.ceil((e - s) * self.rate - 1e-9)))

    @staticmethod
    def _check_time(name: str, value: float, positive: bool = False) -> float:
        if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)):
            raise TypeError(f"{name}: expected a number of seconds, got {type(value).__name__}")
        v = float(value)
        if not math.isfinite(v):
            raise ValueError(f"{name}: expected a finite number, got {v}")
        if positive and v <= 0.0:
            raise ValueError(f"{name}: expected a positive number of frames per second, got {v}")
        return v

    def _open_capture(self) -> "cv2.VideoCapture":
        cap = cv2.VideoCapture(str(self.path), cv2.CAP_FFMPEG)
        if not cap.isOpened():
            cap.release()
            raise ValueError(f"path: could not open '{self.path}' as a video: {_why_unopenable(self.path)}")
        return cap

    def _count_frames(self) -> int:
        cap = self._open_capture()
        n = 0
        try:
            while cap.grab():
                n += 1
        finally:
            cap.release()
        return n

    # -- properties -------------------------------------------------------------------------

    @property
    def fps(self) -> float:
        """Source frame rate announced by the container (frames per second)."""
        return self._fps

    @property
    def frame_count(self) -> int:
        """Number of source frames announced by the container."""
        return self._count

    @property
    def duration(self) -> float:
        """Source duration in seconds, ``frame_count / fps``."""
        return self._duration

    @property
    def size(self) -> Tuple[int, int]:
        """Frame size ``(H, W)`` in pixels."""
        return self._shape

    @property
    def n_frames(self) -> int:
        """Number of analysis frames between ``start`` and ``end`` at ``rate``."""
        return self._n

    def __len__(self) -> int:
        return self._n

    def time(self, k: int) -> float:
        """Time ``t_k = start + k / rate`` of analysis frame ``k`` in seconds."""
        return self.start + k / self.rate

    def __repr__(self) -> str:
        return (
            f"VideoReader('{self.path.name}', {self._shape[1]}x{self._shape[0]}, fps={self._fps:g}, "
            f"frames={self._count}, rate={self.rate:g}, start={self.start:g}, end={self.end:g}, n_frames={self._n})"
        )

    # -- iteration --------------------------------------------------------------------------

    def _tau(self, cap: "cv2.VideoCapture") -> float:
        """Presentation time (s, from the first frame) of the frame just grabbed."""
        return (float(cap.get(cv2.CAP_PROP_POS_MSEC)) - self._tau0_ms) / 1000.0

    def _seek_before(self, cap: "cv2.VideoCapture", target: float) -> Optional[float]:
        """Position ``cap`` so that its next grab is a frame with tau <= target.

        Returns the tau of that grabbed frame (already grabbed), or None when no seek landed
        early enough (the caller then decodes from the first frame).
        """
        margin = _SEEK_MARGIN_S
        while target - margin > 0.0:
            if cap.set(cv2.CAP_PROP_POS_MSEC, self._tau0_ms + (target - margin) * 1000.0) and cap.grab():
                tau = self._tau(cap)
                if tau <= target + self._tol:
                    return tau
            margin *= 4.0
        return None

    def __iter__(self) -> Iterator[Tuple[int, float, np.ndarray]]:
        cap = self._open_capture()
        try:
            tau_next: Optional[float] = None  # tau of the grabbed, not yet retrieved frame
            if self.start >= _SEEK_MIN_S:
                tau_next = self._seek_before(cap, self.start)
            if tau_next is None:
                if self.start >= _SEEK_MIN_S:  # the seeks failed: decode from the beginning
                    cap.release()
                    cap = self._open_capture()
                if not cap.grab():
                    return
                tau_next = self._tau(cap)
            cur: Optional[np.ndarray] = None  # BGR of the last frame with tau <= t_k
            tau_cur = -math.inf
            exhausted = False
            for k in range(self._n):
                t = self.start + k / self.rate
                while not exhausted and tau_next is not None and tau_next <= t + self._tol:
                    ok, img = cap.retrieve()
                    if ok and img is not None:
                        cur, tau_cur = img, tau_next
                    if cap.grab():
                        tau_next = self._tau(cap)
                    else:
                        exhausted, tau_next = True, None
                if cur is None:
                    # Only after a seek overshoot or with a first timestamp above t: use the
                    # next frame, the earliest one there is.
                    ok, img = cap.retrieve()
                    if not ok or img is None:
                        raise RuntimeError(f"could not decode a frame of '{self.path}' near t = {t:.3f} s")
                    cur, tau_cur = img, t
                if exhausted and t >= tau_cur + 1.0 / self._fps + self._tol:
                    warnings.warn(
                        f"'{self.path.name}' ended at {tau_cur + 1.0 / self._fps:.3f} s, before the "
                        f"{self._duration:.3f} s its container announces; stopping after {k} of "
                        f"{self._n} analysis frames",
                        RuntimeWarning,
                        stacklevel=2,
                    )
                    return
                yield k, t, cv2.cvtColor(cur, cv2.COLOR_BGR2RGB)
        finally:
            cap.release()
