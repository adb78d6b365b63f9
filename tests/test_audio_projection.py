"""Sphere → panorama warps: exact grid permutation, peaks on the right pixel (equirectangular and
Mercator), yaw rotation of the sound field rotates the map, no seam at 0/2π, analytic accuracy,
Mercator crop check values (AUDIO.md §7)."""
from __future__ import annotations

import math

import numpy as np
import pytest
import torch

from avsm_torch.audio import (
    AudioBeamformer,
    SphereToImage,
    angular_distance,
    direction_to_pixel,
    mercator_lat_range,
    peak_direction,
    pixel_to_direction,
)
from test_audio_beamformer import FS, ambix_plane_waves, band_spectrum


def _map(order, sources_deg, seed=0, dtype=torch.float64, **bf_kwargs):
    rng = np.random.default_rng(seed)
    srcs = [(math.radians(a), math.radians(c), band_spectrum(rng, level_db=l)) for a, c, l in sources_deg]
    bf = AudioBeamformer(order, FS, dtype=dtype, **bf_kwargs)
    return bf(torch.tensor(ambix_plane_waves(order, srcs), dtype=dtype)[None]), bf


def test_contract_shape_and_script():
    power, bf = _map(3, [(40.0, 70.0, 0.0)], dtype=torch.float32)
    warp = SphereToImage(height=256, width=512, projection="equirectangular")
    pano = warp(power)
    assert pano.shape == (1, 1, 256, 512) and pano.dtype == torch.float32
    torch.testing.assert_close(torch.jit.script(warp)(power), pano)
    torch.testing.assert_close(warp(power.double()), pano.double(), rtol=1e-5, atol=1e-7)


def test_grid_sized_warp_is_an_exact_column_permutation():
    """H, W = 64, 128 and φ0 = π/128: the audio grid is the image grid (AUDIO.md §7), columns
    reversed for azimuth growing to the left."""
    x = torch.randn(2, 3, 64, 128, dtype=torch.float64)
    left = SphereToImage(64, 128, azimuth_origin=math.pi / 128, dtype=torch.float64)(x)
    idx = (63 - torch.arange(128)) % 128
    torch.testing.assert_close(left, x[..., idx], rtol=0, atol=1e-12)
    right = SphereToImage(64, 128, azimuth_direction="right", azimuth_origin=math.pi / 128, dtype=torch.float64)(x)
    torch.testing.assert_close(right, x[..., (torch.arange(128) - 64) % 128], rtol=0, atol=1e-12)


@pytest.mark.parametrize("projection", ["equirectangular", "mercator"])
@pytest.mark.parametrize("yaw_deg, direction", [(0.0, "left"), (75.0, "left"), (-30.0, "right")])
def test_peak_lands_on_the_right_pixel(projection, yaw_deg, direction):
    """A source on a grid node: the panorama maximum is one of the pixels next to the node's exact
    continuous pixel position (bilinear interpolation peaks at the node)."""
    h, w = 256, 512
    k, j = 37, 22  # azimuth 104.06°, colatitude 62.58° (inside the ±66.5° Mercator crop)
    az, col = k * 2 * math.pi / 128, (j + 0.5) * math.pi / 64
    power, bf = _map(7, [(math.degrees(az), math.degrees(col), 0.0)])
    warp = SphereToImage(h, w, projection, yaw=math.radians(yaw_deg), azimuth_direction=direction, dtype=torch.float64)
    pano = warp(power)[0, 0]
    v_star, u_star = divmod(int(pano.argmax()), w)
    u_e, v_e = direction_to_pixel(az, col, h, w, projection, math.radians(yaw_deg), direction)
    du = (u_star - float(u_e) + w / 2) % w - w / 2
    dv = v_star - float(v_e)
    a, c = pixel_to_direction(u_star, v_star, h, w, projection, math.radians(yaw_deg), direction)
    err = math.degrees(float(angular_distance(a, c, az, col)))
    print(f"\n[pano {projection} yaw {yaw_deg} {direction}] peak pixel ({u_star}, {v_star}) vs expected "
          f"({float(u_e):.2f}, {float(v_e):.2f}); direction error {err:.2f} deg")
    assert abs(du) <= 0.5 + 1e-9 and abs(dv) <= 0.5 + 1e-9
    assert float(pano.max()) == pytest.approx(float(power.max()), rel=0.02)


def test_general_direction_peak_pixel_within_grid_accuracy():
    az, col = math.radians(201.3), math.radians(111.7)
    power, bf = _map(7, [(math.degrees(az), math.degrees(col), 0.0)])
    for projection in ("equirectangular", "mercator"):
        pano = SphereToImage(256, 512, projection, dtype=torch.float64)(power)[0, 0]
        v, u = divmod(int(pano.argmax()), 512)
        a, c = pixel_to_direction(u, v, 256, 512, projection)
        err = math.degrees(float(angular_distance(a, c, az, col)))
        print(f"\n[pano {projection}] general source: peak pixel ({u}, {v}), direction error {err:.2f} deg")
        assert err <= 2.0


def test_yaw_rotation_of_the_field_rotates_the_map():
    shift = 16  # 45°
    p0, bf = _map(5, [(20.0, 60.0, 0.0), (250.0, 120.0, -6.0)], seed=1)
    p1, _ = _map(5, [(20.0 + 45.0, 60.0, 0.0), (250.0 + 45.0, 120.0, -6.0)], seed=1)
    torch.testing.assert_close(p1, torch.roll(p0, shift, dims=-1), rtol=1e-9, atol=1e-12)
    # a panorama whose yaw follows the rotation is unchanged
    for projection in ("equirectangular", "mercator"):
        a = SphereToImage(256, 512, projection, dtype=torch.float64)(p0)
        b = SphereToImage(256, 512, projection, yaw=math.radians(45.0), dtype=torch.float64)(p1)
        torch.testing.assert_close(a, b, rtol=1e-9, atol=1e-12)
    # an off-grid rotation moves the refined peak by the same angle
    p2, _ = _map(5, [(20.0 + 37.0, 60.0, 0.0)], seed=1)
    p3, _ = _map(5, [(20.0, 60.0, 0.0)], seed=1)
    a2, _ = peak_direction(p2, bf.azimuths, bf.colatitudes)
    a3, _ = peak_direction(p3, bf.azimuths, bf.colatitudes)
    rot = math.degrees(float(a2 - a3))
    print(f"\n[pano] field rotated by 37.00 deg -> refined map peak moved by {rot:.2f} deg")
    assert rot == pytest.approx(37.0, abs=0.2)


def test_no_seam_at_the_back_and_analytic_accuracy():
    # a source exactly at the back sits on the seam between the last and first columns
    power, _ = _map(7, [(180.0, 90.0, 0.0)])
    pano = SphereToImage(256, 512, dtype=torch.float64)(power)[0, 0]
    torch.testing.assert_close(pano[:, 0], pano[:, -1], rtol=1e-9, atol=1e-12)
    assert float(pano[:, 0].max()) > 0.9 * float(power.max())
    # smooth analytic field sampled on the grid, warped, vs the field at each pixel's direction
    bf = AudioBeamformer(1, FS, dtype=torch.float64)
    cc, aa = torch.meshgrid(bf.colatitudes, bf.azimuths, indexing="ij")
    field = lambda a, c: torch.cos(a - 3.0) * torch.sin(c) ** 2 + 0.5 * torch.cos(c) + 2.0
    grid_map = field(aa, cc)[None, None]
    for projection in ("equirectangular", "mercator"):
        for direction in ("left", "right"):
            warp = SphereToImage(200, 400, projection, yaw=0.4, azimuth_direction=direction, dtype=torch.float64)
            out = warp(grid_map)[0, 0]
            vv, uu = torch.meshgrid(torch.arange(200.0, dtype=torch.float64), torch.arange(400.0, dtype=torch.float64), indexing="ij")
            a, c = pixel_to_direction(uu, vv, 200, 400, projection, 0.4, direction)
            err = (out - field(a, c)).abs()
            assert float(err.max()) < 2e-3, (projection, direction, float(err.max()))
            assert float(err[:, [0, -1]].max()) < 2e-3  # edge columns wrap correctly


def test_pixel_direction_formulas_and_mercator_crop():
    h, w = 256, 512
    # AUDIO.md §7: image centre = front, left of centre = +azimuth (left convention), equator mid-height
    u, v = direction_to_pixel(0.0, math.pi / 2, h, w)
    assert float(u) == pytest.approx(w / 2 - 0.5) and float(v) == pytest.approx(h / 2 - 0.5)
    u, _ = direction_to_pixel(math.pi / 2, math.pi / 2, h, w)
    assert float(u) == pytest.approx(w / 4 - 0.5)
    u, _ = direction_to_pixel(math.pi / 2, math.pi / 2, h, w, azimuth_direction="right")
    assert float(u) == pytest.approx(3 * w / 4 - 0.5)
    _, v = direction_to_pixel(0.0, math.pi / 2, h, w, "mercator")
    assert float(v) == pytest.approx(h / 2 - 0.5)
    # Mercator crop check values
    for (hh, ww), lat in (((256, 512), 66.5), ((1044, 1328), 80.3), ((512, 512), 85.05)):
        top, bottom = mercator_lat_range(hh, ww)
        assert math.degrees(top) == pytest.approx(lat, abs=0.05) and bottom == pytest.approx(-top)
        _, v_top = direction_to_pixel(0.0, math.pi / 2 - top, hh, ww, "mercator")
        assert float(v_top) == pytest.approx(-0.5, abs=1e-9)  # the top edge of the image
    # a source above the crop is outside the image
    _, v = direction_to_pixel(0.0, math.radians(10.0), h, w, "mercator")
    assert float(v) < -0.5
    # round trips
    rng = np.random.default_rng(3)
    az = torch.tensor(rng.uniform(0, 2 * math.pi, 200))
    col = torch.tensor(rng.uniform(0.4, math.pi - 0.4, 200))
    for projection in ("equirectangular", "mercator"):
        for direction in ("left", "right"):
            u, v = direction_to_pixel(az, col, h, w, projection, 1.2, direction, None)
            a, c = pixel_to_direction(u, v, h, w, projection, 1.2, direction, None)
            assert float(angular_distance(a, c, az, col).max()) < 1e-9
    # off-centre Mercator crop
    u, v = direction_to_pixel(0.0, math.radians(30.0), 300, 512, "mercator", mercator_lat_top=math.radians(75.0))
    a, c = pixel_to_direction(u, v, 300, 512, "mercator", mercator_lat_top=math.radians(75.0))
    assert math.degrees(float(c)) == pytest.approx(30.0, abs=1e-9)


def test_for_beamformer_and_bad_input():
    bf = AudioBeamformer(1, FS, azimuth_origin=math.pi / 128, n_az=96, n_el=48)
    warp = SphereToImage.for_beamformer(bf, 64, 128)
    assert warp.in_height == 48 and warp.in_width == 96 and warp.azimuth_origin == pytest.approx(math.pi / 128)
    with pytest.raises(ValueError, match=r"x: expected a 48 x 96"):
        warp(torch.zeros(1, 1, 64, 128))
    with pytest.raises(ValueError, match="x: expected a map"):
        warp(torch.zeros(48, 96))
    with pytest.raises(TypeError, match="x: expected a floating-point"):
        warp(torch.zeros(1, 1, 48, 96, dtype=torch.int64))
    with pytest.raises(ValueError, match="projection"):
        SphereToImage(64, 128, projection="cubemap")
    with pytest.raises(ValueError, match="azimuth_direction"):
        SphereToImage(64, 128, azimuth_direction="up")
    with pytest.raises(ValueError, match="height"):
        SphereToImage(0, 128)
    with pytest.raises(ValueError, match="mercator_lat_top"):
        direction_to_pixel(0.0, 1.0, 64, 128, "mercator", mercator_lat_top=2.0)
