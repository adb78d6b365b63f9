"""Independent properties of the proto-object core and russell2014: invariances, batching,
TorchScript, dtypes, sizes, configuration handling and bad-input errors."""
from __future__ import annotations

import math

import numpy as np
import pytest
import torch

import avsm_torch
from avsm_torch.ops.kernels import border_ownership_kernels, dog_kernel, gabor_kernel, zero_crossing_radius
from avsm_torch.ops.normalization import itti_normalize, lin_rescale
from avsm_torch.proto.core import ProtoObjectCore, SubChannelLayout
from avsm_torch.proto.pyramid import ImagePyramid, level_of, pyramid_sizes, to_frame
from avsm_torch.ops.resize import resize_to

torch.set_num_threads(2)


@pytest.fixture(scope="module")
def model64():
    return avsm_torch.create_model("russell2014", dtype="float64")


@pytest.fixture(scope="module")
def model32():
    return avsm_torch.create_model("russell2014")


def _scene(h=64, w=80, seed=0, dtype=torch.float64):
    g = torch.Generator().manual_seed(seed)
    x = torch.rand(1, 3, h, w, generator=g, dtype=dtype) * 0.3
    x[:, 0, h // 4 : h // 2, w // 4 : w // 2] += 0.6
    x[:, 2, h // 2 :, w // 2 : w // 2 + 6] += 0.5
    return x


def test_kernel_check_values():
    k = dog_kernel()
    assert k.shape == (19, 19) and abs(k.sum()) < 1e-15
    assert k[9, 9] == pytest.approx(0.1748476, abs=1e-7)
    assert k[9, 10] == pytest.approx(0.085624, abs=1e-6)
    assert k[9, 12] == pytest.approx(-0.011028, abs=1e-6)
    assert zero_crossing_radius(k) == 2
    shapes = [gabor_kernel(math.radians(t), 4, 2.24, 0.5).shape for t in (0, 45, 90, 135)]
    assert shapes == [(11, 19), (15, 15), (19, 11), (15, 15)]
    shapes = [gabor_kernel(math.radians(t), 8, 3.2, 0.8).shape for t in (0, 45, 90, 135)]
    assert shapes == [(15, 17), (13, 13), (17, 15), (13, 13)]
    assert gabor_kernel(0, 4, 2.24, 0.5)[5, 9] == pytest.approx(0.015807, abs=1e-6)
    assert gabor_kernel(0, 4, 2.24, 0.5, "odd")[6, 9] == pytest.approx(0.014355, abs=1e-6)
    kp, km = border_ownership_kernels(tuple(math.radians(t) for t in (0, 45, 90, 135)))
    assert kp[2, 6, 6] == pytest.approx(0.008035, abs=1e-6) and km[2, 6, 6] == pytest.approx(0.438676, abs=1e-6)
    assert kp[1].sum() == pytest.approx(18.1484, abs=1e-4) and km[1].sum() == pytest.approx(18.3983, abs=1e-4)


def test_bessel_i0_is_correctly_rounded():
    from avsm_torch.ops.kernels import _bessel_i0

    # I0(1), I0(2) to 40 digits (Abramowitz & Stegun, Table 9.8; the power series), rounded once
    assert _bessel_i0(1.0) == float("1.266065877752008335598244625214717537607")
    assert _bessel_i0(2.0) == float("2.279585302336067267437204440811533353285")
    assert _bessel_i0(0.0) == 1.0 and _bessel_i0(-3.5) == _bessel_i0(3.5)
    xs = np.linspace(-8.5, 8.5, 171)  # the von Mises kernels' arguments rho - R0 lie in this range
    ours = np.array([_bessel_i0(float(x)) for x in xs])
    np.testing.assert_allclose(ours, np.i0(xs), rtol=4e-15, atol=0)  # numpy's (Cephes) is within a few ulp


KERNEL_BITS = r"""
import hashlib, math, sys
import numpy as np
from avsm_torch.ops.kernels import border_ownership_kernels, dog_kernel, gabor_kernel
ks = [dog_kernel(), *border_ownership_kernels(tuple(math.radians(t) for t in (0, 45, 90, 135)))]
ks += [gabor_kernel(math.radians(t), 4, 2.24, 0.5, p) for t in (0, 45, 90, 135) for p in ("even", "odd")]
print(hashlib.sha256(b"".join(np.ascontiguousarray(k).tobytes() for k in ks)).hexdigest())
"""


def test_kernels_have_the_same_bits_without_numpy_simd():
    """numpy dispatches exp/cos/sin/arctan2 to AVX-512 code where the CPU has it, which rounds
    differently from libm; the kernels must not depend on it (one last-bit difference in the
    side kernels flipped a tie of the synth_small reference case on an AVX-512 machine)."""
    import os
    import subprocess
    import sys

    try:  # numpy >= 2
        from numpy._core._multiarray_umath import __cpu_dispatch__, __cpu_features__
    except ImportError:
        from numpy.core._multiarray_umath import __cpu_dispatch__, __cpu_features__

    found = [f for f in __cpu_dispatch__ if __cpu_features__.get(f)]
    runs = []
    for disable in ("", ",".join(found)):
        env = dict(os.environ, NPY_DISABLE_CPU_FEATURES=disable)
        if not disable:
            env.pop("NPY_DISABLE_CPU_FEATURES")
        res = subprocess.run([sys.executable, "-c", KERNEL_BITS], env=env, capture_output=True, text=True, timeout=120)
        assert res.returncode == 0, res.stderr
        runs.append(res.stdout.strip())
    assert runs[0] == runs[1], f"kernel bits change when numpy's SIMD targets {found} are disabled"


def test_pyramid_sizes_check_values():
    assert [s[0] for s in pyramid_sizes(512, 512)][1:] == [363, 257, 182, 129, 92, 66, 47, 34, 25]
    assert pyramid_sizes(1044, 1328)[7] == (94, 119)
    assert [s[0] for s in pyramid_sizes(10, 10)][1:] == [8, 6, 5, 4, 3, 3, 3, 3, 3]
    assert pyramid_sizes(480, 640, factor=0.5)[-1] == (1, 2)


@pytest.mark.parametrize("size", [(256, 512), (136, 320)])
def test_to_frame_puts_pyramid_levels_back_where_they_came_from(size):
    """A frame whose value is its own column (row) coordinate: each level of its pyramid, put back
    on the frame by :func:`to_frame`, gives the coordinate again away from the borders (the
    pyramid's geometry), while the size form of Z stretches the overhanging coarse levels over
    the frame and misplaces them by many pixels."""
    hh, ww = size
    cols = torch.arange(ww, dtype=torch.float64).expand(1, 1, hh, ww).contiguous()
    rows = torch.arange(hh, dtype=torch.float64)[:, None].expand(1, 1, hh, ww).contiguous()
    for ramp, axis in ((cols, -1), (rows, -2)):
        levels = ImagePyramid(10)(ramp)
        n = size[axis]
        inner = slice(n // 5, n - n // 5)
        for k in (2, 5, 8):
            m = levels[k - 1]
            assert level_of(size, tuple(m.shape[-2:])) == k
            ours = (to_frame(m, size) - ramp)[0, 0]
            literal = (resize_to(m, size) - ramp)[0, 0]
            ours = ours[:, inner] if axis == -1 else ours[inner, :]
            literal = literal[:, inner] if axis == -1 else literal[inner, :]
            assert float(ours.abs().max()) < 0.5, (size, axis, k)
            if k == 8:
                assert float(literal.abs().max()) > 5.0
    assert level_of(size, (7, 7)) is None
    x = torch.rand(1, 1, 7, 7, dtype=torch.float64)
    assert torch.equal(to_frame(x, size), resize_to(x, size))  # not a level: the size form


def test_itti_norm_rules():
    x = torch.zeros(1, 1, 7, 7, dtype=torch.float64)
    x[0, 0, 3, 3] = 2.0
    assert float(itti_normalize(x).max()) == pytest.approx(1000.0)  # one maximum: ×100
    x[0, 0, 1, 1] = 2.0
    assert float(itti_normalize(x).abs().max()) == 0.0  # two equal peaks: factor 0
    c = torch.full((1, 1, 5, 5), 3.0, dtype=torch.float64)
    assert torch.allclose(itti_normalize(c), torch.full_like(c, 125.0))
    assert float(lin_rescale(torch.zeros(1, 1, 4, 4)).abs().max()) == 0.0


def test_subchannel_grouping_invariant_to_affine_change():
    layout = SubChannelLayout([0], [0], -1, -1, 1)
    core = ProtoObjectCore(layout).double()
    f = _scene(48, 56)[:, :1]
    a = core(f)
    b = core(3.7 * f + 2.5)
    for ga, gb in zip(a.grouping, b.grouping):
        assert torch.allclose(ga, gb, rtol=1e-9, atol=1e-9 * float(ga.abs().max()) + 1e-12)


def test_uniform_image_gives_exact_zeros(model32, model64):
    for m, dt in ((model32, torch.float32), (model64, torch.float64)):
        out = m(torch.full((2, 3, 40, 50), 0.42, dtype=dt))
        assert torch.isfinite(out.saliency).all()
        assert float(out.saliency.abs().max()) == 0.0
        assert all(float(v.abs().max()) == 0.0 for v in out.conspicuity.values())


def test_outputs_contract(model64):
    x = _scene()
    out = model64(x)
    h8, w8 = pyramid_sizes(64, 80)[7]
    assert out.saliency.shape == (1, 1, h8, w8) and out.saliency.dtype == torch.float64
    assert set(out.conspicuity) == {"intensity", "color", "orientation"}
    total = sum(out.conspicuity.values())
    assert torch.allclose(total, out.saliency, rtol=1e-12, atol=0)
    assert float(out.saliency.min()) >= 0.0 and float(out.saliency.max()) <= 1000.0
    assert len(out.grouping) == 10 and out.grouping[0].shape == (1, 3, 64, 80)


def test_batch_equals_single_runs(model64):
    xs = [_scene(seed=s) for s in range(3)]
    batch = model64(torch.cat(xs))
    for i, x in enumerate(xs):
        single = model64(x)
        assert torch.allclose(batch.saliency[i : i + 1], single.saliency, rtol=1e-10, atol=1e-10)


def test_uint8_equals_float_and_any_float_range(model64):
    x8 = (torch.rand(1, 3, 40, 48, generator=torch.Generator().manual_seed(3)) * 255).to(torch.uint8)
    a = model64(x8).saliency
    b = model64(x8.double() / 255.0).saliency
    c = model64(x8.double() * 7.0 - 100.0).saliency  # global min-max normalisation: any range
    assert torch.allclose(a, b, rtol=1e-10, atol=1e-10)
    assert torch.allclose(a, c, rtol=1e-8, atol=1e-8)


def test_float32_close_to_float64(model32, model64):
    x = _scene(96, 128)
    a = model64(x).saliency.double().flatten()
    b = model32(x.float()).saliency.double().flatten()
    cc = float(torch.corrcoef(torch.stack([a, b]))[0, 1])
    assert cc >= 0.999


def test_torchscript_equals_eager(model32):
    scripted = torch.jit.script(model32)
    x = _scene(64, 72, dtype=torch.float32)
    a = model32(x)
    b = scripted(x)
    assert torch.equal(a.saliency, b.saliency)
    assert all(torch.equal(a.conspicuity[k], b.conspicuity[k]) for k in a.conspicuity)


@pytest.mark.parametrize("size", [(3, 3), (17, 5), (5, 17), (4, 9)])
def test_small_and_odd_sizes(model32, size):
    out = model32(torch.rand(1, 3, *size))
    assert out.saliency.shape[-2:] == pyramid_sizes(*size)[7]
    assert torch.isfinite(out.saliency).all()


@pytest.mark.parametrize(
    "bad, err, words",
    [
        (torch.rand(3, 16, 16), ValueError, "4-D"),
        (torch.rand(1, 4, 16, 16), ValueError, "3 colour channels"),
        (torch.rand(1, 1, 16, 16), ValueError, "3 colour channels"),
        (torch.randint(0, 9, (1, 3, 16, 16), dtype=torch.int32), TypeError, "float or uint8"),
        (torch.full((1, 3, 16, 16), float("nan")), ValueError, "finite"),
        (torch.full((1, 3, 16, 16), float("inf")), ValueError, "finite"),
        (torch.rand(0, 3, 16, 16), ValueError, "non-empty"),
        (torch.rand(1, 3, 0, 16), ValueError, "non-empty"),
        (torch.rand(1, 3, 2, 16), ValueError, ">= 3"),
        (np.zeros((1, 3, 16, 16)), TypeError, "torch.Tensor"),
    ],
)
def test_bad_input_errors(model32, bad, err, words):
    with pytest.raises(err) as info:
        model32(bad)
    assert "x:" in str(info.value) and words in str(info.value)


def test_create_model_config_handling():
    assert "russell2014" in avsm_torch.list_models()
    assert avsm_torch.list_models("russ*") == ["russell2014"]
    with pytest.raises(ValueError, match="unknown key"):
        avsm_torch.create_model("russell2014", no_such_key=1)
    with pytest.raises(ValueError, match="unknown model"):
        avsm_torch.create_model("nope")
    with pytest.raises(ValueError, match="only 'replicate'"):
        avsm_torch.create_model("russell2014", **{"cs.padding": "zero"})
    m = avsm_torch.create_model("russell2014", **{"pyramid.levels": 9}, merge={"collapse_level": 6})
    assert m.core.pyramid.levels == 9 and m.core.merge.collapse_level == 6
    out = m(torch.rand(1, 3, 64, 64))
    assert out.saliency.shape[-2:] == pyramid_sizes(64, 64)[5]
    m = avsm_torch.create_model("russell2014", channels=["intensity"])
    assert list(m(torch.rand(1, 3, 32, 32)).conspicuity) == ["intensity"]


def test_yaml_travels_with_the_package(tmp_path):
    """The zoo's YAML files are package data (avsm_torch.configs): the *installed* package has them.

    Run in a subprocess from an empty folder, so the import resolves to the installed copy (a
    wheel or an editable install), not to the checkout on sys.path.
    """
    import subprocess
    import sys
    from pathlib import Path

    code = (
        "import importlib.resources as r, avsm_torch; "
        "print(r.files('avsm_torch.configs').joinpath('russell2014.yaml').read_text(), end=''); "
        "assert avsm_torch.create_model('avsm1') is not None"
    )
    env = {k: v for k, v in __import__("os").environ.items() if k != "PYTHONPATH"}
    res = subprocess.run([sys.executable, "-c", code], cwd=tmp_path, capture_output=True, text=True, env=env)
    assert res.returncode == 0, res.stderr[-2000:]
    checkout = Path(__file__).resolve().parents[1] / "configs" / "russell2014.yaml"
    if checkout.exists():
        assert res.stdout == checkout.read_text()
    cfg = avsm_torch.get_config("russell2014")
    assert cfg["pyramid"]["factor_half"] == 0.7071 and cfg["merge"]["collapse_level"] == 8

def _replicate_correlate(x: torch.Tensor, k: torch.Tensor) -> torch.Tensor:
    """Oracle: (B, U, H, W) maps each correlated with one odd-sized kernel, replicate padding."""
    b, u, h, w = x.shape
    ph, pw = k.shape[0] // 2, k.shape[1] // 2
    xp = torch.nn.functional.pad(x.reshape(b * u, 1, h, w), [pw, pw, ph, ph], mode="replicate")
    return torch.nn.functional.conv2d(xp, k[None, None].to(x.dtype)).reshape(b, u, h, w)


def test_fused_level_bank_equals_one_correlation_per_kernel():
    """The level bank's shared correlations give the CS responses (DoG of the DoG sub-channels'
    maps, orientation Gabors of the intensity map) and the edge energies sqrt(E² + O²) that one
    replicate-padded correlation per kernel and map gives."""
    core = avsm_torch.create_model("russell2014", dtype="float64").core
    bank = core.level_bank
    p = torch.rand(2, 5, 37, 45, dtype=torch.float64)
    s, c = bank(p)
    cs_k = bank.cs.kernel_list()
    dog = _replicate_correlate(p, cs_k[0])
    ori = torch.cat([_replicate_correlate(p[:, :1], k) for k in cs_k[1:]], 1)
    want_s = torch.cat([dog.index_select(1, bank.cs.dog_index), ori], 1)
    ek = bank.edges.kernel_list()
    n = len(ek) // 2
    want_c = torch.stack([torch.hypot(_replicate_correlate(p, ek[o]), _replicate_correlate(p, ek[n + o])) for o in range(n)], 2)
    assert [tuple(k.shape) for k in ek[:n]] == [(11, 19), (15, 15), (19, 11), (15, 15)]
    assert s.shape == (2, 9, 37, 45) and c.shape == (2, 5, 4, 37, 45)
    assert torch.allclose(s, want_s, rtol=0, atol=1e-13)
    assert torch.allclose(c, want_c, rtol=0, atol=1e-13)


def _bo_all_levels(bo, light, dark, edges):
    side = bo.side_table(light, dark)
    out = [bo(side, k, edges[k]) for k in range(len(edges))]
    return [o[0] for o in out], [o[1] for o in out]


def test_border_ownership_fast_path_equals_general_formula():
    """w_opp = 1 uses two combined correlations per orientation; the four-product formula agrees."""
    from avsm_torch.proto.border_ownership import BorderOwnership

    fast = BorderOwnership().double()
    general = BorderOwnership(w_opp=0.5).double()
    general.w_opp = 1.0  # the general (four side products) path, evaluated at w_opp = 1
    g = torch.Generator().manual_seed(1)
    sizes = pyramid_sizes(30, 40)
    light = [torch.rand(1, 2, h, w, generator=g, dtype=torch.float64) for h, w in sizes]
    dark = [torch.rand(1, 2, h, w, generator=g, dtype=torch.float64) * (torch.rand(1, 2, h, w, generator=g) > 0.5) for h, w in sizes]
    edges = [torch.rand(1, 2, 4, h, w, generator=g, dtype=torch.float64) for h, w in sizes]
    a, b = _bo_all_levels(fast, light, dark, edges), _bo_all_levels(general, light, dark, edges)
    for x, y in zip(a[0] + a[1], b[0] + b[1]):
        assert torch.allclose(x, y, rtol=1e-12, atol=1e-10)


@pytest.mark.parametrize("alpha", [1.0, 0.7])
def test_border_ownership_in_place_path_equals_autograd_path(alpha):
    """Without gradients the BO responses are computed in place; with gradients the same formula
    runs out of place (autograd-safe). Both give the same bits, and the gradient path backpropagates."""
    from avsm_torch.proto.border_ownership import BorderOwnership

    bo = BorderOwnership(alpha=alpha).double()
    g = torch.Generator().manual_seed(3)
    sizes = pyramid_sizes(24, 36)
    light = [torch.rand(1, 2, h, w, generator=g, dtype=torch.float64) for h, w in sizes]
    dark = [torch.rand(1, 2, h, w, generator=g, dtype=torch.float64) for h, w in sizes]
    edges = [torch.rand(1, 2, 4, h, w, generator=g, dtype=torch.float64) for h, w in sizes]
    with torch.no_grad():
        quick = _bo_all_levels(bo, light, dark, edges)
    light[0].requires_grad_(True)
    slow = _bo_all_levels(bo, light, dark, edges)
    for x, y in zip(quick[0] + quick[1], slow[0] + slow[1]):
        assert torch.equal(x, y.detach())
    sum(t.sum() for t in slow[0] + slow[1]).backward()
    assert light[0].grad is not None and torch.isfinite(light[0].grad).all() and light[0].grad.abs().sum() > 0


@pytest.mark.parametrize("size", [(13, 13), (30, 47), (64, 121)])
def test_spectral_same_mode_equals_zero_padded_correlation(size):
    """SpectralCorrelator.same (no padded copy, centred kernel spectrum) equals the correlation of
    the zero-padded planes, Σ_c X_c ⋆ K_c, computed directly."""
    from avsm_torch.ops.spectral import SpectralCorrelator

    g = torch.Generator().manual_seed(4)
    k = torch.randn(3, 13, 9, generator=g, dtype=torch.float64)
    x = torch.randn(2, 3, *size, generator=g, dtype=torch.float64)
    want = torch.nn.functional.conv2d(x, k[None], padding=(6, 4))[:, 0]
    got = SpectralCorrelator(k).same(x)
    assert got.shape == want.shape
    assert torch.allclose(got, want, rtol=0, atol=1e-12 * float(want.abs().max()))


@pytest.mark.parametrize("budget", [1, 2**14, 2**30])
@pytest.mark.parametrize("size", [(13, 13), (30, 47)])
def test_spectral_bank_equals_direct_correlation_of_each_plane(size, budget):
    """SpectralBank: plane c correlated with each of its own kernels, in 'same' (zero padding)
    and 'valid' mode, equals conv2d of that plane with that kernel, whatever the chunking
    (a tiny budget forces one item and one kernel per transform)."""
    from avsm_torch.ops.spectral_bank import SpectralBank

    g = torch.Generator().manual_seed(11)
    k = torch.randn(2, 3, 7, 5, generator=g, dtype=torch.float64)
    x = torch.randn(3, 2, *size, generator=g, dtype=torch.float64)
    bank = SpectralBank(k, max_buffer_bytes=budget)
    for mode, pad in (("same", (3, 2)), ("valid", (0, 0))):
        got = bank(x, mode)
        for c in range(2):
            want = torch.nn.functional.conv2d(x[:, c : c + 1], k[c][:, None], padding=pad)
            assert got[:, c].shape == want.shape
            assert torch.allclose(got[:, c], want, rtol=0, atol=1e-12 * float(want.abs().max()))


@pytest.mark.parametrize("w_opp", [1.0, 0.5])
def test_border_ownership_fft_side_activity_equals_direct(w_opp):
    from avsm_torch.proto.border_ownership import BorderOwnership

    g = torch.Generator().manual_seed(12)
    light = torch.rand(2, 3, 50, 70, generator=g, dtype=torch.float64)
    dark = torch.rand(2, 3, 50, 70, generator=g, dtype=torch.float64)
    direct = BorderOwnership(w_opp=w_opp, fft="never").double().side_activity(light, dark)
    fft = BorderOwnership(w_opp=w_opp, fft="always").double().side_activity(light, dark)
    assert fft.shape == direct.shape == (2, 3, 8 if w_opp == 1.0 else 16, 50, 70)
    assert torch.allclose(fft, direct, rtol=0, atol=1e-13 * float(direct.abs().max()))


@pytest.mark.parametrize("dtype", [torch.float32, torch.float64])
@pytest.mark.parametrize("w_opp", [1.0, 0.5])
def test_side_table_from_cs_and_gain_equals_light_and_dark(w_opp, dtype):
    """Side planes formed from S and κ (κ·S, κ·|S|) give the bits of those formed from the
    normalised light and dark maps, with and without autograd, on levels with zeros and κ = 0."""
    from avsm_torch.ops.normalization import cs_gain, cs_normalize
    from avsm_torch.proto.border_ownership import BorderOwnership

    g = torch.Generator().manual_seed(21)
    cs = [torch.randn(1, 3, 60, 80, generator=g, dtype=dtype), torch.randn(1, 3, 42, 57, generator=g, dtype=dtype)]
    cs[0][..., 10:20, 10:30] = 0.0
    cs[1][:, 1] = 0.0  # |S| = 0: κ = 0
    bo = BorderOwnership(w_opp=w_opp).to(dtype)
    lds = [cs_normalize(s) for s in cs]
    gains = [cs_gain(s) for s in cs]
    assert float(gains[1][0, 1]) == 0.0
    want = bo.side_table([a for a, _ in lds], [b for _, b in lds]).table
    got = bo.side_table(cs, cs, None, gains).table
    assert torch.equal(got, want)
    leaf = [s.clone().requires_grad_(True) for s in cs]
    graded = bo.side_table(leaf, leaf, None, [cs_gain(s) for s in leaf]).table
    assert torch.equal(graded.detach(), want)
    graded.sum().backward()
    assert all(t.grad is not None and bool(torch.isfinite(t.grad).all()) for t in leaf)


def test_level_bank_fft_equals_direct():
    m = avsm_torch.create_model("russell2014", dtype="float64")
    lb = m.core.level_bank
    p = torch.rand(1, 5, 60, 84, generator=torch.Generator().manual_seed(13), dtype=torch.float64)
    lb.fft = "never"
    s1, c1 = lb(p)
    lb.fft = "always"
    s2, c2 = lb(p)
    assert torch.allclose(s2, s1, rtol=0, atol=1e-13 * float(s1.abs().max()))
    assert torch.allclose(c2, c1, rtol=0, atol=1e-13 * float(c1.abs().max()))


def test_grouping_fft_chunks_give_the_same_map():
    """The FFT grouping runs in chunks of sub-channels; one chunk per sub-channel equals one
    chunk for all of them."""
    from avsm_torch.proto.grouping import Grouping

    g = torch.Generator().manual_seed(14)
    bp = torch.rand(2, 3, 4, 60, 70, generator=g, dtype=torch.float64)
    bm = torch.rand(2, 3, 4, 60, 70, generator=g, dtype=torch.float64)
    gr = Grouping(fft="always").double()
    gr.spectral_buffer_bytes = 2**40
    whole = gr(bp, bm)
    gr.spectral_buffer_bytes = 1
    assert torch.equal(gr(bp, bm), whole)


def test_grouping_gradient_path_equals_in_place_path():
    from avsm_torch.proto.grouping import Grouping

    gr = Grouping().double()
    g = torch.Generator().manual_seed(6)
    bp = torch.rand(1, 2, 4, 64, 80, generator=g, dtype=torch.float64)
    bm = torch.rand(1, 2, 4, 64, 80, generator=g, dtype=torch.float64)
    assert gr._use_fft(bp, 64, 80)
    with torch.no_grad():
        quick = gr(bp, bm)
    bp.requires_grad_(True)
    slow = gr(bp, bm)
    assert torch.allclose(quick, slow.detach(), rtol=0, atol=1e-12 * float(quick.abs().max()))
    slow.sum().backward()
    assert bp.grad is not None and torch.isfinite(bp.grad).all() and bp.grad.abs().sum() > 0


def test_grouping_fft_path_equals_direct_path():
    from avsm_torch.proto.grouping import Grouping

    g = torch.Generator().manual_seed(2)
    bp = torch.rand(1, 2, 4, 60, 70, generator=g, dtype=torch.float64)
    bm = torch.rand(1, 2, 4, 60, 70, generator=g, dtype=torch.float64) * 1.1
    bm[..., 20:30, 20:30] = bp[..., 20:30, 20:30]  # Δ = 0 exactly: no contribution
    direct = Grouping(fft="never")(bp, bm)
    fft = Grouping(fft="always")(bp, bm)
    assert torch.allclose(fft, direct, rtol=0, atol=1e-12 * float(direct.max()))


def test_saliency_is_differentiable_with_respect_to_the_input():
    """Gradient-based attribution through the fixed-weight model: backward runs through every
    stage (FFT grouping path included at this size) and gives a finite, non-zero input gradient."""
    m = avsm_torch.create_model("russell2014")
    x = torch.rand(1, 3, 96, 128, generator=torch.Generator().manual_seed(8), requires_grad=True)
    assert m.core.grouping._use_fft(x, 96, 128)
    m(x).saliency.sum().backward()
    assert x.grad is not None and torch.isfinite(x.grad).all() and float(x.grad.abs().sum()) > 0


def test_row_blocks_of_the_pixel_local_pass_give_the_same_maps():
    """BO responses and the winner-take-all run a block of rows at a time on large levels; any
    block size (here 8 rows, and the whole level at once) gives the same bits."""
    m = avsm_torch.create_model("russell2014", dtype="float64")
    x = torch.rand(1, 3, 64, 96, generator=torch.Generator().manual_seed(15), dtype=torch.float64)
    m.core.band_bytes = 2**40
    whole = m(x)
    m.core.band_bytes = 1
    blocks = m(x)
    assert torch.equal(blocks.saliency, whole.saliency)
    for a, b in zip(blocks.grouping, whole.grouping):
        assert torch.equal(a, b)
