"""The SPTA simulation (pammorph_mj.sim.coupling: native plugins + the one loop) against
independent references, and its state, threading and integrator properties."""

import dataclasses
import math
import threading

import mujoco
import numpy as np
import pytest
from scipy.integrate import solve_ivp

from pammorph_mj import control as ctl
from pammorph_mj.sim import coupling
from pammorph_mj.physics import pneumatics as pn
from pammorph_mj.models import spta as spta_mod
from pammorph_mj.core.errors import ParameterError
from pammorph_mj.core.units import psig_to_pa

SUPPLY = psig_to_pa(90.0)


@pytest.fixture(scope="module")
def model():
    return spta_mod.Spta()


def _square(t, period=0.04, fill_v=3.6, exhaust_v=6.2):
    """Fill for the first half period, exhaust for the second (both partly open); switching on
    whole tenths of a millisecond so that float round-off of t cannot move an edge."""
    k = int(round(t / 1e-4))
    n = int(round(period / 1e-4))
    return fill_v if (k % n) < n // 2 else exhaust_v


def test_locked_plate_pressure_matches_solve_ivp(model):
    """Plate locked at home (the locked model: dof armature 1e12 kg, velocity zeroed): fixed PAM
    volume, lossless zero-length tube (no delay). Eq. 4 with the valve flows of pn.mass_flow,
    integrated by RK45 at tight tolerance, piecewise over the constant-voltage segments."""
    prm = pn.load_params()
    tube = pn.default_tube(0.0, "none")
    sim = coupling.SptaSimulation(SUPPLY, spta=model, pneumatic_params=prm, tube=tube)
    hist = sim.run(0.08, _square, lock_plate=True, record_every=10)
    # residual motion: |net force| / armature ~ 1e2 N / 1e12 kg over 0.08 s: ~3e-13 m
    assert np.ptp(hist.x_m) < 1e-12
    assert np.ptp(hist.eps) < 1e-11
    eps = float(hist.eps[0])
    table = model.params.pam.table
    air, law = prm.air, prm.orifice
    p_atm = air_p = air.p_atm_pa

    def rhs(_t, y, u):
        p = y[0]
        a_in, a_ex = prm.areas.port(2, u)
        leak = prm.areas.in_deadband(u)
        m_in = pn.mass_flow(a_in, SUPPLY, p, air, law, leak) - pn.mass_flow(a_in, p, SUPPLY, air, law, leak)
        m_ex = pn.mass_flow(a_ex, p, air_p, air, law, leak) - pn.mass_flow(a_ex, air_p, p, air, law, leak)
        inflow = max(m_in, 0.0) + max(-m_ex, 0.0)
        outflow = max(-m_in, 0.0) + max(m_ex, 0.0)
        vol = float(table.volume(p, eps))
        return [air.rt / vol * (prm.chamber.alpha_in * inflow - prm.chamber.alpha_out * outflow)]

    p = [air_p]
    edges = np.arange(0.0, 0.08 + 1e-12, 0.02)
    for k in range(len(edges) - 1):
        u = _square(edges[k] + 1e-9)
        sol = solve_ivp(rhs, (edges[k], edges[k + 1]), [p[-1]], args=(u,), method="RK45",
                        rtol=1e-10, atol=1e-3, dense_output=True)
        sel = (hist.time_s > edges[k] + 1e-12) & (hist.time_s <= edges[k + 1] + 1e-12)
        ref = sol.sol(hist.time_s[sel])[0]
        span = SUPPLY - p_atm
        err = np.abs(hist.p_pa[sel] - ref) / span
        # explicit Euler at dt = 1e-4 s against RK45: within 0.5 % of the supply gauge pressure
        assert err.max() < 5e-3, (k, err.max())
        p.append(float(sol.y[0, -1]))
    # the run actually filled and exhausted
    assert hist.p_pa.max() > p_atm + 0.5 * span
    assert hist.p_pa[-1] < hist.p_pa.max() - 0.2 * span


def test_reset_rerun_bit_identical(model):
    sim = coupling.SptaSimulation(SUPPLY, spta=model)
    con = ctl.DisplacementController(ctl.PIDParams(kp=300.0, ki=2000.0, kd=2.0, dt_s=1e-3),
                                     ctl.SensorParams(filter_order=2, filter_cutoff_hz=50.0))

    def go():
        sim.reset()
        con.reset()
        return sim.run(0.04, controller=con, reference=lambda t: 0.002 * math.sin(2 * math.pi * 10 * t))

    a, b = go(), go()
    for name in ("p_pa", "x_m", "voltage_v", "pam_force_n", "mdot_valve_kg_s"):
        assert np.array_equal(getattr(a, name), getattr(b, name)), name
    assert np.ptp(a.x_m) > 1e-4  # it moved


def test_no_callback_is_installed(model):
    sim = coupling.SptaSimulation(SUPPLY, spta=model)
    seen = []
    sim.run(0.01, lambda t: 3.0, on_sample=lambda s: seen.append(mujoco.get_mjcb_control()), sample_every=20)
    assert seen == [None] * 5 and mujoco.get_mjcb_control() is None
    assert mujoco.get_mjcb_act_dyn() is None and mujoco.get_mjcb_act_gain() is None


def test_control_period_must_be_whole_steps(model):
    sim = coupling.SptaSimulation(SUPPLY, spta=model)
    with pytest.raises(ParameterError):
        sim.run(0.01, lambda t: 4.8, control_dt_s=1.5e-4)


def test_steady_strain_matches_static_equilibrium(model):
    """Valve fully open at 90 psig: the dynamic run settles inside the braid friction's band
    around spta.static_strain(supply) (F_p - F_s - W = +/- F_c)."""
    sim = coupling.SptaSimulation(SUPPLY, spta=model)
    hist = sim.steady_state(0.0, 0.15)
    assert hist.p_pa[-1] == pytest.approx(SUPPLY, rel=1e-3)
    prm = model.params
    lo = spta_mod.static_equilibrium_with_friction(SUPPLY, prm, True) / prm.rest_length_m
    hi = spta_mod.static_equilibrium_with_friction(SUPPLY, prm, False) / prm.rest_length_m
    assert lo - 2e-4 <= hist.eps[-1] <= hi + 2e-4
    assert lo < spta_mod.static_strain(SUPPLY, prm) < hi


def test_halving_dt_changes_little(model):
    """Sine at 14 Hz, full swing: peak-to-peak displacement and pressure with dt and dt/2."""
    out = []
    for dt in (1e-4, 5e-5):
        sim = coupling.SptaSimulation(SUPPLY, spta=spta_mod.Spta(), physics_dt_s=dt)
        h = sim.run(0.06, lambda t: 4.8 - 4.8 * math.sin(2 * math.pi * 14 * t),
                    record_every=int(round(5e-4 / dt)))
        sel = h.time_s > 0.01
        out.append((np.ptp(h.displacement_m[sel]), np.ptp(h.p_pa[sel])))
    assert out[1][0] == pytest.approx(out[0][0], rel=0.01)
    assert out[1][1] == pytest.approx(out[0][1], rel=0.01)


def _p_only(sim, x_ref, p_mid):
    def simulate(kp):
        sim.reset(p_mid)
        con = ctl.DisplacementController(ctl.PIDParams(kp=kp, ki=0.0, kd=0.0, dt_s=1e-3))
        h = sim.run(0.08, controller=con, reference=lambda t: x_ref, record_every=1)
        return h.time_s, h.displacement_m
    return simulate


def test_ziegler_nichols_repeatable():
    sim = coupling.SptaSimulation(SUPPLY, physics_dt_s=2e-4)
    p_mid = psig_to_pa(45.0)
    x_mid = spta_mod.static_equilibrium(p_mid, sim.spta.params) - sim.x_home_m
    simulate = _p_only(sim, x_mid + 0.00127, p_mid)
    a = ctl.ultimate_gain(simulate, 200.0, 800.0, rtol=0.25, discard_s=0.02)
    b = ctl.ultimate_gain(simulate, 200.0, 800.0, rtol=0.25, discard_s=0.02)
    assert a.ku == b.ku and a.tu_s == b.tu_s
    assert 0.002 < a.tu_s < 0.1


def test_pid_loop_stable_and_tracks_at_low_frequency(model):
    """The experimental-variant PID of the ZN tuning (kp = 0.6 ku with ku ~ 1150 V/m, ki / 4, 50 Hz
    Butterworth): bounded over a short sweep, gain within 1 dB at 2 Hz, valve signals in 0-10 V."""
    sim = coupling.SptaSimulation(SUPPLY, spta=model, physics_dt_s=2e-4)
    p_mid = psig_to_pa(45.0)
    x_mid = spta_mod.static_equilibrium(p_mid, model.params) - sim.x_home_m
    pid = ctl.PIDParams(kp=700.0, ki=33000.0, kd=0.9, dt_s=1e-3)
    sensor = ctl.SensorParams(filter_order=2, filter_cutoff_hz=50.0)
    for f in (2.0, 10.0):
        sim.reset(p_mid)
        con = ctl.DisplacementController(pid, sensor)
        con.reset(measurement_m=x_mid)
        ref = lambda t, f=f: float(ctl.sine_reference(t, 0.00254, f, x_mid))
        h = sim.run(0.05 + 1.0 / f, controller=con, reference=ref, record_every=5)
        assert np.all(np.abs(h.displacement_m - x_mid) < 0.004)
        g, _ = ctl.bode_point(h.time_s, h.reference_m, h.displacement_m, f, discard_s=0.05)
        if f == 2.0:
            assert abs(g) < 1.0, g
        assert np.all((h.voltage_v >= 0.0) & (h.voltage_v <= 10.0))


def test_noisy_valve_signal_no_warnings(model):
    rng = np.random.default_rng(3)
    noise = np.clip(4.8 + 3.0 * rng.standard_normal(400), 0.0, 10.0)
    sim = coupling.SptaSimulation(SUPPLY, spta=model)
    h = sim.run(0.2, lambda t: float(noise[min(int(t / 5e-4), 399)]), control_dt_s=5e-4, record_every=20)
    assert np.all(np.isfinite(h.p_pa)) and np.all(np.isfinite(h.x_m))
    for i in range(len(sim.data.warning)):
        assert sim.data.warning[i].number == 0, mujoco.mjtWarning(i)


def test_state_outside_pam_table_raises_diverged_with_partial(model):
    """A supply above the PAM table's pressure range: the fill crosses the table edge, the
    plugin counts the step (plugin_state[0]) and the run stops with SimulationDiverged carrying
    the time, the state and the history recorded so far (all inside the table)."""
    from pammorph_mj.core.errors import SimulationDiverged
    p_hi = model.params.pam.table.p_range_pa[1]
    sim = coupling.SptaSimulation(9.5e5, spta=model)
    with pytest.raises(SimulationDiverged, match=r"PAM state outside its table: p_pa=") as info:
        sim.run(0.2, lambda t: 0.0, record_every=1)
    exc = info.value
    assert exc.state["p_pa"] > p_hi and exc.state["out_of_table_steps"] >= 1
    part = exc.partial
    assert not part.complete and len(part) > 10 and np.all(part.p_pa <= p_hi)
    assert exc.time_s == pytest.approx(part.time_s[-1] + sim.dt, abs=1e-12)
    assert mujoco.get_mjcb_control() is None


def test_plenum_supply_is_refused(model):
    with pytest.raises(ParameterError, match=r"supply.kind='plenum'.*ideal regulator only"):
        coupling.SptaSimulation(spta=model, supply=pn.Supply(SUPPLY, kind="plenum"))


# with the PAM's braid friction the constraint solver runs every step, and its warm start
# (qacc_warmstart) is part of what the next step computes from
FULL = mujoco.mjtState.mjSTATE_FULLPHYSICS | mujoco.mjtState.mjSTATE_WARMSTART


def _state(sim):
    s = np.empty(mujoco.mj_stateSize(sim.model, FULL))
    mujoco.mj_getState(sim.model, sim.data, s, FULL)
    return s


def test_get_state_step_set_state_step_is_bit_identical(model):
    """Mid-run (delay line full, fv13 warm starts set, controller running): the SPTA's whole
    state is MuJoCo state; restoring it repeats the next steps bit for bit."""
    sim = coupling.SptaSimulation(SUPPLY, spta=model)
    sim.reset(4.0e5)
    # a 25 Hz full-swing square wave: a small sine leaves the plate held by the braid friction
    sig = lambda t: 0.0 if (t * 25) % 1 < 0.5 else 9.6
    sim.run(0.03, sig)
    saved = _state(sim)
    a = sim.run(0.02, sig, record_every=1)
    mujoco.mj_setState(sim.model, sim.data, saved, FULL)
    b = sim.run(0.02, sig, record_every=1)
    for name in a.fields:
        np.testing.assert_array_equal(a[name], b[name], err_msg=name)
    assert np.ptp(a.p_pa) > 1e3 and np.ptp(a.x_m) > 1e-5   # the restored run moves


def test_two_simulations_in_two_threads_equal_sequential_runs(model):
    def make():
        return coupling.SptaSimulation(SUPPLY, spta=model)
    sigs = [lambda t: 4.8 - 4.5 * math.sin(2 * math.pi * 10 * t), lambda t: 1.0 if (t * 14) % 1 < 0.5 else 9.0]
    seq = [make().run(0.15, s, record_every=5) for s in sigs]
    par = [None, None]
    sims = [make(), make()]

    def go(i):
        par[i] = sims[i].run(0.15, sigs[i], record_every=5)
    threads = [threading.Thread(target=go, args=(i,)) for i in range(2)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    for a, b in zip(seq, par):
        for name in a.fields:
            np.testing.assert_array_equal(a[name], b[name], err_msg=name)
    assert not np.array_equal(seq[0].p_pa, seq[1].p_pa)


def _plate_response(integrator, dt):
    """Valve stepped fully open for 10 ms from rest at mid pressure: (p, x) at 10 ms, 3 in tube
    of a length that is a whole number of steps at every dt (L/c = 0.4 ms)."""
    tube = pn.default_tube(0.4e-3 * pn.Air().speed_of_sound_m_s, "fv13", inflow_regime="turbulent",
                           exhaust_regime="turbulent")
    # the integrators' order on the smooth model: without the braid friction, whose stick-slip
    # has its own convergence check (tests/test_braid_friction.py)
    params = spta_mod.load_params()
    free = dataclasses.replace(params, mechanics=dataclasses.replace(params.mechanics, pam_frictionloss_n=0.0))
    sim = coupling.SptaSimulation(SUPPLY, spta=spta_mod.Spta(free), tube=tube, physics_dt_s=dt)
    sim.model.opt.integrator = integrator
    sim.reset(3.0e5)
    h = sim.run(0.01, lambda t: 0.0, control_dt_s=1e-3, record_every=int(round(1e-3 / dt)))
    return h.p_pa[-1], h.displacement_m[-1]


@pytest.mark.parametrize("integrator", ["Euler", "implicitfast", "RK4"])
def test_plate_and_pressure_converge_as_dt_halves(integrator):
    """The full SPTA (mechanics + line) under each integrator: the errors against a Richardson
    limit fall at first order as dt halves (the valve flows and the delay line are first order
    for every integrator; tests/test_native_pam.py checks the pressure of a fill alone)."""
    integ = getattr(mujoco.mjtIntegrator, {"Euler": "mjINT_EULER", "implicitfast": "mjINT_IMPLICITFAST",
                                            "RK4": "mjINT_RK4"}[integrator])
    dts = [1e-4, 5e-5, 2.5e-5, 1.25e-5]
    r = np.array([_plate_response(integ, dt) for dt in dts])
    lim = 2 * r[-1] - r[-2]
    for col, name in ((0, "pressure"), (1, "displacement")):
        err = np.abs(r[:, col] - lim[col])
        orders = np.log2(err[:-1] / err[1:])
        assert np.all(err[1:] < err[:-1]), f"{name}: error does not fall with dt: {err}"
        assert 0.7 < orders[-1] < 1.4, f"{name}: orders {orders}"
        assert err[-1] / abs(lim[col]) < 5e-3
