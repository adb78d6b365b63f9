"""``avsm run`` end to end, its pairing of frames and audio, constant memory, and bad input.

- End to end on the generated audio-visual clip (:mod:`avsm_torch.synthetic.av_scene`, 96×192, 16 frames at
  10 frames/s; MP4 + 64-microphone rigid-sphere WAV + layout JSON): every output with the right
  frame count, the fusion invariant AVSM2 = ½(R(VSM) + ASM) on the saved stacks, and the claim
  that matters: while the humming drone sounds, its direction (its centre pixel) lies inside the
  AVSM1 0.75 contour, i.e. the AVSM1 map upsampled to the frame (MATLAB-exact cubic, the map the
  overlay's contour is traced on) exceeds 0.75 at that pixel in >= 90 % of the frames; the
  loudspeaker's switching shows in ASM at its direction; the silent ball never crosses 0.75 in ASM.
- ``--batch 4`` gives the same maps as the default one-frame stream (AVSMStream).
- Pairing: a 30 fps video with a 48 kHz ambiX track (WAV file, and the container's own track
  through PyAV) and a click at a known time; the run command's pairing code puts the click into
  the expected analysis frame's hop at the expected sample, and each analysis frame is the source
  frame whose interval holds its timestamp.
- Memory: 3000 frames through the real path (VideoReader, hop-by-hop audio reading, AVSMStream →
  AVSMNet, overlay/panel encoding, NPY stacks) with resident memory growth < 50 MB. To fit the
  suite's budget the model is a reduced AVSMNet (see ``test_constant_memory_over_3000_frames``).
- Bad input: clear one-line errors and non-zero exit codes, nothing in the output folder that
  looks complete, including after a failure in the middle of a run.

The model runs single-threaded here (steadier on a loaded 2-core CI machine).
"""
from __future__ import annotations

import contextlib
import io
import json
import math
import os
import subprocess
import sys
from fractions import Fraction
from pathlib import Path

import cv2
import numpy as np
import pytest
import soundfile as sf
import torch

from avsm_torch.synthetic.av_scene import SOURCES, make_av_demo, plane_wave_field
from avsm_torch.cli import main
from avsm_torch.pipeline import open_audio, open_video, paired_frames, rss_mb, run_video
from avsm_torch.io import VideoWriter
from avsm_torch.ops.normalization import lin_rescale
from avsm_torch.proto.pyramid import pyramid_sizes
from avsm_torch.models import upsample_to_frame

H, W = 96, 192
SECONDS = 1.6  # 16 frames; the loudspeaker sounds from 0.6 s (frames 6..15)
LEVEL = 0.75


@pytest.fixture(scope="module", autouse=True)
def _one_thread():
    n = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(n)


def _run(argv):
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        rc = main([str(a) for a in argv])
    return rc, out.getvalue(), err.getvalue()


def _frames_in(path: Path) -> int:
    cap = cv2.VideoCapture(str(path))
    n = 0
    while cap.read()[0]:
        n += 1
    cap.release()
    return n


@pytest.fixture(scope="module")
def clip(tmp_path_factory):
    return make_av_demo(tmp_path_factory.mktemp("avclip"), H, W, seconds=SECONDS)


@pytest.fixture(scope="module")
def e2e(clip, tmp_path_factory):
    out = tmp_path_factory.mktemp("run") / "out"
    argv = ["run", clip.video, "--audio", clip.mics, "--audio-format", "mics", "--array", clip.layout,
            "--model", "avsm1", "--out", out, "--save-maps", "--proposals"]
    rc, so, se = _run(argv)
    return out, rc, so, se


def test_av_demo_microphone_field_is_the_scattering_series(clip):
    """The generator's rigid-sphere field equals the addition-theorem form
    Σ_n b_n (2n+1)/(4π) P_n(cos γ) (an independent evaluation of the same series)."""
    from scipy.special import eval_legendre

    from avsm_torch.audio import ArrayGeometry
    from avsm_torch.audio.radial import mode_strength, wavenumber_radius

    geom = ArrayGeometry.preset("visisonics64")
    freqs = np.array([300.0, 1000.0, 4000.0, 6500.0])
    az, col = 1.1, 0.7
    p = plane_wave_field(geom, az, col, freqs)
    u_src = np.array([math.sin(col) * math.cos(az), math.sin(col) * math.sin(az), math.cos(col)])
    cos_g = (geom.positions().numpy() / geom.radius) @ u_src
    n_max = int(math.ceil(wavenumber_radius(freqs, geom.radius).max())) + 10
    b = mode_strength(n_max, wavenumber_radius(freqs, geom.radius), "rigid").numpy()
    ref = sum(b[n][None, :] * ((2 * n + 1) / (4 * math.pi) * eval_legendre(n, cos_g))[:, None] for n in range(n_max + 1))
    assert np.allclose(p, ref, rtol=1e-9, atol=1e-12 * np.abs(ref).max())
    # ambiX variant: while only the drone sounds, x_nm(t) = Y_nm^SN3D(drone)·s(t)
    from avsm_torch.audio import real_sh
    from avsm_torch.synthetic.av_scene import synthesize_ambix

    x = synthesize_ambix(2, order=2)  # frames 0 and 1: the loudspeaker is off
    d = clip.truth[0]["objects"]["drone"]
    y = real_sh(2, torch.tensor(d["azimuth_rad"], dtype=torch.float64), torch.tensor(d["colatitude_rad"], dtype=torch.float64)).numpy()
    hop0 = x[:, :4410]
    assert np.allclose(hop0, y[:, None] * hop0[0:1], atol=1e-12) and np.abs(hop0[0]).max() > 0.01
    # the recording is what the model reads: 64 channels, one 4410-sample hop per frame
    info = sf.info(str(clip.mics))
    assert info.channels == 64 and info.samplerate == 44100 and info.frames == clip.n_frames * 4410


def test_run_writes_every_output(clip, e2e):
    out, rc, so, se = e2e
    assert rc == 0, se
    t = clip.n_frames
    h, w = pyramid_sizes(H, W)[7]
    for name in ("vsm", "asm", "avsm1", "avsm2", "avsm3"):
        a = np.load(out / f"{name}.npy")
        assert a.shape == (t, h, w) and a.dtype == np.float32, (name, a.shape, a.dtype)
        assert np.isfinite(a).all() and a.min() >= 0.0 and a.max() <= 1.0 + 1e-6, name
    # fusion invariant on the saved stacks (audio present in every frame): AVSM2 = ½(R(VSM) + ASM)
    vsm, asm, avsm2 = (torch.from_numpy(np.load(out / f"{n}.npy")) for n in ("vsm", "asm", "avsm2"))
    assert torch.allclose(avsm2, 0.5 * (lin_rescale(vsm) + asm), atol=1e-6)
    lines = (out / "proposals.jsonl").read_text().splitlines()
    assert len(lines) == t
    for k, line in enumerate(lines):
        rec = json.loads(line)
        assert rec["frame"] == k and abs(rec["time"] - k / 10) < 1e-9
        assert len(rec["boxes"]) == len(rec["scores"]) == len(rec["scale"]) == len(rec["wrapped"]) >= 1
        for (x1, y1, x2, y2), wrapped in zip(rec["boxes"], rec["wrapped"]):
            assert 0 <= x1 < x2 <= x1 + W and 0 <= y1 < y2 <= H and (x2 > W) == wrapped
        assert rec["scores"] == sorted(rec["scores"], reverse=True)
    for name, size in (("overlay.mp4", (H, W)), ("panel.mp4", None)):
        assert _frames_in(out / name) == t, name
        cap = cv2.VideoCapture(str(out / name))
        ok, first = cap.read()
        cap.release()
        assert ok and (size is None or first.shape[:2] == size)
    panel = cv2.VideoCapture(str(out / "panel.mp4"))
    ok, pf = panel.read()
    panel.release()
    assert ok and pf.shape[:2] == (3 * H, 3 * W)  # 3×3 tiles (frame + 8 maps) at the frame's size
    png = cv2.imread(str(out / "timeline.png"))
    assert png is not None and png.shape[0] > 100
    s = json.loads((out / "summary.json").read_text())
    assert s["frames"] == t and s["map_shape"] == [h, w]
    assert s["audio"]["format"] == "mics" and s["audio"]["channels"] == 64 and s["audio"]["fs"] == 44100
    assert s["settings"]["rate"] == 10.0 and s["model"]["name"] == "avsm1" and s["warnings"] == []
    assert set(s["timings_s"]) >= {"decode", "audio_read", "model", "proposals", "render", "encode", "total"}
    assert not [p.name for p in out.iterdir() if ".partial" in p.name]
    assert str(out) in so
    print(f"\n[e2e] {t} frames {H}x{W}: {s['frames_per_second']} frames/s, timings {s['timings_s']}")


def _value_at(stack: np.ndarray, k: int, u: float, v: float):
    """(upsampled pixel value, level-8 cell value) of frame k's map at input pixel (u, v): the map
    the overlay's contour is traced on (cubic, pyramid geometry), and the cell whose footprint on
    the frame, (i + ½)/f⁷ ± ½/f⁷, holds the pixel."""
    up = upsample_to_frame(torch.from_numpy(stack[k]), (H, W))
    s = 0.7071**7
    cell = stack[k, int((v + 0.5) * s), int((u + 0.5) * s)]
    return float(up[int(round(v)), int(round(u))]), float(cell)


def test_sounding_source_inside_avsm1_contour(clip, e2e):
    out, rc, _, se = e2e
    assert rc == 0, se
    maps = {n: np.load(out / f"{n}.npy") for n in ("avsm1", "asm")}
    drone_px, drone_cell = [], []
    spk_on, spk_off, ball_asm = [], [], []
    for k, truth in enumerate(clip.truth):
        d = truth["objects"]["drone"]
        assert d["sounding"]  # the drone hums in every frame
        px, cell = _value_at(maps["avsm1"], k, d["u"], d["v"])
        drone_px.append(px)
        drone_cell.append(cell)
        s = truth["objects"]["speaker"]
        (spk_on if s["sounding"] else spk_off).append(_value_at(maps["asm"], k, s["u"], s["v"])[0])
        b = truth["objects"]["ball"]
        ball_asm.append(_value_at(maps["asm"], k, b["u"], b["v"])[0])
    hit_px = float(np.mean(np.array(drone_px) > LEVEL))
    hit_cell = float(np.mean(np.array(drone_cell) > LEVEL))
    print(f"\n[contour] drone inside the AVSM1 {LEVEL} contour: {hit_px:.0%} of {len(drone_px)} frames "
          f"(upsampled pixel; level-8 cell: {hit_cell:.0%}); AVSM1 at the drone "
          + " ".join(f"{x:.2f}" for x in drone_px))
    print(f"[contour] loudspeaker ASM while on {np.mean(spk_on):.3f} ({len(spk_on)} frames), off "
          f"{np.mean(spk_off):.3f} ({len(spk_off)} frames); silent ball ASM max {max(ball_asm):.3f}")
    assert hit_px >= 0.9
    assert len(spk_on) >= 5 and len(spk_off) >= 5
    assert np.mean(spk_on) > 3.0 * np.mean(spk_off)  # switching on shows where the loudspeaker is
    assert max(ball_asm) < LEVEL  # the silent mover is not in the audio map


def test_batched_stream_equals_one_frame_stream(clip, e2e, tmp_path):
    out1, rc, _, se = e2e
    assert rc == 0, se
    out4 = tmp_path / "b4"
    rc, _, se = _run(["run", clip.video, "--audio", clip.mics, "--array", clip.layout, "--out", out4,
                      "--save-maps", "--maps", "avsm1,vsm,motion", "--batch", "4"])
    assert rc == 0, se
    assert sorted(p.name for p in out4.glob("*.npy")) == ["avsm1.npy", "motion.npy", "vsm.npy"]
    for name in ("avsm1", "vsm"):
        a, b = np.load(out1 / f"{name}.npy"), np.load(out4 / f"{name}.npy")
        assert a.shape == b.shape
        assert np.allclose(a, b, atol=2e-5), (name, float(np.abs(a - b).max()))
    s = json.loads((out4 / "summary.json").read_text())
    assert s["settings"]["batch"] == 4 and s["audio"]["format"] == "mics"  # --array implies mics
    print(f"\n[batch] --batch 4 vs AVSMStream: max |d avsm1| = "
          f"{float(np.abs(np.load(out1 / 'avsm1.npy') - np.load(out4 / 'avsm1.npy')).max()):.2e}")


# ----------------------------------------------------------------------------- pairing
FPS, FS, CLICK_S, START = 30, 48000, 1.2345, 0.25


def _coded_video_30fps(path: Path, n: int, audio: np.ndarray = None) -> None:
    """A 30 fps lossless (FFV1) video whose frame j is uniform grey 10 + 4j; with ``audio``
    ((C, T) int16 at 48 kHz) also an audio track in the same container (PyAV)."""
    if audio is None:  # OpenCV alone (no PyAV needed)
        w = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"FFV1"), float(FPS), (64, 32))
        assert w.isOpened()
        for j in range(n):
            w.write(np.full((32, 64, 3), 10 + 4 * j, np.uint8))
        w.release()
        return
    av = pytest.importorskip("av")
    c = av.open(str(path), "w")
    vs = c.add_stream("ffv1", rate=FPS)
    vs.width, vs.height, vs.pix_fmt = 64, 32, "yuv444p"
    st = c.add_stream("pcm_s16le", rate=FS, layout="quad")  # every stream before the first packet
    for j in range(n):
        f = av.VideoFrame.from_ndarray(np.full((32, 64, 3), 10 + 4 * j, np.uint8), format="rgb24")
        f.pts, f.time_base = j, Fraction(1, FPS)
        for p in vs.encode(f):
            c.mux(p)
    for p in vs.encode():
        c.mux(p)
    for i in range(0, audio.shape[1], 1024):
        fr = av.AudioFrame.from_ndarray(np.ascontiguousarray(audio[:, i : i + 1024]), format="s16p", layout="quad")
        fr.sample_rate, fr.pts, fr.time_base = FS, i, Fraction(1, FS)
        for p in st.encode(fr):
            c.mux(p)
    for p in st.encode():
        c.mux(p)
    c.close()


@pytest.mark.parametrize("route", ["wav", "container"])
@pytest.mark.parametrize("rate", [10.0, 7.0])
def test_pairing_30fps_video_48k_ambix(tmp_path, route, rate):
    n_src = 60  # 2 s of video
    click = int(round(CLICK_S * FS))
    sig = np.zeros((4, 2 * FS), np.int16)
    sig[:, click] = (20000, 9000, 5000, 7000)  # first-order ambiX click
    video = tmp_path / ("clip.avi" if route == "wav" else "clip.mkv")
    if route == "wav":
        _coded_video_30fps(video, n_src)
        audio = tmp_path / "foa.wav"
        sf.write(str(audio), sig.T, FS, subtype="PCM_16")
    else:
        _coded_video_30fps(video, n_src, audio=sig)
        audio = None
    notes = []
    reader = open_video(video, rate=rate, start=START)
    ai = open_audio(reader, audio, "ambix", None, warn=notes.append, say=notes.append)
    assert ai is not None and ai.fs == FS and ai.order == 1 and ai.kind == "ambix"
    expect_k = math.floor((CLICK_S - START) * rate)
    offset = round(START * FS)
    seen = []
    total = 0
    for k, t, frame, hop in paired_frames(reader, ai):
        assert abs(t - (START + k / rate)) < 1e-12
        j = int(round((float(frame.mean()) - 10) / 4))
        assert j == math.floor(FPS * t + 1e-9), (k, t, j)  # the source frame showing at t_k
        a = offset + math.floor(k * Fraction(FS) / Fraction(rate) + Fraction(1, 2))
        b = offset + math.floor((k + 1) * Fraction(FS) / Fraction(rate) + Fraction(1, 2))
        assert hop.shape == (4, b - a)
        total += hop.shape[1]
        peak = float(hop.abs().max())
        if peak > 0:
            seen.append((k, int(hop[0].abs().argmax()), hop[:, int(hop[0].abs().argmax())].tolist()))
    assert len(seen) == 1, seen
    k, pos, vals = seen[0]
    a_click = offset + math.floor(k * Fraction(FS) / Fraction(rate) + Fraction(1, 2))
    assert k == expect_k and a_click + pos == click
    assert np.allclose(vals, np.array([20000, 9000, 5000, 7000]) / 32768.0, atol=1e-4)
    # contiguous hops: K frames consume exactly round(K·fs/rate) samples
    assert total == math.floor(reader.n_frames * Fraction(FS) / Fraction(rate) + Fraction(1, 2))
    print(f"\n[pairing] {route}, rate {rate:g}: click at {CLICK_S} s -> analysis frame {k} "
          f"(t = {START + k / rate:.4f} s), sample {pos} of its hop; {reader.n_frames} frames; notes: {notes}")


# ----------------------------------------------------------------------------- memory
def _long_clip(d: Path, n: int, h: int, w: int, fs: int, rate: float = 10.0):
    """n frames of a bright disk circling the panorama and first-order ambiX of a noise source at
    its direction (SN3D on the equator: W = 1, Y = sin φ, Z = 0, X = cos φ)."""
    rng = np.random.default_rng(0)
    base = np.clip(0.45 + 0.05 * rng.standard_normal((h, w)), 0, 1)
    yy, xx = np.mgrid[0:h, 0:w]
    cols = (np.arange(n) * 1.5) % w
    with VideoWriter(d / "long.mp4", rate, (h, w)) as vw:
        for k in range(n):
            dx = np.minimum(np.abs(xx - cols[k]), w - np.abs(xx - cols[k]))
            img = np.repeat(base[..., None], 3, 2)
            img[dx**2 + (yy - h / 2) ** 2 <= (h / 6) ** 2] = (0.95, 0.85, 0.2)
            vw.write(np.rint(img * 255).astype(np.uint8))
    hop = int(fs / rate)
    with sf.SoundFile(str(d / "long_foa.wav"), "w", fs, 4, subtype="PCM_16") as f:
        for k0 in range(0, n, 200):
            ks = np.arange(k0, min(n, k0 + 200))
            az = np.pi - 2 * np.pi * (cols[ks] + 0.5) / w
            y = np.stack([np.ones_like(az), np.sin(az), np.zeros_like(az), np.cos(az)], 1)
            s = 0.2 * rng.standard_normal((len(ks), hop))
            f.write((y[:, :, None] * s[:, None, :]).transpose(0, 2, 1).reshape(-1, 4).astype(np.float32))
    return d / "long.mp4", d / "long_foa.wav"


def test_constant_memory_over_3000_frames(tmp_path):
    """3000 frames (300 s at 10 frames/s) through the whole run path (VideoReader, hop-by-hop WAV
    reading, BatchedAVSMStream → AVSMNet, overlay and panel encoding, five NPY stacks) at 16×32 with
    order-1 ambiX at 16 kHz. To fit the suite's budget: a reduced AVSMNet (channels I, M, A, a
    4-level pyramid collapsing at level 3, a 16×32 audio grid; the full 5-channel, 10-level model
    costs ~60 ms a frame even at 24×48) and ``--batch 4`` (4 frames per model call, the same maps
    as the one-frame AVSMStream, see test_batched_stream_equals_one_frame_stream). With batch 1
    (AVSMStream itself) the same run took 102 s here, growth +1.8 MB."""
    n, h, w, fs = 3000, 16, 32, 16000
    video, wav = _long_clip(tmp_path, n, h, w, fs)
    rss = {}

    def sample(k, t):
        if k in (100, n // 2) or k == n - 1:
            rss[k] = rss_mb()

    overrides = {"channels": ["intensity", "motion", "audio"], "pyramid.levels": 4, "merge.collapse_level": 3,
                 "audio.grid": [16, 32]}
    s = run_video(video, tmp_path / "out", audio=wav, audio_format="ambix", save_maps=True, model_overrides=overrides,
                  batch=4, progress=False, on_frame=sample, say=lambda m: None)
    assert s["frames"] == n
    assert np.load(tmp_path / "out" / "avsm1.npy", mmap_mode="r").shape[0] == n
    assert _frames_in(tmp_path / "out" / "overlay.mp4") == n
    if rss.get(100) is None:
        pytest.skip("resident memory cannot be read on this platform (no psutil, no /proc/self/statm)")
    growth = rss[n - 1] - rss[100]
    print(f"\n[memory] {n} frames {h}x{w}: RSS {rss[100]:.1f} MB at frame 100, {rss[n // 2]:.1f} MB at "
          f"{n // 2}, {rss[n - 1]:.1f} MB at the end: growth {growth:+.1f} MB; summary memory {s['memory']}; "
          f"{s['frames_per_second']:.1f} frames/s")
    assert growth < 50.0


# ----------------------------------------------------------------------------- bad input
def _tiny_video(path: Path, n: int = 4, size=(32, 64)) -> Path:
    rng = np.random.default_rng(1)
    with VideoWriter(path, 10.0, size) as vw:
        for _ in range(n):
            vw.write(rng.integers(0, 255, (*size, 3), dtype=np.uint8))
    return path


@pytest.fixture(scope="module")
def tiny(tmp_path_factory):
    d = tmp_path_factory.mktemp("bad")
    v = _tiny_video(d / "tiny.mp4")
    sf.write(str(d / "six.wav"), np.zeros((4410 * 4, 6), np.float32), 44100)
    sf.write(str(d / "foa.wav"), 0.1 * np.random.default_rng(2).standard_normal((4410 * 4, 4)).astype(np.float32), 44100)
    from avsm_torch.audio import ArrayGeometry

    (d / "em32.json").write_text(json.dumps(ArrayGeometry.preset("em32").to_dict()))
    (d / "notes.mp4").write_text("not a video\n")
    (d / "empty.mp4").write_bytes(b"")
    w = cv2.VideoWriter(str(d / "noframes.mp4"), cv2.VideoWriter_fourcc(*"mp4v"), 10.0, (64, 32))
    w.release()
    return d, v


@pytest.mark.parametrize(
    "case, words",
    [
        ("missing", ["VIDEO: no such file", "nope.mp4"]),
        ("unreadable", ["VIDEO:", "notes.mp4", "could not open"]),
        ("zero_length", ["VIDEO:", "empty.mp4", "zero-length"]),
        ("no_frames", ["VIDEO:", "noframes.mp4", "zero-length"]),
        ("start_beyond_end", ["--start:", "beyond the end", "duration 0.400 s"]),
        ("ambix_channels", ["--audio:", "six.wav", "6 channel", "(N+1)^2", "--audio-format mics --array"]),
        ("layout_mismatch", ["--array:", "32 microphones", "foa.wav", "4 channels"]),
        ("missing_audio", ["--audio: no such file", "gone.wav"]),
    ],
)
def test_bad_input_is_a_clear_error(tiny, tmp_path, case, words):
    d, v = tiny
    out = tmp_path / "o"
    argv = {
        "missing": ["run", d / "nope.mp4"],
        "unreadable": ["run", d / "notes.mp4"],
        "zero_length": ["run", d / "empty.mp4"],
        "no_frames": ["run", d / "noframes.mp4"],
        "start_beyond_end": ["run", v, "--audio", d / "foa.wav", "--start", "99"],
        "ambix_channels": ["run", v, "--audio", d / "six.wav"],
        "layout_mismatch": ["run", v, "--audio", d / "foa.wav", "--audio-format", "mics", "--array", d / "em32.json"],
        "missing_audio": ["run", v, "--audio", d / "gone.wav"],
    }[case] + ["--out", out]
    rc, so, se = _run(argv)
    assert rc == 1, (case, rc, se)
    line = se.strip()
    assert line.startswith("avsm run: error:") and "\n" not in line, se
    for word in words:
        assert word in line, (case, word, line)
    assert not (out / "summary.json").exists() and not (out / "overlay.mp4").exists()
    print(f"\n[bad input] {case}: {line}")


def test_usage_errors_and_no_audio_warning(tiny, tmp_path):
    d, v = tiny
    rc, _, se = _run(["run", v, "--model", "russell2014", "--out", tmp_path / "a"])
    assert rc == 2 and "--model" in se and "avsm1" in se and "image model" in se, se
    rc, _, se = _run(["run", v, "--maps", "vsm,bogus", "--out", tmp_path / "a"])
    assert rc == 2 and "--maps" in se and "bogus" in se, se
    rc, _, se = _run(["run", v, "--batch", "0"])
    assert rc == 2 and "--batch" in se, se
    rc, _, se = _run(["run", v, "--array", "em64", "--audio", d / "foa.wav", "--out", tmp_path / "a"])
    assert rc == 2 and "--array" in se and "em32" in se, se
    # no --audio and no audio track: runs without the audio channel, says so; AVSM1 = VSM
    rc, so, se = _run(["run", v, "--model", "avsm1", "--out", tmp_path / "b", "--save-maps"])
    assert rc == 0, se
    assert "warning" in se and "without the audio channel" in se, se
    s = json.loads((tmp_path / "b" / "summary.json").read_text())
    assert s["audio"] is None and any("audio" in w for w in s["warnings"])
    assert np.array_equal(np.load(tmp_path / "b" / "avsm1.npy"), np.load(tmp_path / "b" / "vsm.npy"))
    assert float(np.abs(np.load(tmp_path / "b" / "asm.npy")).max()) == 0.0


def test_failure_mid_run_leaves_the_folder_as_it_was(tiny, tmp_path):
    d, v = tiny
    out = tmp_path / "o"
    run_video(v, out, audio=d / "foa.wav", progress=False, say=lambda m: None)  # an earlier, complete run
    (out / "notes.txt").write_text("the user's own file")
    before = {p.name: p.read_bytes() for p in out.iterdir()}

    def boom(k, t):
        if k == 1:
            raise RuntimeError("disk full (simulated)")

    with pytest.raises(RuntimeError, match="simulated"):
        run_video(v, out, audio=d / "foa.wav", save_maps=True, proposals=True, progress=False, on_frame=boom,
                  say=lambda m: None)
    assert {p.name: p.read_bytes() for p in out.iterdir()} == before


def test_installed_entry_point(tmp_path):
    exe = Path(sys.executable).parent / ("avsm.exe" if os.name == "nt" else "avsm")
    if not exe.is_file():
        pytest.skip("the 'avsm' console script is not installed (pip install . installs it)")
    r = subprocess.run([str(exe), "run", "missing.mp4", "--out", "o"], capture_output=True, text=True, timeout=300,
                       cwd=tmp_path)
    assert r.returncode == 1 and r.stderr.strip() == "avsm run: error: VIDEO: no such file: 'missing.mp4'", r.stderr
    assert not (tmp_path / "o").exists()
