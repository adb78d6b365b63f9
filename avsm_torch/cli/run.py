"""``avsm run VIDEO``: audio-visual saliency of a 360° video with spatial audio, streamed.

The options and the printout; the run itself is :func:`avsm_torch.pipeline.run_video`.

The video is read frame by frame at the analysis rate (``--rate``, default 10 frames/s; frames
resampled by timestamp, :class:`avsm_torch.io.VideoReader`), each analysis frame k is paired
with its audio hop, samples ``[round(k·fs/rate), round((k+1)·fs/rate))`` after ``--start``
(:func:`avsm_torch.io.hop_bounds`, the length policy of :class:`avsm_torch.io.AudioHopper`:
audio shorter than the video is padded with silence, longer audio is cut at the video's end,
both with a warning), and the pairs go through :class:`avsm_torch.models.stream.BatchedAVSMStream`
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

Outputs in ``--out`` (default ``./avsm_out/<video name without suffix>``; an empty ``--out`` is
refused): the folder is locked for the run (a second run into it fails at once, naming the
first), every file is written into a staging folder and moved in only when the whole run
succeeded (``summary.json`` last, the manifest ``.avsm-manifest.json`` after it), and a run
replaces or removes only files that the manifest of an earlier avsm run proves it wrote; any
other file under an output's name stops the run before any work. After a failure, Ctrl-C or
SIGTERM the folder holds what it held before:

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
import math
import sys
from pathlib import Path
from typing import Any, Mapping

from ..pipeline import AV_MODELS, MAP_NAMES, default_out_dir, run_video
from ..pipeline.outdir import out_path
from . import common

__all__ = ["add_parser", "run", "print_report"]


def print_report(summary: Mapping[str, Any], out_dir: Path, prog: str = "avsm run") -> None:
    """What ``avsm run`` prints once every output is written: speed, the maps' threshold counts, the files."""
    n, times = summary["frames"], summary["timings_s"]
    loop = times["loop"]
    common.say(f"{prog}: {n} frames in {loop:.1f} s ({n / loop:.2f} frames/s); model {times['model']:.1f} s, "
               f"render {times['render']:.1f} s, encode {times['encode']:.1f} s, decode {times['decode']:.1f} s")
    for name in MAP_NAMES:
        m = summary["maps"][name]
        common.say(f"  {name.upper():<6} above {common.CONTOUR_LEVEL} in {m['frames_above_threshold']:>4} of {n} frames "
                   f"(max {m['max']:.3f})")
    common.print_files(out_dir, summary["files"], common.say)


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
    p.add_argument("--compile", action="store_true",
                   help="run the core's pixel-local chains through torch.compile (needs a C++ compiler; compiles once "
                        "on the first frame, 15-45 s, then about 20-30 %% less model time per frame: it pays off after "
                        "roughly 30-90 frames; same maps; falls back to eager with a warning)")
    p.set_defaults(func=run)
    return p


def run(args: argparse.Namespace) -> int:
    """Run ``avsm run``; returns the exit code."""
    out_dir = out_path(args.out) if args.out is not None else default_out_dir(args.video)
    summary = run_video(
        args.video, out_dir, audio=args.audio, audio_format=args.audio_format, array=args.array, model=args.model,
        maps=args.maps, rate=args.rate, start=args.start, end=args.end, device=args.device, batch=args.batch,
        save_maps=args.save_maps, proposals=args.proposals, compile=args.compile, progress=True, say=common.say,
    )
    print_report(summary, out_dir)
    return 0


if __name__ == "__main__":  # pragma: no cover
    from . import main

    sys.exit(main(["run", *sys.argv[1:]]))
