"""Experiment ``cell-dynamic``: 1 Hz cycling of the morphing cell through the valve (thesis §3.4.3).

(a) Open loop: the valve square-waved at 1 Hz between fully open to the supply (0 V) and fully
    open to exhaust (10 V), supply slightly over 620 kPa (``supply_kpa``): rest to ~100 % strain.
(b) Closed loop: span tracking of a 1 Hz raised cosine between ``ref_min_strain`` and
    ``ref_max_strain`` with the PID retuned for the cell: Ziegler-Nichols on the cell's own
    P-only loop measured about mid-stroke with a small step (:func:`mid_stroke_ultimate_gain`;
    ``cell.toml [control]`` says why not from rest), PID rule, then the thesis's experimental
    variant (``integral_factor``, Butterworth at ``filter_cutoff_hz`` on the sensor). Candidate
    tunings (ZN on the first version's large-signal Ku/Tu, a historical reference value kept in
    ``cell.toml [control]`` and not recomputed; Tyreus-Luyben; P-only at ``p_only_kp_v_m``; the
    chosen gains scaled) are tracked too: table ``tuning``.
(c) The open-loop cycle of (a) and the closed-loop tracking of (b), same gains, with the skin
    under ``load_kpa`` (§3.4.2: 9.58 kPa = 200 psf) on the skin's FMC: the sag and the skin's
    end-pull change load the PAMs through the model. A 3-D scene of the last loaded closed-loop
    cycle (the deformed FMC, ribs, stringers; the unloaded one when ``load_kpa = 0``) goes to
    rerun ``/scene``.

Skin (``skin``): "fe" (default: the converged FE skin solved natively by the ``pammorph.skinrom``
plugin, :mod:`pammorph_mj.models.skin_rom`; the tuning runs on it too), "fd" (the
finite-difference flex skin, ``pammorph.skin``, not mesh-converged) or "reduced" (the one-tendon
skin, fast, unloaded only: ``load_kpa = 0``).
"""

from __future__ import annotations

import time

import numpy as np

from pammorph_mj.models import cell

from pammorph_mj.sim import cell as cell_sim

from pammorph_mj.core import units
from pammorph_mj.core.inputs import Parameters
from pammorph_mj import control as ctl
from pammorph_mj.output.results import ExperimentResult, Figure, Line, Panel, Table
from pammorph_mj.scene.frames import Scene


def square_valve(freq_hz: float):
    return lambda t: 0.0 if (t * freq_hz) % 1.0 < 0.5 else 10.0


class GainSwitch:
    """Runs controller ``first`` up to ``switch_s`` (control time from the first call), then
    ``second``; quacks like :class:`~pammorph_mj.control.DisplacementController` for
    :meth:`CellSimulation.run` (``.pid.dt_s``, ``.step``)."""

    def __init__(self, first: ctl.DisplacementController, second: ctl.DisplacementController, switch_s: float):
        if first.pid.dt_s != second.pid.dt_s:
            raise ValueError("both controllers must share one control period")
        self.first, self.second, self.switch_s = first, second, float(switch_s)
        self.pid = first.pid
        self._k = 0

    def step(self, reference_m, measurement_m):
        self._k += 1
        active = self.first if (self._k - 1) * self.pid.dt_s < self.switch_s - 1e-12 else self.second
        return active.step(reference_m, measurement_m)


def pointwise_dt_sensitivity(prm: cell.CellParams, skin: str, load_kpa: float, duration_s: float = 1.0,
                             sample_s: float = 0.002) -> dict:
    """The open-loop 1 Hz square wave (valve 0 / 9.6 V, mjcf/cell/README.md's time-step case) at
    the cell's step and at half of it: the largest pointwise strain difference over the run, at
    common instants every ``sample_s``, as a fraction of the strain range (and absolute)."""
    dt = prm.numerics.timestep_s
    out = {}
    for key, h in (("base", dt), ("half", 0.5 * dt)):
        p = prm if key == "base" else prm.replace(numerics={"timestep_s": h})
        sim = cell_sim.CellSimulation(p, skin=skin, skin_pressure_pa=1e3 * load_kpa if skin != "reduced" else 0.0)
        sim.reset()
        valve = lambda t: 4.8 - 4.8 * float(np.sign(np.sin(2.0 * np.pi * t)))
        out[key] = sim.run(duration_s, valve, record_every=int(round(sample_s / h))).strain
    a, b = out["base"], out["half"]
    n = min(len(a), len(b))
    diff = float(np.max(np.abs(a[:n] - b[:n])))
    return {"relative": diff / float(np.ptp(a)), "abs_strain": diff, "dt_s": [dt, 0.5 * dt]}


def mid_stroke_ultimate_gain(sim: cell_sim.CellSimulation, prm: cell.CellParams, rtol: float) -> dict:
    """Ultimate gain about mid-stroke (``cell.toml [control]``): PI hold at ``zn_mid_strain``, then
    P-only with gain kp and a ``zn_step_strain`` step; "oscillating" = peak-to-peak strain in the
    last third of the window >= ``zn_sustained_p2p_strain``. Bisection on kp to ``rtol``.

    Returns:
      dict: ku_v_m, tu_s (period measured at the smallest oscillating kp), p2p_below, p2p_above
      (strain swings at the final bracket), iterations.
    """
    c = prm.control
    dt = prm.pneumatics.control_dt_s

    def simulate(kp):
        sim.reset()
        hold = ctl.DisplacementController(ctl.PIDParams(kp=c.zn_hold_kp_v_m, ki=c.zn_hold_ki_v_m_s, kd=0.0, dt_s=dt))
        p_only = ctl.DisplacementController(ctl.PIDParams(kp=kp, ki=0.0, kd=0.0, dt_s=dt))
        ts = c.zn_hold_s
        h = sim.run(ts + c.zn_window_s, controller=GainSwitch(hold, p_only, ts),
                    reference=lambda t: c.zn_mid_strain + (c.zn_step_strain if t >= ts else 0.0))
        last = h.time_s >= ts + c.zn_window_s * 2.0 / 3.0
        p2p = float(np.ptp(h.strain[last]))
        osc = ctl.measure_oscillation(h.time_s, h.extension_m, discard_s=ts + c.zn_window_s / 3.0)
        return p2p, osc.period_s

    calls = 0
    lo, hi = c.kp_lo_v_m, c.kp_hi_v_m
    p2p_lo, _ = simulate(lo)
    p2p_hi, tu = simulate(hi)
    calls += 2
    if p2p_lo >= c.zn_sustained_p2p_strain or p2p_hi < c.zn_sustained_p2p_strain:
        raise ValueError(f"ultimate-gain bracket [{lo}, {hi}] V/m does not straddle the onset "
                         f"(swings {p2p_lo:.3g}, {p2p_hi:.3g})")
    while hi - lo > rtol * hi:
        mid = 0.5 * (lo + hi)
        p2p, period = simulate(mid)
        calls += 1
        if p2p >= c.zn_sustained_p2p_strain:
            hi, p2p_hi, tu = mid, p2p, period
        else:
            lo, p2p_lo = mid, p2p
    return {"ku_v_m": 0.5 * (lo + hi), "tu_s": float(tu), "p2p_below_strain": p2p_lo,
            "p2p_above_strain": p2p_hi, "iterations": calls}


TYREUS_LUYBEN_PID = (1.0 / 2.2, 2.2, 1.0 / 6.3)  # kp/Ku, Ti/Tu, Td/Tu


def pid_from_ultimate(ku: float, tu: float, rule: str, prm: cell.CellParams):
    """(PIDParams, SensorParams): the rule's PID ("ZN" or "TL") then the §2.5 experimental variant."""
    if rule == "ZN":
        return cell.tuned_pid(prm, ku, tu)
    if rule == "TL":
        a, ti, td = TYREUS_LUYBEN_PID
        return cell.tuned_pid(prm, ku, tu, ctl.Gains(kp=a * ku, ki=a * ku / (ti * tu), kd=a * ku * td * tu))
    raise ValueError(f"rule={rule!r}: 'ZN' or 'TL'")


def tracking(sim: cell_sim.CellSimulation, pid: ctl.PIDParams, sensor: ctl.SensorParams | None, reference,
             duration_s: float, eval_from_s: float, record_every: int = 1, on_control=None):
    """Closed-loop run from rest; returns (history, rms strain error, max |error|, valve-saturated
    fraction) over ``t >= eval_from_s``."""
    sim.reset()
    h = sim.run(duration_s, controller=ctl.DisplacementController(pid, sensor), reference=reference,
                record_every=record_every, on_control=on_control)
    last = h.tail(eval_from_s)
    err = last.strain - last.reference_strain
    sat = float(np.mean((last.voltage_v <= pid.v_min + 1e-9) | (last.voltage_v >= pid.v_max - 1e-9)))
    return h, float(np.sqrt(np.mean(err ** 2))), float(np.max(np.abs(err))), sat


def _table(name: str, h: cell_sim.CellHistory) -> Table:
    cols = {"time_s": h.time_s, "strain": h.strain, "reference_strain": h.reference_strain,
            "span_error_strain": h.strain - h.reference_strain, "voltage_v": h.voltage_v,
            "p_gauge_kpa": units.pa_to_kpa_gauge(h.p_pa), "mdot_valve_g_s": 1e3 * h.mdot_valve_kg_s,
            "pam_force_n": h.pam_force_n, "skin_force_n": h.skin_force_n}
    if "rib_deflection_m" in h.columns:     # fe or fd skin
        cols.update({"rib_deflection_mm": 1e3 * h.rib_deflection_m,
                     "fmc_rel_deflection_mm": 1e3 * h.fmc_rel_deflection_m,
                     "skin_pressure_kpa": 1e-3 * h.skin_pressure_pa})
    return Table(name, cols)


class _Clock:
    """Simulated and wall time of the runs it times (a run may reset the simulation's clock)."""

    def __init__(self, sim):
        self.sim, self.wall_s, self.sim_s = sim, 0.0, 0.0

    def __call__(self, fn):
        t0 = time.perf_counter()
        out = fn()
        self.wall_s += time.perf_counter() - t0
        self.sim_s += float(self.sim.data.time)
        return out


def run(params: Parameters, quick: bool) -> ExperimentResult:
    prm = cell.load_params()
    supply = units.kpa_gauge_to_pa(float(params.supply_kpa))
    f = float(params.freq_hz)
    dur = int(params.cycles) / f
    every = max(1, int(round(1.0 / (float(params.sample_hz) * prm.numerics.timestep_s))))
    skin = str(params.skin)
    load_kpa = float(params.load_kpa)
    sim = cell_sim.CellSimulation(prm, supply, skin=skin)
    clock = _Clock(sim)
    sim.reset()
    open_h = clock(lambda: sim.run(dur, square_valve(f), record_every=every))
    lo, hi = float(params.ref_min_strain), float(params.ref_max_strain)
    ref = lambda t: lo + (hi - lo) * 0.5 * (1.0 - np.cos(2.0 * np.pi * f * t))
    tune = _tune(sim, prm, params, ref, every)
    pid, sensor = tune["pid"], tune["sensor"]
    scene_rec = cell_sim.SceneRecorder(float(params.scene_frame_s))

    def scene_last_cycle(s_):
        if float(s_.data.time) >= dur - 1.0 / f - 1e-9:
            scene_rec(s_)

    closed_h, rms, _, sat = clock(lambda: tracking(sim, pid, sensor, ref, dur, dur - 1.0 / f, record_every=every,
                                                   on_control=None if load_kpa > 0.0 else scene_last_cycle))
    runs = {"open": open_h, "closed": closed_h, "rms": rms, "sat": sat, "warnings": dict(sim.warnings()),
            "real_time_factor": clock.sim_s / clock.wall_s, "loaded": None, "scene_sim": sim}
    if load_kpa > 0.0:
        runs["loaded"] = _loaded_runs(prm, supply, skin, load_kpa, dur, f, every, pid, sensor, ref, scene_last_cycle)
        for k, n in runs["loaded"]["warnings"].items():
            runs["warnings"][k] = runs["warnings"].get(k, 0) + n
        runs["scene_sim"] = runs["loaded"]["sim"]
    runs["dt_sensitivity"] = pointwise_dt_sensitivity(prm, skin, load_kpa)
    scene = Scene(static_meshes=cell_sim.scene_static(runs["scene_sim"].model), frames=scene_rec.frames)
    tables, figs = _outputs(runs, tune, skin, load_kpa, f)
    summary = _summary(prm, runs, tune, skin, load_kpa, dur - 1.0 / f)
    notes = _notes(sim.law, runs, tune, prm, skin, load_kpa, dur - 1.0 / f, int(params.tuning_cycles))
    return ExperimentResult("cell-dynamic", tables, figs, summary, scene=scene, notes=notes,
                            scene_caption=f"closed loop, last cycle, {skin} skin"
                            + (f", {load_kpa:g} kPa on the FMC" if load_kpa > 0.0 else ", unloaded"))


def _tune(sim, prm, params, ref, every: int) -> dict:
    """The mid-stroke ultimate gain and the candidate tunings, each tracked for tuning_cycles
    (the last one evaluated); the chosen one is ZN on the measured Ku, Tu."""
    f = float(params.freq_hz)
    t0 = time.perf_counter()
    u = mid_stroke_ultimate_gain(sim, prm, float(params.zn_rtol))
    tc = int(params.tuning_cycles)
    chosen_pid, sensor = pid_from_ultimate(u["ku_v_m"], u["tu_s"], "ZN", prm)
    cands = {}
    if params.tuning_reference_candidates:
        # historical reference Ku/Tu (cell.toml [control]): not measured in this run
        cands["zn_large_signal_historical"] = pid_from_ultimate(prm.control.large_signal_ku_v_m,
                                                                prm.control.large_signal_tu_s, "ZN", prm)
        cands["tyreus_luyben_mid"] = pid_from_ultimate(u["ku_v_m"], u["tu_s"], "TL", prm)
    for scale in params.gain_scales:
        g = chosen_pid.replace(kp=scale * chosen_pid.kp, ki=scale * chosen_pid.ki, kd=scale * chosen_pid.kd)
        cands[f"zn_mid_x{scale:g}"] = (g, sensor)
    if params.tuning_reference_candidates:
        kp0 = prm.control.p_only_kp_v_m
        cands[f"p_only_{kp0:g}"] = (ctl.PIDParams(kp=kp0, ki=0.0, kd=0.0, dt_s=prm.pneumatics.control_dt_s), sensor)
    rows = []
    for name, (p_c, s_c) in cands.items():
        _, rms_c, max_c, sat_c = tracking(sim, p_c, s_c, ref, tc / f, (tc - 1) / f, record_every=every)
        rows.append((name, p_c.kp, p_c.ki, p_c.kd, rms_c, max_c, sat_c))
    return {"u": u, "pid": chosen_pid, "sensor": sensor, "rows": rows, "wall_s": time.perf_counter() - t0}


def _loaded_runs(prm, supply, skin, load_kpa, dur, f, every, pid, sensor, ref, on_control) -> dict:
    """The same cycle and the same gains with the load on the skin's FMC."""
    loaded = cell_sim.CellSimulation(prm, supply, skin=skin, skin_pressure_pa=1e3 * load_kpa)
    t0 = time.perf_counter()
    loaded.reset()
    open_h = loaded.run(dur, square_valve(f), record_every=every)
    sim_s = float(loaded.data.time)
    closed_h, rms, max_err, sat = tracking(loaded, pid, sensor, ref, dur, dur - 1.0 / f,
                                           record_every=every, on_control=on_control)
    sim_s += float(loaded.data.time)
    return {"sim": loaded, "open": open_h, "closed": closed_h, "rms": rms, "max": max_err, "sat": sat,
            "warnings": loaded.warnings(), "real_time_factor": sim_s / (time.perf_counter() - t0)}


def _outputs(runs: dict, tune: dict, skin: str, load_kpa: float, f: float) -> tuple[list, list]:
    rows = tune["rows"]
    loaded = runs["loaded"]
    tuning = Table("tuning", {"candidate": np.arange(len(rows)), "kp_v_m": np.array([r[1] for r in rows]),
                              "ki_v_m_s": np.array([r[2] for r in rows]), "kd_v_s_m": np.array([r[3] for r in rows]),
                              "rms_strain": np.array([r[4] for r in rows]),
                              "max_abs_strain": np.array([r[5] for r in rows]),
                              "saturated_fraction": np.array([r[6] for r in rows])})
    tables = [_table("open_loop", runs["open"]), _table("closed_loop", runs["closed"]), tuning]
    strain_lines = [Line("open_loop", "time_s", "strain", "open loop"),
                    Line("closed_loop", "time_s", "strain", "closed loop (ZN PID, variant)")]
    error_lines = [Line("closed_loop", "time_s", "span_error_strain", "closed loop, unloaded")]
    if loaded is not None:
        tables += [_table("loaded", loaded["open"]), _table("loaded_closed_loop", loaded["closed"])]
        strain_lines += [Line("loaded", "time_s", "strain", f"open loop, {load_kpa:g} kPa on the FMC", "--"),
                         Line("loaded_closed_loop", "time_s", "strain", f"closed loop, {load_kpa:g} kPa", "--")]
        error_lines.append(Line("loaded_closed_loop", "time_s", "span_error_strain", f"closed loop, {load_kpa:g} kPa",
                                "--"))
    strain_lines.append(Line("closed_loop", "time_s", "reference_strain", "reference", ":"))
    figs = [Figure("cycling", f"Morphing cell ({skin} skin) cycled at {f:g} Hz (open loop, closed loop"
                   + (f", {load_kpa:g} kPa load)" if loaded is not None else ")"), (
        Panel("strain", "time (s)", "active-region strain (-)", tuple(strain_lines)),
        Panel("span error (closed loop)", "time (s)", "span error, strain minus reference (-)", tuple(error_lines)),
        Panel("PAM pressure", "time (s)", "PAM pressure (kPa gauge)", (
            Line("open_loop", "time_s", "p_gauge_kpa", "open loop"),
            Line("closed_loop", "time_s", "p_gauge_kpa", "closed loop"))),
        Panel("valve flow", "time (s)", "valve mass flow (g/s)", (
            Line("open_loop", "time_s", "mdot_valve_g_s", "open loop"),
            Line("closed_loop", "time_s", "mdot_valve_g_s", "closed loop"))),
    ), ncols=2)]
    if loaded is not None and "rib_deflection_m" in loaded["open"].columns:
        figs.append(Figure("skin", f"{skin} skin under {load_kpa:g} kPa cycled at {f:g} Hz", (
            Panel("centre-rib deflection (downward)", "time (s)", "rib deflection, down (mm)", (
                Line("loaded", "time_s", "rib_deflection_mm", "open loop"),
                Line("loaded_closed_loop", "time_s", "rib_deflection_mm", "closed loop", "--"))),
            Panel("FMC deflection mid-cell relative to its ribs", "time (s)", "FMC deflection vs ribs (mm)", (
                Line("loaded", "time_s", "fmc_rel_deflection_mm", "open loop"),
                Line("loaded_closed_loop", "time_s", "fmc_rel_deflection_mm", "closed loop", "--"))),
        ), ncols=2))
    return tables, figs


def _summary(prm, runs: dict, tune: dict, skin: str, load_kpa: float, last_start_s: float) -> dict:
    last = runs["open"].tail(last_start_s)   # the final cycle
    closed_last = runs["closed"].tail(last_start_s)
    err = closed_last.strain - closed_last.reference_strain
    ld = runs["loaded"]
    ll = None if ld is None else ld["open"].tail(last_start_s)
    skin_ch = ld is not None and "rib_deflection_m" in ld["open"].columns
    u, rows, pid, sensor = tune["u"], tune["rows"], tune["pid"], tune["sensor"]
    return {
        "skin_model": skin,
        "load_kpa": load_kpa,
        "tuning_skin": f"{skin} skin, unloaded (the ultimate gain, the candidates and the unloaded runs: one simulation)",
        "tuning_wall_s": tune["wall_s"],
        "cycle_strain_min": float(last.strain.min()),
        "cycle_strain_max": float(last.strain.max()),
        "tracking_rms_strain": runs["rms"],
        "tracking_max_abs_strain": float(np.max(np.abs(err))),
        "loaded_cycle_strain_max": None if ld is None else float(ll.strain.max()),
        "loaded_cycle_strain_min": None if ld is None else float(ll.strain.min()),
        "loaded_tracking_rms_strain": None if ld is None else ld["rms"],
        "loaded_tracking_max_abs_strain": None if ld is None else ld["max"],
        "loaded_tracking_saturated_fraction": None if ld is None else ld["sat"],
        "loaded_skin_pressure_pa": (None if ld is None or "skin_pressure_pa" not in ld["open"].columns
                                    else float(np.mean(ld["open"].skin_pressure_pa))),
        "loaded_cycle_rib_deflection_mm_max": float(1e3 * ll.rib_deflection_m.max()) if skin_ch else None,
        "loaded_cycle_fmc_rel_deflection_mm_max": float(1e3 * ll.fmc_rel_deflection_m.max()) if skin_ch else None,
        "real_time_factor": runs["real_time_factor"],   # open-loop cycling + the final closed-loop run
        "loaded_real_time_factor": None if ld is None else ld["real_time_factor"],
        "zn_ku_v_m": u["ku_v_m"], "zn_tu_s": u["tu_s"],
        "zn_method": "P-only about mid-stroke (PI hold to zn_mid_strain, zn_step_strain step), "
                     "onset of a sustained >= zn_sustained_p2p_strain swing",
        "zn_swing_below_above_strain": [u["p2p_below_strain"], u["p2p_above_strain"]],
        "tracking_saturated_fraction": runs["sat"],
        "tuning_candidates": {r[0]: {"kp_v_m": r[1], "ki_v_m_s": r[2], "kd_v_s_m": r[3], "rms_strain": r[4],
                                     "max_abs_strain": r[5], "saturated_fraction": r[6]} for r in rows},
        "chosen_tuning": (f"zn_mid_x1: ZN {prm.control.zn_kind} on the mid-stroke ultimate gain, integral x "
                          f"{prm.control.integral_factor:g}, {sensor.filter_cutoff_hz:g} Hz order-"
                          f"{prm.control.filter_order} Butterworth filter"),
        "historical_reference": {"large_signal_ku_v_m": prm.control.large_signal_ku_v_m,
                                 "large_signal_tu_s": prm.control.large_signal_tu_s,
                                 "provenance": "the first cell-dynamic model's large-step measurement from rest "
                                               "(cell.toml [control]); not recomputed by this run"},
        "pid": {"kp_v_m": pid.kp, "ki_v_m_s": pid.ki, "kd_v_s_m": pid.kd, "filter_hz": sensor.filter_cutoff_hz},
        "open_loop_peak_pressure_kpa": float(units.pa_to_kpa_gauge(last.p_pa.max())),
        # 1 s of the 1 Hz open-loop square wave at the step and half of it: the largest pointwise
        # strain difference over the strain range (the tube delay is fractional, Eq. 13)
        "pointwise_dt_sensitivity": runs["dt_sensitivity"]["relative"],
        "pointwise_dt_sensitivity_abs_strain": runs["dt_sensitivity"]["abs_strain"],
        "mujoco_warnings": runs["warnings"],
    }


#: the plugin that solves each loaded skin, for the notes
_PLUGIN = {"fe": "pammorph.skinrom, converged FE skin", "fd": "pammorph.skin, finite-difference flex"}


def _notes(law, runs: dict, tune: dict, prm, skin: str, load_kpa: float, last_start_s: float, tc: int) -> list[str]:
    last = runs["open"].tail(last_start_s)
    rows, u, rms = tune["rows"], tune["u"], runs["rms"]
    ld = runs["loaded"]
    notes = []
    if ld is not None:
        ll = ld["open"].tail(last_start_s)
        notes.append(
            f"Out-of-plane load: {load_kpa:g} kPa on the {skin} skin's FMC ({_PLUGIN[skin]}); "
            f"last cycle strain {ll.strain.min():.4f}-{ll.strain.max():.4f} loaded vs "
            f"{last.strain.min():.4f}-{last.strain.max():.4f} unloaded, tracking RMS {ld['rms']:.4f} vs {rms:.4f} "
            f"(same gains): loaded minus unloaded {ll.strain.max() - last.strain.max():+.4f} at the top, "
            f"{ll.strain.min() - last.strain.min():+.4f} at the bottom (the static loaded curve's sign "
            "crosses at low strain: cell-static, mjcf/cell/README.md). Friction of the loaded skin in the "
            "guides is not modelled.")
    else:
        notes.append(f"load_kpa = 0: no loaded runs ({skin} skin).")
    notes.append(f"Tuning (ultimate gain and {len(rows)} candidate tunings) ran on the {skin} skin, unloaded "
                 "(its wall time: summary tuning_wall_s): affordable, so the "
                 "gains are the model's own; the loaded tracking uses them unchanged.")
    rms_of = {r[0]: r[4] for r in rows}
    tuning_note = (f"Tuning: measured in this run about mid-stroke with a small step, Ku {u['ku_v_m']:.0f} V/m, "
                   f"Tu {1e3 * u['tu_s']:.1f} ms. Tracking RMS strain (last of {tc} cycles): "
                   + ", ".join(f"{k} {v:.3f}" for k, v in rms_of.items()) + ".")
    if "zn_large_signal_historical" in rms_of:
        tuning_note += (f" zn_large_signal_historical uses the first version's from-rest, large-step Ku "
                        f"{prm.control.large_signal_ku_v_m:g} V/m, Tu {1e3 * prm.control.large_signal_tu_s:g} ms: a "
                        "historical reference value from cell.toml [control], not measured in this run.")
    tuning_note += " Table 'tuning': candidate index = order of summary tuning_candidates."
    return notes + [
        tuning_note,
        f"strain: cap displacement from the home pose / {1e2 * law.active_length_m:.1f} cm skin rest active length "
        f"(rest with PAMs at atmosphere: {-law.preload_n / law.stiffness_n_m / law.active_length_m:.3f}, the "
        "honeycomb preload).",
    ]
