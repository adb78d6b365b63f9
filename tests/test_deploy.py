"""Deployment paths (issue 14): torch.export and ONNX parity, mixed-size lists, checkpoints that
carry their configuration, timm-style zoo calls, display upsampling, shape inference."""
from __future__ import annotations

import importlib.util
from pathlib import Path

import pytest
import torch

import avsm_torch
from avsm_torch.models.export import FlatOutputs, example_inputs, export_onnx, export_program, max_abs_diff, run_onnx
from avsm_torch.ops.dft import band_dft
from avsm_torch.ops.tracing import is_tracing, portable, portable_ops

H, W = 48, 64
TOL = 1e-5  # float32 bound on max |diff| / peak
# onnxruntime's own float32 kernels (its convolutions, reductions and DFT matmuls) round differently
# from PyTorch's, more so on AVX-512 machines: avsm1 measured 1.08e-5 there (below 1e-5 on AVX2)
ORT_TOL = 5e-5


def _reference(model, names, xs):
    with torch.no_grad():
        return FlatOutputs(model, names)(*xs)


# ----------------------------------------------------------------------------- export
@pytest.mark.slow
@pytest.mark.parametrize("name", ["russell2014", "itti1998", "avsm1"])
def test_torch_export_matches_eager(name):
    m = avsm_torch.create_model(name)
    size = (H, W) if name != "itti1998" else (64, 64)
    names, xs = example_inputs(m, size)
    ep = export_program(m, names, xs)
    ref = _reference(m, names, xs)
    out = ep.module()(*xs)
    assert len(out) == len(ref)
    _, rel = max_abs_diff(out, ref)
    assert rel <= TOL, rel
    # The program holds no value checks, the eager model still refuses NaN.
    bad = xs[0].clone()
    bad[0, 0, 0, 0] = float("nan")
    with pytest.raises(ValueError, match="finite"):
        m(bad) if names[0] == "x" else m(bad, next_frame=xs[1])


def test_value_checks_stay_in_eager_mode():
    assert not is_tracing() and not portable_ops()
    with portable():
        assert portable_ops()
    assert not portable_ops()
    m = avsm_torch.create_model("russell2014")
    x = torch.rand(1, 3, 16, 16)
    x[0, 1, 2, 3] = float("inf")
    with pytest.raises(ValueError, match="x: expected finite values"):
        m(x)
    with pytest.raises((ValueError, torch.jit.Error), match="x: expected finite values"):
        torch.jit.script(m)(x)


@pytest.mark.parametrize("name", ["russell2014", "avsm1"])
def test_portable_operators_match_eager(name):
    """The ONNX-friendly operators (hypot, grouping without FFT, real DFT) give the eager maps."""
    m = avsm_torch.create_model(name, dtype="float64")
    names, xs = example_inputs(m, (96, 128), audio="ambix")  # levels >= 48 px take the FFT path
    ref = _reference(m, names, xs)
    with portable():
        out = _reference(m, names, xs)
    _, rel = max_abs_diff(out, ref)
    assert rel <= 1e-12, rel


def test_band_dft_equals_rfft_band():
    x = torch.randn(2, 4, 441, dtype=torch.float64)
    ref = torch.view_as_real(torch.fft.rfft(x)[..., 3:40]).reshape(2, 4, -1)
    assert torch.allclose(band_dft(x, 3, 39), ref, rtol=0, atol=1e-10)


@pytest.mark.slow
@pytest.mark.skipif(importlib.util.find_spec("onnxruntime") is None or importlib.util.find_spec("onnxscript") is None,
                    reason="the export extra (onnxruntime, onnxscript) is not installed")
@pytest.mark.parametrize("name,audio", [("russell2014", "none"), ("itti1998", "none"), ("avsm1", "audio_map"), ("avsm1", "ambix")])
def test_onnx_runs_in_onnxruntime_like_eager(name, audio, tmp_path):
    m = avsm_torch.create_model(name)
    names, xs = example_inputs(m, (64, 64), audio=audio)
    path = str(tmp_path / f"{name}.onnx")
    outputs = export_onnx(m, path, names, xs)
    assert outputs == FlatOutputs(m, names).output_names
    _, rel = max_abs_diff(run_onnx(path, names, xs), _reference(m, names, xs))
    assert rel <= ORT_TOL, rel


# ------------------------------------------------------------------------- list input
def _same(a, b, tol=1e-9):
    if isinstance(a, torch.Tensor):
        assert a.shape == b.shape
        peak = float(b.abs().max())
        assert float((a - b).abs().max()) <= tol * max(peak, 1e-30)
    elif isinstance(a, dict):
        assert a.keys() == b.keys()
        for k in a:
            _same(a[k], b[k])
    elif isinstance(a, (list, tuple)):
        assert len(a) == len(b)
        for u, v in zip(a, b):
            _same(u, v)


@pytest.mark.parametrize("name", ["russell2014", "itti1998", "avsm1"])
def test_list_of_mixed_sizes_equals_single_runs(name):
    """Float64: equal to rounding (float32 differs by batch-size rounding, as a tensor batch does)."""
    m = avsm_torch.create_model(name, dtype="float64")
    g = torch.Generator().manual_seed(3)
    sizes = [(64, 64), (48, 80), (64, 64)]
    imgs = [torch.rand(3, h, w, generator=g, dtype=torch.float64) for h, w in sizes]
    if name == "avsm1":
        nxt = [torch.roll(x, 1, dims=2) for x in imgs]
        outs = m(imgs, next_frame=nxt)
        singles = [m(x[None], next_frame=n[None]) for x, n in zip(imgs, nxt)]
    else:
        outs = m(imgs)
        singles = [m(x[None]) for x in imgs]
    assert isinstance(outs, list) and len(outs) == len(imgs)
    for o, s in zip(outs, singles):
        assert type(o) is type(s)
        _same(o, s)


def test_list_input_errors_name_the_argument():
    m = avsm_torch.create_model("avsm1")
    with pytest.raises(ValueError, match="x: expected a non-empty list"):
        avsm_torch.create_model("russell2014")([])
    with pytest.raises(ValueError, match=r"x\[1\]: expected an image \(3, H, W\)"):
        avsm_torch.create_model("russell2014")([torch.rand(3, 8, 8), torch.rand(1, 3, 8, 8)])
    with pytest.raises(ValueError, match="next_frame: with a list frame"):
        m([torch.rand(3, 16, 16)], next_frame=torch.rand(1, 3, 16, 16))


# ------------------------------------------------------------------ config in checkpoints
def test_state_dict_carries_the_config_and_refuses_another(tmp_path):
    m = avsm_torch.create_model("russell2014")
    sd = m.state_dict()
    assert sd["_extra_state"]["config"] == m.config
    path = tmp_path / "m.pt"
    torch.save(sd, path)
    same = avsm_torch.create_model("russell2014", checkpoint_path=str(path))
    assert same.config == m.config
    other = avsm_torch.create_model("russell2014", **{"cs.surround_ratio": 4})
    with pytest.raises(ValueError, match=r"cs\.surround_ratio: checkpoint 3(\.0)?, model 4"):
        other.load_state_dict(torch.load(path, weights_only=True))


@pytest.mark.parametrize("name", avsm_torch.list_models())
def test_create_model_round_trips_from_config(name):
    m = avsm_torch.create_model(name, dtype="float64")
    again = avsm_torch.create_model(**m.config)
    assert again.config == m.config and again.config["dtype"] == "float64"
    again.load_state_dict(m.state_dict())
    assert f"name={name!r}" in repr(m).splitlines()[1]


def test_frame_size_override_for_scripting():
    m = avsm_torch.create_model("avsm1", frame_size=(48, 64))
    assert m.config["frame_size"] == [48, 64] and m.warp_size == (48, 64)
    names, xs = example_inputs(m, (48, 64))
    kw = dict(zip(names[1:], xs[1:]))
    s = torch.jit.script(m)
    assert torch.equal(s(xs[0], **kw).saliency, m(xs[0], **kw).saliency)


# ------------------------------------------------------------------------ timm-style calls
def test_timm_style_zoo_calls():
    assert avsm_torch.create_model("russell2014", pretrained=False).config["name"] == "russell2014"
    assert avsm_torch.create_model("itti1998", pretrained=True).config["name"] == "itti1998"
    with pytest.raises(TypeError, match="pretrained: expected True or False"):
        avsm_torch.create_model("russell2014", pretrained="yes")
    assert avsm_torch.list_models(pretrained=True) == avsm_torch.list_models()
    assert avsm_torch.list_models("avsm*") == ["avsm1", "avsm2", "avsm3"]
    assert avsm_torch.list_models(["vsm", "asm"]) == ["asm", "vsm"]
    assert avsm_torch.list_models("*", exclude_filters=["avsm*", "?sm"]) == ["itti1998", "russell2014"]
    with pytest.raises(TypeError, match="filter: expected a pattern"):
        avsm_torch.list_models(3)
    assert avsm_torch.is_model("avsm2") and not avsm_torch.is_model("resnet50")
    assert avsm_torch.model_entrypoint("russell2014")(avsm_torch.get_config("russell2014")) is not None
    assert "levels=10" in avsm_torch.create_model("russell2014").extra_repr()


# ------------------------------------------------------------------- upsampling, shapes
def test_upsample_to_frame_does_not_saturate_raw_maps():
    m = avsm_torch.create_model("russell2014")
    sal = m(torch.rand(1, 3, 120, 160, generator=torch.Generator().manual_seed(0))).saliency
    assert float(sal.max()) > 1.0
    up = avsm_torch.upsample_to_frame(sal, (120, 160))
    assert float((up >= 1.0).float().mean()) < 0.01
    assert torch.equal(up, avsm_torch.upsample_to_frame(sal, (120, 160), rescale=True))
    literal = avsm_torch.upsample_to_frame(sal, (120, 160), rescale=False)
    assert float((literal >= 1.0).float().mean()) > 0.5
    unit = sal / sal.max()
    assert torch.equal(avsm_torch.upsample_to_frame(unit, (120, 160)), avsm_torch.upsample_to_frame(unit, (120, 160), rescale=False))
    with pytest.raises(ValueError, match="rescale: expected"):
        avsm_torch.upsample_to_frame(sal, (120, 160), rescale="yes")


@pytest.mark.parametrize("name", ["russell2014", "itti1998", "vsm"])
@pytest.mark.parametrize("size", [(64, 64), (70, 111)])
def test_output_shape_without_running(name, size):
    m = avsm_torch.create_model(name)
    out = m(torch.rand(2, 3, *size))
    assert tuple(out.saliency.shape) == m.output_shape(*size, batch=2)
    for v in out.conspicuity.values():
        assert tuple(v.shape) == m.output_shape(*size, batch=2)


def test_py_typed_is_shipped():
    pkg = Path(avsm_torch.__file__).parent
    assert (pkg / "py.typed").is_file()
    text = (Path(__file__).resolve().parents[1] / "pyproject.toml").read_text()
    assert '"avsm_torch" = ["py.typed"]' in text
