"""Experiment ``roll-control``: two morphing cells as the UAV's wingtips, tracking a roll-moment command.

Thesis §1.1 (Fig. 1): differential span between the wingtips rolls the aircraft in place of
ailerons; §2.5 sizes the PAM loop's bandwidth for flight control. Here:

* two cells (left and right tip) are two simulations of one cell model in a
  ``mujoco.batch.Batch`` (:func:`pammorph_mj.sim.loop.run_batch`), each with its valve and its
  PID: Ziegler-Nichols on the cell's mid-stroke ultimate gain (measured by cell-dynamic,
  ``cell_ku_v_m``/``cell_tu_s``) with the thesis's variant (integral / 4, 50 Hz Butterworth;
  ``cell.toml [control]``). Every aircraft of the run (a step manoeuvre and one per sweep
  frequency) is one pair of simulations in the same batch;
* the roll-moment command Cl_cmd maps to the two strain references through the wing's slope
  dCl/d(eps_R - eps_L) about the mean strain: eps_R,L = mean +/- Cl_cmd / (2 slope);
* every control period the flight computer reads both cells' extension, the wing's roll moment
  at those extensions and the current roll rate comes from the lifting line
  (:class:`~pammorph_mj.physics.aero.roll.RollTable`: Cl = Cl0(eps_L, eps_R) + Cl_p p b / 2V), and
  the airframe's one-degree-of-freedom roll I_xx p' = q S b Cl advances (exactly, Cl0 held);
* the air load on each cell (its lift, from the same lifting line at its own extension) acts on
  its skin (``skin = "fe"``, the default converged skin, or "fd"): every control period the
  cell's lift over its planform area is the uniform pressure on its FMC (the plugin's pressure
  input), so the skin sags and its end-pull change loads the PAMs. ``skin = "reduced"`` (one tendon) carries no
  air load; the load's component along the stroke is bounded by the pressure times the skin's
  slope, reported as ``air_load_stroke_bound_n`` against the skin's own tension.

Outputs: the achieved roll moment's bandwidth over the 1-60 Hz sweep (-3 dB of Cl0 against the
command), the rise time of a step, the airframe's peak roll rate, the supply air per manoeuvre
(step in and back out), and the mass balance of the lines (valve flow = change of line mass).
"""

from __future__ import annotations

import dataclasses
import math

import mujoco
import numpy as np

from pammorph_mj import control as ctl
from pammorph_mj.core.inputs import Parameters
from pammorph_mj.models import cell
from pammorph_mj.output import bode
from pammorph_mj.output.results import ExperimentResult, Figure, Line, Panel, Table
from pammorph_mj.physics.aero.roll import (RollTable, roll_mode_time_constant_s, roll_rate_step,
                                           steady_roll_rate_rad_s)
from pammorph_mj.physics.aero.wing import UavWing, load_params
from pammorph_mj.sim import loop
from pammorph_mj.sim.cell import CellSimulation


class FlightComputer:
    """The cells' PID loops (N = 2 per aircraft) plus, each control period, the wing's roll
    moment at the measured extensions and the airframe's roll (quacks like
    :class:`~pammorph_mj.control.DisplacementController` for :func:`loop.run_batch`)."""

    def __init__(self, inner: ctl.DisplacementController, table: RollTable, inertia_kg_m2: float,
                 active_length_m: float, start_s: float):
        self.inner, self.pid = inner, inner.pid
        self.table, self.inertia, self.a_len, self.start_s = table, inertia_kg_m2, active_length_m, start_s
        self.n_aircraft = inner.n // 2
        self.p = np.zeros(self.n_aircraft)
        self.k = 0
        self.rows = {"time_s": [], "cl0": [], "cl": [], "roll_rate_rad_s": [], "lift_left_n": [], "lift_right_n": []}
        #: each simulation's cell lift at the last control instant (N), left/right interleaved
        self.lift_n = np.zeros(inner.n)
        self.strain = np.zeros(inner.n)

    def step(self, reference_m, measurement_m):
        t = self.k * self.pid.dt_s
        self.k += 1
        strain = np.asarray(measurement_m, dtype=float) / self.a_len
        self.strain = strain
        sl, sr = strain[0::2], strain[1::2]
        cl0, clp = self.table.coefficients(sl, sr)
        ll, lr = self.table.cell_lift_n(sl, sr)
        r = self.rows
        r["time_s"].append(t)
        r["cl0"].append(cl0)
        r["cl"].append(cl0 + clp * self.table.roll_rate_hat(self.p))
        r["roll_rate_rad_s"].append(self.p.copy())
        r["lift_left_n"].append(ll)
        r["lift_right_n"].append(lr)
        self.lift_n[0::2], self.lift_n[1::2] = ll, lr
        if t >= self.start_s - 1e-12:
            self.p = roll_rate_step(self.p, cl0, clp, self.pid.dt_s, self.table, self.inertia)
        return self.inner.step(reference_m, measurement_m)

    def arrays(self) -> dict:
        return {k: np.asarray(v) for k, v in self.rows.items()}


class LinePlant:
    """The cell as the loop's plant with the valve's two port flows and the line's gas as extra
    channels: ``mdot_supply_kg_s`` (supply path, + into the line), ``mdot_exhaust_kg_s`` (exhaust
    path, + out to atmosphere), both as the valve passes them (before the tube's transport delay),
    ``line_mass_kg`` (gas in PAMs and tube, delivered) and ``tube_transit_kg`` (mass between the
    valve and the PAMs, the delay line's contents). Conservation: supply - exhaust flow
    integrated = change of line mass + tube transit. (The cell's own ``mdot_valve_kg_s`` with a
    delay line is q_in - q_ex of the signed port flows, which counts exhaust as inflow.)"""

    def __init__(self, sim: CellSimulation, pressure_pa=None):
        self.sim = sim
        self.model = sim.model
        #: None, or a function () -> (N,) of each simulation's skin pressure (Pa), written with the
        #: valve signal every control period
        self.pressure_pa = pressure_pa
        self.valve_actuators = sim.valve_actuators
        self.default_control_dt_s = sim.default_control_dt_s
        self.view_fields = sim.view_fields
        line = sim.line
        lay, adr, sadr, h = line.layout, line.act_adr, line.state_adr, sim.dt
        m0 = line.m0_kg
        if lay.pending < 0:
            raise ValueError("the roll-control mass balance expects the cell's tube delay line")
        k = lay.delay_steps
        self.channels = dict(sim.channels)
        self.channels.update({
            "mdot_supply_kg_s": lambda v: v.act[..., adr + lay.pending],
            "mdot_exhaust_kg_s": lambda v: -v.act[..., adr + lay.pending + 1],
            "line_mass_kg": lambda v: m0 + v.act[..., adr + 1],
            "tube_transit_kg": lambda v: h * v.plugin_state[..., sadr + 2:sadr + 2 + 2 * k].sum(axis=-1),
        })

    def apply_input(self, view, values) -> None:
        view.ctrl[:, list(self.valve_actuators)] = np.asarray(values)[:, None]
        if self.pressure_pa is not None:
            self.sim.put_uniform_skin_pressure(view, self.pressure_pa())

    def measurement(self, view):
        return self.sim.measurement(view)

    def check(self, view):
        return self.sim.check(view)

    def failure_state(self, view):
        return self.sim.failure_state(view)


def _rise_time(t, y, target, t0):
    """10-90 % rise time of y towards ``target`` after t0 (nan if 90 % is never reached)."""
    sel = t >= t0
    ts, ys = t[sel], y[sel] / target
    i10 = np.flatnonzero(ys >= 0.1)
    i90 = np.flatnonzero(ys >= 0.9)
    if i10.size == 0 or i90.size == 0:
        return math.nan
    return float(ts[i90[0]] - ts[i10[0]])


def _batch(sim: CellSimulation, n: int):
    b = mujoco.batch.Batch(sim.model, n, nthread=1)
    b.reset(keyframe=sim.home_key)
    b.bind("ctrl")[:, sim.line.supply_actuator] = sim.pneumatic_params.valve.neutral_v
    b.forward()
    return b


class _Schedule:
    """The run's aircraft and their commands: [0] the step manoeuvre (in at ``pre_hold_s``, back
    out after ``step_hold_s``), [1:] one sine per sweep frequency (a 0.25 s ramp into each)."""

    def __init__(self, p: Parameters, slope: float, active_length_m: float):
        self.p, self.slope, self.a_len = p, slope, active_length_m
        self.freqs = np.asarray(p.sine_freqs_hz, dtype=float)
        self.n_air = 1 + self.freqs.size
        self.t0 = p.pre_hold_s
        self.step_end = self.t0 + 2.0 * p.step_hold_s
        self.durations = [self.step_end] + [self.t0 + 0.25 + p.sine_cycles / f for f in self.freqs]
        self.cl_step = slope * p.step_differential
        self.cl_amp = slope * p.sine_differential

    def command_cl(self, t):
        """Cl command of every aircraft at t: [0] the step manoeuvre, [1:] the sines."""
        p, t0 = self.p, self.t0
        out = np.zeros(self.n_air)
        if t >= t0:
            out[0] = self.cl_step if t < t0 + p.step_hold_s else 0.0
            ramp = min(1.0, (t - t0) / 0.25)
            out[1:] = ramp * self.cl_amp * np.sin(2.0 * np.pi * self.freqs * (t - t0))
        return out

    def reference(self, t):
        """Strain references of the 2 n_air cells (left, right per aircraft) at t, as extensions."""
        d = self.command_cl(t) / self.slope
        ref = np.empty(2 * self.n_air)
        ref[0::2] = self.p.mean_strain - d / 2
        ref[1::2] = self.p.mean_strain + d / 2
        return ref * self.a_len


def _cell_pid(p: Parameters, prm):
    """The cells' PID: ZN on the measured ultimate gain, in the thesis's experimental variant."""
    return cell.tuned_pid(prm, p.cell_ku_v_m, p.cell_tu_s)


def _fly(sim: CellSimulation, pid, sensor, table: RollTable, inertia: float, sch: _Schedule, wing: UavWing):
    """Every aircraft of the run in one batch: (cell histories, flight computer's columns)."""
    n = 2 * sch.n_air
    fc = FlightComputer(ctl.DisplacementController(pid, sensor, n=n), table, inertia, sch.a_len, sch.t0)
    pressure = None
    if sim.skin != "reduced":     # each cell's lift over its planform, on its skin
        cp, chord, per_tip = wing.params.cell, wing.chord_m, wing.params.wing.cells_per_tip

        def pressure():
            return fc.lift_n / per_tip / (chord * (cp.span_rest_m + cp.active_rest_m * fc.strain))
    hs = loop.run_batch(LinePlant(sim, pressure), _batch(sim, n), np.repeat(sch.durations, 2), controller=fc,
                        reference=sch.reference, record_every=1)
    return hs, fc.arrays()


def _mass_balance(hs, dt_phys: float) -> dict:
    """Supply - exhaust flow integrated against the change of line and tube mass, for the worst
    line (Euler steps of the plugin: exact sums)."""
    balances = []
    for h in hs:
        inflow = dt_phys * float(np.sum(h.mdot_supply_kg_s[1:]))
        exhaust = dt_phys * float(np.sum(h.mdot_exhaust_kg_s[1:]))
        dm = float(h.line_mass_kg[-1] - h.line_mass_kg[0] + h.tube_transit_kg[-1] - h.tube_transit_kg[0])
        balances.append((inflow, exhaust, dm))
    worst = max(range(len(hs)), key=lambda j: abs(balances[j][0] - balances[j][1] - balances[j][2]))
    inflow, exhaust, dm = balances[worst]
    return {"worst_simulation": worst, "supply_inflow_g": 1e3 * inflow, "exhausted_g": 1e3 * exhaust,
            "line_and_tube_mass_change_g": 1e3 * dm,
            "max_abs_error_g": 1e3 * abs(inflow - exhaust - dm),
            "relative_error": float((inflow - exhaust - dm) / max(inflow, 1e-12))}


def _sweep_response(sch: _Schedule, tc, cmd, cl0):
    """Gain (dB) and phase (deg) of the achieved Cl0 against the command at each sweep frequency."""
    gain_db, phase_deg = [], []
    for k, f in enumerate(sch.freqs, start=1):
        sel = tc <= sch.durations[k] + 1e-9
        g, ph = ctl.bode_point(tc[sel], cmd[sel, k], cl0[sel, k], float(f),
                               discard_s=sch.t0 + 0.25 + 1.0 / f)
        gain_db.append(g)
        phase_deg.append(ph)
    return np.array(gain_db), np.array(phase_deg)


def _air_load(p: Parameters, fa: dict, wing: UavWing, cp, hl, t0: float) -> dict:
    """The cells' lift range, the bound on its component along the stroke, and the skin's tension."""
    lifts = np.concatenate([fa["lift_left_n"].ravel(), fa["lift_right_n"].ravel()])
    cell_area = wing.chord_m * (cp.span_rest_m + cp.active_rest_m * p.mean_strain)
    peak_over_mean = 4.0      # aero-loads: the air field's own peak / mean on the cell is 2.0-4.0 (carried by the skin's modes 1.3-2.4)
    stroke_bound = float(lifts.max() / cell_area * peak_over_mean * wing.chord_m * 2.0 * p.deflection_limit_mm * 1e-3)
    skin_force = float(np.mean(np.abs(hl.skin_force_n[hl.time_s > t0])))
    return {"cell_lift_max_n": float(lifts.max()), "cell_lift_min_n": float(lifts.min()),
            "air_load_stroke_bound_n": stroke_bound, "skin_force_mean_n": skin_force,
            "bound_over_skin_force": stroke_bound / skin_force}


def _analyse(sch: _Schedule, fa: dict, hs, dt_phys: float) -> dict:
    """Step manoeuvre (aircraft 0), supply air and mass balance, and the sweep (aircraft 1..)."""
    tc = fa["time_s"]
    cmd = np.array([sch.command_cl(t) for t in tc])
    p_deg = np.degrees(fa["roll_rate_rad_s"][:, 0])
    hl, hr = hs[0], hs[1]
    man = hl.time_s > sch.t0 + 1e-9
    gain_db, phase_deg = _sweep_response(sch, tc, cmd, fa["cl0"])
    bw = ctl.f_gain3db_hz(sch.freqs, gain_db)
    return {"tc": tc, "cmd": cmd, "p_deg": p_deg, "sel_step": tc <= sch.step_end,
            "rise": _rise_time(tc, fa["cl0"][:, 0], sch.cl_step, sch.t0),
            "peak_rate": float(np.max(np.abs(p_deg[tc <= sch.step_end]))),
            # supply air drawn by both cells over the manoeuvre (each history row: the flow of the
            # step that ended there, held over that step)
            "air_g": 1e3 * dt_phys * sum(float(np.sum(h.mdot_supply_kg_s[man])) for h in (hl, hr)),
            "balance": _mass_balance(hs, dt_phys), "gain_db": gain_db, "phase_deg": phase_deg, "bw": bw,
            "bw_above": bool(math.isnan(bw) and abs(gain_db[0]) <= 3.0),
            "f45": ctl.f_phase45_hz(sch.freqs, phase_deg, 45.0), "f90": ctl.f_phase45_hz(sch.freqs, phase_deg, 90.0)}


def _summary(p: Parameters, sch: _Schedule, r: dict, fa: dict, air: dict, table: RollTable, flight,
             inertia: float, tau: float, pid, sensor) -> dict:
    """The headline figures: bandwidth, rise time, roll rate, air per manoeuvre, and their context."""
    p_ss = math.degrees(steady_roll_rate_rad_s(table, p.mean_strain - p.step_differential / 2,
                                               p.mean_strain + p.step_differential / 2))
    return {
        # -3 dB of the achieved (p = 0) roll moment against its command; the highest sweep
        # frequency (flagged) if the gain stays within +/- 3 dB over the whole sweep
        "roll_moment_bandwidth_hz": r["bw"] if not r["bw_above"] else float(sch.freqs[-1]),
        "roll_moment_bandwidth_above_sweep": r["bw_above"],
        "step_rise_time_s": r["rise"],
        "peak_roll_rate_deg_s": r["peak_rate"],
        "air_mass_per_manoeuvre_g": r["air_g"],
        "phase_lag_45_deg_hz": r["f45"],
        "phase_lag_90_deg_hz": r["f90"],
        "sweep": {"freq_hz": sch.freqs.tolist(), "gain_db": r["gain_db"].tolist(),
                  "phase_deg": bode.unwrap_lag(r["phase_deg"]).tolist()},
        "step": {"roll_moment_coefficient_command": sch.cl_step, "differential_strain": p.step_differential,
                 "steady_roll_rate_deg_s": p_ss, "roll_moment_n_m": float(table.roll_moment_n_m(sch.cl_step)),
                 "final_roll_moment_coefficient": float(fa["cl0"][r["sel_step"], 0][-1])},
        "mass_balance": r["balance"],
        "airframe": {"roll_inertia_kg_m2": inertia, "roll_mode_time_constant_s": tau,
                     "roll_damping_coefficient": float(table.coefficients(p.mean_strain, p.mean_strain)[1]),
                     "roll_moment_coefficient_per_differential_strain": sch.slope, "alpha_deg": table.alpha_deg,
                     "airspeed_m_s": flight.airspeed_m_s, "dynamic_pressure_pa": flight.dynamic_pressure_pa},
        "pid": {"kp_v_m": float(pid.kp), "ki_v_m_s": float(pid.ki), "kd_v_s_m": float(pid.kd),
                "filter_hz": sensor.filter_cutoff_hz, "ku_v_m": p.cell_ku_v_m, "tu_s": p.cell_tu_s},
        "air_load": air,
    }


def _tables(sch: _Schedule, r: dict, fa: dict, hs) -> list[Table]:
    """The step (every 5th control period), both cells (every 10th step), the fastest sine, the sweep."""
    every = 5
    tc, cmd, sel_step, p_deg = r["tc"], r["cmd"], r["sel_step"], r["p_deg"]
    hl, hr = hs[0], hs[1]
    a_len = sch.a_len
    step_tab = Table("step", {
        "time_s": tc[sel_step][::every], "cl_command": cmd[sel_step, 0][::every],
        "cl_achieved": fa["cl0"][sel_step, 0][::every], "cl_total": fa["cl"][sel_step, 0][::every],
        "roll_rate_deg_s": p_deg[sel_step][::every],
        "lift_left_n": fa["lift_left_n"][sel_step, 0][::every], "lift_right_n": fa["lift_right_n"][sel_step, 0][::every]})
    cells_tab = Table("step_cells", {
        "time_s": hl.time_s[::10], "strain_left": hl.strain[::10], "strain_right": hr.strain[::10],
        "reference_left": hl.reference[::10] / a_len, "reference_right": hr.reference[::10] / a_len,
        "voltage_left_v": hl.voltage_v[::10], "voltage_right_v": hr.voltage_v[::10],
        "mdot_left_g_s": 1e3 * (hl.mdot_supply_kg_s - hl.mdot_exhaust_kg_s)[::10],
        "mdot_right_g_s": 1e3 * (hr.mdot_supply_kg_s - hr.mdot_exhaust_kg_s)[::10]})
    k_last = sch.freqs.size
    sel_last = tc <= sch.durations[k_last]
    sine_tab = Table("sine_fastest", {"time_s": tc[sel_last][::every], "cl_command": cmd[sel_last, k_last][::every],
                                      "cl_achieved": fa["cl0"][sel_last, k_last][::every]})
    bode_tab = Table("sweep", {"freq_hz": sch.freqs, "gain_db": r["gain_db"],
                               "phase_deg": bode.unwrap_lag(r["phase_deg"])})
    return [step_tab, cells_tab, sine_tab, bode_tab]


def _figures(freqs_hz, r: dict) -> tuple[list[Table], list[Figure]]:
    """The step manoeuvre (Cl, strains, roll rate, valve flow) and the sweep (gain, phase on a log
    frequency axis with the +-3 dB and 45 deg points marked, the fastest sine); the marks' tables."""
    lo, hi = float(freqs_hz[0]), float(freqs_hz[-1])
    marks, gain_marks, phase_marks = bode.marks("sweep", freqs_hz, r["gain_db"], bode.unwrap_lag(r["phase_deg"]),
                                                r["bw"], r["f45"])
    return marks, [
        Figure("step", "Roll-moment step: differential extension of the two wingtip cells", (
            Panel("roll-moment coefficient", "time (s)", "roll-moment coefficient Cl (-)", (
                Line("step", "time_s", "cl_command", "command", ":"),
                Line("step", "time_s", "cl_achieved", "achieved (p = 0)"),
                Line("step", "time_s", "cl_total", "with roll damping", "--"))),
            Panel("cell strains", "time (s)", "active-region strain (-)", (
                Line("step_cells", "time_s", "strain_left", "left cell"),
                Line("step_cells", "time_s", "strain_right", "right cell"),
                Line("step_cells", "time_s", "reference_left", "left reference", ":"),
                Line("step_cells", "time_s", "reference_right", "right reference", ":"))),
            Panel("roll rate", "time (s)", "roll rate (deg/s)", (
                Line("step", "time_s", "roll_rate_deg_s", "roll rate"),)),
            Panel("valve flow", "time (s)", "valve mass flow (g/s)", (
                Line("step_cells", "time_s", "mdot_left_g_s", "left valve"),
                Line("step_cells", "time_s", "mdot_right_g_s", "right valve"))),
        ), ncols=2),
        Figure("sweep", f"Roll moment achieved / command, {lo:g}-{hi:g} Hz sweep", (
            Panel(f"gain, {lo:g}-{hi:g} Hz", "frequency (Hz)", "gain (dB)",
                  (Line("sweep", "freq_hz", "gain_db", "achieved / command", "o-"), *gain_marks), logx=True),
            Panel(f"phase (unwrapped), {lo:g}-{hi:g} Hz", "frequency (Hz)", "phase (deg)",
                  (Line("sweep", "freq_hz", "phase_deg", "achieved / command", "o-"), *phase_marks), logx=True),
            Panel(f"fastest sine, {hi:g} Hz", "time (s)", "roll-moment coefficient Cl (-)", (
                Line("sine_fastest", "time_s", "cl_command", "command", ":"),
                Line("sine_fastest", "time_s", "cl_achieved", "achieved"))),
        ), ncols=3),
    ]


def _notes(p: Parameters, base, flight, c, inertia: float, tau: float, slope: float, air: dict) -> list[str]:
    """The airframe, the command mapping, the PID, the air loads, and the definitions used."""
    return [
        f"Airframe (data/aero.toml, chosen): {base.aircraft.mass_kg:g} kg, I_xx {inertia:g} kg m^2, "
        f"{flight.airspeed_m_s:g} m/s at {flight.altitude_m:g} m; roll damping Cl_p from the lifting line; "
        f"roll-mode time constant {tau:.3f} s. Wing and fuselage only (no tail, no aeroelasticity).",
        f"Command: Cl_cmd -> eps_R,L = {p.mean_strain:g} +/- Cl_cmd / (2 x {slope:.4f}); step of "
        f"{p.step_differential:g} differential strain held {p.step_hold_s:g} s then back to 0 (one manoeuvre); "
        f"sines of {p.sine_differential:g} differential amplitude.",
        f"PID per cell: ZN {c.zn_kind} on Ku {p.cell_ku_v_m:g} V/m, Tu {1e3 * p.cell_tu_s:g} ms (cell-dynamic's "
        f"mid-stroke measurement), integral x {c.integral_factor:g}, {c.filter_cutoff_hz:g} Hz Butterworth.",
        f"Air loads: each cell's lift {air['cell_lift_min_n']:.2f}-{air['cell_lift_max_n']:.2f} N, normal to its "
        f"stroke; its component along the stroke is at most {air['air_load_stroke_bound_n']:.3f} N (peak pressure "
        f"x chord x 2 x the 2.5 mm deflection limit) against a skin tension of ~{air['skin_force_mean_n']:.0f} N. "
        + (f"On the {p.skin} skin the lift over each cell's planform is the uniform pressure on its FMC "
           "every control period: it sags the skin, whose in-plane reaction acts on the PAMs."
           if p.skin != "reduced" else "The reduced cell (skin = \"reduced\") carries no aero force."),
        "Bandwidth: the first sweep frequency where |Cl0 / Cl_cmd| leaves +/- 3 dB (python-control's and the "
        "spta-closed-loop convention); the PID's closed-loop peak (ZN, Tu ~ 30 ms) lifts the gain by ~2 dB "
        "before it falls, so the 45 and 90 deg phase-lag frequencies are reported beside it.",
        "Air mass per manoeuvre: supply air into both cells (positive valve flow) from the step's start to its "
        "end; mass balance: supply - exhaust flow integrated = the change of gas in the PAMs, tube and delay line.",
    ]


def run(params: Parameters, quick: bool) -> ExperimentResult:
    """Both wingtip cells of every aircraft of the run in one batch, then the roll figures."""
    p = params
    base = load_params()
    wing = UavWing(base)
    flight = base.cruise.flight
    if p.airspeed_m_s > 0.0:
        flight = dataclasses.replace(flight, airspeed_m_s=p.airspeed_m_s)
    table = RollTable.build(wing, flight, p.table_grid, p.mean_strain)
    slope = table.differential_slope(p.mean_strain)
    inertia = base.aircraft.roll_inertia_kg_m2

    prm = cell.load_params()
    sim = CellSimulation(prm, skin=p.skin)      # fe, fd: the lift acts on the skin (FlightComputer.lift_n)
    pid, sensor = _cell_pid(p, prm)
    sch = _Schedule(p, slope, sim.law.active_length_m)
    hs, fa = _fly(sim, pid, sensor, table, inertia, sch, wing)
    r = _analyse(sch, fa, hs, sim.dt)
    air = _air_load(p, fa, wing, base.cell, hs[0], sch.t0)
    tau = roll_mode_time_constant_s(table, inertia, p.mean_strain)
    summary = _summary(p, sch, r, fa, air, table, flight, inertia, tau, pid, sensor)
    notes = _notes(p, base, flight, prm.control, inertia, tau, slope, air)
    marks, figures = _figures(sch.freqs, r)
    return ExperimentResult("roll-control", _tables(sch, r, fa, hs) + marks, figures, summary, notes=notes)
