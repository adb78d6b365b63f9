"""The still-image demo scene of ``avsm demo --image``: a panorama-like room with three objects,
each salient for a different reason (a bright disk, a red colour pop-out, a dark oriented bar).
"""
from __future__ import annotations

import math

import numpy as np

__all__ = ["make_demo_scene", "OBJECTS", "DEFAULT_SIZE"]

#: Objects of :func:`make_demo_scene`: name → (x, y) centre as fractions of (width, height).
OBJECTS = {
    "bright_disk": (0.18, 0.52),
    "colour_popout": (0.50, 0.55),
    "oriented_bar": (0.80, 0.50),
}

DEFAULT_SIZE = (256, 512)


def _smooth_noise(rng: np.random.Generator, h: int, w: int, cell: float) -> np.ndarray:
    """Zero-mean, unit-ish smooth noise: a coarse random grid upsampled bilinearly."""
    import cv2

    gh, gw = max(2, int(math.ceil(h / cell)) + 1), max(2, int(math.ceil(w / cell)) + 1)
    coarse = rng.standard_normal((gh, gw)).astype(np.float32)
    return cv2.resize(coarse, (w, h), interpolation=cv2.INTER_LINEAR).astype(np.float64)


def make_demo_scene(height: int = DEFAULT_SIZE[0], width: int = DEFAULT_SIZE[1], seed: int = 0) -> np.ndarray:
    """A synthetic panorama-like scene with three salient objects (see :data:`OBJECTS`).

    The background is a room unrolled to an equirectangular-looking image: a pale ceiling, a
    wall band of low-contrast vertical panels with faint texture, and a tiled floor. Object
    sizes and positions scale with the image, so any size from about 48×96 up works; the
    background texture depends on ``seed``, the objects do not.

    Args:
        height: image height H in pixels (>= 16).
        width: image width W in pixels (>= 16; 2·H gives the panorama's 2:1 aspect).
        seed: seed of the background texture.

    Returns:
        (H, W, 3) uint8 RGB array.
    """
    for name, v in (("height", height), ("width", width)):
        if isinstance(v, bool) or not isinstance(v, (int, np.integer)):
            raise TypeError(f"{name}: expected an integer, got {type(v).__name__}")
        if v < 16:
            raise ValueError(f"{name}: expected at least 16 pixels, got {v}")
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)):
        raise TypeError(f"seed: expected an integer, got {type(seed).__name__}")
    h, w = int(height), int(width)
    rng = np.random.default_rng(int(seed))
    yy, xx = np.mgrid[0:h, 0:w].astype(np.float64)
    v = (yy + 0.5) / h  # 0 at the top, 1 at the bottom
    u = (xx + 0.5) / w

    # --- background: ceiling / wall / floor, all in muted tones
    img = np.empty((h, w, 3), np.float64)
    ceiling = v < 0.25
    floor = v >= 0.75
    wall = ~(ceiling | floor)
    img[ceiling] = (0.74, 0.76, 0.80)
    img[wall] = (0.55, 0.53, 0.50)
    img[floor] = (0.42, 0.38, 0.34)
    # ceiling brightens towards the top (a lamp-lit ceiling)
    img += (np.clip(0.25 - v, 0.0, None) * 0.35)[..., None]
    # wall: eight low-contrast vertical panels (seams), periodic in azimuth like a panorama
    seam = np.cos(2.0 * math.pi * 8.0 * u) ** 16
    img -= (wall * seam * 0.06)[..., None]
    # floor: tiles whose rows get denser towards the horizon (a hint of perspective)
    depth = np.clip((v - 0.75) / 0.25, 1e-3, 1.0)
    tiles = (np.floor(u * 24.0) + np.floor(6.0 / (depth + 0.35))) % 2
    img += (floor * (tiles - 0.5) * 0.05)[..., None]
    # faint texture everywhere (seeded)
    texture = 0.025 * _smooth_noise(rng, h, w, cell=max(2.0, h / 24.0)) + 0.012 * rng.standard_normal((h, w))
    img += texture[..., None]

    s = float(h)  # object sizes follow the height

    # --- 1. bright disk (intensity)
    cx, cy = OBJECTS["bright_disk"][0] * w, OBJECTS["bright_disk"][1] * h
    r = 0.085 * s
    d = np.hypot(xx - cx, yy - cy)
    a = np.clip(r + 0.5 - d, 0.0, 1.0)  # one-pixel anti-aliased edge
    img = img * (1 - a[..., None]) + a[..., None] * np.array([0.99, 0.98, 0.93])

    # --- 2. colour pop-out: one saturated red square among muted grey-green blobs
    cx, cy = OBJECTS["colour_popout"][0] * w, OBJECTS["colour_popout"][1] * h
    for k, (dx, dy) in enumerate([(-0.16, -0.10), (0.15, -0.12), (-0.13, 0.13), (0.17, 0.12)]):
        bx, by = cx + dx * s, cy + dy * s
        a = np.clip(0.045 * s + 0.5 - np.hypot(xx - bx, yy - by), 0.0, 1.0)
        img = img * (1 - a[..., None]) + a[..., None] * np.array([0.50, 0.55, 0.48])
    half = 0.065 * s
    a = np.clip(half + 0.5 - np.maximum(np.abs(xx - cx), np.abs(yy - cy)), 0.0, 1.0)
    img = img * (1 - a[..., None]) + a[..., None] * np.array([0.86, 0.10, 0.08])

    # --- 3. dark oriented bar at 45 degrees on a vertically striped patch of wall
    cx, cy = OBJECTS["oriented_bar"][0] * w, OBJECTS["oriented_bar"][1] * h
    patch = (np.abs(xx - cx) < 0.30 * s) & (np.abs(yy - cy) < 0.22 * s)
    stripes = 0.5 + 0.5 * np.cos(2.0 * math.pi * (xx - cx) / max(4.0, 0.06 * s))
    img -= (patch * stripes * 0.05)[..., None]
    ang = math.radians(45.0)
    along = (xx - cx) * math.cos(ang) - (yy - cy) * math.sin(ang)  # image y points down
    across = (xx - cx) * math.sin(ang) + (yy - cy) * math.cos(ang)
    length, thick = 0.36 * s, 0.055 * s
    a = np.clip(np.minimum(length / 2 + 0.5 - np.abs(along), thick / 2 + 0.5 - np.abs(across)), 0.0, 1.0)
    img = img * (1 - a[..., None]) + a[..., None] * np.array([0.12, 0.12, 0.15])

    return np.rint(np.clip(img, 0.0, 1.0) * 255.0).astype(np.uint8)
