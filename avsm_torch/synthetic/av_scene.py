"""A synthetic audio-visual 360° scene: equirectangular video plus a spatial audio recording.

Used by ``avsm demo`` and by the tests, so that the whole audio-visual path runs without data
files. The scene (positions are fractions of the panorama's width and height, so any size
works; azimuth φ = π − 2π·x, colatitude θ = π·y, AUDIO.md §7):

- a textured **room** unrolled to the panorama: a lamp-lit ceiling, a wall of low-contrast
  panels (periodic in azimuth) and a tiled floor;
- a **loudspeaker** (dark box with a light cone) standing still on the wall at x = 0.25 (90° to
  the left of the front); it **switches on and off** (:data:`SPEAKER_ON`) and is 3 dB quieter than
  the drone, so that the drone stays the loudest source (with two equally loud sources the seed's
  per-frame normalisation lets either win from frame to frame);
- a **silent moving** red ball rolling to the right on the floor band;
- a **sounding moving** yellow drone (dark rim, dark rotor arms: texture inside it, so its motion
  is seen across the object) flying to the left above the horizon, humming all the time.

Audio (:func:`synthesize_mics`) is the recording of a 64-microphone rigid-sphere array
(``ArrayGeometry.preset("visisonics64")``, a = 0.1016 m) of plane waves from the sources'
directions: per analysis frame k (samples ``[round(k·fs/rate), round((k+1)·fs/rate))``,
4410 samples at 44.1 kHz and 10 frames/s) and per DFT bin f in the band (300–6500 Hz)

    X_q(f) = Σ_s g_s S_{s,k}(f) · p(Ω_q, Ω_s(t_k), f),   p(Ω, Ω_s, f) = Σ_n b_n(ka) Σ_m Y_nm(Ω) Y_nm(Ω_s)

with the rigid-sphere mode strength b_n (:func:`avsm_torch.audio.radial.mode_strength`),
orthonormal real SH, k = 2πf/c, S_{s,k} unit-magnitude spectra with random phases (band-limited
white noise, a new draw every frame) and the series truncated at order ⌈ka_max⌉ + 10. Each
frame is the inverse DFT of its spectrum, so the array's response is exact for the frames the
model analyses (the frames are periodic; their joins click, which the analysis never sees). A
source moves by its position at the frame's time t_k = k / rate. The ambiX variant
(:func:`synthesize_ambix`) encodes the same source signals as x_nm(t) = Y_nm^{SN3D}(Ω_s)·s(t).

:func:`make_av_demo` writes the clip (``scene.mp4`` via :class:`avsm_torch.io.VideoWriter`),
``mics64.wav`` (64 channels, soundfile), ``layout.json`` (the array, the format
``ArrayGeometry.from_json`` reads) and optionally ``ambix.wav``, and returns the ground truth.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Dict, Iterator, List, Optional, Sequence, Tuple, Union

import numpy as np
import torch

__all__ = [
    "DEFAULT_SIZE",
    "DEFAULT_SECONDS",
    "RATE",
    "FS",
    "BAND",
    "SPEAKER_ON",
    "SOURCES",
    "AVDemo",
    "object_states",
    "room_background",
    "render_frame",
    "frame_truth",
    "plane_wave_field",
    "source_signals",
    "synthesize_mics",
    "synthesize_ambix",
    "make_av_demo",
]

DEFAULT_SIZE = (256, 512)
DEFAULT_SECONDS = 3.5
RATE = 10.0
FS = 44100
BAND = (300.0, 6500.0)
SPEED_OF_SOUND = 343.0

#: Time intervals [on, off) in seconds during which the loudspeaker sounds.
SPEAKER_ON: Tuple[Tuple[float, float], ...] = ((0.6, 1.6), (2.4, 3.2))
#: Names of the objects; which of them can sound.
SOURCES = ("speaker", "drone")
# Loudness (spectral amplitude) of the sound sources relative to each other (0.7: -3.1 dB).
_GAIN = {"speaker": 0.7, "drone": 1.0}


def _check_size(height: int, width: int) -> Tuple[int, int]:
    for name, v in (("height", height), ("width", width)):
        if isinstance(v, bool) or not isinstance(v, (int, np.integer)):
            raise TypeError(f"{name}: expected an integer number of pixels, got {type(v).__name__}")
        if v < 16:
            raise ValueError(f"{name}: expected at least 16 pixels, got {v}")
    return int(height), int(width)


def _speaker_on(t: float) -> bool:
    return any(a <= t + 1e-9 < b for a, b in SPEAKER_ON)


def object_states(t: float) -> Dict[str, Dict[str, Any]]:
    """Where each object is at time ``t`` (seconds) and whether it sounds.

    Returns:
        name → ``{"x", "y"}`` (centre as fractions of width and height: pixel u = x·W − ½,
        v = y·H − ½), ``"r"`` (radius as a fraction of the height), ``"sounding"``,
        ``"moving"``.
    """
    t = float(t)
    return {
        "speaker": {"x": 0.25, "y": 0.50, "r": 0.085, "sounding": _speaker_on(t), "moving": False},
        # the ball rolls right along the floor band: 0.38 → 0.66 of the width in 3.5 s
        "ball": {"x": 0.38 + 0.08 * t, "y": 0.66, "r": 0.075, "sounding": False, "moving": True},
        # the drone flies left above the horizon, bobbing a little: 0.86 → 0.58 of the width
        "drone": {"x": 0.86 - 0.08 * t, "y": 0.36 + 0.02 * math.sin(2.0 * math.pi * t / 3.5), "r": 0.085,
                  "sounding": True, "moving": True},
    }


def _direction(x: float, y: float) -> Tuple[float, float]:
    """(azimuth, colatitude) of a point at fractions (x, y) of an equirectangular panorama."""
    return (math.pi - 2.0 * math.pi * x) % (2.0 * math.pi), math.pi * y


def _sounding(spectra: Dict[str, np.ndarray], k: int, rate: float) -> Iterator[Tuple[np.ndarray, float, float]]:
    """(spectrum, azimuth, colatitude) of each source that sounds in analysis frame k."""
    states = object_states(k / rate)
    for name in SOURCES:
        s = spectra[name][k]
        if np.any(s):
            az, col = _direction(states[name]["x"], states[name]["y"])
            yield s, az, col


def _smooth_noise(rng: np.random.Generator, h: int, w: int, cell: float) -> np.ndarray:
    import cv2

    gh, gw = max(2, int(math.ceil(h / cell)) + 1), max(2, int(math.ceil(w / cell)) + 1)
    coarse = rng.standard_normal((gh, gw)).astype(np.float32)
    return cv2.resize(coarse, (w, h), interpolation=cv2.INTER_LINEAR).astype(np.float64)


def room_background(height: int, width: int, seed: int = 0) -> np.ndarray:
    """The static room: (H, W, 3) float64 RGB in [0, 1] (texture from ``seed``)."""
    h, w = _check_size(height, width)
    rng = np.random.default_rng(int(seed))
    yy, xx = np.mgrid[0:h, 0:w].astype(np.float64)
    v, u = (yy + 0.5) / h, (xx + 0.5) / w
    img = np.empty((h, w, 3), np.float64)
    ceiling, floor = v < 0.25, v >= 0.78
    wall = ~(ceiling | floor)
    img[ceiling] = (0.58, 0.59, 0.61)
    img[wall] = (0.52, 0.50, 0.47)
    img[floor] = (0.40, 0.37, 0.33)
    img += (np.clip(0.25 - v, 0.0, None) * 0.4)[..., None]
    seam = np.cos(2.0 * math.pi * 8.0 * u) ** 16  # eight wall panels around the room
    img -= (wall * seam * 0.05)[..., None]
    depth = np.clip((v - 0.78) / 0.22, 1e-3, 1.0)
    tiles = (np.floor(u * 32.0) + np.floor(5.0 / (depth + 0.35))) % 2
    img += (floor * (tiles - 0.5) * 0.04)[..., None]
    img += (0.02 * _smooth_noise(rng, h, w, max(2.0, h / 24.0)) + 0.008 * rng.standard_normal((h, w)))[..., None]
    return np.clip(img, 0.0, 1.0)


def _blend(img: np.ndarray, alpha: np.ndarray, rgb: Sequence[float]) -> np.ndarray:
    a = alpha[..., None]
    return img * (1.0 - a) + a * np.asarray(rgb, np.float64)


def render_frame(t: float, background: np.ndarray) -> np.ndarray:
    """The scene at time ``t`` drawn on ``background`` ((H, W, 3) float RGB): (H, W, 3) uint8 RGB."""
    h, w = background.shape[:2]
    yy, xx = np.mgrid[0:h, 0:w].astype(np.float64)
    img = background.copy()
    st = object_states(t)
    # loudspeaker: dark box with a light cone and a small tweeter
    s = st["speaker"]
    cx, cy, r = s["x"] * w - 0.5, s["y"] * h - 0.5, s["r"] * h
    box = np.clip(np.minimum(0.75 * r + 0.5 - np.abs(xx - cx), 1.15 * r + 0.5 - np.abs(yy - cy)), 0.0, 1.0)
    img = _blend(img, box, (0.30, 0.28, 0.27))
    img = _blend(img, np.clip(0.5 * r + 0.5 - np.hypot(xx - cx, yy - (cy + 0.35 * r)), 0.0, 1.0), (0.58, 0.56, 0.53))
    img = _blend(img, np.clip(0.18 * r + 0.5 - np.hypot(xx - cx, yy - (cy - 0.65 * r)), 0.0, 1.0), (0.58, 0.56, 0.53))
    # the silent red ball
    b = st["ball"]
    d = np.hypot(xx - (b["x"] * w - 0.5), yy - (b["y"] * h - 0.5))
    img = _blend(img, np.clip(b["r"] * h + 0.5 - d, 0.0, 1.0), (0.95, 0.18, 0.14))
    # the humming yellow drone: a bright disk with a dark rim and dark rotor arms (texture
    # inside the object, so its motion is seen across it and not only at its outline)
    dr = st["drone"]
    cx, cy, rr = dr["x"] * w - 0.5, dr["y"] * h - 0.5, dr["r"] * h
    d = np.hypot(xx - cx, yy - cy)
    img = _blend(img, np.clip(rr + 0.5 - d, 0.0, 1.0), (0.10, 0.09, 0.08))
    inner = np.clip(0.82 * rr + 0.5 - d, 0.0, 1.0)
    img = _blend(img, inner, (0.98, 0.86, 0.12))
    arm = np.maximum(0.0, 1.0 - np.minimum(np.abs((xx - cx) - (yy - cy)), np.abs((xx - cx) + (yy - cy))) / max(1.0, 0.14 * rr))
    img = _blend(img, inner * np.clip(arm * 2.0, 0.0, 1.0), (0.10, 0.09, 0.08))
    return np.rint(np.clip(img, 0.0, 1.0) * 255.0).astype(np.uint8)


def frame_truth(k: int, rate: float, height: int, width: int) -> Dict[str, Any]:
    """Ground truth of analysis frame ``k``: time and, per object, pixel centre, direction, state."""
    t = k / float(rate)
    out: Dict[str, Any] = {"frame": int(k), "time": t, "objects": {}}
    for name, s in object_states(t).items():
        az, col = _direction(s["x"], s["y"])
        out["objects"][name] = {
            "u": s["x"] * width - 0.5,
            "v": s["y"] * height - 0.5,
            "radius_px": s["r"] * height,
            "azimuth_rad": az,
            "colatitude_rad": col,
            "sounding": bool(s["sounding"]),
            "moving": bool(s["moving"]),
        }
    return out


def _frame_lengths(n_frames: int, fs: float, rate: float) -> List[Tuple[int, int]]:
    from ..io.pairing import hop_bounds

    return [hop_bounds(k, fs, rate) for k in range(n_frames)]


class _PlaneWaveResponse:
    """Capsule SH matrix and mode strengths of one array and frequency grid, built once."""

    def __init__(self, geometry, freqs_hz: np.ndarray, order: Optional[int] = None) -> None:
        from ..audio.radial import mode_strength, wavenumber_radius
        from ..audio.sh import real_sh

        f = np.asarray(freqs_hz, dtype=np.float64).reshape(-1)
        kr = wavenumber_radius(f, geometry.radius, SPEED_OF_SOUND)
        self.order = int(math.ceil(float(kr.max()))) + 10 if order is None else int(order)
        self.b = mode_strength(self.order, kr, geometry.sphere).numpy()  # (N+1, K), with 4π
        self.y_mic = real_sh(self.order, geometry.azimuth.double(), geometry.colatitude.double(), "orthonormal").numpy()
        self.degree = np.array([math.isqrt(i) for i in range((self.order + 1) ** 2)])

    def __call__(self, azimuth: float, colatitude: float) -> np.ndarray:
        from ..audio.sh import real_sh

        y_src = real_sh(self.order, torch.tensor(float(azimuth), dtype=torch.float64),
                        torch.tensor(float(colatitude), dtype=torch.float64), "orthonormal").numpy()
        # inner sum over m per degree n: c_qn = Σ_m Y_nm(Ω_q) Y_nm(Ω_s); then Σ_n c_qn b_n(ka)
        c = np.zeros((self.y_mic.shape[0], self.order + 1), np.float64)
        np.add.at(c.T, self.degree, (self.y_mic * y_src[None, :]).T)
        return c @ self.b  # (M, K)


def plane_wave_field(geometry, azimuth: float, colatitude: float, freqs_hz: np.ndarray,
                     order: Optional[int] = None) -> np.ndarray:
    """Pressure on the array's capsules of a unit plane wave from (azimuth, colatitude).

    ``p(Ω_q, f) = Σ_n b_n(ka) Σ_m Y_nm(Ω_q) Y_nm(Ω_s)`` (orthonormal real SH, b_n with its 4π,
    AUDIO.md §5), the series truncated at ``order`` (default ⌈k_max·a⌉ + 10).

    Args:
        geometry: an :class:`~avsm_torch.audio.ArrayGeometry` (rigid or open sphere).
        azimuth, colatitude: the direction the wave arrives from, radians.
        freqs_hz: (K,) frequencies, all > 0.
        order: truncation order of the series.

    Returns:
        (M, K) complex128 numpy array.
    """
    return _PlaneWaveResponse(geometry, freqs_hz, order)(azimuth, colatitude)


def source_signals(n_frames: int, rate: float = RATE, fs: float = FS, band: Tuple[float, float] = BAND,
                   seed: int = 0) -> Dict[str, List[np.ndarray]]:
    """Per source, the rfft spectrum of each frame (complex, zeros off the band and when silent).

    The spectra have unit magnitude on the band's bins times the source's gain, random phases
    (``seed``), and are zero while the source is silent.
    """
    rng = np.random.default_rng(int(seed) + 1000)
    out: Dict[str, List[np.ndarray]] = {name: [] for name in SOURCES}
    for k, (a, b) in enumerate(_frame_lengths(n_frames, fs, rate)):
        n = b - a
        freqs = np.fft.rfftfreq(n, 1.0 / fs)
        in_band = (freqs >= band[0]) & (freqs <= band[1]) & (np.arange(freqs.size) < (n + 1) // 2)
        states = object_states(k / rate)
        for name in SOURCES:
            spec = np.zeros(freqs.size, np.complex128)
            phase = rng.uniform(0.0, 2.0 * math.pi, int(in_band.sum()))  # drawn every frame, even when silent
            if states[name]["sounding"]:
                spec[in_band] = _GAIN[name] * np.exp(1j * phase)
            out[name].append(spec)
    return out


def synthesize_mics(n_frames: int, geometry=None, rate: float = RATE, fs: float = FS,
                    band: Tuple[float, float] = BAND, seed: int = 0) -> np.ndarray:
    """The array recording of the scene's sources: (M, T) float64, T = round(n_frames·fs/rate).

    Args:
        n_frames: number of analysis frames.
        geometry: the array (default ``ArrayGeometry.preset("visisonics64")``).
        rate, fs, band, seed: frame rate, sample rate, band (Hz) and the phases' seed.
    """
    from ..audio import ArrayGeometry

    geom = ArrayGeometry.preset("visisonics64") if geometry is None else geometry
    spectra = source_signals(n_frames, rate, fs, band, seed)
    bounds = _frame_lengths(n_frames, fs, rate)
    out = np.zeros((geom.num_mics, bounds[-1][1]), np.float64)
    responses: Dict[int, Tuple[np.ndarray, _PlaneWaveResponse]] = {}  # per frame length
    for k, (a, b) in enumerate(bounds):
        n = b - a
        if n not in responses:
            freqs = np.fft.rfftfreq(n, 1.0 / fs)
            nz = np.flatnonzero((freqs >= band[0]) & (freqs <= band[1]) & (np.arange(freqs.size) < (n + 1) // 2))
            responses[n] = (nz, _PlaneWaveResponse(geom, freqs[nz]))
        nz, response = responses[n]
        spec = np.zeros((geom.num_mics, n // 2 + 1), np.complex128)
        for s, az, col in _sounding(spectra, k, rate):
            spec[:, nz] += response(az, col) * s[nz][None, :]
        out[:, a:b] = np.fft.irfft(spec, n=n, axis=1)
    return out


def synthesize_ambix(n_frames: int, order: int = 3, rate: float = RATE, fs: float = FS,
                     band: Tuple[float, float] = BAND, seed: int = 0) -> np.ndarray:
    """ambiX (ACN/SN3D) of the same sources: x_nm(t) = Σ_s Y_nm^{SN3D}(Ω_s(t_k))·s(t); ((N+1)², T)."""
    from ..audio.sh import real_sh

    spectra = source_signals(n_frames, rate, fs, band, seed)
    bounds = _frame_lengths(n_frames, fs, rate)
    out = np.zeros(((order + 1) ** 2, bounds[-1][1]), np.float64)
    for k, (a, b) in enumerate(bounds):
        for s, az, col in _sounding(spectra, k, rate):
            y = real_sh(order, torch.tensor(az, dtype=torch.float64), torch.tensor(col, dtype=torch.float64), "sn3d").numpy()
            out[:, a:b] += y[:, None] * np.fft.irfft(s, n=b - a)[None, :]
    return out


@dataclass
class AVDemo:
    """What :func:`make_av_demo` wrote, and the ground truth of every analysis frame."""

    video: Path
    mics: Optional[Path]
    layout: Optional[Path]
    ambix: Optional[Path]
    size: Tuple[int, int]
    rate: float
    fs: int
    n_frames: int
    truth: List[Dict[str, Any]] = field(default_factory=list)

    def sounding_frames(self, name: str) -> List[int]:
        """Frames in which source ``name`` sounds."""
        return [t["frame"] for t in self.truth if t["objects"][name]["sounding"]]


def _write_wav(path: Path, x: np.ndarray, fs: int) -> Path:
    """(C, T) float signal → 16-bit PCM WAV, peak-normalised to 0.5 (written atomically)."""
    import soundfile as sf

    from ..io.writers import temporary_path

    peak = float(np.abs(x).max())
    y = (x / peak * 0.5) if peak > 0 else x
    tmp = temporary_path(path)
    try:
        sf.write(str(tmp), np.ascontiguousarray(y.T, dtype=np.float32), int(fs), subtype="PCM_16", format="WAV")
        tmp.replace(path)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise
    return path


def make_av_demo(
    out_dir: Union[str, Path],
    height: int = DEFAULT_SIZE[0],
    width: int = DEFAULT_SIZE[1],
    seconds: float = DEFAULT_SECONDS,
    rate: float = RATE,
    fs: int = FS,
    seed: int = 0,
    mics: bool = True,
    ambix_order: Optional[int] = None,
) -> AVDemo:
    """Write the audio-visual demo clip into ``out_dir`` and return its ground truth.

    Args:
        out_dir: folder (created if needed).
        height, width: panorama size (>= 16 each; 2:1 for an equirectangular image).
        seconds: clip length; ``round(seconds·rate)`` frames.
        rate: frame rate of the video (= the analysis rate of ``avsm run``'s default 10).
        fs: audio sample rate.
        seed: background texture and source phases.
        mics: write ``mics64.wav`` (visisonics64 recording) and ``layout.json``.
        ambix_order: also write ``ambix.wav`` of this order (None: no ambiX file).

    Returns:
        :class:`AVDemo` (paths, size, rate, fs, frame count, per-frame truth from
        :func:`frame_truth`).
    """
    from ..audio import ArrayGeometry
    from ..io.writers import VideoWriter, save_json_atomic

    h, w = _check_size(height, width)
    if not (isinstance(seconds, (int, float)) and math.isfinite(seconds) and seconds > 0):
        raise ValueError(f"seconds: expected a positive duration, got {seconds!r}")
    if not (isinstance(rate, (int, float)) and math.isfinite(rate) and rate > 0):
        raise ValueError(f"rate: expected a positive frame rate, got {rate!r}")
    if ambix_order is not None and not (isinstance(ambix_order, int) and 1 <= ambix_order <= 7):
        raise ValueError(f"ambix_order: expected an order in 1..7 or None, got {ambix_order!r}")
    n = max(1, int(round(seconds * rate)))
    d = Path(out_dir)
    d.mkdir(parents=True, exist_ok=True)
    bg = room_background(h, w, seed)
    video = d / "scene.mp4"
    with VideoWriter(video, float(rate), (h, w)) as vw:
        for k in range(n):
            vw.write(render_frame(k / rate, bg))
    mic_path = layout_path = ambix_path = None
    if mics:
        geom = ArrayGeometry.preset("visisonics64")
        mic_path = _write_wav(d / "mics64.wav", synthesize_mics(n, geom, rate, fs, BAND, seed), fs)
        layout = geom.to_dict()
        layout["note"] = "visisonics64 stand-in layout (avsm_torch.audio.ArrayGeometry.preset); extra keys are ignored"
        layout_path = save_json_atomic(d / "layout.json", layout, indent=1)
    if ambix_order is not None:
        ambix_path = _write_wav(d / "ambix.wav", synthesize_ambix(n, ambix_order, rate, fs, BAND, seed), fs)
    truth = [frame_truth(k, rate, h, w) for k in range(n)]
    return AVDemo(video, mic_path, layout_path, ambix_path, (h, w), float(rate), int(fs), n, truth)
