"""The same checks for every model of the zoo (``list_models()``): a new entry gets them for free.

Forward on a small frame, a batch equal to its images one by one, ``.double()``,
``torch.jit.script`` equal to eager, and bad input refused with a message naming the argument.
AVSMNet models get a next frame and a first-order ambiX frame, so motion and audio run too.
"""
from __future__ import annotations

import copy
import inspect
import math

import pytest
import torch

import avsm_torch
from avsm_torch.models import AVSMNet

torch.set_num_threads(2)

H, W = 48, 64
MODELS = avsm_torch.list_models()


class Zoo:
    """One model under test, its scripted twin, and the outputs computed so far (each input runs once)."""

    def __init__(self, name: str) -> None:
        self.name = name
        model = avsm_torch.create_model(name)  # float32
        if isinstance(model, AVSMNet):  # TorchScript registers audio at a frame size fixed when built
            model = avsm_torch.create_model(name, frame_size=(H, W))
        self.model = model
        self.scripted = torch.jit.script(model)
        self._runs: dict = {}

    def maps(self, key: str, b: int, index: slice = slice(None)) -> dict:
        """Maps of ``model(_frames(b)[index])`` in float32, computed once."""
        if key not in self._runs:
            x = _frames(b)[index]
            with torch.no_grad():
                self._runs[key] = _maps(self.model(x, **_extra(self.model, x)))
        return self._runs[key]


@pytest.fixture(scope="module", params=MODELS)
def zoo(request):
    return Zoo(request.param)


def _frames(b: int, dtype=torch.float32) -> torch.Tensor:
    g = torch.Generator().manual_seed(7)
    x = torch.rand(b, 3, H // 4, W // 4, generator=g, dtype=torch.float64)
    x = torch.nn.functional.interpolate(x, size=(H, W), mode="bilinear", align_corners=False)
    yy, xx = torch.meshgrid(torch.arange(H, dtype=torch.float64), torch.arange(W, dtype=torch.float64), indexing="ij")
    disk = ((yy - 20) ** 2 + (xx - 24 - 8 * torch.arange(b).view(b, 1, 1, 1)) ** 2 < 64).double()
    return (0.3 * x + 0.6 * disk).clamp(0, 1).to(dtype)


def _extra(model, x: torch.Tensor) -> dict:
    """Motion and audio inputs for the channels an AVSMNet has (nothing for other models)."""
    if not isinstance(model, AVSMNet):
        return {}
    g = torch.Generator().manual_seed(3)
    s = torch.randn(x.shape[0], 1, 441, generator=g, dtype=torch.float64)
    az, el = math.radians(60.0), math.radians(10.0)
    y = torch.tensor([1.0, math.sin(az) * math.cos(el), math.sin(el), math.cos(az) * math.cos(el)], dtype=torch.float64)
    return {"next_frame": torch.roll(x, 2, dims=-1), "audio": (y.view(1, 4, 1) * s).to(x.dtype)}


def _maps(out) -> dict:
    maps = {"saliency": out.saliency}
    maps.update({"cm_" + k: v for k, v in out.conspicuity.items()})
    return maps


def _argument(model) -> str:
    """The name of the frame argument of ``model.forward`` (``x`` or ``frame``)."""
    return next(iter(inspect.signature(model.forward).parameters))


def test_every_model_is_covered():
    assert {"russell2014", "itti1998", "vsm", "asm", "avsm1", "avsm2", "avsm3"} <= set(MODELS)


def test_forward(zoo):
    maps = zoo.maps("batch", 2)
    assert maps["saliency"].dim() == 4 and maps["saliency"].shape[:2] == (2, 1), zoo.name
    for k, m in maps.items():
        assert m.dtype == torch.float32 and torch.isfinite(m).all(), k
    assert float(maps["saliency"].amax()) > 0.0


def test_batch_equals_singles(zoo):
    both = zoo.maps("batch", 2)
    one = [zoo.maps("single" + str(i), 2, slice(i, i + 1)) for i in range(2)]
    for k, m in both.items():
        single = torch.cat([o[k] for o in one])
        # float32: batched and single transforms round differently (MKL), and the
        # normalisations amplify that to a few 1e-6 of the peak (russell2014 at 96x128: 2.4e-6,
        # on either FFT length rule); anything beyond 1e-5 would be a real difference
        assert torch.allclose(m, single, rtol=1e-5, atol=1e-5 * float(single.abs().max())), k


def test_double(zoo):
    m64 = copy.deepcopy(zoo.model).double()
    x = _frames(2, torch.float64)[:1]
    with torch.no_grad():
        out = m64(x, **_extra(m64, x))
    ref = zoo.maps("single0", 2, slice(0, 1))["saliency"]
    assert out.saliency.dtype == torch.float64
    assert torch.allclose(out.saliency.float(), ref, atol=1e-3 * float(ref.abs().max()))


def test_torchscript_equals_eager(zoo):
    x = _frames(2)[:1]
    with torch.no_grad():
        b = _maps(zoo.scripted(x, **_extra(zoo.model, x)))
    a = zoo.maps("single0", 2, slice(0, 1))
    assert a.keys() == b.keys()
    for k in a:
        assert torch.equal(a[k], b[k]), k


BAD = [
    ("wrong dims", lambda: torch.rand(3, H, W), ValueError),
    ("wrong channel count", lambda: torch.rand(1, 4, H, W), ValueError),
    ("non-float dtype", lambda: torch.randint(0, 9, (1, 3, H, W), dtype=torch.int32), TypeError),
    ("NaN", lambda: torch.full((1, 3, H, W), float("nan")), ValueError),
    ("tiny image", lambda: torch.rand(1, 3, 2, 2), ValueError),
]


@pytest.mark.parametrize("case, make, error", BAD, ids=[b[0] for b in BAD])
def test_bad_input_is_refused_naming_the_argument(zoo, case, make, error):
    model, scripted = zoo.model, zoo.scripted
    arg = _argument(model)
    with pytest.raises(error) as info:
        model(make())
    assert str(info.value).startswith(arg + ":"), str(info.value)
    with pytest.raises(Exception) as info:  # TorchScript re-raises as torch.jit.Error, same message
        scripted(make())
    assert arg + ":" in str(info.value)
