"""Input and output: video frames, audio pairing, atomic writers.

- :class:`VideoReader`, :func:`read_frame_rgb`: frames through OpenCV, resampled by timestamp.
- :class:`AudioHopper`, :func:`hop_bounds`, :func:`read_container_audio`: audio hops of the
  analysis frames, the short/long-audio policy, the audio track of an MP4/MKV (PyAV extra).
- :class:`VideoWriter`, :class:`MapStackWriter`, :class:`JsonLinesWriter`, ``save_*_atomic``: outputs that never look
  complete after a failure.
"""
from .pairing import AudioHopper, hop_bounds, read_container_audio
from .video import VideoReader, read_frame_rgb
from .writers import (
    JsonLinesWriter,
    MapStackWriter,
    VideoWriter,
    atomic_write_bytes,
    save_image_atomic,
    save_json_atomic,
    save_npy_atomic,
    temporary_path,
)

__all__ = [
    "VideoReader",
    "read_frame_rgb",
    "AudioHopper",
    "hop_bounds",
    "read_container_audio",
    "VideoWriter",
    "MapStackWriter",
    "JsonLinesWriter",
    "atomic_write_bytes",
    "save_image_atomic",
    "save_json_atomic",
    "save_npy_atomic",
    "temporary_path",
]
