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
"""

from __future__ import annotations

import time

import mujoco
import numpy as np

from pammorph_mj.models import cell

from pammorph_mj.sim import cell as cell_sim

from pammorph_mj.core import units
from pammorph_mj.output.results import ExperimentResult, Figure, Line, Panel, Table
from pammorph_mj.scene.frames import Scene

THESIS_POINTS = ((585.0, 0.95), (620.0, 1.00))  # §3.4.3: 95 % at 585 kPa, 100 % at slightly over 620 kPa
(P_LO_KPA, E_LO), (P_HI_KPA, E_HI) = THESIS_POINTS
THESIS_LOSS_BELOW_LOSSLESS = 0.15   # §3.4.3: the measured cell sits ~15 % below its lossless prediction


def pressures_up(p_min_kpa: float, p_max_kpa: float, n_points: int) -> np.ndarray:
    """Evenly spaced supply pressures with the thesis's first point (585 kPa) included, increasing."""
    p = np.linspace(p_min_kpa, p_max_kpa, n_points)
    p_thesis = THESIS_POINTS[0][0]
    return np.unique(np.append(p, [p_thesis] if p_min_kpa < p_thesis < p_max_kpa else []))


def sweep(params: cell.CellParams, p_up_kpa, physics_dt_s: float | None = None,
          scene_frame_s: float | None = None) -> dict:
    """Up and back down; returns columns (p_gauge_kpa, strain, pam_force_n, skin_force_n, eps,
    max_speed, settle_s, up) and ``wall_s``, ``sim_s``, ``warnings``, ``scene`` (a
    :class:`~pammorph_mj.scene.frames.Scene` with a frame every ``scene_frame_s``, or None)."""
    sim = cell_sim.CellSimulation(params, physics_dt_s=physics_dt_s)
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
    return {**cols, "wall_s": wall, "sim_s": float(sim.data.time), "warnings": sim.warnings(), "scene": scene}


PRESSURE_TOLERANCE_KPA = 0.5   # a held PAM pressure sits within [numerics] equilibrium_pressure_pa of its supply


def strain_at(cols: dict, p_kpa: float) -> float | None:
    """Strain of the rising branch at ``p_kpa`` (interpolated between held points); None when
    ``p_kpa`` lies outside the simulated pressures (never an extrapolated or clamped value)."""
    up = cols["up"] == 1
    p = cols["p_gauge_kpa"][up]
    if not p.min() - PRESSURE_TOLERANCE_KPA <= p_kpa <= p.max() + PRESSURE_TOLERANCE_KPA:
        return None
    return float(np.interp(p_kpa, p, cols["strain"][up]))


def run(params: dict, quick: bool) -> ExperimentResult:
    prm = cell.load_params()
    table = cell.pam_table()
    p_up = pressures_up(float(params["p_min_kpa"]), float(params["p_max_kpa"]), int(params["n_points"]))
    s = sweep(prm, p_up, scene_frame_s=float(params["scene_frame_s"]))
    # closed-form predictions on a fine grid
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
    # Fig. 79b: PAM force the skin asks for at each strain (skin force / Eq. 1 / n), lossless
    strain_axis = np.linspace(0.0, 1.0, 41)
    th, _ = cell._kinematics(prm, strain_axis * law.active_length_m)
    required_pam = law.force_n(strain_axis * law.active_length_m) / (
        prm.xframe.pam.count * np.tan(th) * prm.xframe.geometry.attach_ratio)
    up = s["up"] == 1
    static = Table("static", {k: s[k] for k in ("p_gauge_kpa", "strain", "pam_force_n", "skin_force_n", "eps",
                                               "max_speed", "settle_s", "up")})
    tables = [
        static,
        Table("prediction", pred),
        Table("skin_demand", {"strain": strain_axis, "pam_force_required_n": required_pam,
                              "pam_force_required_calibrated_n": required_pam / prm.mechanism.efficiency}),
        Table("thesis", {"p_gauge_kpa": np.array([p for p, _ in THESIS_POINTS]),
                         "strain": np.array([e for _, e in THESIS_POINTS])}),
    ]
    figures = [Figure("fig79", "Morphing cell: strain vs PAM pressure and PAM force (cf. Fig. 79a/b)", (
        Panel("static performance (Fig. 79a)", "PAM pressure (kPa gauge)", "active-region strain", (
            Line("static", "p_gauge_kpa", "strain", "MuJoCo cell, up and down (strain from skin rest length 9.1 cm)", "s-"),
            Line("prediction", "p_gauge_kpa", "strain_calibrated", "closed form, calibrated eta"),
            Line("prediction", "p_gauge_kpa", "strain_lossless", "lossless prediction", "--"),
            Line("thesis", "p_gauge_kpa", "strain", "thesis §3.4.3", "o"))),
        Panel("PAM force vs prediction (Fig. 79b)", "active-region strain", "PAM force, one PAM (N)", (
            Line("static", "strain", "pam_force_n", "MuJoCo cell (load cell in line with a PAM)", "s"),
            Line("skin_demand", "strain", "pam_force_required_n", "skin budget / Eq. 1, lossless", "--"),
            Line("skin_demand", "strain", "pam_force_required_calibrated_n", "skin budget / Eq. 1 / eta"))),
    ), ncols=2)]
    curve = [{"p_gauge_kpa": float(p), "strain": float(e), "pam_force_n": float(f)}
             for p, e, f in zip(s["p_gauge_kpa"], s["strain"], s["pam_force_n"])]
    lossless_620 = cell.quasi_static_strain(prm, table, units.kpa_gauge_to_pa(P_HI_KPA), 1.0)
    lossless_585 = cell.quasi_static_strain(prm, table, units.kpa_gauge_to_pa(P_LO_KPA), 1.0)
    down = ~up
    at_lo, at_hi = strain_at(s, P_LO_KPA), strain_at(s, P_HI_KPA)
    summary = {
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
        "max_residual_speed": float(np.max(s["max_speed"])),
        "monotone": bool(np.all(np.diff(s["strain"][up]) > 0.0)),
        "skin_stiffness_n_m": law.stiffness_n_m,
        "skin_preload_n": law.preload_n,
        "strain_definition": f"cap displacement from the home pose / {1e2 * law.active_length_m:.1f} cm skin rest active length",
        "rest_strain_at_atmosphere": -law.preload_n / law.stiffness_n_m / law.active_length_m,
        "loss_below_lossless_strain_at_620kpa": None if at_hi is None else 1.0 - at_hi / lossless_620,
        "thesis_loss_below_lossless": THESIS_LOSS_BELOW_LOSSLESS,
        "real_time_factor": s["sim_s"] / s["wall_s"],
        "mujoco_warnings": s["warnings"],
    }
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
    return ExperimentResult("cell-static", tables, figures, summary, scene=s["scene"], notes=notes)
