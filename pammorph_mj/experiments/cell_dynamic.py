"""Experiment ``cell-dynamic``: 1 Hz cycling of the morphing cell through the valve (thesis §3.4.3).

(a) Open loop: the valve square-waved at 1 Hz between fully open to the supply (0 V) and fully
    open to exhaust (10 V), supply slightly over 620 kPa (``supply_kpa``): rest to ~100 % strain.
(b) Closed loop: span tracking of a 1 Hz raised cosine between ``ref_min_strain`` and
    ``ref_max_strain`` with the PID retuned for the cell: Ziegler-Nichols on the cell's own
    P-only loop (``control.ultimate_gain``, step to ``zn_strain``), PID rule, then the thesis's
    experimental variant (integral / 4, 50 Hz Butterworth on the sensor).
(c) The open-loop cycle of (a) with the skin under the 9.58 kPa out-of-plane load: the in-plane
    model takes it as the extra stretch of the sagging skin (``cell.load_extension_m``), which is
    tiny (the honeycomb reacts the pressure; not modelled in plane).
"""

from __future__ import annotations

import time

import numpy as np

from pammorph_mj import cell, units
from pammorph_mj import control as ctl
from pammorph_mj.results import ExperimentResult, Figure, Line, Panel, Table


def square_valve(freq_hz: float):
    return lambda t: 0.0 if (t * freq_hz) % 1.0 < 0.5 else 10.0


def tune(sim: cell.CellSimulation, prm: cell.CellParams, zn_strain: float, duration_s: float, rtol: float):
    """ZN PID for the cell, then the experimental variant; returns (pid, sensor, UltimateGain)."""
    c = prm.control
    dt = prm.pneumatics.control_dt_s

    def simulate(kp):
        sim.reset()
        ctrl = ctl.DisplacementController(ctl.PIDParams(kp=kp, ki=0.0, kd=0.0, dt_s=dt))
        h = sim.run(duration_s, controller=ctrl, reference=lambda t: zn_strain, record_every=1)
        return h.time_s, h.extension_m

    u = ctl.ultimate_gain(simulate, c.kp_lo_v_m, c.kp_hi_v_m, rtol=rtol, discard_s=0.3 * duration_s)
    gains = ctl.ziegler_nichols(u.ku, u.tu_s, c.zn_kind)
    pid, sensor = ctl.experimental_variant(ctl.PIDParams.from_gains(gains, dt), c.filter_cutoff_hz,
                                           c.filter_order, c.integral_factor)
    return pid, sensor, u


def _table(name: str, h: cell.CellHistory) -> Table:
    return Table(name, {"time_s": h.time_s, "strain": h.strain, "reference_strain": h.reference_strain,
                        "span_error_strain": h.strain - h.reference_strain, "voltage_v": h.voltage_v,
                        "p_gauge_kpa": units.pa_to_kpa_gauge(h.p_pa), "mdot_valve_g_s": 1e3 * h.mdot_valve_kg_s,
                        "pam_force_n": h.pam_force_n, "skin_force_n": h.skin_force_n})


def run(params: dict, quick: bool) -> ExperimentResult:
    prm = cell.load_params()
    supply = units.kpa_gauge_to_pa(float(params["supply_kpa"]))
    f = float(params["freq_hz"])
    cycles = int(params["cycles"])
    dur = cycles / f
    every = max(1, int(round(1.0 / (float(params["sample_hz"]) * prm.numerics.timestep_s))))
    sim = cell.CellSimulation(prm, supply)
    wall = sim_s = 0.0

    def timed(fn):
        nonlocal wall, sim_s
        t0, s0 = time.perf_counter(), float(sim.data.time)
        out = fn()
        wall += time.perf_counter() - t0
        sim_s += float(sim.data.time) - s0
        return out

    sim.reset()
    open_h = timed(lambda: sim.run(dur, square_valve(f), record_every=every))
    last = open_h.tail(dur - 1.0 / f)   # the final cycle
    pid, sensor, u = tune(sim, prm, float(params["zn_strain"]), float(params["zn_duration_s"]), float(params["zn_rtol"]))
    lo, hi = float(params["ref_min_strain"]), float(params["ref_max_strain"])
    ref = lambda t: lo + (hi - lo) * 0.5 * (1.0 - np.cos(2.0 * np.pi * f * t))
    sim.reset()
    closed_h = timed(lambda: sim.run(dur, controller=ctl.DisplacementController(pid, sensor), reference=ref,
                                     record_every=every))
    closed_last = closed_h.tail(dur - 1.0 / f)
    err = closed_last.strain - closed_last.reference_strain
    warn = sim.warnings()
    loaded = cell.CellSimulation(prm, supply, loaded=True)
    loaded_h = loaded.run(dur, square_valve(f), record_every=every)
    loaded_last = loaded_h.tail(dur - 1.0 / f)
    tables = [_table("open_loop", open_h), _table("closed_loop", closed_h), _table("loaded", loaded_h)]
    figs = [Figure("cycling", "Morphing cell cycled at 1 Hz (open loop, closed loop, 9.58 kPa load)", (
        Panel("strain", "time (s)", "active-region strain", (
            Line("open_loop", "time_s", "strain", "open loop"),
            Line("loaded", "time_s", "strain", "open loop, 9.58 kPa", "--"),
            Line("closed_loop", "time_s", "strain", "closed loop (ZN PID, variant)"),
            Line("closed_loop", "time_s", "reference_strain", "reference", ":"))),
        Panel("span error (closed loop)", "time (s)", "strain error", (
            Line("closed_loop", "time_s", "span_error_strain"),)),
        Panel("PAM pressure", "time (s)", "kPa gauge", (
            Line("open_loop", "time_s", "p_gauge_kpa", "open loop"),
            Line("closed_loop", "time_s", "p_gauge_kpa", "closed loop"))),
        Panel("valve flow", "time (s)", "g/s", (
            Line("open_loop", "time_s", "mdot_valve_g_s", "open loop"),
            Line("closed_loop", "time_s", "mdot_valve_g_s", "closed loop"))),
    ), ncols=2)]
    summary = {
        "cycle_strain_min": float(last.strain.min()),
        "cycle_strain_max": float(last.strain.max()),
        "tracking_rms_strain": float(np.sqrt(np.mean(err ** 2))),
        "tracking_max_abs_strain": float(np.max(np.abs(err))),
        "loaded_cycle_strain_max": float(loaded_last.strain.max()),
        "loaded_cycle_strain_min": float(loaded_last.strain.min()),
        "load_extra_stretch_m": cell.load_extension_m(prm),
        "real_time_factor": sim_s / wall,
        "zn_ku_v_m": u.ku, "zn_tu_s": u.tu_s,
        "pid": {"kp_v_m": pid.kp, "ki_v_m_s": pid.ki, "kd_v_s_m": pid.kd, "filter_hz": sensor.filter_cutoff_hz},
        "open_loop_peak_pressure_kpa": float(units.pa_to_kpa_gauge(last.p_pa.max())),
        "mujoco_warnings": warn,
    }
    notes = ["Out-of-plane load: modelled only as the extra in-plane stretch of a sine-shaped 2.5 mm sag "
             "(pi^2 delta^2 / 4 l); the pressure resultant on the honeycomb and any friction it causes in "
             "the guides are not in the in-plane model."]
    return ExperimentResult("cell-dynamic", tables, figs, summary, notes=notes)
