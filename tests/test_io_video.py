"""VideoReader: timestamp resampling, start/end, seeking, bad input; read_frame_rgb."""
from __future__ import annotations

import fractions
import math
from pathlib import Path

import cv2
import numpy as np
import pytest

import avsm_torch.io.video as video_mod
from avsm_torch.io import VideoReader, read_frame_rgb

# Frames carry their index as a 10-bit code of 32x32 black/white blocks (2 rows x 5 columns):
# robust to mpeg4 compression, decoded by block means.
H, W, B = 64, 160, 32


def coded_frame(j: int) -> np.ndarray:
    """(H, W, 3) uint8 RGB frame whose blocks spell ``j`` in binary (bit b at block b)."""
    f = np.zeros((H, W, 3), np.uint8)
    for b in range(10):
        if (j >> b) & 1:
            r, c = divmod(b, 5)
            f[r * B : (r + 1) * B, c * B : (c + 1) * B] = 255
    return f


def decode_index(frame: np.ndarray) -> int:
    j = 0
    for b in range(10):
        r, c = divmod(b, 5)
        if frame[r * B : (r + 1) * B, c * B : (c + 1) * B].mean() > 127:
            j |= 1 << b
    return j


def write_coded_video(path: Path, n: int, fps: float) -> Path:
    """An ``n``-frame mp4v file at ``fps`` whose frame j shows the code of j (cv2 directly)."""
    w = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"mp4v"), fps, (W, H))
    assert w.isOpened()
    for j in range(n):
        w.write(coded_frame(j))
    w.release()
    return path


@pytest.fixture(scope="module")
def clip30(tmp_path_factory) -> Path:
    """2 s at 30 frames/s (60 frames)."""
    return write_coded_video(tmp_path_factory.mktemp("v") / "clip30.mp4", 60, 30.0)


@pytest.fixture(scope="module")
def clip30_long(tmp_path_factory) -> Path:
    """10 s at 30 frames/s (300 frames), long enough for the seek path."""
    return write_coded_video(tmp_path_factory.mktemp("v") / "clip30_long.mp4", 300, 30.0)


def source_indices(reader: VideoReader):
    out = [(k, t, decode_index(f)) for k, t, f in reader]
    for k, t, _ in out:
        assert t == pytest.approx(reader.start + k / reader.rate, abs=1e-12)
    return [j for _, _, j in out]


def expected_indices(start: float, rate: float, n: int, fps: float = 30.0):
    """Independent truth for a constant-rate file: the frame j with j/fps <= t_k < (j+1)/fps
    (exact rational arithmetic)."""
    fr = fractions.Fraction
    return [math.floor((fr(start) + fr(k) / fr(rate)) * fr(fps)) for k in range(n)]


def test_properties(clip30):
    r = VideoReader(clip30)
    assert r.fps == pytest.approx(30.0)
    assert r.frame_count == 60
    assert r.duration == pytest.approx(2.0)
    assert r.size == (H, W)
    assert r.rate == 10.0 and r.start == 0.0 and r.end == pytest.approx(2.0)
    assert r.n_frames == len(r) == 20


def test_frames_are_rgb_uint8(clip30):
    for k, t, f in VideoReader(clip30, rate=10.0, end=0.3):
        assert f.dtype == np.uint8 and f.shape == (H, W, 3) and f.flags["C_CONTIGUOUS"]


@pytest.mark.parametrize("rate", [10.0, 7.0, 60.0, 4.5])
def test_resampling_by_timestamp(clip30, rate):
    r = VideoReader(clip30, rate=rate)
    got = source_indices(r)
    n = math.ceil(2.0 * rate - 1e-9)
    assert r.n_frames == n == len(got)
    assert got == expected_indices(0.0, rate, n)
    print(f"rate {rate}: analysis frames {n}, source frames {got[:8]}...")


def test_rate_10_from_30fps_takes_every_third_frame(clip30):
    assert source_indices(VideoReader(clip30, rate=10.0)) == [3 * k for k in range(20)]


@pytest.mark.parametrize(
    "start,end,n",
    [(0.5, 1.0, 5), (0.51, 1.0, 5), (0.55, None, 15), (1.95, None, 1), (0.0, 0.05, 1), (0.0, 100.0, 20)],
)
def test_start_end(clip30, start, end, n):
    r = VideoReader(clip30, rate=10.0, start=start, end=end)
    assert r.n_frames == n
    assert r.end == pytest.approx(min(2.0, end) if end is not None else 2.0)
    assert source_indices(r) == expected_indices(start, 10.0, n)


@pytest.mark.parametrize("margin", [1.0, 1e-3])
@pytest.mark.parametrize("start", [6.0, 5.55, 9.95])
def test_start_by_seek(clip30_long, start, margin, monkeypatch):
    # margin 1e-3 makes the first seek land very close to (possibly after) start, so the
    # overshoot-and-retry path runs too; the result must not depend on it.
    monkeypatch.setattr(video_mod, "_SEEK_MARGIN_S", margin)
    assert start >= video_mod._SEEK_MIN_S
    r = VideoReader(clip30_long, rate=10.0, start=start, end=min(10.0, start + 1.0))
    assert source_indices(r) == expected_indices(start, 10.0, r.n_frames)


class _OvershootingCapture:
    """Wraps a capture so that its time seeks land ``late_ms`` after the asked time (as
    inexact keyframe seeks can); everything else is passed through."""

    def __init__(self, cap, late_ms):
        self._cap, self._late, self.seeks = cap, late_ms, []

    def set(self, prop, value):
        if prop == cv2.CAP_PROP_POS_MSEC:
            self.seeks.append(value)
            value += self._late
        return self._cap.set(prop, value)

    def __getattr__(self, name):
        return getattr(self._cap, name)


@pytest.mark.parametrize("late_ms,n_seeks,n_opens", [(1500.0, 2, 1), (5000.0, 2, 2)])
def test_seek_overshoot_is_refined(clip30_long, late_ms, n_seeks, n_opens, monkeypatch):
    # 1.5 s late: the 1 s margin overshoots, the 4 s retry lands early enough.
    # 5 s late: every seek overshoots; the reader falls back to decoding from the start.
    caps = []
    real_open = VideoReader._open_capture

    def open_late(self):
        caps.append(_OvershootingCapture(real_open(self), late_ms))
        return caps[-1]

    r = VideoReader(clip30_long, rate=10.0, start=6.0, end=7.0)
    monkeypatch.setattr(VideoReader, "_open_capture", open_late)
    assert source_indices(r) == expected_indices(6.0, 10.0, 10)
    assert len(caps[0].seeks) == n_seeks and len(caps) == n_opens


def test_reiterable(clip30):
    r = VideoReader(clip30, rate=10.0, start=0.2, end=0.6)
    assert source_indices(r) == source_indices(r) == [6, 9, 12, 15]


def test_variable_frame_rate_uses_timestamps(tmp_path):
    av = pytest.importorskip("av", reason="PyAV (optional 'av' extra) writes the variable-rate file")
    pts_ms = [0, 10, 20, 200, 210, 500, 900, 1000, 1100, 1500]
    path = tmp_path / "vfr.mp4"
    tb = fractions.Fraction(1, 1000)
    with av.open(str(path), "w") as c:
        s = c.add_stream("mpeg4", rate=30)
        s.width, s.height, s.pix_fmt = W, H, "yuv420p"
        s.codec_context.time_base = tb
        for j, p in enumerate(pts_ms):
            fr = av.VideoFrame.from_ndarray(coded_frame(j), format="rgb24")
            fr.pts, fr.time_base = p, tb
            for pk in s.encode(fr):
                c.mux(pk)
        for pk in s.encode():
            c.mux(pk)
    r = VideoReader(path, rate=10.0, end=1.5)
    got = source_indices(r)
    # truth: the last frame whose timestamp is <= t_k
    want = [max(j for j, p in enumerate(pts_ms) if p <= 100 * k) for k in range(r.n_frames)]
    assert got == want
    # index-based resampling at the average rate would give something else
    assert got != [min(9, math.floor(k / 10 * r.fps)) for k in range(r.n_frames)]


# -- bad input --------------------------------------------------------------------------------


def test_missing_file(tmp_path):
    with pytest.raises(FileNotFoundError, match="path"):
        VideoReader(tmp_path / "nope.mp4")


def test_not_a_video(tmp_path):
    p = tmp_path / "text.mp4"
    p.write_text("this is not a video\n" * 50)
    with pytest.raises(ValueError, match="path: could not open"):
        VideoReader(p)


def test_image_is_not_a_video(tmp_path):
    p = tmp_path / "still.png"
    cv2.imwrite(str(p), np.zeros((8, 8, 3), np.uint8))
    with pytest.raises(ValueError, match="image, not a video"):
        VideoReader(p)


def test_zero_length_empty_file(tmp_path):
    p = tmp_path / "empty.mp4"
    p.write_bytes(b"")
    with pytest.raises(ValueError, match="zero-length"):
        VideoReader(p)


def test_zero_length_no_frames(tmp_path):
    p = tmp_path / "noframes.mp4"
    w = cv2.VideoWriter(str(p), cv2.VideoWriter_fourcc(*"mp4v"), 30.0, (W, H))
    w.release()  # a container header without a single frame
    assert p.exists() and p.stat().st_size > 0
    with pytest.raises(ValueError, match="path: .*(zero-length|no video)"):
        VideoReader(p)


def test_directory(tmp_path):
    with pytest.raises(ValueError, match="path"):
        VideoReader(tmp_path)


@pytest.mark.parametrize("start", [2.0, 2.5, 100.0])
def test_start_beyond_end(clip30, start):
    with pytest.raises(ValueError, match=r"start: .*beyond the end.*duration 2\.000"):
        VideoReader(clip30, start=start)


@pytest.mark.parametrize("start,end", [(0.5, 0.5), (1.0, 0.2), (0.0, 0.0), (0.0, -1.0)])
def test_end_not_after_start(clip30, start, end):
    with pytest.raises(ValueError, match="end: expected a time after start"):
        VideoReader(clip30, start=start, end=end)


@pytest.mark.parametrize("rate", [0.0, -10.0, float("nan"), float("inf")])
def test_bad_rate(clip30, rate):
    with pytest.raises(ValueError, match="rate"):
        VideoReader(clip30, rate=rate)


def test_bad_types(clip30):
    with pytest.raises(TypeError, match="rate"):
        VideoReader(clip30, rate="10")
    with pytest.raises(ValueError, match="start: expected a time >= 0"):
        VideoReader(clip30, start=-0.1)
    with pytest.raises(TypeError, match="path"):
        VideoReader(123)


# -- images -----------------------------------------------------------------------------------


def test_read_frame_rgb_channel_order(tmp_path):
    rgb = np.zeros((5, 7, 3), np.uint8)
    rgb[1, 2] = (255, 0, 0)  # red
    rgb[3, 4] = (0, 0, 255)  # blue
    p = tmp_path / "x.png"
    cv2.imwrite(str(p), rgb[:, :, ::-1])  # OpenCV stores BGR
    out = read_frame_rgb(p)
    assert out.dtype == np.uint8 and out.shape == (5, 7, 3)
    np.testing.assert_array_equal(out, rgb)


def test_read_frame_rgb_grey_and_16bit(tmp_path):
    g = (np.arange(12, dtype=np.uint16).reshape(3, 4) * 5000)
    p = tmp_path / "g16.png"
    cv2.imwrite(str(p), g)
    out = read_frame_rgb(p)
    assert out.shape == (3, 4, 3) and out.dtype == np.uint8
    np.testing.assert_array_equal(out[..., 0], np.rint(g / 65535 * 255).astype(np.uint8))
    np.testing.assert_array_equal(out[..., 0], out[..., 2])


def test_read_frame_rgb_errors(tmp_path):
    with pytest.raises(FileNotFoundError, match="path"):
        read_frame_rgb(tmp_path / "missing.png")
    p = tmp_path / "bad.png"
    p.write_bytes(b"not an image at all")
    with pytest.raises(ValueError, match="path: could not read"):
        read_frame_rgb(p)


def test_constant_memory(clip30_long):
    # 300 frames of 30 KB each: holding them would take 9 MB; streaming keeps a few frames.
    import tracemalloc

    r = VideoReader(clip30_long, rate=30.0)
    tracemalloc.start()
    try:
        n = 0
        for k, t, f in r:
            n += 1
        _, peak = tracemalloc.get_traced_memory()
    finally:
        tracemalloc.stop()
    frame_bytes = H * W * 3
    assert n == 300
    print(f"VideoReader over 300 frames: traced peak {peak / 1024:.0f} KiB ({peak / frame_bytes:.1f} frames)")
    assert peak < 20 * frame_bytes
