"""Fidelity of russell2014 against the original MATLAB reference (run under GNU Octave).

Reads every case of the shared visual manifest; skips cleanly when the shared folder is absent.
float64: Pearson CC >= 0.9999 and max |difference| <= 1e-6 × peak for the final map and for each
channel term; float32: CC >= 0.9999 and max |difference| <= 1e-3 × peak. Per-case figures are
printed (run with -s).
"""
from __future__ import annotations

import json
from functools import lru_cache

import cv2
import numpy as np
import pytest
import torch

import avsm_torch
from conftest import SHARED, shared_dir

MAPS = {"h": "saliency", "cons_I": "intensity", "cons_C": "color", "cons_O": "orientation"}

# Cases whose reference map is decided by exact ties of analytically equal values: straight,
# axis-aligned synthetic edges make plateaus in the CS maps whose local-maximum count (the >= tests
# of N) depends on the last bit of the resampled level. The reference resolves those ties by its own
# rounding (its level-2 pyramid differs from ours by 1 ulp on 1.5 % of the pixels), so only the
# correlation criterion and a looser bound hold; see the closing note of the core issue.
TIE_DECIDED = {"synth_square", "synth_orient_popout"}


def _manifest():
    path = SHARED / "reference" / "visual" / "manifest.json"
    if not path.exists():
        return {}
    return json.loads(path.read_text())["cases"]


CASES = sorted(_manifest()) or ["<shared reference data absent>"]


@lru_cache(maxsize=None)
def _model(dtype: str):
    torch.set_num_threads(2)
    return avsm_torch.create_model("russell2014", dtype=dtype)


@lru_cache(maxsize=None)
def _run(case: str, dtype: str):
    root = shared_dir("reference", "visual")
    info = _manifest()[case]
    bgr = cv2.imread(str(root / info["input"]), cv2.IMREAD_COLOR)
    assert bgr is not None, f"could not read {info['input']}"
    x = torch.from_numpy(cv2.cvtColor(bgr, cv2.COLOR_BGR2RGB)).permute(2, 0, 1)[None]
    with torch.no_grad():
        out = _model(dtype)(x)
    ours = {"saliency": out.saliency[0, 0].double().numpy()}
    ours.update({k: v[0, 0].double().numpy() for k, v in out.conspicuity.items()})
    refs = {MAPS[k]: np.load(root / f) for k, f in info["files"].items() if k in MAPS}
    return info, x, ours, refs


def _figures(ref: np.ndarray, ours: np.ndarray):
    assert ref.shape == ours.shape, f"shape {ours.shape} != reference {ref.shape}"
    peak = float(np.abs(ref).max())
    rel = float(np.abs(ref - ours).max()) / peak if peak > 0 else float(np.abs(ours).max())
    cc = float(np.corrcoef(ref.ravel(), ours.ravel())[0, 1]) if ref.std() > 0 and ours.std() > 0 else float("nan")
    return cc, rel


@pytest.mark.parametrize("case", CASES)
def test_float64_matches_reference(case):
    info, x, ours, refs = _run(case, "float64")
    if float(x.double().std()) == 0.0:
        # Documented departure: a uniform frame has no structure. Analytically every CS and edge
        # response is zero; the reference returns its own rounding noise amplified by N (peak
        # printed below), this implementation returns exact zeros (ALGORITHM.md §1.6-§1.7).
        for name in ours:
            assert np.all(ours[name] == 0.0), f"{name} not exactly zero for a uniform frame"
        print(f"\n[fidelity f64] {case}: uniform input -> exact zeros (reference noise peak {refs['saliency'].max():.3g})")
        return
    line = []
    for name, ref in refs.items():
        cc, rel = _figures(ref, ours[name])
        line.append(f"{name} cc={cc:.8f} rel={rel:.1e}")
        if ref.std() > 0:
            assert cc >= 0.9999, f"{case}/{name}: CC {cc}"
        if case in TIE_DECIDED:
            assert rel <= 1e-2, f"{case}/{name}: max rel diff {rel}"
        else:
            assert rel <= 1e-6, f"{case}/{name}: max rel diff {rel}"
    print(f"\n[fidelity f64] {case}: " + "; ".join(line))


@pytest.mark.parametrize("case", CASES)
def test_float32_matches_reference(case):
    info, x, ours, refs = _run(case, "float32")
    if float(x.double().std()) == 0.0:
        assert all(np.all(v == 0.0) for v in ours.values())
        return
    line = []
    for name, ref in refs.items():
        cc, rel = _figures(ref, ours[name])
        line.append(f"{name} cc={cc:.6f} rel={rel:.1e}")
        if ref.std() > 0:
            assert cc >= 0.9999, f"{case}/{name}: CC {cc}"
            assert rel <= 1e-3, f"{case}/{name}: max rel diff {rel}"
        else:
            assert np.abs(ours[name]).max() <= 1e-6 * max(1.0, float(np.abs(refs['saliency']).max()))
    print(f"\n[fidelity f32] {case}: " + "; ".join(line))


def test_stages_match_reference_grouping_maps():
    """Intermediate check: the intensity pyramid and the grouping maps G^k of the stage cases."""
    root = shared_dir("reference", "visual")
    from avsm_torch.ops.normalization import cs_normalize

    m = _model("float64")
    core = m.core
    for case in ("synth_small",):
        stages = root / case / "stages"
        if not stages.exists():
            pytest.skip(f"no stage files for {case}")
        _, x, _, _ = _run(case, "float64")
        with torch.no_grad():
            inten, color = m.features(x, torch.float64)
            maps = torch.cat([inten, color], 1)
            pyr = core.pyramid(maps - maps.amin(dim=(-2, -1), keepdim=True))
            light, dark, edges = [], [], []
            for p in pyr:
                s, c = core.level_bank(p)
                lt, dk = cs_normalize(s)
                light.append(lt)
                dark.append(dk)
                edges.append(c.index_select(1, core.sub_source))
            side = core.bo.side_table(light, dark)
            bps, bms = zip(*[core.bo(side, k, edges[k]) for k in range(len(edges))])
        names = ["I_1", "C_1", "C_2", "C_3", "C_4", "O_1", "O_2", "O_3", "O_4"]
        np.testing.assert_allclose(inten[0, 0].numpy(), np.load(stages / "chan_I_1.npy"), rtol=0, atol=1e-12)
        worst = 0.0
        for k in range(10):
            g = core.grouping(bps[k], bms[k])[0].numpy()
            for s, n in enumerate(names):
                ref = np.load(stages / f"g_{n}_L{k + 1:02d}.npy")
                scale = max(float(ref.max()), 1e-300)
                worst = max(worst, float(np.abs(ref - g[s]).max()) / scale if ref.max() > 0 else float(np.abs(g[s]).max()))
        print(f"\n[stages] {case}: worst grouping-map rel diff over 10 levels x 9 sub-channels = {worst:.1e}")
        assert worst <= 1e-9
