"""Display of saliency maps: heat maps, overlays with the 0.75 isocontour, panels, timelines.

Images are RGB uint8 numpy arrays (H, W, 3) in and out; maps are 2-D (numpy or torch; a
(1, h, w) or (1, 1, h, w) tensor is accepted) at their native resolution, usually pyramid
level 8. Upsampling to the frame uses the project's MATLAB-exact cubic resize with the pyramid's
geometry (:func:`avsm_torch.proto.pyramid.to_frame`: a map whose size is a level of the frame's
half-octave pyramid is placed where that level lies on the frame, not stretched over it as
ALGORITHM.md §10's size form would; other maps use the size form); values are clipped to the
colour range for display only.

Value range. ``vmin``/``vmax`` set the range mapped to the colour scale and, for contours, to
[0, 1]. ``None`` (the default of :func:`overlay` and :func:`isocontours`) rescales by the
native map's own minimum and maximum ("the [0, 1]-rescaled map", right for raw-scale maps such
as ``russell2014``'s saliency). For maps that already lie in [0, 1] (VSM, ASM, AVSM1–2, AVSM3
rescaled) pass ``vmin=0, vmax=1`` so that 0.75 keeps its absolute meaning.

Contours. ALGORITHM.md §10 thresholds at the native level-8 resolution; for drawing on the
frame this module draws the isocontour of the **upsampled** (cubic, then rescaled) map at the
threshold, traced with sub-pixel marching squares (contourpy). It differs from the native
thresholded region only by the interpolation between level-8 samples.
"""
from __future__ import annotations

import io
import math
import os
from pathlib import Path
from typing import Any, Collection, Dict, List, Mapping, Optional, Sequence, Tuple, Union

import cv2
import numpy as np

from .io.writers import atomic_write_bytes, check_rgb

__all__ = [
    "CONTOUR_COLOR",
    "heatmap",
    "isocontours",
    "draw_contours",
    "overlay",
    "panel",
    "threshold_crossings",
    "timeline_plot",
]

PathLike = Union[str, "os.PathLike[str]"]

#: Colour of the isocontour (RGB): cyan, drawn over a black outline; it stands out on both
#: the dark and the bright end of the inferno heat map and on natural images.
CONTOUR_COLOR: Tuple[int, int, int] = (0, 255, 255)
_COLORMAP = cv2.COLORMAP_INFERNO
# The colormap as a (256, 3) RGB table, built once (cheaper than applyColorMap per frame).
_LUT = np.ascontiguousarray(
    cv2.applyColorMap(np.arange(256, dtype=np.uint8).reshape(256, 1), _COLORMAP)[:, 0, ::-1]
)


def _as_map(m: Any, name: str = "m") -> np.ndarray:
    """(h, w) float64 numpy copy of a numpy/torch map; checks rank and finiteness."""
    if hasattr(m, "detach") and hasattr(m, "cpu"):
        m = m.detach().cpu().double().numpy()
    if not isinstance(m, np.ndarray):
        raise TypeError(f"{name}: expected a 2-D numpy array or torch tensor, got {type(m).__name__}")
    if m.ndim >= 2 and int(np.prod(m.shape[:-2])) == 1:
        m = m.reshape(m.shape[-2:])
    if m.ndim != 2 or m.shape[0] < 1 or m.shape[1] < 1:
        raise ValueError(f"{name}: expected a map of shape (h, w) (or (1, h, w), (1, 1, h, w)), got {m.shape}")
    if not (np.issubdtype(m.dtype, np.floating) or np.issubdtype(m.dtype, np.integer)):
        raise TypeError(f"{name}: expected a numeric map, got dtype {m.dtype}")
    m = m.astype(np.float64)
    if not np.isfinite(m).all():
        raise ValueError(f"{name}: the map holds NaN or infinite values")
    return m


def _check_size(size: Any, name: str = "size") -> Tuple[int, int]:
    try:
        h, w = (int(s) for s in size)
    except (TypeError, ValueError):
        raise ValueError(f"{name}: expected (H, W), got {size!r}") from None
    if h < 1 or w < 1 or (h, w) != tuple(size):
        raise ValueError(f"{name}: expected (H, W) with positive integers, got {size!r}")
    return h, w


def _upsample(m: np.ndarray, size: Optional[Tuple[int, int]], frame_size: Optional[Tuple[int, int]] = None) -> np.ndarray:
    """MATLAB-exact cubic resampling of the last two dims onto the grid ``size`` with the
    pyramid's geometry (:func:`avsm_torch.proto.pyramid.to_frame`; ``frame_size``: the frame the map
    belongs to when ``size`` is a rescaled view of it). Identity when the size is the same."""
    if size is None or tuple(size) == m.shape[-2:]:
        return m
    import torch

    from .proto.pyramid import to_frame  # the project's MATLAB-exact resampling, level geometry

    # float32 is ample for display and contours, and about twice as fast as float64
    x = torch.from_numpy(np.ascontiguousarray(m, dtype=np.float32))
    return to_frame(x, (int(size[0]), int(size[1])), frame_size=frame_size).numpy().astype(np.float64)


def _upsample_many(
    maps: Mapping[str, np.ndarray], size: Tuple[int, int], frame_size: Optional[Tuple[int, int]] = None
) -> Dict[str, np.ndarray]:
    """:func:`_upsample` of several maps, one batched resize per distinct native size."""
    groups: Dict[Tuple[int, int], List[str]] = {}
    for name, a in maps.items():
        groups.setdefault(a.shape, []).append(name)
    out: Dict[str, np.ndarray] = {}
    for names in groups.values():
        up = _upsample(np.stack([maps[n] for n in names]), size, frame_size)
        for n, u in zip(names, up):
            out[n] = u
    return out


def _range(m: np.ndarray, vmin: Optional[float], vmax: Optional[float]) -> Tuple[float, float]:
    """The value range mapped to [0, 1]: given bounds, or the native map's min and max."""
    lo = float(m.min()) if vmin is None else float(vmin)
    hi = float(m.max()) if vmax is None else float(vmax)
    if not (math.isfinite(lo) and math.isfinite(hi)):
        raise ValueError(f"vmin, vmax: expected finite bounds, got {vmin}, {vmax}")
    if vmin is not None and vmax is not None and hi <= lo:
        raise ValueError(f"vmax: expected a value above vmin = {lo}, got {hi}")
    return lo, hi


def _unit(m: np.ndarray, lo: float, hi: float) -> np.ndarray:
    """``(m - lo) / (hi - lo)``; all zeros for a constant map (no contour, no NaN)."""
    span = hi - lo
    if span <= 1e-12 * max(1.0, abs(hi), abs(lo)):
        return np.zeros_like(m)
    return (m - lo) / span


def _colorize(u: np.ndarray) -> np.ndarray:
    g = np.rint(np.clip(u, 0.0, 1.0) * 255.0).astype(np.uint8)
    return np.take(_LUT, g, axis=0)


def heatmap(
    m: Any,
    size: Optional[Tuple[int, int]] = None,
    vmin: Optional[float] = 0.0,
    vmax: Optional[float] = 1.0,
) -> np.ndarray:
    """Colour a map with the perceptual ``inferno`` colormap.

    Args:
        m: the map (h, w).
        size: output ``(H, W)``; the map is upsampled with the MATLAB-exact cubic resize
            (default: the map's own size).
        vmin, vmax: values shown as the darkest and brightest colour (clipped outside);
            ``None`` takes the native map's minimum / maximum.

    Returns:
        (H, W, 3) uint8 RGB.

    Examples:
        >>> heatmap(np.random.rand(12, 16), size=(48, 64)).shape
        (48, 64, 3)
    """
    a = _as_map(m)
    lo, hi = _range(a, vmin, vmax)
    up = _upsample(a, None if size is None else _check_size(size))
    return _colorize(_unit(up, lo, hi))


def _contours_of_unit(u: np.ndarray, threshold: float) -> List[np.ndarray]:
    """Marching-squares isolines of ``u`` at ``threshold``, in (x, y) pixel coordinates.

    Only the bounding box of the pixels above the level, grown by one pixel, is traced: every
    cell the level crosses has a corner above it, so the lines are the same as on the whole
    grid, at the cost of the salient region only.
    """
    import contourpy

    above = u > threshold
    rows = np.flatnonzero(above.any(axis=1))  # (a level exactly on a plateau is not traced)
    if rows.size == 0 or above.all():
        return []
    cols = np.flatnonzero(above.any(axis=0))
    r0, r1 = max(0, int(rows[0]) - 1), min(u.shape[0], int(rows[-1]) + 2)
    c0, c1 = max(0, int(cols[0]) - 1), min(u.shape[1], int(cols[-1]) + 2)
    sub = np.ascontiguousarray(u[r0:r1, c0:c1])
    if min(sub.shape) < 2:  # a map one pixel high or wide has no cells to trace
        return []
    gen = contourpy.contour_generator(z=sub, name="serial", line_type="Separate")
    offset = np.array([c0, r0], dtype=np.float64)
    return [np.asarray(line, dtype=np.float64) + offset for line in gen.lines(float(threshold)) if len(line) >= 2]


def isocontours(
    m: Any,
    threshold: float = 0.75,
    size: Optional[Tuple[int, int]] = None,
    vmin: Optional[float] = None,
    vmax: Optional[float] = None,
) -> List[np.ndarray]:
    """Isocontour polylines of the rescaled (and upsampled) map at ``threshold``.

    The map is upsampled to ``size`` (cubic, MATLAB-exact), mapped to [0, 1] with
    ``vmin``/``vmax`` (default: its native min and max) and traced at ``threshold`` with
    sub-pixel marching squares.

    Args:
        m: the map (h, w).
        threshold: level in the rescaled map (default 0.75, ALGORITHM.md §10).
        size: ``(H, W)`` of the image the contours are for (default the map's size).
        vmin, vmax: value range mapped to [0, 1].

    Returns:
        A list of (N, 2) float64 arrays of ``(x, y)`` image pixel coordinates (pixel centres
        at integers, x to the right, y down). A closed contour repeats its first point at the
        end; a contour cut by the image border is open.

    Examples:
        >>> yy, xx = np.mgrid[:32, :48]
        >>> disk = np.exp(-((yy - 16.0) ** 2 + (xx - 24.0) ** 2) / 40.0)
        >>> [c.shape[1] for c in isocontours(disk, 0.5)]
        [2]
    """
    a = _as_map(m)
    if isinstance(threshold, bool) or not isinstance(threshold, (int, float, np.integer, np.floating)):
        raise TypeError(f"threshold: expected a number, got {type(threshold).__name__}")
    if not math.isfinite(float(threshold)):
        raise ValueError(f"threshold: expected a finite level, got {threshold}")
    lo, hi = _range(a, vmin, vmax)
    up = _upsample(a, None if size is None else _check_size(size))
    return _contours_of_unit(_unit(up, lo, hi), float(threshold))


def draw_contours(
    image: np.ndarray,
    contours: Sequence[np.ndarray],
    color: Tuple[int, int, int] = CONTOUR_COLOR,
    thickness: Optional[int] = None,
) -> np.ndarray:
    """Draw polylines (as from :func:`isocontours`) on a copy of ``image``.

    The curves are rasterised once, one pixel wide at sub-pixel precision, and widened by
    morphological dilation: ``thickness`` pixels of ``color`` over a black outline one pixel
    wider on each side (OpenCV's thick or anti-aliased polylines cost 10-100x more on the
    long contours of a noisy map). ``thickness`` defaults to ``max(2, min(H, W) // 128)``.

    Args:
        image: (H, W, 3) uint8 RGB.
        contours: (N, 2) arrays of (x, y) pixel coordinates.
        color: RGB of the curves.
        thickness: line width in pixels.

    Returns:
        A new (H, W, 3) uint8 image.

    Examples:
        >>> yy, xx = np.mgrid[:32, :48]
        >>> disk = np.exp(-((yy - 16.0) ** 2 + (xx - 24.0) ** 2) / 40.0)
        >>> out = draw_contours(np.zeros((32, 48, 3), np.uint8), isocontours(disk, 0.5))
        >>> out.shape, bool(out.any())
        ((32, 48, 3), True)
    """
    img = check_rgb(image, "image").copy()
    t = max(2, min(img.shape[:2]) // 128) if thickness is None else int(thickness)
    if t < 1:
        raise ValueError(f"thickness: expected >= 1, got {thickness}")
    shift = 4
    pts = [np.rint(c * (1 << shift)).astype(np.int32).reshape(-1, 1, 2) for c in contours if len(c) >= 2]
    if not pts:
        return img
    line = np.zeros(img.shape[:2], np.uint8)
    cv2.polylines(line, pts, False, 255, 1, cv2.LINE_8, shift)
    outline = cv2.dilate(line, cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (t + 2, t + 2)))
    if t > 1:
        line = cv2.dilate(line, cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (t, t)))
    img[outline > 0] = 0
    img[line > 0] = np.asarray(color, np.uint8)
    return img


def overlay(
    image: np.ndarray,
    m: Any,
    threshold: float = 0.75,
    alpha: float = 0.45,
    vmin: Optional[float] = None,
    vmax: Optional[float] = None,
    contour: bool = True,
) -> np.ndarray:
    """Heat map blended over ``image`` with the isocontour at ``threshold``.

    The map is upsampled to the image size (cubic, MATLAB-exact), mapped to [0, 1] with
    ``vmin``/``vmax`` (default: the native map's min and max, "the [0, 1]-rescaled map"),
    coloured (clipped for display) and blended with weight ``alpha``; the contour of the
    **upsampled** rescaled map at ``threshold`` is drawn in :data:`CONTOUR_COLOR`.

    Args:
        image: (H, W, 3) uint8 RGB.
        m: the map (h, w), any resolution.
        threshold: contour level in the rescaled map (default 0.75).
        alpha: heat-map weight in [0, 1].
        vmin, vmax: value range mapped to [0, 1] (``0, 1`` for VSM/ASM/AVSM maps).
        contour: draw the isocontour (default True).

    Returns:
        (H, W, 3) uint8 RGB.

    Examples:
        >>> yy, xx = np.mgrid[:32, :48]
        >>> disk = np.exp(-((yy - 16.0) ** 2 + (xx - 24.0) ** 2) / 40.0)
        >>> overlay(np.zeros((32, 48, 3), np.uint8), disk).shape
        (32, 48, 3)
    """
    img = check_rgb(image, "image")
    if not (isinstance(alpha, (int, float)) and 0.0 <= float(alpha) <= 1.0):
        raise ValueError(f"alpha: expected a weight in [0, 1], got {alpha!r}")
    a = _as_map(m)
    lo, hi = _range(a, vmin, vmax)
    u = _unit(_upsample(a, img.shape[:2]), lo, hi)
    heat = _colorize(u)
    out = cv2.addWeighted(img, 1.0 - float(alpha), heat, float(alpha), 0.0)
    if contour:
        out = draw_contours(out, _contours_of_unit(u, threshold))
    return out


def _label(tile: np.ndarray, text: str) -> None:
    """Write ``text`` in the top-left corner of ``tile`` (in place), white on a dark box."""
    scale = max(0.4, tile.shape[0] / 320.0)
    thick = max(1, int(round(scale * 1.5)))
    (tw, th), base = cv2.getTextSize(text, cv2.FONT_HERSHEY_SIMPLEX, scale, thick)
    pad = max(2, th // 3)
    cv2.rectangle(tile, (0, 0), (min(tile.shape[1] - 1, tw + 2 * pad), th + base + 2 * pad), (0, 0, 0), -1)
    cv2.putText(tile, text, (pad, th + pad), cv2.FONT_HERSHEY_SIMPLEX, scale, (255, 255, 255), thick, cv2.LINE_AA)


def panel(
    frame: np.ndarray,
    maps: Mapping[str, Any],
    ncols: int = 3,
    tile_width: int = 320,
    contours: Collection[str] = (),
    threshold: float = 0.75,
    ranges: Optional[Mapping[str, Tuple[float, float]]] = None,
    frame_label: str = "frame",
) -> np.ndarray:
    """The frame and the named maps side by side in a labelled grid.

    Tiles are filled row by row: the frame first, then the maps in the mapping's order, each
    drawn as a heat map at the tile size (cubic upsampling with the geometry of the frame's
    pyramid, so a tile shows each map where it lies on the frame tile). Empty cells are black.

    Args:
        frame: (H, W, 3) uint8 RGB.
        maps: name → map (h, w); the name is the tile's label.
        ncols: tiles per row.
        tile_width: width of every tile in pixels; the height follows the frame's aspect
            ratio. Both are rounded to even numbers (video encoders want even sizes).
        contours: names of the maps (e.g. the fusion maps) that get the isocontour at
            ``threshold``.
        threshold: contour level in the rescaled map (default 0.75).
        ranges: name → ``(vmin, vmax)`` for maps on a fixed scale (e.g. ``(0, 1)`` for VSM,
            ASM, AVSM1); other maps are shown by their own min and max.
        frame_label: label of the frame tile.

    Returns:
        (rows · tile_h, cols · tile_w, 3) uint8 RGB with ``cols = min(ncols, 1 + len(maps))``.

    Examples:
        >>> yy, xx = np.mgrid[:32, :48]
        >>> disk = np.exp(-((yy - 16.0) ** 2 + (xx - 24.0) ** 2) / 40.0)
        >>> panel(np.zeros((32, 48, 3), np.uint8), {"avsm1": disk, "audio": disk}, ncols=3, tile_width=96).shape
        (64, 288, 3)
    """
    img = check_rgb(frame, "frame")
    if not isinstance(maps, Mapping):
        raise TypeError(f"maps: expected a mapping name -> map, got {type(maps).__name__}")
    if isinstance(ncols, bool) or not isinstance(ncols, int) or ncols < 1:
        raise ValueError(f"ncols: expected an integer >= 1, got {ncols!r}")
    if isinstance(tile_width, bool) or not isinstance(tile_width, int) or tile_width < 16:
        raise ValueError(f"tile_width: expected an integer >= 16, got {tile_width!r}")
    unknown = set(contours) - set(maps)
    if unknown:
        raise ValueError(f"contours: names not in maps: {sorted(unknown)}")
    ranges = {} if ranges is None else dict(ranges)
    tw = tile_width - tile_width % 2
    th = max(2, int(round(tw * img.shape[0] / img.shape[1])))
    th -= th % 2
    tiles = [cv2.resize(img, (tw, th), interpolation=cv2.INTER_AREA)]
    _label(tiles[0], frame_label)
    natives = {name: _as_map(m, f"maps[{name!r}]") for name, m in maps.items()}
    ups = _upsample_many(natives, (th, tw), frame_size=(img.shape[0], img.shape[1]))
    for name, a in natives.items():
        vmin, vmax = ranges.get(name, (None, None))
        lo, hi = _range(a, vmin, vmax)
        u = _unit(ups[name], lo, hi)
        tile = _colorize(u)
        if name in contours:
            tile = draw_contours(tile, _contours_of_unit(u, threshold), thickness=2)
        _label(tile, str(name))
        tiles.append(tile)
    cols = min(ncols, len(tiles))
    rows = -(-len(tiles) // cols)
    out = np.zeros((rows * th, cols * tw, 3), np.uint8)
    for i, tile in enumerate(tiles):
        r, c = divmod(i, cols)
        out[r * th : (r + 1) * th, c * tw : (c + 1) * tw] = tile
    return out


def threshold_crossings(values: Sequence[float], threshold: float = 0.75) -> Tuple[np.ndarray, np.ndarray]:
    """Frames where a series crosses ``threshold``.

    Args:
        values: the per-frame series.
        threshold: the level (0.75).

    Returns:
        ``(up, down)`` int arrays: ``up`` holds the frames k with ``v[k] > threshold`` whose
        predecessor is ``<= threshold`` (frame 0 counts when it starts above), ``down`` the
        frames k with ``v[k] <= threshold`` whose predecessor is above.

    Examples:
        >>> up, down = threshold_crossings([0.2, 0.9, 0.8, 0.1, 0.95])
        >>> up.tolist(), down.tolist()
        ([1, 4], [3])
    """
    v = np.asarray(values, dtype=np.float64).reshape(-1)
    above = v > float(threshold)
    prev = np.concatenate([[False], above[:-1]])
    return np.flatnonzero(above & ~prev), np.flatnonzero(~above & prev)


def _peak_series(peaks: Mapping[str, Sequence[float]], name: str) -> Dict[str, np.ndarray]:
    """name → finite float64 series of at least one value (checked)."""
    if not isinstance(peaks, Mapping) or len(peaks) == 0:
        raise ValueError(f"{name}: expected a non-empty mapping name -> sequence of per-frame peaks")
    series: Dict[str, np.ndarray] = {}
    for key, vals in peaks.items():
        v = np.asarray(vals, dtype=np.float64).reshape(-1)
        if v.size == 0:
            raise ValueError(f"{name}[{key!r}]: expected at least one value")
        if not np.isfinite(v).all():
            raise ValueError(f"{name}[{key!r}]: holds NaN or infinite values")
        series[str(key)] = v
    return series


def _plot_crossings(ax: Any, series: Mapping[str, np.ndarray], rate: float, start: float, threshold: float) -> None:
    """Each series over time with ▲/▽ at its threshold crossings, and the dashed threshold line."""
    for name, v in series.items():
        t = start + np.arange(v.size) / rate
        (line,) = ax.plot(t, v, lw=1.4, label=name)
        up, down = threshold_crossings(v, threshold)
        ax.plot(t[up], v[up], "^", color=line.get_color(), ms=7)
        ax.plot(t[down], v[down], "v", mfc="none", color=line.get_color(), ms=7)
    ax.axhline(threshold, color="0.3", ls="--", lw=1.0, label=f"threshold {threshold:g}")


def timeline_plot(
    path: PathLike,
    peaks: Mapping[str, Sequence[float]],
    rate: float,
    threshold: float = 0.75,
    start: float = 0.0,
    title: Optional[str] = None,
    channels: Optional[Mapping[str, Sequence[float]]] = None,
) -> Path:
    """Plot each map's peak salience over time and save it atomically as a PNG.

    Frame k is drawn at ``start + k / rate`` seconds. A dashed line marks ``threshold``;
    filled triangles (▲) mark the frames where a series rises above it, hollow ones (▽) where
    it falls back (:func:`threshold_crossings`). With ``channels`` a second panel below shows
    each channel's per-frame peak conspicuity divided by its maximum over the clip (the
    ``timeline.png`` of ``avsm run``).

    Args:
        path: the output ``.png``.
        peaks: name → per-frame peak values.
        rate: analysis frames per second.
        threshold: the salience threshold (default 0.75).
        start: time of frame 0 in seconds.
        title: optional figure title.
        channels: optional channel name → per-frame peak conspicuity (raw scale).

    Returns:
        The path written.

    Examples:
        >>> import os, tempfile
        >>> path = timeline_plot(os.path.join(tempfile.mkdtemp(), "t.png"), {"avsm1": [0.2, 0.9, 0.4]}, rate=10.0)
        >>> path.name
        't.png'
    """
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    series = _peak_series(peaks, "peaks")
    if isinstance(rate, bool) or not isinstance(rate, (int, float)) or not (math.isfinite(rate) and rate > 0):
        raise ValueError(f"rate: expected a positive number of frames per second, got {rate!r}")
    chans = None if channels is None else _peak_series(channels, "channels")

    if chans is None:
        fig = Figure(figsize=(10, 4), dpi=100)
        FigureCanvasAgg(fig)
        ax = fig.add_subplot(1, 1, 1)
        _plot_crossings(ax, series, rate, start, threshold)
        ax.set_xlabel("time (s)")
        ax.set_ylabel("peak salience")
        if title:
            ax.set_title(title)
        ax.grid(True, alpha=0.3)
        ax.legend(loc="upper right", fontsize=8, ncol=min(4, len(series) + 1))
    else:
        fig = Figure(figsize=(12, 6), dpi=100)
        FigureCanvasAgg(fig)
        ax = fig.add_subplot(2, 1, 1)
        low = fig.add_subplot(2, 1, 2, sharex=ax)
        _plot_crossings(ax, series, rate, start, threshold)
        ax.set_ylabel("peak of the map")
        ax.set_ylim(-0.03, 1.05)
        if title:
            ax.set_title(title)
        ax.grid(True, alpha=0.3)
        ax.legend(loc="center left", bbox_to_anchor=(1.01, 0.5), fontsize=8)
        for name, v in chans.items():
            peak = float(v.max())
            t = start + np.arange(v.size) / rate
            low.plot(t, v / peak if peak > 0 else v, lw=1.2, label=f"{name} (max {peak:.3g})")
        low.set_xlabel("time (s)")
        low.set_ylabel("channel peak / clip max")
        low.set_ylim(-0.03, 1.05)
        low.grid(True, alpha=0.3)
        low.legend(loc="center left", bbox_to_anchor=(1.01, 0.5), fontsize=8)
    fig.tight_layout()
    buf = io.BytesIO()
    fig.savefig(buf, format="png")
    return atomic_write_bytes(path, buf.getvalue())
