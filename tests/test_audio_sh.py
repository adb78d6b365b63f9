"""Real spherical harmonics: AUDIO.md §3 check values, orthonormality, addition theorem,
agreement with scipy's complex SH through the real <-> complex relation, conversions, FuMa."""
from __future__ import annotations

import math

import numpy as np
import pytest
import torch
from scipy import special

from avsm_torch.audio import (
    ambix_to_fuma,
    convert_normalization,
    fuma_to_ambix,
    legendre,
    normalization_factors,
    real_sh,
    sh_azimuth_factors,
    sh_colatitude_factors,
)
from avsm_torch.audio.sh import acn_index, acn_to_degree_order, order_from_channels

RNG = np.random.default_rng(11)
AZ = torch.tensor(RNG.uniform(0, 2 * math.pi, 50))
COL = torch.tensor(np.arccos(RNG.uniform(-1, 1, 50)))


def test_check_values_sn3d_first_and_second_order():
    """AUDIO.md §3: the SN3D plane-wave encoding gains of ACN 0..8."""
    y = real_sh(2, AZ, COL, "sn3d")
    s, c = torch.sin(COL), torch.cos(COL)
    r3 = math.sqrt(3) / 2
    expected = torch.stack([
        torch.ones_like(AZ),                      # ACN0 W
        s * torch.sin(AZ),                        # ACN1 Y
        c,                                        # ACN2 Z
        s * torch.cos(AZ),                        # ACN3 X
        r3 * s ** 2 * torch.sin(2 * AZ),          # ACN4
        r3 * torch.sin(2 * COL) * torch.sin(AZ),  # ACN5
        (3 * c ** 2 - 1) / 2,                     # ACN6
        r3 * torch.sin(2 * COL) * torch.cos(AZ),  # ACN7
        r3 * s ** 2 * torch.cos(2 * AZ),          # ACN8
    ], dim=-1)
    torch.testing.assert_close(y, expected, rtol=0, atol=1e-13)
    # Y00 per normalisation (AUDIO.md §3 table)
    for norm, y00 in (("sn3d", 1.0), ("n3d", 1.0), ("orthonormal", 1 / math.sqrt(4 * math.pi))):
        assert real_sh(0, torch.tensor(0.3, dtype=torch.float64), torch.tensor(1.1, dtype=torch.float64), norm).item() == pytest.approx(y00, abs=1e-15)
    assert 1 / math.sqrt(4 * math.pi) == pytest.approx(0.2821, abs=1e-4)


@pytest.mark.parametrize("order", [7, 12])
def test_against_scipy_complex_sh(order):
    """Real SH (orthonormal, no CS) from scipy's complex SH (orthonormal, with CS), AUDIO.md §3:
    m > 0: √2 (−1)^m Re Y_n^m; m < 0: √2 (−1)^m Im Y_n^|m|; m = 0: equal."""
    y = real_sh(order, AZ, COL, "orthonormal").numpy()
    a, c = AZ.numpy(), COL.numpy()
    ref = np.zeros_like(y)
    for n in range(order + 1):
        for m in range(-n, n + 1):
            yc = special.sph_harm_y(n, abs(m), c, a)
            if m > 0:
                ref[:, acn_index(n, m)] = math.sqrt(2) * (-1) ** m * yc.real
            elif m < 0:
                ref[:, acn_index(n, m)] = math.sqrt(2) * (-1) ** m * yc.imag
            else:
                ref[:, acn_index(n, m)] = yc.real
    err = np.abs(y - ref).max()
    print(f"\n[sh] order {order}: max |real_sh - scipy| = {err:.2e}")
    assert err < 1e-11


def test_orthonormality_by_quadrature():
    """∫ Y Y' dΩ with an exact Gauss-Legendre x uniform-azimuth rule: δ (orthonormal), 4π δ (N3D),
    4π/(2n+1) δ (SN3D)."""
    order = 8
    x, w = np.polynomial.legendre.leggauss(order + 2)
    n_az = 2 * order + 2
    az = torch.arange(n_az, dtype=torch.float64) * (2 * math.pi / n_az)
    col = torch.tensor(np.arccos(x))
    cc, aa = torch.meshgrid(col, az, indexing="ij")
    weights = (torch.tensor(w)[:, None] * (2 * math.pi / n_az)).expand(cc.shape).reshape(-1)
    n = torch.tensor([math.isqrt(i) for i in range((order + 1) ** 2)], dtype=torch.float64)
    for norm, diag in (("orthonormal", torch.ones_like(n)), ("n3d", 4 * math.pi * torch.ones_like(n)), ("sn3d", 4 * math.pi / (2 * n + 1))):
        y = real_sh(order, aa.reshape(-1), cc.reshape(-1), norm)
        gram = y.t() @ (y * weights[:, None])
        torch.testing.assert_close(gram, torch.diag(diag), rtol=0, atol=1e-12)


def test_addition_theorem():
    """Σ_m Y_nm(Ω) Y_nm(Ω') = (2n+1)/(4π) P_n(cos γ) (orthonormal)."""
    order = 10
    y1 = real_sh(order, AZ[:25], COL[:25], "orthonormal")
    y2 = real_sh(order, AZ[25:], COL[25:], "orthonormal")
    u = lambda a, c: torch.stack([torch.sin(c) * torch.cos(a), torch.sin(c) * torch.sin(a), torch.cos(c)], -1)
    cos_g = (u(AZ[:25], COL[:25]) * u(AZ[25:], COL[25:])).sum(-1)
    p = legendre(order, cos_g)
    for n in range(order + 1):
        sl = slice(n * n, (n + 1) ** 2)
        lhs = (y1[:, sl] * y2[:, sl]).sum(-1)
        torch.testing.assert_close(lhs, (2 * n + 1) / (4 * math.pi) * p[:, n], rtol=0, atol=1e-12)
    # legendre against scipy
    np.testing.assert_allclose(p.numpy(), np.stack([special.eval_legendre(k, cos_g.numpy()) for k in range(order + 1)], -1), atol=1e-13)


def test_factors_and_high_order_stability():
    y = real_sh(30, AZ, COL, "orthonormal")
    assert torch.isfinite(y).all()
    torch.testing.assert_close(y, sh_colatitude_factors(30, COL, "orthonormal") * sh_azimuth_factors(30, AZ), rtol=0, atol=0)
    # poles: only m = 0 survives; Y_n0(0) = sqrt((2n+1)/4π)
    yp = real_sh(30, torch.tensor([0.7], dtype=torch.float64), torch.tensor([0.0], dtype=torch.float64), "orthonormal")[0]
    n = torch.tensor([math.isqrt(i) for i in range(31 ** 2)], dtype=torch.float64)
    m = torch.tensor([i - math.isqrt(i) ** 2 - math.isqrt(i) for i in range(31 ** 2)])
    torch.testing.assert_close(yp, torch.where(m == 0, torch.sqrt((2 * n + 1) / (4 * math.pi)), torch.zeros_like(n)), rtol=0, atol=1e-12)
    # float32 input works (dtype follows input)
    assert real_sh(3, AZ.float(), COL.float()).dtype == torch.float32


def test_normalization_conversions():
    order = 4
    y = {k: real_sh(order, AZ, COL, k) for k in ("sn3d", "n3d", "orthonormal")}
    n = torch.tensor([math.isqrt(i) for i in range((order + 1) ** 2)], dtype=torch.float64)
    torch.testing.assert_close(y["n3d"], y["sn3d"] * torch.sqrt(2 * n + 1), rtol=0, atol=1e-13)   # N3D = SN3D·√(2n+1)
    torch.testing.assert_close(y["orthonormal"], y["n3d"] / math.sqrt(4 * math.pi), rtol=0, atol=1e-13)
    for a in y:
        for b in y:
            torch.testing.assert_close(y[a] * normalization_factors(order, a, b), y[b], rtol=0, atol=1e-13)
            # signals (C, T) along dim -2
            torch.testing.assert_close(convert_normalization(y[a].t(), a, b), y[b].t(), rtol=0, atol=1e-13)


def test_fuma_ambix_first_order():
    y = real_sh(1, AZ, COL, "sn3d").t()  # (4, K) ambiX W Y Z X
    fuma = ambix_to_fuma(y)
    # FuMa: W X Y Z with W at -3 dB
    torch.testing.assert_close(fuma[0], y[0] / math.sqrt(2), rtol=0, atol=1e-15)
    torch.testing.assert_close(fuma[1], torch.sin(COL) * torch.cos(AZ), rtol=0, atol=1e-14)  # X front
    torch.testing.assert_close(fuma[2], torch.sin(COL) * torch.sin(AZ), rtol=0, atol=1e-14)  # Y left
    torch.testing.assert_close(fuma[3], torch.cos(COL), rtol=0, atol=1e-14)                   # Z up
    torch.testing.assert_close(fuma_to_ambix(fuma), y, rtol=0, atol=1e-15)
    with pytest.raises(ValueError, match="x: FuMa"):
        fuma_to_ambix(torch.zeros(9, 10))


def test_acn_helpers_and_bad_input():
    for acn in range(100):
        n, m = acn_to_degree_order(acn)
        assert acn_index(n, m) == acn and abs(m) <= n
    assert order_from_channels(64) == 7
    with pytest.raises(ValueError, match="channels"):
        order_from_channels(6)
    with pytest.raises(ValueError, match="order"):
        real_sh(-1, AZ, COL)
    with pytest.raises(ValueError, match="normalization"):
        real_sh(2, AZ, COL, "maxn")
    with pytest.raises(TypeError, match="azimuth"):
        real_sh(2, torch.tensor([1, 2]), COL[:2])
