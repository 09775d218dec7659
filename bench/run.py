"""``make bench``: costs of the SPTA paths, the closed-loop sweep, the skin and the cell, written
to ``bench/results.json`` and printed as a table. Benchmarks measure; they assert nothing.

Run: ``python -m bench.run`` (about a few minutes on 2 cores); ``python -m bench.run --all`` also
times ``pammorph run all --quick`` in a subprocess (several minutes more).

Sections (issue 8):
  a. SPTA cost per simulation-step: our pneumatic PAM (callback path, batch path) against the
     same MJCF with MuJoCo's built-in ``cylinder`` actuator on the PAM tendon (ctrl = pressure).
  b. a reduced closed-loop sweep (6 frequencies, PID, 0.05 s + 1 period each): batch vs
     sequential callback runs vs ``scipy.integrate.solve_ivp`` on the same equations.
  c. skin model step cost against vertex count, fitted exponent.
  d. the cell's real-time factor.
  e. ``pammorph run all --quick`` wall time (``--all`` only).
"""

from __future__ import annotations

import json
import math
import platform
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

TARGET_BATCH_OVER_CYLINDER = 2.0
TARGET_SWEEP_OVER_SCIPY = 10.0
TARGET_CELL_RTF = 1.0


def _per_call(fn, n_calls: int, repeats: int = 3) -> float:
    best = np.inf
    for _ in range(repeats):
        t0 = time.perf_counter()
        for _ in range(n_calls):
            fn()
        best = min(best, (time.perf_counter() - t0) / n_calls)
    return best


def _best_of(fn, repeats: int = 2) -> float:
    best = np.inf
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t0)
    return best


def pneumatic_line(n_batch: int, loss_model: str, steps: int = 400) -> float:
    from pammorph_mj import pneumatics as pn
    from pammorph_mj.units import in3_to_m3, in_to_m, psig_to_pa
    prm = pn.load_params()
    line = pn.PneumaticLine(prm, pn.default_tube(in_to_m(24), loss_model), pn.Supply(psig_to_pa(90)), 5e-5, n=n_batch)
    vol = in3_to_m3(15.0)
    line.reset(volume0_m3=vol)
    u = np.full(n_batch, 2.0)
    return _per_call(lambda: line.step(u, vol), steps)


def mujoco_step(model_name: str, steps: int = 2000) -> float:
    import mujoco
    from pammorph_mj import resources
    model = mujoco.MjModel.from_xml_path(str(resources.data_path("mjcf", model_name, "scene.xml")))
    data = mujoco.MjData(model)
    return _per_call(lambda: mujoco.mj_step(model, data), steps)


# --------------------------------------------------------------------------------------------
# (a) SPTA: our PAM vs MuJoCo's cylinder actuator
# --------------------------------------------------------------------------------------------

def cylinder_model():
    """The SPTA MJCF with ``pam_pull`` replaced by a ``cylinder`` on the PAM tendon (MjSpec).

    Area: the PAM's pull per gauge pressure at mid-table contraction (a rough equivalent piston);
    timeconst 5 ms (the spool's); ctrl = gauge pressure, Pa. The spring pull stays a constant
    motor ctrl (its home value): the model is stepped with plain ``mj_step``, no callback.
    """
    import mujoco
    from pammorph_mj import spta
    params = spta.load_params()
    spec = spta.build_spec(params)
    table = params.pam.table
    p_hi = table.p_range_pa[1]
    area = float(table.force(p_hi, 0.05)) / (p_hi - params.pam.geometry.p_atm_pa)
    act = spec.actuator(spta.PAM_ACTUATOR)
    act.set_to_cylinder(timeconst=0.005, bias=0.0, area=area)
    act.ctrlrange = [0.0, 7.0e5]
    key = spec.key("home")
    key.act = [0.0]
    return spec.compile()


def spta_costs(ns=(1, 16, 64), duration_s: float = 0.02):
    import mujoco
    import mujoco.batch
    from pammorph_mj import batch, coupling
    rows = []
    sig = lambda t: 5.0 - 4.5 * math.sin(2.0 * math.pi * 10.0 * t)
    # callback path, single
    sim = coupling.SptaSimulation()
    n_steps = int(round(duration_s / sim.dt))

    def cb():
        sim.reset()
        sim.run(duration_s, sig, record_every=10)
    t_cb = _best_of(cb) / n_steps
    # cylinder, single: Python loop of ctrl write + mj_step (the same loop shape as ours)
    m = cylinder_model()
    d = mujoco.MjData(m)
    aid = m.actuator(spta_pam_name()).id
    dt = m.opt.timestep

    def cyl():
        mujoco.mj_resetDataKeyframe(m, d, 0)
        for k in range(n_steps):
            d.ctrl[aid] = 3.0e5 + 2.0e5 * math.sin(2.0 * math.pi * 10.0 * k * dt)
            mujoco.mj_step(m, d)
    t_cyl = _best_of(cyl) / n_steps
    rows.append({"section": "a", "what": "SPTA single: callback path vs cylinder mj_step", "n": 1,
                 "ours_us": t_cb * 1e6, "cylinder_us": t_cyl * 1e6, "ratio": t_cb / t_cyl})
    for n in ns:
        b = batch.SptaBatch(n)

        def ours():
            b.reset()
            b.run(duration_s, sig, record_every=10)
        t_ours = _best_of(ours) / (n_steps * n)
        cb_ = mujoco.batch.Batch(m, n, nthread=1, persistent=True)
        ctrl = cb_.bind("ctrl")

        def cylb():
            cb_.reset(keyframe=0)
            for k in range(n_steps):
                ctrl[:, aid] = 3.0e5 + 2.0e5 * math.sin(2.0 * math.pi * 10.0 * k * dt)
                cb_.step(nstep=1, stage=mujoco.mjtStage.mjSTAGE_VEL)
        t_cylb = _best_of(cylb) / (n_steps * n)
        rows.append({"section": "a", "what": "SPTA batched: SptaBatch vs cylinder Batch", "n": n,
                     "ours_us": t_ours * 1e6, "cylinder_us": t_cylb * 1e6, "ratio": t_ours / t_cylb,
                     "target": TARGET_BATCH_OVER_CYLINDER, "met": t_ours / t_cylb <= TARGET_BATCH_OVER_CYLINDER})
    return rows


def spta_pam_name():
    from pammorph_mj import spta
    return spta.PAM_ACTUATOR


# --------------------------------------------------------------------------------------------
# (b) closed-loop sweep: batch vs sequential vs scipy solve_ivp
# --------------------------------------------------------------------------------------------

SWEEP_FREQS_HZ = (2.0, 5.0, 10.0, 20.0, 30.0, 42.0)
SWEEP_SETTLE_S = 0.05
P_MID_PA = 4.0e5


def _pid(n=1):
    from pammorph_mj import control as ctl
    pid = ctl.PIDParams(kp=600.0, ki=12000.0, kd=1.2, dt_s=1e-3)
    pid, sensor = ctl.experimental_variant(pid, cutoff_hz=50.0, order=2, integral_factor=0.25)
    return ctl.DisplacementController(pid, sensor, n=n)


class ScipyReference:
    """The SPTA equations integrated by ``solve_ivp`` between control updates (zero-order hold).

    State (x, v, P, m_air, u_spool): plate Eq. 3 (M a = F_pam(P, eps) - F_spring(x) - W - c v),
    Eq. 4 for P with the valve/orifice/fv13 flows of :class:`PneumaticLine` (its ``valve_flows``,
    evaluated at the current P), the spool's first-order lag. The tube's transport delay
    (L/c, 0.2 ms for the 3 in tube) is left out: an ODE has no delay line.
    """

    def __init__(self, sim):
        self.sim = sim
        sp = sim.spta
        self.sp = sp
        self.prm = sp.params
        self.line = sim.line
        self.table = self.prm.pam.table
        self.L0 = sp.rest_length_m
        mech = self.prm.mechanics
        self.M, self.c, self.g = mech.moving_mass_kg, mech.damping_n_s_per_m, mech.gravity_m_s2
        self.v_tube = float(self.line.tube_volume[0])
        pp = sim.pneumatic_params
        self.air, self.law, self.tau = pp.air, pp.chamber, pp.valve.spool_time_constant_s
        self.u_cmd = pp.valve.neutral_v

    def rhs(self, t, y):
        from pammorph_mj.pneumatics.chamber import pressure_rate
        x, v, p, m, u = y
        eps = x / self.L0
        f, vol, dv = self.table.lookup(p, eps)
        fs = self.sp.spring_force_scalar(self.prm.extension_at_zero_m + x)
        a = (f - fs - self.M * self.g - self.c * v) / self.M
        self.line.p[0] = p
        q_in, q_ex = self.line.valve_flows(min(max(u, 0.0), 10.0))
        q_in, q_ex = float(q_in[0]), float(q_ex[0])
        inflow = max(q_in, 0.0) + max(q_ex, 0.0)
        outflow = max(-q_in, 0.0) + max(-q_ex, 0.0)
        dp = float(pressure_rate(p, vol + self.v_tube, dv * v / self.L0, inflow, outflow, self.air, self.law, m))
        du = (self.u_cmd - u) / self.tau if self.tau > 0 else 0.0
        return [v, a, dp, inflow - outflow, du]

    def run(self, duration_s, controller, reference, x_home, rtol, control_dt_s=1e-3):
        from scipy.integrate import solve_ivp
        sim = self.sim
        x0 = sim.spta.plate_position(sim.data)
        p0 = float(sim.line.p[0])
        vol0 = float(self.table.volume(p0, x0 / self.L0))
        y = np.array([x0, 0.0, p0, p0 * (vol0 + self.v_tube) / self.air.rt, sim.pneumatic_params.valve.neutral_v])
        n = int(round(duration_s / control_dt_s))
        ts, xs = [0.0], [x0 - x_home]
        for k in range(n):
            t = k * control_dt_s
            self.u_cmd = float(controller.step(reference(t), y[0] - x_home)[0])
            sol = solve_ivp(self.rhs, (t, t + control_dt_s), y, method="RK45", rtol=rtol,
                            atol=[1e-9, 1e-6, 1e-2 * rtol / 1e-3, 1e-12, 1e-6])
            y = sol.y[:, -1]
            ts.append(t + control_dt_s)
            xs.append(y[0] - x_home)
        return np.array(ts), np.array(xs)


def sweep_costs():
    from pammorph_mj import batch, coupling
    rows = []
    sim = coupling.SptaSimulation()
    sim.reset(P_MID_PA)
    x_mid = sim.displacement_m()
    x_home = sim.x_home_m
    pp = 0.1 * 0.0254
    durations = [SWEEP_SETTLE_S + 1.0 / f for f in SWEEP_FREQS_HZ]
    refs = [lambda t, f=f: x_mid + 0.5 * pp * math.sin(2.0 * math.pi * f * t) for f in SWEEP_FREQS_HZ]
    rec = int(round(1e-3 / sim.dt))

    def sequential():
        out = []
        for ref, dur in zip(refs, durations):
            sim.reset(P_MID_PA)
            c = _pid()
            c.reset(measurement_m=x_mid)
            out.append(sim.run(dur, controller=c, reference=ref, record_every=rec))
        return out

    def batched(groups):
        out = {}
        for g in groups:
            if len(g) == 1:
                sim.reset(P_MID_PA)
                c = _pid()
                c.reset(measurement_m=x_mid)
                out[g[0]] = sim.run(durations[g[0]], controller=c, reference=refs[g[0]], record_every=rec)
                continue
            b = batch.SptaBatch(len(g))
            b.reset(P_MID_PA)
            c = _pid(len(g))
            c.reset(measurement_m=x_mid)
            for i, h in zip(g, b.run([durations[i] for i in g], controller=c, reference=[refs[i] for i in g],
                                     record_every=rec)):
                out[i] = h
        return [out[i] for i in range(len(durations))]

    t0 = time.perf_counter()
    seq = sequential()
    t_seq = time.perf_counter() - t0
    planned = batch.plan_batches(durations)
    t0 = time.perf_counter()
    hp = batched(planned)
    t_plan = time.perf_counter() - t0
    t0 = time.perf_counter()
    ha = batched([list(range(len(durations)))])
    t_all = time.perf_counter() - t0
    eq = max(float(np.max(np.abs(a.displacement_m - s.displacement_m)) / np.max(np.abs(s.displacement_m)))
             for hs in (hp, ha) for a, s in zip(hs, seq))

    # scipy: rtol matched at 10 Hz, then the sweep
    ref_sp = ScipyReference(sim)
    i10 = SWEEP_FREQS_HZ.index(10.0)
    match = {}
    chosen = None
    for rtol in (1e-3, 1e-4, 1e-5, 1e-6):
        sim.reset(P_MID_PA)
        c = _pid()
        c.reset(measurement_m=x_mid)
        t_s, x_s = ref_sp.run(durations[i10], c, refs[i10], x_home, rtol)
        h = seq[i10]
        err = float(np.max(np.abs(np.interp(t_s, h.time_s, h.displacement_m) - x_s)) / np.ptp(h.displacement_m))
        match[f"{rtol:g}"] = err
        if err <= 0.01:
            chosen = rtol
            break
    chosen = chosen if chosen is not None else 1e-6

    def scipy_sweep():
        for ref, dur in zip(refs, durations):
            sim.reset(P_MID_PA)
            c = _pid()
            c.reset(measurement_m=x_mid)
            ref_sp.run(dur, c, ref, x_home, chosen)
    t0 = time.perf_counter()
    scipy_sweep()
    t_sp = time.perf_counter() - t0
    base = {"section": "b", "freqs_hz": list(SWEEP_FREQS_HZ), "durations_s": durations,
            "note": "reduced sweep: 6 frequencies, PID, 0.05 s + 1 period each, dt 1e-4 s"}
    rows.append({**base, "what": "sweep: planned batches vs sequential", "ours_s": t_plan, "other_s": t_seq,
                 "ratio": t_seq / t_plan, "groups": planned})
    rows.append({**base, "what": "sweep: one batch (all to longest) vs sequential", "ours_s": t_all,
                 "other_s": t_seq, "ratio": t_seq / t_all})
    best = min(t_plan, t_all, t_seq)
    rows.append({**base, "what": "sweep: best MuJoCo path vs scipy solve_ivp", "ours_s": best, "other_s": t_sp,
                 "ratio": t_sp / best, "target": TARGET_SWEEP_OVER_SCIPY, "met": t_sp / best >= TARGET_SWEEP_OVER_SCIPY,
                 "scipy_rtol": chosen, "scipy_match_at_10hz_rel_to_pp": match,
                 "batch_vs_loop_max_rel_displacement": eq})
    return rows


# --------------------------------------------------------------------------------------------
# (c) skin, (d) cell, (e) run all
# --------------------------------------------------------------------------------------------

def skin_costs():
    try:
        from pammorph_mj import skin_model as sm
        from pammorph_mj.skin import load_skin, load_skins
        data = sm.load_model_data()
        skins = load_skins()
        name = next(iter(skins))
        pts = []
        for nx in (5, 9, 17):
            lay = sm.layout(load_skin(name), 0.5, sm.MeshParams(nx, 3))
            s = sm.SkinSim.create(lay, data)
            s.pressure_pa = 1000.0
            nv = int(s.model.nflexvert)
            cost = _per_call(s.step, 200, repeats=2)
            pts.append((nv, cost))
        nv, c = np.array(pts).T
        expo = float(np.polyfit(np.log(nv), np.log(c), 1)[0])
        return [{"section": "c", "what": f"skin step ({name}, rows_between_ribs 3)", "vertices": nv.tolist(),
                 "per_step_us": (c * 1e6).tolist(), "scaling_exponent": expo}]
    except Exception as exc:  # noqa: BLE001 - another engineer's module: reported, not fatal
        return [{"section": "c", "what": "skin step", "error": f"unavailable: {type(exc).__name__}: {exc}"}]


def cell_rtf():
    try:
        from pammorph_mj import cell
        sim = cell.CellSimulation()
        sim.reset()
        dur = 0.2
        t0 = time.perf_counter()
        sim.run(dur, lambda t: 3.0, record_every=100)
        wall = time.perf_counter() - t0
        rtf = dur / wall
        row = {"section": "d", "what": "cell real-time factor (open loop, 0.2 s)", "sim_s": dur, "wall_s": wall,
               "rtf": rtf, "target": TARGET_CELL_RTF, "met": rtf >= TARGET_CELL_RTF,
               "physics_dt_s": float(sim.model.opt.timestep) if hasattr(sim, "model") else None}
        return [row]
    except Exception as exc:  # noqa: BLE001
        return [{"section": "d", "what": "cell real-time factor", "error": f"unavailable: {type(exc).__name__}: {exc}"}]


def run_all_quick():
    try:
        with tempfile.TemporaryDirectory() as tmp:
            t0 = time.perf_counter()
            r = subprocess.run([sys.executable, "-m", "pammorph_mj.cli", "run", "all", "--quick", "--out", tmp],
                               capture_output=True, text=True, timeout=3600)
            wall = time.perf_counter() - t0
        return [{"section": "e", "what": "pammorph run all --quick", "wall_s": wall, "returncode": r.returncode,
                 **({} if r.returncode == 0 else {"stderr_tail": r.stderr[-500:]})}]
    except Exception as exc:  # noqa: BLE001
        return [{"section": "e", "what": "pammorph run all --quick", "error": f"unavailable: {exc}"}]


WHY = {
    "a": ("missed: the batch's per-step cost is the numpy PneumaticLine (fv13: an Illinois iteration "
          "of ~20 numpy calls per iteration until every element converges, ~2 ms per step whatever N) "
          "plus Python per step; the cylinder batch is one C call. Would reach it: the line and PAM "
          "lookup in C (a MuJoCo actuator/engine plugin with the pneumatic state in act or plugin_state, "
          "so Batch/rollout step N sims with nstep > 1 without Python), or a fixed-iteration fv13 "
          "in numpy/numba (pammorph_mj/pneumatics, not ours)."),
    "b": "",
    "d": ("missed: the cell steps a Python mjcb_control per physics step with the plain-float "
          "pneumatics (~0.3 ms/step); reaching 1x needs the pneumatic line in C (actuator plugin) "
          "or a larger physics step."),
}


def main(argv=None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    rows = []
    for loss in ("none", "fv7", "fv13"):
        for n in (1, 16, 64):
            cost = pneumatic_line(n, loss)
            rows.append({"section": "-", "what": f"pneumatic line step, 24 in tube, {loss}", "n": n,
                         "per_step_us": cost * 1e6, "per_sim_step_us": cost / n * 1e6})
    for name in ("spta", "xframe"):
        try:
            cost = mujoco_step(name)
            rows.append({"section": "-", "what": f"bare mj_step {name}", "n": 1, "per_step_us": cost * 1e6,
                         "per_sim_step_us": cost * 1e6})
        except Exception as exc:  # noqa: BLE001
            rows.append({"section": "-", "what": f"mj_step {name}", "error": str(exc)})
    for fn in (spta_costs, sweep_costs, skin_costs, cell_rtf):
        try:
            rows.extend(fn())
        except Exception as exc:  # noqa: BLE001 - a broken section is reported, the rest still runs
            rows.append({"section": fn.__name__, "what": fn.__name__, "error": f"{type(exc).__name__}: {exc}"})
    if "--all" in argv:
        rows.extend(run_all_quick())
    else:
        rows.append({"section": "e", "what": "pammorph run all --quick", "error": "skipped (python -m bench.run --all)"})
    for r in rows:
        if r.get("met") is False and r["section"] in WHY:
            r["why_missed"] = WHY[r["section"]]
    out = {"machine": platform.platform(), "python": platform.python_version(), "cpus": __import__("os").cpu_count(),
           "rows": rows}
    path = Path(__file__).resolve().parent / "results.json"
    path.write_text(json.dumps(out, indent=2, default=float) + "\n")
    print(f"{'sec':3s} {'benchmark':58s} {'N':>4s} {'ours':>12s} {'other':>12s} {'ratio':>8s}  target")
    for r in rows:
        sec, what = r["section"], r["what"]
        if "error" in r:
            print(f"{sec:3s} {what:58s} {r['error']}")
        elif "per_sim_step_us" in r:
            print(f"{sec:3s} {what:58s} {r['n']:4d} {r['per_step_us']:10.1f}us {r['per_sim_step_us']:10.2f}us/sim")
        elif "ours_us" in r:
            tgt = f"<= {r['target']:g}x {'met' if r['met'] else 'MISSED'}" if "target" in r else ""
            print(f"{sec:3s} {what:58s} {r['n']:4d} {r['ours_us']:10.2f}us {r['cylinder_us']:10.2f}us "
                  f"{r['ratio']:8.1f}  {tgt}")
        elif "ours_s" in r:
            tgt = f">= {r['target']:g}x {'met' if r['met'] else 'MISSED'}" if "target" in r else ""
            print(f"{sec:3s} {what:58s} {'':4s} {r['ours_s']:11.2f}s {r['other_s']:11.2f}s {r['ratio']:8.1f}  {tgt}")
            if "scipy_rtol" in r:
                print(f"    scipy rtol {r['scipy_rtol']:g}, match at 10 Hz {r['scipy_match_at_10hz_rel_to_pp']}, "
                      f"batch vs loop {r['batch_vs_loop_max_rel_displacement']:.2g}")
        elif "scaling_exponent" in r:
            pts = ", ".join(f"{v:.0f}:{c:.0f}us" for v, c in zip(r["vertices"], r["per_step_us"]))
            print(f"{sec:3s} {what:58s} {pts}; exponent {r['scaling_exponent']:.2f}")
        elif "rtf" in r:
            print(f"{sec:3s} {what:58s} rtf {r['rtf']:.3f}  >= 1 {'met' if r['met'] else 'MISSED'}")
        elif "wall_s" in r:
            print(f"{sec:3s} {what:58s} {r['wall_s']:.1f} s (rc {r['returncode']})")
        if "why_missed" in r:
            print(f"    why: {r['why_missed']}")
    print(f"written to {path}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
