"""avsm_torch.metrics: hand-computed examples, analytic cases, invariances, shapes and errors.

Every "hand" test writes its arithmetic out: the numbers come from the definitions in the
docstrings (the MIT saliency benchmark's), not from running the code.
"""
from __future__ import annotations

import math

import pytest
import torch

from avsm_torch import metrics as M
from avsm_torch.metrics.inputs import MATLAB_EPS
from avsm_torch.ops.resize import resize_to



def T(values, dtype=torch.float64):
    """A float64 tensor (the metrics return the input's precision)."""
    return torch.tensor(values, dtype=dtype)


def row(*v):
    """A 1×N map."""
    return T([list(v)], dtype=torch.float64)


def col(*v):
    """An N×1 map (rows of an equirectangular map: N=3 gives latitudes +60°, 0°, −60°)."""
    return T([[x] for x in v], dtype=torch.float64)


def close(a, b, tol=1e-12):
    assert float(a) == pytest.approx(float(b), abs=tol), (float(a), float(b))


# ---------------------------------------------------------------------------------------------
# AUC-Judd


def test_auc_judd_hand_single_fixation_at_the_top():
    # minmax [[1, 0], [4/9, 2/9]]; one threshold (1): TPR 1, FPR 0 -> curve (0,0),(0,1),(1,1): area 1
    close(M.auc_judd(T([[0.9, 0.1], [0.5, 0.3]]), T([[1, 0], [0, 0]])), 1.0)


def test_auc_judd_hand_single_fixation_in_the_middle():
    # fixation at 0.5 (minmax 0.5); negatives 1, 0, 0.25: at t=0.5 TPR 1, FPR 1/3
    # curve (0,0),(1/3,1),(1,1): 1/3 * 1/2 + 2/3 * 1 = 5/6
    close(M.auc_judd(T([[0.9, 0.1], [0.5, 0.3]]), T([[0, 0], [1, 0]])), 5 / 6)


def test_auc_judd_hand_two_fixations():
    # minmax [1/3, 1, 0, 2/3], fixations at 1/3 and 2/3, negatives 1 and 0
    # t=2/3: TPR 1/2, FPR 1/2 ; t=1/3: TPR 1, FPR 1/2
    # curve (0,0),(.5,.5),(.5,1),(1,1): .5*.25 + 0 + .5*1 = 0.625
    close(M.auc_judd(row(0.4, 0.8, 0.2, 0.6), row(1, 0, 0, 1)), 0.625)


def test_auc_judd_hand_sphere_weights_the_negatives():
    # rows at latitudes +60, 0, -60: weights 1/2, 1, 1/2; minmax [0.5, 0, 1], fixation on row 0 (0.5)
    # negatives 0 (w 1) and 1 (w 1/2): FPR at t=.5 = 0.5/1.5 = 1/3 -> 1/6 + 2/3 = 5/6
    # planar: FPR 1/2 -> 1/4 + 1/2 = 3/4
    s, f = col(1, 0, 2), col(1, 0, 0)
    close(M.auc_judd(s, f, sphere=True), 5 / 6)
    close(M.auc_judd(s, f), 0.75)


def test_auc_judd_inverted_map_identity():
    # distinct values: AUC(S) + AUC(-S) = 1 + (1 - (n0 + n1) / (2 N-)) / N+  (docstring)
    g = torch.Generator().manual_seed(3)
    s = torch.rand(20, 30, generator=g, dtype=torch.float64)
    f = (torch.rand(20, 30, generator=g) < 0.05).to(torch.float64)
    pos, neg = s[f > 0], s[f == 0]
    n0 = int((neg > pos.max()).sum())
    n1 = int((neg < pos.min()).sum())
    expected = 1 + (1 - (n0 + n1) / (2 * neg.numel())) / pos.numel()
    close(M.auc_judd(s, f) + M.auc_judd(-s, f), expected, 1e-12)


# ---------------------------------------------------------------------------------------------
# AUC-Borji (sampling replayed from the documented generator)


def _borji_draws(seed, splits, npix, n):
    return torch.randint(0, npix, (splits, n), generator=torch.Generator().manual_seed(seed))


def test_auc_borji_hand_one_fixation_on_the_peak():
    # S = one at pixel 2, zero elsewhere; fixation on pixel 2. A split that draws another pixel
    # (value 0) gives TPR 1 at every t > 0 with FPR 0: area 1; one that draws pixel 2 ties: 0.5.
    s = row(0, 0, 1, 0, 0)
    f = row(0, 0, 1, 0, 0)
    idx = _borji_draws(7, 50, 5, 1)
    hits = int((idx == 2).sum())
    assert 0 < hits < 50
    close(M.auc_borji(s, f, splits=50, seed=7), 1 - 0.5 * hits / 50)


def test_auc_borji_hand_three_levels_with_step_half():
    # S = [1, .25, .75, 0] (its own minmax), fixations at pixels 0 and 1; step .5: t = 1, .5, 0.
    # TPR: 1/2, 1/2, 1. With a = draws of pixel 0 and b = draws of pixel 2 (2 draws a split):
    # FPR(1) = a/2, FPR(.5) = (a+b)/2, FPR(0) = 1; curve (0,0),(a/2,.5),((a+b)/2,.5),(1,1),(1,1)
    # area = a/2 * 1/4 + b/2 * 1/2 + (1 - (a+b)/2) * 3/4
    s, f = row(1, 0.25, 0.75, 0), row(1, 1, 0, 0)
    idx = _borji_draws(11, 40, 4, 2)
    areas = []
    for r in idx:
        a, b = int((r == 0).sum()), int((r == 2).sum())
        areas.append(a / 2 * 0.25 + b / 2 * 0.5 + (1 - (a + b) / 2) * 0.75)
    close(M.auc_borji(s, f, splits=40, step=0.5, seed=11), sum(areas) / len(areas))


def test_auc_borji_hand_sphere_expectation():
    # rows +60, 0, -60 (weights 1/2, 1, 1/2 -> draw probabilities 1/4, 1/2, 1/4); S = [0, 1, 0],
    # fixation on the equator row (value 1). A split drawing the equator ties (0.5), else 1:
    # sphere: 1/2 * 0.5 + 1/2 * 1 = 0.75 ; planar (1/3 each): 1/3 * 0.5 + 2/3 = 5/6
    s, f = col(0, 1, 0), col(0, 1, 0)
    close(M.auc_borji(s, f, splits=20000, sphere=True), 0.75, 0.01)
    close(M.auc_borji(s, f, splits=20000), 5 / 6, 0.01)


# ---------------------------------------------------------------------------------------------
# shuffled AUC (deterministic when the other fixations are no more than the fixations)


def test_auc_shuffled_hand_one_other_fixation_below():
    # fixation on 1, the one other fixation on 0: TPR 1 at every t > 0 with FPR 0: area 1
    close(M.auc_shuffled(row(0, 1 / 3, 2 / 3, 1), row(0, 0, 0, 1), row(1, 0, 0, 0)), 1.0)


def test_auc_shuffled_hand_two_and_two():
    # S = [0, 1/3, 2/3, 1], fixations at 1/3 and 1, other fixations at 2/3 and 1 (both taken)
    # t in (2/3, 1]: TPR 1/2, FPR 1/2 ; t in (1/3, 2/3]: TPR 1/2, FPR 1 ; t <= 1/3: (1, 1)
    # curve (0,0),(.5,.5),(1,.5),(1,1): .5*.25 + .5*.5 = 0.375
    close(M.auc_shuffled(row(0, 1 / 3, 2 / 3, 1), row(0, 1, 0, 1), row(0, 0, 1, 1)), 0.375)


def test_auc_shuffled_centre_bias_map_is_chance():
    # a centre-bias map scored against fixations and other fixations drawn from the same
    # centred distribution: about 0.5 (the point of the shuffled negatives)
    g = torch.Generator().manual_seed(0)
    h, w = 40, 40
    yy, xx = torch.meshgrid(torch.arange(h, dtype=torch.float64), torch.arange(w, dtype=torch.float64), indexing="ij")
    centre = torch.exp(-((yy - 19.5) ** 2 + (xx - 19.5) ** 2) / (2 * 6.0 ** 2))

    def draw(n):
        pts = torch.randn(n, 2, generator=g, dtype=torch.float64) * 6 + 19.5
        return M.fixation_map(pts, (h, w))

    fix, other = draw(60), draw(400)
    assert abs(float(M.auc_shuffled(centre, fix, other)) - 0.5) < 0.06
    assert float(M.auc_borji(centre, fix)) > 0.75  # the same map is good on AUC-Borji


# ---------------------------------------------------------------------------------------------
# NSS


def test_nss_hand_single_peak():
    # mean 1, unbiased std sqrt((1+1+1+9)/3) = 2; z at the fixation (4) = 3/2
    close(M.nss(T([[0.0, 0.0], [0.0, 4.0]]), T([[0, 0], [0, 1]])), 1.5)


def test_nss_hand_two_fixations():
    # [1, 2, 3, 4]: mean 2.5, unbiased var 5/3; fixations at 3 and 4: (0.5 + 1.5)/2 / sqrt(5/3) = sqrt(3/5)
    close(M.nss(row(1, 2, 3, 4), row(0, 0, 1, 1)), math.sqrt(0.6))


def test_nss_hand_sphere():
    # rows +60, 0, -60, weights 1/2, 1, 1/2; S = [0, 1, 0], fixation on the equator
    # sphere: mu = 1/2, var = (1/2*1/4 + 1/4 + 1/2*1/4)/2 * 3/2 = 3/8 -> z = (1/2)/sqrt(3/8) = sqrt(2/3)
    # planar: mu = 1/3, var = (2/9 + 4/9)/2 = 1/3 -> z = (2/3)/sqrt(1/3) = 2/sqrt(3)
    close(M.nss(col(0, 1, 0), col(0, 1, 0), sphere=True), math.sqrt(2 / 3))
    close(M.nss(col(0, 1, 0), col(0, 1, 0)), 2 / math.sqrt(3))


def test_nss_one_standard_deviation_above_the_mean_gives_one():
    # z: 4 fixated entries at 1, the other 12 at -1/3 +- sqrt(29)/6: sum 0, sum of squares 15 = n - 1
    d = math.sqrt(29) / 6
    z = [1.0] * 4 + [-1 / 3 + d] * 6 + [-1 / 3 - d] * 6
    s = T(z, dtype=torch.float64).reshape(4, 4)
    f = T([1.0] * 4 + [0.0] * 12).reshape(4, 4)
    close(s.mean(), 0.0)
    close(s.std(), 1.0)
    close(M.nss(s, f), 1.0)
    close(M.nss(3.0 * s + 7.0, f), 1.0)  # and under any affine map with a positive scale


# ---------------------------------------------------------------------------------------------
# CC


def test_cc_hand_permutation():
    # [1,2,3] vs [1,3,2]: deviations (-1,0,1), (-1,1,0): cov 1, norms sqrt(2*2) = 2 -> 0.5
    close(M.cc(row(1, 2, 3), row(1, 3, 2)), 0.5)


def test_cc_hand_one_vs_two():
    # [1,0,0,0] vs [1,1,0,0]: cov 0.5, sum sq 0.75 and 1 -> 1/sqrt(3)
    close(M.cc(row(1, 0, 0, 0), row(1, 1, 0, 0)), 1 / math.sqrt(3))


def test_cc_hand_sphere():
    # weights 1/2, 1, 1/2; S = [1,0,0], D = [0,1,0]: weighted means 1/4, 1/2
    # cov = -3/16 - 1/8 + 1/16 = -1/4 ; var S = 3/8, var D = 1/2 -> -1/4 / sqrt(3/16) = -1/sqrt(3)
    # planar: -(1/3) / (2/3) = -1/2
    close(M.cc(col(1, 0, 0), col(0, 1, 0), sphere=True), -1 / math.sqrt(3))
    close(M.cc(col(1, 0, 0), col(0, 1, 0)), -0.5)


# ---------------------------------------------------------------------------------------------
# KLD


def test_kld_hand_half_mass():
    # Q = [1/2, 1/2], P = [1, 0]: 1*log(1/(1/2)) = log 2
    close(M.kld(row(1, 1), row(1, 0)), math.log(2), 1e-12)


def test_kld_hand_quarter():
    # Q = [1/4, 3/4], P = [1/2, 1/2]: 1/2 log 2 + 1/2 log(2/3) = 1/2 log(4/3)
    close(M.kld(row(1, 3), row(1, 1)), 0.5 * math.log(4 / 3), 1e-12)


def test_kld_hand_epsilon():
    # Q = [0, 1], P = [1/2, 1/2]: 1/2 log(eps + (1/2)/eps) + 1/2 log(eps + (1/2)/(1 + eps))
    e = MATLAB_EPS
    close(M.kld(row(0, 1), row(1, 1)), 0.5 * math.log(e + 0.5 / e) + 0.5 * math.log(e + 0.5 / (1 + e)), 1e-9)


def test_kld_hand_sphere():
    # S constant: Q = weights / sum = [1/4, 1/2, 1/4]; P = [1, 0, 0] -> log 4 (planar: log 3)
    close(M.kld(col(1, 1, 1), col(1, 0, 0), sphere=True), math.log(4), 1e-12)
    close(M.kld(col(1, 1, 1), col(1, 0, 0)), math.log(3), 1e-12)


# ---------------------------------------------------------------------------------------------
# SIM


def test_sim_hand_ramp_vs_step():
    # [0,1,2,3] -> [0,1/3,2/3,1]/2 = [0,1/6,1/3,1/2]; [1,1,0,0] -> [1/2,1/2,0,0]; sum of minima 1/6
    close(M.sim(row(0, 1, 2, 3), row(1, 1, 0, 0)), 1 / 6)


def test_sim_hand_opposite_ramps():
    # [1,2,3] -> [0,1/3,2/3]; [3,2,1] -> [2/3,1/3,0]; minima [0,1/3,0] -> 1/3
    close(M.sim(row(1, 2, 3), row(3, 2, 1)), 1 / 3)


def test_sim_hand_sphere():
    # toolbox form: weighted maps first. S constant -> [1/2,1,1/2] -> minmax [0,1,0]; D = [0,1,0]
    # -> SIM 1 ; planar: S constant -> uniform 1/3 each, D -> [0,1,0] -> 1/3
    close(M.sim(col(1, 1, 1), col(0, 1, 0), sphere=True), 1.0)
    close(M.sim(col(1, 1, 1), col(0, 1, 0)), 1 / 3)


# ---------------------------------------------------------------------------------------------
# information gain


def test_information_gain_hand_one_bit():
    # S = [1, 0] -> p = [1, 0]; baseline constant -> uniform [1/2, 1/2]; fixation on pixel 0
    # log2(eps + 1) - log2(eps + 1/2) = 1 bit
    close(M.information_gain(row(1, 0), row(1, 0), row(1, 1)), 1.0, 1e-12)


def test_information_gain_hand_two_fixations():
    # S = [0,1,3] -> minmax [0,1/3,1] -> p = [0,1/4,3/4]; B = [0,1,1] -> b = [0,1/2,1/2]
    # fixations on pixels 1, 2: (log2(1/2) + log2(3/2))/2 = (-1 + log2 1.5)/2
    close(M.information_gain(row(0, 1, 3), row(0, 1, 1), row(0, 1, 1)), (-1 + math.log2(1.5)) / 2, 1e-12)


def test_information_gain_hand_epsilon():
    # a fixation where p = 0: log2(eps) - log2(1/2 + eps) = -52 + 1 (eps = 2^-52)
    close(M.information_gain(row(0, 1), row(1, 0), row(1, 1)), -51.0, 1e-9)


def test_information_gain_hand_sphere():
    # S = [1,0,0] -> mass [1,0,0]; baseline constant -> masses [1/4,1/2,1/4]; fixation on row 0
    # sphere: log2 1 - log2 1/4 = 2 ; planar: -log2(1/3) = log2 3
    close(M.information_gain(col(1, 0, 0), col(1, 0, 0), col(1, 1, 1), sphere=True), 2.0, 1e-12)
    close(M.information_gain(col(1, 0, 0), col(1, 0, 0), col(1, 1, 1)), math.log2(3), 1e-12)


# ---------------------------------------------------------------------------------------------
# EMD (POT)

pytest.importorskip("ot")


def test_emd_hand_one_step():
    # all the mass moves one cell
    close(M.emd(row(1, 0), row(0, 1), downsize=1), 1.0, 1e-9)


def test_emd_hand_split_mass():
    # Q = [1,0,0] onto P = [0,1/2,1/2]: 1/2 * 1 + 1/2 * 2 = 3/2
    close(M.emd(row(1, 0, 0), row(0, 1, 1), downsize=1), 1.5, 1e-9)


def test_emd_hand_sphere_wraps_the_seam():
    # 1x4 equirectangular row at the equator: cells at -135, -45, 45, 135 degrees of longitude.
    # [1,0,0,0] onto [0,0,0,1]: planar 3 cells; on the sphere 90 degrees across the seam = 1 cell
    close(M.emd(row(1, 0, 0, 0), row(0, 0, 0, 1), downsize=1), 3.0, 1e-9)
    close(M.emd(row(1, 0, 0, 0), row(0, 0, 0, 1), downsize=1, sphere=True), 1.0, 1e-9)


def test_emd_of_equal_maps_is_zero_and_default_downsize():
    d = M.fixation_density(T([[40.0, 30.0], [100.0, 70.0]]), (96, 128), 6.0)
    close(M.emd(d, d), 0.0, 1e-9)
    assert float(M.emd(torch.ones(96, 128, dtype=torch.float64), d)) > 0.5


# ---------------------------------------------------------------------------------------------
# analytic cases and invariances


@pytest.fixture(scope="module")
def scene():
    g = torch.Generator().manual_seed(5)
    h, w = 48, 64
    pts = torch.rand(40, 2, generator=g, dtype=torch.float64) * T([w - 1.0, h - 1.0], dtype=torch.float64)
    fix = M.fixation_map(pts, (h, w))
    dens = M.fixation_density(pts, (h, w), 3.0)
    noise = torch.rand(h, w, generator=g, dtype=torch.float64)
    sal = dens / dens.max() + 0.3 * noise
    return sal, fix, dens, noise


@pytest.mark.parametrize("sphere", [False, True])
def test_density_as_map_gives_cc_1_sim_1_kld_0(scene, sphere):
    _, _, dens, _ = scene
    close(M.cc(dens, dens, sphere=sphere), 1.0, 1e-12)
    close(M.sim(dens, dens, sphere=sphere), 1.0, 1e-12)
    close(M.kld(dens, dens, sphere=sphere), 0.0, 1e-12)
    close(M.kld(5.0 * dens, dens, sphere=sphere), 0.0, 1e-12)  # only the normalised map counts


@pytest.mark.parametrize("sphere", [False, True])
def test_constant_map_is_chance(scene, sphere):
    _, fix, _, _ = scene
    c = torch.full(fix.shape, 0.3, dtype=torch.float64)
    other = torch.roll(fix, 7, 1)
    close(M.auc_judd(c, fix, sphere=sphere), 0.5)
    close(M.auc_borji(c, fix, sphere=sphere), 0.5)
    close(M.auc_shuffled(c, fix, other, sphere=sphere), 0.5)
    close(M.nss(c, fix, sphere=sphere), 0.0)
    close(M.cc(c, fix, sphere=sphere), 0.0)


def test_inverted_map_gives_one_minus_auc(scene):
    sal, fix, _, _ = scene
    other = (torch.rand(fix.shape, generator=torch.Generator().manual_seed(2)) < 0.1).to(torch.float64)
    # same seed -> same negatives; pairs only merge across the extreme bins, a tiny effect
    close(M.auc_borji(sal, fix) + M.auc_borji(-sal, fix), 1.0, 0.01)
    close(M.auc_shuffled(sal, fix, other) + M.auc_shuffled(-sal, fix, other), 1.0, 0.01)
    # AUC-Judd: 1 - AUC up to its O(1/N+) term (exact identity in test_auc_judd_inverted_map_identity)
    close(M.auc_judd(sal, fix) + M.auc_judd(-sal, fix), 1.0, 1.0 / float(fix.sum()))


def test_auc_judd_invariant_under_monotone_transforms(scene):
    sal, fix, _, _ = scene
    ref = M.auc_judd(sal, fix)
    for t in (torch.exp(4 * sal), sal ** 3, torch.log1p(sal), 2 * sal - 9):
        close(M.auc_judd(t, fix), ref, 1e-12)
    assert float(ref) > 0.8


def test_sampled_aucs_invariant_under_affine_maps(scene):
    sal, fix, _, noise = scene
    other = (noise > 0.85).to(torch.float64)
    for a, b in ((3.0, 1.0), (0.01, -5.0)):
        close(M.auc_borji(a * sal + b, fix), M.auc_borji(sal, fix), 1e-12)
        close(M.auc_shuffled(a * sal + b, fix, other), M.auc_shuffled(sal, fix, other), 1e-12)


def test_nss_cc_invariant_under_affine_maps(scene):
    sal, fix, dens, _ = scene
    for sphere in (False, True):
        close(M.nss(4 * sal + 2, fix, sphere=sphere), M.nss(sal, fix, sphere=sphere), 1e-10)
        close(M.cc(0.5 * sal - 3, dens, sphere=sphere), M.cc(sal, dens, sphere=sphere), 1e-12)
        close(M.cc(sal, 7 * dens + 1, sphere=sphere), M.cc(sal, dens, sphere=sphere), 1e-12)
        close(M.cc(-sal, dens, sphere=sphere), -M.cc(sal, dens, sphere=sphere), 1e-12)


def test_good_map_beats_noise(scene):
    sal, fix, dens, noise = scene
    base = torch.ones_like(dens)
    assert float(M.auc_judd(sal, fix)) > float(M.auc_judd(noise, fix)) + 0.2
    assert float(M.nss(sal, fix)) > 1.0 > float(M.nss(noise, fix))
    assert float(M.kld(sal, dens)) < float(M.kld(noise, dens))
    assert float(M.information_gain(sal, fix, base, rescale=False)) > 0.5


def test_sphere_forms_equal_planar_on_two_rows():
    # two rows sit at +-45 degrees: equal weights, so every weighted form is the planar one
    g = torch.Generator().manual_seed(9)
    s = torch.rand(2, 16, generator=g, dtype=torch.float64)
    d = torch.rand(2, 16, generator=g, dtype=torch.float64)
    f = (d > 0.7).to(torch.float64)
    for fn, second in ((M.auc_judd, f), (M.nss, f), (M.cc, d), (M.kld, d), (M.sim, d)):
        close(fn(s, second, sphere=True), fn(s, second), 1e-12)
    close(M.information_gain(s, f, d, sphere=True), M.information_gain(s, f, d), 1e-12)


def test_sphere_weights_are_cos_latitude():
    w = M.sphere_weights(4, 8)
    lat = T([67.5, 22.5, -22.5, -67.5], dtype=torch.float64)
    assert torch.allclose(w[:, 0], torch.cos(torch.deg2rad(lat)))
    assert w.shape == (4, 8) and bool((w[:, :1] == w).all())


# ---------------------------------------------------------------------------------------------
# fixations from points


def test_fixation_map_units_agree():
    size = (90, 180)  # 2 degrees per pixel
    lonlat_deg = T([[-179.0, 89.0], [1.0, -1.0], [91.0, 45.0]], dtype=torch.float64)
    px = T([[0.0, 0.0], [90.0, 45.0], [135.0, 22.0]], dtype=torch.float64)
    a = M.fixation_map(lonlat_deg, size, "lonlat_deg")
    b = M.fixation_map(torch.deg2rad(lonlat_deg), size, "lonlat")
    c = M.fixation_map(px, size, "pixels")
    norm = (px + 0.5) / T([180.0, 90.0], dtype=torch.float64)
    d = M.fixation_map(norm, size, "normalized")
    assert torch.equal(a, b) and torch.equal(a, c) and torch.equal(a, d)
    assert float(a.sum()) == 3 and a[0, 0] == 1 and a[45, 90] == 1 and a[22, 135] == 1
    # longitude wraps
    assert torch.equal(M.fixation_map(T([[181.0, 89.0]], dtype=torch.float64), size, "lonlat_deg"),
                       M.fixation_map(T([[-179.0, 89.0]], dtype=torch.float64), size, "lonlat_deg"))


def test_sphere_density_wraps_the_seam_and_is_normalised():
    d = M.fixation_density(T([[-180.0, 0.0]], dtype=torch.float64), (60, 120), 6.0, "lonlat_deg", sphere=True)
    close(d.sum(), 1.0, 1e-12)
    assert torch.allclose(d[:, 0], d[:, 0])  # finite
    # the blob is symmetric about the fixation across the seam: columns 1 and -2 lie 4.5 degrees either side of -180
    close(d[30, 1], d[30, -2], 1e-12)


# ---------------------------------------------------------------------------------------------
# contract: shapes, batching, resizing, errors


ALL_LOC = ("auc_judd", "auc_borji", "nss")
ALL_DIST = ("cc", "kld", "sim", "emd")


def test_shapes_unbatched_and_batched(scene):
    sal, fix, dens, noise = scene
    other = (noise > 0.9).to(torch.float64)
    for name in ALL_LOC:
        fn = getattr(M, name)
        assert fn(sal, fix).shape == ()
        assert fn(torch.stack([sal, noise]), torch.stack([fix, fix])).shape == (2,)
    for name in ALL_DIST:
        fn = getattr(M, name)
        assert fn(sal, dens).shape == ()
        assert fn(torch.stack([sal, noise]), torch.stack([dens, dens])).shape == (2,)
    assert M.auc_shuffled(sal, fix, other).shape == ()
    assert M.auc_shuffled(sal[None], fix[None], other[None]).shape == (1,)
    assert M.information_gain(sal, fix, noise).shape == ()
    assert M.information_gain(sal[None], fix[None], noise[None]).shape == (1,)


def test_batched_equals_one_by_one(scene):
    sal, fix, dens, noise = scene
    sb, fb, db = torch.stack([sal, noise]), torch.stack([fix, torch.flip(fix, [0])]), torch.stack([dens, dens])
    for name in ("auc_judd", "nss"):
        out = getattr(M, name)(sb, fb)
        for b in range(2):
            close(out[b], getattr(M, name)(sb[b], fb[b]), 1e-12)
    for name in ("cc", "kld", "sim"):
        out = getattr(M, name)(sb, db)
        for b in range(2):
            close(out[b], getattr(M, name)(sb[b], db[b]), 1e-12)


def test_output_dtype_follows_input(scene):
    sal, fix, _, _ = scene
    assert M.nss(sal.float(), fix).dtype == torch.float32
    assert M.nss(sal, fix).dtype == torch.float64
    assert M.auc_judd((sal * 100).to(torch.int64), fix).dtype == torch.float32


def test_other_size_is_resized_the_benchmark_way(scene):
    sal, fix, dens, _ = scene
    small = resize_to(sal[None], (24, 32))[0]
    big = resize_to(small[None], tuple(fix.shape))[0]
    for name in ("auc_judd", "nss"):
        close(getattr(M, name)(small, fix), getattr(M, name)(big, fix), 1e-12)
    for name in ("cc", "sim"):
        close(getattr(M, name)(small, dens), getattr(M, name)(big, dens), 1e-12)


def test_no_fixations_gives_nan(scene):
    sal, fix, _, _ = scene
    empty = torch.zeros_like(fix)
    for fn in (M.auc_judd, M.auc_borji, M.nss):
        assert math.isnan(float(fn(sal, empty)))
    assert math.isnan(float(M.auc_shuffled(sal, fix, empty)))


def test_errors_name_the_argument(scene):
    sal, fix, dens, _ = scene
    with pytest.raises(ValueError, match="saliency: expected a tensor of shape"):
        M.nss(sal[None, None], fix)
    with pytest.raises(TypeError, match="saliency: expected a torch.Tensor"):
        M.nss(sal.numpy(), fix)
    with pytest.raises(ValueError, match="fixations: expected the same batch layout"):
        M.auc_judd(torch.stack([sal, sal]), fix)
    with pytest.raises(ValueError, match="density: expected non-negative"):
        M.kld(sal, -dens)
    with pytest.raises(ValueError, match="saliency: expected finite"):
        M.cc(sal * float("nan"), dens)
    with pytest.raises(ValueError, match="other_fixations: expected the shape"):
        M.auc_shuffled(sal, fix, fix[:10])
    with pytest.raises(ValueError, match="splits"):
        M.auc_borji(sal, fix, splits=0)
    with pytest.raises(ValueError, match="units"):
        M.fixation_map(T([[1.0, 2.0]]), (4, 4), "degrees")


def test_resolve_metrics():
    from avsm_torch.metrics import resolve_metrics

    assert resolve_metrics("nss, cc") == ["nss", "cc"]
    assert "auc_judd" in resolve_metrics("all")
    with pytest.raises(ValueError, match="unknown metric nope"):
        resolve_metrics("nss,nope")


@pytest.mark.skipif(not torch.cuda.is_available(), reason="needs a CUDA device")
def test_cuda_matches_cpu(scene):
    sal, fix, dens, noise = scene
    other = (noise > 0.9).to(torch.float64)
    for name in ALL_LOC:
        close(getattr(M, name)(sal.cuda(), fix.cuda()), getattr(M, name)(sal, fix), 1e-9)
    for name in ("cc", "kld", "sim"):
        close(getattr(M, name)(sal.cuda(), dens.cuda()), getattr(M, name)(sal, dens), 1e-9)
    close(M.auc_shuffled(sal.cuda(), fix.cuda(), other.cuda()), M.auc_shuffled(sal, fix, other), 1e-9)
