"""The audio paired with the video's frames: opening, hop-by-hop reading, checks.

Analysis frame k pairs with the samples ``[round(k·fs/rate), round((k+1)·fs/rate))`` after the
start (:func:`avsm_torch.io.hop_bounds`, the length policy of :class:`avsm_torch.io.AudioHopper`:
audio shorter than the video is padded with silence, longer audio is cut at the video's end,
both with a warning). Audio files are read hop by hop (soundfile), so memory does not grow with
the recording's length; an audio track inside the video container (PyAV) is decoded into memory.
"""
from __future__ import annotations

import math
from pathlib import Path
from typing import Any, Callable, Dict, Optional, Tuple

import numpy as np

from .errors import PipelineError, UsageError, one_line, reword

__all__ = ["AudioInput", "FileHops", "MemoryHops", "open_audio", "resolve_array", "check_ambix_channels", "check_rate"]

Note = Callable[[str], None]


class _Hops:
    """Hops of one signal paired with a video's analysis frames through :class:`~avsm_torch.io.AudioHopper`.

    Attributes:
        fs, channels, total: sample rate, channel count and samples of the signal.
        pairing: the :class:`~avsm_torch.io.AudioHopper` (bounds, missing and ignored seconds).
    """

    fs: int
    channels: int
    total: int
    pairing: Any

    @property
    def n_frames(self) -> int:
        return self.pairing.n_frames

    def hop(self, k: int) -> Any:  # pragma: no cover - implemented by subclasses
        """(C, n) float tensor of analysis frame ``k``."""
        raise NotImplementedError

    def close(self) -> None:
        """Release the signal's source (default: nothing to release)."""


class FileHops(_Hops):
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

    def __init__(self, path: Any, reader: Any, check: Optional[Callable[[int], None]] = None) -> None:
        import soundfile as sf
        import torch

        from ..io import AudioHopper

        self.path = Path(path)
        try:
            self._file = sf.SoundFile(str(self.path))
        except Exception as e:  # soundfile raises its own error types
            raise PipelineError(f"--audio: cannot read '{self.path}' as an audio file: {one_line(e)}") from None
        self.fs = int(self._file.samplerate)
        self.channels = int(self._file.channels)
        self.total = int(self._file.frames)
        if self.total <= 0:
            self._file.close()
            raise PipelineError(f"--audio: '{self.path}' holds no audio samples")
        if check is not None:
            try:
                check(self.fs)
            except BaseException:
                self._file.close()
                raise
        stand_in = torch.zeros(self.channels, 1).expand(self.channels, self.total)
        self.pairing = AudioHopper.for_video(stand_in, self.fs, reader)
        self._pos = -1

    def hop(self, k: int) -> Any:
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


class MemoryHops(_Hops):
    """Hops of an in-memory (C, T) signal (the container's audio track)."""

    def __init__(self, signal: Any, fs: int, reader: Any) -> None:
        from ..io import AudioHopper

        self.fs = int(fs)
        self.channels = int(signal.shape[0])
        self.total = int(signal.shape[1])
        self.pairing = AudioHopper.for_video(signal, fs, reader)

    def hop(self, k: int) -> Any:
        return self.pairing.hop(k).contiguous()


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
        hops: the hops, ``hop(k)`` → (C, n) tensor.
    """

    def __init__(self, kind: str, source: str, hops: _Hops, order: Optional[int] = None, array: Optional[str] = None,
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


def resolve_array(spec: Optional[str], default: Optional[str] = None) -> Tuple[str, str, int]:
    """``--array`` → (model override value, label, microphone count)."""
    from ..audio import PRESETS, ArrayGeometry

    if spec is None:
        if default is None:
            raise UsageError("--array: a microphone-array recording needs --array NAME|layout.json")
        spec = str(default)
    p = Path(spec)
    if p.is_dir() and spec not in PRESETS:
        raise PipelineError(f"--array: '{p}' is a folder; expected a preset ({', '.join(PRESETS)}) or a layout .json file")
    if spec.lower().endswith(".json") or (p.exists() and spec not in PRESETS):
        try:
            geom = ArrayGeometry.from_json(p)
        except FileNotFoundError:
            raise PipelineError(f"--array: no such layout file: '{p}'") from None
        except (ValueError, TypeError) as e:
            raise PipelineError(f"--array: bad layout '{p}': " + reword(e, {"path": "layout"})) from None
        return str(p.resolve()), f"layout {p.name} ({geom.num_mics} mics, radius {geom.radius} m, {geom.sphere})", geom.num_mics
    if spec not in PRESETS:
        raise UsageError(f"--array: expected a preset ({', '.join(PRESETS)}) or a layout .json file, got {spec!r}")
    geom = ArrayGeometry.preset(spec)
    return spec, f"preset {spec} ({geom.num_mics} mics, radius {geom.radius} m, {geom.sphere})", geom.num_mics


def _ambix_order(c: int) -> Optional[int]:
    """The ambiX order N of ``c`` = (N+1)² channels, 1 <= N <= 7; None for any other count."""
    n = math.isqrt(c)
    return n - 1 if n * n == c and 2 <= n <= 8 else None


def check_ambix_channels(c: int, where: str) -> int:
    """The ambiX order of ``c`` channels of ``where``; a :class:`PipelineError` for a count that fits none."""
    order = _ambix_order(c)
    if order is None:
        why = "mono carries no direction" if c == 1 else f"{c} is not (N+1)^2 for an order 1 <= N <= 7 (4, 9, 16, 25, 36, 49 or 64)"
        raise PipelineError(
            f"--audio: {where} has {c} channel(s); ambiX needs (N+1)^2 channels ({why}); "
            "for a microphone-array recording pass --audio-format mics --array NAME|layout.json"
        )
    return order


def open_audio(
    reader: Any,
    audio: Optional[Any] = None,
    audio_format: Optional[str] = None,
    array: Optional[str] = None,
    *,
    warn: Optional[Note] = None,
    say: Optional[Note] = None,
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
        PipelineError: unreadable file, channel count that fits neither format, too low a
            sample rate; UsageError: bad ``audio_format`` or ``array`` name.
    """
    warn = warn or (lambda m: None)
    say = say or (lambda m: None)
    if audio_format not in (None, "ambix", "mics"):
        raise UsageError(f"--audio-format: expected 'ambix' or 'mics', got {audio_format!r}")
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
            warn(f"no --audio given and no usable audio track in '{reader.path.name}' ({reword(e, {'path': 'VIDEO'})}): "
                 "running without the audio channel (AVSM1 falls back to the visual channels)")
            return None
        where = f"the audio track of '{reader.path.name}'"
        c = int(signal.shape[0])
        if fmt == "ambix" and _ambix_order(c) is None:
            warn(f"{where} has {c} channel(s), not an ambiX layout ((N+1)^2, N = 1..7): running without the "
                 "audio channel (AVSM1 falls back to the visual channels); pass --audio FILE, or "
                 "--audio-format mics --array ... for a microphone-array track")
            return None
        check_rate(fs, band_hi, where, reader.rate, band_lo)
        hops = MemoryHops(signal, fs, reader)
        source = f"audio track of {reader.path.name}"
        say(f"audio: no --audio given, using {where} ({c} channels, {fs} Hz)")
    else:
        p = Path(audio)
        if not p.exists():
            raise PipelineError(f"--audio: no such file: '{p}'")
        if p.is_dir():
            raise PipelineError(f"--audio: '{p}' is a folder, expected an audio file")
        source, where = str(p), f"'{p.name}'"
        hops = FileHops(p, reader, check=lambda fs: check_rate(fs, band_hi, where, reader.rate, band_lo))

    if fmt == "ambix":
        try:
            order = check_ambix_channels(hops.channels, where)
        except PipelineError:
            hops.close()
            raise
        if audio is not None:
            say(f"audio: {where} read as ambiX (ACN/SN3D) order {order}, {hops.channels} channels, {hops.fs} Hz"
                + ("; for a microphone-array recording pass --audio-format mics --array ..." if hops.channels >= 16 else ""))
        return AudioInput("ambix", source, hops, order=order)
    try:
        override, label, num_mics = resolve_array(array, default_array)
    except PipelineError:
        hops.close()
        raise
    if array is None:
        say(f"audio: no --array given, using the model's default array: {label}")
    if hops.channels != num_mics:
        hops.close()
        raise PipelineError(
            f"--array: {label} has {num_mics} microphones but {where} has {hops.channels} channels; "
            "expected one channel per microphone (check --array, or --audio-format ambix for ambisonics)"
        )
    say(f"audio: {where} read as a microphone-array recording, {hops.channels} channels, {hops.fs} Hz, {label}")
    return AudioInput("mics", source, hops, array=override, array_label=label, num_mics=num_mics)


def check_rate(fs: int, band_hi: float, where: str, rate: float, band_lo: float = 300.0) -> None:
    """Refuse a sample rate at or below twice ``band_hi`` and hops shorter than a period of ``band_lo``."""
    if fs <= 2.0 * band_hi:
        raise PipelineError(
            f"--audio: {where} is sampled at {fs} Hz; the audio band reaches {band_hi:g} Hz, so at least "
            f"{int(2 * band_hi) + 1} Hz is needed"
        )
    if rate > band_lo:
        raise PipelineError(
            f"--rate: {rate:g} frames/s makes audio hops shorter than one period of the band's lowest frequency "
            f"({band_lo:g} Hz); use --rate {band_lo:g} or less with audio"
        )

