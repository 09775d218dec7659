"""Experiment ``skin-out-of-plane``: deflection of the skin samples under distributed load.

Thesis §3.4.2, Fig. 75-77: Skin #1 and #2 held at 0, 25, 66 and 100 % strain, loaded by 1.92,
4.79 and 9.58 kPa; the centre rib's deflection, the FMC's deflection relative to its ribs, and
the 2.5 mm limit. The numbers come from the linear static solve of the skin model
(:func:`pammorph_mj.skin_model.static_deflection`); one case is stepped in MuJoCo to rest as a
check and recorded as a deforming mesh. The plate operator is validated against the Kirchhoff
clamped square plate.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import scipy.sparse.linalg as spl

from pammorph_mj import skin_model as sm
from pammorph_mj import skin_plate
from pammorph_mj.results import ExperimentResult, Figure, Line, Panel, Scene, SceneFrame, Table
from pammorph_mj.skin import load_skin
from pammorph_mj.validation import build, check_range

KPA = 1e3
MM = 1e3  # m -> mm


@dataclasses.dataclass(frozen=True)
class Params:
    skins: tuple = ("skin1", "skin2")
    strains: tuple = (0.0, 0.25, 0.66, 1.0)
    loads_kpa: tuple = (1.92, 4.79, 9.58)
    limit_mm: float = 2.5
    dynamic_skin: str = "skin1"
    dynamic_strain: float = 0.25
    dynamic_load_kpa: float = 9.58
    dynamic_chord_vertices: int = 3
    dynamic_rows_between_ribs: int = 1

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


def run(params: dict, quick: bool) -> ExperimentResult:
    p = build(Params, {k: (tuple(v) if isinstance(v, list) else v) for k, v in params.items()},
              "skin-out-of-plane [params]")
    data = sm.load_model_data()
    cases, cols = [], {k: [] for k in ("skin_index", "strain", "load_kpa", "rib_deflection_mm",
                                       "fmc_rel_deflection_mm", "limit_mm")}
    for si, name in enumerate(p.skins):
        skin = load_skin(name)
        for eps in p.strains:
            lay = sm.layout(skin, eps, data.mesh)
            for q in p.loads_kpa:
                w, ribs, _ = sm.static_deflection(lay, q * KPA, data.fixture.stringer_ends)
                rib, rel = sm.measures(lay, w, ribs)
                cases.append({"skin": name, "strain": eps, "load_kpa": q,
                              "rib_deflection_mm": rib * MM, "fmc_rel_deflection_mm": rel * MM})
                for key, v in zip(cols, (si, eps, q, rib * MM, rel * MM, p.limit_mm)):
                    cols[key].append(v)
    tables = [Table("fig77_cases", {k: np.array(v, float) for k, v in cols.items()})]
    panels = []
    for si, name in enumerate(p.skins):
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
    figures = [Figure("fig77", "Fig. 77: centre-rib deflection under distributed load (model)", tuple(panels),
                      ncols=len(panels))]

    # plate validation and mesh refinement
    pv = data.plate_validation
    val = [plate_validation(n, data) for n in (pv.vertices,) + tuple(pv.refine)]
    tables.append(Table("plate_validation", {"vertices": np.array([v["vertices"] for v in val], float),
                                             "w_over_kirchhoff": np.array([1 + v["rel_error"] for v in val])}))
    # skin mesh convergence (spanwise rows) at the stiffest-to-resolve case
    skin1 = load_skin(p.skins[0])
    conv = []
    for m in (1, 3, 5, 7):
        lay = sm.layout(skin1, max(p.strains), dataclasses.replace(data.mesh, rows_between_ribs=m))
        w, ribs, _ = sm.static_deflection(lay, max(p.loads_kpa) * KPA, data.fixture.stringer_ends)
        conv.append(sm.measures(lay, w, ribs))
    tables.append(Table("mesh_convergence", {"rows_between_ribs": np.array([1, 3, 5, 7], float),
                                             "rib_deflection_mm": np.array([c[0] for c in conv]) * MM,
                                             "fmc_rel_deflection_mm": np.array([c[1] for c in conv]) * MM}))

    # MuJoCo dynamic check and scene
    dyn_lay = sm.layout(load_skin(p.dynamic_skin), p.dynamic_strain,
                        sm.MeshParams(p.dynamic_chord_vertices, p.dynamic_rows_between_ribs))
    sim = sm.SkinSim.create(dyn_lay, data)
    res = sim.settle(p.dynamic_load_kpa * KPA, data, record_every=max(1, int(0.02 / sim.model.opt.timestep)))
    w_s, r_s, _ = sm.static_deflection(dyn_lay, p.dynamic_load_kpa * KPA)
    rib_static, rel_static = sm.measures(dyn_lay, w_s, r_s)
    warnings = [int(sim.data.warning[i].number) for i in range(len(sim.data.warning))]
    tables.append(Table("dynamic_settle", {"time_s": res["time_s"], "pressure_kpa": res["pressure_pa"] / KPA,
                                           "rib_deflection_mm": res["rib_deflection_m"] * MM,
                                           "fmc_rel_deflection_mm": res["fmc_rel_deflection_m"] * MM}))
    figures.append(Figure("dynamic_settle", "MuJoCo run to rest (dynamic relaxation, pseudo-time)", (
        Panel("centre rib", "time [s]", "deflection [mm]", (
            Line("dynamic_settle", "time_s", "rib_deflection_mm", "MuJoCo"),)),)))
    tris = sim.triangles
    frames = []
    rib_ids = [sim.model.body(f"rib_{k}").id for k in range(dyn_lay.n_ribs)]
    for t, verts, xpos in res["frames"]:
        f = skin_plate.pressure_vertex_forces(verts, tris, p.dynamic_load_kpa * KPA * min(1.0, t / max(res["time_s"][-1], 1e-9)))
        scale = 0.01 / max(np.abs(f).max(), 1e-12)
        arrows = [np.stack([v - scale * fv, v]) for v, fv in zip(verts, f)]
        ribs_lines = [np.stack([xpos[b] - [dyn_lay.skin.width_m / 2, 0, 0], xpos[b] + [dyn_lay.skin.width_m / 2, 0, 0]])
                      for b in rib_ids]
        frames.append(SceneFrame(t, meshes={"skin/fmc": (verts, tris)},
                                 lines={"skin/pressure": arrows, "skin/ribs": ribs_lines}))
    scene = Scene(frames=frames)

    over = [c for c in cases if c["rib_deflection_mm"] > p.limit_mm]
    summary = {
        "cases": cases,
        "plate_validation_rel_error": val[0]["rel_error"],
        "plate_validation": val,
        "plate_mesh_convergence_rel_diff": abs(val[-1]["w_centre_m"] / val[-2]["w_centre_m"] - 1.0),
        "skin_mesh_convergence": {"rows_between_ribs": [1, 3, 5, 7],
                                  "rib_deflection_mm": [c[0] * MM for c in conv],
                                  "fmc_rel_deflection_mm": [c[1] * MM for c in conv]},
        "cases_over_limit": len(over),
        "max_fmc_rel_deflection_mm": max(c["fmc_rel_deflection_mm"] for c in cases),
        "dynamic_check": {"skin": p.dynamic_skin, "strain": p.dynamic_strain, "load_kpa": p.dynamic_load_kpa,
                          "mujoco_rib_deflection_mm": float(res["rib_deflection_m"][-1] * MM),
                          "static_rib_deflection_mm": rib_static * MM,
                          "mujoco_fmc_rel_deflection_mm": float(res["fmc_rel_deflection_m"][-1] * MM),
                          "static_fmc_rel_deflection_mm": rel_static * MM, "steps": int(res["steps"]),
                          "warnings": warnings},
    }
    notes = [
        "Thesis (Fig. 77): only Skin #1 at 100 % strain and 9.58 kPa exceeds 2.5 mm; FMC < 0.25 mm relative to ribs.",
        "Model: the stringers (5 x 2 mm CF rods, chosen sizes, clamped at the grips) carry the rib load; "
        "no calibration to Fig. 77 was done.",
        "Static linear solve; the MuJoCo run (coarse mesh, dynamic relaxation) confirms it.",
    ]
    return ExperimentResult("skin-out-of-plane", tables, figures, summary, scene=scene, notes=notes)
