"""The aerodynamics of the span-morphing wing against closed forms (issue 15).

Section: NeuralFoil's lift slope against thin-airfoil theory, its pressure integral against its
own lift. Lifting line: the elliptic wing's closed form, convergence, consistency of its
integrals. Wing: roll antisymmetric in the differential extension and equal to the lateral shift
of the lift. Loads: the field integrated over a skin mesh equals the lift it represents; a
uniform field is the existing uniform load bit for bit. The span-morphing experiment's physics.
"""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from pammorph_mj import cli
from pammorph_mj.core.errors import ParameterError
from pammorph_mj.physics import plate
from pammorph_mj.physics.aero import (
    CellPressureField,
    ChordwiseField,
    FlightCondition,
    SectionModel,
    SkinPlacement,
    UavWing,
    UniformPressure,
    flap_effectiveness_glauert,
    isa,
    linearise,
    load_params,
    solve,
    triangle_chord_averages,
)
from pammorph_mj.physics.aero.section import STATION_X


@pytest.fixture(scope="module")
def params():
    return load_params()


@pytest.fixture(scope="module")
def wing(params):
    return UavWing(params)


@pytest.fixture(scope="module")
def cruise(params):
    return params.cruise.flight


# --- atmosphere -----------------------------------------------------------------------------

def test_isa_troposphere_closed_form():
    # T = 288.15 - 0.0065 h, p = 101325 (T / 288.15)^(g / (R L)), rho = p / (R T)
    for h in (0.0, 300.0, 3000.0):
        a = isa(h)
        t = 288.15 - 0.0065 * h
        p = 101325.0 * (t / 288.15) ** (9.80665 / (287.05287 * 0.0065))
        np.testing.assert_allclose(a.temperature_k, t, rtol=1e-9)
        np.testing.assert_allclose(a.pressure_pa, p, rtol=1e-5)
        np.testing.assert_allclose(a.density_kg_m3, p / (287.05287 * t), rtol=1e-5)
    np.testing.assert_allclose(isa(0.0).density_kg_m3, 1.225, rtol=1e-4)


def test_flight_condition_rejects_nonsense():
    with pytest.raises(ParameterError, match="airspeed_m_s"):
        FlightCondition(300.0, 0.0)
    f = FlightCondition(0.0, 20.0)
    np.testing.assert_allclose(f.dynamic_pressure_pa, 0.5 * isa(0.0).density_kg_m3 * 400.0)
    np.testing.assert_allclose(f.reynolds(0.343), 1.225 * 20 * 0.343 / isa(0.0).dynamic_viscosity_pa_s, rtol=1e-4)


# --- section --------------------------------------------------------------------------------

def test_section_lift_slope_is_thin_airfoil_2pi_at_high_reynolds():
    """NACA 0012 at Re 1e7, alpha -1..1 deg: dcl/dalpha = 2 pi within 5 %, alpha_L0 = 0.

    Thin-airfoil theory gives 2 pi; a 12 % thick section's inviscid slope is ~9 % higher and its
    boundary layer takes some of that back, so 5 % is the stated tolerance.
    """
    sec = linearise(SectionModel("naca0012", "large"), 1.0e7, -1.0, 1.0, 5)
    assert abs(sec.lift_slope_per_rad / (2 * math.pi) - 1.0) < 0.05
    assert abs(math.degrees(sec.zero_lift_alpha_rad)) < 0.05
    assert sec.min_confidence > 0.8


def test_cambered_zero_lift_angle_near_thin_airfoil():
    """NACA 2412: thin-airfoil theory's zero-lift angle is -2.08 deg (Abbott & von Doenhoff)."""
    sec = linearise(SectionModel("naca2412", "large"), 3.0e6, -2.0, 4.0, 7)
    assert abs(math.degrees(sec.zero_lift_alpha_rad) - (-2.08)) < 0.4


@pytest.mark.parametrize("alpha_deg", [2.0, 4.0, 6.0])
def test_pressure_integral_equals_section_normal_force(alpha_deg):
    """int (Cp_lower - Cp_upper) d(x/c) = cl cos(alpha) + cd sin(alpha), within 2 %."""
    sp = SectionModel("naca2412", "large").surface_pressure(alpha_deg, 4.0e5)
    cn = float(sp.normal_force_coefficient[0])
    assert abs(float(sp.delta_cp.integral()[0]) / cn - 1.0) < 0.02
    # the interior stations alone (no end half panels) miss ~4 %: the end treatment matters
    interior = np.trapezoid(sp.delta_cp.values[0], STATION_X)
    assert abs(interior / cn - 1.0) > 0.025


def test_linear_section_loading_integrates_to_cl(params, wing, cruise):
    sec = wing.linear_section(cruise)
    np.testing.assert_allclose(sec.additional.integral(), 1.0, rtol=1e-12)
    np.testing.assert_allclose(sec.basic.integral(), 0.0, atol=1e-12)
    for cl in (0.0, 0.5, 1.0):
        np.testing.assert_allclose(sec.delta_cp(cl).integral(), cl, atol=1e-12)
    # the pressure's own lift slope agrees with NeuralFoil's CL slope
    assert abs(sec.pressure_lift_slope_per_rad / sec.lift_slope_per_rad - 1.0) < 0.03


def test_glauert_flap_effectiveness():
    # tau = 1 - (theta_h - sin theta_h) / pi, cos theta_h = 2E - 1
    np.testing.assert_allclose(flap_effectiveness_glauert(1.0), 1.0)
    np.testing.assert_allclose(flap_effectiveness_glauert(0.5), 1.0 - (math.pi / 2 - 1.0) / math.pi)
    np.testing.assert_allclose(flap_effectiveness_glauert(0.25), 0.609, atol=1e-3)
    e = np.linspace(0.05, 1.0, 20)
    assert np.all(np.diff(flap_effectiveness_glauert(e)) > 0)


# --- lifting line ---------------------------------------------------------------------------

def _elliptic(b, c0, yc=0.0):
    return lambda y: c0 * np.sqrt(np.clip(1.0 - (2.0 * (y - yc) / b) ** 2, 0.0, None))


@pytest.mark.parametrize("s_left,s_right", [(1.0, 1.0), (0.8, 1.3)])
def test_elliptic_wing_closed_form(s_left, s_right):
    """Elliptic chord, untwisted: e = 1, CDi = CL^2 / (pi AR), CL = a0 alpha / (1 + a0 / (pi AR)).

    The asymmetric case is an elliptic wing centred off the plane of symmetry: the same wing,
    so the same coefficients, and its roll moment is its lift times the offset.
    """
    b, c0, a0, alpha = s_left + s_right, 0.3, 2 * math.pi, math.radians(5.0)
    yc = 0.5 * (s_right - s_left)
    sol = solve(s_left, s_right, _elliptic(b, c0, yc), lambda y: np.full_like(y, alpha), lambda y: 0 * y, a0, 32)
    ar = b**2 / (math.pi * b * c0 / 4)
    np.testing.assert_allclose(sol.aspect_ratio, ar, rtol=1e-4)
    np.testing.assert_allclose(sol.span_efficiency, 1.0, rtol=1e-12)
    np.testing.assert_allclose(sol.induced_drag_coefficient, sol.lift_coefficient**2 / (math.pi * sol.aspect_ratio),
                               rtol=1e-12)
    np.testing.assert_allclose(sol.lift_coefficient, a0 * alpha / (1 + a0 / (math.pi * ar)), rtol=1e-4)
    np.testing.assert_allclose(sol.roll_moment_over_q_m3, -yc * sol.lift_over_q_m2, rtol=1e-10, atol=1e-14)


def test_lifting_line_integrals_are_consistent():
    """Closed-form CL, CDi and roll equal the quadrature of the distributions (rectangular, flapped)."""
    flap = lambda y: np.where((y > 0.3) & (y < 0.8), -0.05, 0.0)  # noqa: E731  a right-only flap
    sol = solve(0.9, 1.1, lambda y: np.full_like(y, 0.3), lambda y: np.full_like(y, 0.06), flap, 6.0, 64)
    w = sol.circulation_weights_m
    l = sol.lift_per_span_over_q_m()
    np.testing.assert_allclose(np.sum(w * l), sol.lift_over_q_m2, rtol=1e-10)
    np.testing.assert_allclose(np.sum(w * l * sol.induced_angle_rad()), sol.induced_drag_over_q_m2, rtol=1e-10)
    np.testing.assert_allclose(-np.sum(w * sol.y_m * l), sol.roll_moment_over_q_m3, rtol=1e-10)
    # Fejer's rule integrates the (piecewise constant, here constant) chord exactly
    np.testing.assert_allclose(np.sum(sol.span_weights_m * sol.chord_m), 0.3 * 2.0, rtol=1e-12)
    # and the section law holds at the stations: cl = a0 (alpha - alpha_i - alpha_L0)
    np.testing.assert_allclose(sol.section_cl, 6.0 * (sol.alpha_rad - sol.induced_angle_rad() - sol.alpha_zero_lift_rad),
                               rtol=1e-9, atol=1e-12)


def test_rectangular_wing_converges(params):
    """48 terms (data/aero.toml) against 192 on the UAV's rectangular wing."""
    def run(n):
        return solve(1.2, 1.2, lambda y: np.full_like(y, 0.343), lambda y: np.full_like(y, 0.06),
                     lambda y: np.full_like(y, -0.04), 6.3, n)
    fine, used = run(192), run(params.numerics.n_modes)
    assert abs(used.lift_coefficient / fine.lift_coefficient - 1) < 5e-4
    assert abs(used.induced_drag_coefficient / fine.induced_drag_coefficient - 1) < 3e-3
    # a rectangular AR-7 wing's span efficiency is ~0.95 (Glauert's delta ~ 0.05)
    assert 0.93 < fine.span_efficiency < 0.97


# --- the wing -------------------------------------------------------------------------------

def test_roll_moment_antisymmetric_in_differential_extension(wing, cruise):
    a = wing.trim_alpha_deg(cruise, 0.5, 0.5)
    for el, er in [(0.0, 1.0), (0.2, 0.7), (0.4, 0.6)]:
        c1 = wing.roll_moment_coefficient(cruise, el, er, alpha_deg=a)
        c2 = wing.roll_moment_coefficient(cruise, er, el, alpha_deg=a)
        np.testing.assert_allclose(c1, -c2, rtol=1e-10)
        assert c1 < 0  # the longer right wing lifts the right side: left wing down
    assert abs(wing.roll_moment_coefficient(cruise, 0.3, 0.3, alpha_deg=a)) < 1e-14
    np.testing.assert_allclose(wing.aileron_roll_moment_coefficient(cruise, 10.0),
                               -wing.aileron_roll_moment_coefficient(cruise, -10.0), rtol=1e-10)


def test_differential_extension_is_a_lateral_shift_of_the_lift(wing, cruise):
    """Rectangular untwisted wing: differential strain keeps the span and shifts the wing by
    y_c = n l_active (er - el) / 2, so the roll moment is exactly -L y_c."""
    st = wing.solve(cruise, 3.0, 0.2, 0.9, drag=False)
    yc = wing.params.wing.cells_per_tip * wing.params.cell.active_rest_m * (0.9 - 0.2) / 2
    np.testing.assert_allclose(st.roll_moment_n_m, -st.lift_n * yc, rtol=1e-9)


def test_extension_cuts_induced_drag_about_as_span_squared(wing, cruise):
    rest, full = wing.trimmed(cruise, drag=False), wing.trimmed(cruise, 1.0, 1.0, drag=False)
    np.testing.assert_allclose(rest.lift_n, wing.weight_n, rtol=1e-10)
    np.testing.assert_allclose(full.lift_n, wing.weight_n, rtol=1e-10)
    ratio = full.induced_drag_n / rest.induced_drag_n
    span_only = (rest.solution.span_m / full.solution.span_m) ** 2  # constant e
    assert ratio < 1.0 and abs(ratio - span_only) < 0.01


# --- loads on the skin mesh -----------------------------------------------------------------

def _grid(nx, ny, chord, length):
    xs = np.linspace(-chord / 2, chord / 2, nx)
    ys = np.linspace(0.0, length, ny)
    x, y = np.meshgrid(xs, ys, indexing="xy")
    return np.stack([x.ravel(), y.ravel(), np.zeros(x.size)], axis=1), plate.grid_triangles(nx, ny)


def test_triangle_chord_averages_are_exact():
    """Against a fine 1-D quadrature on random triangles, and = f(centroid) for a linear field."""
    rng = np.random.default_rng(0)
    field = ChordwiseField(np.sin(3 * STATION_X) + STATION_X**2)
    u = rng.uniform(0.0, 1.0, (50, 3))
    avg = triangle_chord_averages(field, u)
    # independent reference: a triangle's width is a hat in u (0 at its extreme chord fractions,
    # peak at the middle one), so its average of f(u) is int f hat du / int hat du
    ref = []
    for t in np.sort(u, axis=1):
        x = np.linspace(t[0], t[2], 20001)
        hat = np.interp(x, t, [0.0, 1.0, 0.0])
        ref.append(np.trapezoid(field(x) * hat, x) / np.trapezoid(hat, x))
    np.testing.assert_allclose(avg, ref, rtol=1e-6)
    lin = ChordwiseField(0.3 + 2.0 * STATION_X)
    inside = rng.uniform(1 / 64, 63 / 64, (20, 3))
    np.testing.assert_allclose(triangle_chord_averages(lin, inside), 0.3 + 2.0 * inside.mean(axis=1), rtol=1e-9)
    # coincident chord fractions (a triangle along the span) take the confluent limit
    np.testing.assert_allclose(triangle_chord_averages(lin, np.array([[0.5, 0.5, 0.5]])), [1.3], rtol=1e-12)


def test_field_integrated_over_the_skin_equals_the_cell_lift(wing, cruise):
    """Sum of pressure x vector area over the mesh = the lifting line's lift on the cell's span,
    at rest and stretched 100 % (the mesh follows the skin), converging with refinement."""
    field = CellPressureField(wing, cruise)
    c = wing.chord_m
    for strain in (0.0, 1.0):
        length = wing.params.cell.span_rest_m + wing.params.cell.active_rest_m * strain
        target = field.cell_lift_n(strain, strain)
        errs = []
        for nx, ny in [(9, 5), (33, 17), (129, 65)]:
            pos, tri = _grid(nx, ny, c, length)
            pr = field.triangle_pressure_pa(pos, tri, strain, strain, SkinPlacement(leading_edge_x_m=-c / 2))
            errs.append(abs(plate.pressure_vertex_forces(pos, tri, pr).sum(axis=0)[2] / target - 1.0))
        # error O(h_x h_y + h_y^2): the spanwise factor is taken at each triangle's centroid
        assert errs[-1] < 2e-5 and errs[0] > 3 * errs[1] > 9 * errs[2]


def test_field_is_mirror_symmetric_and_deterministic(wing, cruise):
    field = CellPressureField(wing, cruise)
    c = wing.chord_m
    pos, tri = _grid(11, 7, c, 0.2)
    right = field.triangle_pressure_pa(pos, tri, 0.66, 0.66, SkinPlacement("right", leading_edge_x_m=-c / 2))
    left = field.triangle_pressure_pa(pos, tri, 0.66, 0.66, SkinPlacement("left", leading_edge_x_m=-c / 2))
    np.testing.assert_allclose(right, left, rtol=1e-10)
    again = CellPressureField(wing, cruise).triangle_pressure_pa(pos, tri, 0.66, 0.66,
                                                                 SkinPlacement("right", leading_edge_x_m=-c / 2))
    assert np.array_equal(right, again)
    # net suction lifts the skin (plate convention: negative pushes along +z)
    assert plate.pressure_vertex_forces(pos, tri, right).sum(axis=0)[2] > 0


def test_mesh_off_the_chord_is_refused(wing, cruise):
    pos, tri = _grid(5, 3, 0.5, 0.1)
    with pytest.raises(ParameterError, match="chord fractions"):
        CellPressureField(wing, cruise).triangle_pressure_pa(pos, tri, 0.0, 0.0, SkinPlacement(leading_edge_x_m=-0.25))


def test_uniform_field_is_the_existing_uniform_load_exactly():
    """UniformPressure through the per-triangle path = the scalar path of the skin tests, bit for
    bit (vertex forces and the skin sample's static deflection at 9.58 kPa)."""
    from pammorph_mj.models import skin_sample
    from pammorph_mj.physics.skin import load_skin

    skin = load_skin("skin1")
    lay = skin_sample.layout(skin, 0.66, skin_sample.load_model_data().mesh)
    pos = lay.vertex_positions()
    tri = plate.grid_triangles(lay.nx, lay.ny)
    p = UniformPressure(9580.0).triangle_pressure_pa(pos, tri)
    assert np.array_equal(plate.pressure_vertex_forces(pos, tri, p), plate.pressure_vertex_forces(pos, tri, 9580.0))
    w_field, ribs_field, _ = skin_sample.static_deflection(lay, p)
    w_ref, ribs_ref, _ = skin_sample.static_deflection(lay, 9580.0)
    assert np.array_equal(w_field, w_ref) and np.array_equal(ribs_field, ribs_ref)
    # and a constant chordwise field through the exact averaging gives the same numbers to round-off
    const = triangle_chord_averages(ChordwiseField(np.full(32, 9580.0)), np.random.default_rng(1).uniform(0, 1, (30, 3)))
    np.testing.assert_allclose(const, 9580.0, rtol=1e-11)


# --- the experiment -------------------------------------------------------------------------

def test_quick_span_morphing_physics(tmp_path):
    out = tmp_path / "sm"
    assert cli.main(["run", "span-morphing", "--quick", "--out", str(out)]) == 0
    s = json.loads((out / "summary.json").read_text())
    d1 = s["extension"]["1"]["induced_drag_change_at_full_extension"]
    d2 = s["extension"]["2"]["induced_drag_change_at_full_extension"]
    assert s["induced_drag_change_at_full_extension"] == d1
    # more span, less induced drag, close to (b0 / b)^2 - 1 at constant lift
    assert d2 < d1 < 0
    assert abs(d1 - s["extension"]["1"]["induced_drag_change_span_only"]) < 0.01
    # roll: the extended right wing rises (Cl < 0), twice as much with twice the cells
    r1 = s["roll"]["1"]["roll_moment_coefficient_per_unit_differential_strain"]
    r2 = s["roll"]["2"]["roll_moment_coefficient_per_unit_differential_strain"]
    assert s["roll_moment_coefficient_per_unit_differential_strain"] == r1 < 0
    assert 1.8 < r2 / r1 < 2.2
    eq = s["aileron_equivalent_deflection_deg"]
    assert 0 < eq < s["aileron"]["glauert"]["roll_moment_coefficient_at_max"] / s["aileron"]["glauert"]["roll_moment_coefficient_per_deg"]
    # the viscous (XFoil-fit) aileron is weaker, so it needs more deflection for the same roll
    assert s["aileron_equivalent_deflection_deg_by_flap_law"]["xfoil_fit"] > eq
    # the cell's pressure field carries the lifting line's lift on the cell
    for case in s["cell_pressure"].values():
        assert abs(case["relative_error"]) < 5e-3
    assert (out / "extension.png").exists() and (out / "roll.csv").exists()
