"""Encoder + SHB beamformer against independent physics, built here with numpy/scipy only:

* analytic plane-wave ambiX encoding (SH from scipy's complex ``sph_harm_y``);
* plane waves on a rigid (or open) sphere by the scattering series of AUDIO.md §5 in its direct
  form b_n = 4π iⁿ [j_n − j_n' h_n/h_n'], truncated at n = 40, summed with the addition theorem
  over Legendre polynomials, and built in the DFT domain so every frame is exactly periodic.

Run with ``pytest -s`` to see the measured figures.
"""
from __future__ import annotations

import math
from typing import List, Sequence, Tuple

import numpy as np
import pytest
import torch
from scipy import special

from avsm_torch.audio import (
    ArrayGeometry,
    AudioBeamformer,
    SphereToImage,
    SphericalArrayEncoder,
    angular_distance,
    band_bins,
    beam_pattern,
    find_peaks,
    peak_direction,
)

FS = 44100
T = 4410
C_SOUND = 343.0


# =========================================================================== physical truth
def unit(az, col) -> np.ndarray:
    az, col = np.asarray(az, float), np.asarray(col, float)
    return np.stack([np.sin(col) * np.cos(az), np.sin(col) * np.sin(az), np.cos(col)], -1)


def band_spectrum(rng, t: int = T, fs: float = FS, band=(300.0, 6500.0), parity=None, level_db: float = 0.0) -> np.ndarray:
    """rfft spectrum (t//2+1,) of one period of band-limited noise: flat magnitude, random phases
    on the bins inside ``band`` (only even/odd bins if ``parity``), mean square 10^(level/10)."""
    k = np.arange(t // 2 + 1)
    f = k * fs / t
    sel = (f >= band[0] - 1e-9) & (f <= band[1] + 1e-9) & (k > 0) & (2 * k < t)
    if parity is not None:
        sel &= k % 2 == parity
    s = np.zeros(t // 2 + 1, complex)
    s[sel] = np.exp(2j * np.pi * rng.random(int(sel.sum())))
    ms = 2 * np.sum(np.abs(s) ** 2) / t ** 2
    return s * math.sqrt(10 ** (level_db / 10) / ms)


def sh_sn3d_scipy(order: int, az, col) -> np.ndarray:
    """Real SN3D SH (ACN, no CS) from scipy's complex orthonormal SH (with CS), AUDIO.md §3."""
    az, col = np.atleast_1d(az).astype(float), np.atleast_1d(col).astype(float)
    out = []
    for n in range(order + 1):
        for m in range(-n, n + 1):
            y = special.sph_harm_y(n, abs(m), col, az)
            v = math.sqrt(2) * (-1) ** m * (y.real if m > 0 else y.imag) if m != 0 else y.real
            out.append(v * math.sqrt(4 * math.pi / (2 * n + 1)))
    return np.stack(out, -1)


def ambix_plane_waves(order: int, sources: Sequence[Tuple[float, float, np.ndarray]], t: int = T) -> np.ndarray:
    """Ideal ambiX (ACN/SN3D) signals (C, t) of plane waves [(az, col, spectrum), ...]."""
    x = np.zeros(((order + 1) ** 2, t // 2 + 1), complex)
    for az, col, s in sources:
        x += sh_sn3d_scipy(order, az, col)[0][:, None] * s[None]
    return np.fft.irfft(x, n=t, axis=-1)


def bn_direct(n_max: int, ka: np.ndarray, sphere: str) -> np.ndarray:
    n = np.arange(n_max + 1)[:, None]
    x = ka[None]
    j = special.spherical_jn(n, x)
    if sphere == "open":
        return 4 * np.pi * (1j ** n) * j
    jd = special.spherical_jn(n, x, derivative=True)
    h = j - 1j * special.spherical_yn(n, x)
    hd = jd - 1j * special.spherical_yn(n, x, derivative=True)
    return 4 * np.pi * (1j ** n) * (j - jd * h / hd)


def sphere_mics(geom: ArrayGeometry, sources, t: int = T, fs: float = FS, n_max: int = 40, sphere=None) -> np.ndarray:
    """Capsule signals (M, t): p(Ω_q, k) = Σ_n b_n(ka) (2n+1)/(4π) P_n(cos γ_q) times each source spectrum."""
    um = unit(geom.azimuth.numpy(), geom.colatitude.numpy())
    k = np.arange(t // 2 + 1)
    ka = 2 * np.pi * (k * fs / t) * geom.radius / C_SOUND
    x = np.zeros((len(um), t // 2 + 1), complex)
    w = (2 * np.arange(n_max + 1) + 1) / (4 * np.pi)
    for az, col, s in sources:
        nz = np.nonzero(s)[0]
        nz = nz[nz > 0]
        b = bn_direct(n_max, ka[nz], sphere or geom.sphere)
        cg = um @ unit(az, col)
        legendre = np.stack([special.eval_legendre(n, cg) for n in range(n_max + 1)], 0)
        x[:, nz] += np.einsum("nk,n,nm->mk", b, w, legendre) * s[nz][None]
    return np.fft.irfft(x, n=t, axis=-1)


def random_directions(n: int, seed: int) -> List[Tuple[float, float]]:
    u = np.random.default_rng(seed).standard_normal((n, 3))
    u /= np.linalg.norm(u, axis=1, keepdims=True)
    return [(float(np.arctan2(a[1], a[0]) % (2 * np.pi)), float(np.arccos(a[2]))) for a in u]


def direction_at(az1: float, col1: float, sep_deg: float, bearing: float) -> Tuple[float, float]:
    """The direction ``sep_deg`` away from (az1, col1) along the great circle of the given bearing."""
    u1 = unit(az1, col1)
    e_az = np.array([-math.sin(az1), math.cos(az1), 0.0])
    e_col = np.array([math.cos(col1) * math.cos(az1), math.cos(col1) * math.sin(az1), -math.sin(col1)])
    t = math.cos(bearing) * e_az + math.sin(bearing) * e_col
    s = math.radians(sep_deg)
    u2 = math.cos(s) * u1 + math.sin(s) * t
    return math.atan2(u2[1], u2[0]) % (2 * math.pi), math.acos(max(-1.0, min(1.0, u2[2])))


# Test directions: the shared-case direction, one close to the zenith, one at the back, and
# seeded uniformly random ones. Fixed once; the same set for every path.
DIRECTIONS = [(math.radians(40.0), math.radians(70.0)), (math.radians(333.0), math.radians(5.0)),
              (math.radians(180.0), math.radians(100.0))] + random_directions(5, seed=2024)


def errors_deg(power: torch.Tensor, bf: AudioBeamformer, dirs) -> Tuple[np.ndarray, np.ndarray]:
    ta = torch.tensor([d[0] for d in dirs], dtype=torch.float64)
    tc = torch.tensor([d[1] for d in dirs], dtype=torch.float64)
    a0, c0 = peak_direction(power, bf.azimuths, bf.colatitudes, refine=False)
    a1, c1 = peak_direction(power, bf.azimuths, bf.colatitudes, refine=True)
    return np.degrees(angular_distance(a0, c0, ta, tc).numpy()), np.degrees(angular_distance(a1, c1, ta, tc).numpy())


def _fmt(v) -> str:
    return "[" + " ".join(f"{x:5.2f}" for x in v) + "]"


# =========================================================================== single source
@pytest.mark.parametrize("order", [1, 3, 7])
def test_single_source_ambisonic_orders(order):
    rng = np.random.default_rng(order)
    x = np.stack([ambix_plane_waves(order, [(a, c, band_spectrum(rng))]) for a, c in DIRECTIONS])
    bf = AudioBeamformer(order, FS)
    p = bf(torch.tensor(x, dtype=torch.float32))
    grid, refined = errors_deg(p, bf, DIRECTIONS)
    peak_db = 10 * torch.log10(p.amax(dim=(1, 2, 3))).numpy()
    print(f"\n[single ideal N={order}] grid err deg {_fmt(grid)}  refined {_fmt(refined)}  peak dB {_fmt(peak_db)}")
    assert grid.max() <= 2.0
    assert refined.max() <= 1.0
    assert np.all(peak_db <= 0.01) and np.all(peak_db > -0.2)  # unit gain: ≈ σ² = 0 dB


ARRAYS = {"em32": 4, "visisonics64": 7}


def _array_maps(name: str, band, dirs, seed: int):
    geom = ArrayGeometry.preset(name)
    order = ARRAYS[name]
    rng = np.random.default_rng(seed)
    x = np.stack([sphere_mics(geom, [(a, c, band_spectrum(rng, band=band))]) for a, c in dirs])
    enc = SphericalArrayEncoder(geom, order, FS, band=band)
    bf = AudioBeamformer(order, FS, band=band)
    return bf(enc(torch.tensor(x, dtype=torch.float32))), bf


def predicted_pwd_peak_db(geom: ArrayGeometry, order: int, band, cap_db: float = 20.0) -> float:
    """Look-direction level of PWD for a flat-spectrum unit plane wave, ignoring aliasing:
    mean over the band bins of |Σ_n (2n+1)/(N+1)² d_n b_n|², with b_n from the direct formula and
    the soft-limit regulariser d_n = (2A/π) atan(π/(2A|b_n|)) / (b_n/|b_n|) (AUDIO.md §5)."""
    k = np.arange(T // 2 + 1)
    f = k * FS / T
    sel = (f >= band[0] - 1e-9) & (f <= band[1] + 1e-9)
    b = bn_direct(order, 2 * np.pi * f[sel] * geom.radius / C_SOUND, geom.sphere)
    amp = 10 ** (cap_db / 20)
    d = (2 * amp / np.pi) * np.arctan(np.pi / (2 * amp * np.abs(b))) * np.abs(b) / b
    n = np.arange(order + 1)[:, None]
    g = ((2 * n + 1) / (order + 1) ** 2 * d * b).sum(0)
    return 10 * math.log10(float(np.mean(np.abs(g) ** 2)))


@pytest.mark.parametrize("name", ["em32", "visisonics64"])
def test_single_source_rigid_arrays_below_aliasing(name):
    """Rigid-sphere scattering series → encoder → beamformer, band 300 Hz .. 0.95·f_alias
    (f_alias = N c / (2π a): 5.2 kHz em32, 3.76 kHz 8-inch sphere at N = 7, AUDIO.md §5).
    The peak level is below 0 dB because the regularised radial filter removes the high orders at
    low frequency (fewer orders, less gain towards the look direction); it must match the level
    predicted from b_n and the regulariser alone."""
    geom = ArrayGeometry.preset(name)
    order = ARRAYS[name]
    f_alias = order * C_SOUND / (2 * math.pi * geom.radius)
    band = (300.0, round(0.95 * f_alias, -1))
    p, bf = _array_maps(name, band, DIRECTIONS, seed=10)
    grid, refined = errors_deg(p, bf, DIRECTIONS)
    levels = np.array([pk[0][2] for pk in find_peaks(p, bf.azimuths, bf.colatitudes, num_peaks=1)])
    expected = predicted_pwd_peak_db(geom, order, band)
    print(f"\n[single {name} N={order} band {band[0]:.0f}-{band[1]:.0f} Hz] grid err deg {_fmt(grid)}  "
          f"refined {_fmt(refined)}  peak dB {_fmt(levels)} (predicted {expected:.2f})")
    assert grid.max() <= 2.0
    assert refined.max() <= 1.0
    assert np.abs(levels - expected).max() <= 0.25


@pytest.mark.parametrize("name", ["em32", "visisonics64"])
def test_single_source_rigid_arrays_seed_band(name):
    """Same over the seed's full 300-6500 Hz band. Above f_alias spatial aliasing moves the map's
    true maximum off the source (the stored reference map of the shared case shows 0.84° for the
    Fliege layout); these bounds are therefore wider than in the alias-free test and the figures
    are printed for the record."""
    p, bf = _array_maps(name, (300.0, 6500.0), DIRECTIONS, seed=20)
    grid, refined = errors_deg(p, bf, DIRECTIONS)
    peak_db = 10 * torch.log10(p.amax(dim=(1, 2, 3))).numpy()
    print(f"\n[single {name} N={ARRAYS[name]} band 300-6500 Hz] grid err deg {_fmt(grid)}  refined {_fmt(refined)}  "
          f"(median {np.median(refined):.2f}, {int((refined > 1).sum())}/{len(refined)} > 1 deg)  peak dB {_fmt(peak_db)}")
    assert grid.max() <= 3.5
    assert refined.max() <= 2.5
    assert np.median(refined) <= 1.2
    assert np.all(peak_db > -2.0) and np.all(peak_db < 0.1)


# =========================================================================== two sources
def _two_source_inputs(seed: int):
    az1, col1 = math.radians(30.0), math.radians(80.0)
    az2, col2 = direction_at(az1, col1, 60.0, bearing=0.3)
    rng = np.random.default_rng(seed)
    # uncorrelated over the frame exactly: the two sources occupy interleaved DFT bins
    srcs = [(az1, col1, band_spectrum(rng, parity=0, level_db=0.0)), (az2, col2, band_spectrum(rng, parity=1, level_db=-6.0))]
    return srcs


@pytest.mark.parametrize("path", ["ideal3", "ideal7", "em32", "visisonics64"])
def test_two_sources_60_degrees(path):
    srcs = _two_source_inputs(seed=3)
    truth = [(s[0], s[1]) for s in srcs]
    assert math.degrees(float(angular_distance(truth[0][0], truth[0][1], truth[1][0], truth[1][1]))) == pytest.approx(60.0)
    if path.startswith("ideal"):
        order = int(path[5:])
        y = torch.tensor(ambix_plane_waves(order, srcs), dtype=torch.float32)[None]
    else:
        order = ARRAYS[path]
        geom = ArrayGeometry.preset(path)
        y = SphericalArrayEncoder(geom, order, FS)(torch.tensor(sphere_mics(geom, srcs), dtype=torch.float32)[None])
    bf = AudioBeamformer(order, FS)
    peaks = find_peaks(bf(y), bf.azimuths, bf.colatitudes, num_peaks=2)[0]
    assert len(peaks) == 2
    found = []
    for (az, col), level in zip(truth, (0.0, -6.0)):
        d = [math.degrees(float(angular_distance(a, c, az, col))) for a, c, _ in peaks]
        i = int(np.argmin(d))
        found.append((d[i], peaks[i][2], level))
    print(f"\n[two sources {path}] errors deg {found[0][0]:.2f} / {found[1][0]:.2f}; levels dB {found[0][1]:.2f} / "
          f"{found[1][1]:.2f} (true 0 / -6; difference {found[1][1] - found[0][1]:.2f})")
    # both found: a distinct peak within max(3.5°, a quarter of the PWD half-power half-angle) of each
    # source (AUDIO.md §8: ≤ 3.3° at 64.5° for N ≥ 4; at N = 3 the strong lobe's skirt pulls harder)
    tol = max(3.5, 0.25 * beam_shape(order, "pwd")[0])
    assert found[0][0] <= tol and found[1][0] <= tol
    assert abs((found[1][1] - found[0][1]) - (-6.0)) <= 1.0  # relative level within 1 dB
    if path.startswith("ideal"):
        assert abs(found[0][1]) <= 1.0 and abs(found[1][1] + 6.0) <= 1.0  # absolute levels within 1 dB
    else:  # arrays lose 0.4-1.4 dB at the peak (regularised low band, aliasing), AUDIO.md §8
        assert abs(found[0][1]) <= 1.5 and abs(found[1][1] + 6.0) <= 1.5


def test_first_order_merges_two_sources_into_one_lobe():
    """AUDIO.md §8: at N = 1 the two sources give one lobe, biased towards the weaker one."""
    srcs = _two_source_inputs(seed=3)
    bf = AudioBeamformer(1, FS)
    p = bf(torch.tensor(ambix_plane_waves(1, srcs), dtype=torch.float32)[None])
    peaks = find_peaks(p, bf.azimuths, bf.colatitudes, num_peaks=2)[0]
    a, c, _ = peaks[0]
    e1 = math.degrees(float(angular_distance(a, c, srcs[0][0], srcs[0][1])))
    e2 = math.degrees(float(angular_distance(a, c, srcs[1][0], srcs[1][1])))
    print(f"\n[two sources ideal1] one lobe, {e1:.1f} deg from the strong source towards the weak one ({e2:.1f} deg from it)")
    assert 2.0 < e1 < 20.0 and e2 < 60.0
    assert len(peaks) == 1 or peaks[1][2] < peaks[0][2] - 3.0


# =========================================================================== beamformer algebra
def test_quadratic_form_equals_time_domain_beams():
    """SRP from the covariance route equals the mean square of explicit band-limited beam signals
    y(Ω, t) = Σ_a v_a(Ω) x_a(t) with v from scipy SH (float64, a sample of directions)."""
    order = 5
    rng = np.random.default_rng(4)
    x = rng.standard_normal(((order + 1) ** 2, T))
    spec = np.fft.rfft(x)
    spec[:, :30] = 0
    spec[:, 651:] = 0
    xb = np.fft.irfft(spec, n=T)  # band-limited to 300-6500 Hz
    bf = AudioBeamformer(order, FS, beam="maxre", dtype=torch.float64, azimuth_origin=0.1)
    p = bf(torch.tensor(x)[None])[0, 0]
    j = rng.integers(0, 64, 300)
    k = rng.integers(0, 128, 300)
    az, col = bf.azimuths.numpy()[k], bf.colatitudes.numpy()[j]
    n = np.array([math.isqrt(a) for a in range((order + 1) ** 2)])
    w = bf.modal_weights.numpy()[n] * (2 * n + 1) / (4 * math.pi)
    v = sh_sn3d_scipy(order, az, col) * w  # SN3D input: v_a = w_n (2n+1)/(4π) Y^SN3D_a
    beams = v @ xb
    ref = (beams ** 2).mean(-1)
    got = p.numpy()[j, k]
    rel = np.abs(got - ref).max() / ref.max()
    print(f"\n[beamformer] covariance route vs time-domain beams: max rel diff {rel:.1e}")
    assert rel < 1e-10


@pytest.mark.parametrize("beam", ["pwd", "maxre", "cardioid"])
def test_map_is_the_analytic_beam_pattern(beam):
    """Ideal plane wave of mean square σ²: SRP(Ω) = σ² B(γ)² with B the addition-theorem pattern."""
    order = 4
    rng = np.random.default_rng(5)
    az, col = 1.1, 2.0
    sigma2 = 0.37
    x = ambix_plane_waves(order, [(az, col, band_spectrum(rng, level_db=10 * math.log10(sigma2)))])
    bf = AudioBeamformer(order, FS, beam=beam, dtype=torch.float64)
    p = bf(torch.tensor(x)[None])[0, 0]
    cc, aa = torch.meshgrid(bf.colatitudes, bf.azimuths, indexing="ij")
    gamma = angular_distance(aa, cc, az, col)
    expected = sigma2 * beam_pattern(order, beam, gamma) ** 2
    torch.testing.assert_close(p, expected, rtol=1e-9, atol=1e-12 * sigma2)


# AUDIO.md §6 (half-power half-angle / first null / highest sidelobe).
SPEC_BEAMS = {
    "pwd": {1: (52.5, 109.5, -6.0), 3: (23.8, 54.9, -12.0), 7: (11.7, 27.4, -17.1)},
    "maxre": {1: (57.5, 125.5, -11.5), 3: (27.8, 70.2, -22.6), 7: (14.2, 37.2, -26.6)},
    "cardioid": {1: (65.5, None, None), 3: (38.6, None, None), 7: (25.4, None, None)},
}


def beam_shape(order: int, beam: str):
    g = torch.linspace(0, math.pi, 36001, dtype=torch.float64)
    b = beam_pattern(order, beam, g)
    p = b ** 2 / b[0] ** 2
    hp = math.degrees(float(g[torch.nonzero(p < 0.5)[0, 0]]))
    neg = torch.nonzero(b <= 0)
    if len(neg) == 0:
        return hp, None, None
    i = int(neg[0, 0])
    return hp, math.degrees(float(g[i])), 10 * math.log10(float(p[i:].max()))


def test_beam_shapes_of_the_spec():
    lines = []
    for beam, rows in SPEC_BEAMS.items():
        for order, (hp, null, side) in rows.items():
            got = beam_shape(order, beam)
            lines.append(f"{beam} N={order}: {got[0]:.2f} deg" + (f" / {got[1]:.2f} deg / {got[2]:.2f} dB" if null else ""))
            tol = 0.3 if beam == "maxre" else 0.06  # max-rE: exact r_E here, the spec's table uses 137.9°/(N+1.51)
            assert got[0] == pytest.approx(hp, abs=tol)
            if null is not None:
                assert got[1] == pytest.approx(null, abs=tol) and got[2] == pytest.approx(side, abs=0.1)
    print("\n[beams] " + "; ".join(lines))


def test_options_db_origin_grid_window_normalisation_dtype_script():
    order = 3
    rng = np.random.default_rng(6)
    az, col = math.radians(100.0), math.radians(50.0)
    x = torch.tensor(ambix_plane_waves(order, [(az, col, band_spectrum(rng))]))[None]
    ref = AudioBeamformer(order, FS, dtype=torch.float64)(x)
    # dB output with a floor
    db = AudioBeamformer(order, FS, output="db", db_floor=-60.0, dtype=torch.float64)(x)
    torch.testing.assert_close(db, 10 * torch.log10(ref.clamp_min(1e-6)))
    assert float(db.min()) >= -60.0
    # φ0 = π/128: the grid shifts by half a cell, the peak stays on the source
    bf_c = AudioBeamformer(order, FS, azimuth_origin=math.pi / 128, dtype=torch.float64)
    torch.testing.assert_close(bf_c.azimuths[:2], torch.tensor([math.pi / 128, 3 * math.pi / 128], dtype=torch.float64))
    a, c = peak_direction(bf_c(x), bf_c.azimuths, bf_c.colatitudes)
    assert math.degrees(float(angular_distance(a, c, az, col))) < 0.5
    # other grid sizes
    bf_g = AudioBeamformer(order, FS, n_az=72, n_el=36)
    pg = bf_g(x.float())
    assert pg.shape == (1, 1, 36, 72) and bf_g.azimuths.shape == (72,) and bf_g.colatitudes.shape == (36,)
    a, c = peak_direction(pg, bf_g.azimuths, bf_g.colatitudes)
    assert math.degrees(float(angular_distance(a, c, az, col))) < 1.5
    # Hann window: levels of a stationary source are kept (window mean square compensated)
    ph = AudioBeamformer(order, FS, window="hann", dtype=torch.float64)(x)
    level_change = 10 * math.log10(float(ph.max()) / float(ref.max()))
    assert abs(level_change) < 0.3
    # N3D / orthonormal input conventions give the same map
    n = torch.tensor([math.isqrt(i) for i in range((order + 1) ** 2)], dtype=torch.float64)
    for norm, g in (("n3d", torch.sqrt(2 * n + 1)), ("orthonormal", torch.sqrt((2 * n + 1) / (4 * math.pi)))):
        pn = AudioBeamformer(order, FS, normalization=norm, dtype=torch.float64)(x * g[:, None])
        torch.testing.assert_close(pn, ref)
    # float32 default vs float64; TorchScript gives the same result
    bf32 = AudioBeamformer(order, FS)
    p32 = bf32(x.float())
    assert p32.dtype == torch.float32
    torch.testing.assert_close(p32.double(), ref, rtol=1e-4, atol=1e-7)
    torch.testing.assert_close(torch.jit.script(bf32)(x.float()), p32)
    # metadata records the grid choice
    meta = bf_c.grid_metadata()
    assert meta["azimuth_origin_rad"] == pytest.approx(math.pi / 128) and meta["n_az"] == 128


def test_band_bins_and_any_frame_length():
    assert band_bins(4410, 44100, 300.0, 6500.0) == (30, 650)  # AUDIO.md §1: 621 bins
    assert band_bins(4800, 48000, 300.0, 6500.0) == (30, 650)
    assert band_bins(147, 44100, 300.0, 6500.0)[0] == 1  # one period of 300 Hz is enough
    with pytest.raises(ValueError, match="x: frame of 146 samples is too short"):
        band_bins(146, 44100, 300.0, 6500.0)
    # 29.97 fps hop (1471 samples): encoder and beamformer take it, the source is found
    t = 1471
    geom = ArrayGeometry.preset("em32")
    az, col = math.radians(220.0), math.radians(120.0)
    s = band_spectrum(np.random.default_rng(7), t=t)
    x = torch.tensor(sphere_mics(geom, [(az, col, s)], t=t), dtype=torch.float32)[None]
    enc, bf = SphericalArrayEncoder(geom, 4, FS), AudioBeamformer(4, FS)
    y = enc(x)
    assert y.shape == (1, 25, t)
    a, c = peak_direction(bf(y), bf.azimuths, bf.colatitudes)
    err = math.degrees(float(angular_distance(a, c, az, col)))
    print(f"\n[frames] 1471-sample frame (29.97 fps), em32: direction error {err:.2f} deg")
    assert err < 1.5


# =========================================================================== encoder vs physics
def _band_error_db(y: np.ndarray, ideal: np.ndarray, t: int, lo: float, hi: float) -> float:
    k = np.arange(t // 2 + 1) * FS / t
    sel = (k >= lo) & (k < hi)
    a, b = np.fft.rfft(y)[:, sel], np.fft.rfft(ideal)[:, sel]
    return 10 * math.log10(np.sum(np.abs(a - b) ** 2) / np.sum(np.abs(b) ** 2))


@pytest.mark.parametrize("kind", ["softlimit", "tikhonov"])
def test_encoder_output_is_ambix_in_the_mid_band(kind):
    """Rigid 8-inch sphere, N = 7: encoder output vs the ideal order-7 ambiX encoding of the same
    plane wave. AUDIO.md §8 (sim, Fliege layout): −8 dB at 1-2 kHz, −19 dB at 2-3 kHz, −12 dB at
    3-4 kHz, ≈ 0 dB above 4 kHz (aliasing)."""
    geom = ArrayGeometry.preset("visisonics64")
    rng = np.random.default_rng(8)
    az, col = 2.2, 1.3
    s = band_spectrum(rng)
    mics = sphere_mics(geom, [(az, col, s)])
    ideal = ambix_plane_waves(7, [(az, col, s)])
    enc = SphericalArrayEncoder(geom, 7, FS, radial_filter=kind, dtype=torch.float64)
    y = enc(torch.tensor(mics)[None])[0].numpy()
    bands = [(300, 1000), (1000, 2000), (2000, 3000), (3000, 4000), (4000, 6501)]
    err = [_band_error_db(y, ideal, T, lo, hi) for lo, hi in bands]
    print(f"\n[encoder {kind}] error vs ideal ambiX (dB) " + ", ".join(f"{lo}-{hi} Hz {e:.1f}" for (lo, hi), e in zip(bands, err)))
    assert err[2] < -15.0  # 2-3 kHz
    assert err[1] < -5.0 and err[3] < -8.0
    # first order is well resolved everywhere in the band (|b_1| far above the cap): W, Y, Z, X match
    assert _band_error_db(y[:4], ideal[:4], T, 300, 3000) < -20.0
    # output is band-limited and real
    spec = np.fft.rfft(y)
    assert np.abs(spec[:, :30]).max() < 1e-9 and np.abs(spec[:, 651:]).max() < 1e-9


def test_encoder_open_sphere_and_radial_cap():
    """Open sphere (b_n = 4π iⁿ j_n) below the first zero of j_0 (1688 Hz at 0.1016 m), order 2."""
    g = ArrayGeometry.preset("visisonics64")
    geom = ArrayGeometry(g.azimuth, g.colatitude, g.radius, sphere="open")
    rng = np.random.default_rng(9)
    band = (500.0, 1500.0)
    s = band_spectrum(rng, band=band)
    mics = sphere_mics(geom, [(0.4, 2.5, s)])
    ideal = ambix_plane_waves(2, [(0.4, 2.5, s)])
    y = SphericalArrayEncoder(geom, 2, FS, band=band, max_gain_db=40.0, dtype=torch.float64)(torch.tensor(mics)[None])[0].numpy()
    err = _band_error_db(y, ideal, T, *band)
    print(f"\n[encoder open sphere N=2, 500-1500 Hz] error vs ideal {err:.1f} dB")
    assert err < -20.0
    # a lower cap attenuates the high orders at low frequency (regularisation), never amplifies
    lo = SphericalArrayEncoder(geom, 2, FS, band=band, max_gain_db=0.0, dtype=torch.float64)(torch.tensor(mics)[None])[0].numpy()
    assert np.sum(lo[4:] ** 2) < np.sum(y[4:] ** 2)


# =========================================================================== silence / bad input
def test_silence_gives_zero_or_floor_maps():
    geom = ArrayGeometry.preset("em32")
    enc = SphericalArrayEncoder(geom, 4, FS)
    zeros = torch.zeros(2, 32, T)
    y = enc(zeros)
    assert torch.equal(y, torch.zeros_like(y))
    p = AudioBeamformer(4, FS)(y)
    assert torch.equal(p, torch.zeros_like(p))
    db = AudioBeamformer(4, FS, output="db", db_floor=-90.0)(y)
    assert torch.isfinite(db).all() and torch.allclose(db, torch.full_like(db, -90.0))
    pano = SphereToImage(128, 256)(db)
    assert torch.isfinite(pano).all() and torch.allclose(pano, torch.full_like(pano, -90.0))


def test_bad_input_errors_name_the_argument():
    bf = AudioBeamformer(1, FS)
    enc = SphericalArrayEncoder(ArrayGeometry.preset("em32"), 4, FS)
    with pytest.raises(ValueError, match=r"x: expected 4 SH channels for order 1.*got 9"):
        bf(torch.zeros(1, 9, T))
    with pytest.raises(ValueError, match=r"x: expected 32 microphone channels.*got 64"):
        enc(torch.zeros(1, 64, T))
    with pytest.raises(ValueError, match="x: frame of 100 samples is too short for the band"):
        bf(torch.zeros(1, 4, 100))
    with pytest.raises(ValueError, match="x: frame of 100 samples is too short for the band"):
        enc(torch.zeros(1, 32, 100))
    bad = torch.zeros(1, 4, T)
    bad[0, 2, 17] = float("nan")
    with pytest.raises(ValueError, match="x: contains NaN"):
        bf(bad)
    bad = torch.zeros(1, 32, T)
    bad[0, 5, 3] = float("inf")
    with pytest.raises(ValueError, match="x: contains NaN or inf"):
        enc(bad)
    with pytest.raises(ValueError, match="x: expected SH frames"):
        bf(torch.zeros(4, T))
    with pytest.raises(TypeError, match="x: expected a real floating-point"):
        bf(torch.zeros(1, 4, T, dtype=torch.int32))
    with pytest.raises(ValueError, match="fs"):
        AudioBeamformer(1, 0)
    with pytest.raises(ValueError, match="band"):
        AudioBeamformer(1, 8000, band=(300.0, 6500.0))  # above Nyquist
    with pytest.raises(ValueError, match="beam"):
        AudioBeamformer(1, FS, beam="mvdr")
    with pytest.raises(ValueError, match="output"):
        AudioBeamformer(1, FS, output="log")
    with pytest.raises(ValueError, match="window"):
        AudioBeamformer(1, FS, window="hamming")
    with pytest.raises(ValueError, match="radial_filter"):
        SphericalArrayEncoder(ArrayGeometry.preset("em32"), 4, FS, radial_filter="wiener")
    with pytest.raises(TypeError, match="geometry"):
        SphericalArrayEncoder("em32", 4, FS)


def test_peak_refinement_across_the_poles():
    """Sources in the first/last colatitude row: the parabola uses the neighbour across the pole."""
    rng = np.random.default_rng(12)
    dirs = [(math.radians(20.0), math.radians(0.5)), (math.radians(200.0), math.radians(0.3)),
            (math.radians(100.0), math.radians(179.2)), (0.0, 0.0)]
    x = np.stack([ambix_plane_waves(7, [(a, c, band_spectrum(rng))]) for a, c in dirs])
    bf = AudioBeamformer(7, FS, dtype=torch.float64)
    grid, refined = errors_deg(bf(torch.tensor(x)), bf, dirs)
    print(f"\n[poles ideal N=7] grid err deg {_fmt(grid)}  refined {_fmt(refined)}")
    assert grid.max() <= 1.41 and refined.max() <= 0.05


@pytest.mark.parametrize("window", [None, "hann"])
def test_fused_spectrum_path_equals_the_chain(window):
    """bf.covariance_from_spectrum(*enc.band_spectrum(x), T) skips the inverse/forward DFT pair of
    bf(enc(x)) and gives the same map, also when the beamformer's band differs from the encoder's."""
    geom = ArrayGeometry.preset("em32")
    enc = SphericalArrayEncoder(geom, 4, FS, dtype=torch.float64)
    x = torch.randn(2, 32, T, dtype=torch.float64, generator=torch.Generator().manual_seed(0))
    for band in ((300.0, 6500.0), (500.0, 4000.0), (200.0, 8000.0)):
        bf = AudioBeamformer(4, FS, band=band, window=window, dtype=torch.float64)
        chain = bf(enc(x))
        fused = bf.power_from_covariance(bf.covariance_from_spectrum(*enc.band_spectrum(x), T))
        torch.testing.assert_close(fused, chain, rtol=1e-12, atol=1e-14 * float(chain.max()))
    # TorchScript: encoder forward and the fused methods
    se, sb = torch.jit.script(enc), torch.jit.script(bf)
    torch.testing.assert_close(se(x), enc(x), rtol=0, atol=0)
    torch.testing.assert_close(sb.power_from_covariance(sb.covariance_from_spectrum(*se.band_spectrum(x), T)), fused, rtol=0, atol=0)
    with pytest.raises(ValueError, match="spec: expected 25 SH channels"):
        bf.covariance_from_spectrum(torch.zeros(1, 16, 621, dtype=torch.complex128), 30, T)
