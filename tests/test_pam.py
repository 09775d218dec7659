"""Tests of the McKibben model and the PAM tables (thesis §2.3.1, §2.3.3)."""

import dataclasses
import math

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st
from scipy.interpolate import RegularGridInterpolator

from pammorph_mj.physics import pam

from pammorph_mj.core import units
from pammorph_mj.core.errors import ParameterError

DATA = pam.load_pam()
GEOM = DATA.geometry
TABLE = DATA.table
P_LO, P_HI = TABLE.p_range_pa
E_LO, E_HI = TABLE.eps_range
P90 = units.psig_to_pa(90.0)

pressures = st.floats(P_LO, P_HI)
strains = st.floats(E_LO, E_HI)


def test_geometry_reproduces_the_rest_shape():
    # b cos(theta0) = L0 and b sin(theta0) / (n pi) = D0 by construction of b and n
    th0 = math.radians(GEOM.braid_angle_deg)
    assert GEOM.fibre_length_m * math.cos(th0) == pytest.approx(GEOM.active_length_m, rel=1e-12)
    assert float(pam.braid_diameter(0.0, GEOM)) == pytest.approx(GEOM.braid_diameter_m, rel=1e-12)
    # at rest the braid is a cylinder of diameter D0 and length L0
    cyl = math.pi / 4 * GEOM.braid_diameter_m**2 * GEOM.active_length_m
    assert float(pam.braid_volume(0.0, GEOM)) == pytest.approx(cyl, rel=1e-12)


def test_braid_angle_read_from_the_radial_direction():
    assert GEOM.braid_angle_deg == pytest.approx(90.0 - 60.8)
    # the other reading describes an actuator that lengthens under pressure: refused by name
    with pytest.raises(ParameterError, match="braid_angle_deg"):
        pam.geometry_from_mapping(
            dict(active_length_in=5.15, braid_angle_deg=60.8, braid_angle_from="axis",
                 braid_diameter_in=0.61, bladder_od_in=0.61, bladder_wall_in=0.0625,
                 bladder_modulus_mpa=1.2))


def test_ideal_actuator_matches_chou_hannaford_closed_form():
    ideal = dataclasses.replace(GEOM, bladder_modulus_pa=0.0)
    eps = np.linspace(-0.05, 0.3, 15)
    p = units.psig_to_pa(60.0)
    theta = np.arccos(math.cos(math.radians(GEOM.braid_angle_deg)) * (1 - eps))
    d_max = GEOM.fibre_length_m / (GEOM.turns * math.pi)
    expected = math.pi / 4 * d_max**2 * (p - units.P_ATM_PA) * (3 * np.cos(theta) ** 2 - 1)
    np.testing.assert_allclose(pam.virtual_work_force(p, eps, ideal), expected, rtol=1e-12)
    # free contraction at the 54.7 deg braid angle: 1 - cos(54.7)/cos(theta0)
    fc = pam.free_contraction(p, ideal)
    assert fc == pytest.approx(1 - 1 / (math.sqrt(3) * math.cos(math.radians(GEOM.braid_angle_deg))), abs=1e-9)


def test_energy_balance_of_the_virtual_work_force():
    # integral of P_g dV = integral of F L0 deps + Delta U along a constant-pressure path
    p = units.psig_to_pa(45.0)
    eps = np.linspace(-0.05, 0.25, 20001)
    gas_work = (p - units.P_ATM_PA) * (pam.gas_volume(eps[-1], GEOM) - pam.gas_volume(eps[0], GEOM))
    f = pam.virtual_work_force(p, eps, GEOM)
    mech_work = np.trapezoid(f, eps) * GEOM.active_length_m
    d_u = pam.bladder_energy(eps[-1], GEOM) - pam.bladder_energy(eps[0], GEOM)
    assert mech_work + d_u == pytest.approx(gas_work, rel=1e-7)
    assert d_u != 0.0


def test_bladder_energy_derivative_matches_finite_differences():
    eps = np.linspace(-0.05, 0.3, 36)
    h = 1e-6
    fd = (pam.bladder_energy(eps + h, GEOM) - pam.bladder_energy(eps - h, GEOM)) / (2 * h)
    np.testing.assert_allclose(pam.bladder_energy_deps(eps, GEOM), fd, rtol=1e-5, atol=1e-8)
    # rest is the strain-energy minimum
    assert float(pam.bladder_energy(0.0, GEOM)) == pytest.approx(0.0, abs=1e-15)
    assert np.all(pam.bladder_energy(eps[eps != 0], GEOM) > 0)


def test_zero_force_at_free_contraction_and_pull_below_it():
    for psig in (10.0, 30.0, 90.0):
        p = units.psig_to_pa(psig)
        fc = pam.free_contraction(p, GEOM)
        assert float(pam.mckibben_force(p, fc, GEOM)) == pytest.approx(0.0, abs=1e-6)
        assert float(pam.mckibben_force(p, fc - 1e-3, GEOM)) > 0.0
        assert float(pam.mckibben_force(p, fc + 1e-3, GEOM)) == 0.0
    # the elastic bladder loses contraction, more at low pressure (load lines of Fig. 3)
    fc10, fc90 = (pam.free_contraction(units.psig_to_pa(s), GEOM) for s in (10.0, 90.0))
    assert fc10 < fc90 < GEOM.ideal_free_contraction


def test_table_is_zero_beyond_free_contraction_inside_the_grid():
    p = units.psig_to_pa(10.0)  # a grid row
    fc = pam.free_contraction(p, GEOM)
    assert fc < E_HI
    eps = TABLE.eps[TABLE.eps > fc + TABLE.eps[1] - TABLE.eps[0]]
    assert eps.size > 0
    np.testing.assert_array_equal(TABLE.force(p, eps), 0.0)


def test_table_reproduces_model_at_grid_points():
    pp, ee = np.meshgrid(TABLE.p_pa, TABLE.eps, indexing="ij")
    np.testing.assert_allclose(TABLE.force(pp, ee), pam.mckibben_force(pp, ee, GEOM), rtol=1e-12, atol=1e-9)
    np.testing.assert_allclose(TABLE.volume(pp, ee), pam.gas_volume(ee, GEOM), rtol=1e-12)
    np.testing.assert_allclose(TABLE.dvolume_deps(pp, ee), pam.gas_volume_deps(ee, GEOM), rtol=1e-12)


def test_table_interpolation_error_between_nodes_is_small():
    rng = np.random.default_rng(1)
    p = rng.uniform(P_LO, P_HI, 4000)
    e = rng.uniform(E_LO, E_HI, 4000)
    err = np.abs(TABLE.force(p, e) - pam.mckibben_force(p, e, GEOM))
    i = np.searchsorted(TABLE.p_pa, p) - 1
    j = np.searchsorted(TABLE.eps, e) - 1
    smooth = np.ones(p.shape, bool)  # cells whose four corners all pull: no pull-only kink
    for a in (0, 1):
        for b in (0, 1):
            smooth &= pam.virtual_work_force(TABLE.p_pa[i + a], TABLE.eps[j + b], GEOM) > 0
    # smooth cells: error ~ h^2 |f''| / 8, tiny; cells cut by the zero-pull kink: at most a
    # quarter of the jump in slope dF/dP (~ pi D_max^2/4 (3cos^2 - 1)) times the cell height
    assert err[smooth].max() < 1e-3 * TABLE.max_force_n
    slope = math.pi / 4 * GEOM.max_diameter_m**2 * 2.0
    assert err.max() < 0.25 * slope * (TABLE.p_pa[1] - TABLE.p_pa[0])
    assert smooth.mean() > 0.5


@settings(max_examples=300, deadline=None)
@given(pressures, strains)
def test_force_is_non_negative_and_rises_with_pressure(p, e):
    f = float(TABLE.force(p, e))
    assert f >= 0.0
    assert float(TABLE.force(min(p + 1e4, P_HI), e)) >= f
    assert float(pam.mckibben_force(p, e, GEOM)) >= 0.0


@settings(max_examples=300, deadline=None)
@given(pressures, strains)
def test_scalar_lookup_equals_vectorised_path(p, e):
    f, v, dv = TABLE.lookup(p, e)
    assert f == pytest.approx(float(TABLE.force(p, e)), rel=1e-12, abs=1e-9)
    assert v == pytest.approx(float(TABLE.volume(p, e)), rel=1e-12)
    assert dv == pytest.approx(float(TABLE.dvolume_deps(p, e)), rel=1e-12)


def test_agrees_with_scipy_regular_grid_interpolator_on_a_non_uniform_grid():
    p = units.psig_to_pa(np.array([-5.0, 0.0, 3.0, 10.0, 30.0, 31.0, 60.0, 95.0]))
    e = np.array([-0.05, -0.01, 0.0, 0.013, 0.05, 0.1, 0.2])
    t = pam.PamTable.from_model(GEOM, p, e)
    assert not t._uniform
    rng = np.random.default_rng(2)
    q = np.column_stack([rng.uniform(p[0], p[-1], 500), rng.uniform(e[0], e[-1], 500)])
    ref = RegularGridInterpolator((p, e), t.force_n)(q)
    np.testing.assert_allclose(t.force(q[:, 0], q[:, 1]), ref, rtol=1e-12, atol=1e-9)
    np.testing.assert_allclose([t.lookup(a, b)[0] for a, b in q], ref, rtol=1e-12, atol=1e-9)


def test_batch_shapes_broadcast():
    p = np.full((3, 4), P90)
    e = np.linspace(0.0, 0.1, 4)
    assert TABLE.force(p, e).shape == (3, 4)
    assert TABLE.volume(P90, e[None, :, None]).shape == (1, 4, 1)
    assert np.ndim(TABLE.force(P90, 0.03)) == 0


@pytest.mark.parametrize("p, e, name", [(P_HI + 1.0, 0.0, "p_pa"), (P_LO - 1.0, 0.0, "p_pa"),
                                        (P90, E_HI + 1e-6, "eps"), (P90, E_LO - 1e-6, "eps"),
                                        (P90, math.nan, "eps")])
def test_out_of_range_is_refused_by_name(p, e, name):
    for call in (TABLE.force, TABLE.volume, TABLE.dvolume_deps, TABLE.lookup):
        with pytest.raises(ParameterError, match=rf"{name}=.*outside the table range \["):
            call(p, e)
    with pytest.raises(ParameterError, match=name):
        TABLE.force(np.array([P90, p]), np.array([0.0, e]))


def test_volume_matches_braid_geometry_closed_form():
    eps = np.linspace(E_LO, E_HI, 11)
    th = np.arccos(math.cos(math.radians(GEOM.braid_angle_deg)) * (1 - eps))
    b, n = GEOM.fibre_length_m, GEOM.turns
    od, wall = GEOM.bladder_od_m, GEOM.bladder_wall_m
    rubber = math.pi / 4 * (od**2 - (od - 2 * wall) ** 2) * GEOM.active_length_m
    expected = b**3 * np.sin(th) ** 2 * np.cos(th) / (4 * math.pi * n**2) - rubber
    np.testing.assert_allclose(TABLE.volume(P90, eps), expected, rtol=1e-12)
    # stiff braid: no pressure dependence in the generated table
    np.testing.assert_array_equal(TABLE.volume(P_LO, eps), TABLE.volume(P_HI, eps))


def test_dvolume_deps_matches_finite_differences_of_volume():
    eps = np.linspace(E_LO + 0.01, E_HI - 0.01, 40)
    h = 1e-6
    fd = (pam.gas_volume(eps + h, GEOM) - pam.gas_volume(eps - h, GEOM)) / (2 * h)
    np.testing.assert_allclose(pam.gas_volume_deps(eps, GEOM), fd, rtol=1e-6)
    # the table's dV/deps against differences of the table's own volume over one cell
    de = TABLE.eps[1] - TABLE.eps[0]
    mid = 0.5 * (TABLE.eps[:-1] + TABLE.eps[1:])
    fd_table = np.diff(TABLE.volume(P90, TABLE.eps)) / de
    np.testing.assert_allclose(TABLE.dvolume_deps(P90, mid), fd_table, rtol=1e-3)


def test_csv_round_trip(tmp_path):
    fcsv, vcsv = tmp_path / "f.csv", tmp_path / "v.csv"
    TABLE.to_csv(fcsv, vcsv)
    back = pam.PamTable.from_csv(fcsv, vcsv)
    np.testing.assert_array_equal(back.p_pa, TABLE.p_pa)
    np.testing.assert_array_equal(back.eps, TABLE.eps)
    np.testing.assert_array_equal(back.force_n, TABLE.force_n)
    np.testing.assert_array_equal(back.volume_m3, TABLE.volume_m3)
    # dV/deps of a loaded table comes from second-order differences of V
    np.testing.assert_allclose(back.dvolume_deps_m3, TABLE.dvolume_deps_m3, rtol=1e-4)


def test_csv_in_gauge_psi_and_bad_files(tmp_path):
    path = tmp_path / "f.csv"
    path.write_text("p_gauge_psi,0.0,0.1\n0,0,0\n90,600,300\n")
    p, e, v = pam.read_grid_csv(path)
    np.testing.assert_allclose(p, [units.P_ATM_PA, units.psig_to_pa(90.0)])
    np.testing.assert_array_equal(e, [0.0, 0.1])
    path.write_text("p_psi,0.0,0.1\n0,0,0\n90,600,300\n")
    with pytest.raises(ParameterError, match="pressure label"):
        pam.read_grid_csv(path)
    with pytest.raises(ParameterError, match="force_n must be >= 0"):
        pam.PamTable([1e5, 2e5], [0.0, 0.1], [[0.0, -1.0], [1.0, 0.0]], [[1.0, 1.0], [1.0, 1.0]])
    with pytest.raises(ParameterError, match="eps must be finite and strictly increasing"):
        pam.PamTable([1e5, 2e5], [0.1, 0.0], [[0.0, 1.0], [1.0, 0.0]], [[1.0, 1.0], [1.0, 1.0]])


def test_blocked_force_and_free_contraction_at_90_psig_are_physical():
    # a thin-walled ideal muscle bounds the pull from above; the 5/8 in SPTA PAM must still
    # pull hundreds of newtons at 90 psig (its load cell is rated 1000 lbf)
    blocked = float(TABLE.force(P90, 0.0))
    ideal = math.pi / 4 * GEOM.max_diameter_m**2 * (P90 - units.P_ATM_PA) * (
        3 * math.cos(math.radians(GEOM.braid_angle_deg)) ** 2 - 1)
    assert blocked == pytest.approx(ideal, rel=1e-9)  # no elastic force at the rest shape
    assert 0.2 < pam.free_contraction(P90, GEOM) < GEOM.ideal_free_contraction
