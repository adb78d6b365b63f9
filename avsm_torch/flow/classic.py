"""Torch-native dense optical flow in the family of Sun, Roth & Black (2010), "Secrets of optical
flow estimation and their principles" (the estimator the seed paper used for its motion channel).

The method (that paper's "Classic-C": Charbonnier penalties, with the median step):

- **Energy.** E(u, v) = Σ ρ_D(I₁(x + w) − I₀(x)) + λ Σ [ρ_S(∂ₓu) + ρ_S(∂ᵧu) + ρ_S(∂ₓv) + ρ_S(∂ᵧv)],
  with the Charbonnier penalty ρ(z) = sqrt(z² + ε²) for both terms (ε_D on intensity in [0, 1],
  ε_S on flow differences in pixels), and the four first differences between 4-neighbours.
- **Coarse to fine.** A factor-2 pyramid of both grey frames; the flow starts at zero on the
  coarsest level and is upsampled (x2, vectors doubled) to the next one.
- **Warping.** On each level, ``warps`` times: warp I₁ towards I₀ by the current flow (cubic
  B-spline, see :mod:`.sampling`), linearise the data term about it (I_x, I_y from the 5-point
  derivative [1, −8, 0, 8, −1] / 12 of the average of I₀ and the warped I₁, I_t the difference;
  pixels warped outside the frame get no data term), and solve for the flow.
- **Robust solve (IRLS / lagged non-linearity).** ``irls_steps`` times per warp, the Charbonnier
  weights ψ = 1 / sqrt(z² + ε²) are frozen at the current flow (data weight per pixel, smoothness
  weight per neighbour edge and flow component), which makes the linearised energy quadratic;
  its Euler–Lagrange equations, a 2x2 system per pixel coupled to the 4-neighbours, are relaxed
  with a fixed number of block-Jacobi sweeps over the whole batch (``iterations`` per warp, split
  between the re-weightings). No loops over pixels.
- **Median filtering after every warp** (that paper's main finding): the flow is median filtered
  (separable 5x5 median by default, :mod:`.median`).
- **Working resolution.** The finest level that is estimated is ``finest_level`` (default 1: half
  resolution, like DIS's ``finest_scale``), and the flow is upsampled bilinearly to the frame. The
  frame is smoothed by the pyramid filter before that level, which also reduces aliasing.

Where it departs from Sun et al.'s MATLAB code (for speed on the CPU, each checked against the
synthetic sequences of ``tests/test_motion.py``): no graduated non-convexity and no texture
decomposition of the frames; a fixed number of block-Jacobi sweeps instead of an exact sparse solve
per re-weighting; β₃ quasi-interpolation instead of bicubic warping (bicubic in ``grid_sample`` is
biased, see :mod:`.sampling`); the separable 5x5 median instead of the exact one (``"exact5"``
is available); estimation at half resolution by default.

Everything is batched, device-agnostic, float32 or float64, and TorchScript-scriptable. In eager
mode the numerical core runs through a TorchScript-compiled copy of the same function (compiled
once per process, about a second; then the same operations without the Python overhead of ~2000
small ops, ~1.4x faster on the CPU); pass ``jit=False`` to run it as plain Python.
"""
from __future__ import annotations

import warnings
from typing import Any, List, Optional, Sequence

import torch
from torch import Tensor, nn

from .frames import check_flow_frame_pair, to_grey, work_dtype
from .median import MEDIANS, median_filter
from .sampling import decimate2, upsample_flow2, warp_bspline

__all__ = ["ClassicFlow", "classic_flow"]


def _derivatives(x: Tensor) -> Tensor:
    """5-point central derivatives [1, -8, 0, 8, -1] / 12, replicate borders. (B,1,H,W) -> (B,2,H,W)."""
    p = torch.cat([x[..., :1], x[..., :1], x, x[..., -1:], x[..., -1:]], -1)
    ix = torch.sub(p[..., 3:-1], p[..., 1:-3]).mul_(8.0 / 12.0).sub_(torch.sub(p[..., 4:], p[..., :-4]), alpha=1.0 / 12.0)
    p = torch.cat([x[..., :1, :], x[..., :1, :], x, x[..., -1:, :], x[..., -1:, :]], -2)
    iy = torch.sub(p[..., 3:-1, :], p[..., 1:-3, :]).mul_(8.0 / 12.0).sub_(
        torch.sub(p[..., 4:, :], p[..., :-4, :]), alpha=1.0 / 12.0
    )
    return torch.cat([ix, iy], 1)


def _warp_step(
    a: Tensor,
    b: Tensor,
    base: Tensor,
    limit: Tensor,
    to_norm: Tensor,
    flow: Tensor,
    iterations: int,
    irls_steps: int,
    lam: float,
    eps_d: float,
    eps_s: float,
    median: str,
) -> Tensor:
    """One warping step on one level: warp, linearise, IRLS + block-Jacobi, median.

    Args:
        a: (B, 1, H, W) β₃-smoothed reference frame I₀.
        b: (B, 1, H, W) second frame I₁ (warped with β₃ quasi-interpolation).
        base: (1, 2, H, W) pixel coordinates (x, y); limit: (1, 2, 1, 1) = (W - 1, H - 1);
        to_norm: (1, 2, 1, 1) pixel -> ``grid_sample`` scale.
        flow: (B, 2, H, W) current flow.

    Returns:
        (B, 2, H, W) the updated, median-filtered flow.
    """
    coords = base + flow
    valid = ((coords >= 0) & (coords <= limit)).all(dim=1, keepdim=True).to(a.dtype)
    bw = warp_bspline(b, coords, to_norm)
    g = _derivatives((a + bw).mul_(0.5)).mul_(valid)  # (I_x, I_y)
    it = (bw - a).mul_(valid)
    gg = g * g  # (I_x², I_y²)
    gxy = g[:, 0:1] * g[:, 1:2]
    # data residual linearised about the warp's flow w0: r(w) = r0 + I_x u + I_y v
    r0 = it - (g * flow).sum(dim=1, keepdim=True)
    gr0 = g * r0
    ed2 = eps_d * eps_d
    es2 = eps_s * eps_s
    f = flow
    sweeps = max(1, iterations // max(1, irls_steps))
    for k in range(irls_steps):
        if k == 0:
            r2 = it * it
        else:
            r = r0 + (g * f).sum(dim=1, keepdim=True)
            r2 = r * r
        wd = torch.rsqrt(r2.add_(ed2))  # data weight ψ_D'(r)/r
        dx = f[..., 1:] - f[..., :-1]
        dy = f[..., 1:, :] - f[..., :-1, :]
        wx = torch.rsqrt(dx.mul_(dx).add_(es2)).mul_(lam)  # (B, 2, H, W-1) edge weights
        wy = torch.rsqrt(dy.mul_(dy).add_(es2)).mul_(lam)  # (B, 2, H-1, W)
        diag = torch.full_like(f, 1e-9)  # keeps det > 0 where a pixel has neither gradient nor neighbours (1x1)
        diag[..., 1:] += wx
        diag[..., :-1] += wx
        diag[..., 1:, :] += wy
        diag[..., :-1, :] += wy
        diag = torch.addcmul(diag, wd, gg)  # (a11, a22)
        off = wd * gxy  # a12
        rdet = torch.addcmul(diag[:, 0:1] * diag[:, 1:2], off, off, value=-1.0).reciprocal_()
        inv_d = diag.flip(1).mul_(rdet)  # (a22, a11) / det
        inv_o = off.mul_(rdet).neg_()  # -a12 / det
        jb = gr0 * wd
        for _ in range(sweeps):
            rhs = jb.neg()
            rhs[..., 1:].addcmul_(wx, f[..., :-1])
            rhs[..., :-1].addcmul_(wx, f[..., 1:])
            rhs[..., 1:, :].addcmul_(wy, f[..., :-1, :])
            rhs[..., :-1, :].addcmul_(wy, f[..., 1:, :])
            f = torch.addcmul(inv_d * rhs, inv_o, rhs.flip(1))
    return median_filter(f, median)


def classic_flow(
    i0: Tensor,
    i1: Tensor,
    finest_level: int,
    min_size: int,
    max_levels: int,
    warps: List[int],
    iterations: List[int],
    irls_steps: int,
    lam: float,
    eps_d: float,
    eps_s: float,
    median: str,
) -> Tensor:
    """Coarse-to-fine robust flow from ``i0`` to ``i1`` (grey, (B, 1, H, W), float) -> (B, 2, H, W).

    Parameters as in :class:`ClassicFlow`; ``warps`` / ``iterations`` are indexed from the finest
    estimated level upwards, the last entry repeating for coarser levels.
    """
    b = i0.shape[0]
    pair = torch.cat([i0, i1], 1)
    sizes: List[List[int]] = [[pair.shape[-2], pair.shape[-1]]]
    for _ in range(finest_level):
        if min((pair.shape[-2] + 1) // 2, (pair.shape[-1] + 1) // 2) < min_size:
            break
        pair = decimate2(pair)
        sizes.append([pair.shape[-2], pair.shape[-1]])
    pyramid: List[Tensor] = [pair]
    while len(pyramid) < max_levels:
        top = pyramid[-1]
        if min((top.shape[-2] + 1) // 2, (top.shape[-1] + 1) // 2) < min_size:
            break
        pyramid.append(decimate2(top))
    top = pyramid[-1]
    flow = torch.zeros((b, 2, top.shape[-2], top.shape[-1]), dtype=i0.dtype, device=i0.device)
    for lvl in range(len(pyramid) - 1, -1, -1):
        p = pyramid[lvl]
        h, w = p.shape[-2], p.shape[-1]
        if flow.shape[-2] != h or flow.shape[-1] != w:
            flow = upsample_flow2(flow, h, w)
        bb = p[:, 1:2]
        ys = torch.arange(h, dtype=p.dtype, device=p.device).view(1, 1, h, 1).expand(1, 1, h, w)
        xs = torch.arange(w, dtype=p.dtype, device=p.device).view(1, 1, 1, w).expand(1, 1, h, w)
        base = torch.cat([xs, ys], 1)
        limit = base[:, :, h - 1 : h, w - 1 : w]  # (W - 1, H - 1), made on the device
        to_norm = 2.0 / limit.clamp(min=1.0)
        # I0 through the very warp that samples I1 (at zero flow it is the [1, 4, 1] / 6 smoothing,
        # bspline_smooth, up to rounding): identical frames then give an exactly zero I_t, so a still
        # scene has an exactly zero flow, not rounding noise.
        a = warp_bspline(p[:, 0:1], base.expand(b, 2, h, w), to_norm)
        n_warps = warps[min(lvl, len(warps) - 1)]
        n_iter = iterations[min(lvl, len(iterations) - 1)]
        for _ in range(n_warps):
            flow = _warp_step(a, bb, base, limit, to_norm, flow, n_iter, irls_steps, lam, eps_d, eps_s, median)
    for i in range(len(sizes) - 2, -1, -1):
        flow = upsample_flow2(flow, sizes[i][0], sizes[i][1])
    return flow


_COMPILED: List[Any] = []


def _compiled_core() -> Any:
    """``torch.jit.script(classic_flow)``, compiled once per process (plain function if that fails)."""
    if not _COMPILED:
        fn: Any = classic_flow
        try:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                fn = torch.jit.script(classic_flow)
        except Exception:  # pragma: no cover - TorchScript unavailable: run the same code eagerly
            fn = classic_flow
        _COMPILED.append(fn)
    return _COMPILED[0]


class ClassicFlow(nn.Module):
    """Dense optical flow from ``frame0`` to ``frame1`` (Sun–Roth–Black family; see module doc).

    Args:
        finest_level: finest pyramid level that is estimated (0 = full resolution, 1 = half,
            default 1); the flow is upsampled bilinearly (x 2 per level) to the frame. Frames too
            small to halve while keeping ``min_size`` are estimated at full resolution.
        min_size: smallest side of the coarsest level (default 6 pixels: deep pyramids catch
            large motions of weakly textured objects).
        max_levels: most estimated levels (default 6).
        warps: warping steps per level, from the finest estimated level up; the last entry repeats
            (default ``(2,)``: two on every level).
        iterations: block-Jacobi sweeps per warping step, same indexing (default ``(6,)``).
        irls_steps: Charbonnier re-weightings per warping step; the sweeps are split evenly
            between them (default 2).
        smoothness: λ, weight of the smoothness term (default 0.001, for intensities in [0, 1]).
        eps_data: Charbonnier ε of the data term, in intensity units (default 0.01).
        eps_smooth: Charbonnier ε of the smoothness term, in pixels (default 0.1).
        median: median filter after every warp: "separable5" (default; 5x1 then 1x5),
            "exact3", "exact5" (exact 5x5, slower) or "none".
        jit: run the eager forward through a TorchScript-compiled core (default True; same
            numbers, less Python overhead). Ignored inside ``torch.jit.script``.

    Shape:
        frame0, frame1: (B, 3, H, W) RGB or (B, 1, H, W) grey; uint8 (0..255) or float in [0, 1].
        Output: (B, 2, H, W), (u, v) = (right, down) in pixels per frame at frame resolution;
        float32 for uint8/float16/bfloat16/float32 input, float64 for float64 input. The flow is
        computed without autograd (it is not a differentiable function of the frames).

    Example:
        >>> f0 = torch.rand(1, 3, 64, 96)
        >>> f1 = torch.roll(f0, shifts=2, dims=-1)
        >>> ClassicFlow()(f0, f1).shape
        torch.Size([1, 2, 64, 96])
    """

    def __init__(
        self,
        finest_level: int = 1,
        min_size: int = 6,
        max_levels: int = 6,
        warps: Sequence[int] = (2,),
        iterations: Sequence[int] = (6,),
        irls_steps: int = 2,
        smoothness: float = 0.001,
        eps_data: float = 0.01,
        eps_smooth: float = 0.1,
        median: str = "separable5",
        jit: bool = True,
    ) -> None:
        super().__init__()
        if int(finest_level) < 0:
            raise ValueError(f"finest_level: expected >= 0, got {finest_level}")
        if int(min_size) < 2:
            raise ValueError(f"min_size: expected >= 2, got {min_size}")
        if int(max_levels) < 1:
            raise ValueError(f"max_levels: expected >= 1, got {max_levels}")
        for name, seq in (("warps", warps), ("iterations", iterations)):
            vals = [int(v) for v in seq]
            if len(vals) == 0 or min(vals) < 0:
                raise ValueError(f"{name}: expected a non-empty sequence of counts >= 0, got {list(seq)}")
        if int(irls_steps) < 1:
            raise ValueError(f"irls_steps: expected >= 1, got {irls_steps}")
        for name, val in (("smoothness", smoothness), ("eps_data", eps_data), ("eps_smooth", eps_smooth)):
            if not float(val) > 0.0:
                raise ValueError(f"{name}: expected > 0, got {val}")
        if median not in MEDIANS:
            raise ValueError(f"median: expected one of {', '.join(MEDIANS)}, got {median!r}")
        self.finest_level = int(finest_level)
        self.min_size = int(min_size)
        self.max_levels = int(max_levels)
        self.warps: List[int] = [int(v) for v in warps]
        self.iterations: List[int] = [int(v) for v in iterations]
        self.irls_steps = int(irls_steps)
        self.smoothness = float(smoothness)
        self.eps_data = float(eps_data)
        self.eps_smooth = float(eps_smooth)
        self.median = str(median)
        self.jit = bool(jit)

    def forward(self, frame0: Tensor, frame1: Tensor) -> Tensor:
        check_flow_frame_pair(frame0, frame1, "frame0", "frame1")
        dtype = work_dtype(frame0.dtype)
        i0 = to_grey(frame0, dtype)
        i1 = to_grey(frame1, dtype)
        with torch.no_grad():  # median filtering and re-weighting: not a differentiable map
            if torch.jit.is_scripting() or not self.jit:
                flow = classic_flow(
                    i0, i1, self.finest_level, self.min_size, self.max_levels, self.warps, self.iterations,
                    self.irls_steps, self.smoothness, self.eps_data, self.eps_smooth, self.median,
                )
            else:
                flow = self._compiled_forward(i0, i1)
        return flow

    @torch.jit.unused
    def _compiled_forward(self, i0: Tensor, i1: Tensor) -> Tensor:
        # Plain interpretation of the compiled graph: no profiling runs or re-specialisation per
        # input size (which cost ~0.5 s on each new size and gain nothing on the CPU).
        with torch.jit.optimized_execution(False):
            return _compiled_core()(
                i0, i1, self.finest_level, self.min_size, self.max_levels, self.warps, self.iterations,
                self.irls_steps, self.smoothness, self.eps_data, self.eps_smooth, self.median,
            )

    def extra_repr(self) -> str:
        return (
            f"finest_level={self.finest_level}, warps={self.warps}, iterations={self.iterations}, "
            f"irls_steps={self.irls_steps}, smoothness={self.smoothness}, eps_data={self.eps_data}, "
            f"eps_smooth={self.eps_smooth}, median={self.median!r}"
        )
