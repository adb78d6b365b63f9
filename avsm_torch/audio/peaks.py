"""Peaks of (φ, θ) power maps: strongest direction with sub-grid refinement, and multiple peaks.

Sub-grid refinement (AUDIO.md §8): a 3-point parabolic fit of the dB map through the grid
maximum, separately along azimuth (wrapping at 0/2π) and colatitude. At the first/last row
the neighbour across the pole (same row, azimuth + π) is used, so sources near the zenith or
nadir are refined too (needs an even number of azimuths; otherwise those rows are not refined
in colatitude).

These are analysis helpers (Python-level, not TorchScript).
"""
from __future__ import annotations

import math
from typing import List, Tuple

import torch
import torch.nn.functional as F
from torch import Tensor

__all__ = ["peak_direction", "find_peaks", "angular_distance"]


def angular_distance(az1: Tensor, col1: Tensor, az2: Tensor, col2: Tensor) -> Tensor:
    """Great-circle angle (radians) between directions (φ1, θ1) and (φ2, θ2); broadcasts."""
    az1, col1, az2, col2 = (torch.as_tensor(t, dtype=torch.float64) for t in (az1, col1, az2, col2))
    # atan2(|x1 × x2|, x1 · x2) is accurate for small and large angles alike
    x1 = torch.stack([torch.sin(col1) * torch.cos(az1), torch.sin(col1) * torch.sin(az1), torch.cos(col1)], -1)
    x2 = torch.stack([torch.sin(col2) * torch.cos(az2), torch.sin(col2) * torch.sin(az2), torch.cos(col2)], -1)
    x1, x2 = torch.broadcast_tensors(x1, x2)
    return torch.atan2(torch.linalg.cross(x1, x2).norm(dim=-1), (x1 * x2).sum(-1))


def _as_maps(power: Tensor, azimuths: Tensor, colatitudes: Tensor) -> Tuple[Tensor, Tensor, Tensor]:
    if not torch.is_tensor(power) or not power.is_floating_point():
        raise TypeError(f"power: expected a floating-point tensor, got {type(power).__name__}")
    if power.dim() == 2:
        power = power[None]
    elif power.dim() == 4 and power.shape[1] == 1:
        power = power[:, 0]
    elif power.dim() != 3:
        raise ValueError(f"power: expected (n_el, n_az), (B, n_el, n_az) or (B, 1, n_el, n_az), got {list(power.shape)}")
    az = torch.as_tensor(azimuths, dtype=torch.float64).reshape(-1).cpu()
    col = torch.as_tensor(colatitudes, dtype=torch.float64).reshape(-1).cpu()
    if power.shape[-1] != az.numel() or power.shape[-2] != col.numel():
        raise ValueError(
            f"power: map is {power.shape[-2]} x {power.shape[-1]} but got {col.numel()} colatitudes and {az.numel()} azimuths"
        )
    if not bool(torch.isfinite(power).all()):
        raise ValueError("power: contains NaN or inf")
    return power.detach().to("cpu", torch.float64), az, col


def _to_db(p: Tensor, is_db: bool) -> Tensor:
    return p if is_db else 10.0 * torch.log10(p.clamp_min(1e-300))


def _refine(db: Tensor, j: int, k: int, az: Tensor, col: Tensor) -> Tuple[float, float, float]:
    """Parabolic refinement of the peak at (row j, column k) of one dB map (n_el, n_az)."""
    n_el, n_az = db.shape
    d_az = 2 * math.pi / n_az
    c = float(db[j, k])
    left, right = float(db[j, (k - 1) % n_az]), float(db[j, (k + 1) % n_az])
    den = left - 2 * c + right
    da = 0.5 * (left - right) / den if den < 0 else 0.0
    da = max(-0.5, min(0.5, da))
    peak = c - 0.25 * (left - right) * da  # separable quadratic: add both corrections
    # colatitude neighbours; across the pole: same row at azimuth + π
    up = down = None
    if j > 0:
        up = float(db[j - 1, k])
    elif n_az % 2 == 0:
        up = float(db[0, (k + n_az // 2) % n_az])
    if j < n_el - 1:
        down = float(db[j + 1, k])
    elif n_az % 2 == 0:
        down = float(db[n_el - 1, (k + n_az // 2) % n_az])
    dc = 0.0
    if up is not None and down is not None:
        den = up - 2 * c + down
        dc = 0.5 * (up - down) / den if den < 0 else 0.0
        dc = max(-0.5, min(0.5, dc))
        peak = peak - 0.25 * (up - down) * dc
    d_col = float(col[1] - col[0]) if col.numel() > 1 else math.pi
    phi = float(az[k]) + da * d_az
    theta = float(col[j]) + dc * d_col
    if theta < 0.0:  # refined across the north pole
        theta, phi = -theta, phi + math.pi
    elif theta > math.pi:
        theta, phi = 2 * math.pi - theta, phi + math.pi
    return phi % (2 * math.pi), theta, peak


def peak_direction(power: Tensor, azimuths: Tensor, colatitudes: Tensor, refine: bool = True, is_db: bool = False) -> Tuple[Tensor, Tensor]:
    """Direction of the strongest cell of each map, optionally refined below the grid step.

    Args:
        power: map(s) (n_el, n_az), (B, n_el, n_az) or (B, 1, n_el, n_az), linear power (or dB if ``is_db``).
        azimuths: (n_az,) grid azimuths (radians), e.g. ``AudioBeamformer.azimuths``.
        colatitudes: (n_el,) grid colatitudes (radians), uniformly spaced.
        refine: 3-point parabolic fit of the dB map along azimuth (wrapping) and colatitude.
        is_db: the map is already in dB.

    Returns:
        (azimuth, colatitude): float64 tensors of shape (B,) in radians.
    """
    p, az, col = _as_maps(power, azimuths, colatitudes)
    db = _to_db(p, is_db)
    out_az, out_col = [], []
    n_az = p.shape[-1]
    for b in range(p.shape[0]):
        idx = int(torch.argmax(p[b]))
        j, k = divmod(idx, n_az)
        if refine:
            phi, theta, _ = _refine(db[b], j, k, az, col)
        else:
            phi, theta = float(az[k]) % (2 * math.pi), float(col[j])
        out_az.append(phi)
        out_col.append(theta)
    return torch.tensor(out_az, dtype=torch.float64), torch.tensor(out_col, dtype=torch.float64)


def find_peaks(
    power: Tensor,
    azimuths: Tensor,
    colatitudes: Tensor,
    num_peaks: int = 2,
    min_separation_deg: float = 10.0,
    refine: bool = True,
    is_db: bool = False,
) -> List[List[Tuple[float, float, float]]]:
    """Local maxima (8-neighbour, azimuth wraps) of each map, strongest first, at least
    ``min_separation_deg`` apart on the sphere.

    Returns:
        per map, a list of up to ``num_peaks`` tuples (azimuth, colatitude, level_db) — radians and
        dB (10·log10 of the power; the parabolic peak value when ``refine``).
    """
    p, az, col = _as_maps(power, azimuths, colatitudes)
    db = _to_db(p, is_db)
    padded = F.pad(db[:, None], (1, 1, 0, 0), mode="circular")
    padded = F.pad(padded, (0, 0, 1, 1), value=-math.inf)
    local_max = F.max_pool2d(padded, 3, stride=1)[:, 0]
    sep = math.radians(min_separation_deg)
    results: List[List[Tuple[float, float, float]]] = []
    for b in range(p.shape[0]):
        cand = torch.nonzero(db[b] >= local_max[b])
        vals = db[b][cand[:, 0], cand[:, 1]]
        order = torch.argsort(vals, descending=True)
        chosen: List[Tuple[float, float, float]] = []
        for i in order.tolist():
            j, k = int(cand[i, 0]), int(cand[i, 1])
            if refine:
                phi, theta, level = _refine(db[b], j, k, az, col)
            else:
                phi, theta, level = float(az[k]) % (2 * math.pi), float(col[j]), float(db[b, j, k])
            if all(float(angular_distance(torch.tensor(phi), torch.tensor(theta), torch.tensor(a), torch.tensor(c))) >= sep
                   for a, c, _ in chosen):
                chosen.append((phi, theta, level))
            if len(chosen) >= num_peaks:
                break
        results.append(chosen)
    return results
