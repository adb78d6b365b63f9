"""Spherical microphone array geometry: capsule directions, radius, rigid or open sphere.

Presets:

* ``"em32"`` — mh acoustics Eigenmike em32: 32 capsules on a rigid sphere of radius 0.042 m,
  capsule directions as published in the em32 release notes (colatitude/azimuth in whole
  degrees, pentakis-dodecahedron layout). Usable up to order 4.
* ``"visisonics64"`` — a **stand-in** for the VisiSonics RealSpace 64 used by the seed paper:
  64 omni capsules on a rigid sphere of radius 0.1016 m (8-inch diameter). The real capsule
  positions are not public, so this is a documented near-uniform layout, built
  deterministically: a 64-point Fibonacci (golden-angle) spiral, z_i = 1 − (2i + 1)/64,
  φ_i = i·π(3 − √5), refined by 1000 steps of projected gradient descent on the Coulomb
  (Thomson) energy Σ 1/|r_i − r_j| with a fixed step of 0.016. It converges to a local Thomson
  minimum (energy 1765.816); the condition number of its order-7 orthonormal SH matrix is
  about 2.93 (1.17 at order 6; the 64 Fliege–Maier nodes give 6.3 at order 7). For a real
  RealSpace device load the calibrated capsule directions with :meth:`ArrayGeometry.from_json`.

Any user-given layout works the same way: ``ArrayGeometry(azimuth=az, colatitude=col,
radius=r, sphere="rigid")`` with azimuth/colatitude in radians (AUDIO.md §2 conventions).
"""
from __future__ import annotations

import functools
import json
import math
import os
from typing import Any, Dict, Optional, Tuple

import numpy as np
import torch
from torch import Tensor

from .radial import SPHERES
from .sh import real_sh

__all__ = ["ArrayGeometry", "PRESETS"]

# Eigenmike em32 capsule directions (colatitude, azimuth) in degrees, capsules 1..32.
_EM32_COL_AZ_DEG = (
    (69, 0), (90, 32), (111, 0), (90, 328), (32, 0), (55, 45), (90, 69), (125, 45),
    (148, 0), (125, 315), (90, 291), (55, 315), (21, 91), (58, 90), (121, 90), (159, 89),
    (69, 180), (90, 212), (111, 180), (90, 148), (32, 180), (55, 225), (90, 249), (125, 225),
    (148, 180), (125, 135), (90, 111), (55, 135), (21, 269), (58, 270), (122, 270), (159, 271),
)

PRESETS = ("em32", "visisonics64")


class ArrayGeometry:
    """Capsule directions and radius of a spherical microphone array.

    Args:
        azimuth: (M,) capsule azimuths φ in radians (counter-clockwise from the front, +90° = left).
        colatitude: (M,) capsule colatitudes θ in radians (0 = zenith), each in [0, π].
        radius: sphere radius in metres (> 0).
        sphere: ``"rigid"`` (capsules flush on a hard sphere) or ``"open"`` (no scatterer).
        name: optional label.

    Attributes:
        azimuth, colatitude: float64 tensors (M,); ``radius``; ``sphere``; ``name``.
    """

    def __init__(self, azimuth: Any, colatitude: Any, radius: float, sphere: str = "rigid", name: Optional[str] = None) -> None:
        az = _as_angles(azimuth, "azimuth")
        col = _as_angles(colatitude, "colatitude")
        if az.shape != col.shape:
            raise ValueError(f"colatitude: expected the same shape as azimuth {tuple(az.shape)}, got {tuple(col.shape)}")
        if az.numel() < 1:
            raise ValueError("azimuth: expected at least one microphone, got 0")
        if bool(((col < -1e-9) | (col > math.pi + 1e-9)).any()):
            raise ValueError("colatitude: expected values in [0, pi] radians (are these degrees or elevations?)")
        if isinstance(radius, bool) or not isinstance(radius, (int, float)) or not math.isfinite(radius) or radius <= 0:
            raise ValueError(f"radius: expected a positive number of metres, got {radius!r}")
        if sphere not in SPHERES:
            raise ValueError(f"sphere: expected one of {SPHERES}, got {sphere!r}")
        self.azimuth: Tensor = torch.remainder(az, 2 * math.pi)
        self.colatitude: Tensor = col.clamp(0.0, math.pi)
        self.radius: float = float(radius)
        self.sphere: str = sphere
        self.name: Optional[str] = name

    # ------------------------------------------------------------------ properties
    @property
    def num_mics(self) -> int:
        """Number of capsules M."""
        return int(self.azimuth.numel())

    def __len__(self) -> int:
        return self.num_mics

    @property
    def max_order(self) -> int:
        """Largest SH order N with (N + 1)² ≤ M (least-squares SHT needs at least that many capsules)."""
        return math.isqrt(self.num_mics) - 1

    def positions(self) -> Tensor:
        """Capsule positions (M, 3) in metres, x front, y left, z up (float64)."""
        s = torch.sin(self.colatitude)
        u = torch.stack([s * torch.cos(self.azimuth), s * torch.sin(self.azimuth), torch.cos(self.colatitude)], dim=-1)
        return u * self.radius

    def sh_matrix(self, order: int, normalization: str = "orthonormal") -> Tensor:
        """SH matrix Y (M, (N + 1)²) at the capsule directions, float64."""
        return real_sh(order, self.azimuth, self.colatitude, normalization)

    def condition_number(self, order: int) -> float:
        """2-norm condition number of the orthonormal SH matrix of ``order`` at the capsules."""
        s = torch.linalg.svdvals(self.sh_matrix(order))
        return float(s[0] / s[-1])

    def __repr__(self) -> str:
        label = f"{self.name!r}, " if self.name else ""
        return f"ArrayGeometry({label}M={self.num_mics}, radius={self.radius} m, sphere={self.sphere!r})"

    # ------------------------------------------------------------------ presets
    @classmethod
    def preset(cls, name: str) -> "ArrayGeometry":
        """Named layout: ``"em32"`` or ``"visisonics64"`` (a documented stand-in, see the module docstring)."""
        if name == "em32":
            col_az = np.radians(np.asarray(_EM32_COL_AZ_DEG, dtype=np.float64))
            return cls(torch.from_numpy(col_az[:, 1].copy()), torch.from_numpy(col_az[:, 0].copy()), 0.042, "rigid", name="em32")
        if name == "visisonics64":
            az, col = _near_uniform_64()
            return cls(torch.from_numpy(az.copy()), torch.from_numpy(col.copy()), 0.1016, "rigid", name="visisonics64")
        raise ValueError(f"name: expected one of {PRESETS}, got {name!r}")

    # ------------------------------------------------------------------ JSON
    @classmethod
    def from_json(cls, path: str | os.PathLike) -> "ArrayGeometry":
        """Read a layout ``{"radius_m": r, "sphere": "rigid"|"open", "mics": [{"azimuth_rad": a,
        "colatitude_rad": c}, ...]}`` (extra keys are ignored), e.g. a device calibration.

        Raises:
            FileNotFoundError: ``path`` does not exist.
            ValueError: the file is not valid JSON, or a key is missing / has a bad value.
            TypeError: a key has the wrong type.
        """
        p = os.fspath(path)
        if not os.path.isfile(p):
            raise FileNotFoundError(f"path: array layout file not found: {p!r}")
        try:
            with open(p, "r", encoding="utf-8") as fh:
                data = json.load(fh)
        except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
            raise ValueError(f"path: cannot read array layout JSON {p!r}: {exc}") from exc
        return cls.from_dict(data, source=p)

    @classmethod
    def from_dict(cls, data: Dict[str, Any], source: str = "layout") -> "ArrayGeometry":
        """Build from the dictionary form of :meth:`from_json`."""
        if not isinstance(data, dict):
            raise TypeError(f"{source}: expected a JSON object at top level, got {type(data).__name__}")
        radius = _get(data, "radius_m", source)
        if isinstance(radius, bool) or not isinstance(radius, (int, float)):
            raise TypeError(f"{source}: 'radius_m' must be a number (metres), got {type(radius).__name__}")
        sphere = _get(data, "sphere", source)
        if not isinstance(sphere, str):
            raise TypeError(f"{source}: 'sphere' must be a string ('rigid' or 'open'), got {type(sphere).__name__}")
        if sphere not in SPHERES:
            raise ValueError(f"{source}: 'sphere' must be one of {SPHERES}, got {sphere!r}")
        mics = _get(data, "mics", source)
        if not isinstance(mics, list) or len(mics) == 0:
            raise TypeError(f"{source}: 'mics' must be a non-empty list of objects, got {type(mics).__name__}"
                            + (" (empty)" if isinstance(mics, list) else ""))
        az, col = [], []
        for i, mic in enumerate(mics):
            if not isinstance(mic, dict):
                raise TypeError(f"{source}: mics[{i}] must be an object, got {type(mic).__name__}")
            for key, out in (("azimuth_rad", az), ("colatitude_rad", col)):
                if key not in mic:
                    raise ValueError(f"{source}: mics[{i}] is missing the key {key!r}")
                val = mic[key]
                if isinstance(val, bool) or not isinstance(val, (int, float)):
                    raise TypeError(f"{source}: mics[{i}].{key} must be a number (radians), got {type(val).__name__}")
                out.append(float(val))
        name = data.get("name") if isinstance(data.get("name"), str) else None
        return cls(torch.tensor(az, dtype=torch.float64), torch.tensor(col, dtype=torch.float64), float(radius), sphere, name=name)

    def to_dict(self) -> Dict[str, Any]:
        """Dictionary form read by :meth:`from_dict`."""
        out: Dict[str, Any] = {"radius_m": self.radius, "sphere": self.sphere}
        if self.name:
            out["name"] = self.name
        out["mics"] = [{"azimuth_rad": float(a), "colatitude_rad": float(c)} for a, c in zip(self.azimuth.tolist(), self.colatitude.tolist())]
        return out

    def to_json(self, path: str | os.PathLike) -> None:
        """Write the layout JSON read by :meth:`from_json`."""
        with open(os.fspath(path), "w", encoding="utf-8") as fh:
            json.dump(self.to_dict(), fh, indent=1)


# ---------------------------------------------------------------------- helpers
def _as_angles(x: Any, name: str) -> Tensor:
    if torch.is_tensor(x):
        t = x.detach().to("cpu")
    else:
        try:
            t = torch.as_tensor(np.asarray(x, dtype=np.float64))
        except (TypeError, ValueError) as exc:
            raise TypeError(f"{name}: expected a 1-D sequence of angles in radians, got {type(x).__name__}") from exc
    if t.dim() != 1:
        raise ValueError(f"{name}: expected a 1-D tensor (M,) of radians, got shape {tuple(t.shape)}")
    if not (t.is_floating_point() or t.dtype in (torch.int32, torch.int64)):
        raise TypeError(f"{name}: expected real angles, got dtype {t.dtype}")
    t = t.to(torch.float64)
    if not bool(torch.isfinite(t).all()):
        raise ValueError(f"{name}: expected finite angles, got NaN or inf")
    return t


def _get(data: Dict[str, Any], key: str, source: str) -> Any:
    if key not in data:
        raise ValueError(f"{source}: missing key {key!r} (expected radius_m, sphere, mics)")
    return data[key]


@functools.lru_cache(maxsize=1)
def _near_uniform_64(iterations: int = 1000, step: float = 0.016) -> Tuple[np.ndarray, np.ndarray]:
    """Fibonacci spiral of 64 points refined by projected Coulomb-repulsion gradient steps."""
    m = 64
    i = np.arange(m, dtype=np.float64)
    z = 1.0 - (2.0 * i + 1.0) / m
    phi = np.remainder(i * math.pi * (3.0 - math.sqrt(5.0)), 2.0 * math.pi)
    rho = np.sqrt(1.0 - z * z)
    p = np.stack([rho * np.cos(phi), rho * np.sin(phi), z], axis=1)
    for _ in range(iterations):
        d = p[:, None, :] - p[None, :, :]
        r2 = (d * d).sum(-1)
        np.fill_diagonal(r2, np.inf)
        force = (d * (r2 ** -1.5)[..., None]).sum(1)
        force -= (force * p).sum(1, keepdims=True) * p  # tangential part
        p = p + step * force
        p /= np.linalg.norm(p, axis=1, keepdims=True)
    col = np.arccos(np.clip(p[:, 2], -1.0, 1.0))
    az = np.remainder(np.arctan2(p[:, 1], p[:, 0]), 2.0 * math.pi)
    return az, col
