"""The solve_ivp reference (pammorph_mj.sim.reference_ode) against the MuJoCo plugin simulation.

Both paths integrate the same SPTA equations; the comparison uses a zero-length tube in both,
because the tube's transport delay (2 physics steps = 0.2 ms for the default 3 in tube) has no
place in an ODE, and at 10 Hz it alone moves the displacement by ~1.7 % of peak-to-peak.
What is left is the MuJoCo path's first-order explicit step (dt = 1e-4 s): measured 0.27 %
(sine) to 0.76 % (a step from mid-pressure) of peak-to-peak in displacement, halving with dt.
Tolerance: 1 % of the callback run's peak-to-peak, displacement and pressure, at rtol 1e-3
(the reference's own error is far below: rtol 1e-3 and 1e-7 agree to < 1e-4 of peak-to-peak).
"""

from __future__ import annotations

import math

import mujoco
import numpy as np
import pytest

from pammorph_mj import control as ctl
from pammorph_mj.sim.reference_ode import ScipyReference, compare, zero_length_tube_simulation

P_MID_PA = 4.0e5
DURATION_S = 0.15
TOL = 0.01          # of the MuJoCo run's peak-to-peak
RTOL = 1e-3


@pytest.fixture(scope="module")
def sim():
    return zero_length_tube_simulation()


def _pid(n=1):
    pid = ctl.PIDParams(kp=600.0, ki=12000.0, kd=1.2, dt_s=1e-3)
    pid, sensor = ctl.experimental_variant(pid, cutoff_hz=50.0, order=2, integral_factor=0.25)
    return ctl.DisplacementController(pid, sensor, n=n)


def test_zero_length_tube_has_no_delay(sim):
    assert sim.line.layout.delay_steps == 0 and sim.line.layout.pending == -1
    assert sim.line.tube.volume_m3 == 0.0


@pytest.mark.parametrize("state", [(3.5, 4.0e5, 0.0), (6.0, 4.5e5, -0.05), (2.0, 2.0e5, 0.1), (8.0, 6.0e5, 0.0)])
def test_rhs_equals_plugin_derivatives(sim, state):
    """At one state (valve u, pressure p, plate velocity v): the ODE's plate acceleration and
    dP/dt equal MuJoCo's qacc and the plugin's act_dot (zero-length tube: the chamber sees this
    step's valve flows), computed by mj_forward."""
    u, p, v = state
    sim.reset(P_MID_PA)
    d = sim.data
    sim.line.set_state(d, p)
    d.qvel[sim.spta.dof_adr] = v
    d.ctrl[sim.line.supply_actuator] = u
    mujoco.mj_forward(sim.model, d)
    ref = ScipyReference(sim)
    y = ref.initial_state()
    assert y[1] == v and y[2] == pytest.approx(p, rel=1e-15)
    ref.u_cmd = u
    dy = ref.rhs(0.0, y)
    a = sim.line.act_adr
    # fv13 iterated to 1e-11 from different warm starts
    assert dy[2] == pytest.approx(float(d.act_dot[a]), rel=1e-9)
    assert dy[3] == pytest.approx(float(d.act_dot[a + 1]), rel=1e-9, abs=1e-15)
    assert dy[1] == pytest.approx(float(d.qacc[sim.spta.dof_adr]), rel=1e-9, abs=1e-9)


def test_reference_does_not_touch_the_simulation(sim):
    sim.reset(P_MID_PA)
    before = (sim.pressure_pa, sim.line.mass_kg(sim.data), float(sim.data.qpos[0]))
    ScipyReference(sim).run(0.005, lambda t: 2.0, rtol=RTOL)
    assert (sim.pressure_pa, sim.line.mass_kg(sim.data), float(sim.data.qpos[0])) == before


@pytest.mark.parametrize("name,signal", [
    ("constant", lambda t: 3.5),
    ("sine10", lambda t: 4.8 - 1.5 * math.sin(2.0 * math.pi * 10.0 * t)),
])
def test_open_loop_matches_callback_path(sim, name, signal):
    sim.reset(P_MID_PA)
    h = sim.run(DURATION_S, signal, record_every=10)
    sim.reset(P_MID_PA)
    r = ScipyReference(sim).run(DURATION_S, signal, rtol=RTOL)
    err = compare(h, r)
    assert err["ptp_x_m"] > 1e-3, err          # the run moves the plate
    assert err["x_rel_ptp"] <= TOL, err
    assert err["p_rel_ptp"] <= TOL, err


def test_closed_loop_10hz_matches_callback_path(sim):
    sim.reset(P_MID_PA)
    x_mid = sim.displacement_m()
    amp = 0.5 * 0.1 * 0.0254
    reference = lambda t: x_mid + amp * math.sin(2.0 * math.pi * 10.0 * t)
    c = _pid()
    c.reset(measurement_m=x_mid)
    h = sim.run(DURATION_S, controller=c, reference=reference, record_every=10)
    sim.reset(P_MID_PA)
    c = _pid()
    c.reset(measurement_m=x_mid)
    r = ScipyReference(sim).run(DURATION_S, controller=c, reference=reference, rtol=RTOL)
    err = compare(h, r)
    assert err["ptp_x_m"] > 0.5e-3, err
    assert err["x_rel_ptp"] <= TOL, err
    assert err["p_rel_ptp"] <= TOL, err
    # the controller saw nearly the same plate: the voltages of each period agree (h samples at
    # the end of a period the voltage held over it; r.voltage_v[k] is held over period k)
    assert h.time_s.shape == r.time_s.shape
    assert np.max(np.abs(h.voltage_v[1:] - r.voltage_v[:-1])) < 0.5
