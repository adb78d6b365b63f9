"""The project's shared audio reference cases (simulated with published spatial-audio libraries):
microphone path (rigid 64-mic sphere → encoder → beamformer) and ambiX path (WAV → beamformer),
direction within 1° of the ground truth and map CC ≥ 0.99 against the stored maps; the stored
mode-strength and beam-pattern tables. Skips cleanly when the shared data is absent."""
from __future__ import annotations

import json
import math

import numpy as np
import pytest
import torch

from conftest import shared_dir

from avsm_torch.audio import (
    ArrayGeometry,
    AudioBeamformer,
    SphericalArrayEncoder,
    angular_distance,
    band_bins,
    mode_strength,
    peak_direction,
    read_ambix,
)
from avsm_torch.audio.radial import wavenumber_radius
from test_audio_beamformer import beam_shape


def _manifest():
    root = shared_dir("reference", "audio")
    path = root / "manifest.json"
    if not path.exists():
        pytest.skip(f"audio reference manifest not found at {path}")
    return root, json.loads(path.read_text())


def _case(name):
    root, man = _manifest()
    case = next((c for c in man["cases"] if c["case"] == name), None)
    if case is None:
        pytest.skip(f"reference case {name} not listed in the manifest")
    f = root / case["file"]
    if not f.exists():
        pytest.skip(f"reference file {f} not found")
    return root, man, case, np.load(f, allow_pickle=False)


def _cc(a: torch.Tensor, b: np.ndarray) -> float:
    return float(np.corrcoef(a.detach().double().reshape(-1).numpy(), np.asarray(b, np.float64).reshape(-1))[0, 1])


def _direction_error_deg(power, bf, data) -> float:
    a, c = peak_direction(power, bf.azimuths, bf.colatitudes, refine=True)
    return math.degrees(float(angular_distance(a[0], c[0], float(data["src_az"][0]), float(data["src_col"][0]))))


def _check_grid(bf, data):
    np.testing.assert_allclose(bf.azimuths.double().numpy(), data["grid_az"], atol=1e-6)
    np.testing.assert_allclose(bf.colatitudes.double().numpy(), data["grid_col"], atol=1e-6)


def test_microphone_path_a1_single_A64():
    root, man, case, d = _case("a1_single_A64")
    fs, order = int(d["fs"]), int(d["sh_order"])
    assert band_bins(int(d["frame_len"]), fs, *man["constants"]["band_hz"]) == (int(d["band_bins"][0]), int(d["band_bins"][-1]))
    geom = ArrayGeometry(d["mic_az"], d["mic_col"], float(d["mic_radius"]), str(d["array_type"]))
    enc = SphericalArrayEncoder(geom, order, fs, max_gain_db=float(d["radial_amp_max_db"]), c=float(d["c"]))
    # the radial filter is the stored one (same soft limiter, same cap)
    _, filt = enc.radial_response(int(d["frame_len"]))
    n = torch.tensor([math.isqrt(a) for a in range((order + 1) ** 2)], dtype=torch.float64)
    first = [k * k for k in range(order + 1)]
    ours = (filt[first].to(torch.complex128) / torch.sqrt(4 * math.pi / (2 * n[first] + 1))[:, None]).numpy()
    rf_err = float(np.abs(ours - d["radial_filter"]).max() / np.abs(d["radial_filter"]).max())
    assert rf_err < 1e-5
    mics = torch.tensor(d["mic_signals"])[None]
    sh = enc(mics)
    enc_err = float((sh[0].double() - torch.tensor(d["sh_encoded_sn3d"]).double()).norm() / torch.tensor(d["sh_encoded_sn3d"]).double().norm())
    assert enc_err < 1e-4
    bf = AudioBeamformer(order, fs)
    _check_grid(bf, d)
    p = bf(sh)
    cc = _cc(p, d["map_pwd"])
    cc_td = _cc(p, d["map_pwd_td"])
    err = _direction_error_deg(p, bf, d)
    peak_db = 10 * math.log10(float(p.max()))
    ref_db = case["map_peaks"]["map_pwd"]["max_db"]
    pm = AudioBeamformer(order, fs, beam="maxre")(sh)
    cc_maxre = _cc(pm, d["map_maxre"])
    err_maxre = _direction_error_deg(pm, bf, d)
    # beamformer alone on the ideal encoding
    bi = AudioBeamformer(order, fs)
    pi = bi(torch.tensor(d["sh_ideal_sn3d"])[None])
    cc_ideal, cc_maxre_ideal = _cc(pi, d["map_pwd_ideal"]), _cc(AudioBeamformer(order, fs, beam="maxre")(torch.tensor(d["sh_ideal_sn3d"])[None]), d["map_maxre_ideal"])
    err_ideal = _direction_error_deg(pi, bi, d)
    print(f"\n[ref a1 mic path] radial filter rel err {rf_err:.1e}, encoder vs stored SH rel err {enc_err:.1e}; "
          f"PWD CC {cc:.8f} (vs td map {cc_td:.8f}), direction error {err:.2f} deg, peak {peak_db:.2f} dB (stored {ref_db:.2f}); "
          f"max-rE CC {cc_maxre:.8f}, error {err_maxre:.2f} deg; ideal-SH PWD CC {cc_ideal:.8f} error {err_ideal:.2f} deg, max-rE CC {cc_maxre_ideal:.8f}")
    assert cc >= 0.99 and cc_td >= 0.99 and cc_maxre >= 0.99 and cc_ideal >= 0.99 and cc_maxre_ideal >= 0.99
    assert err <= 1.0 and err_maxre <= 1.0 and err_ideal <= 1.0
    assert peak_db == pytest.approx(ref_db, abs=0.01)
    np.testing.assert_allclose(p[0, 0].numpy(), d["map_pwd"], rtol=1e-3, atol=1e-4 * float(d["map_pwd"].max()))


@pytest.mark.parametrize("name", ["e1_ambix_foa_single", "e3_ambix_hoa3_single"])
def test_ambix_path(name):
    root, man, case, d = _case(name)
    fs, order = int(d["fs"]), int(d["sh_order"])
    wav = root / case["wav_file"]
    if not wav.exists():
        pytest.skip(f"reference WAV {wav} not found")
    x, rate = read_ambix(wav, expected_fs=fs)
    assert rate == fs and x.shape == ((order + 1) ** 2, int(d["frame_len"])) and x.dtype == torch.float32
    assert float((x - torch.tensor(d["ambix_sn3d"])).abs().max()) <= 1e-6
    figures = []
    for beam in ("pwd", "maxre", "cardioid"):
        bf = AudioBeamformer(order, fs, beam=beam)
        _check_grid(bf, d)
        p = bf(x[None])
        cc = _cc(p, d[f"map_{beam}"])
        err = _direction_error_deg(p, bf, d)
        figures.append(f"{beam} CC {cc:.8f} error {err:.2f} deg")
        assert cc >= 0.99 and err <= 1.0
        if beam == "pwd":
            assert 10 * math.log10(float(p.max())) == pytest.approx(case["map_peaks"]["map_pwd"]["max_db"], abs=0.01)
    print(f"\n[ref {name} ambiX order {order}] " + "; ".join(figures))


def test_stored_mode_strength_tables():
    _, man = _manifest()
    worst = 0.0
    for key, radius in (("A64", man["constants"]["radius_A64_m"]), ("EM32", man["constants"]["radius_EM32_m"])):
        table = man["mode_strength_table"][key]
        kr = wavenumber_radius(table["freqs_hz"], radius, man["constants"]["c"])
        np.testing.assert_allclose(kr, table["kr"], rtol=1e-12)
        ref = np.asarray(table["bn_db_rel_4pi"])
        ours = 20 * np.log10(np.abs(mode_strength(ref.shape[0] - 1, kr, "rigid").numpy()) / (4 * np.pi))
        worst = max(worst, float(np.abs(ours - ref).max()))
    print(f"\n[ref] rigid mode strength vs stored tables: max deviation {worst:.2e} dB")
    assert worst < 1e-6


def test_stored_beam_patterns():
    _, man = _manifest()
    worst = {"pwd": 0.0, "maxre": 0.0, "cardioid": 0.0}
    for order_s, beams in man["beam_patterns_vs_order"].items():
        for beam, ref in beams.items():
            hp, null, side = beam_shape(int(order_s), beam)
            worst[beam] = max(worst[beam], abs(hp - ref["half_power_half_angle_deg"]))
            tol = 0.1 if beam == "maxre" else 0.01  # stored max-rE uses the 137.9°/(N+1.51) approximation
            assert hp == pytest.approx(ref["half_power_half_angle_deg"], abs=tol)
            if beam != "cardioid":
                assert null == pytest.approx(ref["first_null_deg"], abs=3 * tol)
                assert side == pytest.approx(ref["max_sidelobe_db"], abs=0.1)
    print("\n[ref] beam half-power half-angle vs stored: max deviation " + ", ".join(f"{k} {v:.3f} deg" for k, v in worst.items()))
