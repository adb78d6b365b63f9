"""Array geometry (presets, JSON layouts), mode strength b_n(kr) and radial filters against
acoustics: the AUDIO.md §5 table, the Jacobi-Anger expansion of a plane wave, the direct
(non-Wronskian) rigid-sphere formula, small-kr asymptotics and the regulariser caps."""
from __future__ import annotations

import json
import math

import numpy as np
import pytest
import torch
from scipy import special

import avsm_torch.audio.arrays as arrays_module
from avsm_torch.audio import ArrayGeometry, SphericalArrayEncoder, mode_strength, radial_filter
from avsm_torch.audio.radial import wavenumber_radius


# --------------------------------------------------------------------------- geometry
def _min_separation_deg(g: ArrayGeometry) -> float:
    u = g.positions() / g.radius
    cos = (u @ u.t()).clamp(-1, 1) - 3 * torch.eye(len(g), dtype=u.dtype)
    return math.degrees(math.acos(float(cos.max())))


def test_em32_preset():
    g = ArrayGeometry.preset("em32")
    assert len(g) == 32 and g.radius == 0.042 and g.sphere == "rigid" and g.max_order == 4
    cond = g.condition_number(4)
    print(f"\n[arrays] em32: cond(Y, N=4) = {cond:.3f}, min capsule separation {_min_separation_deg(g):.1f} deg")
    assert cond == pytest.approx(1.06, abs=0.01)  # AUDIO.md §5 step 2
    # capsules on the sphere surface, radius 4.2 cm
    torch.testing.assert_close(g.positions().norm(dim=-1), torch.full((32,), 0.042, dtype=torch.float64))


def test_visisonics64_standin_preset():
    g = ArrayGeometry.preset("visisonics64")
    g2 = ArrayGeometry.preset("visisonics64")
    assert torch.equal(g.azimuth, g2.azimuth) and torch.equal(g.colatitude, g2.colatitude)  # deterministic
    assert len(g) == 64 and g.radius == 0.1016 and g.sphere == "rigid" and g.max_order == 7
    c7, c6 = g.condition_number(7), g.condition_number(6)
    sep = _min_separation_deg(g)
    u = g.positions() / g.radius
    print(f"\n[arrays] visisonics64 stand-in: cond(Y, N=7) = {c7:.3f}, cond(N=6) = {c6:.3f}, "
          f"min separation {sep:.1f} deg, |centroid| = {float(u.mean(0).norm()):.2e}")
    assert c7 < 6.3  # at least as well conditioned as the 64 Fliege-Maier nodes (AUDIO.md §5)
    assert c6 < 1.5
    assert sep > 20.0  # near-uniform: 64 equal caps would be ~25.7 deg apart
    assert float(u.mean(0).norm()) < 0.02  # balanced
    # the documentation says it is a stand-in and how to load the real calibration
    doc = arrays_module.__doc__
    assert "stand-in" in doc and "from_json" in doc


def test_json_round_trip_and_extra_keys(tmp_path):
    g = ArrayGeometry.preset("em32")
    path = tmp_path / "em32.json"
    g.to_json(path)
    data = json.loads(path.read_text())
    data["vendor"] = "mh acoustics"
    data["mics"][0]["gain_db"] = 0.3
    path.write_text(json.dumps(data))
    h = ArrayGeometry.from_json(path)
    assert torch.allclose(h.azimuth, g.azimuth, atol=1e-15) and torch.allclose(h.colatitude, g.colatitude, atol=1e-15)
    assert h.radius == g.radius and h.sphere == g.sphere


@pytest.mark.parametrize(
    "payload, exc, match",
    [
        ({"sphere": "rigid", "mics": [{"azimuth_rad": 0, "colatitude_rad": 1}]}, ValueError, "radius_m"),
        ({"radius_m": "0.1", "sphere": "rigid", "mics": [{"azimuth_rad": 0, "colatitude_rad": 1}]}, TypeError, "radius_m"),
        ({"radius_m": 0.1, "sphere": "soft", "mics": [{"azimuth_rad": 0, "colatitude_rad": 1}]}, ValueError, "sphere"),
        ({"radius_m": 0.1, "sphere": "rigid"}, ValueError, "mics"),
        ({"radius_m": 0.1, "sphere": "rigid", "mics": {}}, TypeError, "mics"),
        ({"radius_m": 0.1, "sphere": "rigid", "mics": [{"azimuth_rad": 0}]}, ValueError, "colatitude_rad"),
        ({"radius_m": 0.1, "sphere": "rigid", "mics": [{"azimuth_rad": "0", "colatitude_rad": 1}]}, TypeError, "azimuth_rad"),
        ({"radius_m": -0.1, "sphere": "rigid", "mics": [{"azimuth_rad": 0, "colatitude_rad": 1}]}, ValueError, "radius"),
        ({"radius_m": 0.1, "sphere": "rigid", "mics": [{"azimuth_rad": 0, "colatitude_rad": 4.0}]}, ValueError, "colatitude"),
    ],
)
def test_json_errors(tmp_path, payload, exc, match):
    path = tmp_path / "layout.json"
    path.write_text(json.dumps(payload))
    with pytest.raises(exc, match=match):
        ArrayGeometry.from_json(path)


def test_json_unreadable_and_missing(tmp_path):
    bad = tmp_path / "bad.json"
    bad.write_text("{radius_m: 0.1,")
    with pytest.raises(ValueError, match="path: cannot read"):
        ArrayGeometry.from_json(bad)
    with pytest.raises(FileNotFoundError, match="path"):
        ArrayGeometry.from_json(tmp_path / "nope.json")


def test_geometry_bad_input():
    with pytest.raises(ValueError, match="colatitude"):
        ArrayGeometry([0.0, 1.0], [0.5], 0.1)
    with pytest.raises(ValueError, match="colatitude"):
        ArrayGeometry([0.0], [-0.5], 0.1)
    with pytest.raises(ValueError, match="radius"):
        ArrayGeometry([0.0], [0.5], 0.0)
    with pytest.raises(ValueError, match="sphere"):
        ArrayGeometry([0.0], [0.5], 0.1, sphere="soft")
    with pytest.raises(ValueError, match="azimuth"):
        ArrayGeometry([float("nan")], [0.5], 0.1)
    with pytest.raises(ValueError, match="name"):
        ArrayGeometry.preset("em64")
    with pytest.raises(ValueError, match="order"):  # 32 capsules cannot carry order 5 (36 coefficients)
        SphericalArrayEncoder(ArrayGeometry.preset("em32"), order=5, fs=44100)


# --------------------------------------------------------------------------- mode strength
# AUDIO.md §5: |b_n/(4π)|² in dB for the 8-inch sphere (values rounded to 0.1 dB there).
SPEC_FREQS = [300, 1000, 2000, 4000, 6500]
SPEC_TABLE = {
    0: [-1.2, -6.5, -11.7, -17.5, -21.7],
    1: [-11.2, -6.6, -11.5, -17.4, -21.7],
    3: [-50.9, -20.7, -11.0, -17.1, -21.5],
    5: [-100.5, -49.2, -22.2, -16.2, -21.2],
    7: [-156.2, -83.8, -44.2, -15.8, -20.7],
}


def _db_rel_4pi(b):
    return 20 * np.log10(np.abs(b.numpy()) / (4 * np.pi))


def test_mode_strength_table_of_the_spec():
    kr = wavenumber_radius(SPEC_FREQS, 0.1016)
    np.testing.assert_allclose(kr, [0.56, 1.86, 3.72, 7.44, 12.1], atol=0.006)
    db = _db_rel_4pi(mode_strength(7, kr, "rigid"))
    worst = 0.0
    for n, row in SPEC_TABLE.items():
        worst = max(worst, float(np.abs(db[n] - row).max()))
    print(f"\n[radial] rigid 8-inch |b_n|^2 vs AUDIO.md table: max deviation {worst:.3f} dB (table rounded to 0.1)")
    assert worst <= 0.051
    em = _db_rel_4pi(mode_strength(4, wavenumber_radius([300.0], 0.042), "rigid"))
    assert em[1, 0] == pytest.approx(-18.8, abs=0.06) and em[4, 0] == pytest.approx(-105.0, abs=0.5)


def test_rigid_wronskian_equals_direct_formula():
    """b_n = 4π iⁿ [j_n − j_n' h_n/h_n'] (direct, h = h^(2)) equals the library's Wronskian form."""
    kr = np.linspace(0.05, 20.0, 400)
    n = np.arange(16)[:, None]
    j, jd = special.spherical_jn(n, kr), special.spherical_jn(n, kr, derivative=True)
    h = j - 1j * special.spherical_yn(n, kr)
    hd = jd - 1j * special.spherical_yn(n, kr, derivative=True)
    direct = 4 * np.pi * (1j ** n) * (j - jd * h / hd)
    b = mode_strength(15, kr, "rigid").numpy()
    rel = np.abs(b - direct) / np.abs(direct)
    assert rel.max() < 1e-9


def test_open_sphere_series_is_a_plane_wave():
    """Jacobi-Anger: Σ_n b_n^open (2n+1)/(4π) P_n(cos γ) = e^{+i ka cos γ} (AUDIO.md §5 time convention)."""
    ka = np.array([0.3, 2.0, 7.5, 12.1])
    gamma = np.linspace(0, np.pi, 37)
    b = mode_strength(45, ka, "open").numpy()  # (46, 4)
    p = np.stack([special.eval_legendre(n, np.cos(gamma)) for n in range(46)], 0)
    series = np.einsum("nk,n,ng->kg", b, (2 * np.arange(46) + 1) / (4 * np.pi), p)
    exact = np.exp(1j * ka[:, None] * np.cos(gamma)[None])
    assert np.abs(series - exact).max() < 1e-12


def test_rigid_small_kr_asymptotics():
    """|b_n| ∝ (ka)ⁿ at small ka; b_0 → 4π."""
    b1 = mode_strength(6, [1e-3], "rigid").numpy()[:, 0]
    b2 = mode_strength(6, [2e-3], "rigid").numpy()[:, 0]
    np.testing.assert_allclose(np.abs(b2 / b1), 2.0 ** np.arange(7), rtol=1e-4)
    assert abs(b1[0] / (4 * np.pi) - 1) < 1e-5


@pytest.mark.parametrize("kind", ["softlimit", "tikhonov"])
@pytest.mark.parametrize("cap_db", [20.0, 30.0])
def test_radial_filter_cap_and_inverse(kind, cap_db):
    kr = np.linspace(0.05, 15.0, 3000)
    b = mode_strength(7, kr, "rigid").numpy()
    d = radial_filter(7, kr, "rigid", cap_db, kind).numpy()
    amp = 10 ** (cap_db / 20)
    assert np.abs(d).max() <= amp * (1 + 1e-12)
    strong = np.abs(b) > 100 / amp  # well above the cap: d ≈ 1/b
    assert np.abs(d[strong] * b[strong] - 1).max() < 2e-3
    weak = np.abs(b) < 1e-3 / amp
    if kind == "softlimit":  # saturates smoothly at the cap
        assert np.allclose(np.abs(d[weak]), amp, rtol=1e-3)
    else:  # Tikhonov: max gain 1/(2β) = A reached at |b| = β, vanishes for |b| → 0
        assert np.abs(d[weak]).max() < 1e-2 * amp
        assert np.abs(d).max() > 0.99 * amp
    # phase of d is the phase of 1/b
    assert np.abs(np.angle(d * b)).max() < 1e-9
