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
    from pammorph_mj.physics import pneumatics as pn
    from pammorph_mj.core.units import in3_to_m3, in_to_m, psig_to_pa
    prm = pn.load_params()
    line = pn.PneumaticLine(prm, pn.default_tube(in_to_m(24), loss_model), pn.Supply(psig_to_pa(90)), 5e-5, n=n_batch)
    vol = in3_to_m3(15.0)
    line.reset(volume0_m3=vol)
    u = np.full(n_batch, 2.0)
    return _per_call(lambda: line.step(u, vol), steps)


def mujoco_step(model_name: str, steps: int = 2000) -> float:
    import mujoco
    from pammorph_mj.core import resources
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
    from pammorph_mj.models import spta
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
    from pammorph_mj.sim import batch, coupling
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
    from pammorph_mj.models import spta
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


# The scipy reference lives in the package (pammorph_mj/reference_ode.py, tested against the
# callback path in tests/test_scipy_reference.py); re-exported here for older callers.
from pammorph_mj.sim.reference_ode import ScipyReference  # noqa: E402

MATCH_TOL_REL_PTP = 0.01
MATCH_RTOLS = (1e-3, 1e-4, 1e-5, 1e-6)


def _match_scipy_at_10hz(mk_sim):
    """Closed loop at 10 Hz (0.05 s + 1 period) on the callback path and by solve_ivp, same sim.

    Returns ({rtol: (displacement error, pressure error)} relative to the callback run's
    peak-to-peak, the first rtol with both <= MATCH_TOL_REL_PTP (None if none), self-error of
    the chosen rtol against rtol 1e-8).
    """
    from pammorph_mj.sim.reference_ode import compare
    sim = mk_sim()
    sim.reset(P_MID_PA)
    x_mid = sim.displacement_m()
    pp = 0.1 * 0.0254
    dur = SWEEP_SETTLE_S + 1.0 / 10.0
    ref = lambda t: x_mid + 0.5 * pp * math.sin(2.0 * math.pi * 10.0 * t)
    c = _pid()
    c.reset(measurement_m=x_mid)
    h = sim.run(dur, controller=c, reference=ref, record_every=int(round(1e-3 / sim.dt)))
    rs = ScipyReference(sim)

    def scipy_run(rtol):
        sim.reset(P_MID_PA)
        c = _pid()
        c.reset(measurement_m=x_mid)
        return rs.run(dur, controller=c, reference=ref, rtol=rtol)
    out, chosen, run_chosen = {}, None, None
    for rtol in MATCH_RTOLS:
        r = scipy_run(rtol)
        e = compare(h, r)
        out[f"{rtol:g}"] = {"x": e["x_rel_ptp"], "p": e["p_rel_ptp"]}
        if e["x_rel_ptp"] <= MATCH_TOL_REL_PTP and e["p_rel_ptp"] <= MATCH_TOL_REL_PTP:
            chosen, run_chosen = rtol, r
            break
    self_err = None
    if chosen is not None:
        b = scipy_run(1e-8)
        self_err = float(np.max(np.abs(run_chosen.displacement_m - b.displacement_m)) / np.ptp(b.displacement_m))
    return out, chosen, self_err


def sweep_costs():
    from pammorph_mj.sim import batch, coupling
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

    # scipy: rtol matched at 10 Hz with a zero-length tube in both paths (the ODE has no
    # transport delay; the 3 in tube's 0.2 ms alone is ~1.7 % of peak-to-peak at 10 Hz),
    # then the sweep timed on the bench's own model (3 in tube, fv13 loss, delay left out)
    from pammorph_mj.sim.reference_ode import compare, zero_length_tube_simulation
    match, chosen, self_err = _match_scipy_at_10hz(zero_length_tube_simulation)
    matched = chosen is not None
    chosen = chosen if matched else MATCH_RTOLS[-1]
    ref_sp = ScipyReference(sim)
    i10 = SWEEP_FREQS_HZ.index(10.0)
    sim.reset(P_MID_PA)
    c = _pid()
    c.reset(measurement_m=x_mid)
    e3 = compare(seq[i10], ref_sp.run(durations[i10], controller=c, reference=refs[i10], rtol=chosen))
    match_3in = {"x": e3["x_rel_ptp"], "p": e3["p_rel_ptp"]}

    def scipy_sweep():
        for ref, dur in zip(refs, durations):
            sim.reset(P_MID_PA)
            c = _pid()
            c.reset(measurement_m=x_mid)
            ref_sp.run(dur, controller=c, reference=ref, rtol=chosen)
    t0 = time.perf_counter()
    scipy_sweep()
    t_sp = time.perf_counter() - t0
    base = {"section": "b", "freqs_hz": list(SWEEP_FREQS_HZ), "durations_s": durations,
            "note": ("reduced sweep: 6 frequencies, PID, 0.05 s + 1 period each, dt 1e-4 s; scipy sweep on the "
                     "same model (3 in tube, fv13) minus the tube's 0.2 ms transport delay, at the rtol matched "
                     "at 10 Hz with a zero-length tube")}
    rows.append({**base, "what": "sweep: planned batches vs sequential", "ours_s": t_plan, "other_s": t_seq,
                 "ratio": t_seq / t_plan, "groups": planned})
    rows.append({**base, "what": "sweep: one batch (all to longest) vs sequential", "ours_s": t_all,
                 "other_s": t_seq, "ratio": t_seq / t_all})
    best = min(t_plan, t_all, t_seq)
    rows.append({**base, "what": "sweep: best MuJoCo path vs scipy solve_ivp", "ours_s": best, "other_s": t_sp,
                 "ratio": t_sp / best, "target": TARGET_SWEEP_OVER_SCIPY, "met": t_sp / best >= TARGET_SWEEP_OVER_SCIPY,
                 "scipy_over_sequential": t_sp / t_seq, "scipy_over_planned": t_sp / t_plan,
                 "scipy_over_one_batch": t_sp / t_all,
                 "scipy_rtol": chosen, "scipy_matched": matched, "match_tol_rel_ptp": MATCH_TOL_REL_PTP,
                 "scipy_match_at_10hz_rel_to_pp": match,
                 "scipy_match_note": ("closed loop 10 Hz, max |callback - scipy| / callback peak-to-peak of "
                                      "displacement (x) and pressure (p), zero-length tube in both paths; "
                                      "the residual is the callback path's explicit dt = 1e-4 s step"),
                 "scipy_self_error_vs_rtol_1e-8": self_err,
                 "scipy_match_3in_tube_with_delay_in_callback_only": match_3in,
                 "batch_vs_loop_max_rel_displacement": eq})
    return rows


# --------------------------------------------------------------------------------------------
# (c) skin, (d) cell, (e) run all
# --------------------------------------------------------------------------------------------

def skin_costs():
    try:
        from pammorph_mj.models import skin_sample as sm
        from pammorph_mj.sim import skin_sample as skin_sim
        from pammorph_mj.physics.skin import load_skin, load_skins
        data = sm.load_model_data()
        skins = load_skins()
        name = next(iter(skins))
        pts = []
        for nx in (5, 9, 17):
            lay = sm.layout(load_skin(name), 0.5, sm.MeshParams(nx, 3))
            s = skin_sim.SkinSim.create(lay, data)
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
        from pammorph_mj.sim import cell as cell_sim
        sim = cell_sim.CellSimulation()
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
    "a": ("missed: the batch's per-step cost is the numpy PneumaticLine (fv13: 3-6 residual "
          "evaluations of ~25 numpy calls each per path per step, ~0.8 ms per step at N = 16-64, see the "
          "'pneumatic line step' rows) plus Python per step; the cylinder batch is one C call. Would reach "
          "it: the line and PAM lookup in C (a MuJoCo actuator/engine plugin with the pneumatic state in "
          "act or plugin_state, so Batch/rollout step N sims with nstep > 1 without Python), or a "
          "compiled fv13 (numba) in pammorph_mj/pneumatics."),
    "b": ("missed: at matched accuracy solve_ivp needs only rtol 1e-3 (its own error ~2e-5 of p-p; the "
          "residual 0.4 % is the callback path's explicit 1e-4 s step) and then takes one RK45 step (~8 "
          "RHS calls) per 1 ms control period, against 10 coupled steps (mj_step + Python callback + "
          "fv13) per period on our paths; the batch does not help here (plan_batches keeps the 6 runs "
          "apart, one batch pads to the longest run and costs ~2 ms/step in numpy fv13). Would reach "
          "it: the pneumatics in C (actuator plugin) so a step costs ~ a bare mj_step, and batching "
          "across the sweep with nstep > 1."),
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
    from bench import skin as skin_bench
    for fn in (spta_costs, sweep_costs, skin_costs, cell_rtf, skin_bench.skin_step_costs, skin_bench.cell_skin_rtf):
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
    for r in rows:   # named figures of a section (bench/skin.py) also at the top level
        out.update(r.get("figures", {}))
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
                mt = ", ".join(f"rtol {k}: x {v['x']:.2%} p {v['p']:.2%}" for k, v in r["scipy_match_at_10hz_rel_to_pp"].items())
                m3 = r["scipy_match_3in_tube_with_delay_in_callback_only"]
                print(f"    scipy / sequential {r['scipy_over_sequential']:.2f}x, scipy / planned batches "
                      f"{r['scipy_over_planned']:.2f}x, scipy / one batch {r['scipy_over_one_batch']:.2f}x")
                print(f"    matched accuracy: scipy rtol {r['scipy_rtol']:g} "
                      f"({'within' if r['scipy_matched'] else 'NOT within'} {r['match_tol_rel_ptp']:.0%} of p-p of the "
                      f"callback run, closed loop 10 Hz, zero-length tube: {mt}); scipy self-error vs rtol 1e-8 "
                      f"{r['scipy_self_error_vs_rtol_1e-8'] if r['scipy_self_error_vs_rtol_1e-8'] is None else format(r['scipy_self_error_vs_rtol_1e-8'], '.1e')}; "
                      f"3 in tube (delay in callback only): x {m3['x']:.2%} p {m3['p']:.2%}; "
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
