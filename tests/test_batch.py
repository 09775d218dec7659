"""The batch path (pammorph_mj.sim.batch: loop.run_batch over the plugin model) against N single runs.

Both are the same plugin model stepped by MuJoCo (``mujoco.batch.Batch`` is bit-identical to a
loop of ``mj_step``) with the same Python at control instants: every recorded channel must be
equal bit for bit, with a per-simulation supply (``dynprm``), per-simulation durations and
several controllers in one batch.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from pammorph_mj.sim import batch, coupling

from pammorph_mj import control as ctl
from pammorph_mj.core.errors import ParameterError
from pammorph_mj.core.units import psig_to_pa

DURATION_S = 0.15
COMPARED = ("p_pa", "displacement_m", "eps", "pam_force_n", "spring_force_n", "volume_m3",
            "mdot_valve_kg_s", "voltage_v")


def _assert_histories_equal(hb, hs):
    assert hb.fields == hs.fields
    for f in hs.fields:
        np.testing.assert_array_equal(hb[f], hs[f], err_msg=f)


SIGNALS = [
    lambda t: 5.0 - 4.5 * math.sin(2.0 * math.pi * 8.0 * t),        # sine through the deadband
    lambda t: 1.0 if (t * 20.0) % 1.0 < 0.5 else 9.0,                # square, fill / exhaust
    lambda t: 4.8 - 4.0 * (1.0 - abs((t * 10.0) % 2.0 - 1.0)),       # triangle, filling side
]


def test_open_loop_batch_equals_callback_runs_with_per_sim_supply():
    supplies = [psig_to_pa(90.0), psig_to_pa(60.0), psig_to_pa(90.0)]
    b = batch.SptaBatch(len(SIGNALS), supplies, nthread=2)
    hb = b.run(DURATION_S, SIGNALS, record_every=2)
    for k, (sig, sup) in enumerate(zip(SIGNALS, supplies)):
        sim = coupling.SptaSimulation(sup)
        hs = sim.run(DURATION_S, sig, record_every=2)
        # the runs do something: pressure moves by more than 10 kPa
        assert np.ptp(hs.p_pa) > 1e4
        _assert_histories_equal(hb[k], hs)
    # 60 psig and 90 psig differ: the per-simulation supply is used
    assert abs(hb[0].p_pa.max() - hb[1].p_pa.max()) > 1e4 or not np.allclose(hb[0].p_pa, hb[1].p_pa)


def _pid(gains_kp=600.0, dt_s=1e-3, n=1):
    pid = ctl.PIDParams(kp=gains_kp, ki=gains_kp * 20.0, kd=gains_kp * 0.002, dt_s=dt_s)
    pid, sensor = ctl.experimental_variant(pid, cutoff_hz=50.0, order=2, integral_factor=0.25)
    return ctl.DisplacementController(pid, sensor, n=n)


def test_closed_loop_pid_batch_equals_callback_runs_at_two_frequencies():
    sim = coupling.SptaSimulation()
    p_mid = 4.0e5
    sim.reset(p_mid)
    x_mid = sim.displacement_m()
    freqs = [5.0, 20.0]
    pp = 0.1 * 0.0254
    refs = [lambda t, f=f: x_mid + 0.5 * pp * math.sin(2.0 * math.pi * f * t) for f in freqs]
    b = batch.SptaBatch(len(freqs))
    b.reset(p_mid)
    con_b = _pid(n=len(freqs))
    con_b.reset(measurement_m=x_mid)
    hb = b.run(DURATION_S, controller=con_b, reference=lambda t: np.array([r(t) for r in refs]))
    for k, ref in enumerate(refs):
        sim.reset(p_mid)
        con = _pid()
        con.reset(measurement_m=x_mid)
        hs = sim.run(DURATION_S, controller=con, reference=ref)
        assert np.ptp(hs.voltage_v) > 0.5   # the loop acts
        _assert_histories_equal(hb[k], hs)
        np.testing.assert_array_equal(hb[k].reference_m, hs.reference_m)


def test_two_controllers_in_one_batch_equal_separate_batches():
    b2 = batch.SptaBatch(2)
    b2.reset(4.0e5)
    x0 = b2.displacement_m()[0]
    ref = lambda t: x0 + 1e-3 * math.sin(2.0 * math.pi * 10.0 * t)
    c1, c2 = _pid(500.0), _pid(700.0)
    for c in (c1, c2):
        c.reset(measurement_m=x0)
    hb = b2.run(0.05, controller=[c1, c2], reference=ref)
    for k, kp in enumerate((500.0, 700.0)):
        b1 = batch.SptaBatch(1)
        b1.reset(4.0e5)
        c = _pid(kp)
        c.reset(measurement_m=x0)
        h1 = b1.run(0.05, controller=c, reference=ref)[0]
        _assert_histories_equal(hb[k], h1)
    assert not np.allclose(hb[0].voltage_v, hb[1].voltage_v)


def test_reset_then_rerun_is_bit_identical_and_durations_cut_histories():
    b = batch.SptaBatch(3)
    h1 = b.run([0.05, 0.1, 0.08], SIGNALS, record_every=5)
    b.reset()
    h2 = b.run([0.05, 0.1, 0.08], SIGNALS, record_every=5)
    for a, c in zip(h1, h2):
        _assert_histories_equal(a, c)
    assert [len(h.time_s) for h in h1] == [101, 201, 161]
    assert h1[1].time_s[-1] == pytest.approx(0.1, abs=1e-12)
    # each cut history equals a single run of its own length
    for sig, dur, h in zip(SIGNALS, (0.05, 0.1, 0.08), h1):
        _assert_histories_equal(h, coupling.SptaSimulation().run(dur, sig, record_every=5))


def test_plan_batches_groups_similar_durations():
    """With the measured cost model a long run stays alone and equal short runs share a batch."""
    groups = batch.plan_batches([10.0, 0.2, 0.2, 0.2, 0.2, 0.2, 0.2])
    assert groups[0] == [0]
    assert sorted(i for g in groups[1:] for i in g) == [1, 2, 3, 4, 5, 6]


def test_bad_arguments_are_refused():
    b = batch.SptaBatch(2)
    with pytest.raises(ParameterError):
        b.run(0.01)
    with pytest.raises(ParameterError):
        b.run(0.01, SIGNALS)          # three functions for two simulations
    with pytest.raises(ParameterError):
        b.run(0.01, controller=_pid(n=3), reference=lambda t: 0.0)


# --- the full-skin cell (quasi-static skin projected by the plugin after every step) --------------

import mujoco  # noqa: E402
import mujoco.batch  # noqa: E402

from pammorph_mj.models import cell as cell_model  # noqa: E402
from pammorph_mj.sim import cell as cell_sim  # noqa: E402
from pammorph_mj.sim import loop  # noqa: E402
from bit_identity import FULL, check_rollout_equals_serial, no_warnings as _no_warnings, state as _state  # noqa: E402

#: every integrator; the explicit ones at a step their explicit tendon springs allow (they
#: diverge at the cell's 0.5 ms: measured stable at 20 us)
INTEGRATORS = (("DISCRETE", None), ("IMPLICIT", None), ("IMPLICITFAST", None), ("EULER", 2e-5), ("RK4", 2e-5))


def _skin_cell(integrator: str, dt_s):
    sim = cell_sim.CellSimulation(cell_model.load_params(), skin="fd", skin_pressure_pa=9580.0, physics_dt_s=dt_s)
    sim.model.opt.integrator = getattr(mujoco.mjtIntegrator, "mjINT_" + integrator)
    sim.reset()
    return sim


@pytest.mark.parametrize("integrator,dt_s", INTEGRATORS)
def test_full_skin_cell_batch_and_rollout_equal_serial_under_noisy_inputs(integrator, dt_s):
    # noisy valve (0-10 V every step) and noisy skin pressure (0-19 kPa on every triangle, every
    # step): the serial mj_step loop, a Batch of two (two threads) and mujoco.rollout agree bit
    # for bit on the full physics state, and MuJoCo warns about nothing
    sim = _skin_cell(integrator, dt_s)
    m, skin, valve = sim.model, sim.skin_forces, sim.line.supply_actuator
    nstep, nsim = 40, 2
    rng = np.random.default_rng(7)
    volts = rng.uniform(0.0, 10.0, (nsim, nstep))
    press = rng.uniform(0.0, 2 * 9580.0, (nsim, nstep, skin.ntriangle))
    init = _state(m, sim.data)
    serial = np.empty((nsim, nstep, init.size))
    for i in range(nsim):
        d = mujoco.MjData(m)
        mujoco.mj_setState(m, d, init, FULL)
        for k in range(nstep):
            d.ctrl[valve] = volts[i, k]
            skin.set_pressure(d, press[i, k])
            mujoco.mj_step(m, d)
            serial[i, k] = _state(m, d)
        assert _no_warnings(d), (integrator, [w.number for w in d.warning])
        assert skin.diagnostics(d)["failed"] == 0
    b = mujoco.batch.Batch(m, nsim, nthread=2)
    b.reset(keyframe=sim.home_key)
    view = loop.BatchView(b, ("ctrl", "plugin_state"))
    ctrl = view.ctrl
    ctrl[:, valve] = sim.data.ctrl[valve]
    batched = np.empty_like(serial)
    for k in range(nstep):
        ctrl[:, valve] = volts[:, k]
        skin.set_pressure(view, press[:, k])
        b.step()
        for i in range(nsim):
            batched[i, k] = _state(m, b.get_data(i))
    np.testing.assert_array_equal(batched, serial)
    # rollout: the valve noise as control, each simulation's pressure (its last) in its initial state
    check_rollout_equals_serial(m, sim.data.ctrl, skin, init, volts, press, valve)


def test_full_skin_cell_run_batch_equals_loop_runs():
    # loop.run_batch (cell-design's path) against loop.run from the same reset, two noisy valves
    sim = _skin_cell("DISCRETE", None)
    rng = np.random.default_rng(11)
    table = rng.uniform(0.0, 10.0, (2, 50))
    valves = [lambda t, r=r: float(table[r, int(t / 0.001) % 50]) for r in range(2)]
    b = mujoco.batch.Batch(sim.model, 2, nthread=2)
    b.reset(keyframe=sim.home_key)
    b.bind("ctrl")[:, sim.line.supply_actuator] = sim.pneumatic_params.valve.neutral_v
    b.forward()
    hb = loop.run_batch(sim, b, 0.03, valves, record_every=4)
    for v, h in zip(valves, hb):
        sim.reset()
        h1 = loop.run(sim, sim.data, 0.03, v, record_every=4)
        assert h.fields == h1.fields
        for f in h1.fields:
            np.testing.assert_array_equal(h[f], h1[f], err_msg=f)
        assert _no_warnings(sim.data)
