"""The video pipeline: audio-visual saliency of a 360° video with spatial audio, streamed.

:func:`run_video` is everything ``avsm run`` does. The video is read frame by frame at the
analysis rate (frames resampled by timestamp, :class:`avsm_torch.io.VideoReader`), each
analysis frame k is paired with its audio hop (:mod:`avsm_torch.pipeline.audio_input`), and the
pairs go through :class:`avsm_torch.models.stream.BatchedAVSMStream` (one frame of latency: the
motion of frame t needs frame t+1; the last frame reuses the flow t−1 → t). The outputs go
through :class:`~avsm_torch.pipeline.outdir.OutputFolder`: the folder is locked for the run,
every output is written into a staging folder and moved in only when the whole run succeeded
(``summary.json`` last, the manifest after it), and only files an earlier avsm run provably
wrote are ever replaced or removed; after a failure, Ctrl-C or SIGTERM the folder holds what it
held before.
"""
from __future__ import annotations

import math
import sys
import time
import warnings
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, Dict, Iterator, List, Mapping, Optional, Sequence, Tuple

import numpy as np

from ..models.fusion import OUTPUTS
from ..proto.core import CHANNELS  # the conspicuity maps' names, also accepted by ``maps``
from .audio_input import AudioInput, open_audio
from .errors import PipelineError, UsageError, one_line, reword
from .memory import rss_mb
from .outdir import OutputFolder, out_path
from .runtime import CONTOUR_LEVEL, jsonable, resolve_device, versions

__all__ = [
    "AV_MODELS",
    "MAP_NAMES",
    "CHANNELS",
    "OUTPUT_FILES",
    "default_out_dir",
    "open_video",
    "paired_frames",
    "planned_outputs",
    "run_video",
]

#: Zoo models :func:`run_video` accepts (AVSMNet configurations).
AV_MODELS = ("avsm1", "avsm2", "avsm3", "vsm", "asm")
#: The fusion maps (all in [0, 1]): :data:`avsm_torch.models.fusion.OUTPUTS`.
MAP_NAMES = OUTPUTS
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
#: Files a run can write (it writes those its options ask for, :func:`planned_outputs`).
OUTPUT_FILES = ("overlay.mp4", "panel.mp4", "proposals.jsonl", "summary.json", "timeline.png") + tuple(
    f"{n}.npy" for n in MAP_NAMES + CHANNELS
)
WARMUP_FRAMES = 20  # memory growth is measured from this output frame on

Note = Callable[[str], None]


def default_out_dir(video: Any) -> Path:
    """``./avsm_out/<video name without suffix>``, the output folder when none is given."""
    return Path("avsm_out") / Path(video).stem


def open_video(path: Any, rate: float = 10.0, start: Optional[float] = None, end: Optional[float] = None) -> Any:
    """The :class:`~avsm_torch.io.VideoReader` of ``path`` with errors that name the options."""
    from ..io import VideoReader

    p = Path(path)
    if not p.exists():
        raise PipelineError(f"VIDEO: no such file: '{p}'")
    if p.is_dir():
        raise PipelineError(f"VIDEO: '{p}' is a folder, expected a video file")
    try:
        return VideoReader(p, rate=rate, start=start, end=end)
    except (ValueError, TypeError, OSError) as e:
        raise PipelineError(reword(e, {"path": "VIDEO", "start": "--start", "end": "--end", "rate": "--rate"})) from None


def paired_frames(reader: Any, audio_input: Optional[AudioInput]) -> Iterator[Tuple[int, float, np.ndarray, Any]]:
    """Yield ``(k, t_k, frame, hop)``: analysis frame k (RGB uint8), its time and its audio hop
    ((C, n) tensor, or None without audio); the pairing of every run."""
    for k, t, frame in reader:
        yield k, t, frame, (audio_input.hops.hop(k) if audio_input is not None else None)


def planned_outputs(save_maps: bool, maps: Sequence[str], proposals: bool) -> List[str]:
    """The files a run with these options writes (``summary.json`` last)."""
    names = ["overlay.mp4", "panel.mp4", "timeline.png"]
    if save_maps:
        names += [f"{n}.npy" for n in maps]
    if proposals:
        names.append("proposals.jsonl")
    return names + ["summary.json"]


def _parse_maps(text: Optional[str], channels: Sequence[str]) -> List[str]:
    if text is None:
        return list(MAP_NAMES)
    names = [n.strip().lower() for n in text.split(",") if n.strip()]
    allowed = list(MAP_NAMES) + list(channels)
    bad = [n for n in names if n not in allowed]
    if not names or bad:
        raise UsageError(
            f"--maps: expected a comma-separated list of {', '.join(allowed)}, got {text!r}"
            + (f" (unknown: {', '.join(bad)})" if bad else "")
        )
    return list(dict.fromkeys(names))


def _build(model: str, audio_input: Optional[AudioInput], dtype: str, overrides: Optional[Mapping[str, Any]], dev: Any,
           compile: bool = False):
    from ..models import create_model, get_config

    kw: Dict[str, Any] = {"audio.array": None, "dtype": dtype}
    if audio_input is not None:
        kw["audio.fs"] = audio_input.fs
        if audio_input.kind == "mics":
            kw["audio.array"] = audio_input.array
    kw.update(overrides or {})  # dotted and nested keys merge; the caller's come last
    try:
        cfg = get_config(model, **kw)
        net = create_model(model, compile=compile, **kw).to(dev).eval()
    except (ImportError, ValueError, TypeError, KeyError, OSError, RuntimeError) as e:
        raise PipelineError(f"--model {model}: the model could not be built ({type(e).__name__}: {one_line(e)})") from None
    return net, cfg


@dataclass(frozen=True)
class _Settings:
    """The options of one run, as :func:`run_video` received them."""

    model: str
    maps: List[str]
    channels: List[str]
    batch: int
    save_maps: bool
    proposals: bool
    dtype: str
    overrides: Mapping[str, Any]
    prog: str
    compile: bool = False


@dataclass
class _Record:
    """What the run measures while it goes: timings, peaks, memory."""

    channels: Sequence[str]
    timings: Dict[str, float] = field(default_factory=lambda: dict.fromkeys(
        ("decode", "audio_read", "model", "proposals", "render", "encode"), 0.0))
    peaks: Dict[str, List[float]] = field(default_factory=lambda: {n: [] for n in MAP_NAMES})
    above: Dict[str, int] = field(default_factory=lambda: dict.fromkeys(MAP_NAMES, 0))
    chan_peaks: Dict[str, List[float]] = field(init=False)
    rss: Dict[str, Optional[float]] = field(default_factory=lambda: {
        "start_mb": rss_mb(), "after_warmup_mb": None, "end_mb": None, "max_mb": None})
    map_shape: Optional[Tuple[int, int]] = None
    written: int = 0

    def __post_init__(self) -> None:
        self.chan_peaks = {c: [] for c in self.channels}


class _VideoRun:
    """One run: the model, the writers and the record; :meth:`emit` writes one output frame."""

    def __init__(self, reader: Any, audio_input: Optional[AudioInput], folder: OutputFolder, dev: Any, settings: _Settings,
                 on_frame: Optional[Callable[[int, float], None]]) -> None:
        self.reader, self.audio_input, self.folder, self.dev = reader, audio_input, folder, dev
        self.settings = settings
        self.on_frame = on_frame
        self.bar: Any = None  # the progress bar while the frames stream
        t0 = time.perf_counter()
        self.net, self.cfg = _build(settings.model, audio_input, settings.dtype, settings.overrides, dev, settings.compile)
        self.output = str(self.cfg["output"])
        self.proposer = None
        if settings.proposals:
            from ..proposals.proposer import ProtoObjectProposer

            # the model's own R0, pyramid factor and collapse level
            self.proposer = ProtoObjectProposer.for_model(self.net, max_proposals=20, wrap=True)
        self.t_build = time.perf_counter() - t0
        self.size = tuple(reader.size)
        w = self.size[1]
        self.tile_width = max(64, min(320, w)) // 2 * 2
        self.record = _Record(settings.channels)
        self.writers: Dict[str, Any] = {}
        self.pending: Dict[int, Tuple[float, np.ndarray]] = {}

    def _open_writers(self, maps: Dict[str, np.ndarray], panel_shape: Tuple[int, int]) -> None:
        from ..io import JsonLinesWriter, MapStackWriter, VideoWriter

        d, rate = self.folder, self.reader.rate
        self.writers["overlay"] = VideoWriter(d.path("overlay.mp4"), rate, self.size)
        self.writers["panel"] = VideoWriter(d.path("panel.mp4"), rate, panel_shape)
        if self.settings.save_maps:
            for n in self.settings.maps:
                self.writers["npy:" + n] = MapStackWriter(d.path(f"{n}.npy"), maps[n].shape)
        if self.proposer is not None:
            self.writers["proposals"] = JsonLinesWriter(d.path("proposals.jsonl"))

    def _proposals(self, out: Any, k: int, t: float) -> Dict[str, Any]:
        props = self.proposer(out, image_size=self.size)[0]
        return {"frame": k, "time": round(t, 6),
                "boxes": [[round(float(v), 2) for v in b] for b in props["boxes"].tolist()],
                "scores": [round(float(s), 5) for s in props["scores"].tolist()],
                "scale": [round(float(s), 2) for s in props["scale"].tolist()],
                "wrapped": [bool(w) for w in props["wrapped"].tolist()]}

    def _panel(self, rgb: np.ndarray, maps: Dict[str, np.ndarray], k: int, t: float) -> np.ndarray:
        from .. import viz

        zeros = np.zeros_like(maps["vsm"])
        tiles: Dict[str, np.ndarray] = {}
        for label, name in PANEL_TILES:
            if name in maps:
                tiles[label] = maps[name]
            else:
                tiles[label + " (off)"] = zeros
        return viz.panel(rgb, tiles, ncols=3, tile_width=self.tile_width, contours=PANEL_CONTOURED,
                         ranges={n: (0.0, 1.0) for n in PANEL_CONTOURED}, frame_label=f"frame {k}  t={t:.2f}s")

    def emit(self, out: Any) -> None:
        """Write the outputs of the next frame in order from its model output."""
        from .. import viz

        rec, k = self.record, self.record.written
        t, rgb = self.pending.pop(k)
        t0 = time.perf_counter()
        maps = {n: getattr(out, n)[0, 0].detach().float().cpu().numpy() for n in MAP_NAMES}
        maps.update({c: out.conspicuity[c][0, 0].detach().float().cpu().numpy() for c in self.settings.channels})
        t1 = time.perf_counter()
        rec.timings["model"] += t1 - t0  # the maps' transfer to the host
        if rec.map_shape is None:
            rec.map_shape = maps[self.output].shape
        line = self._proposals(out, k, t) if self.proposer is not None else None
        t2 = time.perf_counter()
        over = viz.overlay(rgb, maps[self.output], threshold=CONTOUR_LEVEL, vmin=0.0, vmax=1.0)
        pan = self._panel(rgb, maps, k, t)
        t3 = time.perf_counter()
        if not self.writers:
            self._open_writers(maps, pan.shape[:2])
        self.writers["overlay"].write(over)
        self.writers["panel"].write(pan)
        if self.settings.save_maps:
            for n in self.settings.maps:
                self.writers["npy:" + n].write(maps[n])
        if line is not None:
            self.writers["proposals"].write(line)
        t4 = time.perf_counter()
        rec.timings["proposals"] += t2 - t1
        rec.timings["render"] += t3 - t2
        rec.timings["encode"] += t4 - t3
        for n in MAP_NAMES:
            pk = float(maps[n].max())
            rec.peaks[n].append(pk)
            rec.above[n] += int(pk > CONTOUR_LEVEL)
        for c in self.settings.channels:
            rec.chan_peaks[c].append(float(maps[c].max()))
        rec.written += 1
        r = rss_mb()
        if r is not None:
            rec.rss["max_mb"] = r if rec.rss["max_mb"] is None else max(rec.rss["max_mb"], r)
            if rec.written == min(WARMUP_FRAMES, self.reader.n_frames):
                rec.rss["after_warmup_mb"] = r
        if self.bar is not None:
            self.bar.update(1)
        if self.on_frame is not None:
            self.on_frame(k, t)

    def stream(self) -> float:
        """Every frame through the model and :meth:`emit`; returns the loop's seconds."""
        import torch

        from ..models.stream import BatchedAVSMStream

        timings = self.record.timings
        key = None if self.audio_input is None else self.audio_input.key
        stream = BatchedAVSMStream(self.net, str(self.cfg["motion"]["last_frame"]), self.settings.batch)
        t_loop = time.perf_counter()
        it = paired_frames(self.reader, None)
        with torch.inference_mode():
            while True:
                ta = time.perf_counter()
                try:
                    k, t, rgb, _ = next(it)
                except StopIteration:
                    break
                tb = time.perf_counter()
                audio = {} if key is None else {key: self.audio_input.hops.hop(k).unsqueeze(0).to(self.dev)}
                tc = time.perf_counter()
                self.pending[k] = (t, rgb)
                try:
                    outs = stream.push(torch.from_numpy(rgb).permute(2, 0, 1).unsqueeze(0).to(self.dev), **audio)
                except (ValueError, TypeError) as e:  # e.g. maps that came out non-finite
                    raise PipelineError(f"frame {k} (t = {t:.3f} s): {one_line(e)}") from None
                td = time.perf_counter()
                timings["decode"] += tb - ta
                timings["audio_read"] += tc - tb
                timings["model"] += td - tc
                for o in outs:
                    self.emit(o)
            tc = time.perf_counter()
            try:
                outs = stream.flush()
            except (ValueError, TypeError) as e:
                raise PipelineError(f"last frame: {one_line(e)}") from None
            timings["model"] += time.perf_counter() - tc
            for o in outs:
                self.emit(o)
        if self.bar is not None:
            self.bar.close()
            self.bar = None
        if self.record.written == 0:
            r = self.reader
            raise PipelineError(f"VIDEO: no frame of '{r.path.name}' could be decoded between {r.start:g} s and {r.end:g} s")
        if self.pending:
            raise RuntimeError(f"internal: {len(self.pending)} frame(s) had no model output")
        return time.perf_counter() - t_loop

    def finish(self, t_loop: float, t_open: float, t_all: float, warned: List[str]) -> Dict[str, Any]:
        """Commit the streamed files, plot the timeline, write ``summary.json``; returns the summary."""
        from .. import viz
        from ..io import save_json_atomic

        rec, reader, s, output = self.record, self.reader, self.settings, self.output
        rec.rss["end_mb"] = rss_mb()
        t5 = time.perf_counter()
        n, (h, w) = rec.written, rec.map_shape
        H, W = self.size
        for key in list(self.writers):
            self.writers.pop(key).close()
        viz.timeline_plot(self.folder.path("timeline.png"), {m.upper(): rec.peaks[m] for m in MAP_NAMES}, reader.rate,
                          threshold=CONTOUR_LEVEL, start=reader.start,
                          title=f"{s.model} on {reader.path.name}  (▲ rises above 0.75, ▽ falls back)",
                          channels=rec.chan_peaks)
        t_finish = time.perf_counter() - t5

        files = {
            "overlay.mp4": f"each frame with {output.upper()} as a heat map (fixed range [0, 1]) and its {CONTOUR_LEVEL} isocontour",
            "panel.mp4": "frame, I, C, O, M, A (conspicuity, own range), VSM, ASM, AVSM1 (range [0, 1], 0.75 contours)",
            "timeline.png": "peak of each map over time with its 0.75 crossings; channel peaks relative to the clip's maximum",
            "summary.json": "this summary",
        }
        if s.save_maps:
            for nme in s.maps:
                files[f"{nme}.npy"] = (f"{nme} per frame, float32 ({n}, {h}, {w}), row 0 = top of the panorama"
                                       + (", raw conspicuity scale" if nme in CHANNELS else ", in [0, 1]"))
        if self.proposer is not None:
            files["proposals.jsonl"] = (f"{n} lines: frame, time, boxes (xyxy input pixels; x2 > {W} across the seam), "
                                        "scores, scale, wrapped")
        frame_s = {k: round(v, 4) for k, v in rec.timings.items()}
        frame_s["finish"] = round(t_finish, 4)
        total = time.perf_counter() - t_all
        summary: Dict[str, Any] = {
            "command": s.prog,
            "video": {"path": str(reader.path), "size": [H, W], "fps": reader.fps, "frame_count": reader.frame_count,
                      "duration_s": round(reader.duration, 4)},
            "audio": None if self.audio_input is None else self.audio_input.describe(),
            "model": {"name": s.model, "output": output, "channels": s.channels, "dtype": s.dtype, "compile": bool(s.compile),
                      "device": str(self.dev), "collapse_level": int(self.cfg["merge"]["collapse_level"]),
                      "overrides": jsonable(dict(s.overrides))},
            "settings": {"rate": reader.rate, "start": reader.start, "end": reader.end, "batch": s.batch,
                         "maps": s.maps, "save_maps": bool(s.save_maps), "proposals": bool(s.proposals),
                         "threshold": CONTOUR_LEVEL, "overlay_map": output},
            "frames": n,
            "map_shape": [h, w],
            "maps": {m: {"max": round(max(rec.peaks[m]), 6), "frames_above_threshold": rec.above[m]} for m in MAP_NAMES},
            "timings_s": {**frame_s, "open_inputs": round(t_open, 4), "build_model": round(self.t_build, 4),
                          "loop": round(t_loop, 4), "total": round(total, 4)},
            "frames_per_second": round(n / t_loop, 4) if t_loop > 0 else None,
            "memory": {k: (None if v is None else round(v, 2)) for k, v in rec.rss.items()},
            "warnings": list(warned),
            "files": files,
            "versions": versions(opencv=True),
        }
        if rec.rss["after_warmup_mb"] is not None and rec.rss["end_mb"] is not None:
            summary["memory"]["growth_after_warmup_mb"] = round(rec.rss["end_mb"] - rec.rss["after_warmup_mb"], 2)
        save_json_atomic(self.folder.path("summary.json"), summary)
        self.folder.commit()
        return summary

    def abort(self) -> None:
        """Stop the streamed outputs (the staging folder, with everything in it, goes with the run)."""
        if self.bar is not None:
            self.bar.close()
        for wr in self.writers.values():
            try:
                wr.abort()
            except Exception:
                pass


def run_video(
    video: Any,
    out_dir: Optional[Any] = None,
    *,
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
    compile: bool = False,
    model_overrides: Optional[Mapping[str, Any]] = None,
    progress: bool = False,
    on_frame: Optional[Callable[[int, float], None]] = None,
    say: Optional[Note] = None,
    warn: Optional[Note] = None,
    prog: str = "avsm run",
) -> Dict[str, Any]:
    """Audio-visual saliency of a 360° video with spatial audio: everything ``avsm run`` does.

    Writes ``overlay.mp4``, ``panel.mp4``, ``timeline.png``, ``summary.json`` and, on request,
    one ``NAME.npy`` stack per map and ``proposals.jsonl`` into ``out_dir`` (see the README's
    ``avsm run``), and returns the summary written to ``summary.json``.

    Args:
        video: the video file (equirectangular).
        out_dir: output folder (default ``./avsm_out/<video name without suffix>``).
        audio, audio_format, array, model, maps, rate, start, end, device, batch, save_maps,
            proposals: the options of ``avsm run`` (``maps`` as the comma-separated text of
            ``--maps``; ``audio=None`` reads the container's own audio track when PyAV can).
        dtype: ``"float32"`` or ``"float64"``.
        compile: run the model's core through ``torch.compile`` (``--compile``; it compiles on the
            first frame, then every frame of the video reuses it).
        model_overrides: configuration keys for ``create_model`` after the audio keys, e.g. a
            reduced pyramid.
        progress: show a tqdm bar on stderr.
        on_frame: called as ``on_frame(k, t)`` after output frame k is written.
        say: receives the notes (what was opened, how); default: dropped.
        warn: receives the warnings (also listed in the summary); default: printed to stderr
            as ``PROG: warning: ...``.
        prog: the name in the progress bar, the warnings and the summary's ``command``.

    Returns:
        The summary (inputs, model, settings, frame count, per-map statistics, timings, memory,
        warnings, files).

    Raises:
        UsageError: a bad option value; PipelineError: an input that cannot be read or used,
            a model that cannot be built, an output folder in use by another run or holding
            files avsm did not write under an output's name. Either way (and on Ctrl-C or
            SIGTERM) ``out_dir`` holds what it held before.
    """
    import torch  # noqa: F401  (imported before the run catches warnings)

    say = say or (lambda m: None)
    warned: List[str] = []
    bar: List[Any] = [None]

    def note_warning(msg: str) -> None:
        msg = one_line(msg)
        warned.append(msg)
        if warn is not None:
            warn(msg)
            return
        line = f"{prog}: warning: {msg}"
        if bar[0] is not None:
            bar[0].write(line, file=sys.stderr)
        else:
            print(line, file=sys.stderr, flush=True)

    def _showwarning(message, category, filename, lineno, file=None, line=None):  # io-layer warnings
        note_warning(str(message))

    t_all = time.perf_counter()
    if model not in AV_MODELS:
        from ..models import list_models

        extra = "" if model not in list_models() else f" ({model!r} is an image model; use 'avsm image')"
        raise UsageError(f"--model: expected one of {', '.join(AV_MODELS)} for video with audio, got {model!r}{extra}")
    if isinstance(batch, bool) or not isinstance(batch, int) or batch < 1:
        raise UsageError(f"--batch: expected an integer >= 1, got {batch!r}")
    if not (isinstance(rate, (int, float)) and math.isfinite(rate) and rate > 0):
        raise UsageError(f"--rate: expected a positive number of frames per second, got {rate!r}")
    dev = resolve_device(device)
    out = out_path(out_dir) if out_dir is not None else default_out_dir(video)

    with warnings.catch_warnings():
        warnings.simplefilter("always")
        warnings.showwarning = _showwarning
        t0 = time.perf_counter()
        reader = open_video(video, rate, start, end)
        from ..models import get_config

        try:
            base_cfg = get_config(model, **(model_overrides or {}))
        except (ValueError, TypeError, KeyError) as e:
            raise UsageError(f"model_overrides: {one_line(e)}") from None
        channels = list(base_cfg["channels"])
        settings = _Settings(model=model, maps=_parse_maps(maps, channels), channels=channels, batch=batch,
                             save_maps=save_maps, proposals=proposals, dtype=dtype, overrides=dict(model_overrides or {}),
                             prog=prog, compile=bool(compile))
        audio_input = open_audio(reader, audio, audio_format, array, warn=note_warning, say=say,
                                 band_hi=float(base_cfg["audio"]["band_hz"][1]), default_array=base_cfg["audio"]["array"],
                                 band_lo=float(base_cfg["audio"]["band_hz"][0]))
        t_open = time.perf_counter() - t0
        try:
            folder = OutputFolder(out, planned_outputs(save_maps, settings.maps, proposals),
                                  f"{prog} {reader.path.name}", note=note_warning)
            with folder:
                return _run(reader, audio_input, folder, dev, settings, on_frame, say, bar, progress, t_open, t_all, warned)
        finally:
            if audio_input is not None:
                audio_input.hops.close()


def _run(reader: Any, audio_input: Optional[AudioInput], folder: OutputFolder, dev: Any, settings: _Settings,
         on_frame: Optional[Callable[[int, float], None]], say: Note, bar: List[Any], progress: bool, t_open: float,
         t_all: float, warned: List[str]) -> Dict[str, Any]:
    """The run once its inputs are open and its output folder is held."""
    from tqdm import tqdm

    prog, model, channels, batch = settings.prog, settings.model, settings.channels, settings.batch
    run = _VideoRun(reader, audio_input, folder, dev, settings, on_frame)
    H, W = reader.size
    if audio_input is None and "audio" in channels:
        say("audio: none, the audio channel is absent (AVSM1 = VSM, AVSM2 = AVSM3 = R(VSM), ASM = 0)")
    say(f"{prog}: {reader.path.name} {W}x{H}, {reader.fps:g} fps, {reader.duration:.2f} s -> {reader.n_frames} "
        f"analysis frames at {reader.rate:g}/s from {reader.start:g} s; model {model} on {dev}, batch {batch}")
    try:
        run.bar = bar[0] = tqdm(total=reader.n_frames, desc=prog, unit="frame", file=sys.stderr,
                                disable=not progress, dynamic_ncols=True, mininterval=0.5)
        t_loop = run.stream()
        bar[0] = None
        return run.finish(t_loop, t_open, t_all, warned)
    except BaseException:
        bar[0] = None
        run.abort()
        raise
