"""Frame/audio pairing: hop bounds, clicks at known times, short/long audio policy, PyAV."""
from __future__ import annotations

import fractions
import math
import sys
import warnings

import numpy as np
import pytest
import torch

from avsm_torch.io import AudioHopper, VideoReader, hop_bounds, read_container_audio
from test_io_video import H, W, coded_frame, decode_index, write_coded_video


def truth_bounds(k: int, fs: int, rate: int):
    """round-half-up(k·fs/rate) in integer arithmetic."""
    return (2 * k * fs + rate) // (2 * rate), (2 * (k + 1) * fs + rate) // (2 * rate)


@pytest.mark.parametrize("fs,rate", [(44100, 10), (48000, 10), (48000, 30), (48000, 7), (44100, 29), (16000, 3)])
def test_hop_bounds_exact_and_contiguous(fs, rate):
    k = np.arange(0, 5000)
    b = np.array([hop_bounds(int(i), fs, rate) for i in k])
    assert b[0, 0] == 0
    np.testing.assert_array_equal(b[1:, 0], b[:-1, 1])  # contiguous, no gap, no overlap
    lengths = b[:, 1] - b[:, 0]
    assert set(lengths) <= {math.floor(fs / rate), math.ceil(fs / rate)}
    # no drift: after K frames exactly round(K fs / rate) samples are consumed
    assert b[-1, 1] == truth_bounds(len(k) - 1, fs, rate)[1]
    for i in (1, 2, 3, 17, 999, 4999):
        assert hop_bounds(i, fs, rate) == truth_bounds(i, fs, rate)


def test_hop_bounds_round_half_up_on_ties():
    # 44100 / 8 = 5512.5 per hop: every odd frame boundary is a tie
    for k in range(10):
        assert hop_bounds(k, 44100, 8) == truth_bounds(k, 44100, 8)
    assert hop_bounds(1, 44100, 8) == (5513, 11025)


def test_hop_bounds_is_the_shared_definition():
    from avsm_torch.audio.ambix import frame_bounds

    assert hop_bounds is frame_bounds  # one implementation, two public names
    for fs, rate in ((48000, 29.97002997002997), (44100, 10.0), (48000, 7)):
        assert [hop_bounds(k, fs, rate) for k in range(50)] == [tuple(frame_bounds(k, fs, rate)) for k in range(50)]


@pytest.mark.parametrize("fs", [44100, 48000])
def test_hop_length_at_rate_10(fs):
    hop = AudioHopper(torch.zeros(4, 3 * fs), fs, 10.0)
    assert len(hop) == 30
    assert hop.bounds(0) == (0, fs // 10) and hop.bounds(29) == (29 * fs // 10, 3 * fs)
    assert hop.hop(5).shape == (4, fs // 10)


def click_signal(fs: int, seconds: float, t_click: float, channels: int = 4) -> torch.Tensor:
    x = torch.zeros(channels, int(round(seconds * fs)))
    x[:, int(round(t_click * fs))] = 1.0
    return x


@pytest.mark.parametrize(
    "fps,fs,start,t_click,k_want,frame_want",
    [
        (10.0, 44100, 0.0, 1.234, 12, 12),  # 10 fps video, 44.1 kHz: hop 4410
        (30.0, 48000, 0.0, 1.234, 12, 36),  # 30 fps video, 48 kHz, analysed at 10 frames/s
        (30.0, 48000, 0.55, 1.234, 6, 34),  # t_6 = 1.15 s -> source frame floor(34.5)
        (30.0, 48000, 0.0, 0.0999, 0, 0),  # just before a hop boundary
        (30.0, 48000, 0.0, 0.1, 1, 3),  # exactly on it: belongs to the next hop
    ],
)
def test_click_lands_in_the_right_frame(tmp_path, fps, fs, start, t_click, k_want, frame_want):
    video = write_coded_video(tmp_path / "v.mp4", int(2 * fps), fps)
    reader = VideoReader(video, rate=10.0, start=start)
    hopper = AudioHopper.for_video(click_signal(fs, 2.0, t_click), fs, reader)
    hits = []
    for k, t, frame in reader:
        seg = hopper.hop(k)
        assert seg.shape == (4, fs // 10)
        if seg.abs().max() > 0:
            hits.append((k, decode_index(frame)))
    assert hits == [(k_want, frame_want)]
    # the hop of frame k starts at t_k: the click time minus the hop start is within one hop
    a, b = hopper.bounds(k_want)
    assert a / fs <= t_click + 0.5 / fs < b / fs
    assert a == round((start + k_want / 10.0) * fs)
    print(f"fps {fps:g}, fs {fs}, start {start}: click {t_click} s -> analysis frame {k_want}, source frame {frame_want}")


def _no_warnings(fn):
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        return fn()


def test_matched_lengths_no_warning():
    fs = 48000
    h = _no_warnings(lambda: AudioHopper(torch.ones(2, 2 * fs), fs, 10.0, n_frames=20, end=2.0))
    assert len(h) == 20 and torch.equal(h.hop(19), torch.ones(2, 4800))
    assert h.missing_s == 0.0 and h.ignored_s == 0.0


def test_video_end_inside_last_frame_pads_silently():
    # 61 frames at 30 fps = 2.0333 s, audio of the same length: 21 analysis frames, the last
    # one's hop runs 0.0667 s past both ends; that part is silence, with no warning.
    fs = 48000
    n = round(61 / 30 * fs)
    h = _no_warnings(lambda: AudioHopper(torch.ones(1, n), fs, 10.0, n_frames=21, end=61 / 30))
    last = h.hop(20)
    assert last.shape == (1, 4800)
    assert torch.equal(last[0, : n - 96000], torch.ones(n - 96000))
    assert torch.count_nonzero(last[0, n - 96000 :]) == 0


def test_short_audio_pads_with_silence_and_warns_once():
    fs = 44100
    sig = torch.randn(4, int(1.5 * fs))
    with pytest.warns(RuntimeWarning) as rec:
        h = AudioHopper(sig, fs, 10.0, n_frames=20, end=2.0)
        for seg in h:  # iterating must not warn again
            assert seg.shape == (4, 4410)
    assert len(rec) == 1
    msg = str(rec[0].message)
    assert "0.500 s shorter" in msg and "silence" in msg
    assert h.missing_s == pytest.approx(0.5)
    assert torch.equal(h.hop(14), sig[:, 14 * 4410 : 15 * 4410])
    for k in range(15, 20):
        assert torch.count_nonzero(h.hop(k)) == 0
    assert h.hop(19).dtype == sig.dtype


def test_short_audio_partial_hop():
    fs = 1000
    sig = torch.arange(1, 1251, dtype=torch.float64).reshape(1, -1)  # 1.25 s
    with pytest.warns(RuntimeWarning, match="0.750 s shorter"):
        h = AudioHopper(sig, fs, 10.0, n_frames=20)
    seg = h.hop(12)  # samples 1200..1299: 50 real, 50 zeros
    assert torch.equal(seg[0, :50], sig[0, 1200:]) and torch.count_nonzero(seg[0, 50:]) == 0


def test_long_audio_stops_at_video_end_with_warning():
    fs = 48000
    sig = torch.randn(2, 3 * fs)
    with pytest.warns(RuntimeWarning) as rec:
        h = AudioHopper(sig, fs, 10.0, n_frames=20, end=2.0)
    assert len(rec) == 1
    assert "1.000 s longer" in str(rec[0].message) and "ignored" in str(rec[0].message)
    assert len(h) == 20 and len(list(h)) == 20
    assert torch.equal(h.hop(19), sig[:, 19 * 4800 : 20 * 4800])
    with pytest.raises(IndexError, match="k: frame index 20"):
        h.hop(20)


def test_start_offset_and_audio_defined_length():
    fs = 8000
    sig = torch.arange(10 * fs, dtype=torch.float32).reshape(1, -1)
    h = AudioHopper(sig, fs, 10.0, start=2.5)
    assert h.bounds(0) == (20000, 20800)
    assert len(h) == 75  # 7.5 s of audio left after start
    assert torch.equal(h.hop(3), sig[:, 22400:23200])


@pytest.mark.parametrize("n_samples", [1, 4799, 4800, 4801, 6857 * 3 + 1, 48000])
def test_audio_defined_length_counts_hops_that_start_inside(n_samples):
    for fs, rate in ((48000, 10.0), (48000, 7.0)):
        h = AudioHopper(torch.ones(1, n_samples), fs, rate)
        want = sum(1 for k in range(n_samples + 1) if truth_bounds(k, fs, int(rate))[0] < n_samples)
        assert len(h) == want
        last = h.hop(len(h) - 1)
        assert last[0, 0] == 1.0  # the last hop holds at least one real sample


def test_bad_input():
    with pytest.raises(ValueError, match="signal: expected shape"):
        AudioHopper(torch.zeros(100), 1000, 10.0)
    with pytest.raises(TypeError, match="signal: expected a floating-point"):
        AudioHopper(torch.zeros(1, 100, dtype=torch.int16), 1000, 10.0)
    with pytest.raises(TypeError, match="signal"):
        AudioHopper([[0.0]], 1000, 10.0)
    for fs in (0, -48000, float("nan")):
        with pytest.raises(ValueError, match="fs"):
            AudioHopper(torch.zeros(1, 100), fs, 10.0)
    for rate in (0, -1.0, float("inf")):
        with pytest.raises(ValueError, match="rate"):
            AudioHopper(torch.zeros(1, 100), 1000, rate)
    with pytest.raises(ValueError, match="start"):
        AudioHopper(torch.zeros(1, 100), 1000, 10.0, start=-1.0)
    with pytest.raises(ValueError, match="n_frames"):
        AudioHopper(torch.zeros(1, 100), 1000, 10.0, n_frames=0)
    h = AudioHopper(torch.zeros(1, 1000), 1000, 10.0)
    with pytest.raises(IndexError, match="k"):
        h.hop(-1)
    with pytest.raises(TypeError, match="k"):
        h.hop(1.0)


def test_numpy_signal_accepted():
    h = AudioHopper(np.ones((3, 4800), np.float32), 48000, 10.0)
    assert isinstance(h.hop(0), torch.Tensor) and h.hop(0).shape == (3, 4800)


# -- the audio track inside a container (PyAV, optional) ----------------------------------------


def _write_av(path, fps, fs, signal, codec, layout, audio_t0=0.0, n_video=None):
    """Write coded video frames and ``signal`` (C, T) float32 as an audio stream with PyAV."""
    av = pytest.importorskip("av", reason="PyAV (optional 'av' extra) is not installed")
    n_video = int(round(signal.shape[1] / fs * fps)) if n_video is None else n_video
    tb = fractions.Fraction(1, fs)
    with av.open(str(path), "w") as c:
        vs = c.add_stream("mpeg4", rate=int(fps))
        vs.width, vs.height, vs.pix_fmt = W, H, "yuv420p"
        a = c.add_stream(codec, rate=fs)
        a.layout = layout
        for j in range(n_video):
            fr = av.VideoFrame.from_ndarray(coded_frame(j), format="rgb24")
            fr.pts = j
            for pk in vs.encode(fr):
                c.mux(pk)
        packed = codec.startswith("pcm_s16")
        for i in range(0, signal.shape[1], 1024):
            ch = np.ascontiguousarray(signal[:, i : i + 1024])
            if packed:
                data = np.ascontiguousarray(np.rint(ch.T * 32767).astype(np.int16).reshape(1, -1))
                af = av.AudioFrame.from_ndarray(data, format="s16", layout=layout)
            else:
                af = av.AudioFrame.from_ndarray(ch, format="fltp", layout=layout)
            af.sample_rate, af.time_base = fs, tb
            af.pts = i + int(round(audio_t0 * fs))
            for pk in a.encode(af):
                c.mux(pk)
        for pk in vs.encode():
            c.mux(pk)
        for pk in a.encode():
            c.mux(pk)
    return path


def test_mp4_with_aac_audio_click_pairs_with_its_frame(tmp_path):
    fs, t_click = 48000, 1.234
    sig = click_signal(fs, 2.0, t_click).numpy() * 0.9
    path = _write_av(tmp_path / "clip.mp4", 30, fs, sig, "aac", "quad")
    audio, got_fs = read_container_audio(path, expected_fs=48000)
    assert got_fs == fs and audio.dtype == torch.float32 and audio.shape[0] == 4
    peak = int(audio[0].abs().argmax())
    assert abs(peak - round(t_click * fs)) <= 0.001 * fs  # AAC is lossy: within 1 ms
    reader = VideoReader(path, rate=10.0)
    assert reader.fps == pytest.approx(30.0) and reader.frame_count == 60
    hopper = AudioHopper.for_video(audio, fs, reader)
    k_loud = max(range(len(hopper)), key=lambda k: float(hopper.hop(k).abs().max()))
    frames = {k: decode_index(f) for k, _, f in reader}
    assert k_loud == 12 and frames[k_loud] == 36
    print(f"MP4 (mpeg4 + AAC quad): click at {t_click} s decoded at sample {peak} ({(peak / fs - t_click) * 1e3:+.2f} ms), analysis frame {k_loud} = source frame {frames[k_loud]}")


def test_mkv_pcm_exact_and_aligned_to_video(tmp_path):
    fs = 16000
    rng = np.random.default_rng(0)
    sig = (rng.uniform(-0.5, 0.5, size=(2, fs))).astype(np.float32)
    # the audio stream starts 0.5 s after the first video frame
    path = _write_av(tmp_path / "clip.mkv", 10, fs, sig, "pcm_s16le", "stereo", audio_t0=0.5, n_video=15)
    audio, got_fs = read_container_audio(path)
    assert got_fs == fs and audio.shape == (2, fs + fs // 2)
    assert torch.count_nonzero(audio[:, : fs // 2]) == 0
    np.testing.assert_allclose(audio[:, fs // 2 :].numpy(), np.rint(sig * 32767) / 32768, atol=1e-7)


def test_container_errors(tmp_path, monkeypatch):
    pytest.importorskip("av", reason="PyAV (optional 'av' extra) is not installed")
    silent = write_coded_video(tmp_path / "silent.mp4", 5, 10.0)
    with pytest.raises(ValueError, match="no audio stream"):
        read_container_audio(silent)
    with pytest.raises(FileNotFoundError, match="path"):
        read_container_audio(tmp_path / "missing.mp4")
    bad = tmp_path / "bad.mkv"
    bad.write_bytes(b"garbage" * 100)
    with pytest.raises(ValueError, match="path: could not open"):
        read_container_audio(bad)
    path = _write_av(tmp_path / "a.mkv", 10, 8000, np.zeros((1, 8000), np.float32), "pcm_s16le", "mono")
    with pytest.raises(ValueError, match="expected_fs: expected 48000 Hz"):
        read_container_audio(path, expected_fs=48000)
    with pytest.raises(ValueError, match="stream"):
        read_container_audio(path, stream=1)


def test_container_audio_without_pyav_says_how_to_install(tmp_path, monkeypatch):
    monkeypatch.setitem(sys.modules, "av", None)  # makes `import av` fail
    with pytest.raises(ImportError, match=r"pip install 'avsm_torch\[av\]'"):
        read_container_audio(tmp_path / "x.mp4")
