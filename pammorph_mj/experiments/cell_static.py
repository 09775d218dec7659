"""Experiment ``cell-static``: the morphing cell's strain vs PAM pressure (thesis §3.4.3, Fig. 79).

The supply pressure is stepped from ``p_min_kpa`` to ``p_max_kpa`` gauge and back, the valve
fully open (0 V: port 2 to the supply), each step held until :meth:`CellSimulation.settled`
(every |qvel| below the bound of ``cell.toml [numerics]`` and the PAM pressure at the supply).
Beside it: the quasi-static closed form (Eq. 1 x PAM table = skin budget) with the calibrated
efficiency and without loss (the lossless prediction), and the thesis's two reported points.

``strain`` is the cap displacement from the home pose (x-frame at its 18 deg start, skin at its
9.1 cm rest active length) over 9.1 cm: the thesis's strain, measured from the skin's rest
length. With the PAMs at atmosphere the pre-compressed honeycomb pushes the cap out, so the
rest strain is not zero: 0.056 with the PAMs at atmosphere, 0.151 at the lowest held 70 kPa.

A 3-D scene (rerun ``/scene``) shows the cell stretching: x-frame legs and cap, the PAMs as lines
between their end sites, the 34.3 x 14 cm skin as a mesh whose active region spans root bond
edge to cap edge, a frame every ``scene_frame_s`` of simulated time through every pressure step.

Skin (``skin``): "full" (default) is the skin sample's model on the cell's 12 ribs
(:mod:`pammorph_mj.models.cell_skin`: FMC flex, plate operator, stringers, follower pressure);
"reduced" the one-tendon spring of the skin budget (fast, unloaded only). With the full skin:

* the sweep is run unloaded and under each out-of-plane load of ``load_kpa`` (§3.4.2: 40, 100,
  200 psf = 1.92, 4.79, 9.58 kPa) as a follower pressure on the FMC; at each held pressure the
  centre-rib deflection and the FMC's mid-cell deflection relative to its two ribs
  (:meth:`CellSimulation.skin_deflections`, Fig. 76c's measures) are recorded. The unloaded
  curve is also run with the reduced skin on the same pressures (their difference is the
  full skin's in-plane fidelity). The loaded curves sit above the unloaded one at mid and high
  strain: the model's physics (follower pressure p dV/dL, the operator's in-plane reaction),
  measured term by term in ``mjcf/cell/README.md`` ("Full skin");
* the Fig. 77 cases (``case_strains``, 0 / 25 / 66 / 100 %) come out of the cell: for each load
  the cell is held at the pressure that gives the strain (interpolated on its rising branch,
  refined by holding, searched between ``case_p_min_kpa`` and ``case_p_max_kpa``), and its
  deflections are set beside the static solve of the same skin and layout
  (:func:`pammorph_mj.models.skin_sample.static_deflection` on
  :func:`pammorph_mj.models.cell_skin.cell_layout` at the held strain). A strain the cell does
  not reach in that range is reported as null, never extrapolated;
* the 3-D scene follows the sweep under the largest load and draws the deformed FMC flex
  (``skin/fmc``, coloured by its out-of-plane deflection), the ribs and the stringers.
"""

from __future__ import annotations

import time

import mujoco
import numpy as np

from pammorph_mj.models import cell, cell_skin
from pammorph_mj.models import skin_sample as ss

from pammorph_mj.sim import cell as cell_sim

from pammorph_mj.core import units
from pammorph_mj.output.results import ExperimentResult, Figure, Line, Panel, Table
from pammorph_mj.scene.frames import Scene

THESIS_POINTS = ((585.0, 0.95), (620.0, 1.00))  # §3.4.3: 95 % at 585 kPa, 100 % at slightly over 620 kPa
(P_LO_KPA, E_LO), (P_HI_KPA, E_HI) = THESIS_POINTS
THESIS_LOSS_BELOW_LOSSLESS = 0.15   # §3.4.3: the measured cell sits ~15 % below its lossless prediction
#: §3.4.2, Fig. 77: the 2.5 mm deflection tolerance; the FMC itself deflected less than 0.25 mm, and
#: only one case (100 % strain, 200 psf, Skin #1) exceeded the tolerance (the measured values are
#: in the figure only, not in the text)
RIB_LIMIT_MM, THESIS_FMC_BOUND_MM = 2.5, 0.25


def pressures_up(p_min_kpa: float, p_max_kpa: float, n_points: int) -> np.ndarray:
    """Evenly spaced supply pressures with the thesis's first point (585 kPa) included, increasing."""
    p = np.linspace(p_min_kpa, p_max_kpa, n_points)
    p_thesis = THESIS_POINTS[0][0]
    return np.unique(np.append(p, [p_thesis] if p_min_kpa < p_thesis < p_max_kpa else []))


def sweep(params: cell.CellParams, p_up_kpa, physics_dt_s: float | None = None,
          scene_frame_s: float | None = None, *, skin: str = "full", skin_pressure_pa: float = 0.0) -> dict:
    """Up and back down; returns columns (p_gauge_kpa, strain, pam_force_n, skin_force_n, eps,
    max_speed, settle_s, up; full skin also rib_deflection_m, fmc_rel_deflection_m) and
    ``wall_s``, ``sim_s``, ``warnings``, ``scene`` (a :class:`~pammorph_mj.scene.frames.Scene`
    with a frame every ``scene_frame_s``, or None) and ``sim`` (the simulation, at the last
    held point)."""
    sim = cell_sim.CellSimulation(params, physics_dt_s=physics_dt_s, skin=skin, skin_pressure_pa=skin_pressure_pa)
    order = list(p_up_kpa) + list(p_up_kpa[-2::-1])
    rec = cell_sim.SceneRecorder(scene_frame_s) if scene_frame_s else None
    t0 = time.perf_counter()
    pts = cell_sim.static_sweep(sim, order, on_control=rec)
    wall = time.perf_counter() - t0
    cols = {k: np.array([pt[k] for pt in pts]) for k in pts[0]}
    cols["up"] = np.array([1] * len(p_up_kpa) + [0] * (len(p_up_kpa) - 1))
    if rec is not None:
        mujoco.mj_forward(sim.model, sim.data)
        rec.frames.append(cell_sim.scene_frame(sim))
        scene = Scene(static_meshes=cell_sim.scene_static(sim.model), frames=rec.frames)
    else:
        scene = None
    return {**cols, "wall_s": wall, "sim_s": float(sim.data.time), "warnings": sim.warnings(), "scene": scene,
            "sim": sim}


PRESSURE_TOLERANCE_KPA = 0.5   # a held PAM pressure sits within [numerics] equilibrium_pressure_pa of its supply


def strain_at(cols: dict, p_kpa: float) -> float | None:
    """Strain of the rising branch at ``p_kpa`` (interpolated between held points); None when
    ``p_kpa`` lies outside the simulated pressures (never an extrapolated or clamped value)."""
    up = cols["up"] == 1
    p = cols["p_gauge_kpa"][up]
    if not p.min() - PRESSURE_TOLERANCE_KPA <= p_kpa <= p.max() + PRESSURE_TOLERANCE_KPA:
        return None
    return float(np.interp(p_kpa, p, cols["strain"][up]))


MM_PER_M = 1e3


def equal_pressure_difference(a: dict, b: dict) -> float:
    """max |strain_a - strain_b| over the held points of two sweeps on the same pressures, ``b``
    moved to ``a``'s held pressure along ``a``'s local slope d strain / d p (each branch): the held
    pressures differ within ``[numerics] equilibrium_pressure_pa``, and that part is the settle
    criterion's, not the models'."""
    out = 0.0
    for branch in (a["up"] == 1, a["up"] == 0):
        p, e = a["p_gauge_kpa"][branch], a["strain"][branch]
        order = np.argsort(p)
        slope = np.gradient(e[order], p[order])[np.argsort(order)]
        moved = b["strain"][branch] + slope * (p - b["p_gauge_kpa"][branch])
        out = max(out, float(np.max(np.abs(e - moved))))
    return out


def _summed_warnings(sweeps) -> dict[str, int]:
    out: dict[str, int] = {}
    for w in sweeps:
        for k, n in w["warnings"].items():
            out[k] = out.get(k, 0) + n
    return out


def load_tag(load_kpa: float) -> str:
    """Column / key suffix of a load: 9.58 kPa -> '9p58kpa'."""
    return f"{load_kpa:g}".replace(".", "p") + "kpa"


def hold_at_strain(sim: cell_sim.CellSimulation, known: list[tuple[float, float]], target: float,
                   tol: float, max_holds: int) -> dict | None:
    """Holds ``sim`` at the supply that gives ``target`` strain: the pressure interpolated on the
    held (strain, p_gauge_kpa) points ``known`` (rising branch, monotone), held, added to ``known``,
    until the held strain is within ``tol`` (or ``max_holds`` holds). None when ``target`` lies
    outside the strains of ``known`` (the searched pressure range): never extrapolated.
    Returns the last held point (:meth:`CellSimulation.hold_at_supply`)."""
    pts = sorted(known)
    if not pts[0][0] <= target <= pts[-1][0]:
        return None
    held = None
    for _ in range(max_holds):
        e, pk = zip(*pts)
        held = sim.hold_at_supply(units.kpa_gauge_to_pa(float(np.interp(target, e, pk))))
        pts = sorted(pts + [(held["strain"], held["p_gauge_kpa"])])
        if abs(held["strain"] - target) < tol:
            break
    return held


def sample_solve(params: cell.CellParams, strain: float, load_pa: float) -> tuple[float, float]:
    """(centre-rib, FMC relative) deflection (m) of the skin sample's linear static solve of the
    cell's skin and layout (skins.toml [skin.cell_skin], cell.toml [skin_full] stringers and mesh)."""
    lay = cell_skin.cell_layout(params, strain)
    w, ribs, _ = ss.static_deflection(lay, load_pa)
    rib, rel = ss.measures(lay, w, ribs)
    return float(rib), float(rel)


def fig77_cases(prm: cell.CellParams, loads_kpa, strains, case_p_min_kpa: float, case_p_max_kpa: float,
                tol: float, max_holds: int, branches: dict) -> list[dict]:
    """Each (load > 0, strain) case out of the cell (held, :func:`hold_at_strain`) beside the
    sample's static solve at the same strain and load. ``branches``: load -> (sim, rising-branch
    points); the branch is extended by holds at ``case_p_min_kpa`` and ``case_p_max_kpa``."""
    cases = []
    for q in loads_kpa:
        if q <= 0.0:
            continue
        sim, known = branches[q]
        known = list(known)
        for pk in (case_p_min_kpa, case_p_max_kpa):
            h = sim.hold_at_supply(units.kpa_gauge_to_pa(pk))
            known.append((h["strain"], h["p_gauge_kpa"]))
        e_lo, e_hi = min(e for e, _ in known), max(e for e, _ in known)
        for target in strains:
            held = hold_at_strain(sim, known, float(target), tol, max_holds)
            row = {"load_kpa": q, "strain_target": float(target), "reached": held is not None}
            if held is None:
                rib, rel = sample_solve(prm, float(target), q * 1e3)
                row.update(p_gauge_kpa=None, cell_strain=None, cell_rib_deflection_mm=None,
                           cell_fmc_rel_deflection_mm=None, solve_strain=float(target),
                           note=(f"strain {target:g} not reached at {q:g} kPa: the cell holds {e_lo:.4f}-{e_hi:.4f} "
                                 f"between {case_p_min_kpa:g} and {case_p_max_kpa:g} kPa gauge "
                                 "(case_p_min_kpa, case_p_max_kpa); the cell's value is not extrapolated"))
            else:
                rib, rel = sample_solve(prm, held["strain"], q * 1e3)
                row.update(p_gauge_kpa=held["p_gauge_kpa"], cell_strain=held["strain"],
                           cell_rib_deflection_mm=MM_PER_M * held["rib_deflection_m"],
                           cell_fmc_rel_deflection_mm=MM_PER_M * held["fmc_rel_deflection_m"],
                           solve_strain=held["strain"], note="")
            row.update(solve_rib_deflection_mm=MM_PER_M * rib, solve_fmc_rel_deflection_mm=MM_PER_M * rel)
            cases.append(row)
    return cases


def run(params: dict, quick: bool) -> ExperimentResult:
    prm = cell.load_params()
    table = cell.pam_table()
    skin = str(params["skin"])
    full = skin == "full"
    loads = [float(q) for q in params["load_kpa"]]
    top = max(loads)
    p_up = pressures_up(float(params["p_min_kpa"]), float(params["p_max_kpa"]), int(params["n_points"]))
    frame_s = float(params["scene_frame_s"])
    sweeps = {q: sweep(prm, p_up, scene_frame_s=frame_s if q == top else None, skin=skin,
                       skin_pressure_pa=1e3 * q) for q in loads}
    red = sweep(prm, p_up, skin="reduced") if full else None
    cases = []
    if full:     # the Fig. 77 cases out of the cell (loads > 0)
        branches = {q: (w["sim"], [(e, pk) for e, pk, u in zip(w["strain"], w["p_gauge_kpa"], w["up"]) if u])
                    for q, w in sweeps.items()}
        cases = fig77_cases(prm, loads, params["case_strains"], float(params["case_p_min_kpa"]),
                            float(params["case_p_max_kpa"]), float(params["case_strain_tol"]),
                            int(params["case_max_holds"]), branches)
    pred, demand = _predictions(prm, table, params)
    tables, figures = _fig79_outputs(sweeps[0.0], pred, demand, skin)
    loaded_table, loaded_figure = _loaded_outputs(sweeps, red, loads, skin)
    tables.insert(1, loaded_table)
    figures.append(loaded_figure)
    if cases:
        case_tables, case_figure = _fig77_outputs(cases, loads, params["case_strains"])
        tables += case_tables
        figures.append(case_figure)
    summary = _summary(prm, table, skin, loads, p_up, sweeps, red, cases, pred)
    notes = _notes(prm, summary, sweeps, loads, p_up, cases)
    return ExperimentResult("cell-static", tables, figures, summary, scene=sweeps[top]["scene"], notes=notes,
                            scene_caption=f"PAM pressure stepped up and back down, {skin} skin, "
                            + (f"{top:g} kPa on the FMC" if top > 0.0 else "unloaded"))


def _predictions(prm, table, params) -> tuple[dict, dict]:
    """The closed form on a fine pressure grid (calibrated eta and lossless), and Fig. 79b's PAM
    force the skin asks for at each strain (skin force / Eq. 1 / n)."""
    grid = np.linspace(float(params["p_min_kpa"]), float(params["p_max_kpa"]), int(params["prediction_points"]))
    pred = {"p_gauge_kpa": grid, "strain_calibrated": [], "strain_lossless": [], "pam_force_lossless_n": []}
    law = cell.skin_law(prm)
    for p in grid:
        pa = units.kpa_gauge_to_pa(p)
        pred["strain_calibrated"].append(cell.quasi_static_strain(prm, table, pa))
        e1 = cell.quasi_static_strain(prm, table, pa, 1.0)
        pred["strain_lossless"].append(e1)
        _, eps = cell._kinematics(prm, np.array([e1 * law.active_length_m]))
        pred["pam_force_lossless_n"].append(float(table.force(np.array([pa]), eps)[0]))
    pred = {k: np.asarray(v) for k, v in pred.items()}
    strain_axis = np.linspace(0.0, 1.0, 41)
    th, _ = cell._kinematics(prm, strain_axis * law.active_length_m)
    required_pam = law.force_n(strain_axis * law.active_length_m) / (
        prm.xframe.pam.count * np.tan(th) * prm.xframe.geometry.attach_ratio)
    demand = {"strain": strain_axis, "pam_force_required_n": required_pam,
              "pam_force_required_calibrated_n": required_pam / prm.mechanism.efficiency}
    return pred, demand


def _fig79_outputs(s: dict, pred: dict, demand: dict, skin: str) -> tuple[list, list]:
    """The unloaded sweep against the closed form and the thesis (Fig. 79a/b)."""
    static = Table("static", {k: s[k] for k in ("p_gauge_kpa", "strain", "pam_force_n", "skin_force_n", "eps",
                                               "max_speed", "settle_s", "up")})
    tables = [
        static,
        Table("prediction", pred),
        Table("skin_demand", demand),
        Table("thesis", {"p_gauge_kpa": np.array([p for p, _ in THESIS_POINTS]),
                         "strain": np.array([e for _, e in THESIS_POINTS])}),
    ]
    figures = [Figure("fig79", "Morphing cell: strain vs PAM pressure and PAM force (cf. Fig. 79a/b)", (
        Panel("static performance (Fig. 79a)", "PAM pressure (kPa gauge)", "active-region strain", (
            Line("static", "p_gauge_kpa", "strain", f"MuJoCo cell ({skin} skin), up and down (strain from skin rest length 9.1 cm)", "s-"),
            Line("prediction", "p_gauge_kpa", "strain_calibrated", "closed form, calibrated eta"),
            Line("prediction", "p_gauge_kpa", "strain_lossless", "lossless prediction", "--"),
            Line("thesis", "p_gauge_kpa", "strain", "thesis §3.4.3", "o"))),
        Panel("PAM force vs prediction (Fig. 79b)", "active-region strain", "PAM force, one PAM (N)", (
            Line("static", "strain", "pam_force_n", "MuJoCo cell (load cell in line with a PAM)", "s"),
            Line("skin_demand", "strain", "pam_force_required_n", "skin budget / Eq. 1, lossless", "--"),
            Line("skin_demand", "strain", "pam_force_required_calibrated_n", "skin budget / Eq. 1 / eta"))),
    ), ncols=2)]
    return tables, figures


def _loaded_outputs(sweeps: dict, red: dict | None, loads, skin: str) -> tuple[Table, Figure]:
    """Every load's curve (and the reduced skin's unloaded one), with the deflections."""
    full = skin == "full"
    s = sweeps[0.0]
    nan = np.full(s["strain"].shape, np.nan)
    cols = {"up": s["up"]}
    for q, w in sweeps.items():
        t = load_tag(q)
        cols.update({
            f"p_gauge_kpa_{t}": w["p_gauge_kpa"], f"strain_{t}": w["strain"], f"pam_force_n_{t}": w["pam_force_n"],
            f"strain_minus_unloaded_{t}": w["strain"] - s["strain"],
            f"rib_deflection_mm_{t}": MM_PER_M * w["rib_deflection_m"] if full else nan,
            f"fmc_rel_deflection_mm_{t}": MM_PER_M * w["fmc_rel_deflection_m"] if full else nan})
    if red is not None:
        cols.update({"p_gauge_kpa_reduced": red["p_gauge_kpa"], "strain_reduced": red["strain"],
                     "strain_full_minus_reduced": s["strain"] - red["strain"]})
    tags = [(q, load_tag(q)) for q in loads]
    curve_lines = tuple(Line("loaded", f"p_gauge_kpa_{t}", f"strain_{t}", f"{skin} skin, {q:g} kPa", "s-") for q, t in tags)
    if red is not None:
        curve_lines += (Line("loaded", "p_gauge_kpa_reduced", "strain_reduced", "reduced skin, unloaded", "x--"),)
    panels = [Panel("strain vs pressure, up and down, per out-of-plane load", "PAM pressure (kPa gauge)",
                    "active-region strain", curve_lines),
              Panel("loaded minus unloaded strain (+: the load stretches the cell)", "PAM pressure (kPa gauge)",
                    "strain difference", tuple(Line("loaded", f"p_gauge_kpa_{t}", f"strain_minus_unloaded_{t}",
                                                    f"{q:g} kPa", "s-") for q, t in tags if q > 0.0))]
    if full:
        panels += [Panel("centre-rib deflection (downward)", "active-region strain", "mm", tuple(
                       Line("loaded", f"strain_{t}", f"rib_deflection_mm_{t}", f"{q:g} kPa", "s-") for q, t in tags)),
                   Panel("FMC deflection mid-cell relative to its ribs", "active-region strain", "mm", tuple(
                       Line("loaded", f"strain_{t}", f"fmc_rel_deflection_mm_{t}", f"{q:g} kPa", "s-") for q, t in tags))]
    figure = Figure("loaded", f"Morphing cell under the §3.4.2 out-of-plane loads ({skin} skin)", tuple(panels), ncols=2)
    return Table("loaded", cols), figure


_CASE_KEYS = ("cell_strain", "cell_rib_deflection_mm", "cell_fmc_rel_deflection_mm", "solve_strain",
              "solve_rib_deflection_mm", "solve_fmc_rel_deflection_mm")


def _fig77_outputs(cases: list[dict], loads, case_strains) -> tuple[list, Figure]:
    """The Fig. 77 cases: a long table, a wide one per load, and the cell-vs-solve figure."""
    cols = {k: np.array([np.nan if c[k] is None else float(c[k]) for c in cases])
            for k in ("load_kpa", "strain_target", "p_gauge_kpa", *_CASE_KEYS)}
    cols["reached"] = np.array([int(c["reached"]) for c in cases])
    wide = {"strain_target": np.array([float(e) for e in case_strains])}
    tags = [(q, load_tag(q)) for q in loads if q > 0.0]
    for q, t in tags:
        rows = [c for c in cases if c["load_kpa"] == q]
        for k in _CASE_KEYS:
            wide[f"{k}_{t}"] = np.array([np.nan if c[k] is None else c[k] for c in rows])
    cell_lbl, solve_lbl = "cell (MuJoCo, full skin on the x-frame)", "sample static solve (same skin and layout)"

    def lines(what: str, last_dash: str):
        return tuple(ln for q, t in tags for ln in (
            Line("fig77", f"cell_strain_{t}", f"cell_{what}_{t}", f"{cell_lbl}, {q:g} kPa", "s"),
            Line("fig77", f"solve_strain_{t}", f"solve_{what}_{t}", f"{solve_lbl}, {q:g} kPa", last_dash)))

    span = np.array([min(float(e) for e in case_strains), max(float(e) for e in case_strains)])
    thesis = Table("fig77_thesis", {"strain": span, "limit_mm": np.full(2, RIB_LIMIT_MM),
                                    "fmc_bound_mm": np.full(2, THESIS_FMC_BOUND_MM)})
    exceeded = Table("fig77_thesis_exceeded", {"strain": np.array([1.0]), "rib_mm": np.array([RIB_LIMIT_MM])})
    figure = Figure("fig77", "Fig. 77 cases out of the cell: deflections vs strain per load", (
        Panel("centre-rib deflection", "active-region strain", "deflection (mm)", lines("rib_deflection_mm", "x--") + (
            Line("fig77_thesis", "strain", "limit_mm", "2.5 mm limit (§3.4.2)", "k--"),
            Line("fig77_thesis_exceeded", "strain", "rib_mm",
                 "thesis: above 2.5 mm only at 100 %, 9.58 kPa (Skin #1)", "^"))),
        Panel("FMC relative deflection", "active-region strain", "deflection (mm)",
              lines("fmc_rel_deflection_mm", "x--") + (
                  Line("fig77_thesis", "strain", "fmc_bound_mm", "thesis: FMC below 0.25 mm", "k:"),)),
    ), ncols=2)
    return [Table("fig77_cases", cols), Table("fig77", wide), thesis, exceeded], figure


def _summary(prm, table, skin: str, loads, p_up, sweeps: dict, red: dict | None, cases: list, pred: dict) -> dict:
    full = skin == "full"
    s = sweeps[0.0]
    up = s["up"] == 1
    down = ~up
    law = cell.skin_law(prm)
    curve = [{"p_gauge_kpa": float(p), "strain": float(e), "pam_force_n": float(f)}
             for p, e, f in zip(s["p_gauge_kpa"], s["strain"], s["pam_force_n"])]

    def mm(w, k, i):
        return float(MM_PER_M * w[k][i]) if full else None

    loaded_curves = {f"{q:g}": [{"p_gauge_kpa": float(w["p_gauge_kpa"][i]), "strain": float(w["strain"][i]),
                                 "pam_force_n": float(w["pam_force_n"][i]),
                                 "rib_deflection_mm": mm(w, "rib_deflection_m", i),
                                 "fmc_rel_deflection_mm": mm(w, "fmc_rel_deflection_m", i), "up": bool(w["up"][i])}
                                for i in range(len(w["strain"]))] for q, w in sweeps.items()}
    at_620 = {f"{q:g}": strain_at(w, P_HI_KPA) for q, w in sweeps.items()}
    diff_620 = {f"{q:g}": (None if at_620[f"{q:g}"] is None or at_620["0"] is None else at_620[f"{q:g}"] - at_620["0"])
                for q in loads if q > 0.0}
    at_plo = {f"{q:g}": strain_at(w, float(p_up[0])) for q, w in sweeps.items()}
    diff_plo = {f"{q:g}": (None if at_plo[f"{q:g}"] is None else at_plo[f"{q:g}"] - at_plo["0"]) for q in loads if q > 0.0}
    c958 = [c for c in cases if c["load_kpa"] == 9.58 and c["strain_target"] == 1.0]
    lossless_620 = cell.quasi_static_strain(prm, table, units.kpa_gauge_to_pa(P_HI_KPA), 1.0)
    lossless_585 = cell.quasi_static_strain(prm, table, units.kpa_gauge_to_pa(P_LO_KPA), 1.0)
    at_lo, at_hi = strain_at(s, P_LO_KPA), strain_at(s, P_HI_KPA)
    n_sim = sum(w["sim_s"] for w in sweeps.values())
    return {
        "skin_model": skin,
        "load_kpa": loads,
        "curve": curve,
        "strain_at_585kpa": at_lo,
        "strain_at_620kpa": at_hi,
        "lossless_strain_at_620kpa": lossless_620,
        "lossless_strain_at_585kpa": lossless_585,
        "thesis_strain_at_585kpa": E_LO,
        "thesis_strain_at_620kpa": E_HI,
        "calibrated": {"mechanism.efficiency": prm.mechanism.efficiency,
                       "against": f"{100 * E_LO:.0f} % strain at {P_LO_KPA:g} kPa (thesis §3.4.3, Fig. 79a)"},
        "uncalibrated_strain_at_585kpa": lossless_585,
        "uncalibrated_strain_at_620kpa": lossless_620,
        "max_closed_form_error": float(np.max(np.abs(s["strain"][up] - np.interp(
            s["p_gauge_kpa"][up], pred["p_gauge_kpa"], pred["strain_calibrated"])))),
        "max_up_down_difference": float(np.max(np.abs(
            s["strain"][down] - np.interp(s["p_gauge_kpa"][down], s["p_gauge_kpa"][up], s["strain"][up])))),
        "max_residual_speed": float(max(np.max(w["max_speed"]) for w in sweeps.values())),
        "monotone": bool(np.all(np.diff(s["strain"][up]) > 0.0)),
        "loaded_curves": loaded_curves,
        "loaded_monotone": {k: bool(np.all(np.diff(w["strain"][w["up"] == 1]) > 0.0))
                            for k, w in zip(loaded_curves, sweeps.values())},
        "strain_at_620kpa_by_load": at_620,
        "loaded_minus_unloaded_strain_at_620kpa": diff_620,
        f"loaded_minus_unloaded_strain_at_{float(p_up[0]):g}kpa": diff_plo,
        "strain_at_620kpa_loaded_958": at_620.get("9.58"),
        "rib_deflection_mm_at_100pct_958": c958[0]["cell_rib_deflection_mm"] if c958 else None,
        "fmc_rel_deflection_mm_at_100pct_958": c958[0]["cell_fmc_rel_deflection_mm"] if c958 else None,
        "reduced_vs_full_max_strain_difference": (None if red is None else
                                                  float(np.max(np.abs(s["strain"] - red["strain"])))),
        "reduced_vs_full_max_strain_difference_at_equal_pressure": (
            None if red is None else equal_pressure_difference(s, red)),
        "fig77_cases": cases,
        "fig77_columns": {"cell_*": "the MuJoCo cell, full skin (skins.toml [skin.cell_skin], cell.toml [skin_full] "
                                    "stringers, 12 ribs on the x-frame), held at the case's strain and load",
                          "solve_*": "skin_sample.static_deflection (the skin-out-of-plane model's linear static "
                                     "solve) of the same skin and layout (cell_skin.cell_layout) at the cell's held "
                                     "strain (the target strain where the cell does not reach it) and the same load"},
        "skin_stiffness_n_m": law.stiffness_n_m,
        "skin_preload_n": law.preload_n,
        "strain_definition": f"cap displacement from the home pose / {1e2 * law.active_length_m:.1f} cm skin rest active length",
        "rest_strain_at_atmosphere": -law.preload_n / law.stiffness_n_m / law.active_length_m,
        "loss_below_lossless_strain_at_620kpa": None if at_hi is None else 1.0 - at_hi / lossless_620,
        "thesis_loss_below_lossless": THESIS_LOSS_BELOW_LOSSLESS,
        "real_time_factor": n_sim / sum(w["wall_s"] for w in sweeps.values()),   # every sweep of the chosen skin
        "mujoco_warnings": _summed_warnings([*sweeps.values(), *([red] if red else [])]),
    }


def _notes(prm, summary: dict, sweeps: dict, loads, p_up, cases: list) -> list[str]:
    law = cell.skin_law(prm)
    s = sweeps[0.0]
    up = s["up"] == 1
    at_lo, at_hi = summary["strain_at_585kpa"], summary["strain_at_620kpa"]
    lossless_620 = summary["lossless_strain_at_620kpa"]
    notes = [
        f"Strain = cap displacement / {1e2 * law.active_length_m:.1f} cm active length. The honeycomb's preload makes the skin push "
        f"at rest ({law.preload_n:.1f} N), so the cell rests at strain {-law.preload_n / law.stiffness_n_m / law.active_length_m:.3f} "
        "with the PAMs at atmospheric pressure.",
        "Mechanism loss: one transmission efficiency on the PAM pull (no hysteresis); the down branch "
        "retraces the up branch.",
        "pam_force_n is the PAM's own pull F(p, eps) (the load cell in line with one PAM), before the loss.",
    ]
    p_lo_sim, p_hi_sim = float(s["p_gauge_kpa"][up].min()), float(s["p_gauge_kpa"][up].max())
    for key, p_kpa, value in (("strain_at_585kpa", P_LO_KPA, at_lo), ("strain_at_620kpa", P_HI_KPA, at_hi)):
        if value is None:
            notes.append(f"{key} is null: {p_kpa:g} kPa lies outside the simulated pressures "
                         f"{p_lo_sim:.1f}-{p_hi_sim:.1f} kPa (p_min_kpa, p_max_kpa); it is not extrapolated.")
    if at_hi is not None:
        notes.append(
            f"The thesis's cell sits ~{100 * THESIS_LOSS_BELOW_LOSSLESS:.0f} % below its lossless prediction; ours sits "
            f"{100 * (1 - at_hi / lossless_620):.1f} % below in strain at {P_HI_KPA:g} kPa "
            f"({at_hi:.3f} vs {lossless_620:.3f}) with efficiency {prm.mechanism.efficiency:.4f} "
            f"({100 * (1 - prm.mechanism.efficiency):.1f} % in force): our lossless x-frame force at 90 psig only just meets our skin budget at 100 %, "
            "so the thesis design's force margin is absent and the strain is insensitive to eta (cell.toml [mechanism]).")
    if summary["skin_model"] != "full":
        notes.append("skin = 'reduced': the one-tendon skin carries no out-of-plane load; no loaded curves, no deflections, "
                     "no Fig. 77 cases (skin = 'full' has them).")
        return notes
    at_620 = summary["strain_at_620kpa_by_load"]
    diff_620 = summary["loaded_minus_unloaded_strain_at_620kpa"]
    diff_plo = summary[f"loaded_minus_unloaded_strain_at_{float(p_up[0]):g}kpa"]
    signs = ", ".join(f"{q} kPa {'+' if d >= 0 else ''}{d:.5f}" for q, d in diff_620.items() if d is not None)
    lows = ", ".join(f"{q} kPa {'+' if d >= 0 else ''}{d:.5f}" for q, d in diff_plo.items() if d is not None)
    notes.append(
        f"Loaded vs unloaded (full skin, follower pressure on the FMC): strain at {P_HI_KPA:g} kPa "
        f"{at_620['0'] if at_620['0'] is None else round(at_620['0'], 5)} unloaded; loaded minus unloaded {signs or 'n/a'}: "
        f"the loaded curve lies ABOVE the unloaded one there (at {float(p_up[0]):g} kPa: {lows or 'n/a'}). This is the "
        "model's physics, not a tuning: the pressure's spanwise parts on the sagged FMC push the cap out "
        "(p dV/dL) and the operator's in-plane reaction (FMC stretch pull, stringers' geometric push) nets "
        "positive above strain ~0.3; below it the FMC's stretch pull wins and the loaded curve lies below. "
        "The expectation that the loaded curve lies below the unloaded one everywhere is not reproduced "
        "(mjcf/cell/README.md, 'Full skin').")
    notes.append(
        f"Reduced vs full skin, unloaded, same supply pressures: max |strain difference| "
        f"{summary['reduced_vs_full_max_strain_difference']:.2e}; at equal held pressure (the held PAM pressures "
        f"differ within the settle tolerance, [numerics] equilibrium_pressure_pa = "
        f"{prm.numerics.equilibrium_pressure_pa:g} Pa) {summary['reduced_vs_full_max_strain_difference_at_equal_pressure']:.2e}: "
        "the 11 cell tendons in series are the one-tendon law.")
    for c in cases:
        if not c["reached"]:
            notes.append(f"fig77_cases: {c['note']}.")
    if 0.0 in loads:
        notes.append("fig77_cases: only loads > 0 (unloaded both deflect by gravity only, ~1e-3 mm).")
    return notes
