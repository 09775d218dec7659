"""``spta-closed-loop``: displacement control of the SPTA (thesis §2.4-2.5, Fig. 34-47).

1. Ziegler-Nichols on the simulated plant: a P-only loop stepped about mid-stroke, the ultimate
   gain and period by :func:`pammorph_mj.control.ultimate_gain`, then the ZN PI and PID gains.
2. Both controllers in the §2.5 experimental variant (ki / 4, low-pass Butterworth on the
   sensor) track a 0.1 in peak-to-peak sine at each sweep frequency: gain and phase of the plate
   displacement against the reference (Bode, Fig. 35/41), the frequencies where the lag reaches
   45 deg and the gain leaves +-3 dB.
3. Waveforms at a few frequencies (Fig. 36-39), the 4-blade rotor input (Fig. 40) and the PID
   with a 2 Hz against a 50 Hz Butterworth (Fig. 46).

Every run starts at rest at the static equilibrium of the mid-stroke operating point.
"""

from __future__ import annotations

import math

import numpy as np
from scipy.optimize import brentq

from pammorph_mj import control as ctl
from pammorph_mj.sim import coupling
from pammorph_mj.models import spta as spta_mod
from pammorph_mj.output import bode as bode_marks
from pammorph_mj.output.results import ExperimentResult, Figure, Line, Panel, Table
from pammorph_mj.core.units import in_to_m, m_to_in, psig_to_pa
from pammorph_mj.core.inputs import Parameters
from pammorph_mj.sim import batch as batch_mod

CONTROLLERS = ("PI", "PID")
#: §2.5, Fig. 41 (PID, integral / 4): the corner frequency where lag and overshoot appear,
#: "about 4 Hz" in the thesis's model and "7-8 Hz" on the physical system (7.5 drawn)
THESIS_CORNER_HZ = {"model corner": 4.0, "experiment corner": 7.5}


def _control_dt_s() -> float:
    """The SPTA controller's period: spta_pneumatics.toml control_dt_s (or its override)."""
    return float(spta_mod.load_spta_pneumatics().control_dt_s)


class _Plant:
    """The coupled simulation at the operating point: runs that start from the same state."""

    def __init__(self, params):
        self.sim = coupling.SptaSimulation(psig_to_pa(params.supply_psig))   # the model's step
        sp = self.sim.spta
        supply = self.sim.supply.pressure_pa
        x_full = spta_mod.static_equilibrium(supply, sp.params) - self.sim.x_home_m
        self.x_mid = params.operating_fraction * x_full
        p_atm = self.sim.p_atm_pa
        self.p_mid = brentq(lambda p: spta_mod.static_equilibrium(p, sp.params) - self.sim.x_home_m - self.x_mid,
                            p_atm, supply, xtol=1e-6)
        self.control_dt = _control_dt_s()
        self.record_every = max(1, int(round(1.0 / (params.record_hz * self.sim.dt))))

    def run(self, controller, reference, duration_s, record_every=None, **kw):
        self.sim.reset(self.p_mid)
        controller.reset(measurement_m=self.x_mid)
        return self.sim.run(duration_s, controller=controller, reference=reference,
                            record_every=record_every or self.record_every, **kw)


def _sine_reference(x_mid, pp, f):
    """The reference of a ``pp`` peak-to-peak sine at ``f`` Hz about ``x_mid``."""
    return lambda t: x_mid + 0.5 * pp * math.sin(2.0 * math.pi * f * t)


def _controller(kind, gains, params, cutoff_hz=None):
    pid = ctl.PIDParams.from_gains(gains, _control_dt_s(), derivative_tau_s=params.derivative_tau_s)
    pid, sensor = ctl.experimental_variant(pid, cutoff_hz=cutoff_hz or params.filter_cutoff_hz,
                                           order=params.filter_order,
                                           integral_factor=params.integral_factor)
    return ctl.DisplacementController(pid, sensor)


def _sweep(plant, gains, params, pp, planner=None):
    """The Bode sweep's runs, {(controller, freq_hz): SptaHistory}.

    Runs of similar duration share a :class:`pammorph_mj.sim.batch.SptaBatch` (each history cut at
    its own duration, equal to a single run bit for bit, tests/test_batch.py); the grouping
    minimises the modelled wall time (:func:`pammorph_mj.sim.batch.plan_batches`); a group of one
    runs through loop.run.
    """
    x_mid = plant.x_mid
    jobs = []
    for f in params.sweep_freqs_hz:
        n_fit = 1 if f < 1.0 else int(params.fit_periods)
        for kind in CONTROLLERS:
            jobs.append((kind, float(f), params.settle_s + n_fit / f))
    groups = (planner or batch_mod.plan_batches)([j[2] for j in jobs])
    out = {}
    for group in groups:
        group = sorted(group, key=lambda i: CONTROLLERS.index(jobs[i][0]))
        refs = [_sine_reference(x_mid, pp, jobs[i][1]) for i in group]
        if len(group) == 1:
            kind, f, duration = jobs[group[0]]
            out[(kind, f)] = plant.run(_controller(kind, gains[kind], params), refs[0], duration)
            continue
        b = batch_mod.SptaBatch(len(group), supplies=[plant.sim.supply] * len(group), spta=plant.sim.spta,
                                pneumatic_params=plant.sim.pneumatic_params, plumbing=plant.sim.plumbing,
                                tubes=plant.sim.tube, physics_dt_s=plant.sim.dt)
        b.reset(plant.p_mid)
        controllers = []
        for kind in CONTROLLERS:
            n_kind = sum(1 for i in group if jobs[i][0] == kind)
            if n_kind:
                one = _controller(kind, gains[kind], params)
                con = ctl.DisplacementController(one.pid, one.sensor, n=n_kind)
                con.reset(measurement_m=x_mid)
                controllers.append(con)
        hs = b.run([jobs[i][2] for i in group], controller=controllers, reference=refs,
                   record_every=plant.record_every)
        for i, h in zip(group, hs):
            out[jobs[i][:2]] = h
    return out


def _ziegler_nichols(plant, params):
    """1. The ultimate gain and period of a P-only loop stepped about mid-stroke, and the ZN gains."""
    step = in_to_m(params.zn_step_in)
    x_mid = plant.x_mid

    def simulate(kp):
        con = ctl.DisplacementController(ctl.PIDParams(kp=kp, ki=0.0, kd=0.0, dt_s=_control_dt_s()))
        h = plant.run(con, lambda t: x_mid + step, params.zn_duration_s, record_every=1)
        return h.time_s, h.displacement_m

    ug = ctl.ultimate_gain(simulate, params.zn_kp_lo, params.zn_kp_hi, rtol=params.zn_rtol,
                           discard_s=params.zn_discard_s)
    return ug, {k: ctl.ziegler_nichols(ug.ku, ug.tu_s, k) for k in CONTROLLERS}


def _bode(histories, params):
    """2. Gain and phase of every sweep run, and per controller the 45 deg and +-3 dB frequencies.

    Returns (rows, per-controller frequencies, tables, figure)."""
    bode = []
    for f in params.sweep_freqs_hz:
        for kind in CONTROLLERS:
            h = histories[(kind, float(f))]
            g, ph = ctl.bode_point(h.time_s, h.reference_m, h.displacement_m, f, discard_s=params.settle_s)
            bode.append({"controller": kind, "freq_hz": float(f), "gain_db": g, "phase_deg": ph})
    per = {}
    for kind in CONTROLLERS:
        rows = [b for b in bode if b["controller"] == kind]
        fr = np.array([b["freq_hz"] for b in rows])
        per[kind] = {"f_phase45_hz": ctl.f_phase45_hz(fr, [b["phase_deg"] for b in rows]),
                     "f_gain3db_hz": ctl.f_gain3db_hz(fr, [b["gain_db"] for b in rows]),
                     "max_gain_db": float(max(b["gain_db"] for b in rows))}
    tables = [Table("bode_" + kind.lower(), {
        "freq_hz": np.array([b["freq_hz"] for b in bode if b["controller"] == kind]),
        "gain_db": np.array([b["gain_db"] for b in bode if b["controller"] == kind]),
        "phase_deg": bode_marks.unwrap_lag([b["phase_deg"] for b in bode if b["controller"] == kind])})
        for kind in CONTROLLERS]
    gain_lines = [Line("bode_" + k.lower(), "freq_hz", "gain_db", label=k, style="o-") for k in CONTROLLERS]
    phase_lines = [Line("bode_" + k.lower(), "freq_hz", "phase_deg", label=k, style="o-") for k in CONTROLLERS]
    for i, (kind, t) in enumerate(zip(CONTROLLERS, list(tables))):
        thesis = THESIS_CORNER_HZ if kind == "PID" else None
        mt, mg, mp = bode_marks.marks(t.name, t.columns["freq_hz"], t.columns["gain_db"], t.columns["phase_deg"],
                                      per[kind]["f_gain3db_hz"], per[kind]["f_phase45_hz"], thesis, band=i == 0,
                                      who=kind)
        tables += mt
        gain_lines += mg
        phase_lines += mp
    figure = Figure("bode", "Closed-loop displacement response, 0.1 in p-p (thesis Fig. 35, 41)", (
        Panel("magnitude", "frequency (Hz)", "gain (dB)", tuple(gain_lines), logx=True),
        Panel("phase (unwrapped)", "frequency (Hz)", "phase (deg)", tuple(phase_lines), logx=True)))
    return bode, per, tables, figure


def _waveforms(plant, histories, gains, params, pp):
    """3. PI and PID tracking at the waveform frequencies (Fig. 36-39), the sweep's runs reused; the
    PID at ``scene_freq_hz`` is rerun with a 3-D scene.

    Returns (tables, figure, scene frames)."""
    x_mid = plant.x_mid
    sp = plant.sim.spta
    scene_frames, tables, wave_panels = [], [], []
    for f in params.waveform_freqs_hz:
        cols = {}
        for kind in CONTROLLERS:
            h = histories.get((kind, float(f)))
            record_scene = kind == "PID" and float(f) == float(params.scene_freq_hz)
            if h is None or record_scene:
                con = _controller(kind, gains[kind], params)
                kw = {}
                if record_scene:
                    every = max(1, int(round(1.0 / (params.scene_frame_hz * plant.sim.dt))))
                    kw = {"on_sample": lambda s: scene_frames.append(spta_mod.scene_frame(sp, s.data)),
                          "sample_every": every}
                h = plant.run(con, _sine_reference(x_mid, pp, f), params.settle_s + max(2, params.fit_periods) / f,
                              **kw)
            cols.setdefault("time_s", h.time_s)
            cols.setdefault("reference_in", m_to_in(h.reference_m - x_mid))
            cols[f"{kind.lower()}_in"] = m_to_in(h.displacement_m - x_mid)
            cols[f"{kind.lower()}_voltage_v"] = h.voltage_v
            cols[f"{kind.lower()}_p_gauge_kpa"] = (h.p_pa - plant.sim.p_atm_pa) / 1e3
        n = min(len(c) for c in cols.values())
        name = f"waveform_{f:g}hz"
        tables.append(Table(name, {k: v[:n] for k, v in cols.items()}))
        wave_panels.append(Panel(f"{f:g} Hz", "time (s)", "displacement about mid-stroke (in)",
                                 (Line(name, "time_s", "reference_in", label="reference", style="k--"),
                                  Line(name, "time_s", "pi_in", label="PI"),
                                  Line(name, "time_s", "pid_in", label="PID"))))
    figure = Figure("waveforms", "PI vs PID tracking a 0.1 in p-p sine (thesis Fig. 36-39)",
                    tuple(wave_panels), ncols=min(2, len(wave_panels)))
    return tables, figure, scene_frames


def _rotor(plant, gains, params, pp):
    """4. The 4-blade rotor input (Fig. 40): (table, figure, RMS tracking error per controller, in)."""
    x_mid = plant.x_mid
    f0 = float(params.rotor_fundamental_hz)
    rotor = {}
    cols = {}
    for kind in CONTROLLERS:
        con = _controller(kind, gains[kind], params)
        ref = lambda t: float(ctl.rotor_reference(t, pp, f0, x_mid))
        h = plant.run(con, ref, params.settle_s + params.rotor_periods / f0)
        sel = h.time_s >= params.settle_s
        rotor[kind] = float(m_to_in(np.sqrt(np.mean((h.displacement_m[sel] - h.reference_m[sel]) ** 2))))
        cols.setdefault("time_s", h.time_s)
        cols.setdefault("reference_in", m_to_in(h.reference_m - x_mid))
        cols[f"{kind.lower()}_in"] = m_to_in(h.displacement_m - x_mid)
    figure = Figure("rotor", f"4-blade rotor input, {f0:g} Hz + 3/4/5 harmonics (thesis Fig. 40)", (
        Panel("rotor", "time (s)", "displacement about mid-stroke (in)",
              (Line("rotor", "time_s", "reference_in", label="reference", style="k--"),
               Line("rotor", "time_s", "pi_in", label="PI"), Line("rotor", "time_s", "pid_in", label="PID"))),))
    return Table("rotor", cols), figure, rotor


def _butterworth(plant, histories, gains, params, pp):
    """5. The PID with each sensor Butterworth cutoff at ``butterworth_freq_hz`` (Fig. 46), the
    sweep's run reused at the experiment's own cutoff: (table, figure, gain and phase per cutoff)."""
    x_mid = plant.x_mid
    fb = float(params.butterworth_freq_hz)
    cols = {}
    butter = {}
    for cut in params.butterworth_cutoffs_hz:
        h = histories.get(("PID", fb)) if float(cut) == float(params.filter_cutoff_hz) else None
        if h is None:
            con = _controller("PID", gains["PID"], params, cutoff_hz=cut)
            h = plant.run(con, _sine_reference(x_mid, pp, fb), params.settle_s + max(1, params.fit_periods) / fb)
        g, ph = ctl.bode_point(h.time_s, h.reference_m, h.displacement_m, fb, discard_s=params.settle_s)
        butter[f"{cut:g}hz"] = {"gain_db": g, "phase_deg": ph}
        cols.setdefault("time_s", h.time_s)
        cols.setdefault("reference_in", m_to_in(h.reference_m - x_mid))
        cols[f"pid_{cut:g}hz_in"] = m_to_in(h.displacement_m - x_mid)
    n = min(len(c) for c in cols.values())
    figure = Figure("butterworth", f"PID with a 2 Hz vs 50 Hz sensor Butterworth, {fb:g} Hz (thesis Fig. 46)", (
        Panel("butterworth", "time (s)", "displacement about mid-stroke (in)",
              (Line("butterworth", "time_s", "reference_in", label="reference", style="k--"),)
              + tuple(Line("butterworth", "time_s", f"pid_{c:g}hz_in", label=f"{c:g} Hz")
                      for c in params.butterworth_cutoffs_hz)),))
    return Table("butterworth", {k: v[:n] for k, v in cols.items()}), figure, butter


def _summary(plant, params, quick, steady, ug, gains, bode, per, rotor, butter) -> dict:
    """The steady strain, operating point, ZN result, controllers used, Bode and tracking figures."""
    return {
        "steady_strain_90psig": steady["simulated"],
        "steady_90psig": steady,
        "operating_point": {"displacement_in": m_to_in(plant.x_mid),
                            "p_gauge_kpa": (plant.p_mid - plant.sim.p_atm_pa) / 1e3},
        "zn": {"ku": ug.ku, "tu_s": ug.tu_s, "growth_at_ku": ug.growth_per_period, "iterations": ug.iterations,
               "kp": gains["PID"].kp, "ki": gains["PID"].ki, "kd": gains["PID"].kd,
               "units": "V/m, V/(m s), V s/m; kp/ki/kd are the ZN PID gains before the experimental variant",
               "PI": vars(gains["PI"]), "PID": vars(gains["PID"])},
        "controllers_used": {k: {"kp": gains[k].kp, "ki": gains[k].ki * params.integral_factor, "kd": gains[k].kd,
                                 "filter_cutoff_hz": params.filter_cutoff_hz, "filter_order": params.filter_order}
                             for k in CONTROLLERS},
        "bode": bode,
        **per,
        "rotor_tracking_rms_in": rotor["PID"],
        "rotor_tracking_rms_in_by_controller": rotor,
        "butterworth": butter,
        "physics_dt_s": plant.sim.dt, "control_dt_s": plant.control_dt,
        "quick": quick,
    }


def run(params: Parameters, quick: bool = False) -> ExperimentResult:
    """Ziegler-Nichols, the Bode sweep, waveforms, rotor input and Butterworth comparison at mid-stroke."""
    plant = _Plant(params)
    pp = in_to_m(params.peak_to_peak_in)
    ug, gains = _ziegler_nichols(plant, params)
    histories = _sweep(plant, gains, params, pp)
    bode, per, tables, bode_fig = _bode(histories, params)
    wave_tables, wave_fig, scene_frames = _waveforms(plant, histories, gains, params, pp)
    rotor_table, rotor_fig, rotor = _rotor(plant, gains, params, pp)
    butter_table, butter_fig, butter = _butterworth(plant, histories, gains, params, pp)

    steady = coupling.steady_strain(params.supply_psig, plant.sim.dt, float(params.steady_hold_s))
    summary = _summary(plant, params, quick, steady, ug, gains, bode, per, rotor, butter)
    notes = [
        "Displacement is measured from rest (PAM at atmospheric pressure); references oscillate about mid-stroke.",
        "Gains are in V per metre of displacement; the thesis reports none, so only the frequency figures compare.",
    ]
    sp = plant.sim.spta
    return ExperimentResult("spta-closed-loop", tables + wave_tables + [rotor_table, butter_table],
                            [bode_fig, wave_fig, rotor_fig, butter_fig], summary,
                            scene=spta_mod.scene(sp, scene_frames) if scene_frames else None, notes=notes,
                            scene_caption=f"PID tracking the {float(params.scene_freq_hz):g} Hz sine")
