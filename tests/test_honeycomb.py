"""Zero-Poisson honeycomb (thesis Eq. 28-32): scaling laws, derivation, geometric validity."""

import dataclasses
import math

import numpy as np
import pytest

from pammorph_mj.core.errors import ParameterError
from pammorph_mj.physics.skin import honeycomb as hcm
from pammorph_mj.physics.skin import load_honeycomb


def _cell(**kw):
    base = dict(name="test", angle_deg=20.0, member_thickness_m=1e-3, cell_height_m=12.7e-3,
                cell_width_m=40e-3, depth_m=6e-3, modulus_pa=2.7e9, poisson=0.3)
    base.update(kw)
    return hcm.HoneycombCell(**base)


def test_e1_scales_with_cube_of_t_over_l():
    t = np.geomspace(0.2e-3, 2e-3, 7)
    ratio = hcm.e1_over_e0(t, 25e-3, 30e-3, math.radians(14))
    slope = np.polyfit(np.log(t / 25e-3), np.log(ratio), 1)[0]
    assert slope == pytest.approx(3.0, abs=1e-9)


def test_eq32_matches_eq28_to_31():
    # Build E1 step by step: a force F bends a leg (Eq. 28), the cell stress (Eq. 29) over the
    # cell strain (Eq. 30) is E1 (Eq. 31); with h = 2 l sin(theta) it must equal Eq. 32.
    cell = load_honeycomb("vb14")
    theta, t, l, c, b, h = (cell.angle_rad, cell.member_thickness_m, cell.leg_length_m,
                            cell.cell_width_m, cell.depth_m, cell.cell_height_m)
    e0, force = cell.modulus_pa, 0.37
    inertia = b * t ** 3 / 12
    delta = force * math.cos(theta) * l ** 3 / (12 * e0 * inertia)
    sigma = force / (c * b)
    eps = delta * math.cos(theta) / (h / 2)
    assert sigma / eps / e0 == pytest.approx(cell.e1_over_e0(), rel=1e-12)


def test_fixed_height_sweep_rises_with_angle():
    # Fig. 62: at fixed t, h, c smaller angles give a lower modulus, as 4 t^3 sin^3 / (c h^2 cos^2).
    angles = np.radians(np.linspace(14, 60, 40))
    r = hcm.e1_over_e0_fixed_height(1e-3, 12.7e-3, 30e-3, angles)
    assert np.all(np.diff(r) > 0)
    closed = 4 * 1e-9 * np.sin(angles) ** 3 / (30e-3 * 12.7e-3 ** 2 * np.cos(angles) ** 2)
    np.testing.assert_allclose(r, closed, rtol=1e-12)


def test_axial_correction_limits():
    assert hcm.axial_correction(1e-9, 1.0, math.radians(30)) == pytest.approx(1.0, abs=1e-15)
    f = hcm.axial_correction(1e-3, 10e-3, np.radians([10, 30, 60]))
    assert np.all(f < 1) and np.all(np.diff(f) < 0)
    assert f[1] == pytest.approx(1 / (1 + 0.01 * math.tan(math.radians(30)) ** 2))


def test_local_bending_strain_closed_form_and_ratio():
    cell = load_honeycomb("vb14")
    eps = np.array([-0.3, 0.1, 0.3])
    bend = hcm.local_bending_strain(eps, cell.member_thickness_m, cell.leg_length_m,
                                    cell.cell_height_m, cell.angle_rad)
    expected = 3 * cell.member_thickness_m / cell.leg_length_m * math.tan(cell.angle_rad) * eps
    np.testing.assert_allclose(bend, expected, rtol=1e-12)
    # §3.5: local strain an order of magnitude below the global strain.
    assert np.all(np.abs(cell.local_strain(eps)) < 0.1 * np.abs(eps))
    # axial part is an addition of the same sign and much smaller than bending for a slender leg
    assert np.all(np.sign(cell.local_strain(eps)) == np.sign(eps))
    assert np.all(np.abs(cell.local_strain(eps) - bend) < 0.05 * np.abs(bend))


def test_members_that_do_not_connect_are_refused():
    good = _cell()
    _cell(member_length_m=good.leg_length_m)  # the consistent length is accepted
    with pytest.raises(ParameterError, match="do not connect"):
        _cell(member_length_m=1.2 * good.leg_length_m)


def test_intersecting_members_are_refused_at_the_closed_form_limit():
    t, h, c = 1e-3, 12.7e-3, 30e-3
    theta_min = math.degrees(hcm.min_valid_angle(t, h, c))
    # the boundary satisfies (h/2) cot + t / sin = c
    th = math.radians(theta_min)
    assert (h / 2) / math.tan(th) + t / math.sin(th) == pytest.approx(c, rel=1e-12)
    _cell(angle_deg=theta_min + 0.01, cell_width_m=c)
    with pytest.raises(ParameterError, match="intersect.*cell_width"):
        _cell(angle_deg=theta_min - 0.01, cell_width_m=c)


def test_overlapping_legs_and_stubby_legs_are_refused():
    with pytest.raises(ParameterError, match="overlap"):
        _cell(angle_deg=70.0, member_thickness_m=3e-3, cell_height_m=5e-3)
    with pytest.raises(ParameterError, match="slender"):
        _cell(angle_deg=60.0, member_thickness_m=2e-3, cell_height_m=12.7e-3)


def test_out_of_range_fields_name_themselves():
    with pytest.raises(ParameterError, match="angle_deg.*allowed range"):
        _cell(angle_deg=0.0)
    with pytest.raises(ParameterError, match="rest_fraction"):
        _cell(rest_fraction=1.5)


def test_thesis_cell_is_valid_and_14_deg_is_near_its_limit():
    cell = load_honeycomb("vb14")
    assert cell.angle_deg == 14.0
    theta_min = math.degrees(hcm.min_valid_angle(cell.member_thickness_m, cell.cell_height_m, cell.cell_width_m))
    assert 13.0 < theta_min < 14.0
    with pytest.raises(ParameterError):
        cell.with_angle(theta_min - 0.5)
    assert dataclasses.replace(cell).e1_over_e0() == cell.e1_over_e0()
