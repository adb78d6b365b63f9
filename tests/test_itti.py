"""itti1998: the SaliencyToolbox default saliency map (ITTI.md).

* every case of the reference manifest (default variant), float64: CC >= 0.9999 and
  max|diff| <= 1e-6 x peak for salmap, salmap_pre and each cm_*, plus every stored stage map;
  float32: CC >= 0.999;
* analytic properties of the building blocks (sizes, skew of the REDUCE filter, energy
  preservation, nearest-neighbour indices, attenuation widths, the normalisation's constant-map
  gain, LocalMax on a hand-made map, Gabor kernel properties and orientation labels);
* invariants: batch = single runs, TorchScript = eager, grey RGB = the two-feature grey path,
  uint8 = float/255; degenerate inputs; config keys; bad input errors.
"""
from __future__ import annotations

import inspect
import json
import math
from pathlib import Path

import cv2
import numpy as np
import pytest
import torch
import yaml

from avsm_torch.itti import (
    AcrossScaleDifference,
    DyadicPyramid,
    dyadic_sizes,
    GaborOrientation,
    IterativeNormalization,
    Itti1998,
    IttiOutput,
    LocalMaxNormalization,
    attenuation_width,
    build_itti1998,
    gabor_kernel,
    range_rescale,
)
from avsm_torch.itti.gabor import TOOLBOX_ROW_FACTORS
from avsm_torch.itti.normalization import gaussian_taps
from conftest import shared_dir

REPO = Path(__file__).resolve().parents[1]
MAPS = (("salmap", None), ("cm_color", "color"), ("cm_intensity", "intensity"), ("cm_orientation", "orientation"))
FEATURE_NAMES = {"Color": "color", "Intensities": "intensity", "Orientations": "orientation"}
# stage file letters -> sub-channel index in the model's layout [RG, BY, I, O0, O45, O90, O135]
SUB = {("C", 1): 0, ("C", 2): 1, ("I", 1): 2, ("O", 1): 3, ("O", 2): 4, ("O", 3): 5, ("O", 4): 6}


# ----------------------------------------------------------------------------- helpers
def _cc(a: np.ndarray, b: np.ndarray) -> float:
    a = a.ravel() - a.mean()
    b = b.ravel() - b.mean()
    d = math.sqrt(float((a * a).sum() * (b * b).sum()))
    return float((a * b).sum() / d) if d > 0 else float("nan")


def _is_constant(a: np.ndarray) -> bool:
    peak = float(np.abs(a).max())
    return float(a.max() - a.min()) <= 1e-12 * max(peak, 1e-300)


def _rel(got: np.ndarray, ref: np.ndarray) -> float:
    peak = float(np.abs(ref).max())
    err = float(np.abs(got - ref).max())
    return err / peak if peak > 0 else err


def _reference():
    root = shared_dir("reference", "itti")
    man = json.loads((root / "manifest.json").read_text())
    folder = man["variants"]["default"]["folder"]
    cases = []
    for name, entry in man["cases"].items():
        d = entry.get("default", {})
        if d.get("status") != "ok":
            continue
        case_dir = root / folder / name if (root / folder / name).is_dir() else root / name
        if case_dir.is_dir():
            cases.append((name, entry, case_dir))
    assert cases, "the reference manifest lists no usable default case"
    return root, man, cases


def _load_image(root: Path, entry: dict) -> np.ndarray:
    path = (root / entry["input"]).resolve()
    img = cv2.imread(str(path), cv2.IMREAD_UNCHANGED)
    assert img is not None, f"cannot read {path}"
    if img.ndim == 3:
        img = cv2.cvtColor(img[..., :3], cv2.COLOR_BGR2RGB)
    return img


def _model_for(entry: dict) -> Itti1998:
    d = entry["default"]
    feats = [FEATURE_NAMES[f] for f in d.get("features", ["Color", "Intensities", "Orientations"])]
    return Itti1998(features=feats, weights=[1.0] * len(feats))


def _to_tensor(img: np.ndarray, dtype: torch.dtype) -> torch.Tensor:
    if img.ndim == 2:
        img = np.stack([img] * 3, axis=-1)
    return torch.from_numpy(np.ascontiguousarray(img)).permute(2, 0, 1).unsqueeze(0).to(dtype) / 255.0


def _stage_map(st: dict, name: str, pairs) -> torch.Tensor:
    parts = name.split("_")
    kind, f, p = parts[0], parts[1], int(parts[2])
    ch = SUB[(f, p)]
    if kind == "pyr":
        lev = int(parts[3][1:])
        if f == "O":
            return st["sub_L%d" % lev][0, ch]
        return st["pyr_L%d" % lev][0, {"C": p - 1, "I": 2}[f]]
    if kind in ("fmraw", "fm"):
        return st[kind][0, ch, pairs.index((int(parts[3]), int(parts[4])))]
    if kind == "comb":
        return st["comb"][0, ch]
    raise AssertionError(f"unknown stage file {name}")


def _texture(h: int, w: int, seed: int, grey: bool = False) -> torch.Tensor:
    g = torch.Generator().manual_seed(seed)
    x = torch.rand(1, 1 if grey else 3, h // 8, w // 8, generator=g, dtype=torch.float64)
    x = torch.nn.functional.interpolate(x, size=(h, w), mode="bilinear", align_corners=False)
    x = (x + 0.15 * torch.rand(x.shape, generator=g, dtype=torch.float64)).clamp(0, 1)
    return x.expand(1, 3, h, w).contiguous() if grey else x


@pytest.fixture(scope="module", autouse=True)
def _one_thread():
    """Single-threaded: these small maps gain nothing from threads, and one thread keeps the
    module's run time steady on a loaded CI machine."""
    old = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(old)


@pytest.fixture(scope="module")
def model() -> Itti1998:
    return Itti1998()


# -------------------------------------------------------------------- reference maps
def test_reference_float64_maps_and_stages():
    root, _, cases = _reference()
    print("\nitti1998 vs SaliencyToolbox (Octave), float64: CC / max|diff|/peak")
    failures = []
    for name, entry, case_dir in cases:
        img = _load_image(root, entry)
        m = _model_for(entry)
        st = m.stages(_to_tensor(img, torch.float64))
        residues = bool((img == img[:1, :1]).all())
        got_maps = {"salmap": st["saliency"][0, 0], "salmap_pre": st["salmap_pre"][0, 0]}
        for f, fname in enumerate(m.feature_names):
            got_maps["cm_" + fname] = st["conspicuity"][0, f]
        row = []
        for key in ("salmap", "salmap_pre", "cm_color", "cm_intensity", "cm_orientation"):
            path = case_dir / (key + ".npy")
            if not path.exists():
                continue
            ref = np.load(path)
            if key not in got_maps:
                failures.append(f"{name}: model has no {key}")
                continue
            got = got_maps[key].numpy()
            if got.shape != ref.shape:
                failures.append(f"{name} {key}: shape {got.shape} != {ref.shape}")
                continue
            if residues:
                # ITTI.md §11.4: a uniform input is made of rounding residues only.
                ok = bool(np.isfinite(got).all() and (got >= 0).all())
                row.append(f"{key} finite={ok}")
                if not ok:
                    failures.append(f"{name} {key}: not finite / negative")
                continue
            rel = _rel(got, ref)
            peak = float(np.abs(ref).max())
            if _is_constant(ref):
                row.append(f"{key} const rel={rel:.1e}")
                tol_ok = rel <= 1e-6 if peak > 0 else rel <= 1e-12
                if not tol_ok:
                    failures.append(f"{name} {key}: constant map off by {rel:.2e}")
                continue
            cc = _cc(got, ref)
            row.append(f"{key} cc={cc:.12f} rel={rel:.1e}")
            if not (cc >= 0.9999 and rel <= 1e-6):
                failures.append(f"{name} {key}: cc {cc:.6f}, rel {rel:.2e}")
        stage_dir = case_dir / "stages"
        if stage_dir.is_dir() and not residues:
            pairs = [tuple(p) for p in entry["default"]["cs_pairs"]]
            worst: dict = {}
            for path in sorted(stage_dir.glob("*.npy")):
                ref = np.load(path)
                got = _stage_map(st, path.stem, pairs).numpy()
                if got.shape != ref.shape:
                    failures.append(f"{name} stage {path.stem}: shape {got.shape} != {ref.shape}")
                    continue
                rel = _rel(got, ref)
                kind = path.stem.split("_")[0]
                worst[kind] = max(worst.get(kind, 0.0), rel)
                if rel > 1e-6:
                    failures.append(f"{name} stage {path.stem}: rel {rel:.2e}")
            row.append("stages(%d) worst " % len(list(stage_dir.glob("*.npy")))
                       + " ".join(f"{k}={v:.1e}" for k, v in sorted(worst.items())))
        print(f"  {name:24s} {img.shape[0]}x{img.shape[1]} -> {tuple(got_maps['salmap'].shape)}: " + "; ".join(row))
    assert not failures, "\n".join(failures)


def test_reference_float32():
    root, _, cases = _reference()
    print("\nitti1998 vs SaliencyToolbox, float32: CC / max|diff|/peak")
    failures = []
    for name, entry, case_dir in cases:
        img = _load_image(root, entry)
        if (img == img[:1, :1]).all():
            continue  # residue-only case (ITTI.md §11.4)
        m = _model_for(entry)
        out = m(_to_tensor(img, torch.float32))
        assert out.saliency.dtype == torch.float32
        row = []
        for key, feat in MAPS:
            path = case_dir / (key + ".npy")
            if not path.exists():
                continue
            ref = np.load(path)
            got = (out.saliency if feat is None else out.conspicuity[feat])[0, 0].double().numpy()
            rel = _rel(got, ref)
            if _is_constant(ref):
                row.append(f"{key} const rel={rel:.1e}")
                if rel > (1e-3 if np.abs(ref).max() > 0 else 1e-6):
                    failures.append(f"{name} {key}: constant map off by {rel:.2e}")
                continue
            cc = _cc(got, ref)
            row.append(f"{key} cc={cc:.7f} rel={rel:.1e}")
            if not cc >= 0.999:
                failures.append(f"{name} {key}: float32 cc {cc:.6f}")
        print(f"  {name:24s} " + "; ".join(row))
    assert not failures, "\n".join(failures)


def test_gabor_kernels_and_factors_match_recorded():
    root = shared_dir("reference", "itti", "gabor")
    for theta in (0, 45, 90, 135):
        rec = np.load(root / f"gabor_{theta}.npy")
        rf = np.load(root / f"rowfactor_{theta}.npy")
        for p, phase in enumerate((0.0, 90.0)):
            k = gabor_kernel(theta, phase).numpy()
            assert np.abs(k - rec[:, :, p]).max() <= 5e-16
        assert np.array_equal(np.array(TOOLBOX_ROW_FACTORS[theta]), rf)


# ------------------------------------------------------------------ building blocks
def test_dyadic_sizes_table():
    assert len(dyadic_sizes(480, 640)) == 9 and dyadic_sizes(480, 640)[4] == (30, 40)
    assert dyadic_sizes(480, 640)[-3:] == [(7, 10), (3, 5), (1, 2)]
    assert dyadic_sizes(240, 320)[-1] == (1, 2) and len(dyadic_sizes(240, 320)) == 8
    assert dyadic_sizes(512, 512)[-1] == (1, 1) and len(dyadic_sizes(512, 512)) == 10
    assert dyadic_sizes(48, 64) == [(48, 64), (24, 32), (12, 16), (6, 8), (3, 4), (1, 2)]
    assert dyadic_sizes(1411, 1411)[4] == (88, 88)


def test_reduce_skew_and_energy_preservation():
    pyr = DyadicPyramid()
    # linear ramp along the columns: interior samples of level 2 sit at 2k + 13/33 (centre of mass)
    ramp = torch.arange(64, dtype=torch.float64).view(1, 1, 1, 64).expand(1, 1, 32, 64).contiguous()
    lv = pyr(ramp, 2)[1][0, 0]
    k = torch.arange(2, 30, dtype=torch.float64)
    assert torch.allclose(lv[8, 2:30], 2 * k + 13.0 / 33.0, atol=1e-12, rtol=0)
    # a constant keeps its value at every level, borders and small levels included
    for h, w in ((37, 53), (48, 64), (5, 300)):
        c = torch.full((2, 3, h, w), 0.7, dtype=torch.float64)
        for level in pyr(c, len(dyadic_sizes(h, w))):
            assert torch.allclose(level, torch.full_like(level, 0.7), atol=1e-15, rtol=0)
    # the blockwise product used on long axes equals the single dense product
    dense = DyadicPyramid()
    dense.band_min = 10**9
    for h, w in ((600, 257), (300, 1100)):
        x = torch.rand(2, 3, h, w, dtype=torch.float64, generator=torch.Generator().manual_seed(h))
        for a, b in zip(pyr(x, 4), dense(x, 4)):
            assert torch.allclose(a, b, rtol=0, atol=1e-15)
    # small-side rules: n = 2 -> mean, n = 3 -> (1, 2, 1)/4
    x = torch.tensor([[[[1.0, 3.0, 7.0], [2.0, 4.0, 10.0]]]], dtype=torch.float64)  # 2 x 3
    y = pyr.reduce(x)
    rows = torch.tensor([1.0 + 6.0 + 7.0, 2.0 + 8.0 + 10.0], dtype=torch.float64) / 4.0
    assert y.shape == (1, 1, 1, 1) and torch.allclose(y[0, 0, 0, 0], rows.mean())


def test_nearest_indices_and_attenuation():
    cs = AcrossScaleDifference((3,), (1,))
    # level 3 (16 x 32) and level 4 (8 x 16) -> map size 8 x 16: 2:1 reads 2k + 1; 1:2 reads k // 2
    col3 = torch.arange(32, dtype=torch.float64).view(1, 1, 1, 32).expand(1, 1, 16, 32)
    col4 = torch.arange(16, dtype=torch.float64).view(1, 1, 1, 16).expand(1, 1, 8, 16)
    r = cs.resize.to_size(col3, 8, 16, "nearest")[0, 0, 0]
    assert torch.equal(r, 2 * torch.arange(16, dtype=torch.float64) + 1)
    r = cs.resize.to_size(col4, 4, 8, "nearest")[0, 0, 0]
    assert torch.equal(r, 2 * torch.arange(8, dtype=torch.float64) + 1)
    r = cs.resize.to_size(torch.arange(8, dtype=torch.float64).view(1, 1, 1, 8), 1, 16, "nearest")[0, 0, 0]
    assert torch.equal(r, torch.arange(16, dtype=torch.float64) // 2)
    r = cs.resize.to_size(torch.arange(64, dtype=torch.float64).view(1, 1, 1, 64), 1, 16, "nearest")[0, 0, 0]
    assert torch.equal(r, 4 * torch.arange(16, dtype=torch.float64) + 2)
    for (h, w), b in {(30, 40): 2, (15, 20): 1, (7, 10): 1, (32, 32): 2, (88, 88): 4, (3, 4): 0, (6, 6): 0}.items():
        assert attenuation_width(h, w) == b, (h, w)
    a = cs.attenuate(torch.ones(1, 1, 30, 40, dtype=torch.float64))[0, 0]
    assert torch.allclose(a[:, 20], torch.tensor([1 / 3, 2 / 3] + [1.0] * 26 + [2 / 3, 1 / 3], dtype=torch.float64))
    assert torch.allclose(a[0, 0], torch.tensor(1 / 9, dtype=torch.float64))


def test_nearest_ties_follow_matlab_float64_rule():
    # ITTI.md §7.1: output k reads i with -1/2 <= u - (i + 1) < 1/2, u = (k + 1)/s + (1 - 1/s)/2 in
    # float64; at exact ties of (k + 1/2)·n_in/n_out the rounding of u can pick the lower pixel.
    cs = AcrossScaleDifference()
    ties = flips = 0
    for n_out in (3, 7, 11, 15, 18, 22, 30, 44, 80):
        for n_in in range(n_out, 161):
            idx = cs.resize.to_size(torch.arange(n_in, dtype=torch.float64).view(1, n_in), 1, n_out, "nearest")[0]
            s = n_out / n_in
            k = np.arange(n_out, dtype=np.float64)
            u = (k + 1) / s + 0.5 * (1 - 1 / s)
            rule = np.floor(u + 0.5) - 1
            assert np.array_equal(idx.numpy(), rule), (n_in, n_out)
            num = (2 * np.arange(n_out) + 1) * n_in
            tie = num % (2 * n_out) == 0
            ties += int(tie.sum())
            flips += int((tie & (rule != num // (2 * n_out))).sum())
    print(f"\nnearest-neighbour ties: {ties}, resolved to the lower pixel by float64 rounding: {flips}")
    assert flips > 0


def test_range_rescale():
    x = torch.tensor([[[[2.0, 4.0], [6.0, 10.0]]], [[[3.0, 3.0], [3.0, 3.0]]]], dtype=torch.float64)
    y = range_rescale(x, 0.0, 10.0)
    assert torch.allclose(y[0, 0], torch.tensor([[0.0, 2.5], [5.0, 10.0]], dtype=torch.float64))
    assert torch.equal(y[1, 0], torch.full((2, 2), 5.0, dtype=torch.float64))
    assert torch.equal(range_rescale(x, 0.0, 0.0), x)


def test_iterative_normalisation_constant_gain_and_homogeneity():
    # ITTI.md §8.2: one iteration maps a constant c to c·[0.98 + m_e − m_i]₊, m = (1-D kernel sum)².
    for (h, w), expect in (((15, 20), 0.0), ((11, 24), 0.567)):
        z, q = max(h, w), max(0, min(h, w) // 2 - 1)
        masses = []
        for c, frac in ((0.5, 0.02), (1.5, 0.25)):
            s = frac * z
            hw = int(np.floor(s * np.sqrt(-2 * np.log(0.01))))
            hw = min(hw, q) if q > 0 else hw
            t = np.arange(-hw, hw + 1)
            masses.append((c / (s * np.sqrt(2 * np.pi)) * np.exp(-t**2 / (2 * s * s))).sum() ** 2)
        gain = max(0.98 + masses[0] - masses[1], 0.0)
        n1 = IterativeNormalization(num_iter=1)
        y = n1(torch.full((1, 1, h, w), 3.0, dtype=torch.float64), 0.0, 0.0)
        assert torch.allclose(y, torch.full_like(y, 3.0 * gain), atol=1e-12), (h, w)
        assert abs(gain - expect) < 5e-4, (h, w, gain)
    n3 = IterativeNormalization()
    m = torch.rand(2, 3, 30, 40, dtype=torch.float64, generator=torch.Generator().manual_seed(3)) ** 4
    assert torch.allclose(n3(7.5 * m, 0.0, 0.0), 7.5 * n3(m, 0.0, 0.0), rtol=1e-12, atol=1e-14)
    # spec figures for a 30 x 40 map: hw_e = 2, hw_i = 14, 1-D inhibition sum 1.280
    ex, inh = n3.kernels(30, 40)
    assert len(ex) == 5 and len(inh) == 29 and abs(float(inh.sum()) - 1.280) < 1e-3
    assert gaussian_taps(2.49, 0.08, 1).tolist() == [2.49]


def test_localmax_hand_made_map():
    m = torch.zeros(1, 1, 5, 6, dtype=torch.float64)
    m[0, 0, 1, 1] = 10.0
    m[0, 0, 3, 4] = 4.0
    m[0, 0, 2, 3] = 0.5  # a local maximum below the threshold 1 of the [0, 0] form
    y = LocalMaxNormalization()(m, 0.0, 0.0)
    assert torch.allclose(y, m * (10.0 - 7.0) ** 2)  # mean of the maxima 10 and 4, G = max = 10
    m2 = torch.zeros(1, 1, 5, 5, dtype=torch.float64)
    m2[0, 0, 2, 2] = 3.0
    y2 = LocalMaxNormalization()(m2, 0.0, 2.0)  # rescaled to [0, 2]: one maximum -> M·G², G = 2
    assert torch.allclose(y2, m2 / 3.0 * 2.0 * 4.0)
    with pytest.raises(RuntimeError, match="local maxim"):
        LocalMaxNormalization()(torch.zeros(1, 1, 5, 5, dtype=torch.float64), 0.0, 0.0)


def test_gabor_kernel_properties_and_orientation_labels():
    for theta in (0.0, 45.0, 90.0, 135.0):
        for phase in (0.0, 90.0):
            k = gabor_kernel(theta, phase)
            assert k.shape == (9, 9) and abs(float(k.sum())) < 1e-14 and abs(float((k * k).sum()) - 1) < 1e-14
    g = GaborOrientation(border="zero")
    img = torch.zeros(4, 1, 41, 41, dtype=torch.float64)
    img[0, 0, 20, :] = 1.0  # horizontal bar -> 0°
    img[1, 0, :, 20] = 1.0  # vertical bar -> 90°
    idx = torch.arange(41)
    img[2, 0, idx, idx] = 1.0  # "\" -> 45°
    img[3, 0, idx, 40 - idx] = 1.0  # "/" -> 135°
    resp = g(img)[:, :, 20, 20]
    assert resp.argmax(dim=1).tolist() == [0, 2, 1, 3]


# ------------------------------------------------------------------------ invariants
def test_batch_equals_single_runs(model):
    xs = [_texture(64, 96, s) for s in range(3)]
    batch = model(torch.cat(xs))
    for i, x in enumerate(xs):
        one = model(x)
        assert torch.allclose(batch.saliency[i : i + 1], one.saliency, rtol=1e-12, atol=1e-13)
        for k in one.conspicuity:
            assert torch.allclose(batch.conspicuity[k][i : i + 1], one.conspicuity[k], rtol=1e-12, atol=1e-13)


def test_scripted_equals_eager(model):
    scripted = torch.jit.script(model)
    for dtype in (torch.float64, torch.float32):
        x = _texture(80, 112, 7).to(dtype)
        e = model(x)
        for _ in range(2):
            s = scripted(x)
        assert torch.allclose(s.saliency, e.saliency, rtol=1e-12 if dtype == torch.float64 else 1e-5, atol=0)
        for k in e.conspicuity:
            assert torch.equal(s.conspicuity[k], e.conspicuity[k]) or torch.allclose(
                s.conspicuity[k], e.conspicuity[k], rtol=1e-12 if dtype == torch.float64 else 1e-5
            )
    st = scripted.stages(_texture(64, 64, 1))
    assert {"fmraw", "fm", "comb", "saliency"} <= set(st)


def test_forward_equals_stages_and_output_type(model):
    x = _texture(96, 128, 2)
    out = model(x)
    assert isinstance(out, IttiOutput) and out.saliency.shape == (1, 1, 6, 8)
    st = model.stages(x)
    assert torch.equal(out.saliency, st["saliency"])
    assert torch.equal(out.conspicuity["orientation"], st["conspicuity"][:, 2:3])


@pytest.mark.parametrize("hw", [(240, 320), (112, 160)])
def test_grey_rgb_keeps_color_and_equals_grey_path(model, hw):
    # ITTI.md §8.4: R = G = B keeps the (zero) colour feature; the saliency map equals the
    # two-feature grey path up to rounding; cm_color is 0 (>= 15 x 20) or a positive constant.
    x = _texture(*hw, seed=11, grey=True)
    out = model(x)
    grey = Itti1998(features=["intensity", "orientation"], weights=[1.0, 1.0])(x)
    cm = out.conspicuity["color"]
    assert float(cm.max() - cm.min()) <= 1e-12 * max(float(cm.max()), 1e-300)
    if hw == (240, 320):
        assert float(cm.abs().max()) == 0.0
    else:
        assert float(cm.min()) > 0.0
    rel = float((out.saliency - grey.saliency).abs().max() / grey.saliency.max())
    print(f"\ngrey RGB vs grey path {hw}: max|diff|/peak = {rel:.1e}, cm_color = {float(cm.max()):.3e}")
    assert rel <= 1e-9


def test_degenerate_inputs_stay_finite(model):
    h, w = 64, 96
    for name, x in {
        "black": torch.zeros(1, 3, h, w, dtype=torch.float64),
        "white": torch.ones(1, 3, h, w, dtype=torch.float64),
        "uniform red": torch.tensor([1.0, 0.0, 0.0], dtype=torch.float64).view(1, 3, 1, 1).expand(1, 3, h, w),
        "below colour threshold": torch.full((1, 3, h, w), 0.09, dtype=torch.float64),
    }.items():
        out = model(x)
        for t in [out.saliency] + list(out.conspicuity.values()):
            assert bool(torch.isfinite(t).all()) and float(t.min()) >= 0.0, name
    # below the absolute colour threshold the colour feature maps are exactly zero
    st = model.stages(torch.rand(1, 3, h, w, dtype=torch.float64) * 0.099)
    assert float(st["pyr_L1"][:, 0:2].abs().max()) == 0.0


def test_localmax_variant_runs_and_stops_like_the_toolbox():
    x = _texture(240, 320, 5)
    out = Itti1998(normtype="localmax")(x)
    assert bool(torch.isfinite(out.saliency).all()) and float(out.saliency.max()) > 0
    with pytest.raises(RuntimeError, match="local maxim"):
        Itti1998(normtype="localmax")(_texture(240, 320, 5, grey=True))


def test_uint8_equals_float_over_255(model):
    g = torch.Generator().manual_seed(4)
    x8 = torch.randint(0, 256, (1, 3, 64, 64), dtype=torch.uint8, generator=g)
    a = model(x8)
    b = model(x8.to(torch.float32) / 255.0)
    assert a.saliency.dtype == torch.float32 and torch.equal(a.saliency, b.saliency)


@pytest.mark.skipif(not torch.cuda.is_available(), reason="no CUDA device")
def test_cuda_equals_cpu(model):
    x = _texture(128, 160, 9)
    a = model(x)
    b = model.to("cuda")(x.cuda())
    model.to("cpu")
    assert torch.allclose(b.saliency.cpu(), a.saliency, rtol=1e-9, atol=1e-12)


# ---------------------------------------------------------------------------- config
def test_config_mirrors_constructor_and_rejects_unknown_keys():
    cfg = yaml.safe_load((REPO / "configs" / "itti1998.yaml").read_text())
    for zoo_key in ("name", "description", "dtype"):  # zoo metadata, read by the registry
        cfg.pop(zoo_key)
    params = [p for p in inspect.signature(Itti1998.__init__).parameters if p != "self"]
    assert sorted(cfg) == sorted(params)
    defaults = {p: v.default for p, v in inspect.signature(Itti1998.__init__).parameters.items() if p != "self"}
    for k, v in cfg.items():
        dv = defaults[k]
        assert (list(dv) if isinstance(dv, tuple) else dv) == v, k
    m = build_itti1998(**cfg)
    assert isinstance(m, Itti1998)
    with pytest.raises(ValueError, match="bogus_key"):
        build_itti1998(**cfg, bogus_key=1)
    with pytest.raises(ValueError, match="normtype"):
        build_itti1998(normtype="fancy")
    with pytest.raises(ValueError, match="gabor_border"):
        build_itti1998(gabor_period=5.0)


# ------------------------------------------------------------------------- bad input
@pytest.mark.parametrize(
    "x, exc, words",
    [
        (torch.rand(3, 64, 64), ValueError, ["x", "(B, 3, H, W)", "[3, 64, 64]"]),
        (torch.rand(1, 4, 64, 64), ValueError, ["x", "3", "got 4"]),
        (torch.rand(1, 1, 64, 64), ValueError, ["x", "got 1"]),
        (torch.rand(1, 3, 64, 64, dtype=torch.complex64), TypeError, ["x", "float32", "torch.complex64"]),  # half is computed in float32
        (torch.randint(0, 2, (1, 3, 64, 64), dtype=torch.int32), TypeError, ["x", "torch.int32"]),
        (torch.full((1, 3, 64, 64), float("nan")), ValueError, ["x", "finite", "NaN"]),
        (torch.full((1, 3, 64, 64), float("inf")), ValueError, ["x", "finite"]),
        (torch.full((1, 3, 64, 64), 1.5), ValueError, ["x", "[0, 1]", "1.5"]),
        (torch.rand(1, 3, 31, 64), ValueError, ["x", "6 pyramid levels", "31x64", "got"]),
    ],
)
def test_bad_input_errors(model, x, exc, words):
    with pytest.raises(exc) as info:
        model(x)
    msg = str(info.value)
    for word in words:
        assert word in msg, (word, msg)


def test_smallest_valid_input(model):
    out = model(torch.rand(1, 3, 32, 32))
    assert out.saliency.shape == (1, 1, 2, 2) and bool(torch.isfinite(out.saliency).all())
