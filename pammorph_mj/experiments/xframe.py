"""Experiment ``xframe``: the x-frame linkage against Eq. 1-2 and at 90 psig (thesis Fig. 5-7, 50).

Parts:
  (a) :func:`kinematics`: quasi-static sweep in MuJoCo over the start-to-100 % travel with a
      known summed PAM pull F_x on the tendons and the cap position-held by the crosshead servo;
      F_y/F_x and L_y/L_a from the simulation against Eq. 1-2, the virtual-work ratio from the
      tendon Jacobian, and the work balance. :func:`slow_sweep` records the linkage moving.
  (b) :func:`force_curve`: the MTS test of Fig. 6-7: a constant-pressure PAM, cap held at
      displacements from zero until the output force vanishes. Takes any PAM pull F(eps).
  (c) :func:`free_extension`: the cap loaded by a linear skin stiffness (Fig. 50), the PAM pull
      ramped up, the equilibrium extension found by simulation. Takes any PAM pull F(eps).

(b) and (c) use ``pammorph_mj.physics.pam`` (the PAM force table at constant pressure) through
:func:`pam_pull_at`; nothing here models PAM force.
"""

from __future__ import annotations

import dataclasses

import math
from typing import Callable

import mujoco
import numpy as np

from pammorph_mj.core import resources, units

from pammorph_mj.models import xframe

from pammorph_mj.sim import xframe as xframe_sim

from pammorph_mj.physics import linkage
from pammorph_mj.core.errors import ParameterError
from pammorph_mj.core.inputs import Parameters
from pammorph_mj.scene.meshes import box_mesh
from pammorph_mj.output.results import ExperimentResult, Figure, Line, Panel, Table
from pammorph_mj.scene.frames import Scene, SceneFrame
from pammorph_mj.core.validation import build, check_range, load_toml
from pammorph_mj.physics import pam
from pammorph_mj.physics.skin import budget as skin_budget, load_skin

PamPull = Callable[[np.ndarray], np.ndarray]  # contraction ratio eps -> pull of one PAM (N)


# --------------------------------------------------------------------------------------------
# (a) kinematics
# --------------------------------------------------------------------------------------------

def kinematics(xf: xframe.XFrame, n_points: int, pam_tension_n: float, settle_s: float) -> dict:
    """Quasi-static sweep and its comparison with Eq. 1-2.

    Returns:
      dict of columns (n_points,) plus scalars ``max_force_rel_error``,
      ``max_length_rel_error``, ``max_vw_rel_error`` and ``work_rel_error`` (the trapezoidal
      integral of F_y dL_y against F_x times the PAM shortening).
    """
    a = xf.params.geometry.attach_ratio
    r = xframe_sim.quasi_static_sweep(xf, n_points, pam_tension_n, settle_s=settle_s)
    th = r["leg_angle_rad"]
    r["force_ratio_sim"] = r["output_force_n"] / r["pam_tension_n"]
    r["force_ratio_eq1"] = linkage.force_ratio(th, a)
    r["length_ratio_sim"] = r["active_length_m"] / r["pam_length_m"]
    r["length_ratio_eq2"] = linkage.length_ratio(th, a)
    r["force_rel_error"] = r["force_ratio_sim"] / r["force_ratio_eq1"] - 1.0
    r["length_rel_error"] = r["length_ratio_sim"] / r["length_ratio_eq2"] - 1.0
    r["vw_rel_error"] = r["vw_force_ratio"] / r["force_ratio_eq1"] - 1.0
    work_out = np.trapezoid(r["output_force_n"], r["active_length_m"])
    work_in = np.trapezoid(r["pam_tension_n"], -r["pam_length_m"])
    r["max_force_rel_error"] = float(np.max(np.abs(r["force_rel_error"])))
    r["max_length_rel_error"] = float(np.max(np.abs(r["length_rel_error"])))
    r["max_vw_rel_error"] = float(np.max(np.abs(r["vw_rel_error"])))
    r["work_rel_error"] = float(work_out / work_in - 1.0)
    return r


def active_length_at_pam_length(sweep: dict, pam_length_m: float) -> float:
    """L_y of the simulated sweep where the PAMs have length ``pam_length_m`` (interpolated)."""
    la, ly = sweep["pam_length_m"][::-1], sweep["active_length_m"][::-1]  # increasing L_a
    tol = 1e-3 * (la[-1] - la[0])  # the held ends may miss the asked ones by the servo's last error
    if not la[0] - tol <= pam_length_m <= la[-1] + tol:
        raise ParameterError(f"pam_length_m={pam_length_m:g} outside the sweep [{la[0]:g}, {la[-1]:g}]")
    i = int(np.clip(np.searchsorted(la, pam_length_m), 1, len(la) - 1))  # linear, extrapolates at the ends
    return float(ly[i - 1] + (ly[i] - ly[i - 1]) * (pam_length_m - la[i - 1]) / (la[i] - la[i - 1]))


def _scene_static(xf: xframe.XFrame) -> dict:
    m = xf.model
    meshes = {}
    for geom, entity in (("root_rail", "root_rail"), ("leg_a_bar", "leg_a/bar"), ("leg_b_bar", "leg_b/bar"),
                         ("cap_plate", "cap/plate")):
        gid = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, geom)
        v, t = box_mesh(m.geom_size[gid])
        meshes[entity] = (v + m.geom_pos[gid], t)
    return meshes


def _scene_frame(xf: xframe.XFrame) -> SceneFrame:
    m, d = xf.model, xf.data
    tf = {}
    for body in ("leg_a", "leg_b", "cap"):
        bid = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, body)
        w, x, y, z = d.xquat[bid]
        tf[body] = (d.xpos[bid].copy(), np.array([x, y, z, w]))
    pams = [np.array([d.site_xpos[m.wrap_objid[m.tendon_adr[t] + k]] for k in range(m.tendon_num[t])])
            for t in xf._tendon]
    return SceneFrame(time_s=float(d.time), transforms=tf, lines={"pams": pams}, radii={"pams": 0.003})


def slow_sweep(xf: xframe.XFrame, pam_tension_n: float, duration_s: float, sample_hz: float,
               frame_hz: float) -> tuple[dict, Scene]:
    """Crosshead out to 100 % extension and back on a raised-cosine profile, constant PAM pull.

    Returns:
      (columns sampled at ``sample_hz``, scene with frames at ``frame_hz``).
    """
    check_range("duration_s", duration_s, 0.0, 600.0, lo_open=True)
    xf.reset()
    xframe_sim.hold(xf, 0.0, pam_tension_n)  # start from rest under the pull
    offset = float(xf.data.ctrl[xf._head])  # servo target that holds zero displacement
    xf.data.time = 0.0
    dt = xf.model.opt.timestep
    n = int(round(duration_s / dt))
    every = max(1, int(round(1.0 / (sample_hz * dt))))
    every_frame = max(1, int(round(1.0 / (frame_hz * dt))))
    travel = xf.params.geometry.travel_m
    rows, scene = [], Scene(static_meshes=_scene_static(xf))
    a = xf.params.geometry.attach_ratio
    for i in range(n + 1):
        if i % every == 0:
            mujoco.mj_forward(xf.model, xf.data)
            th = float(np.mean(xf.leg_angles_rad()))
            rows.append((xf.data.time, xf.displacement_m(), xf.active_length_m(), th, xf.output_force_n(),
                         float(np.sum(xf.pam_tension_n())), float(linkage.force_ratio(th, a)),
                         float(np.max(xf.pin_gaps_m())), xf.symmetry_error_m()))
        if i % every_frame == 0:
            scene.frames.append(_scene_frame(xf))
        if i < n:
            phase = (i + 1) / n
            xf.set_crosshead(offset + 0.5 * travel * (1.0 - math.cos(2.0 * math.pi * phase)))
            xf.step()
    cols = np.array(rows).T
    names = ("time_s", "displacement_m", "active_length_m", "leg_angle_rad", "output_force_n",
             "pam_tension_n", "force_ratio_eq1", "max_pin_gap_m", "symmetry_error_m")
    return dict(zip(names, cols)), scene


# --------------------------------------------------------------------------------------------
# (b), (c): with a PAM pull F(eps)
# --------------------------------------------------------------------------------------------

def pam_pull_at(pressure_pa: float, params_path=None) -> tuple[PamPull, float]:
    """The x-frame PAM's pull F(eps) at constant absolute pressure, and its free contraction.

    Builds the force table of ``[pam.geometry]`` / ``[pam.grid]`` of ``xframe.toml`` with
    :mod:`pammorph_mj.physics.pam`.
    """

    path = params_path or resources.package_data("xframe.toml")
    doc = load_toml(path)["pam"]
    geom = pam.geometry_from_mapping(doc["geometry"], f"{path} [pam.geometry]")
    grid = build(pam.TableGrid, doc["grid"], f"{path} [pam.grid]")
    table = pam.PamTable.from_model(geom, grid.p_pa(), grid.eps())
    eps_free = pam.free_contraction(pressure_pa, geom)

    def pull(eps):
        eps = np.asarray(eps, dtype=float)
        return table.force(np.full_like(eps, pressure_pa), eps)

    return pull, float(eps_free)


def zero_force_displacement(params: xframe.XFrameParams, eps_zero: float) -> float:
    """Cap displacement at which the PAMs reach contraction ``eps_zero`` (closed-form geometry)."""
    g = params.geometry
    la = g.actuator_length_start_m - eps_zero * params.pam.active_length_m
    theta = math.acos(la / (2.0 * g.attach_distance_m))
    return float(linkage.active_length(theta, g.leg_length_m) - g.active_length_start_m)


def force_curve(xf: xframe.XFrame, pull: PamPull, max_displacement_m: float, n_points: int,
                settle_s: float, displacements_m=None) -> dict:
    """MTS test: cap held at ``n_points`` displacements in [0, max], PAM pull F(eps) of its length.

    The PAM pull follows the tendon length of the held configuration (two passes, the
    second at the settled length). Returns columns (n_points,), plus the Eq. 1 prediction
    ``output_force_eq1_n`` = n F(eps) (L_ap/(L/2)) tan(theta) at the simulated angle.
    """
    if displacements_m is None:
        xf.reset()
        displacements_m = np.linspace(0.0, max_displacement_m, n_points)
    p = xf.params
    rows = []
    for x in displacements_m:
        g = p.geometry
        theta = linkage.angle_from_active_length(g.active_length_start_m + x, g.leg_length_m)
        la = float(linkage.actuator_length(theta, g.attach_distance_m))
        for _ in range(2):
            tension = float(pull(p.pam_contraction(la)))
            pt = xframe_sim.hold(xf, float(x), p.pam.count * tension, settle_s=settle_s)
            la = pt.pam_length_m
        eps = float(p.pam_contraction(pt.pam_length_m))
        rows.append((pt.active_length_m - g.active_length_start_m, pt.leg_angle_rad, eps, pt.pam_tension_n,
                     pt.output_force_n,
                     p.pam.count * float(pull(eps)) * float(linkage.force_ratio(pt.leg_angle_rad, g.attach_ratio)),
                     pt.max_pin_gap_m))
    names = ("displacement_m", "leg_angle_rad", "pam_contraction", "pam_tension_n", "output_force_n",
             "output_force_eq1_n", "max_pin_gap_m")
    return dict(zip(names, np.array(rows).T))


def mts_cycles(xf: xframe.XFrame, pull: PamPull, max_displacement_m: float, n_points: int, settle_s: float,
               cycles: int) -> dict:
    """The MTS protocol of §1.3.3: extend from zero until the force vanishes and return, ``cycles``
    times without resetting the model; the curve is the average over every pass at each point.

    Returns the averaged columns (as :func:`force_curve`) plus ``hysteresis_n``, the largest
    difference between any two passes at one displacement.
    """
    xf.reset()
    grid = np.linspace(0.0, max_displacement_m, n_points)
    passes = []
    for _ in range(cycles):
        out = force_curve(xf, pull, max_displacement_m, n_points, settle_s, displacements_m=grid)
        back = force_curve(xf, pull, max_displacement_m, n_points, settle_s, displacements_m=grid[::-1])
        passes += [out, {k: v[::-1] for k, v in back.items()}]
    mean = {k: np.mean([ps[k] for ps in passes], axis=0) for k in passes[0]}
    forces = np.array([ps["output_force_n"] for ps in passes])
    mean["hysteresis_n"] = float(np.max(forces.max(axis=0) - forces.min(axis=0)))
    mean["max_pin_gap_m"] = np.max([ps["max_pin_gap_m"] for ps in passes], axis=0)
    return mean


def free_extension(params: xframe.XFrameParams, pull: PamPull, skin_stiffness_n_m: float,
                   ramp_s: float, hold_s: float, sample_hz: float) -> dict:
    """Cap against a linear skin spring (the crosshead servo re-tuned through MjSpec: kp = k_skin,
    target zero), the PAM pull ramped from zero to F(eps) over ``ramp_s``, then held.

    Returns:
      columns sampled at ``sample_hz`` (time series) and the final ``extension_m``.
    """
    check_range("skin_stiffness_n_m", skin_stiffness_n_m, 0.0, 1e6, lo_open=True)
    spec = xframe.build_spec(params)
    # Critical damping 2 sqrt(k m) of the cap on the skin spring keeps the hold short, with the
    # moving mass taken as twice the cap's (the legs and carriers move with it); a numerical
    # choice of the quasi-static test with no effect on the settled extension.
    kv = 2.0 * math.sqrt(skin_stiffness_n_m * params.structure.cap_mass_kg * 2.0)
    spec.actuator(xframe.CROSSHEAD).set_to_position(kp=skin_stiffness_n_m, kv=kv)
    xf = xframe.XFrame(params, spec.compile())
    dt = xf.model.opt.timestep
    n = int(round((ramp_s + hold_s) / dt))
    every = max(1, int(round(1.0 / (sample_hz * dt))))
    rows = []
    for i in range(n + 1):
        eps = params.pam_contraction(float(np.mean(xf.pam_lengths_m())))
        ramp = min(1.0, xf.data.time / ramp_s)
        xf.set_pam_tension(ramp * float(pull(eps)))
        if i % every == 0:
            rows.append((xf.data.time, xf.displacement_m(), float(eps), float(np.sum(xf.pam_tension_n())),
                         xf.output_force_n()))
        if i < n:
            xf.step()
    names = ("time_s", "displacement_m", "pam_contraction", "pam_tension_n", "skin_force_n")
    out = dict(zip(names, np.array(rows).T))
    out["extension_m"] = xf.displacement_m()
    out["warnings"] = xf.warnings()
    return out


def curve_intersection(displacement_m, available_n, required_n) -> float:
    """First displacement where the available force falls to the required force (linear interp.)."""
    diff = np.asarray(available_n) - np.asarray(required_n)
    idx = np.nonzero(diff <= 0.0)[0]
    if len(idx) == 0 or idx[0] == 0:
        return float("nan")
    i = idx[0]
    x0, x1 = displacement_m[i - 1], displacement_m[i]
    return float(x0 + (x1 - x0) * diff[i - 1] / (diff[i - 1] - diff[i]))


# --------------------------------------------------------------------------------------------
# runner
# --------------------------------------------------------------------------------------------

def _add_warnings(warn: dict, more: dict) -> None:
    """Adds the MuJoCo warning counts ``more`` (name -> count) into ``warn``."""
    for name, count in more.items():
        warn[name] = warn.get(name, 0) + count


def _kinematics_tables(k: dict, g) -> list[Table]:
    """(a): the simulated sweep beside Eq. 1-2, and the closed forms over the travel."""
    in_ = units.m_to_in
    kin_table = Table("kinematics", {
        "leg_angle_deg": np.degrees(k["leg_angle_rad"]),
        "displacement_in": in_(k["displacement_m"]),
        "active_length_in": in_(k["active_length_m"]),
        "pam_length_in": in_(k["pam_length_m"]),
        "pam_pull_n": k["pam_tension_n"],
        "output_force_n": k["output_force_n"],
        "force_ratio_sim": k["force_ratio_sim"],
        "force_ratio_vw": k["vw_force_ratio"],
        "force_ratio_eq1": k["force_ratio_eq1"],
        "length_ratio_sim": k["length_ratio_sim"],
        "length_ratio_eq2": k["length_ratio_eq2"],
        "force_rel_error": k["force_rel_error"],
        "length_rel_error": k["length_rel_error"],
        "max_pin_gap_um": 1e6 * k["max_pin_gap_m"],
    })
    th = np.linspace(g.start_angle_rad, g.full_angle_rad, 200)
    closed = Table("closed_form", {
        "leg_angle_deg": np.degrees(th),
        "force_ratio_eq1": linkage.force_ratio(th, g.attach_ratio),
        "length_ratio_eq2": linkage.length_ratio(th, g.attach_ratio),
        "active_length_in": in_(linkage.active_length(th, g.leg_length_m)),
        "pam_length_in": in_(linkage.actuator_length(th, g.attach_distance_m)),
    })
    return [kin_table, closed]


def _sweep_table(sw: dict) -> Table:
    """The slow crosshead sweep's time series."""
    return Table("sweep", {
        "time_s": sw["time_s"],
        "displacement_in": units.m_to_in(sw["displacement_m"]),
        "leg_angle_deg": np.degrees(sw["leg_angle_rad"]),
        "output_force_n": sw["output_force_n"],
        "force_ratio_sim": sw["output_force_n"] / sw["pam_tension_n"],
        "force_ratio_eq1": sw["force_ratio_eq1"],
        "max_pin_gap_um": 1e6 * sw["max_pin_gap_m"],
        "symmetry_error_um": 1e6 * sw["symmetry_error_m"],
    })


def _kinematics_summary(p: xframe.XFrameParams, k: dict, sw: dict, warn: dict) -> dict:
    """(a) and the slow sweep: Eq. 1-2 errors, the geometry, the pin gaps (``warn`` kept by reference)."""
    g = p.geometry
    in_ = units.m_to_in
    return {
        "ly_start_in": in_(float(k["active_length_m"][0])),
        "ly_full_in": in_(active_length_at_pam_length(k, g.actuator_length_full_m)),
        "kinematics_max_rel_error": max(k["max_force_rel_error"], k["max_length_rel_error"]),
        "force_ratio_max_rel_error": k["max_force_rel_error"],
        "length_ratio_max_rel_error": k["max_length_rel_error"],
        "virtual_work_ratio_max_rel_error": k["max_vw_rel_error"],
        "work_balance_rel_error": k["work_rel_error"],
        "leg_length_in": in_(g.leg_length_m),
        "start_angle_deg": math.degrees(g.start_angle_rad),
        "full_angle_deg": math.degrees(g.full_angle_rad),
        "pam_length_start_in": in_(g.actuator_length_start_m),
        "pam_stroke_in": in_(g.actuator_stroke_m),
        "pam_required_contraction": p.required_contraction,
        "pam_ideal_free_contraction": p.pam.free_contraction,
        "max_pin_gap_m": float(max(np.max(k["max_pin_gap_m"]), np.max(sw["max_pin_gap_m"]))),
        "max_symmetry_error_m": float(max(np.max(k["symmetry_error_m"]), np.max(sw["symmetry_error_m"]))),
        "sweep_force_ratio_max_rel_error": float(np.max(np.abs(
            sw["output_force_n"] / sw["pam_tension_n"] / sw["force_ratio_eq1"] - 1.0))),
        "mujoco_warnings": warn,
    }


def _kinematics_figures() -> list[Figure]:
    """(a) against Eq. 1-2, and the slow sweep."""
    return [
        Figure("kinematics", "X-frame kinematics: MuJoCo quasi-static sweep vs Eq. 1-2", (
            Panel("F_y / F_x (Eq. 1)", "leg angle from chord (deg)", "F_y / F_x", (
                Line("closed_form", "leg_angle_deg", "force_ratio_eq1", "Eq. 1"),
                Line("kinematics", "leg_angle_deg", "force_ratio_sim", "MuJoCo, crosshead force", "o"),
                Line("kinematics", "leg_angle_deg", "force_ratio_vw", "MuJoCo, virtual work", "x"))),
            Panel("L_y / L_a (Eq. 2)", "leg angle from chord (deg)", "L_y / L_a", (
                Line("closed_form", "leg_angle_deg", "length_ratio_eq2", "Eq. 2"),
                Line("kinematics", "leg_angle_deg", "length_ratio_sim", "MuJoCo", "o"))),
            Panel("relative error vs Eq. 1-2", "leg angle from chord (deg)", "relative error", (
                Line("kinematics", "leg_angle_deg", "force_rel_error", "F_y/F_x"),
                Line("kinematics", "leg_angle_deg", "length_rel_error", "L_y/L_a"))),
            Panel("lengths", "leg angle from chord (deg)", "length (in)", (
                Line("closed_form", "leg_angle_deg", "active_length_in", "L_y closed form"),
                Line("closed_form", "leg_angle_deg", "pam_length_in", "L_a closed form"),
                Line("kinematics", "leg_angle_deg", "active_length_in", "L_y MuJoCo", "o"),
                Line("kinematics", "leg_angle_deg", "pam_length_in", "L_a MuJoCo", "o"))),
        ), ncols=2),
        Figure("sweep", "Slow crosshead sweep at constant PAM pull", (
            Panel("cap displacement", "time (s)", "displacement (in)", (
                Line("sweep", "time_s", "displacement_in"),)),
            Panel("output force", "time (s)", "F_y (N)", (Line("sweep", "time_s", "output_force_n"),)),
            Panel("force ratio", "time (s)", "F_y / F_x", (
                Line("sweep", "time_s", "force_ratio_sim", "MuJoCo"),
                Line("sweep", "time_s", "force_ratio_eq1", "Eq. 1 at the simulated angle"))),
        )),
    ]


def _constant_pressure(xf: xframe.XFrame, p: xframe.XFrameParams, params: Parameters, warn: dict) -> dict:
    """(b) the MTS cycles and (c) the free extension at ``pressure_psig``, with the Fig. 50 check:
    the cell skin's required force (skin budget, pammorph_mj.physics.skin) against the x-frame's
    available force, both at the same fraction of their 100 % extension. Adds the MuJoCo warnings
    of both to ``warn``."""
    g = p.geometry
    pull, eps_free = pam_pull_at(units.psig_to_pa(float(params.pressure_psig)))
    x_zero = zero_force_displacement(p, eps_free)
    fc = mts_cycles(xf, pull, x_zero, int(params.force_curve_points), float(params.settle_s),
                    int(params.mts_cycles))
    _add_warnings(warn, xf.warnings())
    k_skin = float(params.skin_force_full_n) / g.travel_m
    skin = k_skin * fc["displacement_m"]
    fe = free_extension(p, pull, k_skin, float(params.ramp_s), float(params.hold_s),
                        float(params.sweep_sample_hz))
    _add_warnings(warn, fe["warnings"])
    cell = load_skin("cell_skin")
    ext_frac = fc["displacement_m"] / g.active_length_start_m
    required = skin_budget.required_force_n(cell, ext_frac * cell.active_length_m)
    return {"fc": fc, "fe": fe, "x_zero": x_zero, "k_skin": k_skin, "skin": skin, "required": required,
            "x_max_curve": curve_intersection(fc["displacement_m"], fc["output_force_n"], skin),
            "x_max_cell": curve_intersection(fc["displacement_m"], fc["output_force_n"], required),
            "available_100": float(np.interp(1.0, ext_frac, fc["output_force_n"])),
            "required_100": float(skin_budget.required_force_n(cell, cell.active_length_m)[0])}


def _force_tables(cp: dict, g) -> list[Table]:
    """(b) the force curve beside Eq. 1, the skin designs; (c) the free extension's time series."""
    in_ = units.m_to_in
    fc, fe = cp["fc"], cp["fe"]
    return [
        Table("force_curve", {
            "displacement_in": in_(fc["displacement_m"]),
            "extension_pct": 100.0 * fc["displacement_m"] / g.active_length_start_m,
            "pam_contraction": fc["pam_contraction"],
            "output_force_n": fc["output_force_n"],
            "output_force_eq1_n": fc["output_force_eq1_n"],
            "skin_force_n": cp["skin"],
            "cell_skin_required_n": cp["required"],
        }),
        Table("free_extension", {
            "time_s": fe["time_s"],
            "displacement_in": in_(fe["displacement_m"]),
            "pam_contraction": fe["pam_contraction"],
            "pam_pull_n": fe["pam_tension_n"],
            "skin_force_n": fe["skin_force_n"],
        }),
    ]


def _force_figure(pressure_psig: float) -> Figure:
    """(b) and (c) at constant pressure (cf. Fig. 5b, 7, 50)."""
    return Figure("force_curve", f"X-frame output at {pressure_psig:g} psig (cf. Fig. 5b, 7, 50)", (
        Panel("force vs extension", "extension (% of L_y0)", "F_y (N)", (
            Line("force_curve", "extension_pct", "output_force_n", "MuJoCo, PAM table", "o-"),
            Line("force_curve", "extension_pct", "output_force_eq1_n", "Eq. 1 x PAM table"),
            Line("force_curve", "extension_pct", "skin_force_n", "linear skin (design)", "--"),
            Line("force_curve", "extension_pct", "cell_skin_required_n", "cell skin budget (Fig. 50)", ":"))),
        Panel("free extension against the skin", "time (s)", "displacement (in)", (
            Line("free_extension", "time_s", "displacement_in"),)),
    ))


def _force_summary(cp: dict, g, mts_cycles_n: int, warn: dict) -> dict:
    """(b)/(c): blocked force, the force curve (21 points at most), extensions, Fig. 50 margins."""
    in_ = units.m_to_in
    fc = cp["fc"]
    i_fc = np.linspace(0, len(fc["displacement_m"]) - 1, min(21, len(fc["displacement_m"]))).round().astype(int)
    return {
        "blocked_force_n": float(fc["output_force_n"][0]),
        "mts_cycles": mts_cycles_n,
        "force_curve_hysteresis_n": fc["hysteresis_n"],
        "force_curve": [{"displacement_in": float(in_(d)), "force_n": float(f)}
                        for d, f in zip(fc["displacement_m"][i_fc], fc["output_force_n"][i_fc])],
        # largest |MuJoCo - Eq. 1 x table| over the curve, relative to the blocked force
        "force_curve_max_rel_error_vs_eq1": float(np.max(np.abs(
            fc["output_force_n"] - fc["output_force_eq1_n"])) / fc["output_force_eq1_n"][0]),
        "zero_force_displacement_in": in_(cp["x_zero"]),
        "max_pin_gap_90psig_m": float(np.max(fc["max_pin_gap_m"])),
        "max_extension_90psig": cp["fe"]["extension_m"] / g.active_length_start_m,
        "max_extension_curve_90psig": cp["x_max_curve"] / g.active_length_start_m,
        "skin_stiffness_n_m": cp["k_skin"],
        "fig50_available_force_at_100pct_n": cp["available_100"],
        "fig50_required_force_at_100pct_n": cp["required_100"],
        "fig50_force_margin_at_100pct": cp["available_100"] / cp["required_100"],
        "max_extension_vs_cell_skin_90psig": cp["x_max_cell"] / g.active_length_start_m,
        "mujoco_warnings": warn,
    }


_NOTES = (
    "Geometry: theta from the chordwise axis, one bay, L_y = L sin(theta), L_a = 2 L_ap cos(theta); "
    "F_x in Eq. 1 is the summed tension of the two PAMs.",
    "ly_full_in is the simulated L_y where the PAM tendons have shortened by the closed-form stroke.",
    "Parts (b)/(c): quasi-static constant-pressure PAM from pammorph_mj.physics.pam (ideal-geometry "
    "table with the bladder's elastic loss) and the PAMs' braid friction (xframe.toml [pam] "
    "braid_frictionloss_n, dry friction on the PAM tendons; part (a) runs without it), no pin friction; the thesis's "
    "measured curve (Fig. 7) lies below its prediction because of mechanism losses.",
)


def run(params: Parameters, quick: bool) -> ExperimentResult:
    """Runs (a) kinematics, the slow sweep, and (b)/(c) at ``pressure_psig``."""
    p = xframe.load_params()
    # (a) checks the linkage against Eq. 1-2: without the PAMs' braid friction, which (b)/(c) have
    xf = xframe.XFrame(dataclasses.replace(p, pam=dataclasses.replace(p.pam, braid_frictionloss_n=0.0)))
    k = kinematics(xf, int(params.kinematics_points), float(params.kinematics_pull_n),
                   float(params.settle_s))
    warn = dict(xf.warnings())
    sw, scene = slow_sweep(xf, float(params.kinematics_pull_n), float(params.sweep_duration_s),
                           float(params.sweep_sample_hz), float(params.scene_frame_hz))
    _add_warnings(warn, xf.warnings())
    summary = _kinematics_summary(p, k, sw, warn)
    cp = _constant_pressure(xframe.XFrame(p), p, params, warn)
    summary.update(_force_summary(cp, p.geometry, int(params.mts_cycles), warn))
    tables = _kinematics_tables(k, p.geometry) + [_sweep_table(sw)] + _force_tables(cp, p.geometry)
    figures = _kinematics_figures() + [_force_figure(params.pressure_psig)]
    return ExperimentResult("xframe", tables, figures, summary, scene=scene, notes=list(_NOTES),
                            scene_caption="slow kinematics sweep under a constant pull")
