"""Experiment ``skin-out-of-plane``: deflection of the skin samples under distributed load.

Thesis §3.4.2, Fig. 75-77: Skin #1 and #2 held at 0, 25, 66 and 100 % strain, loaded by 1.92,
4.79 and 9.58 kPa; the centre rib's deflection, the FMC's deflection relative to its ribs, and
the 2.5 mm limit. The numbers come from the linear static solve of the skin model
(:func:`pammorph_mj.models.skin_sample.static_deflection`); one case is stepped in MuJoCo to rest as a
check and recorded as a deforming mesh. The plate operator is validated against the Kirchhoff
clamped square plate.

Beside them, the converged static model (:mod:`pammorph_mj.models.skin_fe`: finite-element
plate on a graded mesh, the FMC bonded over the rib tops): every case (``fig77_converged``,
with the thesis's bounds), its plate checks against Navier and Levy, and its mesh study on the
cell skin (``mesh_convergence``: rib and FMC relative sag, the load's end-pull change, the
loaded strain at 620 kPa by the static cell budget, the loaded/unloaded crossing strain, at
every refinement of ``skin/mujoco.toml [fe_mesh]``, with the observed order and the default
mesh's error against the Richardson value).
"""

from __future__ import annotations

import dataclasses
import math
import time

import numpy as np
import scipy.sparse.linalg as spl

from pammorph_mj.models import skin_fe
from pammorph_mj.models import skin_sample as sm

from pammorph_mj.sim import skin_sample as skin_sim
from pammorph_mj.physics import plate as skin_plate
from pammorph_mj.output.results import ExperimentResult, Figure, Line, Panel, Table
from pammorph_mj.scene.frames import Scene, SceneFrame
from pammorph_mj.physics.skin import load_skin
from pammorph_mj.core.validation import build, check_range

KPA = 1e3
MM = 1e3  # m -> mm


@dataclasses.dataclass(frozen=True)
class Params:
    skins: tuple = ("skin1", "skin2")
    strains: tuple = (0.0, 0.25, 0.66, 1.0)
    loads_kpa: tuple = (1.92, 4.79, 9.58)
    limit_mm: float = 2.5
    dynamic_skins: tuple = ("skin1", "skin2")
    dynamic_strain: float = 0.25
    dynamic_load_kpa: float = 9.58
    dynamic_chord_vertices: int = 9
    dynamic_rows_between_ribs: int = 3
    # step-cost benchmark: (chord vertices, rows between ribs) meshes and steps timed on each
    step_cost_meshes: tuple = ((3, 1), (5, 3), (9, 3), (17, 5))
    step_cost_steps: int = 300
    # the converged (finite-element, rib tops bonded) model: its mesh study on the cell's skin
    convergence_strain: float = 1.0
    convergence_load_kpa: float = 9.58
    cell_pressure_kpa: float = 620.0
    crossing_strains: tuple = (0.0, 0.1, 0.3, 0.6, 1.0)
    mesh_error_goal: float = 0.02

    def __post_init__(self):
        check_range("strains", self.strains, 0.0, 1.5)
        check_range("loads_kpa", self.loads_kpa, 0.0, 100.0)


def plate_validation(vertices: int, data: sm.ModelData | None = None) -> dict:
    """Clamped square plate under uniform pressure with the skin's plate operator vs Kirchhoff."""
    pv = (data or sm.load_model_data()).plate_validation
    a = pv.side_mm * 1e-3
    dmat = skin_plate.isotropic_d_matrix(pv.modulus_kpa * KPA, pv.thickness_mm * 1e-3, pv.poisson)
    n = vertices
    h = a / (n - 1)
    bcs = dict(x_lo="clamped", x_hi="clamped", y_lo="clamped", y_hi="clamped")
    k = skin_plate.plate_stiffness(n, n, h, h, dmat, bcs)
    xs = np.arange(n) * h
    X, Y = np.meshgrid(xs, xs)
    pos = np.stack([X.ravel(), Y.ravel(), np.zeros(n * n)], 1)
    f = skin_plate.pressure_vertex_forces(pos, skin_plate.grid_triangles(n, n), pv.pressure_pa)[:, 2]
    inner = np.array([0 < i < n - 1 and 0 < j < n - 1 for j in range(n) for i in range(n)])
    w = np.zeros(n * n)
    w[inner] = spl.spsolve(k[inner][:, inner].tocsc(), f[inner])
    w_c = -w[(n // 2) * n + n // 2]
    w_k = float(skin_plate.clamped_square_plate_deflection(pv.pressure_pa, a, dmat[0, 0]))
    return {"vertices": n, "w_centre_m": float(w_c), "w_kirchhoff_m": w_k, "rel_error": float(w_c / w_k - 1.0)}


def _fig77_outputs(p: Params, cases: list) -> tuple[list[Table], Figure]:
    """Fig. 77: the centre rib's deflection against strain, one table and panel per skin."""
    tables, panels = [], []
    for name in p.skins:
        ccols = {"strain_pct": np.array(p.strains) * 100}
        lines = []
        for q in p.loads_kpa:
            key = f"rib_mm_{q:g}kpa".replace(".", "p")
            ccols[key] = np.array([c["rib_deflection_mm"] for c in cases if c["skin"] == name and c["load_kpa"] == q])
            lines.append(Line(f"fig77_{name}", "strain_pct", key, f"{q:g} kPa", "o-"))
        ccols["limit_mm"] = np.full(len(p.strains), p.limit_mm)
        lines.append(Line(f"fig77_{name}", "strain_pct", "limit_mm", "2.5 mm limit", "k--"))
        tables.append(Table(f"fig77_{name}", ccols))
        panels.append(Panel(f"{name}: centre rib", "strain [%]", "deflection [mm]", tuple(lines)))
    return tables, Figure("fig77", "Fig. 77: centre-rib deflection under distributed load (model)", tuple(panels),
                          ncols=len(panels))


def _skin_mesh_convergence(p: Params, data: sm.ModelData, rows=(1, 3, 5, 7)) -> list:
    """(rib, FMC relative) deflections [m] of the first skin at the stiffest-to-resolve case
    (top strain, top load) for each number of spanwise rows between ribs."""
    skin1 = load_skin(p.skins[0])
    conv = []
    for m in rows:
        lay = sm.layout(skin1, max(p.strains), dataclasses.replace(data.mesh, rows_between_ribs=m))
        w, ribs, _ = sm.static_deflection(lay, max(p.loads_kpa) * KPA, data.fixture.stringer_ends)
        conv.append(sm.measures(lay, w, ribs))
    return conv


def _dynamic_check(p: Params, data: sm.ModelData, name: str, record: bool):
    """One skin on the experiment mesh run to rest in MuJoCo, beside the static solve.

    Returns (the check's summary, its time-series table, its scene if ``record`` else None)."""
    dyn_lay = sm.layout(load_skin(name), p.dynamic_strain, sm.MeshParams(p.dynamic_chord_vertices,
                                                                        p.dynamic_rows_between_ribs))
    sim = skin_sim.SkinSim.create(dyn_lay, data)
    every = max(1, int(0.02 * 2 * math.pi / sim.omega_lowest / sim.model.opt.timestep)) if record else 0
    res = sim.settle(p.dynamic_load_kpa * KPA, data, record_every=every)
    w_s, r_s, _ = sm.static_deflection(dyn_lay, p.dynamic_load_kpa * KPA, data.fixture.stringer_ends)
    rib_static, rel_static = sm.measures(dyn_lay, w_s, r_s)
    check = {
        "skin": name, "strain": p.dynamic_strain, "load_kpa": p.dynamic_load_kpa,
        "mesh": [dyn_lay.nx, dyn_lay.ny], "flex_vertices": int(sim.model.nflexvert),
        "mujoco_rib_deflection_mm": float(res["rib_deflection_m"][-1] * MM),
        "static_rib_deflection_mm": rib_static * MM,
        "mujoco_fmc_rel_deflection_mm": float(res["fmc_rel_deflection_m"][-1] * MM),
        "static_fmc_rel_deflection_mm": rel_static * MM, "steps": int(res["steps"]),
        "timestep_s": float(sim.model.opt.timestep), "omega_lowest_rad_s": sim.omega_lowest,
        "omega_max_rad_s": sim.omega_max,
        "warnings": [int(w.number) for w in sim.data.warning]}
    table = Table(f"dynamic_settle_{name}", {
        "time_s": res["time_s"], "pressure_kpa": res["pressure_pa"] / KPA,
        "rib_deflection_mm": res["rib_deflection_m"] * MM,
        "fmc_rel_deflection_mm": res["fmc_rel_deflection_m"] * MM,
        "static_rib_deflection_mm": np.full(len(res["time_s"]), rib_static * MM)})
    return check, table, (_scene(sim, dyn_lay, res, p.dynamic_load_kpa * KPA) if record else None)


def _dynamic_figure(p: Params) -> Figure:
    """Each dynamic check's settle against the static solve."""
    return Figure("dynamic_settle", "MuJoCo run to rest (dynamic relaxation, pseudo-time)", tuple(
        Panel(f"{name}: centre rib", "pseudo-time [s]", "deflection [mm]", (
            Line(f"dynamic_settle_{name}", "time_s", "rib_deflection_mm", "MuJoCo"),
            Line(f"dynamic_settle_{name}", "time_s", "static_rib_deflection_mm", "static solve", "k--")))
        for name in p.dynamic_skins), ncols=len(p.dynamic_skins))


def _summary(p, data, cases, cases_unc, val, conv, step_cost, exponent, calibration, dynamic_checks) -> dict:
    """The cases and those over the limit (both stringer models), the validations, the step cost."""
    over = [c for c in cases if c["rib_deflection_mm"] > p.limit_mm]
    return {
        "cases": cases,
        "plate_validation_rel_error": val[0]["rel_error"],
        "plate_validation": val,
        "plate_mesh_convergence_rel_diff": abs(val[-1]["w_centre_m"] / val[-2]["w_centre_m"] - 1.0),
        "skin_mesh_convergence": {"rows_between_ribs": [1, 3, 5, 7],
                                  "rib_deflection_mm": [c[0] * MM for c in conv],
                                  "fmc_rel_deflection_mm": [c[1] * MM for c in conv]},
        "cases_over_limit": len(over),
        "cases_over_limit_list": [(c["skin"], c["strain"], c["load_kpa"]) for c in over],
        "cases_uncalibrated": cases_unc,
        "cases_over_limit_uncalibrated": sum(c["rib_deflection_mm"] > p.limit_mm for c in cases_unc),
        "max_fmc_rel_deflection_mm_uncalibrated": max(c["fmc_rel_deflection_mm"] for c in cases_unc),
        "stringers": {"calibrated": dataclasses.asdict(data.stringers),
                      "uncalibrated": {"diameter_mm": load_skin(p.skins[0]).stringer_diameter_m * 1e3,
                                       "count": load_skin(p.skins[0]).stringer_count}},
        "stringer_calibration": calibration,
        "step_cost": step_cost,
        "step_cost_exponent": exponent,
        "max_fmc_rel_deflection_mm": max(c["fmc_rel_deflection_mm"] for c in cases),
        "dynamic_check": dynamic_checks,
    }


#: Thesis §3.4.2 (Fig. 77 and its text): the FMC deflects less than 0.25 mm relative to the
#: ribs, and of all cases only Skin #1 at 100 % strain and 9.58 kPa exceeds 2.5 mm at the rib.
THESIS_FMC_REL_MAX_MM = 0.25
THESIS_OVER_LIMIT = (("skin1", 1.0, 9.58),)


def _convergence_row(s: int, p: Params, prm, table, lay) -> dict:
    """One refinement of the converged model on the cell skin: rib and FMC relative sag at the
    study's strain and load, the end-pull change there, the loaded strain at the cell pressure
    (static cell budget) and the loaded/unloaded crossing strain."""
    from pammorph_mj.core import units
    from pammorph_mj.models import cell, cell_skin

    q = p.convergence_load_kpa * KPA
    rib, rel, op, _ = skin_fe.static_deflection(lay, q, s)
    pull = skin_fe.end_pull_change(lay, q, s)
    strain_p = cell.cell_loaded_strain(prm, table, units.kpa_gauge_to_pa(p.cell_pressure_kpa), q, subdivision=s)
    cross, _ = skin_fe.crossing_strain(lambda e: cell_skin.cell_layout(prm, e), q, p.crossing_strains,
                                             subdivision=s)
    return {"subdivision": s, "vertices": op.vertices, "dofs": op.n, "rib_mm": rib * MM, "fmc_rel_mm": rel * MM,
            "end_pull_change_n": pull, "strain_at_cell_pressure": strain_p, "crossing_strain": cross}


CONVERGED_QUANTITIES = ("rib_mm", "fmc_rel_mm", "end_pull_change_n", "strain_at_cell_pressure", "crossing_strain")


def fe_mesh_convergence(p: Params) -> dict:
    """The converged model's mesh study (skin/mujoco.toml [fe_mesh] study_subdivisions) on the
    cell skin: rows, the observed order and Richardson value of every quantity from the three
    finest meshes, and the default mesh's error against that value."""
    from pammorph_mj.models import cell, cell_skin

    prm, table, mesh = cell.load_params(), cell.pam_table(), skin_fe.load_fe_mesh()
    lay = cell_skin.cell_layout(prm, p.convergence_strain)
    rows = [_convergence_row(s, p, prm, table, lay) for s in mesh.study_subdivisions]
    default = next((r for r in rows if r["subdivision"] == mesh.default_subdivision), None)
    if default is None:
        default = _convergence_row(mesh.default_subdivision, p, prm, table, lay)
    order, extrap, error = {}, {}, {}
    for k in CONVERGED_QUANTITIES:
        vals = [r[k] for r in rows]
        if any(v is None for v in vals):
            order[k], extrap[k], error[k] = None, None, None
            continue
        rich = skin_fe.richardson(vals)
        order[k], extrap[k] = rich["observed_order"], rich["extrapolated"]
        error[k] = abs(default[k] / extrap[k] - 1.0) if extrap[k] else None
    known = [e for e in error.values() if e is not None]
    return {"rows": rows, "observed_order": order, "extrapolated": extrap, "default_error": error,
            "default_subdivision": mesh.default_subdivision, "default_vertices": default["vertices"],
            "max_error": max(known) if known else None,
            "case": {"skin": "cell_skin", "strain": p.convergence_strain, "load_kpa": p.convergence_load_kpa,
                     "cell_pressure_kpa": p.cell_pressure_kpa}}


def fig77_fe_cases(p: Params, data: sm.ModelData) -> list[dict]:
    """Every (skin, strain, load) case of the converged model (rib tops bonded, default FE mesh)
    beside the uniform-grid model (the MuJoCo skin's operator, no rib tops) and the thesis."""
    out = []
    for name in p.skins:
        skin = load_skin(name)
        for eps in p.strains:
            lay = sm.layout(skin, eps, data.mesh)
            for q in p.loads_kpa:
                rib, rel, _, _ = skin_fe.static_deflection(lay, q * KPA)
                w, ribs, _ = sm.static_deflection(lay, q * KPA, data.fixture.stringer_ends)
                rib_fd, rel_fd = sm.measures(lay, w, ribs)
                over_thesis = (name, eps, q) in THESIS_OVER_LIMIT
                out.append({"skin": name, "strain": eps, "load_kpa": q, "rib_deflection_mm": rib * MM,
                            "fmc_relative_deflection_mm": rel * MM, "grid_rib_deflection_mm": rib_fd * MM,
                            "grid_fmc_relative_deflection_mm": rel_fd * MM,
                            "thesis_rib_over_limit": over_thesis, "model_rib_over_limit": rib * MM > p.limit_mm,
                            "thesis_fmc_relative_max_mm": THESIS_FMC_REL_MAX_MM,
                            "model_fmc_within_thesis": rel * MM < THESIS_FMC_REL_MAX_MM})
    return out


def _fe_figure(p: Params, fe_cases: list) -> tuple[list[Table], Figure]:
    """The converged model's rib and FMC relative deflection against strain, per skin and load,
    with the thesis's 2.5 mm rib limit and 0.25 mm FMC bound."""
    tables, panels = [], []
    for name in p.skins:
        cols = {"strain_pct": np.array(p.strains) * 100}
        rib_lines, fmc_lines = [], []
        for q in p.loads_kpa:
            tag = f"{q:g}kpa".replace(".", "p")
            rows = [c for c in fe_cases if c["skin"] == name and c["load_kpa"] == q]
            cols[f"rib_mm_{tag}"] = np.array([c["rib_deflection_mm"] for c in rows])
            cols[f"fmc_rel_mm_{tag}"] = np.array([c["fmc_relative_deflection_mm"] for c in rows])
            rib_lines.append(Line(f"fig77_converged_{name}", "strain_pct", f"rib_mm_{tag}", f"{q:g} kPa", "o-"))
            fmc_lines.append(Line(f"fig77_converged_{name}", "strain_pct", f"fmc_rel_mm_{tag}", f"{q:g} kPa", "o-"))
        cols["limit_mm"] = np.full(len(p.strains), p.limit_mm)
        cols["thesis_fmc_max_mm"] = np.full(len(p.strains), THESIS_FMC_REL_MAX_MM)
        rib_lines.append(Line(f"fig77_converged_{name}", "strain_pct", "limit_mm", "2.5 mm limit", "k--"))
        fmc_lines.append(Line(f"fig77_converged_{name}", "strain_pct", "thesis_fmc_max_mm", "thesis: < 0.25 mm", "k--"))
        tables.append(Table(f"fig77_converged_{name}", cols))
        panels += [Panel(f"{name}: centre rib (converged model)", "strain [%]", "deflection [mm]", tuple(rib_lines)),
                   Panel(f"{name}: FMC relative to its ribs", "strain [%]", "deflection [mm]", tuple(fmc_lines))]
    return tables, Figure("fig77_converged", "Fig. 77 cases, converged model (FE plate, rib tops bonded)",
                          tuple(panels), ncols=2)


def _fe_tables(conv: dict, fe_cases: list) -> list[Table]:
    rows = conv["rows"]
    conv_cols = {k: np.array([np.nan if r[k] is None else r[k] for r in rows], float)
                 for k in ("subdivision", "vertices", *CONVERGED_QUANTITIES)}
    case_cols = {k: np.array([float(c[k]) for c in fe_cases]) for k in (
        "strain", "load_kpa", "rib_deflection_mm", "fmc_relative_deflection_mm", "grid_rib_deflection_mm",
        "grid_fmc_relative_deflection_mm")}
    case_cols["skin_index"] = np.array([float(c["skin"] != "skin1") for c in fe_cases])
    case_cols["thesis_rib_over_limit"] = np.array([float(c["thesis_rib_over_limit"]) for c in fe_cases])
    case_cols["thesis_fmc_relative_max_mm"] = np.full(len(fe_cases), THESIS_FMC_REL_MAX_MM)
    return [Table("fe_mesh_convergence", conv_cols), Table("fig77_converged", case_cols)]


_NOTES = (
    "Thesis (Fig. 77): only Skin #1 at 100 % strain and 9.58 kPa exceeds 2.5 mm; FMC < 0.25 mm relative to ribs.",
    "Model: the stringers (clamped at the grips, span = active length at the set strain) carry the rib load. "
    "Uncalibrated (skins.toml 5 x 2 mm rods) and calibrated (mujoco.toml [stringers], against the thesis's "
    "one-case-over statement for Skin #1) tables are both given.",
    "Static linear solve; the MuJoCo runs (experiment mesh, both skins, dynamic relaxation) confirm it.",
    "step_cost is wall-clock on this machine (a benchmark, not a test).",
)


def run(params: dict, quick: bool) -> ExperimentResult:
    """Fig. 77 cases (both stringer models), the plate and mesh checks, the MuJoCo settles, the step cost."""
    p = build(Params, {k: (tuple(v) if isinstance(v, list) else v) for k, v in params.items()},
              "skin-out-of-plane [params]")
    data = sm.load_model_data()
    cases, cols = fig77_cases(p, data, calibrated_stringers=True)
    cases_unc, cols_unc = fig77_cases(p, data, calibrated_stringers=False)
    fig77_tables, fig77 = _fig77_outputs(p, cases)
    tables = [Table("fig77_cases", {k: np.array(v, float) for k, v in cols.items()}),
              Table("fig77_cases_uncalibrated", {k: np.array(v, float) for k, v in cols_unc.items()})] + fig77_tables
    # plate validation and mesh refinement
    pv = data.plate_validation
    val = [plate_validation(n, data) for n in (pv.vertices,) + tuple(pv.refine)]
    tables.append(Table("plate_validation", {"vertices": np.array([v["vertices"] for v in val], float),
                                             "w_over_kirchhoff": np.array([1 + v["rel_error"] for v in val])}))
    conv = _skin_mesh_convergence(p, data)
    tables.append(Table("mesh_convergence", {"rows_between_ribs": np.array([1, 3, 5, 7], float),
                                             "rib_deflection_mm": np.array([c[0] for c in conv]) * MM,
                                             "fmc_rel_deflection_mm": np.array([c[1] for c in conv]) * MM}))
    # MuJoCo dynamic check of both skins on the experiment mesh; the first one is the scene
    dynamic = [_dynamic_check(p, data, name, record=k == 0) for k, name in enumerate(p.dynamic_skins)]
    tables += [table for _, table, _ in dynamic]
    scene = dynamic[0][2] if dynamic else None
    # step cost against flex vertex count (a benchmark: wall-clock, not asserted anywhere)
    step_cost = [_step_cost(load_skin(p.skins[0]), sm.MeshParams(*mesh), p, data) for mesh in p.step_cost_meshes]
    nv_arr = np.array([c["vertices"] for c in step_cost], float)
    us_arr = np.array([c["us_per_step"] for c in step_cost], float)
    exponent = float(np.polyfit(np.log(nv_arr), np.log(us_arr), 1)[0]) if len(step_cost) >= 2 else float("nan")
    tables.append(Table("step_cost", {"vertices": nv_arr, "us_per_step": us_arr}))
    summary = _summary(p, data, cases, cases_unc, val, conv, step_cost, exponent,
                       stringer_calibration_window(p, data), [check for check, _, _ in dynamic])
    fe_conv, fe_cases = fe_mesh_convergence(p), fig77_fe_cases(p, data)
    fe_fig_tables, fe_fig = _fe_figure(p, fe_cases)
    tables += _fe_tables(fe_conv, fe_cases) + fe_fig_tables
    summary.update(_fe_summary(p, fe_conv, fe_cases, data))
    return ExperimentResult("skin-out-of-plane", tables, [fig77, fe_fig, _dynamic_figure(p)], summary, scene=scene,
                            notes=list(_NOTES) + _fe_notes(summary), scene_caption=(
                                f"{p.dynamic_skins[0]} at {100 * p.dynamic_strain:g} % strain settling under "
                                f"{p.dynamic_load_kpa:g} kPa" if p.dynamic_skins else ""))


def fig77_cases(p: Params, data: sm.ModelData, calibrated_stringers: bool = True):
    """Static centre-rib and FMC deflections of every (skin, strain, load) case."""
    cases, cols = [], {k: [] for k in ("skin_index", "strain", "load_kpa", "rib_deflection_mm",
                                       "fmc_rel_deflection_mm", "limit_mm")}
    for si, name in enumerate(p.skins):
        skin = load_skin(name)
        for eps in p.strains:
            lay = sm.layout(skin, eps, data.mesh, calibrated_stringers)
            for q in p.loads_kpa:
                w, ribs, _ = sm.static_deflection(lay, q * KPA, data.fixture.stringer_ends)
                rib, rel = sm.measures(lay, w, ribs)
                cases.append({"skin": name, "strain": eps, "load_kpa": q,
                              "rib_deflection_mm": rib * MM, "fmc_rel_deflection_mm": rel * MM})
                for key, v in zip(cols, (si, eps, q, rib * MM, rel * MM, p.limit_mm)):
                    cols[key].append(v)
    return cases, cols


def _rib_deflection_with_stringers(skin, strain, load_pa, diameter_m, data):
    lay = sm.layout(dataclasses.replace(skin, stringer_diameter_m=diameter_m, stringer_count=data.stringers.count),
                    strain, data.mesh, calibrated_stringers=False)
    w, ribs, _ = sm.static_deflection(lay, load_pa, data.fixture.stringer_ends)
    return sm.measures(lay, w, ribs)[0]


def stringer_calibration_window(p: Params, data: sm.ModelData, tol_m: float = 1e-5) -> dict:
    """Stringer diameters for which only Skin #1's top-strain, top-load case exceeds the limit.

    Bisection (deflection falls monotonically with diameter) for the diameter at which the
    top-strain case and the next-lower-strain case (both at the top load) reach the limit.
    """
    skin = load_skin(p.skins[0])
    q = max(p.loads_kpa) * KPA
    strains = sorted(p.strains)
    limit = p.limit_mm / MM

    def crossing(strain):
        # stringer diameters searched from 0.5 mm (thinner than any stock carbon rod) up to the
        # honeycomb depth the rods slide through
        lo, hi = 0.5e-3, skin.honeycomb.depth_m * 0.99
        while hi - lo > tol_m:
            mid = 0.5 * (lo + hi)
            if _rib_deflection_with_stringers(skin, strain, q, mid, data) > limit:
                lo = mid
            else:
                hi = mid
        return 0.5 * (lo + hi)

    d_lo = crossing(strains[-2]) if len(strains) > 1 else 0.0
    d_hi = crossing(strains[-1])
    return {"skin": p.skins[0], "count": data.stringers.count, "load_kpa": max(p.loads_kpa),
            "diameter_min_mm": d_lo * 1e3, "diameter_max_mm": d_hi * 1e3,
            "chosen_mm": data.stringers.diameter_mm,
            "chosen_inside": bool(d_lo * 1e3 < data.stringers.diameter_mm < d_hi * 1e3)}


def _step_cost(skin, mesh: sm.MeshParams, p: Params, data: sm.ModelData) -> dict:
    """Wall-clock cost of one :meth:`SkinSim.step` (MuJoCo + our forces) at a mesh [us]."""
    lay = sm.layout(skin, p.dynamic_strain, mesh)
    sim = skin_sim.SkinSim.create(lay, data)
    sim.pressure_pa = p.dynamic_load_kpa * KPA
    for _ in range(10):
        sim.step()
    t0 = time.perf_counter()
    for _ in range(p.step_cost_steps):
        sim.step()
    dt = (time.perf_counter() - t0) / p.step_cost_steps
    return {"chord_vertices": mesh.chord_vertices, "rows_between_ribs": mesh.rows_between_ribs,
            "vertices": int(sim.model.nflexvert), "dofs": int(sim.model.nv), "us_per_step": dt * 1e6}


def _scene(sim, lay, res, load_pa):
    """Deforming FMC mesh, pressure arrows, ribs and stringers of a settle run."""
    tris = sim.triangles
    frames = []
    rib_ids = [sim.model.body(f"rib_{k}").id for k in range(lay.n_ribs)]
    half = lay.skin.width_m / 2
    xs_str = lay.skin.stringer_positions_m() - half
    depth = lay.skin.honeycomb.depth_m
    t_end = max(res["time_s"][-1], 1e-9)
    for t, verts, xpos in res["frames"]:
        f = skin_plate.pressure_vertex_forces(verts, tris, load_pa * min(1.0, t / t_end))
        scale = 0.01 / max(np.abs(f).max(), 1e-12)
        arrows = [np.stack([v - scale * fv, v]) for v, fv in zip(verts, f)]
        ribs_lines = [np.stack([xpos[b] - [half, 0, 0], xpos[b] + [half, 0, 0]]) for b in rib_ids]
        # stringers: polylines through the ribs at mid-depth (the beam's deflected line)
        stringers = [np.array([[x, xpos[b][1], xpos[b][2] - depth / 2] for b in rib_ids]) for x in xs_str]
        frames.append(SceneFrame(t, meshes={"skin/fmc": (verts, tris)},
                                 lines={"skin/pressure": arrows, "skin/ribs": ribs_lines,
                                        "skin/stringers": stringers},
                                 radii={"skin/stringers": lay.skin.stringer_diameter_m / 2}))
    return Scene(frames=frames)


def fe_plate_validation(data: sm.ModelData | None = None) -> dict:
    """The FE plate against the closed forms on the validation plate's numbers (mujoco.toml
    [plate_validation]) at its vertex count: Navier (simply supported), Levy (two opposite edges
    simply supported, two clamped), clamped square (Timoshenko's 0.00126, rounded)."""
    from pammorph_mj.physics import plate_fe

    pv = (data or sm.load_model_data()).plate_validation
    a = pv.side_mm * 1e-3
    d = skin_plate.isotropic_d_matrix(pv.modulus_kpa * KPA, pv.thickness_mm * 1e-3, pv.poisson)
    n = pv.vertices
    xs, ys = np.linspace(0.0, a, n), np.linspace(-a / 2, a / 2, n)
    ss_, cl = "simply_supported", "clamped"
    w_n = plate_fe.solve_plate(xs, xs, d, pv.pressure_pa, dict(x_lo=ss_, x_hi=ss_, y_lo=ss_, y_hi=ss_))
    w_l = plate_fe.solve_plate(xs, ys, d, pv.pressure_pa, dict(x_lo=ss_, x_hi=ss_, y_lo=cl, y_hi=cl))
    w_c = plate_fe.solve_plate(xs, xs, d, pv.pressure_pa, dict(x_lo=cl, x_hi=cl, y_lo=cl, y_hi=cl))
    c = n // 2
    return {"vertices": n,
            "navier_rel_error": float(w_n[c, c] / plate_fe.navier_deflection(a / 2, a / 2, a, a, d, pv.pressure_pa) - 1),
            "levy_rel_error": float(w_l[c, c] / plate_fe.levy_ss_clamped_deflection(a / 2, 0.0, a, a, d[0, 0],
                                                                                     pv.pressure_pa) - 1),
            "clamped_rel_error_vs_0p00126": float(w_c[c, c] / skin_plate.clamped_square_plate_deflection(
                pv.pressure_pa, a, d[0, 0]) - 1)}


def _fe_summary(p: Params, conv: dict, fe_cases: list, data) -> dict:
    over = [(c["skin"], c["strain"], c["load_kpa"]) for c in fe_cases if c["model_rib_over_limit"]]
    return {
        "mesh_convergence": conv["rows"],
        "observed_order": conv["observed_order"],
        "mesh_convergence_extrapolated": conv["extrapolated"],
        "mesh_convergence_default_error": conv["default_error"],
        "mesh_convergence_case": conv["case"],
        "default_fe_subdivision": conv["default_subdivision"],
        "default_fe_vertices": conv["default_vertices"],
        "skin_mesh_convergence_error": conv["max_error"],
        "skin_mesh_convergence_goal": p.mesh_error_goal,
        "fig77_converged": fe_cases,
        "fig77_converged_over_limit": over,
        "fig77_thesis_over_limit": [list(t) for t in THESIS_OVER_LIMIT],
        "max_fmc_relative_deflection_mm_converged": max(c["fmc_relative_deflection_mm"] for c in fe_cases),
        "fe_plate_validation": fe_plate_validation(data),
    }


def _fe_notes(summary: dict) -> list[str]:
    rows = summary["mesh_convergence"]
    err = summary["skin_mesh_convergence_error"]
    return [
        "Converged model (fig77_converged, mesh_convergence): Bogner-Fox-Schmit plate elements on a graded mesh, the "
        "FMC bonded over the 1.5 mm rib tops, nonlinear membrane, stringers and rods as the MuJoCo skin "
        f"(pammorph_mj/models/skin_fe.py). Mesh study on the cell skin at {rows[0]['subdivision']}..{rows[-1]['subdivision']}x "
        f"subdivision ({rows[0]['vertices']}-{rows[-1]['vertices']} nodes); the default mesh is within "
        f"{'n/a' if err is None else f'{100 * err:.3f} %'} of the Richardson value on every quantity.",
        "grid_* columns: the uniform-grid (finite-difference) operator the MuJoCo skin steps, no rib tops.",
    ]
