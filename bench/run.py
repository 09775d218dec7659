"""``make bench``: costs of the SPTA paths, the closed-loop sweep, the skin and the cell, written
to ``bench/results.json`` and printed as a table. Benchmarks measure; they assert nothing.

Run: ``python -m bench.run`` (several minutes on 2 cores; ``--no-run-all`` skips section e).

Sections (issues 8, 11):
  a. SPTA cost per simulation-step: the native ``pammorph.pam`` plugin (fv13, 3 in tube) against
     the same MJCF with MuJoCo's built-in ``cylinder`` on the PAM tendon, single ``mj_step(nstep)``
     (``spta_step_over_cylinder``) and ``mujoco.batch`` N = 64 (``batch64_over_cylinder_batch``);
     and the closed loop's cost per step through loop.run / loop.run_batch (sim.batch's cost model).
  b. the full spta-closed-loop PID Bode sweep through our fastest path against
     ``scipy.integrate.solve_ivp`` at matched accuracy (``bode_sweep_speedup_vs_scipy``).
  c. the skin (bench/skin.py): skin sample step cost on the ``pammorph.skin`` plugin against
     vertex count (``skin_step_exponent``, ``skin_step_us_657``), the real-time factor of the
     cell on the converged skin (``pammorph.skinrom``) at 9.58 kPa, 1 Hz cycling
     (``cell_skin_rtf``) and its per-simulation cost in a Batch of 16 over serial
     (``cell_skin_batch16_over_serial``).
  d. the reduced cell's real-time factor, 1 Hz cycling, one core (``cell_rtf``).
  e. ``pammorph run all --quick`` wall time (``run_all_quick_s``).

``results.json`` holds every key at the top level and ``targets`` {key: {goal, value, met}}.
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

TARGET_STEP_OVER_CYLINDER = 1.5
TARGET_BATCH_OVER_CYLINDER = 1.5
TARGET_SWEEP_OVER_SCIPY = 10.0
TARGET_CELL_RTF = 20.0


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
    model = mujoco.MjModel.from_xml_path(str(resources.data_path("mjcf", model_name, "parts", "scene.xml")))
    data = mujoco.MjData(model)
    return _per_call(lambda: mujoco.mj_step(model, data), steps)


# --------------------------------------------------------------------------------------------
# (a) SPTA: the native PAM plugin vs MuJoCo's cylinder actuator
# --------------------------------------------------------------------------------------------

def cylinder_model():
    """The SPTA MJCF of the plugin model with ``pam_pull`` a ``cylinder`` on the PAM tendon (MjSpec).

    :func:`pammorph_mj.models.spta.mechanics_spec` (the spring is the same ``pammorph.spring``
    plugin as in the PAM model) with the PAM motor turned into a cylinder. Area: the PAM's pull
    per gauge pressure at eps 0.05 (a rough equivalent piston); timeconst 5 ms (the spool's);
    ctrl = gauge pressure, Pa.
    """
    from pammorph_mj.models import spta
    params = spta.load_params()
    spec = spta.mechanics_spec(params)
    table = params.pam.table
    p_hi = table.p_range_pa[1]
    area = float(table.force(p_hi, 0.05)) / (p_hi - params.pam.geometry.p_atm_pa)
    act = spec.actuator(spta.PAM_ACTUATOR)
    act.set_to_cylinder(timeconst=0.005, bias=0.0, area=area)
    act.ctrlrange = [0.0, 7.0e5]
    key = spec.key("home")
    key.act = [0.0]
    key.ctrl = [3.0e5, 0.0]
    return spec.compile()


def plugin_model():
    """The SPTA with the ``pammorph.pam`` line (fv13, the 3 in tube of spta_pneumatics.toml, turbulent both
    ways) and the spring plugin: :func:`pammorph_mj.models.spta.spta_spec`."""
    from pammorph_mj.models import spta
    return spta.spta_spec().compile()


def _best(fn, repeats=7):
    best = math.inf
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t0)
    return best


def spta_costs(n_steps=4000, nsim=64, batch_steps=400, nthread=2, repeats=9):
    """Per simulation-step cost (us) of the plugin SPTA and of the cylinder model: single
    ``mj_step(nstep)`` and ``mujoco.batch.Batch`` of ``nsim`` (``step(nstep)``). The two models
    are timed alternately, ``repeats`` times each, and the best of each is kept, so a load that
    comes and goes on a shared machine falls on both alike."""
    import mujoco
    import mujoco.batch
    runs = {}
    for label, m, ctrl in (("plugin", plugin_model(), 3.8), ("cylinder", cylinder_model(), 3.0e5)):
        d = mujoco.MjData(m)
        b = mujoco.batch.Batch(m, nsim, nthread=nthread)
        ctrl_b = b.bind("ctrl")

        def single(m=m, d=d, ctrl=ctrl):
            mujoco.mj_resetDataKeyframe(m, d, 0)
            d.ctrl[0] = ctrl
            mujoco.mj_step(m, d, n_steps)

        def batched(b=b, ctrl_b=ctrl_b, ctrl=ctrl):
            b.reset(keyframe=0)
            ctrl_b[:, 0] = ctrl
            b.step(nstep=batch_steps)
        runs[label] = (single, batched)
    best = {k: math.inf for k in ("plugin_single", "cylinder_single", "plugin_batch", "cylinder_batch")}
    for _ in range(repeats):
        for label, (single, batched) in runs.items():
            best[f"{label}_single"] = min(best[f"{label}_single"], _best(single, 1))
            best[f"{label}_batch"] = min(best[f"{label}_batch"], _best(batched, 1))
    res = {f"{label}_single_us": best[f"{label}_single"] / n_steps * 1e6 for label in runs}
    res.update({f"{label}_batch{nsim}_us": best[f"{label}_batch"] / (batch_steps * nsim) * 1e6 for label in runs})
    res["ratio_single"] = res["plugin_single_us"] / res["cylinder_single_us"]
    res[f"ratio_batch{nsim}"] = res[f"plugin_batch{nsim}_us"] / res[f"cylinder_batch{nsim}_us"]
    return res


def spta_rows():
    c = spta_costs()
    return [
        {"section": "a", "key": "spta_step_over_cylinder", "what": "SPTA single mj_step(nstep): plugin vs cylinder",
         "n": 1, "ours_us": c["plugin_single_us"], "cylinder_us": c["cylinder_single_us"],
         "ratio": c["ratio_single"], "target": TARGET_STEP_OVER_CYLINDER,
         "met": c["ratio_single"] <= TARGET_STEP_OVER_CYLINDER},
        {"section": "a", "key": "batch64_over_cylinder_batch", "what": "SPTA mujoco.batch N=64: plugin vs cylinder",
         "n": 64, "ours_us": c["plugin_batch64_us"], "cylinder_us": c["cylinder_batch64_us"],
         "ratio": c["ratio_batch64"], "target": TARGET_BATCH_OVER_CYLINDER,
         "met": c["ratio_batch64"] <= TARGET_BATCH_OVER_CYLINDER},
    ]


def loop_costs(ns=(1, 2, 4, 8, 16, 32, 64), duration_s=0.2):
    """Wall time per physics step (ms) of the closed loop through loop.run (N = 1) and
    loop.run_batch (N > 1, nthread 1): the measurements behind sim.batch's cost model."""
    from pammorph_mj.sim import batch, coupling
    sim = coupling.SptaSimulation()
    sim.reset(P_MID_PA)
    x_mid = sim.displacement_m()
    ref = lambda t: x_mid + 1e-3 * math.sin(2 * math.pi * 10 * t)
    n_steps = int(round(duration_s / sim.dt))
    out = {}
    for n in ns:
        if n == 1:
            def go():
                sim.reset(P_MID_PA)
                c = _pid()
                c.reset(measurement_m=x_mid)
                sim.run(duration_s, controller=c, reference=ref, record_every=10)
        else:
            b = batch.SptaBatch(n)

            def go():
                b.reset(P_MID_PA)
                c = _pid(n)
                c.reset(measurement_m=x_mid)
                b.run(duration_s, controller=c, reference=ref, record_every=10)
        out[n] = _best(go, 3) / n_steps * 1e3
    slope, icpt = np.polyfit([n for n in ns if n > 1], [out[n] for n in ns if n > 1], 1)
    return {"per_step_ms": out, "batch_fit_ms": (float(icpt), float(slope))}


def spta_pam_name():
    from pammorph_mj.models import spta
    return spta.PAM_ACTUATOR


# --------------------------------------------------------------------------------------------
# (b) the full closed-loop PID Bode sweep: our fastest path vs scipy solve_ivp
# --------------------------------------------------------------------------------------------

SWEEP_SETTLE_S = 0.1     # experiments/spta-closed-loop.toml [params]
SWEEP_FIT_PERIODS = 2
P_MID_PA = 4.0e5


def _sweep_freqs():
    from pammorph_mj import experiments
    return [float(f) for f in experiments.get("spta-closed-loop").params()["sweep_freqs_hz"]] \
        if hasattr(experiments, "get") else _toml_freqs()


def _toml_freqs():
    import tomllib
    from pammorph_mj.core import resources
    doc = tomllib.loads(resources.data_path("experiments", "spta-closed-loop.toml").read_text())
    return [float(f) for f in doc["params"]["sweep_freqs_hz"]]


def _pid(n=1):
    from pammorph_mj import control as ctl
    pid = ctl.PIDParams(kp=600.0, ki=12000.0, kd=1.2, dt_s=1e-3)
    pid, sensor = ctl.experimental_variant(pid, cutoff_hz=50.0, order=2, integral_factor=0.25)
    return ctl.DisplacementController(pid, sensor, n=n)


from pammorph_mj.sim.reference_ode import ScipyReference  # noqa: E402

MATCH_TOL_REL_PTP = 0.01
MATCH_RTOLS = (1e-3, 1e-4, 1e-5, 1e-6)


def _match_scipy_at_10hz(mk_sim):
    """Closed loop at 10 Hz (0.05 s + 1 period) on the MuJoCo path and by solve_ivp, same sim.

    Returns ({rtol: (displacement error, pressure error)} relative to the MuJoCo run's
    peak-to-peak, the first rtol with both <= MATCH_TOL_REL_PTP (None if none), self-error of
    the chosen rtol against rtol 1e-8).
    """
    from pammorph_mj.sim.reference_ode import compare
    sim = mk_sim()
    sim.reset(P_MID_PA)
    x_mid = sim.displacement_m()
    pp = 0.1 * 0.0254
    dur = 0.05 + 1.0 / 10.0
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


def sweep_costs(scipy_budget_s: float = 2.5):
    """The full PID Bode sweep (the experiment's 23 frequencies, settle 0.1 s + 2 periods, 1 below 1 Hz).

    Ours: the runs grouped by ``plan_batches`` (single loop.run or loop.run_batch), and all runs
    one by one; the faster counts. scipy: at the rtol matched at 10 Hz; its cost is proportional
    to the number of 1 ms control periods (one solve_ivp call each, about a fixed number of RHS
    calls per period in the settled loop), so it is timed on the sweep's runs from the highest
    frequency down until ``scipy_budget_s`` of simulated time, and extrapolated by simulated time.
    """
    from pammorph_mj.sim import batch, coupling
    from pammorph_mj.sim.reference_ode import zero_length_tube_simulation
    freqs = _toml_freqs()
    sim = coupling.SptaSimulation()
    sim.reset(P_MID_PA)
    x_mid = sim.displacement_m()
    pp = 0.1 * 0.0254
    durations = [SWEEP_SETTLE_S + (1 if f < 1.0 else SWEEP_FIT_PERIODS) / f for f in freqs]
    refs = [lambda t, f=f: x_mid + 0.5 * pp * math.sin(2.0 * math.pi * f * t) for f in freqs]
    rec = int(round(1e-3 / sim.dt))

    def sequential():
        out = []
        for ref, dur in zip(refs, durations):
            sim.reset(P_MID_PA)
            c = _pid()
            c.reset(measurement_m=x_mid)
            out.append(sim.run(dur, controller=c, reference=ref, record_every=rec))
        return out

    def planned():
        out = {}
        for g in batch.plan_batches(durations):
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
    t0 = time.perf_counter()
    hp = planned()
    t_plan = time.perf_counter() - t0
    identical = all(np.array_equal(a.displacement_m, b.displacement_m) for a, b in zip(hp, seq))
    best = min(t_seq, t_plan)

    match, chosen, self_err = _match_scipy_at_10hz(zero_length_tube_simulation)
    matched = chosen is not None
    chosen = chosen if matched else MATCH_RTOLS[-1]
    ref_sp = ScipyReference(sim)
    timed_sim_s, t_sp = 0.0, 0.0
    timed = []
    for i in sorted(range(len(freqs)), key=lambda i: -freqs[i]):
        if timed_sim_s >= scipy_budget_s:
            break
        sim.reset(P_MID_PA)
        c = _pid()
        c.reset(measurement_m=x_mid)
        t0 = time.perf_counter()
        ref_sp.run(durations[i], controller=c, reference=refs[i], rtol=chosen)
        t_sp += time.perf_counter() - t0
        timed_sim_s += durations[i]
        timed.append(freqs[i])
    total_sim_s = float(sum(durations))
    t_sp_full = t_sp * total_sim_s / timed_sim_s
    ratio = t_sp_full / best
    return [{"section": "b", "key": "bode_sweep_speedup_vs_scipy",
             "what": "full PID Bode sweep: fastest MuJoCo path vs scipy solve_ivp", "ours_s": best,
             "other_s": t_sp_full, "ratio": ratio, "target": TARGET_SWEEP_OVER_SCIPY,
             "met": ratio >= TARGET_SWEEP_OVER_SCIPY, "freqs_hz": freqs, "sweep_sim_s": total_sim_s,
             "ours_sequential_s": t_seq, "ours_planned_s": t_plan, "groups": batch.plan_batches(durations),
             "planned_equals_sequential_bitwise": identical,
             "scipy_timed_freqs_hz": timed, "scipy_timed_sim_s": timed_sim_s, "scipy_timed_wall_s": t_sp,
             "scipy_extrapolation": "wall time x (sweep simulated time / timed simulated time)",
             "scipy_rtol": chosen, "scipy_matched": matched, "match_tol_rel_ptp": MATCH_TOL_REL_PTP,
             "scipy_match_at_10hz_rel_to_pp": match, "scipy_self_error_vs_rtol_1e-8": self_err,
             "note": ("PID (kp 600 V/m, ki 12000/4, kd 1.2, 50 Hz Butterworth), 0.1 in p-p about the 400 kPa "
                      "equilibrium, dt 1e-4 s, control 1 ms; matched accuracy: the first rtol within 1 % of "
                      "p-p of the MuJoCo run in displacement and pressure, closed loop 10 Hz, zero-length tube in "
                      "both (the ODE has no transport delay); the scipy sweep runs on the 3 in fv13 model minus "
                      "its 0.2 ms delay")}]


# --------------------------------------------------------------------------------------------
# (c) skin, (d) cell, (e) run all
# --------------------------------------------------------------------------------------------

def cell_rtf(duration_s: float = 2.0):
    """The reduced cell (one skin tendon) cycled 1 Hz open loop from rest, recording at 100 Hz as
    cell-dynamic does, one simulation on one core: simulated time / wall time (best of 5: single
    runs on a shared 2-core machine are up to 1.6x apart)."""
    from pammorph_mj.sim import cell as cell_sim
    sim = cell_sim.CellSimulation(skin="reduced")   # this figure is the reduced cell's (bench/skin.py times the full)
    square = lambda t: 0.0 if (t % 1.0) < 0.5 else 10.0
    every = int(round(0.01 / sim.dt))

    def once():
        sim.reset()
        sim.run(duration_s, square, record_every=every)
    wall = _best_of(once, repeats=5)
    rtf = duration_s / wall
    return [{"section": "d", "key": "cell_rtf", "what": "reduced cell real-time factor (1 Hz cycling, one core)",
             "sim_s": duration_s, "wall_s": wall, "rtf": rtf, "ratio": rtf, "goal_op": ">=",
             "target": TARGET_CELL_RTF, "met": rtf >= TARGET_CELL_RTF, "physics_dt_s": sim.dt}]


def run_all_quick():
    """``pammorph run all --quick`` in a subprocess, wall time (reported, no goal)."""
    with tempfile.TemporaryDirectory() as tmp:
        t0 = time.perf_counter()
        r = subprocess.run([sys.executable, "-m", "pammorph_mj.cli", "run", "all", "--quick", "--out", tmp],
                           capture_output=True, text=True, timeout=3600)
        wall = time.perf_counter() - t0
    row = {"section": "e", "what": "pammorph run all --quick", "wall_s": wall, "returncode": r.returncode,
           "figures": {"run_all_quick_s": wall}}
    if r.returncode != 0:
        row["stderr_tail"] = r.stderr[-500:]
    return [row]


def loop_rows():
    c = loop_costs()
    return [{"section": "a", "what": "closed loop per physics step: loop.run (N=1), loop.run_batch (N>1)",
             "per_step_ms": {str(k): v for k, v in c["per_step_ms"].items()}, "batch_fit_ms": c["batch_fit_ms"]}]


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
    from bench import skin_fe as skin_fe_bench
    sections = [spta_rows, loop_rows, sweep_costs, skin_bench.skin_step_costs, cell_rtf, skin_bench.cell_skin_rtf,
                skin_bench.cell_skin_batch16, skin_fe_bench.skin_mesh_convergence]
    for fn in sections:
        try:
            rows.extend(fn())
        except Exception as exc:  # noqa: BLE001 - a broken section is reported, the rest still runs
            rows.append({"section": fn.__name__, "what": fn.__name__, "error": f"{type(exc).__name__}: {exc}"})
    if "--no-run-all" not in argv:
        rows.extend(run_all_quick())
    targets = {r["key"]: {"goal": r.get("goal_op", ">=" if r["key"] == "bode_sweep_speedup_vs_scipy" else "<=")
                          + f" {r['target']:g}", "value": r["ratio"], "met": r["met"]}
               for r in rows if "key" in r and "ratio" in r}
    for r in rows:   # figures without a goal (run_all_quick_s, skin_step_us_657): reported
        for k, v in r.get("figures", {}).items():
            targets.setdefault(k, {"goal": "report", "value": v, "met": None})
    out = {"machine": platform.platform(), "python": platform.python_version(), "cpus": __import__("os").cpu_count(),
           **{k: v["value"] for k, v in targets.items()}, "targets": targets, "rows": rows}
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
            print(f"{sec:3s} {what:58s} {r['n']:4d} {r['ours_us']:10.3f}us {r['cylinder_us']:10.3f}us "
                  f"{r['ratio']:8.1f}  {tgt}")
        elif "ours_s" in r:
            tgt = f">= {r['target']:g}x {'met' if r['met'] else 'MISSED'}" if "target" in r else ""
            print(f"{sec:3s} {what:58s} {'':4s} {r['ours_s']:11.2f}s {r['other_s']:11.2f}s {r['ratio']:8.1f}  {tgt}")
            if "scipy_rtol" in r:
                mt = ", ".join(f"rtol {k}: x {v['x']:.2%} p {v['p']:.2%}" for k, v in r["scipy_match_at_10hz_rel_to_pp"].items())
                print(f"    ours: sequential {r['ours_sequential_s']:.2f} s, planned batches {r['ours_planned_s']:.2f} s "
                      f"(bit-identical: {r['planned_equals_sequential_bitwise']}); sweep {r['sweep_sim_s']:.2f} s simulated")
                print(f"    scipy rtol {r['scipy_rtol']:g} ({'matched' if r['scipy_matched'] else 'NOT matched'}: {mt}); "
                      f"timed {r['scipy_timed_sim_s']:.2f} s simulated ({r['scipy_timed_freqs_hz']} Hz) in "
                      f"{r['scipy_timed_wall_s']:.2f} s, extrapolated to {r['other_s']:.1f} s")
        elif "batch_fit_ms" in r:
            print(f"{sec:3s} {what:58s} " + ", ".join(f"N={k}: {v:.4f}" for k, v in r["per_step_ms"].items())
                  + f" ms/step; batch fit a + b N = {r['batch_fit_ms'][0]:.4f} + {r['batch_fit_ms'][1]:.5f} N ms")
        elif "scaling_exponent" in r:
            pts = ", ".join(f"{v:.0f}:{c:.0f}us" for v, c in zip(r["vertices"], r["per_step_us"]))
            print(f"{sec:3s} {what:58s} {pts}; exponent {r['scaling_exponent']:.2f}")
        elif "rtf" in r:
            print(f"{sec:3s} {what:58s} rtf {r['rtf']:.3f}  >= {r.get('target', 1):g} {'met' if r['met'] else 'MISSED'}")
        elif "batch_us_per_sim_step" in r:
            print(f"{sec:3s} {what:58s} {r['n']:4d} {r['batch_us_per_sim_step']:10.1f}us {r['serial_us_per_step']:10.1f}us "
                  f"{r['ratio']:8.2f}  <= {r['target']:g} {'met' if r['met'] else 'MISSED'}")
        elif "observed_order" in r:
            print(f"{sec:3s} {what:58s} {r['ratio']:.2e}  <= {r['target']:g} {'met' if r['met'] else 'MISSED'}")
        elif "wall_s" in r:
            print(f"{sec:3s} {what:58s} {r['wall_s']:.1f} s (rc {r['returncode']})")
        if "why_missed" in r:
            print(f"    why: {r['why_missed']}")
    print(f"written to {path}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
