"""The air loads on a wingtip cell (aero-loads) and roll control by the two wingtip cells
(roll-control).

Physics checked: the roll table equals the lifting line it interpolates and is antisymmetric in
the differential extension; the 1-DOF roll step is the exact exponential of I p' = q S b Cl; the
field's point values are its triangle law's, its quadrature is exact on the chordwise shapes and
integrates to the lifting line's lift; the projection onto the converged skin's spanwise-uniform
chordwise modes is exact for a field already of that form and keeps the net force; the load the
skin carries integrates to the lifting line's lift on its span; a uniform per-triangle field is
the scalar uniform load bit for bit (fd skin); the quick runs: loads and deflection
grow with the condition's lift, all far below 200 psf, the roll moment tracks its command below
the bandwidth, rise time and air use > 0, and the lines conserve their air.
"""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from pammorph_mj import cli
from pammorph_mj.core import units
from pammorph_mj.experiments import aero_loads
from pammorph_mj.physics.aero import UavWing, UniformPressure, load_params
from pammorph_mj.physics.aero.loads import CellPressureField, SkinPlacement, chord_quadrature
from pammorph_mj.physics.aero.roll import RollTable, roll_mode_time_constant_s, roll_rate_step, steady_roll_rate_rad_s
from pammorph_mj.sim.cell import CellSimulation


@pytest.fixture(scope="module")
def wing():
    return UavWing(load_params())


@pytest.fixture(scope="module")
def table(wing):
    return RollTable.build(wing, wing.params.cruise.flight, n_grid=6)


def test_roll_table_is_the_lifting_line_at_grid_points_and_close_between(wing, table):
    fl = wing.params.cruise.flight
    a = table.alpha_deg
    for el, er in ((0.2, 0.8), (0.4, 0.6), (0.0, 1.0)):
        direct = wing.solve(fl, a, el, er, drag=False).roll_moment_coefficient
        assert table.roll_moment_coefficient(el, er) == pytest.approx(direct, rel=1e-9, abs=1e-12)
    # between grid points (0.2 spacing) bilinear interpolation of a near-linear function
    for el, er in ((0.3, 0.7), (0.55, 0.15)):
        direct = wing.solve(fl, a, el, er, drag=False).roll_moment_coefficient
        assert table.roll_moment_coefficient(el, er) == pytest.approx(direct, rel=2e-2)
    # roll damping: the table's Cl_p at p is the lifting line with the roll-rate twist
    p = 0.5
    direct = wing.solve(fl, a, 0.4, 0.6, drag=False, roll_rate_hat=float(table.roll_rate_hat(p))).roll_moment_coefficient
    assert table.roll_moment_coefficient(0.4, 0.6, p) == pytest.approx(direct, rel=1e-9)


def test_roll_moment_antisymmetric_in_differential_extension(table):
    s = np.linspace(0.1, 0.9, 7)
    d = np.linspace(-0.4, 0.4, 9)
    for m in s[2:5]:
        cl_pos = table.roll_moment_coefficient(m - d / 2, m + d / 2)
        cl_neg = table.roll_moment_coefficient(m + d / 2, m - d / 2)
        np.testing.assert_allclose(cl_pos, -cl_neg, atol=1e-12)
    assert table.roll_moment_coefficient(0.5, 0.5) == pytest.approx(0.0, abs=1e-12)
    # the longer right wing lifts more: right wing up, Cl < 0; the lift on each tip's cell follows
    assert table.differential_slope() < 0
    ll, lr = table.cell_lift_n(0.2, 0.8)
    assert lr > ll > 0


def test_roll_rate_step_is_the_exact_exponential(table):
    inertia = 0.72
    p_ss = steady_roll_rate_rad_s(table, 0.3, 0.7)
    cl0, clp = table.coefficients(0.3, 0.7)
    # tau = -I / (q S b Cl_p b / 2V) of this strain pair (the symmetric wing's is within 1 %)
    tau = -inertia / float(table.roll_moment_n_m(clp) * table.reference_span_m / (2 * table.airspeed_m_s))
    assert tau == pytest.approx(roll_mode_time_constant_s(table, inertia), rel=0.01)
    p = np.zeros(1)
    dt = 1e-3
    for _ in range(100):
        p = roll_rate_step(p, cl0, clp, dt, table, inertia)
    assert p[0] == pytest.approx(p_ss * (1.0 - math.exp(-0.1 / tau)), rel=1e-9)
    # one big step equals many small ones (exact, not an integrator)
    assert roll_rate_step(np.zeros(1), cl0, clp, 0.1, table, inertia)[0] == pytest.approx(p[0], rel=1e-12)
    assert 0.01 < tau < 0.5 and p_ss < 0   # the longer right wing rises


def test_uniform_per_triangle_field_is_the_scalar_uniform_load_exactly():
    supply = units.kpa_gauge_to_pa(620.0)
    a = CellSimulation(skin="fd", skin_pressure_pa=9580.0)
    b = CellSimulation(skin="fd", skin_pressure_pa=0.0)
    b.set_skin_pressure(UniformPressure(9580.0).triangle_pressure_pa(b.data.flexvert_xpos, b.skin_forces.triangles))
    ra = a.hold_at_supply(supply)
    rb = b.hold_at_supply(supply)
    assert ra == rb
    assert np.array_equal(a.data.qpos, b.data.qpos)


def test_point_field_is_the_triangle_law_and_integrates_to_the_cell_lift(wing):
    fl = wing.params.cruise.flight
    field = CellPressureField(wing, fl, alpha_deg=4.0)
    c = wing.chord_m
    pl = SkinPlacement(leading_edge_x_m=-0.5 * c, inboard_edge_y_m=0.0)
    # a thin triangle's exact chordwise average tends to the point value at its centroid
    x = np.array([[-0.1, 0.02, 0.0], [-0.1 + 1e-6, 0.02, 0.0], [-0.1, 0.02 + 1e-6, 0.0]])
    tri = field.triangle_pressure_pa(x, np.array([[0, 1, 2]]), 0.3, 0.3, pl)[0]
    pt = field.point_pressure_pa(x.mean(axis=0, keepdims=True), 0.3, 0.3, pl)[0]
    assert pt == pytest.approx(tri, rel=1e-5)
    # over the whole cell (its span at strain 0.3): the chord quadrature and a Gauss span rule give
    # the lifting line's lift on the cell
    cp = wing.params.cell
    length = cp.span_rest_m + cp.active_rest_m * 0.3
    u, wu = chord_quadrature(2)
    g, wg = np.polynomial.legendre.leggauss(24)
    y = 0.5 * length * (g + 1.0)
    pts = np.array([[-0.5 * c + c * ui, yj, 0.0] for yj in y for ui in u])
    p = field.point_pressure_pa(pts, 0.3, 0.3, pl).reshape(len(y), len(u))
    force = -float((0.5 * wg) @ p @ wu) * c * length
    assert force == pytest.approx(field.cell_lift_n(0.3, 0.3, pl), rel=1e-9)


def test_chord_quadrature_is_exact_on_the_chordwise_shapes(wing):
    sec = wing.linear_section(wing.params.cruise.flight)
    for npp, degree in ((2, 2), (3, 4)):
        u, w = chord_quadrature(npp)
        assert w.sum() == pytest.approx(1.0, rel=1e-14)
        ref_u = np.linspace(0.0, 1.0, 400001)
        for k in range(degree + 1):
            exact = np.trapezoid(sec.additional(ref_u) * ref_u**k, ref_u)    # 2nd order, h = 2.5e-6
            assert float(w @ (sec.additional(u) * u**k)) == pytest.approx(exact, rel=1e-8, abs=1e-10)
    # a part of the chord (a skin narrower than the wing's chord)
    u, w = chord_quadrature(3, 0.7)
    assert u.max() < 0.7 and w.sum() == pytest.approx(0.7, rel=1e-14)
    # with element edges as breaks every element's share of the rule is its own, exact
    edges = np.linspace(0.0, 1.0, 9)
    u, w = chord_quadrature(3, breaks=edges)
    for lo, hi in zip(edges[:-1], edges[1:]):
        inside = (u > lo) & (u < hi)
        assert float(w[inside].sum()) == pytest.approx(hi - lo, rel=1e-13)
        ref = ref_u[(ref_u >= lo - 1e-12) & (ref_u <= hi + 1e-12)]
        exact = np.trapezoid(sec.additional(ref), ref)
        assert float(w[inside] @ sec.additional(u[inside])) == pytest.approx(exact, rel=1e-8, abs=1e-10)


def test_span_uniform_projection_is_exact_for_a_uniform_quadratic_field():
    u, wu = chord_quadrature(3)
    g, wg = np.polynomial.legendre.leggauss(16)
    wy = 0.5 * wg
    modes = np.array([120.0, -45.0, 30.0])
    f = np.polynomial.legendre.legval(2.0 * u - 1.0, modes)
    proj = aero_loads.project_span_uniform(np.tile(f, (16, 1)), u, wu, wy, 3)
    np.testing.assert_allclose(proj.modes, modes, rtol=1e-13, atol=1e-11)
    assert proj.spanwise_variation < 1e-13 and proj.spanwise_lift_variation < 1e-13
    assert proj.chordwise_residual < 1e-13 and proj.mean_pa == pytest.approx(120.0, rel=1e-14)
    # a cubic: P_3 is dropped, exactly what the residual says
    f3 = f + 10.0 * np.polynomial.legendre.legval(2.0 * u - 1.0, [0, 0, 0, 1.0])
    proj3 = aero_loads.project_span_uniform(np.tile(f3, (16, 1)), u, wu, wy, 3)
    np.testing.assert_allclose(proj3.modes, modes, rtol=1e-12, atol=1e-10)
    rms_p3 = 10.0 / math.sqrt(7.0)                     # ||P_3|| over [0, 1] in the mean: 1 / sqrt(2 k + 1)
    rms_f3 = math.sqrt(float(wu @ f3**2))
    # (the squares are of degree 6, one beyond the 3-point panels' exactness: 5e-10 here)
    assert proj3.chordwise_residual == pytest.approx(rms_p3 / rms_f3, rel=1e-8)
    # a spanwise-varying field: its spanwise mean, net force kept, the variation measured
    eta = 0.5 * (g + 1.0)
    lin = np.outer(1.0 + 0.4 * (eta - 0.5), f)
    projl = aero_loads.project_span_uniform(lin, u, wu, wy, 3)
    np.testing.assert_allclose(projl.modes, modes, rtol=1e-12, atol=1e-10)
    assert projl.spanwise_lift_variation == pytest.approx(0.4 * (eta.max() - 0.5), rel=1e-10)


def test_aero_loads_scene_frame_exaggerates_the_fe_deflection():
    sim = CellSimulation(skin_pressure_pa=9580.0)
    sim.hold_at_supply(units.kpa_gauge_to_pa(620.0))
    v1, _ = aero_loads._scene_frame(sim, 0.0, 1.0).meshes["skin/fmc"]
    v10, tri = aero_loads._scene_frame(sim, 0.0, 10.0).meshes["skin/fmc"]
    z_flat = float(v1[:, 2].max())             # the bonded rib lines stay at the flat skin's height
    np.testing.assert_allclose(z_flat - v10[:, 2], 10.0 * (z_flat - v1[:, 2]), rtol=1e-12, atol=1e-15)
    np.testing.assert_array_equal(v1[:, :2], v10[:, :2])
    # the drawn sag is the converged skin's (downward under the lead-shot load, < its grid max)
    m = aero_loads._measures(sim, sim.hold_at_supply(units.kpa_gauge_to_pa(620.0)))
    assert 0.5 * m["max_deflection_mm"] < 1e3 * (z_flat - v1[:, 2].min()) <= m["max_deflection_mm"] * (1 + 1e-9)
    assert tri.max() < len(v1)


def test_quick_aero_loads_physics(tmp_path):
    out = tmp_path / "al"
    assert cli.main(["run", "aero-loads", "--quick", "--out", str(out)]) == 0
    s = json.loads((out / "summary.json").read_text())
    conds = {c["name"]: c for c in s["conditions"]}
    assert list(conds) == ["cruise", "climb", "pullup_3g", "gust"]
    for c in s["conditions"]:
        assert set(c) == {"name", "altitude_m", "airspeed_m_s", "load_factor", "peak_dp_kpa", "mean_dp_kpa",
                          "strain_at_620kpa", "max_deflection_mm"}
    # the load the skin carries integrates to the lifting line's lift on its span; the
    # spanwise-uniform projection keeps the field's integral to rounding
    for d in s["conditions_detail"]:
        assert abs(d["field_integral_relative_error"]) < 1e-5
        assert abs(d["projection_integral_change"]) < 1e-12
        assert d["skin_force_z_n"] == pytest.approx(d["mean_dp_kpa"] * 1e3 * d["skin_area_m2"], rel=1e-12)
        assert 0.0 < d["peak_dp_kpa"] <= d["field_peak_dp_kpa"]
        # the cell's area: chord x the active span at its strain
        assert d["skin_area_m2"] == pytest.approx(wing_chord() * 0.091 * (1.0 + d["strain_at_620kpa"]), rel=1e-3)
    # what the projection drops, measured: the tip cell's spanwise load variation and the chordwise
    # part beyond the three modes are both present and reported at their worst condition
    assert s["skin_pressure_modes"] == 3
    assert 0.05 < s["field_spanwise_variation"] and 0.0 < s["field_chordwise_residual"] < 1.0
    assert s["field_spanwise_variation"] == max(d["field_spanwise_variation"] for d in s["conditions_detail"])
    assert s["field_chordwise_residual_condition"] in conds
    # the converged FE skin under the carried modes is the reduced skin's answer (its reduction
    # error, < 2 %), and under the full field within 15 % of it (what the projection changes)
    for d in s["conditions_detail"]:
        assert d["fe_modes_max_deflection_mm"] == pytest.approx(d["max_deflection_mm"], rel=2e-2)
        assert abs(d["projection_max_deflection_change"]) < 0.15
    assert s["projection_max_deflection_change_condition"] in conds
    # mean pressure on the cell follows the load factor x wing loading (the cell's share of lift)
    wl = s["thesis_200psf"]["wing_loading_pa"] / 1e3
    for c in conds.values():
        assert 0.4 < c["mean_dp_kpa"] / (c["load_factor"] * wl) < 1.2
    # deflection grows with the load: cruise ~ climb < gust < 3 g pull-up < 200 psf uniform
    u = s["uniform_reference"]
    assert conds["cruise"]["max_deflection_mm"] < conds["gust"]["max_deflection_mm"] \
        < conds["pullup_3g"]["max_deflection_mm"] < u["max_deflection_mm"] < s["deflection_limit_mm"]
    # the air loads (< 1 kPa) leave the 620 kPa strain where the unloaded cell has it; the model's
    # 9.58 kPa follower load moves it by < 0.01
    for c in conds.values():
        assert abs(c["strain_at_620kpa"] - s["unloaded"]["strain_at_620kpa"]) < 1e-3
    assert abs(u["strain_at_620kpa"] - s["unloaded"]["strain_at_620kpa"]) < 1e-2
    # no condition of this UAV comes near 200 psf
    assert s["condition_matching_200psf"] == "none"
    assert all(c["peak_dp_kpa"] < 0.2 * 9.58 for c in conds.values())
    assert (out / "conditions.png").exists() and (out / "conditions.csv").exists()
    assert s["unloaded"]["max_deflection_mm"] == 0.0      # the unloaded converged skin stays flat


def wing_chord() -> float:
    return UavWing(load_params()).chord_m


def test_quick_roll_control_physics(tmp_path):
    out = tmp_path / "rc"
    assert cli.main(["run", "roll-control", "--quick", "--out", str(out)]) == 0
    s = json.loads((out / "summary.json").read_text())
    assert s["step_rise_time_s"] > 0 and s["air_mass_per_manoeuvre_g"] > 0
    bw = s["roll_moment_bandwidth_hz"]
    sw = s["sweep"]
    # below the bandwidth the achieved roll moment tracks the command within 3 dB and 45 deg
    for f, g, ph in zip(sw["freq_hz"], sw["gain_db"], sw["phase_deg"]):
        if f < min(bw, s["phase_lag_45_deg_hz"]):
            assert abs(g) < 3.0 and ph > -45.0
    assert sw["freq_hz"][0] < bw
    # the step's roll rate: the steady rate of the commanded differential, within the overshoot
    st = s["step"]
    assert 0.8 < s["peak_roll_rate_deg_s"] / abs(st["steady_roll_rate_deg_s"]) < 1.5
    # back to zero differential at the end of the manoeuvre, within what the PAMs' braid friction
    # holds (48 N per PAM: the cells stick inside their friction band; measured 6.1 % of the command)
    assert abs(st["final_roll_moment_coefficient"]) < 0.1 * abs(st["roll_moment_coefficient_command"])
    # conservation: supply - exhaust flow = change of gas in the lines (and the tube's delay line)
    mb = s["mass_balance"]
    assert mb["supply_inflow_g"] > 0 and mb["exhausted_g"] > 0
    assert mb["max_abs_error_g"] < 1e-9 * mb["supply_inflow_g"] + 1e-12
    # the air loads on the cells are negligible against the skin's own tension
    assert s["air_load"]["bound_over_skin_force"] < 0.01


def test_quick_roll_control_is_deterministic(tmp_path):
    a, b = tmp_path / "a", tmp_path / "b"
    for o in (a, b):
        assert cli.main(["run", "roll-control", "--quick", "--set", "sine_freqs_hz=[2.0]", "--set",
                         "sine_cycles=3", "--set", "step_hold_s=0.1", "--set", "pre_hold_s=0.2", "--out", str(o)]) == 0
    sa, sb = (json.loads((o / "summary.json").read_text()) for o in (a, b))
    for k in ("step_rise_time_s", "peak_roll_rate_deg_s", "air_mass_per_manoeuvre_g", "sweep", "mass_balance"):
        assert sa[k] == sb[k]
