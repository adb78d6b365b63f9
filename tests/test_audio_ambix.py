"""ambiX / multichannel file reading (soundfile) and video-aligned framing."""
from __future__ import annotations

import math
from fractions import Fraction

import numpy as np
import pytest
import soundfile as sf
import torch

from avsm_torch.audio import (
    AudioBeamformer,
    angular_distance,
    frame_bounds,
    frames,
    num_frames,
    peak_direction,
    read_ambix,
    read_multichannel,
    stack_frames,
)
from test_audio_beamformer import FS, T, ambix_plane_waves, band_spectrum


def _write(path, x: np.ndarray, fs: int, subtype=None):
    sf.write(str(path), x.T, fs, subtype=subtype)


def test_read_ambix_wav_and_flac(tmp_path):
    rng = np.random.default_rng(0)
    x = (0.3 * rng.standard_normal((9, 2000))).clip(-0.99, 0.99).astype(np.float32)
    _write(tmp_path / "a.wav", x, 48000, "FLOAT")
    y, fs = read_ambix(tmp_path / "a.wav", expected_fs=48000)
    assert fs == 48000 and y.dtype == torch.float32 and y.shape == (9, 2000)
    assert torch.equal(y, torch.from_numpy(x))
    # FLAC carries at most 8 channels: first order fits
    _write(tmp_path / "a.flac", x[:4], 44100, "PCM_24")
    y, fs = read_ambix(str(tmp_path / "a.flac"))
    assert fs == 44100 and y.shape == (4, 2000) and float((y - torch.from_numpy(x[:4])).abs().max()) < 2 ** -22
    _write(tmp_path / "mics.wav", np.tile(x, (4, 1))[:32], 44100, "PCM_24")  # a 32-capsule recording
    m, fs = read_multichannel(tmp_path / "mics.wav", expected_fs=44100)
    assert m.shape == (32, 2000)


def test_fuma_first_order_is_converted(tmp_path):
    rng = np.random.default_rng(1)
    az, col = math.radians(130.0), math.radians(60.0)
    amb = ambix_plane_waves(1, [(az, col, band_spectrum(rng))]).astype(np.float32)  # W Y Z X, SN3D
    w, y, z, xx = amb
    fuma = np.stack([w / math.sqrt(2), xx, y, z]) * 0.2  # W X Y Z, W at -3 dB
    _write(tmp_path / "fuma.wav", fuma, FS, "FLOAT")
    got, _ = read_ambix(tmp_path / "fuma.wav", expected_fs=FS, normalization="fuma")
    torch.testing.assert_close(got, torch.from_numpy(amb * 0.2), rtol=0, atol=1e-6)
    bf = AudioBeamformer(1, FS)
    a, c = peak_direction(bf(got[None]), bf.azimuths, bf.colatitudes)
    assert math.degrees(float(angular_distance(a, c, az, col))) < 0.5


def test_read_errors(tmp_path):
    x = np.zeros((4, 500), np.float32)
    _write(tmp_path / "foa.wav", x, 48000, "FLOAT")
    with pytest.raises(ValueError, match=r"path: sample rate .* is 48000 Hz, expected 44100 Hz"):
        read_ambix(tmp_path / "foa.wav", expected_fs=44100)
    _write(tmp_path / "six.wav", np.zeros((6, 100), np.float32), 48000, "FLOAT")
    with pytest.raises(ValueError, match="6 channels.*head-locked"):
        read_ambix(tmp_path / "six.wav")
    _write(tmp_path / "five.wav", np.zeros((5, 100), np.float32), 48000, "FLOAT")
    with pytest.raises(ValueError, match=r"\(N\+1\)\^2"):
        read_ambix(tmp_path / "five.wav")
    _write(tmp_path / "hoa.wav", np.zeros((9, 100), np.float32), 48000, "FLOAT")
    with pytest.raises(ValueError, match="FuMa conversion is implemented for first order"):
        read_ambix(tmp_path / "hoa.wav", normalization="fuma")
    with pytest.raises(ValueError, match="normalization"):
        read_ambix(tmp_path / "foa.wav", normalization="n3d")
    with pytest.raises(FileNotFoundError, match="path"):
        read_ambix(tmp_path / "missing.wav")
    (tmp_path / "junk.wav").write_bytes(b"RIFF\x00\x00not audio at all")
    with pytest.raises(ValueError, match="path: cannot read audio file"):
        read_multichannel(tmp_path / "junk.wav")


def test_frame_bounds_integer_and_fractional_hops():
    assert [frame_bounds(k, 44100, 10) for k in range(3)] == [(0, 4410), (4410, 8820), (8820, 13230)]
    # 29.97 fps: hop 1471.47 samples, bounds from k, never accumulated
    rate = Fraction(30000, 1001)
    k = 123456
    start, stop = frame_bounds(k, 44100, rate)
    assert start == math.floor(Fraction(k * 44100) / rate + Fraction(1, 2))
    assert stop - start in (1471, 1472)
    assert frame_bounds(k, 44100, 30000 / 1001) == (start, stop)  # the float form is read as 30000/1001
    b = [frame_bounds(i, 48000, rate) for i in range(3000)]
    assert all(b[i][1] == b[i + 1][0] for i in range(len(b) - 1))  # contiguous
    # no drift: after K frames exactly round(K·fs/fps) samples
    assert b[-1][1] == round(3000 * 48000 * 1001 / 30000)
    # ties round half up: 44100/8 = 5512.5
    assert frame_bounds(1, 44100, 8) == (5513, 11025)
    with pytest.raises(ValueError, match="fps"):
        frame_bounds(0, 44100, 0)
    with pytest.raises(ValueError, match="k"):
        frame_bounds(-1, 44100, 10)


def test_frames_iterator_padding_and_reconstruction():
    x = torch.arange(2 * 10000, dtype=torch.float32).reshape(2, 10000)
    fr = list(frames(x, 44100, 10))
    assert num_frames(10000, 44100, 10) == len(fr) == 3
    assert [f.shape[-1] for f in fr] == [4410, 4410, 4410]
    torch.testing.assert_close(torch.cat(fr, -1)[:, :10000], x)
    assert torch.equal(fr[-1][:, 10000 - 8820:], torch.zeros(2, 4410 - (10000 - 8820)))  # zero-padded end
    # fixed frame_len for batching non-integer hops; mono input
    mono = torch.ones(44100)
    fixed = list(frames(mono, 44100, Fraction(30000, 1001), frame_len=1472))
    assert len(fixed) == num_frames(44100, 44100, Fraction(30000, 1001)) == 30
    assert all(f.shape == (1472,) for f in fixed)
    batch = stack_frames(x, 44100, 10, frame_len=4410)
    assert batch.shape == (3, 2, 4410)
    torch.testing.assert_close(batch[1], fr[1])
    with pytest.raises(ValueError, match="frame_len"):
        next(frames(x, 44100, 10, frame_len=0))


def test_file_to_maps_per_video_frame(tmp_path):
    """A 3-frame ambiX recording at 10 fps whose source jumps between frames: framing + beamformer
    find each frame's direction (the frames never mix)."""
    rng = np.random.default_rng(2)
    dirs = [(math.radians(10.0), math.radians(80.0)), (math.radians(140.0), math.radians(45.0)), (math.radians(260.0), math.radians(120.0))]
    sig = np.concatenate([ambix_plane_waves(3, [(a, c, band_spectrum(rng))]) for a, c in dirs], axis=1) * 0.1
    _write(tmp_path / "moving.wav", sig.astype(np.float32), FS, "FLOAT")
    x, fs = read_ambix(tmp_path / "moving.wav", expected_fs=FS)
    batch = stack_frames(x, fs, 10, frame_len=T)
    bf = AudioBeamformer(3, fs)
    a, c = peak_direction(bf(batch), bf.azimuths, bf.colatitudes)
    for i, (az, col) in enumerate(dirs):
        assert math.degrees(float(angular_distance(a[i], c[i], az, col))) < 1.0
