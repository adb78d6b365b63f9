"""What the ``avsm`` commands do, as library functions.

- :func:`run_video`: audio-visual saliency of a 360° video with spatial audio, streamed, with
  the options and outputs of ``avsm run``;
- :func:`analyse_image`: a zoo model on one RGB image, with the outputs of ``avsm image``;
- :func:`open_video`, :func:`open_audio`, :func:`paired_frames`: the run's inputs and their
  frame-to-audio pairing;
- :class:`OutputFolder`: how a run writes into its output folder (lock, staging, manifest,
  commit by renames; only files an earlier avsm run provably wrote are replaced);
- :class:`PipelineError`, :class:`UsageError`, :class:`Terminated`: failures with a one-line
  message naming the option at fault (``avsm`` exits 1 and 2 on them; 143 on SIGTERM).

Example:
    >>> from avsm_torch.pipeline import analyse_image, run_video
    >>> summary = run_video("clip.mp4", "out", audio="foa.wav", save_maps=True)  # doctest: +SKIP
"""
from .audio_input import AudioInput, FileHops, MemoryHops, open_audio
from .errors import PipelineError, Terminated, UsageError
from .image import analyse_image, read_image
from .memory import rss_mb
from .outdir import OutputFolder
from .video import AV_MODELS, CHANNELS, MAP_NAMES, OUTPUT_FILES, default_out_dir, open_video, paired_frames, run_video

__all__ = [
    "run_video",
    "analyse_image",
    "read_image",
    "open_video",
    "open_audio",
    "paired_frames",
    "default_out_dir",
    "AudioInput",
    "FileHops",
    "MemoryHops",
    "OutputFolder",
    "PipelineError",
    "UsageError",
    "Terminated",
    "rss_mb",
    "AV_MODELS",
    "MAP_NAMES",
    "CHANNELS",
    "OUTPUT_FILES",
]
