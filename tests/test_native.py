"""The native (numba) kernels of the core's pixel-local chains give the torch operators' maps, bit
for bit, and step aside where they do not apply (no numba, AVSM_NATIVE=0, autograd, scripting)."""
from __future__ import annotations

import threading

import pytest
import torch

import avsm_torch
from avsm_torch.proto import native

pytestmark = pytest.mark.skipif(not native.available(), reason="numba is not installed (or AVSM_NATIVE=0)")


def _square(h: int, w: int, dtype: torch.dtype) -> torch.Tensor:
    """A uniform square on a uniform ground: the winner-take-all meets exact ties everywhere."""
    x = torch.full((1, 3, h, w), 0.2, dtype=dtype)
    x[..., h // 4 : 3 * h // 4, w // 3 : 2 * w // 3] = 0.9
    return x


def _run(model, x, native_on: bool, **kw):
    model.core.native = native_on
    with torch.no_grad():
        return model(x, **kw)


@pytest.mark.parametrize("dtype", [torch.float32, torch.float64])
@pytest.mark.parametrize("name", ["russell2014", "avsm1"])
def test_native_kernels_give_the_torch_maps_bit_for_bit(name, dtype):
    m = avsm_torch.create_model(name, dtype=str(dtype).split(".")[-1])
    assert m.core.native is True
    g = torch.Generator().manual_seed(11)
    frames = [torch.rand(1, 3, 90, 130, generator=g, dtype=dtype), _square(64, 96, dtype)]
    for x in frames:
        kw = {"next_frame": torch.roll(x, 3, -1)} if name == "avsm1" else {}
        want = _run(m, x, False, **kw)
        got = _run(m, x, True, **kw)
        assert torch.equal(got.saliency, want.saliency)
        assert float(want.saliency.abs().max()) > 0
        for a, b in zip(got.grouping, want.grouping):
            assert torch.equal(a, b)


def test_native_level_step_matches_each_torch_stage():
    """One level's winners, δ, B± and padding values from the kernel equal the torch stages'
    (BorderOwnership.forward, Grouping.winners and the scatter-max of Grouping.group)."""
    m = avsm_torch.create_model("russell2014")
    core = m.core
    from avsm_torch.ops.normalization import cs_normalize

    x = torch.rand(1, 3, 70, 90, generator=torch.Generator().manual_seed(5))
    seen = []
    hook = core.register_forward_pre_hook(lambda mod, args: seen.append(args[0]))
    with torch.no_grad():
        m(x)
    hook.remove()
    with torch.no_grad():
        mp = seen[0].index_select(1, core.used_maps)
        mp = mp - mp.amin(dim=(-2, -1), keepdim=True)
        cs, edges = [], []
        for p in core.pyramid(mp):
            s, c = core.level_bank(p)
            cs.append(s)
            edges.append(c)
        ld = [cs_normalize(s, core.norm_m) for s in cs]
        side = core.bo.side_table([a for a, _ in ld], [b for _, b in ld])
        split = core.bo.side_table([a for a, _ in ld], [b for _, b in ld], None, None, True)
        h0, w0 = side.sizes[0]
        assert torch.equal(split.table, side.table[h0 * w0 :])
        assert torch.equal(split.first.reshape(-1, h0 * w0).t(), side.table[: h0 * w0])
        n = core.bo.n_orient
        for k in (0, len(edges) - 2, len(edges) - 1):
            e = edges[k]
            bp, bm = core.bo(side, k, e.index_select(1, core.sub_source))
            idx, dw, bpw, bmw = core.grouping.winners(bp, bm)
            b, s = dw.shape[0], dw.shape[1]
            sel = torch.where(dw > 0, idx, idx + n).reshape(b * s, -1)
            val = torch.where(dw > 0, bmw, torch.where(dw < 0, bpw, torch.zeros_like(dw)))
            c = torch.zeros(b * s, 2 * n).scatter_reduce(1, sel, val.reshape(b * s, -1), reduce="amax", include_self=True)
            h_k, w_k = side.sizes[k]
            if k < len(edges) - 1:
                bag, start = core.bo._bag_index(side.sizes, k, e.device), 0
            else:
                bag, start = torch.empty(h_k * w_k, 0, dtype=torch.int32), side.table.shape[0] - h_k * w_k
            got = native.bo_winners(side.table, bag, start, w_k, e, core.sub_source, side.lead[:2], n, core.bo.alpha)
            for a, want in zip(got, (idx, dw, bpw, bmw, c)):
                assert a.shape == want.shape and torch.equal(a, want)
            # the first level held apart (plane-major) and the table of the others
            if k < len(edges) - 1:
                bag2, start2 = core.bo._bag_index_split(split.sizes, k, e.device), 0
            else:
                bag2, start2 = bag, split.table.shape[0] - h_k * w_k
            first = split.first if k == 0 else None
            got2 = native.bo_winners(split.table, bag2, start2, w_k, e, core.sub_source, split.lead[:2], n, core.bo.alpha, first)
            for a, want in zip(got2, (idx, dw, bpw, bmw, c)):
                assert torch.equal(a, want)
            planes = native.grouping_planes(idx, dw, n, h_k + 5, w_k + 7)
            assert torch.equal(planes[:, :, h_k:], torch.zeros_like(planes[:, :, h_k:]))
            assert torch.equal(planes[..., w_k:], torch.zeros_like(planes[..., w_k:]))
            flat = planes[:, :, :h_k, :w_k].reshape(b, s, 2 * n, h_k, w_k)
            assert torch.equal(flat.sum(2, keepdim=True), dw.abs())
            assert torch.equal(flat.gather(2, torch.where(dw > 0, idx, idx + n)), torch.where(dw != 0, dw.abs(), torch.zeros_like(dw)))


def test_environment_switch_and_autograd_keep_the_torch_path(monkeypatch):
    monkeypatch.setenv("AVSM_NATIVE", "0")
    assert native.available() is False
    assert avsm_torch.create_model("russell2014").core.native is False
    monkeypatch.delenv("AVSM_NATIVE")
    m = avsm_torch.create_model("russell2014")
    x = torch.rand(1, 3, 48, 64, generator=torch.Generator().manual_seed(2), requires_grad=True)
    out = m(x).saliency.sum()  # grad enabled and required: the torch operators (autograd)
    out.backward()
    assert x.grad is not None and bool(torch.isfinite(x.grad).all())


def test_concurrent_callers_get_their_own_maps():
    """Two threads running the model at once (numba's pool takes one caller at a time)."""
    m = avsm_torch.create_model("russell2014")
    g = torch.Generator().manual_seed(9)
    xs = [torch.rand(1, 3, 60, 80, generator=g) for _ in range(2)]
    with torch.no_grad():
        want = [m(x).saliency for x in xs]
    got = [None, None]

    def work(i: int) -> None:
        with torch.no_grad():
            for _ in range(3):
                got[i] = m(xs[i]).saliency

    threads = [threading.Thread(target=work, args=(i,)) for i in range(2)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    for a, b in zip(got, want):
        assert torch.equal(a, b)


@pytest.mark.parametrize("off", [0, 6])
def test_native_grouping_planes_equal_the_torch_planes(off):
    """The padded planes of the grouping interiors (at the origin, or padded by R on every side
    for the tiled transforms) equal :func:`~avsm_torch.proto.pixelwise.grouping_planes`."""
    from avsm_torch.proto import pixelwise

    g = torch.Generator().manual_seed(4)
    idx = torch.randint(0, 4, (1, 3, 1, 20, 33), generator=g)
    dw = torch.randn(1, 3, 1, 20, 33, generator=g)
    dw[..., 2:5, :] = 0.0
    for dtype in (torch.float32, torch.float64):
        got = native.grouping_planes(idx, dw.to(dtype), 4, 20 + 2 * off + 3, 33 + 2 * off + 1, off)
        want = pixelwise.grouping_planes(idx, dw.to(dtype), 4, 20 + 2 * off + 3, 33 + 2 * off + 1, off)
        assert got.shape == want.shape and torch.equal(got, want)


@pytest.mark.parametrize("dtype", [torch.float32, torch.float64])
def test_native_normalisations_equal_the_torch_ones(dtype):
    """N and the N₁ gain κ, one pass per map: the torch functions' bits on random maps, constant
    and zero maps, a single peak, negative maps and maps too small for local maxima."""
    from avsm_torch.ops import normalization

    g = torch.Generator().manual_seed(6)
    x = torch.randn(2, 5, 37, 52, generator=g, dtype=dtype)
    x[0, 1] = 0.7  # constant
    x[0, 2] = 0.0  # zero
    x[0, 3] = 0.0
    x[0, 3, 10, 20] = 2.0  # one maximum
    x[1, 0] = -x[1, 0].abs()  # rectified to zero for N
    for maps in (x, x[..., :2, :], x[:, 1:4, 5:30, 7:40]):
        assert torch.equal(native.itti_normalize(maps, 10.0), normalization.itti_normalize(maps, 10.0))
        assert torch.equal(native.cs_gain(maps, 10.0), normalization.cs_gain(maps, 10.0))
    assert float(native.cs_gain(x, 10.0)[0, 2]) == 0.0


def test_native_kernels_propagate_nan_and_inf_as_the_torch_operators_do():
    """A broken configuration (α_bo = inf) or a non-finite map must stay non-finite, as in the
    torch path, so that the models' finiteness checks still name the channel."""
    from avsm_torch.ops import normalization

    g = torch.Generator().manual_seed(8)
    maps = torch.rand(1, 3, 20, 30, generator=g)
    maps[0, 0, 4, 5] = float("nan")
    maps[0, 1, 7, 9] = float("inf")
    for got, want in [
        (native.itti_normalize(maps), normalization.itti_normalize(maps)),
        (native.cs_gain(maps), normalization.cs_gain(maps)),
    ]:
        torch.testing.assert_close(got, want, rtol=0, atol=0, equal_nan=True)
    idx = torch.randint(0, 4, (1, 2, 1, 6, 7), generator=g)
    dw = torch.randn(1, 2, 1, 6, 7, generator=g)
    dw[0, 0, 0, 2, 3] = float("nan")
    want = torch.zeros(2, 8, 9, 8)  # the eager path's planes: relu(±δ) scattered to the winner's planes
    src = torch.cat([torch.relu(dw), torch.relu(-dw)], 2).reshape(2, 2, 6, 7)
    want[:, :, :6, :7].scatter_(1, torch.cat([idx, idx + 4], 2).reshape(2, 2, 6, 7), src)
    got = native.grouping_planes(idx, dw, 4, 9, 8)
    assert bool(got.isnan().any())
    torch.testing.assert_close(got, want, rtol=0, atol=0, equal_nan=True)
    m = avsm_torch.create_model("russell2014")
    m.core.bo.alpha = float("inf")
    x = torch.rand(1, 3, 40, 56, generator=g)
    for flag in (True, False):
        m.core.native = flag
        with pytest.raises(ValueError, match="came out NaN or inf"), torch.no_grad():
            m(x)


@pytest.mark.parametrize("w_b", [1.0, 0.5])
def test_native_band_inputs_equal_the_torch_ones(w_b):
    """The padded inputs of the grouping terms on the border bands (and on a whole small level)
    equal :meth:`~avsm_torch.proto.grouping.Grouping._band_input`, NaN and inf included."""
    from avsm_torch.proto.grouping import Grouping

    grp = Grouping(w_b=w_b)
    g = torch.Generator().manual_seed(5)
    idx = torch.randint(0, 4, (1, 3, 1, 24, 31), generator=g)
    for dtype in (torch.float32, torch.float64):
        bp = torch.rand(1, 3, 1, 24, 31, generator=g, dtype=dtype)
        bm = torch.rand(1, 3, 1, 24, 31, generator=g, dtype=dtype)
        bm[..., 3:6, 4:9] = bp[..., 3:6, 4:9]  # δ = 0: neither plane
        bp[0, 1, 0, 0, 2] = float("nan")
        bm[0, 2, 0, 23, 30] = float("inf")
        dw = bp - bm
        c = torch.rand(3, 8, 1, 1, generator=g, dtype=dtype) * w_b
        c[1, 5] = 0.0
        for pad in ([6, 6, 6, 0], [6, 6, 0, 6], [6, 0, 6, 6], [0, 6, 6, 6], [6, 6, 6, 6], [2, 1, 0, 3]):
            got = native.band_input(idx, dw, bp, bm, c, pad, w_b)
            want = grp._band_input(idx, dw, bp, bm, c, pad)
            assert got.shape == want.shape
            assert torch.equal(torch.nan_to_num(got, nan=7.0), torch.nan_to_num(want, nan=7.0)), (dtype, pad)
            assert torch.equal(got.isnan(), want.isnan())
        # a strided block (a band of the level), as the core passes it
        blk = [t[..., :12, :] for t in (idx, dw, bp, bm)]
        assert torch.equal(
            torch.nan_to_num(native.band_input(*blk, c, [6, 6, 6, 0], w_b), nan=7.0),
            torch.nan_to_num(grp._band_input(*blk, c, [6, 6, 6, 0]), nan=7.0),
        )


def test_native_kernels_keep_torchs_thread_count():
    """numba's OpenMP pool resets the process's thread count when it starts; the kernels give
    torch its own count back (a user's ``torch.set_num_threads(1)`` stays 1)."""
    before = torch.get_num_threads()
    model = avsm_torch.create_model("russell2014")
    try:
        torch.set_num_threads(1)
        _run(model, torch.rand(1, 3, 64, 80), True)
        assert torch.get_num_threads() == 1
    finally:
        torch.set_num_threads(before)
