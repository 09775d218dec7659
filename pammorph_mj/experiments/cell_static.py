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

Skin (``skin``): "fe" (default) is the converged FE skin (FMC bonded over the rib tops) reduced
to its Ritz coordinates and solved every step by the ``pammorph.skinrom`` plugin
(:mod:`pammorph_mj.models.skin_rom`); "fd" the skin sample's finite-difference model on the
cell's 12 ribs (:mod:`pammorph_mj.models.cell_skin`: FMC flex, plate operator, stringers,
follower pressure; one vertex row between ribs, not mesh-converged); "reduced" the one-tendon
spring of the skin budget (fast, unloaded only). With the fe or fd skin:

* the sweep is run unloaded and under each out-of-plane load of ``load_kpa`` (§3.4.2: 40, 100,
  200 psf = 1.92, 4.79, 9.58 kPa) as a follower pressure on the FMC; at each held pressure the
  centre-rib deflection and the FMC's mid-cell deflection relative to its two ribs
  (:meth:`CellSimulation.skin_deflections`, Fig. 76c's measures) are recorded. The unloaded
  curve is also run with the reduced skin on the same pressures (their difference is the
  skin's in-plane fidelity). The loaded curves sit above the unloaded one: the load lowers the
  skin's end pull (a prestretched membrane under pressure, ``mjcf/cell/README.md``);
* the Fig. 77 cases (``case_strains``, 0 / 25 / 66 / 100 %) come out of the cell: for each load
  the cell is held at the pressure that gives the strain (interpolated on its rising branch,
  refined by holding, searched between ``case_p_min_kpa`` and ``case_p_max_kpa``), and its
  deflections are set beside the finite-difference static solve of the same skin and layout
  (:func:`pammorph_mj.models.skin_sample.static_deflection` on
  :func:`pammorph_mj.models.cell_skin.cell_layout` at the held strain) and the converged static
  model (:mod:`pammorph_mj.models.skin_fe`, FMC bonded over the rib tops: ``rib_deflection_mm``,
  ``fmc_relative_deflection_mm``; summary ``fig77``). A strain the cell does not reach in that
  range is reported as null, never extrapolated;
* ``loaded_crossing_strain``: where the converged model's loaded and unloaded static curves
  cross (the load's end-pull change changes sign), null when they do not; beside it the MuJoCo
  cell's own crossing between its held points (``loaded_crossing_strain_cell``);
* the 3-D scene follows the sweep under the largest load and draws the deformed FMC
  (``skin/fmc``, coloured by its out-of-plane deflection), the ribs and the stringers.
"""

from __future__ import annotations

import math
import time

import mujoco
import numpy as np

from pammorph_mj.models import cell, cell_skin, skin_fe
from pammorph_mj.models import skin_sample as ss

from pammorph_mj.sim import cell as cell_sim

from pammorph_mj.core import units
from pammorph_mj.core.inputs import Parameters
from pammorph_mj.physics import linkage
from pammorph_mj.physics import pam as pam_mod
from pammorph_mj.output.results import ExperimentResult, Figure, Line, Panel, Table
from pammorph_mj.scene.frames import Scene

THESIS_POINTS = ((585.0, 0.95), (620.0, 1.00))  # §3.4.3: 95 % at 585 kPa, 100 % at slightly over 620 kPa
(P_LO_KPA, E_LO), (P_HI_KPA, E_HI) = THESIS_POINTS
THESIS_LOSS_BELOW_LOSSLESS = 0.15   # §3.4.3: the measured cell sits ~15 % below its lossless prediction
HYSTERESIS_P_KPA = 345.0            # mid-range pressure of the up-down strain difference (summary key)
# Fig. 50's design skin (not numeric there): the adhesive had to carry 10.5 N per cm of skin width
# at the design's full stretch (§3.3.4), linear through zero (as experiments/xframe.toml)
DESIGN_SKIN_N_PER_M_AT_100PCT = 1050.0
# x-frame pin friction, an estimate (the thesis gives none): dry steel pins in aluminium legs,
# mu = 0.2 (0.1-0.3 for lubricated to dry), 1/8 in pins (radius 1.59 mm), each pin loaded by about
# one PAM's pull; 10 pin rotations per leg rotation d theta: the centre pin 2, the four leg-end
# pins 1 each, the four PAM clevis pins 1 each
PIN_FRICTION_MU = 0.2
PIN_RADIUS_M = 0.0015875
PIN_ROTATIONS_PER_DTHETA = 10.0
#: §3.4.2, Fig. 77: the 2.5 mm deflection tolerance; the FMC itself deflected less than 0.25 mm, and
#: only one case (100 % strain, 200 psf, Skin #1) exceeded the tolerance (the measured values are
#: in the figure only, not in the text)
RIB_LIMIT_MM, THESIS_FMC_BOUND_MM = 2.5, 0.25
#: how each skin's crossing is described in the notes
_SKIN_WORDS = {"fe": "converged FE skin, rib tops bonded, reduced to its Ritz coordinates",
               "fd": "finite-difference skin: uniform grid, no rib tops, not mesh-converged",
               "reduced": "one-tendon skin"}


def pressures_up(p_min_kpa: float, p_max_kpa: float, n_points: int) -> np.ndarray:
    """Evenly spaced supply pressures with the thesis's first point (585 kPa) included, increasing."""
    p = np.linspace(p_min_kpa, p_max_kpa, n_points)
    p_thesis = THESIS_POINTS[0][0]
    return np.unique(np.append(p, [p_thesis] if p_min_kpa < p_thesis < p_max_kpa else []))


def sweep(params: cell.CellParams, p_up_kpa, physics_dt_s: float | None = None,
          scene_frame_s: float | None = None, *, skin: str = cell.DEFAULT_SKIN, skin_pressure_pa: float = 0.0) -> dict:
    """Up and back down; returns columns (p_gauge_kpa, strain, pam_force_n, skin_force_n, eps,
    max_speed, settle_s, up; fe and fd skins also rib_deflection_m, fmc_rel_deflection_m) and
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


def strain_at(cols: dict, p_kpa: float, rising: bool = True) -> float | None:
    """Strain of the rising (or falling) branch at ``p_kpa`` (interpolated between held points);
    None when ``p_kpa`` lies outside the branch's pressures (never extrapolated or clamped)."""
    sel = cols["up"] == (1 if rising else 0)
    p = cols["p_gauge_kpa"][sel]
    if not p.size or not p.min() - PRESSURE_TOLERANCE_KPA <= p_kpa <= p.max() + PRESSURE_TOLERANCE_KPA:
        return None
    order = np.argsort(p)
    return float(np.interp(p_kpa, p[order], cols["strain"][sel][order]))


def calibrated_braid_friction_n(prm: cell.CellParams, table, p_kpa: float = P_LO_KPA, strain: float = E_LO) -> float:
    """The braid friction (N per PAM) that puts the up branch's closed form on ``strain`` at
    ``p_kpa`` (bisection): the calibrated alternative to Chou and Hannaford's 5 %."""
    pa = units.kpa_gauge_to_pa(p_kpa)
    lo, hi = 0.0, 200.0
    if cell.quasi_static_strain(prm, table, pa, branch="up", braid_friction_n=0.0) < strain:
        return 0.0
    for _ in range(50):
        mid = 0.5 * (lo + hi)
        if cell.quasi_static_strain(prm, table, pa, branch="up", braid_friction_n=mid) > strain:
            lo = mid
        else:
            hi = mid
    return 0.5 * (lo + hi)


def shortfall_decomposition(prm: cell.CellParams, table) -> dict:
    """The thesis's ~15 % (§3.4.3: the cell's data fall ~15 % short of the lossless prediction)
    term by term, each as a fraction of the lossless available force at the measured point
    (95 % strain at 585 kPa): the force the x-frame would deliver there without loss, A0 =
    n F(p, eps) Eq. 1, against what the losses take (or the skin asks beyond the design)."""
    pa = units.kpa_gauge_to_pa(P_LO_KPA)
    law = cell.skin_law(prm)
    x = E_LO * law.active_length_m
    th, eps = cell._kinematics(prm, np.array([x]))
    f_pam = float(table.force(np.array([pa]), eps)[0])
    ratio = float(linkage.force_ratio(th, prm.xframe.geometry.attach_ratio)[0])
    n = prm.xframe.pam.count
    a0 = n * f_pam * ratio
    f_c = prm.xframe.pam.braid_frictionloss_n
    blocked = float(table.force(np.array([units.psig_to_pa(90.0)]), np.array([0.0]))[0])
    f_cal = calibrated_braid_friction_n(prm, table)
    geom = cell.pam_geometry()
    ideal = float(units.kpa_gauge_to_pa(P_LO_KPA) - geom.p_atm_pa) * float(pam_mod.gas_volume_deps(eps, geom)[0]) / geom.active_length_m
    design = DESIGN_SKIN_N_PER_M_AT_100PCT * cell.load_skin(prm.skin.name).width_m * E_LO
    budget = float(law.force_n(x))
    pin = PIN_FRICTION_MU * PIN_RADIUS_M * f_pam * PIN_ROTATIONS_PER_DTHETA / (prm.xframe.geometry.leg_length_m * math.cos(th[0]))
    terms = [
        {"term": "braid/bladder friction (up branch)", "fraction": f_c / f_pam,
         "estimate": f"{f_c:.1f} N per PAM against its {f_pam:.1f} N pull at eps {eps[0]:.3f}",
         "source": "Chou and Hannaford's ~5 % of the maximum blocked force (thesis §2.3.1): "
                   f"5 % of {blocked:.1f} N at 90 psig (xframe.toml [pam] braid_frictionloss_n)",
         "calibrated_alternative": {"fraction": f_cal / f_pam, "braid_friction_n": f_cal,
                                    "of_blocked_force": f_cal / blocked,
                                    "against": "the up branch through 95 % at 585 kPa (Fig. 79a)"}},
        {"term": "skin stiffer than the design", "fraction": (budget - design) / a0,
         "estimate": f"skin budget {budget:.1f} N vs design {design:.1f} N at 95 % strain",
         "source": "skins.toml cell skin through the budget (Table 2, Fig. 65 moduli) against Fig. 50's design "
                   "(10.5 N/cm of width at 100 %, §3.3.4)"},
        {"term": "x-frame pin friction", "fraction": pin / a0,
         "estimate": f"{pin:.1f} N at the cap (mu {PIN_FRICTION_MU:g}, pin radius {1e3 * PIN_RADIUS_M:.2f} mm, "
                     f"{PIN_ROTATIONS_PER_DTHETA:g} pin rotations per leg rotation, each pin at one PAM's pull)",
         "source": "estimate (no thesis figure); not in the model (cap_frictionloss_n = 0)"},
        {"term": "bladder strain energy", "fraction": 0.0,
         "estimate": f"already in the PAM table: the table pull {f_pam:.1f} N is {100 * (1 - f_pam / ideal):.1f} % "
                     f"below the bladder-free {ideal:.1f} N, in the prediction and in the cell alike",
         "source": "pam.py virtual work with the latex bladder (xframe.toml [pam.geometry], 1.2 MPa)"},
        {"term": "tube and valve losses", "fraction": 0.0, "estimate": "no flow at a held pressure",
         "source": "the pneumatic line (Eq. 13-17) carries no flow in a static hold"},
    ]
    total = float(sum(t["fraction"] for t in terms))
    return {"point": {"p_gauge_kpa": P_LO_KPA, "strain": E_LO, "lossless_available_force_n": a0,
                      "pam_pull_n": f_pam, "eq1_ratio": ratio},
            "terms": terms, "sum_fraction": total, "thesis_fraction": THESIS_LOSS_BELOW_LOSSLESS,
            "model_margin_fraction": (a0 - budget) / a0}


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
                   tol: float, max_holds: int, approach_kpa: float | None = None) -> dict | None:
    """Holds ``sim`` at the supply that gives ``target`` strain: the pressure interpolated on the
    held (strain, p_gauge_kpa) points ``known`` (rising branch, monotone), held, added to ``known``,
    until the held strain is within ``tol`` (or ``max_holds`` holds). None when ``target`` lies
    outside the strains of ``known`` (the searched pressure range): never extrapolated.
    ``approach_kpa``: held before each hold, so that every hold rises to its pressure from below
    (the braid friction makes the held strain depend on the side it is approached from).
    Returns the last held point (:meth:`CellSimulation.hold_at_supply`)."""
    pts = sorted(known)
    if not pts[0][0] <= target <= pts[-1][0]:
        return None
    held = None
    for _ in range(max_holds):
        e, pk = zip(*pts)
        if approach_kpa is not None:
            sim.hold_at_supply(units.kpa_gauge_to_pa(approach_kpa))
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


def converged_solve(params: cell.CellParams, strain: float, load_pa: float) -> dict:
    """The converged static model of the cell skin (:mod:`pammorph_mj.models.skin_fe`: FE plate,
    FMC bonded over the rib tops, default mesh of skin/mujoco.toml [fe_mesh]) at the strain."""
    rib, rel, _, _ = skin_fe.static_deflection(cell_skin.cell_layout(params, strain), load_pa)
    return {"rib_deflection_mm": MM_PER_M * rib, "fmc_relative_deflection_mm": MM_PER_M * rel}


#: strains the converged model's end-pull change is sampled on for its sign change (then Brent)
CROSSING_STRAINS = (0.0, 0.1, 0.3, 0.6, 1.0)


def loaded_crossing(params: cell.CellParams, loads) -> dict:
    """Per load > 0: the strain where the converged model's loaded and unloaded static curves
    cross (the load's end-pull change changes sign; None: no crossing on 0-100 %)."""
    out = {}
    for q in loads:
        if q > 0.0:
            out[f"{q:g}"] = skin_fe.crossing_strain(lambda e: cell_skin.cell_layout(params, e), 1e3 * q,
                                                          CROSSING_STRAINS)[0]
    return out


def sweep_crossing_strain(unloaded: dict, loaded: dict) -> float | None:
    """The MuJoCo cell's own crossing: the strain (unloaded rising branch) where loaded minus
    unloaded strain at the same held supply changes sign, linear between held points; None
    when it keeps its sign."""
    up = unloaded["up"] == 1
    d = loaded["strain"][up] - unloaded["strain"][up]
    e = unloaded["strain"][up]
    k = np.flatnonzero(np.sign(d[:-1]) != np.sign(d[1:]))
    if not len(k):
        return None
    i = int(k[0])
    return float(e[i] - d[i] * (e[i + 1] - e[i]) / (d[i + 1] - d[i]))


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
            held = hold_at_strain(sim, known, float(target), tol, max_holds, approach_kpa=case_p_min_kpa)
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
            row.update(converged_solve(prm, row["solve_strain"], q * 1e3))
            cases.append(row)
    return cases


def run(params: Parameters, quick: bool) -> ExperimentResult:
    prm = cell.load_params()
    table = cell.pam_table()
    skin = str(params.skin)
    out_of_plane = skin != "reduced"   # fe or fd: loads, deflections, Fig. 77 cases
    loads = [float(q) for q in params.load_kpa]
    top = max(loads)
    p_up = pressures_up(float(params.p_min_kpa), float(params.p_max_kpa), int(params.n_points))
    frame_s = float(params.scene_frame_s)
    sweeps = {q: sweep(prm, p_up, scene_frame_s=frame_s if q == top else None, skin=skin,
                       skin_pressure_pa=1e3 * q) for q in loads}
    red = sweep(prm, p_up, skin="reduced") if out_of_plane else None
    cases = []
    if out_of_plane:     # the Fig. 77 cases out of the cell (loads > 0)
        branches = {q: (w["sim"], [(e, pk) for e, pk, u in zip(w["strain"], w["p_gauge_kpa"], w["up"]) if u])
                    for q, w in sweeps.items()}
        cases = fig77_cases(prm, loads, params.case_strains, float(params.case_p_min_kpa),
                            float(params.case_p_max_kpa), float(params.case_strain_tol),
                            int(params.case_max_holds), branches)
    pred, demand = _predictions(prm, table, params)
    tables, figures = _fig79_outputs(sweeps[0.0], pred, demand, skin)
    loaded_table, loaded_figure = _loaded_outputs(sweeps, red, loads, skin)
    tables.insert(1, loaded_table)
    figures.append(loaded_figure)
    if cases:
        case_tables, case_figure = _fig77_outputs(cases, loads, params.case_strains)
        tables += case_tables
        figures.append(case_figure)
    summary = _summary(prm, table, skin, loads, p_up, sweeps, red, cases, pred)
    notes = _notes(prm, summary, sweeps, loads, p_up, cases)
    return ExperimentResult("cell-static", tables, figures, summary, scene=sweeps[top]["scene"], notes=notes,
                            internal_notes=_internal_notes(prm, summary),
                            scene_caption=f"PAM pressure stepped up and back down, {skin} skin, "
                            + (f"{top:g} kPa on the FMC" if top > 0.0 else "unloaded"))


def _predictions(prm, table, params) -> tuple[dict, dict]:
    """The closed form on a fine pressure grid (calibrated eta and lossless), and Fig. 79b's PAM
    force the skin asks for at each strain (skin force / Eq. 1 / n)."""
    grid = np.linspace(float(params.p_min_kpa), float(params.p_max_kpa), int(params.prediction_points))
    pred = {"p_gauge_kpa": grid, "strain_calibrated": [], "strain_lossless": [], "pam_force_lossless_n": [],
            "strain_up_friction": [], "strain_down_friction": []}
    law = cell.skin_law(prm)
    for p in grid:
        pa = units.kpa_gauge_to_pa(p)
        pred["strain_calibrated"].append(cell.quasi_static_strain(prm, table, pa))
        for branch in ("up", "down"):
            pred[f"strain_{branch}_friction"].append(cell.quasi_static_strain(prm, table, pa, branch=branch))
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
            Line("prediction", "p_gauge_kpa", "strain_calibrated", "closed form, cell.toml eta, no braid friction"),
            Line("prediction", "p_gauge_kpa", "strain_up_friction", "closed form with braid friction, up", ":"),
            Line("prediction", "p_gauge_kpa", "strain_down_friction", "closed form with braid friction, down", ":"),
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
    out_of_plane = skin != "reduced"   # fe or fd: loads, deflections, Fig. 77 cases
    s = sweeps[0.0]
    nan = np.full(s["strain"].shape, np.nan)
    cols = {"up": s["up"]}
    for q, w in sweeps.items():
        t = load_tag(q)
        cols.update({
            f"p_gauge_kpa_{t}": w["p_gauge_kpa"], f"strain_{t}": w["strain"], f"pam_force_n_{t}": w["pam_force_n"],
            f"strain_minus_unloaded_{t}": w["strain"] - s["strain"],
            f"rib_deflection_mm_{t}": MM_PER_M * w["rib_deflection_m"] if out_of_plane else nan,
            f"fmc_rel_deflection_mm_{t}": MM_PER_M * w["fmc_rel_deflection_m"] if out_of_plane else nan})
    if red is not None:
        cols.update({"p_gauge_kpa_reduced": red["p_gauge_kpa"], "strain_reduced": red["strain"],
                     "strain_full_minus_reduced": s["strain"] - red["strain"]})
    tags = [(q, load_tag(q)) for q in loads]
    curve_lines = tuple(Line("loaded", f"p_gauge_kpa_{t}", f"strain_{t}", f"{skin} skin, {q:g} kPa", "s-") for q, t in tags)
    if red is not None:
        curve_lines += (Line("loaded", "p_gauge_kpa_reduced", "strain_reduced", "reduced skin, unloaded", "x--"),)
    panels = [Panel("strain vs pressure, up and down, per out-of-plane load", "PAM pressure (kPa gauge)",
                    "active-region strain", curve_lines)]
    if any(q > 0.0 for q, _ in tags):   # (a run of the unloaded cell alone has no difference to draw)
        panels.append(Panel("loaded minus unloaded strain (+: the load stretches the cell)", "PAM pressure (kPa gauge)",
                            "strain difference", tuple(Line("loaded", f"p_gauge_kpa_{t}", f"strain_minus_unloaded_{t}",
                                                            f"{q:g} kPa", "s-") for q, t in tags if q > 0.0)))
    if out_of_plane:
        panels += [Panel("centre-rib deflection (downward)", "active-region strain", "mm", tuple(
                       Line("loaded", f"strain_{t}", f"rib_deflection_mm_{t}", f"{q:g} kPa", "s-") for q, t in tags)),
                   Panel("FMC deflection mid-cell relative to its ribs", "active-region strain", "mm", tuple(
                       Line("loaded", f"strain_{t}", f"fmc_rel_deflection_mm_{t}", f"{q:g} kPa", "s-") for q, t in tags))]
    figure = Figure("loaded", f"Morphing cell under the §3.4.2 out-of-plane loads ({skin} skin)", tuple(panels), ncols=2)
    return Table("loaded", cols), figure


_CASE_KEYS = ("cell_strain", "cell_rib_deflection_mm", "cell_fmc_rel_deflection_mm", "solve_strain",
              "solve_rib_deflection_mm", "solve_fmc_rel_deflection_mm", "rib_deflection_mm",
              "fmc_relative_deflection_mm")


def _internal_notes(prm, summary: dict) -> list[str]:
    """How the model computes the figures: the skin's in-plane equivalence with the reduced one."""
    if summary.get("reduced_vs_full_max_strain_difference") is None:
        return []
    return [
        f"Reduced vs {summary['skin_model']} skin, unloaded, same supply pressures: max |strain difference| "
        f"{summary['reduced_vs_full_max_strain_difference']:.2e}; at equal held pressure (the held PAM pressures "
        f"differ within the settle tolerance, [numerics] equilibrium_pressure_pa = "
        f"{prm.numerics.equilibrium_pressure_pa:g} Pa) "
        f"{summary['reduced_vs_full_max_strain_difference_at_equal_pressure']:.2e}: "
        "the 11 cell tendons in series are the one-tendon law."]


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
    cell_lbl, solve_lbl = "cell (MuJoCo, on the x-frame)", "finite-difference static solve (same skin and layout)"

    conv_lbl = "converged static model (FE plate, rib tops bonded)"

    def lines(what: str, last_dash: str, converged: str):
        return tuple(ln for q, t in tags for ln in (
            Line("fig77", f"cell_strain_{t}", f"cell_{what}_{t}", f"{cell_lbl}, {q:g} kPa", "s"),
            Line("fig77", f"solve_strain_{t}", f"solve_{what}_{t}", f"{solve_lbl}, {q:g} kPa", last_dash),
            Line("fig77", f"solve_strain_{t}", f"{converged}_{t}", f"{conv_lbl}, {q:g} kPa", "o:")))

    span = np.array([min(float(e) for e in case_strains), max(float(e) for e in case_strains)])
    thesis = Table("fig77_thesis", {"strain": span, "limit_mm": np.full(2, RIB_LIMIT_MM),
                                    "fmc_bound_mm": np.full(2, THESIS_FMC_BOUND_MM)})
    exceeded = Table("fig77_thesis_exceeded", {"strain": np.array([1.0]), "rib_mm": np.array([RIB_LIMIT_MM])})
    figure = Figure("fig77", "Fig. 77 cases out of the cell: deflections vs strain per load", (
        Panel("centre-rib deflection", "active-region strain", "deflection (mm)",
              lines("rib_deflection_mm", "x--", "rib_deflection_mm") + (
                  Line("fig77_thesis", "strain", "limit_mm", "2.5 mm limit (§3.4.2)", "k--"),
                  Line("fig77_thesis_exceeded", "strain", "rib_mm",
                       "thesis: above 2.5 mm only at 100 %, 9.58 kPa (Skin #1)", "^"))),
        Panel("FMC relative deflection", "active-region strain", "deflection (mm)",
              lines("fmc_rel_deflection_mm", "x--", "fmc_relative_deflection_mm") + (
                  Line("fig77_thesis", "strain", "fmc_bound_mm", "thesis: FMC below 0.25 mm", "k:"),)),
    ), ncols=2)
    return [Table("fig77_cases", cols), Table("fig77", wide), thesis, exceeded], figure


def _converged_summary(prm, loads, sweeps: dict, cases: list, out_of_plane: bool) -> dict:
    """The Fig. 77 table of the converged static model beside the cell and the thesis's bounds,
    and the crossing strains (converged model and the MuJoCo cell's sweeps)."""
    crossing = loaded_crossing(prm, loads) if out_of_plane else {}
    s = sweeps[0.0]
    return {
        "fig77": [{"load_kpa": c["load_kpa"], "strain": c["solve_strain"], "rib_deflection_mm": c["rib_deflection_mm"],
                   "fmc_relative_deflection_mm": c["fmc_relative_deflection_mm"],
                   "cell_rib_deflection_mm": c["cell_rib_deflection_mm"],
                   "cell_fmc_rel_deflection_mm": c["cell_fmc_rel_deflection_mm"],
                   "thesis_rib_limit_mm": 2.5, "thesis_fmc_relative_max_mm": 0.25} for c in cases],
        "loaded_crossing_strain": crossing.get(f"{max(loads):g}") if out_of_plane and max(loads) > 0 else None,
        "loaded_crossing_strain_by_load": crossing,
        "loaded_crossing_strain_cell": ({f"{q:g}": sweep_crossing_strain(s, w) for q, w in sweeps.items() if q > 0.0}
                                        if out_of_plane else {}),
    }


def _summary(prm, table, skin: str, loads, p_up, sweeps: dict, red: dict | None, cases: list, pred: dict) -> dict:
    out_of_plane = skin != "reduced"   # fe or fd: loads, deflections, Fig. 77 cases
    s = sweeps[0.0]
    up = s["up"] == 1
    down = ~up
    law = cell.skin_law(prm)
    curve = [{"p_gauge_kpa": float(p), "strain": float(e), "pam_force_n": float(f)}
             for p, e, f in zip(s["p_gauge_kpa"], s["strain"], s["pam_force_n"])]

    def mm(w, k, i):
        return float(MM_PER_M * w[k][i]) if out_of_plane else None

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
        **_converged_summary(prm, loads, sweeps, cases, out_of_plane),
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
        **_friction_summary(prm, table, s),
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
        "fig77_columns": {"rib_deflection_mm, fmc_relative_deflection_mm": "the converged static model (skin_fe: FE "
                          "plate, FMC bonded over the rib tops) of the same skin at the same strain and load",
                          "cell_*": f"the MuJoCo cell, {skin} skin (skins.toml [skin.cell_skin], 12 ribs on the "
                                    "x-frame), held at the case's strain and load",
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


def friction_path(prm: cell.CellParams, table, p_gauge_kpa, start_strain: float | None = None) -> np.ndarray:
    """The quasi-static closed form along held pressures in their order, with the braid friction:
    the cap stays where it is while that lies inside the band [up end, down end] of the new
    pressure, else it moves to the nearer end. The first point starts at ``start_strain`` (kept
    inside its band; default its up end): a pressure step from rest overshoots the up end and
    sticks inside the band, a dynamic effect the closed form does not have."""
    out, e = [], start_strain
    for p in p_gauge_kpa:
        pa = units.kpa_gauge_to_pa(float(p))
        lo = cell.quasi_static_strain(prm, table, pa, branch="up")
        hi = cell.quasi_static_strain(prm, table, pa, branch="down")
        e = lo if e is None else min(max(e, lo), hi)
        out.append(e)
    return np.array(out)


def _friction_summary(prm, table, s: dict) -> dict:
    """The braid friction's keys of the summary (unloaded sweep ``s``)."""
    p = units.kpa_gauge_to_pa(HYSTERESIS_P_KPA)
    return {
        # against the closed form's path through the braid-friction band (:func:`friction_path`)
        "max_closed_form_error": float(np.max(np.abs(s["strain"] - friction_path(prm, table, s["p_gauge_kpa"],
                                                                                 float(s["strain"][0]))))),
        # braid friction (dry, MuJoCo frictionloss on the PAM tendons): strain up - down at one pressure
        "strain_hysteresis_at_345kpa": _hysteresis(s, HYSTERESIS_P_KPA),
        "closed_form_hysteresis_at_345kpa": (cell.quasi_static_strain(prm, table, p, branch="up")
                                             - cell.quasi_static_strain(prm, table, p, branch="down")),
        "braid_frictionloss_n": prm.xframe.pam.braid_frictionloss_n,
        "shortfall_decomposition": shortfall_decomposition(prm, table),
    }


def _fmt(x) -> str:
    return "n/a" if x is None else f"{x:.3f}"


def _hysteresis(s: dict, p_kpa: float) -> float | None:
    """Up-branch minus down-branch strain at ``p_kpa``; None outside either branch."""
    e_up, e_dn = strain_at(s, p_kpa), strain_at(s, p_kpa, rising=False)
    return None if e_up is None or e_dn is None else e_up - e_dn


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
        f"Braid friction: {prm.xframe.pam.braid_frictionloss_n:g} N of dry friction on each PAM tendon (5 % of the 90 psig "
        f"blocked force, Chou and Hannaford via §2.3.1), so the down branch lies above the up branch: up - down "
        f"{_fmt(summary['strain_hysteresis_at_345kpa'])} at {HYSTERESIS_P_KPA:g} kPa (closed form "
        f"{summary['closed_form_hysteresis_at_345kpa']:.3f}); transmission efficiency {prm.mechanism.efficiency:g} (cell.toml [mechanism]).",
        "pam_force_n is the PAM's own pull F(p, eps) (the load cell in line with one PAM), before the loss.",
    ]
    p_lo_sim, p_hi_sim = float(s["p_gauge_kpa"][up].min()), float(s["p_gauge_kpa"][up].max())
    for key, p_kpa, value in (("strain_at_585kpa", P_LO_KPA, at_lo), ("strain_at_620kpa", P_HI_KPA, at_hi)):
        if value is None:
            notes.append(f"{key} is null: {p_kpa:g} kPa lies outside the simulated pressures "
                         f"{p_lo_sim:.1f}-{p_hi_sim:.1f} kPa (p_min_kpa, p_max_kpa); it is not extrapolated.")
    if at_hi is not None:
        dec = summary["shortfall_decomposition"]
        terms = "; ".join(f"{t['term']} {100 * t['fraction']:.1f} %" for t in dec["terms"])
        cal = dec["terms"][0]["calibrated_alternative"]
        notes.append(
            f"The thesis's cell sits ~{100 * THESIS_LOSS_BELOW_LOSSLESS:.0f} % below its lossless prediction; ours (up branch) sits "
            f"{100 * (1 - at_hi / lossless_620):.1f} % below in strain at {P_HI_KPA:g} kPa ({at_hi:.3f} vs {lossless_620:.3f}). "
            f"In force at the measured point (95 % at 585 kPa, lossless available {dec['point']['lossless_available_force_n']:.1f} N): "
            f"{terms}; sum {100 * dec['sum_fraction']:.1f} % against the thesis's ~15 %. The braid friction that would put the "
            f"up branch on 95 % at 585 kPa is {cal['braid_friction_n']:.1f} N ({100 * cal['of_blocked_force']:.2f} % of the blocked force, "
            f"{100 * cal['fraction']:.1f} % of the pull): not used (docs/thesis-comparison.md).")
    if summary["skin_model"] == "reduced":
        notes.append("skin = 'reduced': the one-tendon skin carries no out-of-plane load; no loaded curves, no deflections, "
                     "no Fig. 77 cases (skin = 'fe' has them).")
        return notes
    at_620 = summary["strain_at_620kpa_by_load"]
    diff_620 = summary["loaded_minus_unloaded_strain_at_620kpa"]
    diff_plo = summary[f"loaded_minus_unloaded_strain_at_{float(p_up[0]):g}kpa"]
    signs = ", ".join(f"{q} kPa {'+' if d >= 0 else ''}{d:.5f}" for q, d in diff_620.items() if d is not None)
    lows = ", ".join(f"{q} kPa {'+' if d >= 0 else ''}{d:.5f}" for q, d in diff_plo.items() if d is not None)
    above = [d > 0.0 for d in diff_620.values() if d is not None]
    side = "ABOVE" if above and all(above) else "BELOW" if above and not any(above) else "on both sides of"
    section = ("'Converged skin'" if summary["skin_model"] == "fe" else
               "'Finite-difference skin': the stringers' geometric push adds to it")
    notes.append(
        f"Loaded vs unloaded ({summary['skin_model']} skin, pressure on the FMC): strain at {P_HI_KPA:g} kPa "
        f"{at_620['0'] if at_620['0'] is None else round(at_620['0'], 5)} unloaded; loaded minus unloaded {signs or 'n/a'}: "
        f"the loaded curve lies {side} the unloaded one there (at {float(p_up[0]):g} kPa: {lows or 'n/a'}). This is the "
        "model's physics, not a tuning: for a prestretched membrane under pressure the end pull changes by "
        "(8/3)(delta/L)^2 (L N' - 3N), so where the tension N outweighs a third of L N' the load lowers the pull "
        f"and the cell extends more (mjcf/cell/README.md, {section}).")
    cross, cross_cell = summary["loaded_crossing_strain_by_load"], summary["loaded_crossing_strain_cell"]
    notes.append(
        "Crossing strain (loaded and unloaded curves cross): the converged static model (FE plate, FMC bonded "
        "over the rib tops) " + ", ".join(f"{q} kPa {'none' if v is None else f'{v:.4f}'}" for q, v in cross.items())
        + f"; the MuJoCo cell ({_SKIN_WORDS[summary['skin_model']]}, from its held points) "
        + ", ".join(f"{q} kPa {'none' if v is None else f'{v:.4f}'}" for q, v in cross_cell.items())
        + ". Below the cell's rest strain the crossing cannot be seen in a sweep.")
    for c in cases:
        if not c["reached"]:
            notes.append(f"fig77_cases: {c['note']}.")
    if 0.0 in loads:
        notes.append("fig77_cases: only loads > 0 (unloaded both deflect by gravity only, ~1e-3 mm).")
    return notes
