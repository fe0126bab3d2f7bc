"""Ergun (Eq. 41), bed weight (Eq. 40), steady window, voidage and Umf: pure functions,
values worked by hand with the paper's parameters (Table 3)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from dpmval.metrics import ergun as em

D, MU, RHO_F, RHO_P, G = 2.5e-3, 1.2e-5, 1.2, 2526.0, 9.81


def test_ergun_by_hand_at_paper_umf():
    # eps = 0.4 (voidage), U = 1.25 m/s:
    # viscous  150 * 0.36/0.064 * 1.2e-5 * 1.25 / 6.25e-6 = 843.75 * 2.4 = 2025 Pa/m
    # inertial 1.75 * 0.6/0.064 * 1.2 * 1.5625 / 2.5e-3 = 16.40625 * 750 = 12304.6875 Pa/m
    assert em.ergun_dp_per_height(1.25, 0.4, D, MU, RHO_F) == pytest.approx(14329.6875,
                                                                           rel=1e-12)
    assert em.ergun_dp(1.25, 0.4, 0.15, D, MU, RHO_F) == pytest.approx(2149.453125,
                                                                      rel=1e-12)
    # linear regime dominates at tiny U; zero at rest; odd in U
    assert em.ergun_dp_per_height(0.0, 0.4, D, MU, RHO_F) == 0.0
    u = np.array([-0.5, 0.5])
    v = em.ergun_dp_per_height(u, 0.4, D, MU, RHO_F)
    assert v[0] == pytest.approx(-v[1])


def test_ergun_takes_voidage_not_solids_fraction():
    # the paper's 0.31331 read as voidage gives a 20x larger drop than as solids fraction
    as_void = em.ergun_dp_per_height(1.0, 0.31331, D, MU, RHO_F)
    as_solid = em.ergun_dp_per_height(1.0, 1 - 0.31331, D, MU, RHO_F)
    assert as_void / as_solid > 20
    with pytest.raises(ValueError):
        em.ergun_dp_per_height(1.0, 1.2, D, MU, RHO_F)


def test_bed_weight_by_hand():
    # 0.15 m * (1 - 0.4) * (2526 - 1.2) * 9.81 = 0.09 * 24768.288 = 2229.14592 Pa
    assert em.bed_weight_dp(0.15, 0.4, RHO_P, RHO_F, G) == pytest.approx(2229.14592,
                                                                         rel=1e-12)
    assert em.bed_weight_dp(0.15, 0.4, RHO_P, RHO_F, G, buoyancy=False) == pytest.approx(
        0.09 * 2526 * 9.81, rel=1e-12)
    # the paper's bed: 24750 spheres in 0.15 x 0.015 m: N Vp / A = 0.0899935 m of solids
    w = em.bed_weight_dp_from_particles(24750, D, 0.15 * 0.015, RHO_P, RHO_F, G)
    assert w == pytest.approx(24750 * math.pi * D**3 / 6 / 2.25e-3 * 2524.8 * 9.81,
                              rel=1e-12)
    assert w == pytest.approx(2229.0, abs=0.5)


def test_umf_where_ergun_meets_weight():
    # 7875 U^2 + 1620 U = 0.6 * 2524.8 * 9.81 = 14860.9728 -> U = 1.2747086 m/s
    u = em.umf_ergun(0.4, D, MU, RHO_F, RHO_P, G)
    assert u == pytest.approx((-1620 + math.sqrt(1620**2 + 4 * 7875 * 14860.9728)) / 15750,
                              rel=1e-12)
    assert u == pytest.approx(1.2747086, rel=1e-7)
    assert em.ergun_dp_per_height(u, 0.4, D, MU, RHO_F) == pytest.approx(
        em.bed_weight_dp(1.0, 0.4, RHO_P, RHO_F, G), rel=1e-12)


def test_gas_head():
    assert em.gas_head(1.2, 0.45, 9.81) == pytest.approx(5.2974)


def test_packed_bed_voidage_of_a_simple_cubic_lattice():
    # simple cubic lattice of touching spheres: solids pi/6 = 0.5236 in any slab that is
    # a whole number of layers thick
    d = 1e-3
    n = 10
    g = (np.arange(n) + 0.5) * d
    z, y, x = np.meshgrid(np.arange(20) * d + d / 2, g, g, indexing="ij")
    pts = np.column_stack([x.ravel(), y.ravel(), z.ravel()])
    pb = em.packed_bed(pts, d, (n * d) ** 2)
    assert pb.voidage == pytest.approx(1 - math.pi / 6, abs=1e-9)
    assert pb.height * (1 - pb.voidage) == pytest.approx(pb.solids_per_area)
    assert pb.solids_per_area == pytest.approx(len(pts) * math.pi * d**3 / 6 / (n * d) ** 2)


def test_steady_mean_drops_the_transient():
    rng = np.random.default_rng(1)
    t = np.arange(2000) * 1e-3
    x = 100 + 50 * np.exp(-t / 0.05) + rng.normal(0, 1, t.size)
    sm = em.steady_mean(t, x)
    assert sm.start > 0.1  # the 5-tau transient is gone
    assert sm.mean == pytest.approx(100, abs=0.3)
    assert sm.std == pytest.approx(1, rel=0.15)
    assert sm.end == pytest.approx(t[-1])
    assert "MSER" in sm.method
    sm2 = em.steady_mean(t, x, min_start=1.5)
    assert sm2.start >= 1.5


def test_umf_from_points():
    u = np.array([0.1, 0.2, 0.4, 0.6, 2.0])
    dp = 30 * u + 100 * u**2
    packed = [True, True, True, True, False]
    umf = em.umf_from_points(u, dp, packed, plateau=250.0)
    assert 30 * umf + 100 * umf**2 == pytest.approx(250.0)
    assert math.isnan(em.umf_from_points(u, dp, [True] + [False] * 4, 250.0))


def test_dpmfoam_drag_law_is_ergun_below_08_and_wen_yu_above():
    # below alpha = 0.8 ErgunWenYuDrag summed over a uniform bed is Eq. 41 exactly
    for a in (0.3, 0.45, 0.79):
        assert em.ergun_wenyu_dp_per_height(0.7, a, D, MU, RHO_F) == pytest.approx(
            em.ergun_dp_per_height(0.7, a, D, MU, RHO_F), rel=1e-12)
    # above: Wen & Yu, (1-a) 0.75 CdRe(Re_s) mu a^-2.65 / (a d^2) * U/a, by hand at a = 0.9
    u, a = 0.7, 0.9
    re_s = RHO_F * u * D / MU                      # 175
    cdre = 24 * (1 + 0.15 * re_s**0.687)
    want = (1 - a) * 0.75 * cdre * MU * a**-2.65 / (a * D * D) * u / a
    assert em.ergun_wenyu_dp_per_height(u, a, D, MU, RHO_F) == pytest.approx(want, rel=1e-12)


def test_cell_alpha_puts_each_volume_in_its_centres_cell():
    box = ((0.0, 0.0, 0.0), (0.01, 0.02, 0.03))
    x = np.array([[0.002, 0.003, 0.001], [0.002, 0.004, 0.002], [0.009, 0.019, 0.029]])
    a = em.cell_alpha(x, D, *box, (1, 2, 3))       # cells of 10 x 10 x 10 mm
    vp = em.sphere_volume(D) / 1e-6
    assert a.shape == (3, 2, 1)
    assert a[0, 0, 0] == pytest.approx(1 - 2 * vp)
    assert a[2, 1, 0] == pytest.approx(1 - vp)
    assert np.count_nonzero(a < 1) == 2
    # the solids inventory is exact whatever the mesh
    assert ((1 - a).sum() * 1e-6) == pytest.approx(3 * em.sphere_volume(D))


def test_cell_voidage_and_layer_sum():
    # three layers of dz = 5 mm: alpha 0.3, 0.4, then empty; slab covers the first two
    alpha = np.array([0.3, 0.4, 1.0])[:, None, None] * np.ones((3, 2, 2))
    cv = em.cell_voidage(alpha, 0.005, solids_per_area=0.0065, slab_low=0.0,
                         slab_high=0.010)
    assert cv.alpha_mean == pytest.approx(0.35)
    assert cv.height_mean == pytest.approx(0.0065 / 0.65)
    assert cv.alpha_layers == pytest.approx((0.3, 0.4))
    want = 0.005 * (em.ergun_dp_per_height(0.5, 0.3, D, MU, RHO_F)
                    + em.ergun_dp_per_height(0.5, 0.4, D, MU, RHO_F))
    assert em.ergun_layers_dp(0.5, cv.alpha_layers, 0.005, D, MU, RHO_F) == pytest.approx(want)
    # Ergun is convex in alpha: the layer sum exceeds Eq. 41 at the mean over the same height
    assert want > em.ergun_dp(0.5, 0.35, 0.010, D, MU, RHO_F)
