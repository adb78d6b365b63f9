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


def test_compile_wraps_the_core_where_a_compiler_exists(monkeypatch):
    monkeypatch.setattr(compile_mod, "cpp_compiler", lambda: "/usr/bin/c++")
    m = avsm_torch.create_model("avsm1", compile=True)
    assert isinstance(m.core, torch._dynamo.eval_frame.OptimizedModule)
    assert avsm_torch.create_model("avsm1").core.__class__.__name__ == "ProtoObjectCore"
