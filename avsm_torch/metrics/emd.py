"""EMD: the Earth Mover's Distance between the saliency map and the fixation density (needs POT)."""
from __future__ import annotations

import math

import torch
from torch import Tensor

from ..ops.resize import imresize
from .inputs import check_pair, finish, match_size
from .kld import as_distribution
from .sphere import great_circle, pixel_to_lonlat, sphere_weights

__all__ = ["emd"]


def _ground_distance(h: int, w: int, sphere: bool) -> Tensor:
    rows, cols = torch.meshgrid(torch.arange(h, dtype=torch.float64), torch.arange(w, dtype=torch.float64), indexing="ij")
    r, c = rows.reshape(-1), cols.reshape(-1)
    if not sphere:
        return torch.sqrt((r[:, None] - r[None, :]) ** 2 + (c[:, None] - c[None, :]) ** 2)
    lon, lat = pixel_to_lonlat(c, r, (h, w))
    # angles expressed in pixels of the grid's equator, so that both forms share a unit
    return great_circle(lon[:, None], lat[:, None], lon[None, :], lat[None, :]) * (w / (2 * math.pi))


def emd(saliency: Tensor, density: Tensor, *, downsize: int = 32, sphere: bool = False) -> Tensor:
    """Earth Mover's Distance of the MIT saliency benchmark (``EMD.m``), solved by POT.

    Definition: the density is shrunk by ``downsize`` (MATLAB ``imresize(fixationMap, 1/32)``,
    bicubic, antialiased) and the saliency map resized to that grid; negative values left by the
    cubic kernel are set to 0 and both maps are divided by their sums; the score is the minimal
    cost of moving one distribution onto the other with the Euclidean distance between cell
    centres, in cells of the shrunk grid, as ground distance. The benchmark solves this with
    Pele & Werman's FastEMD (``emd_hat_gd_metric``; both masses are 1, so its extra-mass penalty
    never applies and the result is the exact transport cost); here the exact network-simplex solver ``ot.emd2`` of POT
    (Python Optimal Transport, ``pip install pot`` or ``avsm_torch[metrics]``) computes it.

    ``sphere=True`` (equirectangular maps): the masses are the maps times the solid-angle weight of
    each cell (cos latitude) and the ground distance is the great-circle angle between cell centres,
    expressed in cells of the shrunk grid's equator (angle · W'/2π); longitude wraps. Salient360!'s
    toolbox has no EMD; this is the sphere-uniform analogue of the planar one.

    Args:
        saliency: (H, W) or (B, H, W) saliency map.
        density: fixation density of the same layout.
        downsize: shrink factor of the density (benchmark: 32; 1 keeps the grid).
        sphere: solid-angle weights and great-circle distances for equirectangular maps.

    Returns:
        () for (H, W) input or (B,) for batched input; NaN where a map is zero everywhere.

    Raises:
        ImportError: when POT is not installed.
    """
    try:
        import ot
    except ImportError as e:  # pragma: no cover - exercised only without the extra
        raise ImportError("emd needs POT (Python Optimal Transport): pip install pot "
                          "(or pip install 'avsm_torch[metrics]')") from e
    if int(downsize) < 1:
        raise ValueError(f"downsize: expected a positive integer shrink factor, got {downsize}")
    s, d, batched = check_pair(saliency, density, "density")
    if int(downsize) > 1:
        d = imresize(d, 1.0 / int(downsize))
    s = match_size(s, d.shape[-2:]).clamp_min(0.0)
    d = d.clamp_min(0.0)
    h, w = d.shape[-2:]
    wt = sphere_weights(h, w, s.device, s.dtype) if sphere else torch.ones(h, w, device=s.device, dtype=s.dtype)
    p = as_distribution(d, wt).reshape(d.shape[0], -1).cpu().double()
    q = as_distribution(s, wt).reshape(s.shape[0], -1).cpu().double()
    cost = _ground_distance(h, w, sphere)
    scores = []
    for b in range(p.shape[0]):
        if float(p[b].sum()) == 0.0 or float(q[b].sum()) == 0.0:
            scores.append(float("nan"))
            continue
        scores.append(float(ot.emd2(p[b].numpy(), q[b].numpy(), cost.numpy(), numItermax=10_000_000)))
    return finish(torch.tensor(scores, dtype=torch.float64, device=saliency.device), batched, saliency)
