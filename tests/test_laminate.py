"""Laminate theory (thesis Eq. 18-27) against closed forms, limits and invariants."""

import dataclasses

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from pammorph_mj.physics.skin import laminate as clpt
from pammorph_mj.physics.skin import load_laminate

E_M, NU_M = 330e3, 0.49
E_F, NU_F = 230e9, 0.2


def _lamina_q(v_f=0.5, transverse="eq19", e_f=E_F):
    return clpt.stiffness_matrix(*clpt.lamina_constants(e_f, NU_F, E_M, NU_M, v_f, transverse))


def test_single_isotropic_layer_a_and_d():
    e, nu, t = 2.7e9, 0.3, 1.3e-3
    q = clpt.isotropic_stiffness(e, nu)
    a, b, d = clpt.abd_matrices(q[None], [t])
    shape = np.array([[1, nu, 0], [nu, 1, 0], [0, 0, (1 - nu) / 2]])
    np.testing.assert_allclose(a, e * t / (1 - nu ** 2) * shape, rtol=1e-12)
    np.testing.assert_allclose(d, e * t ** 3 / (12 * (1 - nu ** 2)) * shape, rtol=1e-12)
    np.testing.assert_allclose(b, 0.0, atol=1e-9 * np.abs(a).max() * t)


def test_split_isotropic_layer_equals_whole():
    # Cutting a plate into plies must not change A, B or D.
    e, nu = 330e3, 0.49
    q = clpt.isotropic_stiffness(e, nu)
    whole = clpt.abd_matrices(q[None], [1.5e-3])
    parts = clpt.abd_matrices(np.stack([q] * 3), [0.2e-3, 0.9e-3, 0.4e-3])
    for x, y, length in zip(whole, parts, (1.0, 1.5e-3, 1.5e-3 ** 2)):
        # B of a single layer is 0: compare on the scale of A times the lever arm
        np.testing.assert_allclose(y, x, rtol=1e-12, atol=1e-12 * np.abs(whole[0]).max() * length)


@settings(max_examples=30, deadline=None)
@given(st.floats(-90, 90), st.floats(0.05, 0.8))
def test_symmetric_stack_has_no_coupling(angle_deg, v_f):
    q = _lamina_q(v_f)
    qm = clpt.isotropic_stiffness(E_M, NU_M)
    qb = clpt.transformed_stiffness(q, np.radians(angle_deg))
    a, b, d = clpt.abd_matrices(np.stack([qm, qb, qb, qm]), [0.5e-3, 0.25e-3, 0.25e-3, 0.5e-3])
    assert np.abs(b).max() <= 1e-12 * np.abs(a).max()


def test_antisymmetric_stack_couples():
    # A +theta / -theta pair about the mid-plane is not symmetric: B16, B26 != 0.
    q = _lamina_q(0.5)
    qp = clpt.transformed_stiffness(q, np.radians(30))
    qn = clpt.transformed_stiffness(q, np.radians(-30))
    _, b, _ = clpt.abd_matrices(np.stack([qp, qn]), [0.25e-3, 0.25e-3])
    assert abs(b[0, 2]) > 1e-6 * np.abs(q).max() * 0.25e-3 ** 2


def test_qbar_at_0_is_q_and_at_90_swaps_axes():
    q = _lamina_q(0.6)
    np.testing.assert_allclose(clpt.transformed_stiffness(q, 0.0), q, rtol=1e-12, atol=1e-9)
    q90 = clpt.transformed_stiffness(q, np.pi / 2)
    atol = 1e-9 * np.abs(q).max()
    assert q90[0, 0] == pytest.approx(q[1, 1], rel=1e-9)
    assert q90[1, 1] == pytest.approx(q[0, 0], rel=1e-9)
    assert q90[0, 1] == pytest.approx(q[0, 1], rel=1e-9)
    assert q90[2, 2] == pytest.approx(q[2, 2], rel=1e-9)
    np.testing.assert_allclose([q90[0, 2], q90[1, 2]], 0.0, atol=atol)


@settings(max_examples=50, deadline=None)
@given(st.floats(-180, 180), st.floats(0.05, 0.85), st.sampled_from(["eq19", "eq27"]))
def test_qbar_rotation_invariants(angle_deg, v_f, transverse):
    q = _lamina_q(v_f, transverse, e_f=50e6)  # a moderate contrast keeps round-off out of the test
    qb = clpt.transformed_stiffness(q, np.radians(angle_deg))
    scale = np.abs(q).max()
    # Q11 + Q22 + 2 Q12 = 2 (U1 + U4) and Q66 - Q12 = U5 - U4 are invariant under rotation.
    assert qb[0, 0] + qb[1, 1] + 2 * qb[0, 1] == pytest.approx(q[0, 0] + q[1, 1] + 2 * q[0, 1], abs=1e-9 * scale)
    assert qb[2, 2] - qb[0, 1] == pytest.approx(q[2, 2] - q[0, 1], abs=1e-9 * scale)
    np.testing.assert_allclose(qb, qb.T, atol=1e-9 * scale)  # stays symmetric


def test_qbar_vectorised_equals_loop():
    q = _lamina_q(0.5)
    angles = np.radians(np.linspace(-40, 70, 9))
    batch = clpt.transformed_stiffness(q, angles)
    for i, a in enumerate(angles):
        np.testing.assert_array_equal(batch[i], clpt.transformed_stiffness(q, a))


def test_micromechanics_limits():
    # No fibre: the matrix; all fibre: the fibre (Eq. 18, 19); Eq. 27 vanishes at V_f = 1.
    assert clpt.rule_of_mixtures(E_F, E_M, 0.0) == pytest.approx(E_M)
    assert clpt.rule_of_mixtures(E_F, E_M, 1.0) == pytest.approx(E_F)
    assert clpt.transverse_modulus_eq19(E_F, E_M, 0.0) == pytest.approx(E_M)
    assert clpt.transverse_modulus_eq19(E_F, E_M, 1.0) == pytest.approx(E_F)
    assert clpt.transverse_modulus_eq27(E_M, 1.0) == 0.0
    # Eq. 19 never falls below E_m when E_f > E_m; Eq. 27 is always below it.
    v = np.linspace(0.01, 0.9, 20)
    assert np.all(clpt.transverse_modulus_eq19(E_F, E_M, v) >= E_M)
    assert np.all(clpt.transverse_modulus_eq27(E_M, v) < E_M)


def test_eq27_below_and_eq19_above_matrix_at_zero_degrees():
    # The point of Fig. 54a: the coupon at 0 deg.
    coupon = load_laminate("coupon_00")
    assert coupon.response("eq27").e2_over_em < 1.0
    assert coupon.response("eq19").e2_over_em >= 1.0


def test_isotropic_stack_modulus_and_poisson():
    # A laminate of matrix only: E2 = E_m and nu21 = nu_m exactly (Eq. 25, 26 definitions).
    q = clpt.isotropic_stiffness(E_M, NU_M)
    a, _, _ = clpt.abd_matrices(np.stack([q, q]), [0.5e-3, 0.5e-3])
    assert clpt.spanwise_modulus(a, 1e-3) == pytest.approx(E_M, rel=1e-12)
    assert clpt.minor_poisson(a) == pytest.approx(NU_M, rel=1e-12)
    # the printed shortcut A22 / t is the plane-strain modulus E / (1 - nu^2)
    assert clpt.spanwise_modulus_a22(a, 1e-3) == pytest.approx(E_M / (1 - NU_M ** 2), rel=1e-12)


@pytest.mark.parametrize("angle_deg", [5.0, 10.0, 20.0, 30.0])
def test_balanced_pair_inextensible_fibre_limit(angle_deg):
    # Fibres at +/-theta that cannot stretch force eps1 cos^2 + eps2 sin^2 = 0: nu21 -> tan^2(theta).
    lam = load_laminate("coupon_00")
    plies = list(lam.plies)
    plies[1] = dataclasses.replace(plies[1], angle_deg=angle_deg)
    plies[2] = dataclasses.replace(plies[2], angle_deg=-angle_deg)
    r = dataclasses.replace(lam, plies=tuple(plies)).response("eq27")
    assert r.nu21 == pytest.approx(np.tan(np.radians(angle_deg)) ** 2, rel=1e-3)


def test_zero_degree_fibres_suppress_minor_poisson():
    # §3.2.2: 0 deg fibres nearly eliminate the minor Poisson effect (fibres along axis 1).
    for name in ("coupon_00", "fmc1", "fmc2"):
        for law in ("eq19", "eq27"):
            assert 0.0 <= load_laminate(name).response(law).nu21 < 1e-4


def test_fibre_angle_sweep_is_even():
    # Mirroring every fibre angle mirrors the laminate: E2 and nu21 are even in theta.
    lam = load_laminate("coupon_00")
    for a in (7.0, 18.0):
        p, n = lam.with_fibre_angle(a).response(), lam.with_fibre_angle(-a).response()
        assert p.e2_pa == pytest.approx(n.e2_pa, rel=1e-9)
        assert p.nu21 == pytest.approx(n.nu21, rel=1e-9)
