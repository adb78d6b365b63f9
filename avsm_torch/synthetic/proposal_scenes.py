"""Generated scenes with exact object boxes, for measuring region proposals.

A scene is a background (plain, or blurred noise with a colour cast), optional *distractors*
(patches of fine texture of object size whose mean colour equals the background's, feathered
into it: salient to the orientation channel, but no object) and 1-6 objects (rectangles,
ellipses, rounded squares) of a uniform colour that differs from the local background by a
*contrast* along a random colour direction, lighter or darker. Some objects are *dim* (low
contrast); in the cluttered settings some are placed touching or partly hidden by another.

The ground-truth box of an object is the extent of its *visible* pixels (a pixel i spans
[i, i + 1)), xyxy in input pixels. Panoramas (``wrap``) have circular columns (the background is
periodic too) and at least one object across the 0/360° seam; its box is reported unwrapped: x1 in
[0, W), x2 > W.

:data:`SETTINGS` names the settings of ``python tools/bench.py proposals``; :func:`make_scene`
draws scene ``seed`` of a setting. The same (setting, seed) always gives the same scene.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, replace
from typing import Dict, List, Optional, Tuple

import numpy as np

__all__ = ["SceneSetting", "SETTINGS", "make_scene", "box_iou_wrapped"]


@dataclass(frozen=True)
class SceneSetting:
    """How the scenes of one benchmark setting are drawn.

    Attributes:
        name: the setting's name.
        size: (H, W) in pixels.
        background: ``"plain"`` (a flat colour with grain) or ``"textured"`` (blurred noise at two
            scales, grain, a random colour cast).
        n_objects: (lo, hi), inclusive: objects per scene.
        side_frac: (lo, hi): an object's longer side as a fraction of the image's short side,
            drawn log-uniformly.
        contrast: (lo, hi): colour distance of an ordinary object from its local background.
        dim_prob: probability that an object is dim, with a contrast from ``dim_contrast``.
        dim_contrast: (lo, hi) of dim objects.
        distractors: (lo, hi), inclusive: feathered texture patches per scene (no objects).
        touch_prob: probability that an object is placed touching or partly overlapping an earlier
            one (drawn over it); otherwise objects keep a gap of 3 pixels.
        wrap: equirectangular panorama: circular columns, one object across the seam.
    """

    name: str
    size: Tuple[int, int]
    background: str = "textured"
    n_objects: Tuple[int, int] = (1, 5)
    side_frac: Tuple[float, float] = (0.08, 0.25)
    contrast: Tuple[float, float] = (0.25, 0.7)
    dim_prob: float = 0.0
    dim_contrast: Tuple[float, float] = (0.12, 0.22)
    distractors: Tuple[int, int] = (0, 0)
    touch_prob: float = 0.0
    wrap: bool = False

    def at(self, size: Tuple[int, int]) -> "SceneSetting":
        """The same setting at another frame size (named ``name@HxW``)."""
        base = self.name.split("@")[0]
        return replace(self, size=(int(size[0]), int(size[1])), name=f"{base}@{size[0]}x{size[1]}")


_CLUTTER = dict(
    background="textured",
    n_objects=(2, 6),
    side_frac=(0.05, 0.45),
    contrast=(0.25, 0.7),
    dim_prob=0.3,
    distractors=(3, 8),
    touch_prob=0.4,
)

#: The benchmark's settings. ``textured`` is the new-user test of issue 12 (1-5 objects of 8-25 %
#: of the short side, some dim); ``cluttered`` adds distractor patches, touching and partly hidden
#: objects, and sizes from 5 to 45 % of the short side.
SETTINGS: Dict[str, SceneSetting] = {
    "plain": SceneSetting("plain", (240, 320), background="plain", side_frac=(0.08, 0.3)),
    "textured": SceneSetting("textured", (240, 320), dim_prob=0.25),
    "cluttered": SceneSetting("cluttered", (240, 320), **_CLUTTER),
    "cluttered@480x640": SceneSetting("cluttered@480x640", (480, 640), **_CLUTTER),
    "cluttered@512x1024": SceneSetting("cluttered@512x1024", (512, 1024), **_CLUTTER),
    "panorama": SceneSetting("panorama", (256, 512), **{**_CLUTTER, "distractors": (2, 5), "wrap": True}),
}


def _noise(rng: np.random.Generator, h: int, w: int, cell: float, wrap: bool) -> np.ndarray:
    """(h, w, 3) smooth zero-mean noise: a random grid of ``cell`` pixels, bilinear (periodic columns if wrap)."""
    gw = max(2, int(round(w / cell))) if wrap else int(math.ceil(w / cell)) + 2
    gh = int(math.ceil(h / cell)) + 2
    grid = rng.standard_normal((gh, gw, 3))
    cw = w / gw if wrap else cell
    y = (np.arange(h) + 0.5) / cell
    x = (np.arange(w) + 0.5) / cw
    y0 = np.floor(y).astype(int)
    x0 = np.floor(x).astype(int)
    fy = (y - y0)[:, None, None]
    fx = (x - x0)[None, :, None]
    x1 = (x0 + 1) % gw if wrap else x0 + 1
    g00 = grid[y0][:, x0]
    g01 = grid[y0][:, x1]
    g10 = grid[y0 + 1][:, x0]
    g11 = grid[y0 + 1][:, x1]
    return (g00 * (1 - fx) + g01 * fx) * (1 - fy) + (g10 * (1 - fx) + g11 * fx) * fy


def _background(rng: np.random.Generator, s: SceneSetting) -> np.ndarray:
    h, w = s.size
    base = rng.uniform(0.3, 0.7, 3)
    img = np.broadcast_to(base, (h, w, 3)).copy()
    if s.background == "textured":
        short = min(h, w)
        img += 0.10 * _noise(rng, h, w, short / 6.0, s.wrap)
        img += 0.04 * _noise(rng, h, w, max(3.0, short / 40.0), s.wrap)
        img *= 1.0 + rng.uniform(-0.15, 0.15, 3)  # the colour cast
    elif s.background != "plain":
        raise ValueError(f"background: expected 'plain' or 'textured', got {s.background!r}")
    img += 0.03 * (rng.random((h, w, 3)) - 0.5)
    return img


def _coords(h: int, w: int, cx: float, cy: float, wrap: bool) -> Tuple[np.ndarray, np.ndarray]:
    """Pixel-centre offsets from (cx, cy): dx (1, w) (circular if wrap), dy (h, 1)."""
    dx = np.arange(w)[None, :] + 0.5 - cx
    if wrap:
        dx = np.remainder(dx + w / 2.0, w) - w / 2.0
    dy = np.arange(h)[:, None] + 0.5 - cy
    return dx, dy


def _shape_mask(kind: int, dx: np.ndarray, dy: np.ndarray, a: float, b: float, theta: float) -> np.ndarray:
    """Mask of a rectangle (0), ellipse (1) or rounded square (2) of half axes (a, b), rotated by theta."""
    c, s = math.cos(theta), math.sin(theta)
    u = (dx * c + dy * s) / a
    v = (-dx * s + dy * c) / b
    if kind == 0:
        return (np.abs(u) <= 1.0) & (np.abs(v) <= 1.0)
    if kind == 1:
        return u * u + v * v <= 1.0
    return u**4 + v**4 <= 1.0


def _distractor(rng: np.random.Generator, img: np.ndarray, s: SceneSetting) -> None:
    """A feathered patch of fine texture (stripes, checks or speckle) around the local mean colour."""
    h, w = s.size
    short = min(h, w)
    r = 0.5 * short * math.exp(rng.uniform(math.log(0.06), math.log(0.3)))
    cx, cy = rng.uniform(0, w), rng.uniform(r * 0.5, h - r * 0.5)
    dx, dy = _coords(h, w, cx, cy, s.wrap)
    aspect = rng.uniform(1.0, 1.8)
    theta = rng.uniform(0, math.pi)
    c, si = math.cos(theta), math.sin(theta)
    u = (dx * c + dy * si) / r
    v = (-dx * si + dy * c) / (r / aspect)
    weight = np.clip(1.5 * (1.0 - np.sqrt(u * u + v * v)), 0.0, 1.0)  # feathered ellipse
    kind = int(rng.integers(0, 3))
    period = rng.uniform(3.0, 9.0)
    phi = rng.uniform(0, math.pi)
    xx = dx * math.cos(phi) + dy * math.sin(phi)
    if kind == 0:
        tex = np.sign(np.sin(2 * math.pi * xx / period))
    elif kind == 1:
        yy = -dx * math.sin(phi) + dy * math.cos(phi)
        tex = np.sign(np.sin(2 * math.pi * xx / period) * np.sin(2 * math.pi * yy / period))
    else:
        tex = np.where(rng.random((h, w)) < 0.5, -1.0, 1.0)
    amp = rng.uniform(0.08, 0.2)
    direction = rng.standard_normal(3)
    direction = 0.5 * direction / np.linalg.norm(direction) + 0.5  # mostly luminance, a little colour
    img += (amp * weight * tex)[..., None] * direction[None, None, :]


def _place(rng, s: SceneSetting, objs: List[dict], a: float, b: float, seam: bool) -> Optional[Tuple[float, float]]:
    """A centre for an object of half axes (a, b): across the seam, touching an earlier object, or free."""
    h, w = s.size
    e = max(a, b)
    for _ in range(100):
        if seam:
            cx = rng.uniform(-0.6 * e, 0.6 * e) % w
            cy = rng.uniform(e, h - e) if h > 2 * e else h / 2
        elif objs and rng.random() < s.touch_prob:
            o = objs[int(rng.integers(0, len(objs)))]
            ang = rng.uniform(0, 2 * math.pi)
            dist = (o["e"] + e) * rng.uniform(0.6, 0.95)
            cx = o["cx"] + dist * math.cos(ang)
            cy = o["cy"] + dist * math.sin(ang)
            if s.wrap:
                cx %= w
        else:
            cx = rng.uniform(e + 2, w - e - 2) if w > 2 * e + 4 else w / 2
            cy = rng.uniform(e + 2, h - e - 2) if h > 2 * e + 4 else h / 2
            if any(_gap(o, cx, cy, e, w, s.wrap) < 3.0 for o in objs):
                continue
        if not s.wrap and not (e * 0.5 <= cx <= w - e * 0.5):
            continue
        if not (e * 0.5 <= cy <= h - e * 0.5):
            continue
        return cx, cy
    return None


def _gap(o: dict, cx: float, cy: float, e: float, w: int, wrap: bool) -> float:
    dx = abs(o["cx"] - cx)
    if wrap:
        dx = min(dx, w - dx)
    return max(dx, abs(o["cy"] - cy)) - o["e"] - e


def make_scene(setting: SceneSetting | str, seed: int) -> Tuple[np.ndarray, np.ndarray]:
    """Scene ``seed`` of a setting.

    Args:
        setting: a :class:`SceneSetting` or the name of one in :data:`SETTINGS`.
        seed: the scene's seed.

    Returns:
        image (H, W, 3) uint8 RGB; boxes (n, 4) float64 xyxy of the objects' visible extents
        (panoramas: x1 in [0, W), x2 > W for a box across the seam).
    """
    if isinstance(setting, str):
        if setting not in SETTINGS:
            raise ValueError(f"setting: expected one of {sorted(SETTINGS)}, got {setting!r}")
        setting = SETTINGS[setting]
    s = setting
    h, w = s.size
    rng = np.random.default_rng([int(seed), sum(map(ord, s.name.split("@")[0]))])
    img = _background(rng, s)
    for _ in range(int(rng.integers(s.distractors[0], s.distractors[1] + 1))):
        _distractor(rng, img, s)
    short = min(h, w)
    n = int(rng.integers(s.n_objects[0], s.n_objects[1] + 1))
    objs: List[dict] = []
    owner = np.full((h, w), -1, dtype=np.int64)
    for i in range(n):
        side = short * math.exp(rng.uniform(math.log(s.side_frac[0]), math.log(s.side_frac[1])))
        aspect = rng.uniform(1.0, 1.8)
        a, b = (side / 2, side / 2 / aspect) if rng.random() < 0.5 else (side / 2 / aspect, side / 2)
        kind = int(rng.integers(0, 3))
        theta = rng.uniform(-0.3, 0.3) if rng.random() < 0.3 else 0.0
        at = _place(rng, s, objs, a, b, seam=s.wrap and i == 0)
        if at is None:
            continue
        cx, cy = at
        dx, dy = _coords(h, w, cx, cy, s.wrap)
        mask = _shape_mask(kind, dx, dy, a, b, theta)
        if not mask.any():
            continue
        # an object may hide at most 40 % of an earlier one (otherwise it is not placed)
        hidden_ok = True
        for j, o in enumerate(objs):
            vis = owner == j
            if vis.any() and (vis & mask).sum() > 0.4 * o["area"]:
                hidden_ok = False
                break
        if not hidden_ok:
            continue
        dim = rng.random() < s.dim_prob
        contrast = rng.uniform(*(s.dim_contrast if dim else s.contrast))
        direction = rng.standard_normal(3)
        direction /= np.linalg.norm(direction)
        sign = 1.0 if rng.random() < 0.5 else -1.0
        local = img[mask].mean(axis=0)
        target = local + sign * contrast * direction
        if np.any((target < 0.03) | (target > 0.97)):
            target = local - sign * contrast * direction  # the other side keeps the contrast in range
        target = np.clip(target, 0.03, 0.97)
        img[mask] = target + 0.03 * (rng.random((int(mask.sum()), 3)) - 0.5)
        owner[mask] = len(objs)
        objs.append({"cx": cx, "cy": cy, "e": max(a, b), "area": int(mask.sum()), "dx": dx, "dy": dy})
    boxes = []
    for j, o in enumerate(objs):
        vis = owner == j
        if vis.sum() < 0.6 * o["area"]:
            continue  # mostly hidden: not an object to find
        rows = np.nonzero(vis.any(axis=1))[0]
        cols = np.nonzero(vis.any(axis=0))[0]
        ddx = np.broadcast_to(o["dx"], (h, w))[vis]
        x1 = o["cx"] + ddx.min() - 0.5
        x2 = o["cx"] + ddx.max() + 0.5
        if s.wrap:
            x1, x2 = x1 % w, x1 % w + (x2 - x1)
        else:
            x1, x2 = float(cols[0]), float(cols[-1] + 1)
        boxes.append([x1, float(rows[0]), x2, float(rows[-1] + 1)])
    out = (np.clip(img, 0.0, 1.0) * 255.0 + 0.5).astype(np.uint8)
    return out, np.asarray(boxes, dtype=np.float64).reshape(-1, 4)


def box_iou_wrapped(a: np.ndarray, b: np.ndarray, width: Optional[float] = None) -> np.ndarray:
    """(n, m) IoU of xyxy boxes; with ``width`` the columns are circular (the best of the shifts 0, ±width).

    Args:
        a: (n, 4) xyxy; b: (m, 4) xyxy (panoramas: x2 may exceed ``width``).
        width: the panorama's width, or None for planar images.
    """
    a = np.asarray(a, dtype=np.float64).reshape(-1, 4)
    b = np.asarray(b, dtype=np.float64).reshape(-1, 4)
    shifts = (0.0,) if width is None else (0.0, -float(width), float(width))
    area_a = (a[:, 2] - a[:, 0]) * (a[:, 3] - a[:, 1])
    area_b = (b[:, 2] - b[:, 0]) * (b[:, 3] - b[:, 1])
    best = np.zeros((a.shape[0], b.shape[0]))
    for sh in shifts:
        ix = np.minimum(a[:, None, 2], b[None, :, 2] + sh) - np.maximum(a[:, None, 0], b[None, :, 0] + sh)
        iy = np.minimum(a[:, None, 3], b[None, :, 3]) - np.maximum(a[:, None, 1], b[None, :, 1])
        inter = np.clip(ix, 0, None) * np.clip(iy, 0, None)
        union = area_a[:, None] + area_b[None, :] - inter
        best = np.maximum(best, inter / np.maximum(union, 1e-12))
    return best
