"""``avsm run VIDEO``: audio-visual saliency of a 360° video with spatial audio, streamed.

The video is read frame by frame at the analysis rate (``--rate``, default 10 frames/s; frames
resampled by timestamp, :class:`avsm_torch.io.VideoReader`), each analysis frame k is paired
with its audio hop, samples ``[round(k·fs/rate), round((k+1)·fs/rate))`` after ``--start``
(:func:`avsm_torch.io.hop_bounds`, the length policy of :class:`avsm_torch.io.AudioHopper`:
audio shorter than the video is padded with silence, longer audio is cut at the video's end,
both with a warning), and the pairs go through :class:`avsm_torch.models.stream.AVSMStream`
(one frame of latency: the motion of frame t needs frame t+1; the last frame reuses the flow
t−1 → t). Audio files are read hop by hop (soundfile), so memory does not grow with the
recording's length; an audio track inside the video container (PyAV) is decoded into memory.

Audio:

- ``--audio FILE --audio-format ambix``: ambiX (ACN/SN3D) with (N+1)² channels, 1 <= N <= 7;
- ``--audio FILE --audio-format mics --array NAME|layout.json``: a spherical microphone array
  recording, one channel per capsule (``em32``, ``visisonics64`` or a layout JSON
  ``{"radius_m", "sphere", "mics": [{"azimuth_rad", "colatitude_rad"}, ...]}``);
- no ``--audio``: the container's own audio track when PyAV can read one (said on stdout),
  else the run goes on without the audio channel, with a warning: AVSM1 then equals VSM and
  AVSM2/AVSM3 equal R(VSM) (the models' documented fall-back), ASM is zero.

``--audio-format`` defaults to ``mics`` when ``--array`` is given and to ``ambix`` otherwise.

Outputs in ``--out`` (default ``./avsm_out/<video name without suffix>``); every file is written
under a temporary name and renamed only when the whole run succeeded, ``summary.json`` last, and
the outputs an earlier run left in the folder are removed first, so after a failure nothing
there looks complete:

- ``overlay.mp4``: each frame with the model's map (``--model``) as a heat map on the fixed
  range [0, 1] and its 0.75 isocontour;
- ``panel.mp4``: frame, I, C, O, M, A (the channels' conspicuity maps, each scaled by its own
  range), VSM, ASM, AVSM1 (fixed range [0, 1] with their 0.75 contours), labelled;
- with ``--save-maps``: one ``NAME.npy`` per map of ``--maps`` (default the five fusion maps
  vsm, asm, avsm1, avsm2, avsm3), shape (T, h, w), float32, row 0 = top of the panorama;
- with ``--proposals``: ``proposals.jsonl``, one JSON object per frame (``frame``, ``time``,
  ``boxes`` xyxy in input pixels, ``scores``, ``scale``, ``wrapped``; the panorama's columns
  are circular, so a box across the 0/360° seam has x2 > W);
- ``summary.json`` (inputs, model, settings, frame count, per-map statistics, timings per part,
  memory) and ``timeline.png`` (peak of each map over time with the frames where it crosses
  0.75, and each channel's peak conspicuity relative to its maximum over the clip).

Exit codes as for every ``avsm`` command: 0 only when every output is complete, 1 runtime error,
2 usage error; a one-line message on stderr.
"""
from __future__ import annotations

import argparse
import json
import math
import os
import platform
import sys
import time
import warnings
from pathlib import Path
from typing import Any, Callable, Dict, List, Optional, Sequence, Tuple

import numpy as np

from . import common

__all__ = [
    "AV_MODELS",
    "MAP_NAMES",
    "CHANNELS",
    "OUTPUT_FILES",
    "AudioInput",
    "FileHops",
    "FrameStream",
    "open_video",
    "open_audio",
    "paired_frames",
    "run_video",
    "add_parser",
    "run",
]

#: Zoo models ``avsm run`` accepts (AVSMNet configurations).
AV_MODELS = ("avsm1", "avsm2", "avsm3", "vsm", "asm")
#: The fusion maps (all in [0, 1]).
MAP_NAMES = ("vsm", "asm", "avsm1", "avsm2", "avsm3")
#: Channel names of the conspicuity maps (also accepted by ``--maps``).
CHANNELS = ("intensity", "color", "orientation", "motion", "audio")
#: Panel tiles after the frame: label, map.
PANEL_TILES = (
    ("I intensity", "intensity"),
    ("C colour", "color"),
    ("O orientation", "orientation"),
    ("M motion", "motion"),
    ("A audio", "audio"),
    ("VSM", "vsm"),
    ("ASM", "asm"),
    ("AVSM1", "avsm1"),
)
PANEL_CONTOURED = ("VSM", "ASM", "AVSM1")
#: Files ``avsm run`` can write (an earlier run's copies are removed before a new run).
OUTPUT_FILES = ("overlay.mp4", "panel.mp4", "proposals.jsonl", "summary.json", "timeline.png") + tuple(
    f"{n}.npy" for n in MAP_NAMES + CHANNELS
)
LEVEL = common.CONTOUR_LEVEL
WARMUP_FRAMES = 20  # memory growth is measured from this output frame on

Warn = Callable[[str], None]


# ----------------------------------------------------------------------------- helpers
def _one_line(text: str) -> str:
    return " ".join(str(text).split())


def _rss_mb() -> Optional[float]:
    """Resident set size of this process in MB (psutil if installed, else /proc/self/statm)."""
    try:
        import psutil  # type: ignore[import-not-found]

        return psutil.Process().memory_info().rss / 2**20
    except ImportError:
        pass
    try:
        with open("/proc/self/statm") as f:
            return int(f.read().split()[1]) * os.sysconf("SC_PAGE_SIZE") / 2**20
    except (OSError, ValueError, IndexError):
        return None


def _reword(e: Exception, names: Dict[str, str]) -> str:
    """An io-layer message ``"start: ..."`` with its argument renamed to the option (``--start: ...``)."""
    msg = _one_line(str(e))
    for arg, opt in names.items():
        if msg.startswith(arg + ":"):
            return opt + ":" + msg[len(arg) + 1 :]
    return msg


# ----------------------------------------------------------------------------- video
def open_video(path: Any, rate: float = 10.0, start: Optional[float] = None, end: Optional[float] = None):
    """The :class:`~avsm_torch.io.VideoReader` of ``VIDEO`` with errors worded for the command line."""
    from ..io import VideoReader

    p = Path(path)
    if not p.exists():
        raise common.CLIError(f"VIDEO: no such file: '{p}'")
    if p.is_dir():
        raise common.CLIError(f"VIDEO: '{p}' is a folder, expected a video file")
    try:
        return VideoReader(p, rate=rate, start=start, end=end)
    except (ValueError, TypeError, OSError) as e:
        raise common.CLIError(_reword(e, {"path": "VIDEO", "start": "--start", "end": "--end", "rate": "--rate"})) from None


# ----------------------------------------------------------------------------- audio
class FileHops:
    """The audio hop of each analysis frame, read from a sound file hop by hop (constant memory).

    Pairing and length policy are those of :class:`~avsm_torch.io.AudioHopper` (its bounds and
    its warnings, computed on a zero-stride stand-in of the file's shape, so no sample is held
    in memory): hop k is ``[o + round(k·fs/rate), o + round((k+1)·fs/rate))``,
    ``o = round(start·fs)``; samples past the file's end are zeros.

    Args:
        path: a file soundfile reads (WAV, RF64, FLAC, CAF, ...).
        reader: the :class:`~avsm_torch.io.VideoReader` the hops pair with.
        check: called with the sample rate before the pairing is set up (may raise).
    """

    def __init__(self, path: Any, reader, check: Optional[Callable[[int], None]] = None) -> None:
        import soundfile as sf
        import torch

        from ..io import AudioHopper

        self.path = Path(path)
        try:
            self._file = sf.SoundFile(str(self.path))
        except Exception as e:  # soundfile raises its own error types
            raise common.CLIError(f"--audio: cannot read '{self.path}' as an audio file: {_one_line(e)}") from None
        self.fs = int(self._file.samplerate)
        self.channels = int(self._file.channels)
        self.total = int(self._file.frames)
        if self.total <= 0:
            self._file.close()
            raise common.CLIError(f"--audio: '{self.path}' holds no audio samples")
        if check is not None:
            try:
                check(self.fs)
            except BaseException:
                self._file.close()
                raise
        stand_in = torch.zeros(self.channels, 1).expand(self.channels, self.total)
        self.pairing = AudioHopper.for_video(stand_in, self.fs, reader)
        self._pos = -1

    @property
    def n_frames(self) -> int:
        return self.pairing.n_frames

    def hop(self, k: int):
        """(C, b − a) float32 tensor of analysis frame ``k``."""
        import torch

        a, b = self.pairing.bounds(k)
        out = np.zeros((b - a, self.channels), np.float32)
        stop = min(b, self.total)
        if a < stop:
            if self._pos != a:
                self._file.seek(a)
            data = self._file.read(stop - a, dtype="float32", always_2d=True)
            out[: data.shape[0]] = data
            self._pos = a + data.shape[0]
        return torch.from_numpy(np.ascontiguousarray(out.T))

    def close(self) -> None:
        self._file.close()


class _MemoryHops:
    """Hops of an in-memory signal (the container's audio track) through AudioHopper."""

    def __init__(self, signal, fs: int, reader) -> None:
        from ..io import AudioHopper

        self.fs = int(fs)
        self.channels = int(signal.shape[0])
        self.total = int(signal.shape[1])
        self.pairing = AudioHopper.for_video(signal, fs, reader)

    @property
    def n_frames(self) -> int:
        return self.pairing.n_frames

    def hop(self, k: int):
        return self.pairing.hop(k).contiguous()

    def close(self) -> None:
        pass


class AudioInput:
    """The audio paired with the frames: its kind, where it came from, its hops.

    Attributes:
        kind: ``"ambix"`` or ``"mics"``.
        source: a path, or ``"audio track of VIDEO"``.
        fs, channels: sample rate and channel count.
        order: ambiX order N (ambix) or None.
        array: the model override for the array (preset name or layout path) for mics.
        array_label: description of the array.
        num_mics: microphones of the array (mics).
        hops: object with ``hop(k)`` → (C, n) tensor.
    """

    def __init__(self, kind: str, source: str, hops, order: Optional[int] = None, array: Optional[str] = None,
                 array_label: Optional[str] = None, num_mics: Optional[int] = None) -> None:
        self.kind = kind
        self.source = source
        self.hops = hops
        self.fs = hops.fs
        self.channels = hops.channels
        self.order = order
        self.array = array
        self.array_label = array_label
        self.num_mics = num_mics

    @property
    def key(self) -> str:
        """Keyword of :meth:`AVSMStream.push` / AVSMNet for these hops."""
        return "audio" if self.kind == "ambix" else "mics"

    def describe(self) -> Dict[str, Any]:
        d: Dict[str, Any] = {"source": self.source, "format": self.kind, "fs": self.fs, "channels": self.channels,
                             "samples": self.hops.total, "seconds": round(self.hops.total / self.fs, 4)}
        if self.kind == "ambix":
            d["order"] = self.order
            d["convention"] = "ambiX (ACN/SN3D)"
        else:
            d["array"] = self.array_label
        pairing = self.hops.pairing
        d["missing_s"] = round(pairing.missing_s, 4)
        d["ignored_s"] = round(pairing.ignored_s, 4)
        return d


def _resolve_array(spec: Optional[str], default: Optional[str] = None) -> Tuple[str, str, int]:
    """``--array`` → (model override value, label, microphone count)."""
    from ..audio import PRESETS, ArrayGeometry

    if spec is None:
        if default is None:
            raise common.UsageError("--array: a microphone-array recording needs --array NAME|layout.json")
        spec = str(default)
    p = Path(spec)
    if spec.lower().endswith(".json") or (p.exists() and spec not in PRESETS):
        try:
            geom = ArrayGeometry.from_json(p)
        except FileNotFoundError:
            raise common.CLIError(f"--array: no such layout file: '{p}'") from None
        except (ValueError, TypeError) as e:
            raise common.CLIError(f"--array: bad layout '{p}': " + _reword(e, {"path": "layout"})) from None
        return str(p.resolve()), f"layout {p.name} ({geom.num_mics} mics, radius {geom.radius} m, {geom.sphere})", geom.num_mics
    if spec not in PRESETS:
        raise common.UsageError(f"--array: expected a preset ({', '.join(PRESETS)}) or a layout .json file, got {spec!r}")
    geom = ArrayGeometry.preset(spec)
    return spec, f"preset {spec} ({geom.num_mics} mics, radius {geom.radius} m, {geom.sphere})", geom.num_mics


def _check_ambix_channels(c: int, where: str) -> int:
    n = math.isqrt(c)
    if n * n != c or n < 2 or n > 8:
        why = "mono carries no direction" if c == 1 else f"{c} is not (N+1)^2 for an order 1 <= N <= 7 (4, 9, 16, 25, 36, 49 or 64)"
        raise common.CLIError(
            f"--audio: {where} has {c} channel(s); ambiX needs (N+1)^2 channels ({why}); "
            "for a microphone-array recording pass --audio-format mics --array NAME|layout.json"
        )
    return n - 1


def open_audio(
    reader,
    audio: Optional[Any] = None,
    audio_format: Optional[str] = None,
    array: Optional[str] = None,
    warn: Optional[Warn] = None,
    say: Optional[Callable[[str], None]] = None,
    band_hi: float = 6500.0,
    default_array: Optional[str] = "visisonics64",
    band_lo: float = 300.0,
) -> Optional[AudioInput]:
    """Open the audio that pairs with ``reader``'s frames (the run command's pairing).

    Args:
        reader: the :class:`~avsm_torch.io.VideoReader`.
        audio: a sound file, or None for the container's own audio track.
        audio_format: ``"ambix"``, ``"mics"`` or None (``mics`` with ``array``, else ``ambix``).
        array: preset name or layout JSON for ``mics`` (default: ``default_array``).
        warn, say: callbacks for warnings and notes (default: ignore).
        band_hi, band_lo: the audio band; the sample rate must exceed twice ``band_hi`` and a hop
            must hold one period of ``band_lo`` (``rate <= band_lo``).
        default_array: the array of ``mics`` audio without ``array`` (the model configuration's).

    Returns:
        :class:`AudioInput`, or None when there is no audio (no track in the container).

    Raises:
        common.CLIError: unreadable file, channel count that fits neither format, too low a
            sample rate; common.UsageError: bad ``audio_format`` or ``array`` name.
    """
    warn = warn or (lambda m: None)
    say = say or (lambda m: None)
    if audio_format not in (None, "ambix", "mics"):
        raise common.UsageError(f"--audio-format: expected 'ambix' or 'mics', got {audio_format!r}")
    fmt = audio_format or ("mics" if array is not None else "ambix")
    if array is not None and fmt == "ambix":
        warn("--array is ignored for ambiX audio (it describes a microphone array for --audio-format mics)")

    if audio is None:
        try:
            from ..io import read_container_audio

            signal, fs = read_container_audio(reader.path)
        except ImportError:
            warn(f"no --audio given and PyAV (the 'av' extra) is not installed, so the audio track of "
                 f"'{reader.path.name}' cannot be read: running without the audio channel "
                 "(AVSM1 falls back to the visual channels)")
            return None
        except ValueError as e:
            warn(f"no --audio given and no usable audio track in '{reader.path.name}' ({_reword(e, {'path': 'VIDEO'})}): "
                 "running without the audio channel (AVSM1 falls back to the visual channels)")
            return None
        where = f"the audio track of '{reader.path.name}'"
        c = int(signal.shape[0])
        if fmt == "ambix":
            n = math.isqrt(c)
            if n * n != c or not 2 <= n <= 8:
                warn(f"{where} has {c} channel(s), not an ambiX layout ((N+1)^2, N = 1..7): running without the "
                     "audio channel (AVSM1 falls back to the visual channels); pass --audio FILE, or "
                     "--audio-format mics --array ... for a microphone-array track")
                return None
        _check_rate(fs, band_hi, where, reader.rate, band_lo)
        hops = _MemoryHops(signal, fs, reader)
        source = f"audio track of {reader.path.name}"
        say(f"audio: no --audio given, using {where} ({c} channels, {fs} Hz)")
    else:
        p = Path(audio)
        if not p.exists():
            raise common.CLIError(f"--audio: no such file: '{p}'")
        if p.is_dir():
            raise common.CLIError(f"--audio: '{p}' is a folder, expected an audio file")
        source, where = str(p), f"'{p.name}'"
        hops = FileHops(p, reader, check=lambda fs: _check_rate(fs, band_hi, where, reader.rate, band_lo))

    if fmt == "ambix":
        try:
            order = _check_ambix_channels(hops.channels, where)
        except common.CLIError:
            hops.close()
            raise
        if audio is not None:
            say(f"audio: {where} read as ambiX (ACN/SN3D) order {order}, {hops.channels} channels, {hops.fs} Hz"
                + ("; for a microphone-array recording pass --audio-format mics --array ..." if hops.channels >= 16 else ""))
        return AudioInput("ambix", source, hops, order=order)
    override, label, num_mics = _resolve_array(array, default_array)
    if array is None:
        say(f"audio: no --array given, using the model's default array: {label}")
    if hops.channels != num_mics:
        hops.close()
        raise common.CLIError(
            f"--array: {label} has {num_mics} microphones but {where} has {hops.channels} channels; "
            "expected one channel per microphone (check --array, or --audio-format ambix for ambisonics)"
        )
    say(f"audio: {where} read as a microphone-array recording, {hops.channels} channels, {hops.fs} Hz, {label}")
    return AudioInput("mics", source, hops, array=override, array_label=label, num_mics=num_mics)


def _check_rate(fs: int, band_hi: float, where: str, rate: float, band_lo: float = 300.0) -> None:
    if fs <= 2.0 * band_hi:
        raise common.CLIError(
            f"--audio: {where} is sampled at {fs} Hz; the audio band reaches {band_hi:g} Hz, so at least "
            f"{int(2 * band_hi) + 1} Hz is needed"
        )
    if rate > band_lo:
        raise common.CLIError(
            f"--rate: {rate:g} frames/s makes audio hops shorter than one period of the band's lowest frequency "
            f"({band_lo:g} Hz); use --rate {band_lo:g} or less with audio"
        )


def paired_frames(reader, audio_input: Optional[AudioInput]):
    """Yield ``(k, t_k, frame, hop)``: analysis frame k (RGB uint8), its time and its audio hop
    ((C, n) tensor, or None without audio); the pairing every ``avsm run`` uses."""
    for k, t, frame in reader:
        yield k, t, frame, (audio_input.hops.hop(k) if audio_input is not None else None)


# ----------------------------------------------------------------------------- streaming
class FrameStream:
    """Frames in, per-frame model outputs out, in order, one frame of latency.

    ``batch == 1`` is :class:`~avsm_torch.models.stream.AVSMStream` itself. ``batch = N > 1``
    gives the same outputs with N frames per model call: N + 1 frames are buffered, frames
    ``t..t+N−1`` run with ``next_frame`` = ``t+1..t+N`` (the motion of frame t needs t+1), the
    last frame is kept for the next batch, and :meth:`flush` runs the rest; the sequence's last
    frame reuses the previous frame's motion map (``last_frame="reuse"``, as AVSMStream does).
    Audio hops of different lengths (a non-integer fs/rate) run in separate calls.

    Args:
        model: an AVSMNet.
        batch: frames per model call (>= 1).
        key: ``"audio"``, ``"mics"`` or None (no audio).
        last_frame: ``"reuse"`` or ``"zero"``.
    """

    def __init__(self, model, batch: int = 1, key: Optional[str] = None, last_frame: str = "reuse") -> None:
        from ..models.stream import AVSMStream

        if isinstance(batch, bool) or not isinstance(batch, int) or batch < 1:
            raise ValueError(f"batch: expected an integer >= 1, got {batch!r}")
        self.model = model
        self.batch = batch
        self.key = key
        self.last_frame = last_frame
        self._single = AVSMStream(model, last_frame) if batch == 1 else None
        self._frames: List[Any] = []
        self._hops: List[Any] = []
        self._motion = None

    def _kw(self, hop) -> Dict[str, Any]:
        return {} if (self.key is None or hop is None) else {self.key: hop}

    def push(self, frame, hop=None) -> List[Any]:
        """Add a frame (1, 3, H, W) and its hop (1, C, n); returns the outputs now complete."""
        if self._single is not None:
            out = self._single.push(frame, **self._kw(hop))
            return [] if out is None else [out]
        if self._frames and frame.shape != self._frames[0].shape:
            raise ValueError(f"frame: expected the stream's frame shape {tuple(self._frames[0].shape)}, got {tuple(frame.shape)}")
        self._frames.append(frame)
        self._hops.append(hop)
        if len(self._frames) <= self.batch:
            return []
        outs = self._run(self._frames[:-1], self._frames[1:], self._hops[:-1])
        self._frames, self._hops = self._frames[-1:], self._hops[-1:]
        return outs

    def flush(self) -> List[Any]:
        """Outputs of the frames still buffered; resets the stream."""
        if self._single is not None:
            out = self._single.flush()
            return [] if out is None else [out]
        if not self._frames:
            return []
        outs = self._run(self._frames[:-1], self._frames[1:], self._hops[:-1]) if len(self._frames) > 1 else []
        motion = self._motion if (self.last_frame == "reuse" and self._motion is not None) else None
        kw = self._kw(self._hops[-1])
        if motion is not None:
            kw["motion_map"] = motion
        outs.append(self.model(self._frames[-1], **kw))
        self._frames, self._hops, self._motion = [], [], None
        return outs

    def _run(self, frames: List[Any], nexts: List[Any], hops: List[Any]) -> List[Any]:
        import torch

        outs: List[Any] = []
        i = 0
        while i < len(frames):
            j = i + 1
            n = None if hops[i] is None else hops[i].shape[-1]
            while j < len(frames) and (None if hops[j] is None else hops[j].shape[-1]) == n:
                j += 1
            kw = self._kw(None if n is None else torch.cat(hops[i:j]))
            out = self.model(torch.cat(frames[i:j]), next_frame=torch.cat(nexts[i:j]), **kw)
            self._motion = out.motion[-1:]
            outs.extend(_split(out, j - i))
            i = j
        return outs


def _split(out, n: int) -> List[Any]:
    if n == 1:
        return [out]
    cls = type(out)
    res = []
    for b in range(n):
        sl = slice(b, b + 1)
        res.append(cls(out.saliency[sl], {k: v[sl] for k, v in out.conspicuity.items()}, out.vsm[sl], out.asm[sl],
                       out.avsm1[sl], out.avsm2[sl], out.avsm3[sl], [g[sl] for g in out.grouping],
                       out.motion[sl], out.audio[sl]))
    return res


# ----------------------------------------------------------------------------- outputs
class _JsonLinesWriter:
    """One JSON object per line into a temporary file, renamed onto ``path`` at :meth:`close`."""

    def __init__(self, path: Path) -> None:
        from ..io.writers import temporary_path

        self.path = path
        self._tmp = temporary_path(path)
        self._f: Optional[Any] = open(self._tmp, "w", encoding="utf-8")
        self.lines = 0

    def write(self, obj: Dict[str, Any]) -> None:
        assert self._f is not None
        self._f.write(json.dumps(obj, allow_nan=False, separators=(",", ":")) + "\n")
        self.lines += 1

    def close(self) -> Path:
        f, self._f = self._f, None
        if f is None:
            raise RuntimeError(f"proposals writer for '{self.path}' was aborted")
        f.flush()
        os.fsync(f.fileno())
        f.close()
        os.replace(self._tmp, self.path)
        return self.path

    def abort(self) -> None:
        if self._f is not None:
            self._f.close()
            self._f = None
        try:
            self._tmp.unlink()
        except FileNotFoundError:
            pass


def _timeline(path: Path, maps: Dict[str, List[float]], chans: Dict[str, List[float]], rate: float, start: float,
              title: str) -> Path:
    """Two panels: the maps' peaks with their 0.75 crossings; the channels' peak conspicuity / clip max."""
    import io

    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    from ..io.writers import atomic_write_bytes
    from ..viz import threshold_crossings

    fig = Figure(figsize=(12, 6), dpi=100)
    FigureCanvasAgg(fig)
    ax1 = fig.add_subplot(2, 1, 1)
    ax2 = fig.add_subplot(2, 1, 2, sharex=ax1)
    for name, vals in maps.items():
        v = np.asarray(vals, np.float64)
        t = start + np.arange(v.size) / rate
        (line,) = ax1.plot(t, v, lw=1.4, label=name.upper())
        up, down = threshold_crossings(v, LEVEL)
        ax1.plot(t[up], v[up], "^", color=line.get_color(), ms=7)
        ax1.plot(t[down], v[down], "v", mfc="none", color=line.get_color(), ms=7)
    ax1.axhline(LEVEL, color="0.3", ls="--", lw=1.0, label=f"threshold {LEVEL:g}")
    ax1.set_ylabel("peak of the map")
    ax1.set_ylim(-0.03, 1.05)
    ax1.set_title(title + "  (▲ rises above 0.75, ▽ falls back)")
    ax1.grid(True, alpha=0.3)
    ax1.legend(loc="center left", bbox_to_anchor=(1.01, 0.5), fontsize=8)
    for name, vals in chans.items():
        v = np.asarray(vals, np.float64)
        peak = float(v.max()) if v.size else 0.0
        t = start + np.arange(v.size) / rate
        ax2.plot(t, v / peak if peak > 0 else v, lw=1.2, label=f"{name} (max {peak:.3g})")
    ax2.set_xlabel("time (s)")
    ax2.set_ylabel("channel peak / clip max")
    ax2.set_ylim(-0.03, 1.05)
    ax2.grid(True, alpha=0.3)
    ax2.legend(loc="center left", bbox_to_anchor=(1.01, 0.5), fontsize=8)
    fig.tight_layout()
    buf = io.BytesIO()
    fig.savefig(buf, format="png")
    return atomic_write_bytes(path, buf.getvalue())


def _parse_maps(text: Optional[str], channels: Sequence[str]) -> List[str]:
    if text is None:
        return list(MAP_NAMES)
    names = [n.strip().lower() for n in text.split(",") if n.strip()]
    allowed = list(MAP_NAMES) + list(channels)
    bad = [n for n in names if n not in allowed]
    if not names or bad:
        raise common.UsageError(
            f"--maps: expected a comma-separated list of {', '.join(allowed)}, got {text!r}"
            + (f" (unknown: {', '.join(bad)})" if bad else "")
        )
    return list(dict.fromkeys(names))


def _versions() -> Dict[str, str]:
    import cv2
    import torch

    from .. import __version__

    return {"avsm_torch": __version__, "torch": torch.__version__, "numpy": np.__version__, "opencv": cv2.__version__,
            "python": platform.python_version()}


# ----------------------------------------------------------------------------- the run
def run_video(
    video: Any,
    out_dir: Any,
    audio: Optional[Any] = None,
    audio_format: Optional[str] = None,
    array: Optional[str] = None,
    model: str = "avsm1",
    maps: Optional[str] = None,
    rate: float = 10.0,
    start: Optional[float] = None,
    end: Optional[float] = None,
    device: str = "cpu",
    batch: int = 1,
    save_maps: bool = False,
    proposals: bool = False,
    dtype: str = "float32",
    model_overrides: Optional[Dict[str, Any]] = None,
    progress: bool = True,
    on_frame: Optional[Callable[[int, float], None]] = None,
    prog: str = "avsm run",
    say: Optional[Callable[[str], None]] = None,
) -> Dict[str, Any]:
    """Everything ``avsm run`` does; returns the summary written to ``summary.json``.

    Arguments are the command's options (``maps`` as the comma-separated text of ``--maps``).
    Python-only extras: ``dtype``; ``model_overrides`` (configuration keys passed to
    ``create_model`` after the audio keys, e.g. a reduced pyramid); ``progress`` (the tqdm bar
    on stderr); ``on_frame(k, t)`` called after each output frame is written; ``say`` (where
    notes go, default stdout).

    Raises:
        common.CLIError / common.UsageError with a one-line message; nothing in ``out_dir``
        looks complete afterwards.
    """
    import torch

    say = say or (lambda m: print(m, flush=True))
    warned: List[str] = []
    bar: List[Any] = [None]

    def warn(msg: str) -> None:
        msg = _one_line(msg)
        warned.append(msg)
        line = f"{prog}: warning: {msg}"
        if bar[0] is not None:
            bar[0].write(line, file=sys.stderr)
        else:
            print(line, file=sys.stderr, flush=True)

    def _showwarning(message, category, filename, lineno, file=None, line=None):  # io-layer warnings
        warn(str(message))

    t_all = time.perf_counter()
    if model not in AV_MODELS:
        from ..models import list_models

        extra = "" if model not in list_models() else f" ({model!r} is an image model; use 'avsm image')"
        raise common.UsageError(f"--model: expected one of {', '.join(AV_MODELS)} for video with audio, got {model!r}{extra}")
    if isinstance(batch, bool) or not isinstance(batch, int) or batch < 1:
        raise common.UsageError(f"--batch: expected an integer >= 1, got {batch!r}")
    if not (isinstance(rate, (int, float)) and math.isfinite(rate) and rate > 0):
        raise common.UsageError(f"--rate: expected a positive number of frames per second, got {rate!r}")
    dev = common.resolve_device(device)

    with warnings.catch_warnings():
        warnings.simplefilter("always")
        warnings.showwarning = _showwarning
        t0 = time.perf_counter()
        reader = open_video(video, rate, start, end)
        from ..models import get_config

        try:
            base_cfg = get_config(model, **(model_overrides or {}))
        except (ValueError, TypeError, KeyError) as e:
            raise common.UsageError(f"model_overrides: {_one_line(e)}") from None
        channels = list(base_cfg["channels"])
        wanted = _parse_maps(maps, channels)
        audio_input = open_audio(reader, audio, audio_format, array, warn=warn, say=say,
                                 band_hi=float(base_cfg["audio"]["band_hz"][1]), default_array=base_cfg["audio"]["array"],
                                 band_lo=float(base_cfg["audio"]["band_hz"][0]))
        t_open = time.perf_counter() - t0
        try:
            return _run(reader, audio_input, Path(out_dir), model, channels, wanted, dev, batch, save_maps, proposals,
                        dtype, model_overrides, progress, on_frame, prog, say, warn, warned, bar, t_all, t_open)
        finally:
            if audio_input is not None:
                audio_input.hops.close()


def _build(model: str, audio_input: Optional[AudioInput], dtype: str, overrides: Optional[Dict[str, Any]], dev):
    import torch

    from ..models import create_model, get_config

    kw: Dict[str, Any] = {"audio.array": None, "dtype": dtype}
    if audio_input is not None:
        kw["audio.fs"] = audio_input.fs
        if audio_input.kind == "mics":
            kw["audio.array"] = audio_input.array
    kw.update(overrides or {})  # dotted and nested keys merge; the caller's come last
    try:
        cfg = get_config(model, **kw)
        net = create_model(model, **kw).to(dev).eval()
    except (ImportError, ValueError, TypeError, KeyError, OSError, RuntimeError) as e:
        raise common.CLIError(f"--model {model}: the model could not be built ({type(e).__name__}: {_one_line(e)})") from None
    return net, cfg


def _run(reader, audio_input, out_dir: Path, model_name, channels, wanted, dev, batch, save_maps, want_props, dtype,
         overrides, progress, on_frame, prog, say, warn, warned, bar, t_all, t_open) -> Dict[str, Any]:
    import torch
    from tqdm import tqdm

    from .. import viz
    from ..io import MapStackWriter, VideoWriter, save_json_atomic

    common.prepare_out_dir(out_dir)
    for name in OUTPUT_FILES:  # an earlier run's outputs must not pass for this run's
        try:
            (out_dir / name).unlink()
        except FileNotFoundError:
            pass
        except IsADirectoryError:
            raise common.CLIError(f"--out: '{out_dir / name}' is a folder; it is in the way of an output file") from None

    t0 = time.perf_counter()
    net, cfg = _build(model_name, audio_input, dtype, overrides, dev)
    output = str(cfg["output"])
    proposer = None
    if want_props:
        from ..proposals.proposer import ProtoObjectProposer

        pyr = cfg["pyramid"]
        factor = float(pyr["factor_half"] if pyr["mode"] == "half" else pyr["factor_full"])
        proposer = ProtoObjectProposer(max_proposals=20, collapse_level=int(cfg["merge"]["collapse_level"]),
                                       factor=factor, wrap=True)
    t_build = time.perf_counter() - t0
    H, W = reader.size
    if audio_input is None and "audio" in channels:
        say("audio: none, the audio channel is absent (AVSM1 = VSM, AVSM2 = AVSM3 = R(VSM), ASM = 0)")
    say(f"{prog}: {reader.path.name} {W}x{H}, {reader.fps:g} fps, {reader.duration:.2f} s -> {reader.n_frames} analysis "
        f"frames at {reader.rate:g}/s from {reader.start:g} s; model {model_name} on {dev}, batch {batch}")

    key = None if audio_input is None else audio_input.key
    stream = FrameStream(net, batch, key, str(cfg["motion"]["last_frame"]))
    tw = max(64, min(320, W))
    tw -= tw % 2
    timings = {"decode": 0.0, "audio_read": 0.0, "model": 0.0, "proposals": 0.0, "render": 0.0, "encode": 0.0}
    writers: Dict[str, Any] = {}
    finals: List[Path] = []
    pending: Dict[int, Tuple[float, np.ndarray]] = {}
    peaks_maps: Dict[str, List[float]] = {n: [] for n in MAP_NAMES}
    peaks_chan: Dict[str, List[float]] = {c: [] for c in channels}
    above = {n: 0 for n in MAP_NAMES}
    map_shape: List[Optional[Tuple[int, int]]] = [None]
    rss: Dict[str, Optional[float]] = {"start_mb": _rss_mb(), "after_warmup_mb": None, "end_mb": None, "max_mb": None}
    written = [0]

    def emit(out) -> None:
        k = written[0]
        t, rgb = pending.pop(k)
        t0_ = time.perf_counter()
        m = {n: getattr(out, n)[0, 0].detach().float().cpu().numpy() for n in MAP_NAMES}
        cons = {c: out.conspicuity[c][0, 0].detach().float().cpu().numpy() for c in channels}
        t1 = time.perf_counter()
        timings["model"] += t1 - t0_  # the maps' transfer to the host
        if map_shape[0] is None:
            map_shape[0] = m[output].shape
        if proposer is not None:
            props = proposer(out, image_size=(H, W))[0]
            line = {"frame": k, "time": round(t, 6),
                    "boxes": [[round(float(v), 2) for v in b] for b in props["boxes"].tolist()],
                    "scores": [round(float(s), 5) for s in props["scores"].tolist()],
                    "scale": [round(float(s), 2) for s in props["scale"].tolist()],
                    "wrapped": [bool(w) for w in props["wrapped"].tolist()]}
        t2 = time.perf_counter()
        over = viz.overlay(rgb, m[output], threshold=LEVEL, vmin=0.0, vmax=1.0)
        zeros = np.zeros_like(m["vsm"])
        tiles: Dict[str, np.ndarray] = {}
        for label, name in PANEL_TILES:
            if name in MAP_NAMES:
                tiles[label] = m[name]
            elif name in cons:
                tiles[label] = cons[name]
            else:
                tiles[label + " (off)"] = zeros
        pan = viz.panel(rgb, tiles, ncols=3, tile_width=tw, contours=PANEL_CONTOURED,
                        ranges={n: (0.0, 1.0) for n in PANEL_CONTOURED}, frame_label=f"frame {k}  t={t:.2f}s")
        t3 = time.perf_counter()
        if "overlay" not in writers:
            writers["overlay"] = VideoWriter(out_dir / "overlay.mp4", reader.rate, (H, W))
            writers["panel"] = VideoWriter(out_dir / "panel.mp4", reader.rate, pan.shape[:2])
            if save_maps:
                for n in wanted:
                    src = m[n] if n in m else cons[n]
                    writers["npy:" + n] = MapStackWriter(out_dir / f"{n}.npy", src.shape)
            if proposer is not None:
                writers["proposals"] = _JsonLinesWriter(out_dir / "proposals.jsonl")
        writers["overlay"].write(over)
        writers["panel"].write(pan)
        if save_maps:
            for n in wanted:
                writers["npy:" + n].write(m[n] if n in m else cons[n])
        if proposer is not None:
            writers["proposals"].write(line)
        t4 = time.perf_counter()
        timings["proposals"] += t2 - t1
        timings["render"] += t3 - t2
        timings["encode"] += t4 - t3
        for n in MAP_NAMES:
            pk = float(m[n].max())
            peaks_maps[n].append(pk)
            above[n] += int(pk > LEVEL)
        for c in channels:
            peaks_chan[c].append(float(cons[c].max()))
        written[0] += 1
        r = _rss_mb()
        if r is not None:
            rss["max_mb"] = r if rss["max_mb"] is None else max(rss["max_mb"], r)
            if written[0] == min(WARMUP_FRAMES, reader.n_frames):
                rss["after_warmup_mb"] = r
        if bar[0] is not None:
            bar[0].update(1)
        if on_frame is not None:
            on_frame(k, t)

    def to_tensor(rgb: np.ndarray):
        return torch.from_numpy(rgb).permute(2, 0, 1).unsqueeze(0).to(dev)

    t_loop = time.perf_counter()
    try:
        bar[0] = tqdm(total=reader.n_frames, desc=prog, unit="frame", file=sys.stderr, disable=not progress,
                      dynamic_ncols=True, mininterval=0.5)
        it = paired_frames(reader, None)
        with torch.inference_mode():
            while True:
                ta = time.perf_counter()
                try:
                    k, t, rgb, _ = next(it)
                except StopIteration:
                    break
                tb = time.perf_counter()
                hop = audio_input.hops.hop(k).unsqueeze(0).to(dev) if audio_input is not None else None
                tc = time.perf_counter()
                pending[k] = (t, rgb)
                outs = stream.push(to_tensor(rgb), hop)
                td = time.perf_counter()
                timings["decode"] += tb - ta
                timings["audio_read"] += tc - tb
                timings["model"] += td - tc
                for o in outs:
                    emit(o)
            tc = time.perf_counter()
            outs = stream.flush()
            timings["model"] += time.perf_counter() - tc
            for o in outs:
                emit(o)
        bar[0].close()
        bar[0] = None
        n = written[0]
        if n == 0:
            raise common.CLIError(f"VIDEO: no frame of '{reader.path.name}' could be decoded between {reader.start:g} s and {reader.end:g} s")
        if pending:
            raise RuntimeError(f"internal: {len(pending)} frame(s) had no model output")
        t_loop = time.perf_counter() - t_loop
        rss["end_mb"] = _rss_mb()

        t5 = time.perf_counter()
        h, w = map_shape[0]
        for key_, wr in list(writers.items()):
            finals.append(wr.close())
            writers.pop(key_)
        title = f"{model_name} on {reader.path.name}"
        finals.append(_timeline(out_dir / "timeline.png", {n: peaks_maps[n] for n in MAP_NAMES}, peaks_chan,
                                reader.rate, reader.start, title))
        t_finish = time.perf_counter() - t5

        files = {
            "overlay.mp4": f"each frame with {output.upper()} as a heat map (fixed range [0, 1]) and its {LEVEL} isocontour",
            "panel.mp4": "frame, I, C, O, M, A (conspicuity, own range), VSM, ASM, AVSM1 (range [0, 1], 0.75 contours)",
            "timeline.png": "peak of each map over time with its 0.75 crossings; channel peaks relative to the clip's maximum",
            "summary.json": "this summary",
        }
        if save_maps:
            for nme in wanted:
                files[f"{nme}.npy"] = (f"{nme} per frame, float32 ({n}, {h}, {w}), row 0 = top of the panorama"
                                       + (", raw conspicuity scale" if nme in CHANNELS else ", in [0, 1]"))
        if proposer is not None:
            files["proposals.jsonl"] = (f"{n} lines: frame, time, boxes (xyxy input pixels; x2 > {W} across the seam), "
                                        "scores, scale, wrapped")
        frame_s = {k_: round(v, 4) for k_, v in timings.items()}
        frame_s["finish"] = round(t_finish, 4)
        total = time.perf_counter() - t_all
        summary: Dict[str, Any] = {
            "command": prog,
            "video": {"path": str(reader.path), "size": [H, W], "fps": reader.fps, "frame_count": reader.frame_count,
                      "duration_s": round(reader.duration, 4)},
            "audio": None if audio_input is None else audio_input.describe(),
            "model": {"name": model_name, "output": output, "channels": channels, "dtype": dtype, "device": str(dev),
                      "collapse_level": int(cfg["merge"]["collapse_level"]), "overrides": _jsonable(overrides or {})},
            "settings": {"rate": reader.rate, "start": reader.start, "end": reader.end, "batch": batch,
                         "maps": wanted, "save_maps": bool(save_maps), "proposals": bool(want_props),
                         "threshold": LEVEL, "overlay_map": output},
            "frames": n,
            "map_shape": [h, w],
            "maps": {nme: {"max": round(max(peaks_maps[nme]), 6), "frames_above_threshold": above[nme]} for nme in MAP_NAMES},
            "timings_s": {**frame_s, "open_inputs": round(t_open, 4), "build_model": round(t_build, 4),
                          "loop": round(t_loop, 4), "total": round(total, 4)},
            "frames_per_second": round(n / t_loop, 4) if t_loop > 0 else None,
            "memory": {k_: (None if v is None else round(v, 2)) for k_, v in rss.items()},
            "warnings": list(warned),
            "files": files,
            "versions": _versions(),
        }
        if rss["after_warmup_mb"] is not None and rss["end_mb"] is not None:
            summary["memory"]["growth_after_warmup_mb"] = round(rss["end_mb"] - rss["after_warmup_mb"], 2)
        finals.append(save_json_atomic(out_dir / "summary.json", summary))
    except BaseException:
        if bar[0] is not None:
            bar[0].close()
        for wr in writers.values():
            try:
                wr.abort()
            except Exception:
                pass
        for p in finals:
            try:
                p.unlink()
            except OSError:
                pass
        raise
    say(f"{prog}: {n} frames in {t_loop:.1f} s ({n / t_loop:.2f} frames/s); model {timings['model']:.1f} s, "
        f"render {timings['render']:.1f} s, encode {timings['encode']:.1f} s, decode {timings['decode']:.1f} s")
    for nme in MAP_NAMES:
        say(f"  {nme.upper():<6} above {LEVEL} in {above[nme]:>4} of {n} frames (max {max(peaks_maps[nme]):.3f})")
    say(f"  wrote {out_dir}{os.sep}")
    width = max(len(x) for x in files)
    for nme in sorted(files, key=lambda x: (x == "summary.json", x)):
        say(f"    {nme:<{width}}  {files[nme]}")
    return summary


def _jsonable(obj: Any) -> Any:
    try:
        json.dumps(obj)
        return obj
    except (TypeError, ValueError):
        return repr(obj)


# ----------------------------------------------------------------------------- CLI
def _seconds(text: str) -> float:
    try:
        v = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number of seconds, got {text!r}") from None
    if not math.isfinite(v) or v < 0:
        raise argparse.ArgumentTypeError(f"expected a time >= 0 s, got {text!r}")
    return v


def _positive(kind):
    def parse(text: str):
        try:
            v = kind(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"expected a positive {kind.__name__}, got {text!r}") from None
        if not (math.isfinite(v) and v > 0):
            raise argparse.ArgumentTypeError(f"expected a positive {kind.__name__}, got {text!r}")
        return v

    return parse


def add_parser(subparsers: "argparse._SubParsersAction") -> argparse.ArgumentParser:
    """Register ``avsm run``."""
    p = subparsers.add_parser(
        "run",
        help="audio-visual saliency of a 360-degree video with spatial audio (streamed)",
        description=(
            "Stream a 360-degree (equirectangular) video with its spatial audio through an AVSM model and write "
            "overlay.mp4 (the map with its 0.75 isocontour), panel.mp4 (frame, I, C, O, M, A, VSM, ASM, AVSM1), "
            "summary.json and timeline.png, plus per-map NPY stacks (--save-maps) and proto-object boxes "
            "(--proposals). Memory does not grow with the video's length."
        ),
        epilog=(
            "Audio: ambiX (ACN/SN3D, (N+1)^2 channels, N = 1..7) or a microphone-array recording (one channel per "
            "capsule, --array). Without --audio the container's own audio track is used when PyAV is installed; "
            "with no audio at all the audio channel is absent and AVSM1 falls back to the visual channels. "
            "Frame k pairs with audio samples [round(k*fs/rate), round((k+1)*fs/rate)) after --start."
        ),
    )
    p.add_argument("video", metavar="VIDEO", help="the video file (anything OpenCV/FFmpeg decodes; equirectangular)")
    p.add_argument("--audio", metavar="FILE", default=None,
                   help="spatial audio file (WAV, RF64, FLAC, ...); default: the video's own audio track (needs PyAV)")
    p.add_argument("--audio-format", choices=("ambix", "mics"), default=None,
                   help="ambix: ACN/SN3D ambisonics; mics: microphone-array channels (default: mics with --array, else ambix)")
    p.add_argument("--array", metavar="NAME|layout.json", default=None,
                   help="microphone array for --audio-format mics: em32, visisonics64 or a layout JSON "
                        '{"radius_m", "sphere", "mics": [{"azimuth_rad", "colatitude_rad"}, ...]} (default: visisonics64)')
    p.add_argument("--model", metavar="NAME", default="avsm1",
                   help=f"AVSM model: {', '.join(AV_MODELS)} (default: avsm1); its map is the one shown in overlay.mp4")
    p.add_argument("--maps", metavar="LIST", default=None,
                   help="comma-separated maps for --save-maps: vsm, asm, avsm1, avsm2, avsm3 and/or the channels "
                        "intensity, color, orientation, motion, audio (default: vsm,asm,avsm1,avsm2,avsm3)")
    p.add_argument("--out", metavar="DIR", default=None, help="output folder (default: ./avsm_out/<video name without suffix>)")
    p.add_argument("--start", type=_seconds, default=None, metavar="S", help="start time in seconds (default: 0)")
    p.add_argument("--end", type=_seconds, default=None, metavar="S", help="end time in seconds (default: the end of the video)")
    p.add_argument("--rate", type=_positive(float), default=10.0, metavar="FPS",
                   help="analysis frames per second; frames are resampled by timestamp (default: 10)")
    p.add_argument("--device", choices=common.DEVICES, default="cpu", help="where the model runs (default: cpu)")
    p.add_argument("--batch", type=_positive(int), default=1, metavar="N",
                   help="frames per model call (default: 1; larger batches trade memory for speed, same results)")
    p.add_argument("--save-maps", action="store_true", help="write one NAME.npy (T, h, w) float32 per map of --maps")
    p.add_argument("--proposals", action="store_true", help="write proposals.jsonl: proto-object boxes per frame")
    p.set_defaults(func=run)
    return p


def run(args: argparse.Namespace) -> int:
    """Run ``avsm run``; returns the exit code."""
    out_dir = Path(args.out) if args.out is not None else Path("avsm_out") / Path(args.video).stem
    run_video(
        args.video, out_dir, audio=args.audio, audio_format=args.audio_format, array=args.array, model=args.model,
        maps=args.maps, rate=args.rate, start=args.start, end=args.end, device=args.device, batch=args.batch,
        save_maps=args.save_maps, proposals=args.proposals,
    )
    return 0


if __name__ == "__main__":  # pragma: no cover
    from . import main

    sys.exit(main(["run", *sys.argv[1:]]))
