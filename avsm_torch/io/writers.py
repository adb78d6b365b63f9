"""Output writers that never leave a file that looks complete after a failure.

Every writer here writes to a temporary name in the destination's folder
(``.NAME.<random>.partial<suffix>``) and renames it onto the final name (``os.replace``, atomic
on one file system) only when it finished successfully. After an exception, an ``abort()`` or
a writer that is never closed, the final name does not exist (or keeps its previous content)
and the temporary file is removed where possible.
"""
from __future__ import annotations

import json
import os
import secrets
from pathlib import Path
from typing import Any, Optional, Tuple, Union

import cv2
import numpy as np

__all__ = [
    "temporary_path",
    "check_rgb",
    "atomic_write_bytes",
    "save_npy_atomic",
    "save_json_atomic",
    "save_image_atomic",
    "VideoWriter",
    "MapStackWriter",
    "JsonLinesWriter",
]

PathLike = Union[str, "os.PathLike[str]"]


def _dest(path: PathLike, name: str = "path") -> Path:
    if not isinstance(path, (str, os.PathLike)):
        raise TypeError(f"{name}: expected a file path (str or os.PathLike), got {type(path).__name__}")
    p = Path(path)
    if not p.parent.is_dir():
        raise FileNotFoundError(f"{name}: the folder '{p.parent}' does not exist")
    if p.is_dir():
        raise ValueError(f"{name}: '{p}' is a directory, expected a file name")
    return p


def temporary_path(path: PathLike) -> Path:
    """A fresh temporary name beside ``path`` that keeps its suffix (codecs pick by suffix)."""
    p = Path(path)
    return p.with_name(f".{p.stem}.{secrets.token_hex(4)}.partial{p.suffix}")


def _discard(tmp: Path) -> None:
    try:
        tmp.unlink()
    except FileNotFoundError:
        pass


def _commit(tmp: Path, final: Path) -> None:
    """fsync ``tmp`` and rename it onto ``final``."""
    fd = os.open(tmp, os.O_RDONLY)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)
    os.replace(tmp, final)


def atomic_write_bytes(path: PathLike, data: bytes) -> Path:
    """Write ``data`` to ``path`` atomically; returns the final path."""
    final = _dest(path)
    tmp = temporary_path(final)
    try:
        with open(tmp, "wb") as f:
            f.write(data)
        _commit(tmp, final)
    except BaseException:
        _discard(tmp)
        raise
    return final


def save_npy_atomic(path: PathLike, array: Any) -> Path:
    """``numpy.save`` to ``path`` atomically (a torch tensor is moved to the host first)."""
    if hasattr(array, "detach") and hasattr(array, "cpu"):
        array = array.detach().cpu().numpy()
    arr = np.asarray(array)
    if arr.dtype == object:
        raise TypeError("array: expected a numeric array, got dtype object")
    final = _dest(path)
    tmp = temporary_path(final)
    try:
        with open(tmp, "wb") as f:
            np.save(f, arr, allow_pickle=False)
        _commit(tmp, final)
    except BaseException:
        _discard(tmp)
        raise
    return final


def save_json_atomic(path: PathLike, obj: Any, indent: Optional[int] = 2) -> Path:
    """``json.dump`` of ``obj`` to ``path`` atomically (NaN and infinity are refused)."""
    text = json.dumps(obj, indent=indent, allow_nan=False, sort_keys=False)
    return atomic_write_bytes(path, (text + "\n").encode("utf-8"))


def check_rgb(frame: Any, name: str = "frame") -> np.ndarray:
    """``frame`` if it is an (H, W, 3) uint8 numpy array; else a TypeError/ValueError naming ``name``."""
    if not isinstance(frame, np.ndarray):
        raise TypeError(f"{name}: expected an (H, W, 3) uint8 numpy array, got {type(frame).__name__}")
    if frame.ndim != 3 or frame.shape[2] != 3:
        raise ValueError(f"{name}: expected shape (H, W, 3), got {frame.shape}")
    if frame.dtype != np.uint8:
        raise TypeError(f"{name}: expected dtype uint8, got {frame.dtype}")
    return frame


def save_image_atomic(path: PathLike, image: np.ndarray) -> Path:
    """Save an (H, W, 3) uint8 RGB image (format from the suffix, e.g. ``.png``) atomically."""
    img = check_rgb(image, "image")
    final = _dest(path)
    ok, buf = cv2.imencode(final.suffix or ".png", cv2.cvtColor(img, cv2.COLOR_RGB2BGR))
    if not ok:
        raise ValueError(f"path: OpenCV cannot encode an image with the suffix '{final.suffix}'")
    return atomic_write_bytes(final, buf.tobytes())


class _AtomicStream:
    """The commit-or-abort protocol of a streamed output file.

    ``close()`` commits the file under its final name, ``abort()`` removes the partial one; in a
    ``with`` block an exception aborts, and the garbage collector never commits (it aborts a
    stream left open). Subclasses implement both and :meth:`_is_open`.
    """

    def close(self) -> Path:  # pragma: no cover - implemented by subclasses
        raise NotImplementedError

    def abort(self) -> None:  # pragma: no cover - implemented by subclasses
        raise NotImplementedError

    def _is_open(self) -> bool:  # pragma: no cover - implemented by subclasses
        raise NotImplementedError

    def __enter__(self):
        return self

    def __exit__(self, exc_type, exc, tb) -> None:
        if exc_type is None:
            self.close()
        else:
            self.abort()

    def __del__(self) -> None:  # never commit from the garbage collector
        try:
            if self._is_open():
                self.abort()
        except Exception:
            pass


class _AtomicFile(_AtomicStream):
    """A streamed output written through one open temporary file, renamed onto ``path`` at close.

    Subclasses open ``self._f`` on ``self._tmp`` and may finish the file in :meth:`_finish`
    (e.g. rewrite a header) before it is fsynced and renamed.
    """

    path: Path
    _tmp: Path
    _f: Optional[Any]

    def _open(self, path: PathLike, mode: str, **kwargs: Any) -> None:
        self.path = _dest(path)
        self._tmp = temporary_path(self.path)
        self._f = open(self._tmp, mode, **kwargs)

    def _finish(self, f: Any) -> None:
        """Complete the file before it is committed (default: nothing)."""

    def _writable(self) -> Any:
        if self._f is None:
            raise RuntimeError(f"{type(self).__name__} for '{self.path}' is closed")
        return self._f

    @property
    def closed(self) -> bool:
        return self._f is None

    def close(self) -> Path:
        """Finish the file, fsync it and rename it to ``path``; returns ``path``."""
        if self._f is None:
            if self.path.exists():
                return self.path
            raise RuntimeError(f"{type(self).__name__} for '{self.path}' was aborted")
        f, self._f = self._f, None
        try:
            self._finish(f)
            f.flush()
            os.fsync(f.fileno())
            f.close()
            os.replace(self._tmp, self.path)
        except BaseException:
            f.close()
            _discard(self._tmp)
            raise
        return self.path

    def abort(self) -> None:
        """Stop without producing ``path`` (removes the temporary file)."""
        if self._f is not None:
            self._f.close()
            self._f = None
        _discard(self._tmp)

    def _is_open(self) -> bool:
        return getattr(self, "_f", None) is not None


class VideoWriter(_AtomicStream):
    """Encode RGB frames to a video file with OpenCV (FourCC ``mp4v``), atomically.

    Args:
        path: the output file (``.mp4`` for the default codec).
        fps: frames per second, > 0.
        size: frame size ``(H, W)`` in pixels (numpy order, not OpenCV's (W, H)).
        fourcc: four-character codec code (default ``"mp4v"``).

    Frames go to a temporary file beside ``path``; :meth:`close` checks that at least one
    frame was written and the file is non-empty, then renames it to ``path``. Used as a
    context manager, an exception inside the block aborts instead (no ``path`` is created).

    Raises:
        ValueError: bad ``fps`` or ``size``, or OpenCV cannot open a writer for them.

    Example:
        >>> with VideoWriter("out.mp4", 10.0, (256, 512)) as w:  # doctest: +SKIP
        ...     w.write(frame)  # (256, 512, 3) uint8 RGB
    """

    def __init__(self, path: PathLike, fps: float, size: Tuple[int, int], fourcc: str = "mp4v") -> None:
        self.path = _dest(path)
        if isinstance(fps, bool) or not isinstance(fps, (int, float, np.integer, np.floating)) or not (
            np.isfinite(fps) and fps > 0
        ):
            raise ValueError(f"fps: expected a positive frame rate, got {fps!r}")
        if len(size) != 2 or any(isinstance(s, bool) or int(s) != s or int(s) < 1 for s in size):
            raise ValueError(f"size: expected (H, W) with positive integers, got {tuple(size)}")
        if not isinstance(fourcc, str) or len(fourcc) != 4:
            raise ValueError(f"fourcc: expected a four-character code, got {fourcc!r}")
        self.fps = float(fps)
        self.size = (int(size[0]), int(size[1]))
        self.frames_written = 0
        self._tmp = temporary_path(self.path)
        self._writer: Optional[cv2.VideoWriter] = cv2.VideoWriter(
            str(self._tmp), cv2.VideoWriter_fourcc(*fourcc), self.fps, (self.size[1], self.size[0])
        )
        if not self._writer.isOpened():
            self._writer.release()
            self._writer = None
            _discard(self._tmp)
            raise ValueError(
                f"path: OpenCV cannot open a '{fourcc}' video writer for '{self.path}' at {self.fps} fps, "
                f"size {self.size[1]}x{self.size[0]} (check the suffix and the codec)"
            )

    @property
    def closed(self) -> bool:
        return self._writer is None

    def write(self, frame: np.ndarray) -> None:
        """Append one (H, W, 3) uint8 RGB frame of the writer's size."""
        if self._writer is None:
            raise RuntimeError(f"VideoWriter for '{self.path}' is closed")
        check_rgb(frame)
        if frame.shape[:2] != self.size:
            raise ValueError(f"frame: expected size (H, W) = {self.size}, got {frame.shape[:2]}")
        self._writer.write(cv2.cvtColor(frame, cv2.COLOR_RGB2BGR))
        self.frames_written += 1

    def close(self) -> Path:
        """Finish the file and move it to ``path``; returns ``path``.

        Raises:
            RuntimeError: no frame was written, or the encoded file is missing or empty
                (nothing is left at ``path`` then).
        """
        if self._writer is None:
            if self.path.exists() and self.frames_written > 0:
                return self.path
            raise RuntimeError(f"VideoWriter for '{self.path}' was aborted or already failed")
        self._writer.release()
        self._writer = None
        try:
            if self.frames_written == 0:
                raise RuntimeError(f"VideoWriter: no frame was written to '{self.path}'")
            if not self._tmp.exists() or self._tmp.stat().st_size == 0:
                raise RuntimeError(f"VideoWriter: OpenCV produced no data for '{self.path}'")
            _commit(self._tmp, self.path)
        except BaseException:
            _discard(self._tmp)
            raise
        return self.path

    def abort(self) -> None:
        """Stop without producing ``path`` (removes the temporary file)."""
        if self._writer is not None:
            self._writer.release()
            self._writer = None
        _discard(self._tmp)

    def _is_open(self) -> bool:
        return getattr(self, "_writer", None) is not None


_NPY_MAGIC = b"\x93NUMPY\x01\x00"
# Header room for a leading dimension of up to 20 digits, so it can be rewritten in place.
_NPY_T_DIGITS = 20


def _npy_header(t: int, h: int, w: int, total: Optional[int] = None) -> bytes:
    """NPY format 1.0 header for a C-order little-endian float32 array (t, h, w).

    The dictionary is padded with spaces so that the whole header (magic, length, dictionary,
    newline) is ``total`` bytes, a multiple of 64 (the NPY format's alignment).
    """
    d = "{'descr': '<f4', 'fortran_order': False, 'shape': (%d, %d, %d), }" % (t, h, w)
    if total is None:
        placeholder = "{'descr': '<f4', 'fortran_order': False, 'shape': (%s, %d, %d), }" % (
            "9" * _NPY_T_DIGITS,
            h,
            w,
        )
        n = len(_NPY_MAGIC) + 2 + len(placeholder) + 1
        total = -(-n // 64) * 64
    pad = total - (len(_NPY_MAGIC) + 2 + len(d) + 1)
    if pad < 0:
        raise ValueError(f"map stack too long for its reserved header ({t} frames)")
    body = (d + " " * pad + "\n").encode("latin1")
    return _NPY_MAGIC + len(body).to_bytes(2, "little") + body


class MapStackWriter(_AtomicFile):
    """Stream per-frame float32 maps into one NPY file of shape (T, h, w), in constant memory.

    The NPY header is written first with room reserved for T and rewritten with the true
    frame count at :meth:`close`; the data go to a temporary file that is renamed to ``path``
    only then (an exception inside a ``with`` block aborts instead). Load with ``np.load``.

    Args:
        path: the output ``.npy`` file.
        size: map size ``(h, w)``.

    Shape:
        - ``write(m)``: ``m`` of shape (h, w), (1, h, w) or (1, 1, h, w), numpy or torch,
          any float dtype (stored as float32), finite values only.
    """

    def __init__(self, path: PathLike, size: Tuple[int, int]) -> None:
        _dest(path)  # the path's error comes before the size's
        if len(size) != 2 or any(isinstance(s, bool) or int(s) != s or int(s) < 1 for s in size):
            raise ValueError(f"size: expected (h, w) with positive integers, got {tuple(size)}")
        self.size = (int(size[0]), int(size[1]))
        self.frames_written = 0
        header = _npy_header(0, *self.size)
        self._header_len = len(header)
        self._open(path, "wb")
        try:
            self._writable().write(header)
        except BaseException:
            self.abort()
            raise

    def write(self, m: Any) -> None:
        """Append one map."""
        f = self._writable()
        if hasattr(m, "detach") and hasattr(m, "cpu"):
            m = m.detach().cpu().numpy()
        if not isinstance(m, np.ndarray):
            raise TypeError(f"m: expected a numpy array or torch tensor, got {type(m).__name__}")
        if not np.issubdtype(m.dtype, np.floating):
            raise TypeError(f"m: expected a floating-point map, got dtype {m.dtype}")
        arr = m.reshape(m.shape[-2:]) if m.ndim >= 2 and int(np.prod(m.shape[:-2])) == 1 else m
        if arr.shape != self.size:
            raise ValueError(f"m: expected a map of shape (h, w) = {self.size}, got {m.shape}")
        if not np.isfinite(arr).all():
            raise ValueError(f"m: frame {self.frames_written} holds NaN or infinite values")
        f.write(np.ascontiguousarray(arr, dtype="<f4").tobytes())
        self.frames_written += 1

    def _finish(self, f: Any) -> None:
        """The final header with the true frame count."""
        f.seek(0)
        f.write(_npy_header(self.frames_written, *self.size, total=self._header_len))


class JsonLinesWriter(_AtomicFile):
    """Stream JSON objects into a JSON-lines file (one compact object per line), atomically.

    Lines go to a temporary file beside ``path``; :meth:`close` fsyncs it and renames it to
    ``path`` (an exception inside a ``with`` block aborts instead). NaN and infinity are refused.

    Args:
        path: the output file (e.g. ``proposals.jsonl``).

    Example:
        >>> with JsonLinesWriter("boxes.jsonl") as w:  # doctest: +SKIP
        ...     w.write({"frame": 0, "boxes": []})
    """

    def __init__(self, path: PathLike) -> None:
        self.lines_written = 0
        self._open(path, "w", encoding="utf-8")

    def write(self, obj: Any) -> None:
        """Append one JSON-serialisable object as a line."""
        f = self._writable()
        f.write(json.dumps(obj, allow_nan=False, separators=(",", ":")) + "\n")
        self.lines_written += 1
