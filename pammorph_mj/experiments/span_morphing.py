"""Experiment ``span-morphing``: what the morphing wingtips do to the UAV wing (thesis §1.1, Fig. 1, §4.2; docs/aero.md).

Thesis §1.1 and Fig. 1: span-morphing wingtips raise the aspect ratio in flight to cut induced
drag, and differential span between the tips gives a rolling moment that might replace
ailerons. The UAV, its cruise and its aileron are the chosen values of ``data/aero.toml``.

1. Symmetric extension, 0-100 % cell strain, 1-3 cells per tip, at cruise: the wing trimmed to
   lift = weight (its induced drag, profile drag, L/D and angle of attack), and at the rest
   wing's trim angle held fixed (its lift gain).
2. Differential extension about a mean strain of 0.5 (right - left from -1 to 1) at the
   symmetric trim angle: the rolling and yawing moment coefficients.
3. The reference: the rest wing with antisymmetric ailerons, same trim angle. The aileron
   deflection equivalent to the full differential follows, as does the steady roll-rate
   parameter p b / 2V = -Cl / Cl_p each gives (Cl_p the wing's own roll damping).
4. The cell's pressure field at cruise on a skin mesh, rest and fully extended: chordwise
   loading at the cell's mid-span and the integral check against the lifting line's lift.
"""

from __future__ import annotations

import math

import numpy as np

from pammorph_mj.core.inputs import Parameters
from pammorph_mj.output.results import ExperimentResult, Figure, Line, Panel, Table
from pammorph_mj.physics import plate
from pammorph_mj.physics.aero import section as sec_mod
from pammorph_mj.physics.aero.loads import CellPressureField, SkinPlacement
from pammorph_mj.physics.aero.section import STATION_X
from pammorph_mj.physics.aero.wing import UavWing, load_params
from pammorph_mj.core.units import PSF_PA

THESIS_LOADS_PSF = (40.0, 100.0, 200.0)  # §3.4.2


def _wing(base, cells: int) -> UavWing:
    return UavWing(base.replace(wing={"cells_per_tip": int(cells)}))


def _extension(base, p: Parameters):
    flight = base.cruise.flight
    strains = np.linspace(0.0, base.cell.max_strain, p.n_strains)
    cols = {"strain": strains}
    per_cells = {}
    for n in p.cells_per_tip:
        w = _wing(base, n)
        a_rest = w.trim_alpha_deg(flight)
        rows = [w.trimmed(flight, e, e) for e in strains]
        fixed = [w.solve(flight, a_rest, e, e, drag=False) for e in strains]
        k = f"_{n}cell"
        cols["span_m" + k] = np.array([r.solution.span_m for r in rows])
        cols["aspect_ratio" + k] = np.array([r.solution.aspect_ratio for r in rows])
        cols["alpha_trim_deg" + k] = np.array([r.alpha_deg for r in rows])
        cols["induced_drag_n" + k] = np.array([r.induced_drag_n for r in rows])
        cols["profile_drag_n" + k] = np.array([r.profile_drag_n for r in rows])
        cols["lift_to_drag" + k] = np.array([r.lift_to_drag for r in rows])
        cols["span_efficiency" + k] = np.array([r.solution.span_efficiency for r in rows])
        cols["lift_fixed_alpha_n" + k] = np.array([r.lift_n for r in fixed])
        di = cols["induced_drag_n" + k]
        per_cells[n] = {
            "induced_drag_change_at_full_extension": float(di[-1] / di[0] - 1.0),
            # what a span change alone would give at constant e and lift: (b0 / b)^2 - 1
            "induced_drag_change_span_only": float((rows[0].solution.span_m / rows[-1].solution.span_m) ** 2 - 1.0),
            "profile_drag_change_at_full_extension": float(rows[-1].profile_drag_n / rows[0].profile_drag_n - 1.0),
            "total_drag_change_at_full_extension": float(rows[-1].drag_n / rows[0].drag_n - 1.0),
            "lift_to_drag_rest": float(rows[0].lift_to_drag),
            "lift_to_drag_full": float(rows[-1].lift_to_drag),
            "lift_gain_at_fixed_alpha": float(fixed[-1].lift_n / fixed[0].lift_n - 1.0),
            "alpha_trim_rest_deg": float(rows[0].alpha_deg),
            "alpha_trim_full_deg": float(rows[-1].alpha_deg),
        }
    return Table("extension", cols), per_cells


def _roll(base, p: Parameters):
    flight = base.cruise.flight
    d = np.linspace(-1.0, 1.0, p.n_differential)
    cols = {"differential_strain": d}
    per_cells = {}
    for n in p.cells_per_tip:
        w = _wing(base, n)
        a = w.trim_alpha_deg(flight, 0.5, 0.5)
        states = [w.solve(flight, a, 0.5 - x / 2, 0.5 + x / 2) for x in d]
        cl = np.array([s.roll_moment_coefficient for s in states])
        cn = np.array([s.yaw_moment_coefficient for s in states])
        k = f"_{n}cell"
        cols["roll_moment_coefficient" + k] = cl
        cols["yaw_moment_coefficient" + k] = cn
        slope = float(np.polyfit(d, cl, 1)[0])
        clp = w.roll_damping_coefficient(flight, 0.5)
        per_cells[n] = {
            "roll_moment_coefficient_per_unit_differential_strain": slope,
            "roll_moment_coefficient_full_differential": float(cl[-1]),
            "yaw_to_roll_ratio_full_differential": float(cn[-1] / cl[-1]),
            "linearity_max_residual": float(np.max(np.abs(cl - slope * d))),
            "roll_damping_coefficient": clp,
            "roll_rate_parameter_pb_2v_full_differential": float(-cl[-1] / clp),
        }
    return Table("roll", cols), per_cells


def _aileron(base, p: Parameters):
    flight = base.cruise.flight
    w = _wing(base, base.wing.cells_per_tip)
    dmax = base.aileron.max_deflection_deg
    defl = np.linspace(-dmax, dmax, p.n_aileron)
    a = w.trim_alpha_deg(flight)
    cols = {"aileron_deg": defl}
    out = {}
    for law in sec_mod.FLAP_LAWS:
        states = [w.solve(flight, a, aileron_deg=x, flap_law=law) for x in defl]
        cl = np.array([s.roll_moment_coefficient for s in states])
        cols[f"roll_moment_coefficient_{law}"] = cl
        cols[f"yaw_moment_coefficient_{law}"] = np.array([s.yaw_moment_coefficient for s in states])
        slope = float(np.polyfit(defl, cl, 1)[0])
        out[law] = {"roll_moment_coefficient_per_deg": slope,
                    "roll_moment_coefficient_at_max": float(cl[-1]),
                    "yaw_to_roll_ratio_at_max": float(cols[f"yaw_moment_coefficient_{law}"][-1] / cl[-1]),
                    "flap_effectiveness": float(sec_mod.flap_effectiveness(base.aileron.chord_fraction, law))}
    clp = w.roll_damping_coefficient(flight, 0.0)
    for law in out:
        out[law]["roll_rate_parameter_pb_2v_at_max"] = float(-out[law]["roll_moment_coefficient_at_max"] / clp)
    return Table("aileron", cols), out


def _span_loading(base):
    flight = base.cruise.flight
    w = _wing(base, base.wing.cells_per_tip)
    smax = w.semispan_m(base.cell.max_strain)
    y = np.linspace(-smax, smax, 121)
    cols = {"y_m": y}
    a = w.trim_alpha_deg(flight, 0.5, 0.5)
    cases = {"rest": (0.0, 0.0, w.trim_alpha_deg(flight)), "full": (1.0, 1.0, w.trim_alpha_deg(flight, 1.0, 1.0)),
             "right_extended": (0.0, 1.0, a)}
    for name, (el, er, alpha) in cases.items():
        sol = w.solve(flight, alpha, el, er, drag=False).solution
        lo, hi = -w.semispan_m(el), w.semispan_m(er)
        inside = (y >= lo) & (y <= hi)
        val = np.zeros_like(y)
        val[inside] = sol.lift_per_span_over_q_m(y[inside]) * flight.dynamic_pressure_pa
        cols[f"lift_per_span_n_m_{name}"] = val
    return Table("span_loading", cols)


def _cell_field(base, p: Parameters):
    flight = base.cruise.flight
    w = _wing(base, base.wing.cells_per_tip)
    field = CellPressureField(w, flight)
    c = w.chord_m
    nx, ny = p.mesh_chord_vertices, p.mesh_span_vertices
    cols = {"x_over_c": STATION_X}
    checks = {}
    sec = w.linear_section(flight)
    q = flight.dynamic_pressure_pa
    for strain in (0.0, 1.0):
        length = base.cell.span_rest_m + base.cell.active_rest_m * strain
        xs = np.linspace(-c / 2, c / 2, nx)
        ys = np.linspace(0.0, length, ny)
        X, Y = np.meshgrid(xs, ys, indexing="xy")
        pos = np.stack([X.ravel(), Y.ravel(), np.zeros(X.size)], axis=1)
        tri = plate.grid_triangles(nx, ny)
        pl = SkinPlacement(tip="right", leading_edge_x_m=-c / 2)
        pr = field.triangle_pressure_pa(pos, tri, strain, strain, pl)
        force = plate.pressure_vertex_forces(pos, tri, pr).sum(axis=0)
        lift = field.cell_lift_n(strain, strain, pl)
        sol = field.span_loading(strain, strain)
        y_mid = w.cell_inboard_station_m(0, strain) + length / 2
        cl_mid = float(sol.lift_per_span_over_q_m(np.array([y_mid]))[0] / c)
        key = f"strain{int(round(100 * strain))}"
        cols[f"delta_cp_mid_{key}"] = sec.delta_cp(cl_mid).values
        cols[f"delta_p_pa_mid_{key}"] = q * sec.delta_cp(cl_mid).values
        cols[f"cp_upper_mid_{key}"] = sec.surface_cp("upper", cl_mid).values
        cols[f"cp_lower_mid_{key}"] = sec.surface_cp("lower", cl_mid).values
        checks[key] = {
            "cell_lift_lifting_line_n": lift,
            "cell_lift_skin_mesh_n": float(force[2]),
            "relative_error": float(force[2] / lift - 1.0),
            "peak_pressure_difference_pa": float(-pr.min()),  # max of p_lower - p_upper
            "mean_pressure_difference_pa": float(force[2] / (c * length)),
            "section_cl_mid_cell": cl_mid,
        }
    return Table("cell_pressure", cols), checks


def _cruise_summary(flight, w0: UavWing) -> dict:
    """The cruise condition and the rest wing trimmed at it."""
    rest = w0.trimmed(flight)
    return {
        "altitude_m": flight.altitude_m, "airspeed_m_s": flight.airspeed_m_s,
        "density_kg_m3": flight.atmosphere.density_kg_m3,
        "dynamic_pressure_pa": flight.dynamic_pressure_pa,
        "reynolds": flight.reynolds(w0.chord_m), "mach": flight.mach,
        "weight_n": w0.weight_n, "wing_loading_pa": w0.weight_n / w0.reference_area_m2,
        "lift_coefficient": rest.lift_coefficient, "alpha_trim_deg": rest.alpha_deg,
        "lift_to_drag": rest.lift_to_drag, "span_efficiency": rest.solution.span_efficiency,
    }


def _section_summary(base, sec) -> dict:
    """The section linearised from NeuralFoil at the cruise Reynolds number."""
    return {
        "airfoil": base.section.airfoil, "model_size": base.section.model_size,
        "lift_slope_over_2pi": sec.lift_slope_per_rad / (2 * math.pi),
        "zero_lift_alpha_deg": math.degrees(sec.zero_lift_alpha_rad),
        "pressure_lift_slope_over_lift_slope": sec.pressure_lift_slope_per_rad / sec.lift_slope_per_rad,
        "min_neuralfoil_confidence": sec.min_confidence,
        "fit_alpha_range_deg": list(sec.alpha_range_deg),
    }


def _figures(p: Parameters) -> list[Figure]:
    """Extension, roll (differential extension vs ailerons), span loading and the cell's chordwise load."""
    return [
        Figure("extension", "Symmetric wingtip extension at cruise (trimmed to lift = weight)", tuple(
            Panel(title, "cell strain", ylabel, tuple(
                Line("extension", "strain", f"{col}_{n}cell", f"{n} cell(s) per tip") for n in p.cells_per_tip))
            for title, ylabel, col in (
                ("induced drag", "D_i [N]", "induced_drag_n"),
                ("wing L/D", "L / D", "lift_to_drag"),
                ("trim angle of attack", "alpha [deg]", "alpha_trim_deg"),
                ("lift at the rest wing's trim angle", "L [N]", "lift_fixed_alpha_n"))), ncols=2),
        Figure("roll", "Roll from differential extension vs ailerons (cruise)", (
            Panel("differential extension (mean strain 0.5)", "right - left strain", "Cl", tuple(
                Line("roll", "differential_strain", f"roll_moment_coefficient_{n}cell", f"{n} cell(s) per tip")
                for n in p.cells_per_tip)),
            Panel("ailerons (cells at rest)", "aileron deflection [deg]", "Cl", tuple(
                Line("aileron", "aileron_deg", f"roll_moment_coefficient_{lw}", lw) for lw in sec_mod.FLAP_LAWS)),
            Panel("yaw, differential extension", "right - left strain", "Cn", tuple(
                Line("roll", "differential_strain", f"yaw_moment_coefficient_{n}cell", f"{n} cell(s) per tip")
                for n in p.cells_per_tip)),
            Panel("yaw, ailerons", "aileron deflection [deg]", "Cn", tuple(
                Line("aileron", "aileron_deg", f"yaw_moment_coefficient_{lw}", lw) for lw in sec_mod.FLAP_LAWS)),
        ), ncols=2),
        Figure("span_loading", "Spanwise lift at cruise", (
            Panel("lift per span", "y [m]", "lift per span [N/m]", (
                Line("span_loading", "y_m", "lift_per_span_n_m_rest", "tips at rest"),
                Line("span_loading", "y_m", "lift_per_span_n_m_full", "both tips 100 %", "--"),
                Line("span_loading", "y_m", "lift_per_span_n_m_right_extended", "right 100 %, left 0", ":"))),)),
        Figure("cell_pressure", "Chordwise load on the cell at mid-span (cruise)", (
            Panel("pressure difference", "x/c", "p_lower - p_upper [Pa]", (
                Line("cell_pressure", "x_over_c", "delta_p_pa_mid_strain0", "cell at rest"),
                Line("cell_pressure", "x_over_c", "delta_p_pa_mid_strain100", "cell at 100 %", "--"))),
            Panel("surface pressure coefficients", "x/c", "Cp", (
                Line("cell_pressure", "x_over_c", "cp_upper_mid_strain0", "upper, rest"),
                Line("cell_pressure", "x_over_c", "cp_lower_mid_strain0", "lower, rest"),
                Line("cell_pressure", "x_over_c", "cp_upper_mid_strain100", "upper, 100 %", "--"),
                Line("cell_pressure", "x_over_c", "cp_lower_mid_strain100", "lower, 100 %", "--"))),
        ), ncols=2),
    ]


def _notes(law: str) -> list[str]:
    """The aircraft, the aerodynamic models and what the roll figures mean."""
    a = load_params()
    return [
        f"The UAV is chosen (data/aero.toml): rectangular {a.wing.span_m:g} m x {a.wing.chord_m:g} m wing (the cell's "
        f"chordwise width), {a.section.airfoil.upper()}, {a.aircraft.mass_kg:g} kg, {a.cruise.airspeed_m_s:g} m/s at "
        f"{a.cruise.altitude_m:g} m (Mach {a.cruise.flight.mach:.2f}"
        + (", past the incompressible models' 0.3: indicative only" if a.cruise.flight.mach > 0.3 else "")
        + "); coefficients on the rest wing's area and span.",
        "Linear lifting line (Glauert, full span) with the section linearised from NeuralFoil at the chord "
        "Reynolds number; profile drag from NeuralFoil at each station's effective angle (strip theory).",
        "A rectangular untwisted wing's differential extension keeps the total span and shifts the lift "
        "sideways by half the span difference: Cl = -CL (delta span / 2) / b0, linear in the differential.",
        f"Aileron lift from thin-airfoil flap theory ({law}); the XFoil-fit effectiveness is reported beside it.",
        "Roll-rate parameter p b / 2V = -Cl / Cl_p is the steady, quasi-static roll of the wing alone "
        "(no fuselage or tail damping, no aeroelasticity).",
    ]


def run(params: Parameters, quick: bool) -> ExperimentResult:
    """Extension, roll, ailerons, span loading and the cell's pressure field at cruise."""
    p = params
    base = load_params()
    flight = base.cruise.flight
    w0 = UavWing(base)
    sec = w0.linear_section(flight)

    ext, ext_s = _extension(base, p)
    roll, roll_s = _roll(base, p)
    ail, ail_s = _aileron(base, p)
    span = _span_loading(base)
    cellp, cell_s = _cell_field(base, p)

    n0 = base.wing.cells_per_tip if base.wing.cells_per_tip in p.cells_per_tip else p.cells_per_tip[0]
    law = base.aileron.flap_law
    slope = roll_s[n0]["roll_moment_coefficient_per_unit_differential_strain"]
    full = roll_s[n0]["roll_moment_coefficient_full_differential"]
    equivalent = {lw: float(full / ail_s[lw]["roll_moment_coefficient_per_deg"]) for lw in ail_s}
    summary = {
        "induced_drag_change_at_full_extension": ext_s[n0]["induced_drag_change_at_full_extension"],
        "roll_moment_coefficient_per_unit_differential_strain": slope,
        "aileron_equivalent_deflection_deg": equivalent[law],
        "cells_per_tip_of_headline_figures": n0,
        "aileron_equivalent_deflection_deg_by_flap_law": equivalent,
        "aileron_equivalent_deflection_deg_by_cells_per_tip": {
            str(n): float(roll_s[n]["roll_moment_coefficient_full_differential"]
                          / ail_s[law]["roll_moment_coefficient_per_deg"]) for n in p.cells_per_tip},
        "extension": {str(n): v for n, v in ext_s.items()},
        "roll": {str(n): v for n, v in roll_s.items()},
        "aileron": ail_s,
        "cruise": _cruise_summary(flight, w0),
        "section": _section_summary(base, sec),
        "cell_pressure": cell_s,
        "thesis_test_loads_kpa": [x * PSF_PA / 1e3 for x in THESIS_LOADS_PSF],
        "thesis_test_load_over_cruise_wing_loading": [x * PSF_PA / (w0.weight_n / w0.reference_area_m2)
                                                      for x in THESIS_LOADS_PSF],
    }
    return ExperimentResult("span-morphing", [ext, roll, ail, span, cellp], _figures(p), summary, notes=_notes(law))
