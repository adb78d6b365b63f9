"""viz: heat maps, isocontours (analytic Gaussian level set, disk enclosure), overlays, panels,
timeline plots."""
from __future__ import annotations

import math

import cv2
import numpy as np
import pytest
import torch

from avsm_torch import viz

H8, W8 = 44, 58  # level 8 of a 480 x 640 frame
H0, W0 = 480, 640


def gaussian_map(sigma=4.0, cy=22.0, cx=29.0, h=H8, w=W8):
    y, x = np.mgrid[0:h, 0:w].astype(np.float64)
    return np.exp(-((y - cy) ** 2 + (x - cx) ** 2) / (2 * sigma**2))


def disk_map(radius=6.0, cy=22.0, cx=29.0, h=H8, w=W8):
    y, x = np.mgrid[0:h, 0:w].astype(np.float64)
    return (((y - cy) ** 2 + (x - cx) ** 2) <= radius**2).astype(np.float64) * 700.0 + 100.0


S8 = 0.7071**7  # level 8 of the frame's pyramid: cell centre i + 1/2 lies at (i + 1/2) / S8


def to_image_coords(x8, y8):
    """Level-8 pixel-centre coordinates -> image pixel coordinates (the pyramid's geometry,
    :func:`avsm_torch.proto.pyramid.to_frame`)."""
    return (x8 + 0.5) / S8 - 0.5, (y8 + 0.5) / S8 - 0.5


def to_native(xy):
    return (xy[:, 0] + 0.5) * S8 - 0.5, (xy[:, 1] + 0.5) * S8 - 0.5


def cyan_mask(img):
    r, g, b = (img[..., i].astype(int) for i in range(3))
    return (g > 150) & (b > 150) & (r < 100)


# -- heat maps --------------------------------------------------------------------------------


def test_heatmap_shapes_and_dtypes():
    m = np.random.default_rng(0).random((H8, W8))
    for arg in (m, m.astype(np.float32), torch.from_numpy(m)[None, None], torch.from_numpy(m).float()[None]):
        out = viz.heatmap(arg)
        assert out.shape == (H8, W8, 3) and out.dtype == np.uint8
    out = viz.heatmap(m, size=(H0, W0))
    assert out.shape == (H0, W0, 3) and out.dtype == np.uint8


def test_heatmap_colour_scale_is_monotone_and_clipped():
    ramp = np.linspace(0.0, 1.0, 64)[None, :].repeat(2, axis=0)
    rgb = viz.heatmap(ramp)[0].astype(float)
    luminance = rgb @ np.array([0.2126, 0.7152, 0.0722])
    assert np.all(np.diff(luminance) >= -1.0) and luminance[-1] - luminance[0] > 200  # dark -> bright
    lo, hi = viz.heatmap(np.array([[0.0, 1.0]]))[0]
    clipped = viz.heatmap(np.array([[-3.0, 7.0]]))[0]
    np.testing.assert_array_equal(clipped, [lo, hi])
    # a fixed range maps values in that range the same way as [0, 1]
    np.testing.assert_array_equal(viz.heatmap(ramp * 1000.0, vmin=0.0, vmax=1000.0), viz.heatmap(ramp))
    # None: the map's own min / max
    np.testing.assert_array_equal(viz.heatmap(ramp * 5.0 + 2.0, vmin=None, vmax=None), viz.heatmap(ramp))


def test_heatmap_upsampling_keeps_constants_and_ramps():
    out = viz.heatmap(np.full((H8, W8), 0.31), size=(H0, W0))
    assert np.all(out == out[0, 0])
    # a horizontal linear ramp stays monotone along a row after cubic upsampling
    ramp = np.tile(np.linspace(0.0, 1.0, W8), (H8, 1))
    lum = viz.heatmap(ramp, size=(H0, W0))[H0 // 2].astype(float) @ np.array([0.2126, 0.7152, 0.0722])
    assert np.all(np.diff(lum) >= -1.0)


def test_heatmap_bad_input():
    with pytest.raises(ValueError, match="m: expected a map of shape"):
        viz.heatmap(np.zeros((2, 3, 4)))
    with pytest.raises(ValueError, match="m: the map holds NaN"):
        viz.heatmap(np.array([[0.0, np.nan]]))
    with pytest.raises(TypeError, match="m: expected a 2-D numpy array or torch tensor"):
        viz.heatmap([[0.0, 1.0]])
    with pytest.raises(ValueError, match="vmax: expected a value above vmin"):
        viz.heatmap(np.zeros((3, 3)), vmin=1.0, vmax=1.0)
    with pytest.raises(ValueError, match="size"):
        viz.heatmap(np.zeros((3, 3)), size=(0, 5))


# -- isocontours --------------------------------------------------------------------------------


def test_isocontour_of_gaussian_matches_analytic_radius():
    # exp(-r^2 / 2 sigma^2) (min ~ 0, max 1) crosses 0.75 at r0 = sigma * sqrt(2 ln(4/3))
    sigma = 4.0
    r0 = sigma * math.sqrt(2.0 * math.log(4.0 / 3.0))
    m = gaussian_map(sigma)
    native = viz.isocontours(m, 0.75)
    assert len(native) == 1 and np.allclose(native[0][0], native[0][-1])  # one closed curve
    rn = np.hypot(native[0][:, 0] - 29.0, native[0][:, 1] - 22.0)
    up = viz.isocontours(m, 0.75, size=(H0, W0))
    assert len(up) == 1
    x8, y8 = to_native(up[0])
    ru = np.hypot(x8 - 29.0, y8 - 22.0)
    print(f"Gaussian 0.75 contour: analytic r0 = {r0:.4f}; native max |dr| = {np.abs(rn - r0).max():.4f}, "
          f"upsampled 480x640 max |dr| = {np.abs(ru - r0).max():.4f} (level-8 px)")
    assert np.abs(rn - r0).max() < 0.05 * r0  # marching squares on the 4-sigma-wide bump
    assert np.abs(ru - r0).max() < 0.02 * r0  # cubic upsampling first: much closer


def test_isocontour_of_disk_encloses_centre_not_corner():
    m = disk_map()  # raw scale 100..800, rescaled by its own min and max
    contours = viz.isocontours(m, 0.75, size=(H0, W0))
    assert len(contours) == 1
    c = contours[0].astype(np.float32).reshape(-1, 1, 2)
    cx, cy = to_image_coords(29.0, 22.0)
    assert cv2.pointPolygonTest(c, (float(cx), float(cy)), False) > 0
    for corner in ((0.0, 0.0), (W0 - 1.0, H0 - 1.0), (W0 - 1.0, 0.0), (0.0, H0 - 1.0)):
        assert cv2.pointPolygonTest(c, corner, False) < 0
    # the curve stays close to the disk edge (6 level-8 px, about 66 image px)
    x8, y8 = to_native(contours[0])
    r = np.hypot(x8 - 29.0, y8 - 22.0)
    assert 4.5 < r.min() and r.max() < 7.5


def test_isocontour_fixed_range_and_constant_map():
    m = gaussian_map() * 0.6  # peak 0.6 on an absolute [0, 1] scale: never above 0.75
    assert viz.isocontours(m, 0.75, vmin=0.0, vmax=1.0) == []
    assert len(viz.isocontours(m, 0.75)) == 1  # min-max rescaled: peak becomes 1
    assert viz.isocontours(np.full((8, 8), 3.0), 0.75) == []
    with pytest.raises(ValueError, match="threshold"):
        viz.isocontours(m, float("nan"))


# -- overlay ----------------------------------------------------------------------------------------


def grey_image(h=H0, w=W0, level=128):
    return np.full((h, w, 3), level, np.uint8)


def test_overlay_shape_and_contour_position():
    sigma = 4.0
    r0 = sigma * math.sqrt(2.0 * math.log(4.0 / 3.0))
    out = viz.overlay(grey_image(), gaussian_map(sigma))
    assert out.shape == (H0, W0, 3) and out.dtype == np.uint8
    ys, xs = np.nonzero(cyan_mask(out))
    assert len(xs) > 100
    x8, y8 = to_native(np.stack([xs, ys], axis=1).astype(float))
    r = np.hypot(x8 - 29.0, y8 - 22.0)
    assert np.all(np.abs(r - r0) < 0.4)  # the drawn line (a few px wide) follows the level set
    # the heat map is brightest at the peak
    lum = out.astype(float) @ np.array([0.2126, 0.7152, 0.0722])
    cx, cy = (int(round(v)) for v in to_image_coords(29.0, 22.0))
    assert lum[cy, cx] > lum[5, 5] + 50


def test_overlay_without_contour_and_alpha():
    img = grey_image()
    m = gaussian_map()
    assert not cyan_mask(viz.overlay(img, m, contour=False)).any()
    np.testing.assert_array_equal(viz.overlay(img, m, alpha=0.0, contour=False), img)
    full = viz.overlay(img, m, alpha=1.0, contour=False)
    np.testing.assert_array_equal(full, viz.heatmap(m, size=(H0, W0), vmin=None, vmax=None))


def test_overlay_bad_input():
    with pytest.raises(TypeError, match="image: expected dtype uint8"):
        viz.overlay(np.zeros((10, 10, 3), np.float32), np.zeros((4, 4)))
    with pytest.raises(ValueError, match="image: expected shape"):
        viz.overlay(np.zeros((10, 10), np.uint8), np.zeros((4, 4)))
    with pytest.raises(ValueError, match="alpha"):
        viz.overlay(grey_image(10, 10), np.zeros((4, 4)), alpha=1.5)


# -- panel --------------------------------------------------------------------------------------------


def test_panel_grid_labels_and_selected_contours():
    frame = grey_image(256, 512, 90)
    names = ["I", "C", "O", "M", "A", "VSM", "ASM", "AVSM1"]
    maps = {n: gaussian_map(3.0 + i * 0.3, h=23, w=46, cy=11, cx=23) * (1000.0 if len(n) == 1 else 1.0) for i, n in enumerate(names)}
    out = viz.panel(frame, maps, ncols=3, tile_width=320, contours=["AVSM1"], ranges={"VSM": (0, 1), "ASM": (0, 1), "AVSM1": (0, 1)})
    th, tw = 160, 320
    assert out.shape == (3 * th, 3 * tw, 3) and out.dtype == np.uint8
    for i, name in enumerate(["frame"] + names):
        r, c = divmod(i, 3)
        tile = out[r * th : (r + 1) * th, c * tw : (c + 1) * tw]
        assert (tile[:24, :80] > 200).all(axis=2).any(), f"no label text in tile {name}"
        assert cyan_mask(tile).any() == (name == "AVSM1"), name


def test_panel_tiles_show_maps_where_the_overlay_does():
    """A level-8 bump lands on a panel tile where it lands on the full-size overlay, scaled by the
    tile's size: the tiles use the frame's pyramid geometry, not the tile's own."""
    frame = grey_image(256, 512, 90)
    m = gaussian_map(1.5, h=25, w=47, cy=18.0, cx=40.0)  # level 8 of 256 x 512
    full = viz.heatmap(m, size=(256, 512)).astype(float) @ np.array([0.2126, 0.7152, 0.0722])
    out = viz.panel(frame, {"A": m}, ncols=2, tile_width=320)
    tile = out[:160, 320:640].astype(float) @ np.array([0.2126, 0.7152, 0.0722])
    fy, fx = np.unravel_index(full.argmax(), full.shape)
    ty, tx = np.unravel_index(tile[30:].argmax(), tile[30:].shape)  # below the label
    ty += 30
    want = ((18.5 / 0.7071**7 - 0.5), (40.5 / 0.7071**7 - 0.5))  # the cell centre on the frame
    assert abs(fy - want[0]) <= 1 and abs(fx - want[1]) <= 1
    assert abs((ty + 0.5) * 256 / 160 - 0.5 - want[0]) <= 2 and abs((tx + 0.5) * 512 / 320 - 0.5 - want[1]) <= 2


def test_panel_layout_and_errors():
    frame = grey_image(100, 200)
    out = viz.panel(frame, {"a": np.zeros((5, 9))}, ncols=4, tile_width=101)
    assert out.shape == (50, 200, 3)  # two tiles in one row; width rounded down to even
    with pytest.raises(ValueError, match="contours: names not in maps"):
        viz.panel(frame, {"a": np.zeros((5, 9))}, contours=["b"])
    with pytest.raises(ValueError, match="ncols"):
        viz.panel(frame, {}, ncols=0)
    with pytest.raises(ValueError, match=r"maps\['a'\]: the map holds NaN"):
        viz.panel(frame, {"a": np.full((5, 9), np.nan)})


# -- timeline -------------------------------------------------------------------------------------------


def test_threshold_crossings():
    up, down = viz.threshold_crossings([0.1, 0.8, 0.9, 0.5, 0.75, 0.76, 0.2], 0.75)
    assert up.tolist() == [1, 5] and down.tolist() == [3, 6]
    up, down = viz.threshold_crossings([0.9, 0.9], 0.75)
    assert up.tolist() == [0] and down.tolist() == []


def test_timeline_plot(tmp_path):
    t = np.arange(60) / 10.0
    peaks = {"VSM": 0.5 + 0.4 * np.sin(t), "ASM": np.where((t > 2) & (t < 4), 0.95, 0.2), "AVSM1": 0.3 + 0.1 * t}
    p = viz.timeline_plot(tmp_path / "timeline.png", peaks, rate=10.0)
    img = cv2.imread(str(p))
    assert img is not None and img.shape == (400, 1000, 3)
    assert [q.name for q in tmp_path.iterdir()] == ["timeline.png"]


def test_timeline_plot_errors_leave_no_file(tmp_path):
    with pytest.raises(ValueError, match=r"peaks\['x'\]: holds NaN"):
        viz.timeline_plot(tmp_path / "t.png", {"x": [0.1, float("nan")]}, rate=10.0)
    with pytest.raises(ValueError, match="peaks"):
        viz.timeline_plot(tmp_path / "t.png", {}, rate=10.0)
    with pytest.raises(ValueError, match="rate"):
        viz.timeline_plot(tmp_path / "t.png", {"x": [0.1]}, rate=0)
    assert list(tmp_path.iterdir()) == []


def test_isocontours_equal_full_grid_tracing():
    # the bounding-box shortcut must give the very lines of marching squares on the whole grid
    import contourpy

    rng = np.random.default_rng(3)
    m = sum(gaussian_map(rng.uniform(1.5, 4), cy=rng.uniform(0, H8), cx=rng.uniform(0, W8)) for _ in range(4))
    m = m + 0.05 * rng.random((H8, W8))
    for thr in (0.3, 0.75, 0.95):
        got = viz.isocontours(m, thr, size=(120, 160))
        u = viz._unit(viz._upsample(viz._as_map(m), (120, 160)), m.min(), m.max())
        full = contourpy.contour_generator(z=u, name="serial", line_type="Separate").lines(thr)
        key = lambda lines: sorted(tuple(np.round(np.asarray(c), 9).ravel()) for c in lines)
        assert len(got) == len(full) and key(got) == key(full)


def test_heatmap_is_opencv_inferno_in_rgb():
    m = np.random.default_rng(5).random((30, 40))
    want = cv2.cvtColor(cv2.applyColorMap(np.rint(m * 255).astype(np.uint8), cv2.COLORMAP_INFERNO), cv2.COLOR_BGR2RGB)
    np.testing.assert_array_equal(viz.heatmap(m), want)
