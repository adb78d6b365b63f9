"""The fast layouts of the core give the maps of the plain formulations: the memory-bounded and
channels-last correlations (``ops.conv``), and the optional ``torch.compile`` path's fall-back."""
from __future__ import annotations

import warnings

import pytest
import torch
import torch.nn.functional as F

import avsm_torch
from avsm_torch.models import compile as compile_mod
from avsm_torch.ops.conv import correlate2d
from avsm_torch.ops.resize import MatlabResize, axis_matrix


@pytest.mark.parametrize("groups", [1, 2])
def test_tiled_float64_correlation_equals_conv2d(groups):
    """Row bands and batch chunks (a tiny buffer bound forces both) compute the same correlation."""
    g = torch.Generator().manual_seed(0)
    x = torch.rand(3, 4, 41, 57, generator=g, dtype=torch.float64)
    w = torch.randn(6, 4 // groups, 13, 9, generator=g, dtype=torch.float64)
    want = F.conv2d(x, w, padding=6 if groups == 1 else 0, groups=groups) if groups == 1 else F.conv2d(x, w, groups=groups)
    for budget in (10_000, 200_000, 10**9):
        got = correlate2d(x, w, padding=6 if groups == 1 else 0, groups=groups, max_buffer_bytes=budget)
        assert got.shape == want.shape and got.is_contiguous()
        assert torch.allclose(got, want, rtol=0, atol=1e-13 * float(want.abs().max()))


@pytest.mark.parametrize("size,scale", [((300, 700), (0.7071, 0.7071)), ((530, 90), (37 / 530, 1000 / 90))])
def test_banded_resize_equals_the_dense_matrix(size, scale):
    """Long axes go block by block through their input windows: the dense product's values,
    with the mirror taps at both ends, when shrinking (antialiased) and when enlarging."""
    g = torch.Generator().manual_seed(2)
    x = torch.rand(2, 3, *size, generator=g, dtype=torch.float64)
    out_h, out_w = (int(round(size[0] * scale[0] + 0.4999)), int(round(size[1] * scale[1] + 0.4999)))
    a_h = axis_matrix(size[0], out_h, scale[0])
    a_w = axis_matrix(size[1], out_w, scale[1])
    want = (a_h @ x) @ a_w.t() if scale[0] <= scale[1] else a_h @ (x @ a_w.t())
    r = MatlabResize()
    r.band_block = 16  # many blocks, window edges everywhere
    got = r.resize(x, out_h, out_w, scale[0], scale[1], "cubic")
    assert max(size) >= r.banded_min
    assert torch.allclose(got, want, rtol=0, atol=1e-14)
    got32 = torch.jit.script(r).resize(x.float(), out_h, out_w, scale[0], scale[1], "cubic")
    assert torch.allclose(got32.double(), want, rtol=0, atol=1e-5)


@pytest.mark.parametrize("centred", [True, False])
def test_direct_dft_kernel_spectra_equal_the_fft(centred):
    """Large grids take the kernel spectra by a direct DFT of the taps: the FFT's spectra."""
    from avsm_torch.ops import spectral

    g = torch.Generator().manual_seed(3)
    k = torch.randn(5, 13, 19, generator=g, dtype=torch.float64)
    fh, fw = 90, 75  # odd and even lengths, both smaller than 2**20 points: the FFT path
    want = spectral.kernel_spectra(k, fh, fw, centred, torch.float64, spectral.DFT_MIN_POINTS)
    got = spectral.kernel_spectra(k, fh, fw, centred, torch.float64, 1)
    got32 = spectral.kernel_spectra(k, fh, fw, centred, torch.float32, 1)
    assert got.dtype == torch.complex128 and got32.dtype == torch.complex64
    peak = float(want.abs().max())
    assert float((got - want).abs().max()) <= 1e-13 * peak
    assert float((got32.to(torch.complex128) - want).abs().max()) <= 1e-6 * peak


def test_model_with_direct_dft_spectra_equals_the_default(monkeypatch):
    """The whole model with every kernel spectrum from the direct DFT (the arithmetic of the
    first levels of 2K and 4K frames) gives the default maps in float64."""
    from avsm_torch.ops import spectral

    g = torch.Generator().manual_seed(4)
    x = F.interpolate(torch.rand(1, 3, 9, 13, generator=g, dtype=torch.float64), size=(72, 100), mode="bilinear")
    want = avsm_torch.create_model("russell2014", dtype="float64")(x).saliency
    monkeypatch.setattr(spectral, "DFT_MIN_POINTS", 1)
    got = avsm_torch.create_model("russell2014", dtype="float64")(x).saliency
    assert float((got - want).abs().max()) <= 1e-10 * float(want.abs().max())


def test_channels_last_float32_correlation_equals_conv2d():
    g = torch.Generator().manual_seed(1)
    x = torch.rand(9, 2, 70, 90, generator=g)
    w = torch.randn(8, 2, 13, 13, generator=g)
    want = F.conv2d(x.double(), w.double(), padding=6)
    got = correlate2d(x, w, padding=6)
    assert got.dtype == torch.float32 and got.is_contiguous()
    assert torch.allclose(got.double(), want, rtol=0, atol=1e-5 * float(want.abs().max()))


def test_float64_model_output_does_not_depend_on_the_tiling(monkeypatch):
    """The whole model with a buffer bound so small that every correlation is tiled."""
    m = avsm_torch.create_model("russell2014", dtype="float64")
    x = torch.rand(1, 3, 48, 64, generator=torch.Generator().manual_seed(2), dtype=torch.float64)
    with torch.no_grad():
        want = m(x).saliency
        import avsm_torch.ops.conv as conv

        monkeypatch.setattr(conv, "MAX_BUFFER_BYTES", 2_000_000)
        monkeypatch.setattr(conv.correlate2d, "__defaults__", (0, 1, 2_000_000))
        got = m(x).saliency
    assert torch.allclose(got, want, rtol=0, atol=1e-12 * float(want.abs().max()))


def test_compile_falls_back_to_eager_with_one_warning_without_a_compiler(monkeypatch):
    monkeypatch.setattr(compile_mod, "cpp_compiler", lambda: None)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        m = avsm_torch.create_model("russell2014", compile=True)
    msgs = [str(w.message) for w in caught if issubclass(w.category, RuntimeWarning)]
    assert len(msgs) == 1 and "no C++ compiler" in msgs[0]
    assert not isinstance(m.core, torch._dynamo.eval_frame.OptimizedModule)
    x = torch.rand(1, 3, 40, 56, generator=torch.Generator().manual_seed(3))
    with torch.no_grad():
        assert torch.equal(m(x).saliency, avsm_torch.create_model("russell2014")(x).saliency)


def test_compile_switches_the_core_to_its_compiled_chains_where_a_compiler_exists(monkeypatch):
    monkeypatch.setattr(compile_mod, "cpp_compiler", lambda: "/usr/bin/c++")
    m = avsm_torch.create_model("avsm1", compile=True)
    assert m.core.fused is True
    assert avsm_torch.create_model("avsm1").core.fused is False


@pytest.mark.parametrize("dtype", ["float64", "float32"])
@pytest.mark.parametrize("band_bytes", [64 * 2**20, 1])
def test_fused_level_path_gives_the_eager_maps(monkeypatch, dtype, band_bytes):
    """The compiled path's level step (pixel-major cross-scale sums, BO + winner-take-all + padding
    values in one chain, grouping planes built whole), run here with the uncompiled functions,
    in one block and in blocks of 8 rows: the eager path's maps, bit for bit."""
    from avsm_torch.proto import pixelwise

    monkeypatch.setattr(pixelwise, "compiled", lambda: {"bo_winners": pixelwise.bo_winners, "grouping_planes": pixelwise.grouping_planes})
    m = avsm_torch.create_model("avsm1", dtype=dtype)
    m.core.native = False  # the native kernels precede the compiled chains
    x = torch.rand(1, 3, 72, 100, generator=torch.Generator().manual_seed(7), dtype=getattr(torch, dtype))
    kw = {"next_frame": torch.roll(x, 2, -1)}
    with torch.no_grad():
        want = m(x, **kw)
        m.core.fused = True
        m.core.fused_band_bytes = band_bytes
        got = m(x, **kw)
    assert torch.equal(got.saliency, want.saliency)
    for a, b in zip(got.grouping, want.grouping):
        assert torch.equal(a, b)


@pytest.mark.skipif(compile_mod.cpp_compiler() is None, reason="torch.compile on the CPU needs a C++ compiler")
def test_compiled_model_equals_eager():
    """``compile=True`` (inductor, symbolic shapes): the eager maps, at two frame sizes."""
    eager = avsm_torch.create_model("russell2014")
    comp = avsm_torch.create_model("russell2014", compile=True)
    assert comp.core.fused
    eager.core.native = comp.core.native = False  # the inductor chains, against the torch operators
    for h, w in [(64, 96), (56, 120)]:
        x = torch.rand(1, 3, h, w, generator=torch.Generator().manual_seed(h))
        with torch.no_grad():
            want = eager(x).saliency
            got = comp(x).saliency
        assert torch.allclose(got, want, rtol=0, atol=1e-6 * float(want.abs().max()))


def test_split_inverse_transform_equals_irfft2():
    from avsm_torch.ops.spectral import irfft2

    g = torch.Generator().manual_seed(8)
    for dt in (torch.complex64, torch.complex128):
        spec = torch.randn(3, 2, 30, 21, generator=g, dtype=dt)
        for fw in (40, 41):
            want = torch.fft.irfft2(spec, s=[30, fw])
            got = irfft2(spec, 30, fw)
            tol = (1e-6 if dt == torch.complex64 else 1e-14) * float(want.abs().max())
            assert got.shape == want.shape and torch.allclose(got, want, rtol=0, atol=tol)


def test_spectral_bank_writes_into_a_strided_out():
    """The BO side table receives the bank's output transposed (a row per pixel): the same values."""
    from avsm_torch.ops.spectral_bank import SpectralBank

    g = torch.Generator().manual_seed(9)
    bank = SpectralBank(torch.randn(2, 4, 13, 13, generator=g, dtype=torch.float64))
    x = torch.rand(3, 2, 50, 60, generator=g, dtype=torch.float64)
    want = bank(x, "same")
    table = torch.full((50 * 60, 3 * 2 * 4), float("nan"), dtype=torch.float64)
    out = table.t().view(3, 2, 4, 50, 60)
    assert bank(x, "same", out) is out
    assert torch.equal(out, want) and not torch.isnan(table).any()
    with pytest.raises(ValueError, match="out: expected shape"):
        bank(x, "same", torch.empty(3, 2, 4, 50, 61, dtype=torch.float64))


@pytest.mark.parametrize("name", ["russell2014", "avsm1"])
def test_subchannel_groups_give_the_same_maps(name):
    """Large frames run border ownership and grouping over groups of sub-channels (memory);
    forcing one sub-channel per pass on a small frame gives the same maps."""
    m = avsm_torch.create_model(name, dtype="float64")
    x = torch.rand(1, 3, 40, 56, generator=torch.Generator().manual_seed(5), dtype=torch.float64)
    kw = {} if name == "russell2014" else {"next_frame": torch.roll(x, 2, -1)}
    with torch.no_grad():
        want = m(x, **kw)
        assert m.core.subchannels_per_pass(torch.zeros(1, 9, 40, 56, dtype=torch.float64)) == 9
        m.core.chunk_bytes = 1
        assert m.core.subchannels_per_pass(torch.zeros(1, 9, 40, 56, dtype=torch.float64)) == 1
        got = m(x, **kw)
    assert torch.allclose(got.saliency, want.saliency, rtol=0, atol=1e-14 * float(want.saliency.abs().max()))
    for a, b in zip(got.grouping, want.grouping):
        assert torch.allclose(a, b, rtol=0, atol=1e-14 * max(float(b.abs().max()), 1e-300))


@pytest.mark.parametrize("name", ["russell2014", "avsm1"])
def test_level_bank_map_groups_give_the_same_maps(name):
    """Large levels run the level bank over groups of input maps (memory); forcing one map per
    group on a frame whose levels take the FFT path gives the same maps."""
    m = avsm_torch.create_model(name, dtype="float64")
    x = torch.rand(1, 3, 96, 128, generator=torch.Generator().manual_seed(6), dtype=torch.float64)
    kw = {} if name == "russell2014" else {"next_frame": torch.roll(x, 2, -1)}
    bank = m.core.level_bank
    level = torch.zeros(1, 5, 96, 128, dtype=torch.float64)
    with torch.no_grad():
        want = m(x, **kw)
        assert bank.maps_per_group(level) == 5
        bank.bank_bytes = 1
        assert bank.maps_per_group(level) == 1
        got = m(x, **kw)
    assert torch.allclose(got.saliency, want.saliency, rtol=0, atol=1e-14 * float(want.saliency.abs().max()))
    for a, b in zip(got.grouping, want.grouping):
        assert torch.allclose(a, b, rtol=0, atol=1e-14 * max(float(b.abs().max()), 1e-300))


def test_tile_spans_cover_the_outputs_in_equal_blocks():
    from avsm_torch.ops.spectral import tile_spans

    for n, tile, k in [(1, 512, 13), (500, 512, 13), (501, 512, 13), (1920, 512, 19), (3840, 512, 13), (77, 32, 19)]:
        spans = tile_spans(n, tile, k)
        assert spans[0][0] == 0 and spans[-1][1] == n
        assert all(a[1] == b[0] for a, b in zip(spans, spans[1:]))
        sizes = [b - a for a, b in spans]
        assert max(sizes) <= tile - k + 1 and max(sizes) - min(sizes[:-1] or sizes) <= 1
        assert len(spans) == -(-n // (tile - k + 1))


@pytest.mark.parametrize("mode", ["same", "valid"])
def test_tiled_spectral_bank_equals_whole_plane_transforms(mode):
    """Overlap-save tiles (a tile of 40 inputs forced on a 90×131 plane) give the correlations
    of whole-plane transforms, also written into a strided ``out``."""
    from avsm_torch.ops.spectral_bank import SpectralBank

    g = torch.Generator().manual_seed(31)
    bank = SpectralBank(torch.randn(2, 3, 13, 9, generator=g, dtype=torch.float64))
    x = torch.rand(2, 2, 90, 131, generator=g, dtype=torch.float64)
    want = bank(x, mode)
    bank.tile, bank.tile_min_points = 40, 1
    got = bank(x, mode)
    assert got.shape == want.shape
    assert torch.allclose(got, want, rtol=0, atol=1e-13 * float(want.abs().max()))
    table = torch.empty(want.shape[-2] * want.shape[-1], 2 * 2 * 3, dtype=torch.float64)
    view = table.t().view(2, 2, 3, want.shape[-2], want.shape[-1])
    bank(x, mode, view)
    assert torch.allclose(view, want, rtol=0, atol=1e-13 * float(want.abs().max()))


@pytest.mark.parametrize("native_on", [False, True])
def test_tiled_model_equals_whole_plane_transforms(native_on):
    """Every FFT correlation of the core tile by tile (tiles of 64 forced on a 150×230 frame:
    the level bank, the BO side products and the grouping interiors with their padded planes):
    the maps of whole-plane transforms in float64."""
    from avsm_torch.ops.spectral import SpectralCorrelator
    from avsm_torch.ops.spectral_bank import SpectralBank
    from avsm_torch.proto import native

    if native_on and not native.available():
        pytest.skip("numba is not installed")
    m = avsm_torch.create_model("avsm1", dtype="float64")
    m.core.native = native_on
    x = torch.rand(1, 3, 150, 230, generator=torch.Generator().manual_seed(1), dtype=torch.float64)
    kw = {"next_frame": torch.roll(x, 2, -1)}
    with torch.no_grad():
        want = m(x, **kw)
        tiled = 0
        for mod in m.modules():
            if isinstance(mod, (SpectralBank, SpectralCorrelator)):
                mod.tile_min_points, mod.tile = 1, 64
                tiled += 1
        got = m(x, **kw)
    assert tiled >= 3
    peak = float(want.saliency.abs().max())
    assert peak > 0 and torch.allclose(got.saliency, want.saliency, rtol=0, atol=1e-13 * peak)
    for a, b in zip(got.grouping, want.grouping):
        assert torch.allclose(a, b, rtol=0, atol=1e-12 * float(b.abs().max()) + 1e-300)


def test_fft_sizes_are_the_smallest_fast_lengths():
    from avsm_torch.ops.spectral import fft_size, smooth_size

    def odd_part_7_smooth(m):
        for p in (2, 3, 5, 7):
            while m % p == 0:
                m //= p
        return m == 1

    for n in range(1, 3000):
        m = fft_size(n)
        step = 8 if m >= 64 else 2
        assert m >= n and odd_part_7_smooth(m) and m % step == 0, (n, m)
        # nothing smaller qualifies
        assert not any(odd_part_7_smooth(k) and k % (8 if k >= 64 else 2) == 0 for k in range(max(n, 1), m)), (n, m)
        assert fft_size(n, double=True) == smooth_size(n)  # float64 keeps its 2·3·5-smooth lengths
    assert [fft_size(n) for n in (498, 658, 486, 646, 132)] == [504, 672, 504, 648, 144]


def test_float32_spectral_bank_on_fast_lengths_equals_conv2d():
    # 658 columns + 19-tap kernels: the fast length is 672, where the 2·3·5-smooth one was 675 (odd)
    from avsm_torch.ops.spectral_bank import SpectralBank

    g = torch.Generator().manual_seed(3)
    k = torch.randn(1, 3, 19, 19, generator=g, dtype=torch.float64)
    x = torch.rand(2, 1, 40, 658, generator=g, dtype=torch.float64)
    ref = F.conv2d(x, k.transpose(0, 1))
    got = SpectralBank(k)(x.float(), "valid")[:, 0]
    assert got.shape == ref.shape
    assert float((got.double() - ref).abs().max()) <= 2e-6 * float(ref.abs().max())


@pytest.mark.parametrize("dtype", [torch.complex64, torch.complex128])
def test_spectral_product_sum_equals_the_torch_expression(dtype):
    from avsm_torch.ops.spectral_sum import product_sum

    g = torch.Generator().manual_seed(6)
    s = torch.randn(3, 8, 37, 19, generator=g, dtype=dtype)
    k = torch.randn(8, 37, 19, generator=g, dtype=dtype)
    want = (s * k).sum(dim=1)
    got = product_sum(s, k)
    tol = 1e-5 if dtype == torch.complex64 else 1e-13
    assert got.shape == want.shape and got.dtype == want.dtype
    assert float((got - want).abs().max()) <= tol * float(want.abs().max())
    # a plane-strided input (a slice) gives the values of its contiguous copy
    assert torch.equal(product_sum(s[:, ::2], k[::2]), product_sum(s[:, ::2].contiguous(), k[::2].contiguous()))
    # autograd keeps the torch expression
    sg = s.clone().requires_grad_(True)
    product_sum(sg, k).abs().sum().backward()
    assert sg.grad is not None and sg.grad.shape == s.shape
