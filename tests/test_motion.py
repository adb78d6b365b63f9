"""Motion channel: optical-flow backends, flow magnitude, the last-frame option, a real clip.

Accuracy is measured on synthetic sequences whose flow is known exactly: a smooth random texture
(sum of Gaussian-filtered noise octaves) on a 2x finer grid is a continuous function through
bicubic interpolation, and both frames sample that same function, the second one at the
inverse-mapped positions, so the true flow is the mapping itself. Run with ``pytest -s`` to see
the endpoint-error table (ours, OpenCV DIS "medium", Farnebäck).
"""
from __future__ import annotations

import importlib.util
import math
import os
from typing import Callable, Dict, Optional, Tuple

import numpy as np
import pytest
import torch
import torch.nn.functional as F

from avsm_torch.flow import ClassicFlow, OpenCVFlow, RAFTFlow
from avsm_torch.flow.median import median3, median_exact, median_separable5
from avsm_torch.flow.sampling import bspline_smooth, decimate2, upsample_flow2, warp_bspline
from avsm_torch.motion import MotionMagnitude, MotionStream, OpticalFlow, flow_magnitude, motion_sequence

H, W = 128, 256
MARGIN = 8  # border excluded from the endpoint error (pixels that leave the frame)

# ----------------------------------------------------------------------------- synthetic sequences


def _smooth_noise(gen: torch.Generator, h: int, w: int, sigmas=(1.5, 3.0, 6.0, 12.0)) -> torch.Tensor:
    """Sum of unit-variance Gaussian-filtered noise octaves, mapped to mean 0.5, std 0.15."""
    out = torch.zeros(1, 1, h, w, dtype=torch.float64)
    for s in sigmas:
        n = torch.randn(1, 1, h, w, generator=gen, dtype=torch.float64)
        r = int(math.ceil(3 * s))
        x = torch.arange(-r, r + 1, dtype=torch.float64)
        g = torch.exp(-0.5 * (x / s) ** 2)
        g = g / g.sum()
        n = F.conv2d(F.pad(n, (r, r, 0, 0), mode="reflect"), g.view(1, 1, 1, -1))
        n = F.conv2d(F.pad(n, (0, 0, r, r), mode="reflect"), g.view(1, 1, -1, 1))
        out += n / n.std()
    out = (out - out.mean()) / out.std()
    return (0.5 + 0.15 * out).clamp(0.02, 0.98)


class _Texture:
    """A continuous texture: bicubic interpolation of noise on a 2x grid around the frame."""

    def __init__(self, gen: torch.Generator, up: int = 2, pad: int = 40) -> None:
        self.up, self.pad = up, pad
        self.grid = _smooth_noise(gen, (H + 2 * pad) * up, (W + 2 * pad) * up)

    def __call__(self, x: torch.Tensor, y: torch.Tensor) -> torch.Tensor:
        """Texture at frame coordinates (x, y) (pixel centres at integers)."""
        gh, gw = self.grid.shape[-2:]
        gx = (x + self.pad) * self.up
        gy = (y + self.pad) * self.up
        g = torch.stack([2 * gx / (gw - 1) - 1, 2 * gy / (gh - 1) - 1], -1)[None]
        return F.grid_sample(self.grid, g, mode="bicubic", align_corners=True, padding_mode="border")[0, 0]


def _quantise(im: torch.Tensor) -> torch.Tensor:
    return (im.clamp(0, 1) * 255).round().to(torch.uint8)


Sequence = Tuple[torch.Tensor, torch.Tensor, torch.Tensor, Optional[torch.Tensor]]


def make_sequence(kind: str, seed: int = 0) -> Sequence:
    """(frame0, frame1) as (1, 1, H, W) uint8, the true flow (2, H, W) and, for "objects", their mask."""
    gen = torch.Generator().manual_seed(seed)
    y, x = torch.meshgrid(torch.arange(H, dtype=torch.float64), torch.arange(W, dtype=torch.float64), indexing="ij")
    cx, cy = (W - 1) / 2, (H - 1) / 2
    bg = _Texture(gen)
    mask = None
    if kind != "objects":
        if kind == "translation":  # sub-pixel shift
            tx, ty = 2.3, -1.7
            fwd: Callable = lambda px, py: (px + tx, py + ty)
            inv: Callable = lambda qx, qy: (qx - tx, qy - ty)
        elif kind == "rotation":  # 3 degrees about the centre (up to ~7.5 px at the corners)
            c, s = math.cos(math.radians(3.0)), math.sin(math.radians(3.0))
            fwd = lambda px, py: (cx + c * (px - cx) - s * (py - cy), cy + s * (px - cx) + c * (py - cy))
            inv = lambda qx, qy: (cx + c * (qx - cx) + s * (qy - cy), cy - s * (qx - cx) + c * (qy - cy))
        elif kind == "zoom":  # 3 % about the centre
            z = 1.03
            fwd = lambda px, py: (cx + z * (px - cx), cy + z * (py - cy))
            inv = lambda qx, qy: (cx + (qx - cx) / z, cy + (qy - cy) / z)
        else:
            raise ValueError(kind)
        i0 = bg(x, y)
        i1 = bg(*inv(x, y))  # I1(A(p)) = T(p) = I0(p)
        fx, fy = fwd(x, y)
        flow = torch.stack([fx - x, fy - y])
    else:  # two objects with their own textures translating differently over a static background
        objects = [("disc", (70.0, 62.0), 24.0, (3.4, 1.2), 0.35), ("rect", (182.0, 66.0), (28.0, 20.0), (-2.1, 2.6), -0.3)]
        i0 = bg(x, y)
        i1 = i0.clone()
        flow = torch.zeros(2, H, W, dtype=torch.float64)
        mask = torch.zeros(H, W, dtype=torch.bool)
        for shape, (ox, oy), size, (tx, ty), shift in objects:
            tex = _Texture(gen)

            def alpha(px, py):
                if shape == "disc":
                    d = size - torch.sqrt((px - ox) ** 2 + (py - oy) ** 2)
                else:
                    d = torch.minimum(size[0] - (px - ox).abs(), size[1] - (py - oy).abs())
                return (d + 0.5).clamp(0, 1)  # one-pixel antialiased edge

            a0, a1 = alpha(x, y), alpha(x - tx, y - ty)
            i0 = a0 * (0.7 * tex(x, y) + 0.15 + shift * 0.5) + (1 - a0) * i0
            i1 = a1 * (0.7 * tex(x - tx, y - ty) + 0.15 + shift * 0.5) + (1 - a1) * i1
            inside = a0 > 0.5
            flow[0][inside] = tx
            flow[1][inside] = ty
            mask |= inside
    return _quantise(i0)[None, None], _quantise(i1)[None, None], flow.float(), mask


def epe(est: torch.Tensor, truth: torch.Tensor, mask: Optional[torch.Tensor] = None) -> float:
    """Average endpoint error over the frame less a MARGIN border (and inside ``mask``)."""
    e = torch.sqrt(((est.float() - truth) ** 2).sum(0))
    region = torch.zeros_like(e, dtype=torch.bool)
    region[MARGIN:-MARGIN, MARGIN:-MARGIN] = True
    if mask is not None:
        region &= mask
    return float(e[region].mean())


KINDS = ("translation", "rotation", "zoom", "objects")


@pytest.fixture(scope="module")
def sequences() -> Dict[str, Sequence]:
    return {k: make_sequence(k) for k in KINDS}


# ----------------------------------------------------------------------------- accuracy


@pytest.mark.parametrize("kind", KINDS)
def test_endpoint_error_not_worse_than_dis(sequences, kind):
    """Default torch backend vs OpenCV DIS (preset "medium") and Farnebäck on exactly known flow."""
    f0, f1, truth, mask = sequences[kind]
    est = {name: OpticalFlow(b)(f0, f1)[0] for name, b in (("ours", "torch"), ("dis", "opencv-dis"), ("farneback", "opencv-farneback"))}
    err = {name: epe(v, truth) for name, v in est.items()}
    line = f"\n[epe] {kind:11s} ours {err['ours']:.3f}  DIS {err['dis']:.3f}  Farneback {err['farneback']:.3f} px"
    if mask is not None:
        obj = {name: epe(v, truth, mask) for name, v in est.items()}
        line += f"  | on the objects: ours {obj['ours']:.3f}  DIS {obj['dis']:.3f}  Farneback {obj['farneback']:.3f}"
    print(line)
    assert err["ours"] <= err["dis"]
    assert err["ours"] < 0.2  # and in absolute terms a small fraction of a pixel
    if mask is not None:
        assert obj["ours"] <= obj["dis"]


def test_translation_has_no_subpixel_bias(sequences):
    """The mean flow of a (2.3, -1.7) px shift is right to 0.02 px (no pull towards whole pixels)."""
    f0, f1, truth, _ = sequences["translation"]
    est = OpticalFlow()(f0, f1)[0, :, MARGIN:-MARGIN, MARGIN:-MARGIN].mean((1, 2))
    print(f"\n[bias] mean flow {est.tolist()} for truth (2.3, -1.7)")
    assert torch.allclose(est, torch.tensor([2.3, -1.7]), atol=0.02)


def test_identical_frames_give_exactly_zero_flow(sequences):
    f0 = sequences["objects"][0]
    for backend in ("torch", "opencv-dis"):  # (Farnebäck does not give exact zeros)
        assert float(MotionMagnitude(backend)(f0, next_frame=f0).abs().max()) == 0.0, backend
    assert float(OpticalFlow(finest_level=0)(f0, f0).abs().max()) == 0.0


# ----------------------------------------------------------------------------- graph properties


@pytest.fixture(scope="module")
def pair(sequences):
    f0, f1, _, _ = sequences["rotation"]
    return f0[..., :64, :96].float() / 255, f1[..., :64, :96].float() / 255


def test_scripted_equals_eager(pair):
    f0, f1 = pair
    eager = OpticalFlow()
    scripted = torch.jit.script(OpticalFlow())
    assert torch.equal(scripted(f0, f1), eager(f0, f1))
    plain = OpticalFlow(jit=False)  # the eager core without TorchScript: same numbers up to rounding
    assert torch.allclose(plain(f0, f1), eager(f0, f1), atol=1e-5)
    mm = torch.jit.script(MotionMagnitude())
    assert torch.equal(mm(f0, next_frame=f1), MotionMagnitude()(f0, next_frame=f1))
    uv = eager(f0, f1)
    assert torch.equal(mm(f0, flow=uv), flow_magnitude(uv))


def test_batch_dtype_and_layout_invariances(pair):
    f0, f1 = pair
    of = OpticalFlow()
    single = torch.cat([of(f0, f1), of(f1, f0)])
    batched = of(torch.cat([f0, f1]), torch.cat([f1, f0]))
    assert torch.allclose(batched, single, atol=1e-5)  # items do not interact
    rgb = of(f0.repeat(1, 3, 1, 1), f1.repeat(1, 3, 1, 1))  # grey = R = G = B
    assert torch.allclose(rgb, of(f0, f1), atol=5e-3)  # (0.299 + 0.587 + 0.114) x rounds differently
    u8 = of((f0 * 255).round().to(torch.uint8), (f1 * 255).round().to(torch.uint8))
    assert u8.dtype == torch.float32 and torch.allclose(u8, of(f0, f1), atol=5e-3)  # f0, f1 are exact /255
    f64 = of(f0.double(), f1.double())
    assert f64.dtype == torch.float64 and torch.allclose(f64.float(), of(f0, f1), atol=5e-3)
    assert of(f0.half(), f1.half()).dtype == torch.float32


def test_flow_sign_convention():
    """A pattern moving right/down gives positive u/v; the magnitude is the vector length."""
    f0 = make_sequence("translation", seed=3)[0].float() / 255
    shifted = torch.roll(f0, shifts=(1, 2), dims=(-2, -1))  # content moves 2 right, 1 down
    uv = OpticalFlow()(f0, shifted)[0, :, MARGIN:-MARGIN, MARGIN:-MARGIN].mean((1, 2))
    assert torch.allclose(uv, torch.tensor([2.0, 1.0]), atol=0.05)
    m = MotionMagnitude()(f0, next_frame=shifted)[0, 0, MARGIN:-MARGIN, MARGIN:-MARGIN].mean()
    assert abs(float(m) - math.sqrt(5.0)) < 0.05


def test_full_resolution_and_exact_median_options(pair):
    f0, f1 = pair
    for kw in (dict(finest_level=0), dict(median="exact5"), dict(median="exact3"), dict(median="none"), dict(warps=[3, 2], iterations=[8, 6])):
        uv = OpticalFlow(**kw)(f0, f1)
        assert uv.shape == (1, 2, 64, 96) and bool(torch.isfinite(uv).all()), kw


def test_tiny_and_odd_frames():
    g = torch.Generator().manual_seed(0)
    for h, w in ((1, 1), (5, 7), (13, 31), (37, 53)):
        f0 = torch.rand(2, 3, h, w, generator=g)
        uv = OpticalFlow()(f0, f0.flip(-1))
        assert uv.shape == (2, 2, h, w) and bool(torch.isfinite(uv).all())


@pytest.mark.skipif(not torch.cuda.is_available(), reason="no CUDA device")
def test_cuda_matches_cpu(pair):
    f0, f1 = pair
    cpu = OpticalFlow()(f0, f1)
    gpu = OpticalFlow()(f0.cuda(), f1.cuda())
    assert gpu.device.type == "cuda" and torch.allclose(gpu.cpu(), cpu, atol=1e-3)


# ----------------------------------------------------------------------------- building blocks


def test_median_filters_match_references():
    scipy_ndimage = pytest.importorskip("scipy.ndimage")
    x = torch.randn(2, 2, 23, 31, generator=torch.Generator().manual_seed(1), dtype=torch.float64)
    ref3 = torch.from_numpy(scipy_ndimage.median_filter(x.numpy(), size=(1, 1, 3, 3), mode="nearest"))
    ref5 = torch.from_numpy(scipy_ndimage.median_filter(x.numpy(), size=(1, 1, 5, 5), mode="nearest"))
    assert torch.equal(median3(x), ref3)
    assert torch.equal(median_exact(x, 5), ref5)
    col = scipy_ndimage.median_filter(x.numpy(), size=(1, 1, 5, 1), mode="nearest")
    sep = torch.from_numpy(scipy_ndimage.median_filter(col, size=(1, 1, 1, 5), mode="nearest"))
    assert torch.equal(median_separable5(x), sep)


def test_bspline_warp_reproduces_smoothing_and_ramps():
    g = torch.Generator().manual_seed(2)
    img = torch.rand(2, 1, 20, 30, generator=g, dtype=torch.float64)
    yy, xx = torch.meshgrid(torch.arange(20.0, dtype=torch.float64), torch.arange(30.0, dtype=torch.float64), indexing="ij")
    grid = torch.stack([xx, yy])[None].expand(2, 2, 20, 30)
    assert torch.allclose(warp_bspline(img, grid), bspline_smooth(img), atol=1e-12)  # zero flow = β3 at integers
    ramp = (0.3 * xx - 0.2 * yy)[None, None].expand(2, 1, 20, 30)
    shift = torch.rand(2, 2, 20, 30, generator=g, dtype=torch.float64) * 4 - 2
    pos = grid + shift
    inside = ((pos[:, 0] > 2) & (pos[:, 0] < 27) & (pos[:, 1] > 2) & (pos[:, 1] < 17)).unsqueeze(1)
    want = 0.3 * pos[:, :1] - 0.2 * pos[:, 1:]
    got = warp_bspline(ramp.contiguous(), pos)
    assert torch.allclose(got[inside], want[inside], atol=1e-9)  # β3 quasi-interpolation is exact on ramps


def test_pyramid_steps_match_bilinear_resampling():
    x = torch.rand(1, 2, 24, 40, generator=torch.Generator().manual_seed(3), dtype=torch.float64)
    ref = F.interpolate(x, size=(12, 20), mode="bilinear", antialias=True, align_corners=False)
    assert torch.allclose(decimate2(x)[..., 1:-1, 1:-1], ref[..., 1:-1, 1:-1], atol=1e-12)
    assert decimate2(x[..., :23, :39]).shape[-2:] == (12, 20)
    up = upsample_flow2(x, 47, 80)
    ref = 2 * F.interpolate(x, size=(48, 80), mode="bilinear", align_corners=False)[..., :47, :]
    assert torch.allclose(up, ref, atol=1e-12)
