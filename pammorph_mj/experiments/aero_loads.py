"""Experiment ``aero-loads``: the air loads on a wingtip cell in flight against the thesis's skin test loads.

Thesis Fig. 1 / §1.1: a UAV with a span-morphing cell at each wingtip; §3.4.2: the skins were
tested under 40-200 psf of lead shot, 200 psf (9.58 kPa) "for a maneuvering flight surface", with
a 2.5 mm deflection limit. Here the UAV of ``data/aero.toml`` flies four stated conditions
(cruise, climb, a 3 g pull-up, a sharp-edged gust of stated size with Pratt's alleviation
factor); for each:

1. the wing trimmed to lift = n W with both cells at the strain they reach at 620 kPa, and the
   net pressure field (:class:`~pammorph_mj.physics.aero.loads.CellPressureField`, "net": one
   sheet carrying the section's whole pressure difference, the upper bound for one skin) on the
   right cell's FMC mesh of the full-skin cell (``CellSimulation(skin="fd")``);
2. the full-skin cell held at 620 kPa gauge with that field on its FMC, re-evaluated every control
   period from the mesh's current positions (a follower field that moves with the stretching
   skin): the cell's strain and the deflections (centre: centre rib + FMC mid-cell, as the
   thesis's laser; max over the mesh);
3. the same with the uniform 9.58 kPa of the thesis's test.

The field's integral over the mesh is checked against the lifting line's lift on the mesh's span.
"""

from __future__ import annotations

import math

import numpy as np

from pammorph_mj.core import units
from pammorph_mj.core.units import PSF_PA
from pammorph_mj.core.inputs import Parameters
from pammorph_mj.models.cell import SKIN_BOND_M
from pammorph_mj.models.cell import load_params as load_cell_params
from pammorph_mj.output.results import ExperimentResult, Figure, Line, Panel, Table
from pammorph_mj.physics import plate
from pammorph_mj.physics.aero.atmosphere import G_M_S2, FlightCondition
from pammorph_mj.physics.aero.loads import CellPressureField, SkinPlacement, UniformPressure
from pammorph_mj.physics.aero.wing import UavWing, load_params
from pammorph_mj.scene.frames import Scene, SceneFrame
from pammorph_mj.sim.cell import CellSimulation

THESIS_PSF = 200.0


def pratt_gust_load_factor_increment(wing: UavWing, flight: FlightCondition, gust_m_s: float) -> dict:
    """Pratt-Walker sharp-edged gust: dn = rho V CL_a K_g U / (2 W/S), K_g = 0.88 mu / (5.3 + mu),
    mu = 2 (W/S) / (rho c CL_a g); CL_a from the lifting line (rest wing)."""
    rho = flight.atmosphere.density_kg_m3
    s = wing.reference_area_m2
    cla = (wing.solve(flight, 5.0, drag=False).lift_coefficient - wing.solve(flight, 0.0, drag=False).lift_coefficient) \
        / math.radians(5.0)
    ws = wing.weight_n / s
    mu = 2.0 * ws / (rho * wing.chord_m * cla * G_M_S2)
    kg = 0.88 * mu / (5.3 + mu)
    return {"lift_slope_per_rad": cla, "mass_ratio": mu, "alleviation_factor": kg,
            "load_factor_increment": rho * flight.airspeed_m_s * cla * kg * gust_m_s / (2.0 * ws)}


def conditions(wing: UavWing, p: Parameters) -> tuple[dict, dict]:
    cr = wing.params.cruise
    gust = pratt_gust_load_factor_increment(wing, cr.flight, p.gust_velocity_m_s)
    out = {
        "cruise": FlightCondition(cr.altitude_m, cr.airspeed_m_s, 1.0),
        # steady climb: lift = W cos(gamma)
        "climb": FlightCondition(cr.altitude_m, p.climb_airspeed_m_s, math.cos(math.radians(p.climb_angle_deg))),
        "pullup_3g": FlightCondition(cr.altitude_m, p.pullup_airspeed_m_s, p.pullup_load_factor),
        "gust": FlightCondition(cr.altitude_m, cr.airspeed_m_s, 1.0 + gust["load_factor_increment"]),
    }
    return out, gust


class _FieldOnSkin:
    """An ``on_control`` hook: the field on the full-skin cell's FMC from its current mesh."""

    def __init__(self, sim: CellSimulation, field, placement: SkinPlacement, every_s: float):
        self.sim, self.field, self.placement = sim, field, placement
        self.tri = sim.skin_forces.triangles
        self.every = max(1, int(round(every_s / sim.default_control_dt_s)))
        self.k = 0
        self.last = None

    def pressure(self, strain: float):
        pos = self.sim.data.flexvert_xpos
        return self.field.triangle_pressure_pa(pos, self.tri, strain, strain, self.placement)

    def __call__(self, sim: CellSimulation) -> None:
        if self.k % self.every == 0:
            self.last = self.pressure(max(0.0, min(1.0, sim.strain())))
            sim.skin_forces.set_pressure(sim.data, self.last)
        self.k += 1


def _mesh_span_lift_n(field: CellPressureField, strain: float, y_lo_m: float, y_hi_m: float) -> float:
    """The lifting line's lift on the wing stations [y_lo, y_hi] of the right tip [N]."""
    sol = field.span_loading(strain, strain)
    g, w = np.polynomial.legendre.leggauss(64)
    y = y_lo_m + 0.5 * (y_hi_m - y_lo_m) * (g + 1.0)
    return float(field.flight.dynamic_pressure_pa * 0.5 * (y_hi_m - y_lo_m) * np.sum(w * sol.lift_per_span_over_q_m(y)))


def _hold(prm, supply_pa, field_fn, p: Parameters):
    """Full-skin cell held at the supply with a field; returns (measures, pressures, positions)."""
    sim = CellSimulation(prm, supply_pa, skin="fd", skin_pressure_pa=0.0)
    z_rest = sim.data.flexvert_xpos[:, 2].copy()
    y_root = float(sim.data.flexvert_xpos[:, 1].min())
    hook = field_fn(sim, y_root)
    if hook is not None:
        hook(sim)                      # the field at rest, before the first step
        hook.k = 0
    r = sim.hold_at_supply(supply_pa, on_control=hook)
    pos = sim.data.flexvert_xpos.copy()
    w = z_rest - pos[:, 2]             # downward positive, as the thesis's laser
    pr = sim.skin_forces.pressure(sim.data)
    return sim, r, w, pr, pos, y_root


def _measures(sim, r, w, pr, pos):
    tri = sim.skin_forces.triangles
    force = plate.pressure_vertex_forces(pos, tri, pr)
    xy = pos[:, :2]
    a, b, c = xy[tri[:, 0]], xy[tri[:, 1]], xy[tri[:, 2]]
    area = 0.5 * np.abs((b[:, 0] - a[:, 0]) * (c[:, 1] - a[:, 1]) - (c[:, 0] - a[:, 0]) * (b[:, 1] - a[:, 1]))
    centre = r["rib_deflection_m"] + r["fmc_rel_deflection_m"]
    return {
        "strain_at_620kpa": float(r["strain"]),
        "p_gauge_kpa": float(r["p_gauge_kpa"]),
        "peak_dp_kpa": float(np.max(np.abs(pr)) / 1e3),
        "mean_dp_kpa": float(abs(force[:, 2].sum()) / area.sum() / 1e3),
        "skin_force_z_n": float(force[:, 2].sum()),
        "max_deflection_mm": float(np.max(np.abs(w)) * 1e3),
        "centre_deflection_mm": float(centre * 1e3),
        "rib_deflection_mm": float(r["rib_deflection_m"] * 1e3),
        "fmc_rel_deflection_mm": float(r["fmc_rel_deflection_m"] * 1e3),
        "skin_area_m2": float(area.sum()),
    }


def run(params: Parameters, quick: bool) -> ExperimentResult:
    p = params
    base = load_params()
    wing = UavWing(base)
    prm = load_cell_params()
    supply = units.kpa_gauge_to_pa(p.supply_kpa)
    conds, gust = conditions(wing, p)
    for name, fl in conds.items():   # each condition flyable below stall, before anything is computed
        base.check_flyable(fl, f"aero-loads {name}")

    # unloaded strain at the supply: the field is set up (trim) at it, then follows the skin
    _, r0, w0, pr0, pos0, _ = _hold(prm, supply, lambda s, y: None, p)
    strain0 = float(r0["strain"])

    rows, scene_frames, pressure_cols = _conditions_on_skin(wing, conds, prm, supply, strain0, p)

    # the thesis's uniform test load through the same per-triangle input
    uni = UniformPressure(1e3 * p.uniform_kpa)

    def make_uniform(sim, y_root):
        tri = sim.skin_forces.triangles

        class _Set:
            k = 0

            def __call__(self, s):
                if self.k == 0:
                    s.skin_forces.set_pressure(s.data, uni.triangle_pressure_pa(s.data.flexvert_xpos, tri))
                self.k += 1
        return _Set()

    sim_u, r_u, w_u, pr_u, pos_u, _ = _hold(prm, supply, make_uniform, p)
    mu = _measures(sim_u, r_u, w_u, pr_u, pos_u)
    uniform = {"name": "uniform_200psf", "pressure_kpa": p.uniform_kpa, **mu,
               "within_limit": bool(mu["max_deflection_mm"] <= p.deflection_limit_mm)}
    scene_frames.append(SceneFrame(float(len(conds)), meshes={"skin/fmc": (
        np.column_stack([pos_u[:, :2], pos_u[:, 2] - (p.scene_exaggeration - 1.0) * w_u]), sim_u.skin_forces.triangles)}))

    match, closest = _thesis_match(rows, wing)
    summary = {
        "conditions": [{k: r_[k] for k in ("name", "altitude_m", "airspeed_m_s", "load_factor", "peak_dp_kpa",
                                           "mean_dp_kpa", "strain_at_620kpa", "max_deflection_mm")} for r_ in rows],
        "conditions_detail": rows,
        "uniform_reference": uniform,
        "unloaded": {"strain_at_620kpa": strain0, "max_deflection_mm": float(np.max(np.abs(w0)) * 1e3)},
        "thesis_200psf": match,
        "condition_matching_200psf": "none" if not match["any_condition_within_factor_2"] else closest["name"],
        "gust": {"velocity_m_s": p.gust_velocity_m_s, **gust},
        "deflection_limit_mm": p.deflection_limit_mm,
        "max_mach": max(fl.mach for fl in conds.values()),
    }
    table, chord, figs = _present(rows, uniform, strain0, pressure_cols, p)
    notes = [
        f"Conditions (chosen, data/aero.toml UAV, {base.aircraft.mass_kg:g} kg): cruise "
        f"{base.cruise.airspeed_m_s:g} m/s; climb {p.climb_airspeed_m_s:g} m/s at {p.climb_angle_deg:g} deg "
        f"(n = cos gamma); pull-up n = {p.pullup_load_factor:g} at {p.pullup_airspeed_m_s:g} m/s; sharp-edged "
        f"vertical gust {p.gust_velocity_m_s:g} m/s at cruise with Pratt's K_g = {gust['alleviation_factor']:.2f} "
        f"(dn = {gust['load_factor_increment']:.2f}); all at {base.cruise.altitude_m:g} m.",
        "Field: the 'net' surface (one sheet carrying the whole section pressure difference, lift pushes the "
        "skin up), on the full-skin cell's FMC mesh (active region between the bonded ends), re-evaluated each "
        f"{1e3 * p.field_update_s:g} ms from the mesh's current positions; the wing trimmed at both cells' "
        f"unloaded 620 kPa strain ({strain0:.3f}). Deflection: magnitude (the air load lifts the skin; the thesis's "
        "lead-shot load pushed it down).",
        f"200 psf is {match['thesis_load_over_wing_loading']:.0f} x this UAV's wing loading; the closest condition "
        f"({closest['name']}) peaks at {match['closest_peak_over_200psf']:.3f}"
        " of it. None of the UAV's conditions corresponds to 200 psf: it is a manoeuvring load of a much heavier, "
        "faster flight surface.",
        f"Scene: one frame per condition (then the uniform case), deflection exaggerated x{p.scene_exaggeration:g}.",
        "The full skin's loaded strain: the follower pressure pushes the cap out (mjcf/cell/README.md); at these "
        "air loads (~1/30 of 200 psf) it moves the strain by < 1e-3.",
    ]
    notes += compressibility_notes(conds)
    return ExperimentResult("aero-loads", [table, chord], figs, summary, scene=Scene(frames=scene_frames), notes=notes,
                            scene_caption=_scene_caption(rows, p))


INCOMPRESSIBLE_MACH = 0.3   # the usual bound of incompressible aerodynamics (density change < ~5 %)


def compressibility_notes(conds: dict) -> list[str]:
    """A note for each condition past :data:`INCOMPRESSIBLE_MACH`: the section (NeuralFoil) and
    lifting-line models are incompressible; Prandtl-Glauert's 1/sqrt(1 - M^2) says by how much
    the loads are underestimated."""
    notes = []
    for name, fl in conds.items():
        m = fl.mach
        if m > INCOMPRESSIBLE_MACH:
            pg = 1.0 / math.sqrt(1.0 - m * m) if m < 1.0 else math.inf
            notes.append(f"COMPRESSIBILITY: {name} flies at Mach {m:.2f} (> {INCOMPRESSIBLE_MACH:g}); the models are "
                         f"incompressible, so its pressures are low by about {100 * (pg - 1):.0f} % (Prandtl-Glauert "
                         f"1/sqrt(1 - M^2) = {pg:.2f}); treat them as indicative.")
    return notes


def _thesis_match(rows: list[dict], wing) -> tuple[dict, dict]:
    """Which condition is nearest the thesis's 200 psf test load, and how far (summary figures)."""
    thesis_pa = THESIS_PSF * PSF_PA
    closest = min(rows, key=lambda r_: abs(math.log(r_["peak_dp_kpa"] * 1e3 / thesis_pa)))
    pull = next(r_ for r_ in rows if r_["name"] == "pullup_3g")
    ws = wing.weight_n / wing.reference_area_m2
    match = {
        "closest_condition": closest["name"],
        "closest_peak_over_200psf": closest["peak_dp_kpa"] * 1e3 / thesis_pa,
        "any_condition_within_factor_2": bool(any(0.5 <= r_["peak_dp_kpa"] * 1e3 / thesis_pa <= 2.0 for r_ in rows)),
        # mean pressure scales with the load factor at a given speed: the load factor whose mean
        # pressure on the cell would be 200 psf (far beyond the airframe and the section's stall)
        "load_factor_for_200psf_mean": pull["load_factor"] * thesis_pa / (1e3 * pull["mean_dp_kpa"]),
        "wing_loading_pa": ws,
        "thesis_load_over_wing_loading": thesis_pa / ws,
    }
    return match, closest


def _scene_caption(rows: list[dict], p) -> str:
    """Which condition the 3-D view shows at which time."""
    names = [_CONDITION_NAMES.get(r_["name"], r_["name"].replace("_", " ")) for r_ in rows] + ["200 psf (thesis)"]
    return (f"FMC at 620 kPa, deflection x{p.scene_exaggeration:g}; "
            + ", ".join(f"t={k} {n}" for k, n in enumerate(names)))


#: how the figures name the conditions
_CONDITION_NAMES = {"pullup_3g": "pull-up 3 g", "uniform_200psf": "200 psf (thesis)"}


def _present(rows: list[dict], uniform: dict, strain0: float, pressure_cols: dict, p):
    """The conditions and chordwise tables and their figures."""
    names = [r_["name"] for r_ in rows] + ["uniform_200psf"]
    allr = rows + [uniform]
    table = Table("conditions", {
        "condition": np.arange(len(allr)),
        "load_factor": np.array([r_.get("load_factor", math.nan) for r_ in allr]),
        "airspeed_m_s": np.array([r_.get("airspeed_m_s", math.nan) for r_ in allr]),
        "peak_dp_kpa": np.array([r_["peak_dp_kpa"] for r_ in allr]),
        "mean_dp_kpa": np.array([r_["mean_dp_kpa"] for r_ in allr]),
        "strain_at_620kpa": np.array([r_["strain_at_620kpa"] for r_ in allr]),
        "strain_change_1e3": 1e3 * (np.array([r_["strain_at_620kpa"] for r_ in allr]) - strain0),
        "max_deflection_mm": np.array([r_["max_deflection_mm"] for r_ in allr]),
        "centre_deflection_mm": np.array([r_["centre_deflection_mm"] for r_ in allr]),
        "limit_mm": np.full(len(allr), p.deflection_limit_mm)})
    chord = Table("chordwise", pressure_cols)
    cats = tuple(_CONDITION_NAMES.get(n, n.replace("_", " ")) for n in names)
    figs = [
        Figure("conditions", "Air loads on the wingtip cell vs the thesis's 200 psf test load (620 kPa)", (
            Panel("pressure difference on the cell", "condition", "pressure difference (kPa)", (
                Line("conditions", "condition", "peak_dp_kpa", "peak", "o"),
                Line("conditions", "condition", "mean_dp_kpa", "mean", "s")), logy=True, categories=cats),
            Panel("deflection (max over the FMC)", "condition", "max |w| (mm)", (
                Line("conditions", "condition", "max_deflection_mm", "max |w|", "o"),
                Line("conditions", "condition", "limit_mm", "2.5 mm limit", "k--")), logy=True, categories=cats),
            Panel(f"strain at 620 kPa minus unloaded {strain0:.4f}", "condition", "strain change x 1e3", (
                Line("conditions", "condition", "strain_change_1e3", "strain change", "o"),), categories=cats),
        ), ncols=3),
        Figure("chordwise", "Pressure difference across the cell at mid-span (settled, net field)", (
            Panel("p_lower - p_upper", "x/c", "pressure difference (Pa)", tuple(
                Line("chordwise", "x_over_c", f"dp_pa_{r_['name']}", cats[k]) for k, r_ in enumerate(rows))),)),
    ]
    return table, chord, figs


def _conditions_on_skin(wing, conds: dict, prm, supply: float, strain0: float, p):
    """Each flight condition's pressure field on the full-skin cell held at the supply: the
    condition rows, one scene frame each and the chordwise pressure at mid-span."""
    rows, scene_frames = [], []
    pressure_cols = {}
    for k, (name, fl) in enumerate(conds.items()):
        alpha = wing.trim_alpha_deg(fl, strain0, strain0)
        field = CellPressureField(wing, fl, alpha_deg=alpha)
        hooks = {}

        def make(sim, y_root, field=field, hooks=hooks):
            pl = SkinPlacement(tip="right", cell_index=0, leading_edge_x_m=-0.5 * wing.chord_m, chord_sign=1.0,
                               inboard_edge_y_m=y_root - SKIN_BOND_M, surface="net")
            hooks["h"] = _FieldOnSkin(sim, field, pl, p.field_update_s)
            hooks["placement"] = pl
            return hooks["h"]

        sim, r, w, pr, pos, y_root = _hold(prm, supply, make, p)
        m = _measures(sim, r, w, pr, pos)
        # the load the field represents: the lifting line's lift over the mesh's current span
        st = m["strain_at_620kpa"]
        y0 = wing.cell_inboard_station_m(0, st) + (pos[:, 1].min() - (y_root - SKIN_BOND_M))
        y1 = y0 + float(np.ptp(pos[:, 1]))
        lift = _mesh_span_lift_n(field, st, y0, y1)
        q = fl.dynamic_pressure_pa
        rows.append({"name": name, "altitude_m": fl.altitude_m, "airspeed_m_s": fl.airspeed_m_s,
                     "load_factor": fl.load_factor, **m, "alpha_deg": float(alpha), "dynamic_pressure_pa": q,
                     "wing_lift_coefficient": float(fl.load_factor * wing.weight_n / (q * wing.reference_area_m2)),
                     "lifting_line_lift_on_mesh_n": lift,
                     "field_integral_relative_error": float(m["skin_force_z_n"] / lift - 1.0),
                     "within_limit": bool(m["max_deflection_mm"] <= p.deflection_limit_mm)})
        # chordwise distribution of the settled field at the mesh's middle row of triangles
        tri = sim.skin_forces.triangles
        cen = pos[tri].mean(axis=1)
        ymid = np.median(cen[:, 1])
        row = np.abs(cen[:, 1] - cen[np.argmin(np.abs(cen[:, 1] - ymid)), 1]) < 1e-9
        order = np.argsort(cen[row, 0])
        pressure_cols["x_over_c"] = (cen[row, 0][order] + 0.5 * wing.chord_m) / wing.chord_m
        pressure_cols[f"dp_pa_{name}"] = -pr[row][order]
        verts = np.column_stack([pos[:, :2], pos[:, 2] - (p.scene_exaggeration - 1.0) * w])
        scene_frames.append(SceneFrame(float(k), meshes={"skin/fmc": (verts, tri)}))

    return rows, scene_frames, pressure_cols
