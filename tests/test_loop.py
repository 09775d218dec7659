"""The one loop (pammorph_mj.sim.loop) on a small plant with MuJoCo's own cylinder actuator.

A mass on a spring, pushed by a ``cylinder`` actuator (first-order pressure state in ``act``):
the loop must equal a plain ``mj_step`` loop bit for bit, the batch driver must equal N single
runs bit for bit, a closed loop must settle on its reference, and a diverging run must stop
with its time, state and the history so far.
"""

from __future__ import annotations

import math

import mujoco
import mujoco.batch
import numpy as np
import pytest

from pammorph_mj.control import DisplacementController, PIDParams
from pammorph_mj.core.errors import ParameterError, SimulationDiverged
from pammorph_mj.sim import loop

XML = """
<mujoco model="toy">
  <option timestep="0.001"/>
  <worldbody>
    <body name="mass">
      <joint name="x" type="slide" axis="1 0 0" stiffness="2000" damping="20"/>
      <geom type="box" size="0.02 0.02 0.02" mass="1"/>
    </body>
  </worldbody>
  <actuator>
    <cylinder name="cyl" joint="x" timeconst="0.02" area="2" ctrlrange="0 10"/>
  </actuator>
</mujoco>
"""


class ToyPlant:
    """Adapter: ctrl = "valve" volts (2 N per volt once the cylinder state settles), measurement = x."""

    default_control_dt_s = 0.005
    valve_actuators = (0,)

    def __init__(self, model, x_limit_m=math.inf):
        self.model = model
        self.x_limit_m = x_limit_m
        self.channels = {"x_m": lambda v: v.qpos[..., 0], "p_state": lambda v: v.act[..., 0],
                         "force_n": lambda v: v.actuator_force[..., 0]}

    def measurement(self, view):
        return view.qpos[..., 0]

    def check(self, view):
        if np.any(np.abs(view.qpos[..., 0]) > self.x_limit_m):
            return f"x beyond {self.x_limit_m} m"
        return None

    def failure_state(self, view):
        return {"x_m": float(np.ravel(view.qpos[..., 0])[0])}


@pytest.fixture(scope="module")
def model():
    return mujoco.MjModel.from_xml_string(XML)


def signal(t):
    return 5.0 + 4.0 * math.sin(2 * math.pi * 7.0 * t)


def test_run_equals_a_plain_step_loop(model):
    plant = ToyPlant(model)
    d = mujoco.MjData(model)
    h = loop.run(plant, d, 0.2, signal, record_every=1)
    ref = mujoco.MjData(model)
    xs = [ref.qpos[0]]
    for k in range(200):
        if k % 5 == 0:
            ref.ctrl[0] = signal(k * 0.001)
        mujoco.mj_step(model, ref)
        xs.append(ref.qpos[0])
    assert len(h) == 201
    np.testing.assert_array_equal(h.x_m, xs)          # bit for bit
    np.testing.assert_array_equal(d.qpos, ref.qpos)
    assert h.time_s[0] == 0.0 and h.time_s[-1] == pytest.approx(0.2, abs=1e-12)
    assert h.complete and np.all(np.isnan(h.reference))


def test_recording_interval_does_not_change_the_trajectory(model):
    plant = ToyPlant(model)
    fine, coarse = mujoco.MjData(model), mujoco.MjData(model)
    hf = loop.run(plant, fine, 0.1, signal, record_every=1)
    hc = loop.run(plant, coarse, 0.1, signal, record_every=10)
    np.testing.assert_array_equal(hc.x_m, hf.x_m[::10])
    np.testing.assert_array_equal(fine.qpos, coarse.qpos)


def test_batch_equals_single_runs_bit_for_bit(model):
    plant = ToyPlant(model)
    sigs = [lambda t, a=a: 5.0 + a * math.sin(2 * math.pi * 5.0 * t) for a in (1.0, 2.0, 3.0, 4.0)]
    b = mujoco.batch.Batch(model, 4, nthread=2)
    hb = loop.run_batch(plant, b, 0.15, sigs, record_every=3)
    for s, h in zip(sigs, hb):
        d = mujoco.MjData(model)
        h1 = loop.run(plant, d, 0.15, s, record_every=3)
        for name in h1.fields:
            np.testing.assert_array_equal(h[name], h1[name], err_msg=name)


def test_closed_loop_settles_on_the_reference_and_batch_matches(model):
    plant = ToyPlant(model)
    pid = PIDParams(kp=200.0, ki=10000.0, kd=0.0, dt_s=0.005, bias_v=5.0, direction=1)
    d = mujoco.MjData(model)
    h = loop.run(plant, d, 1.5, controller=DisplacementController(pid), reference=lambda t: 0.002)
    assert h.x_m[-1] == pytest.approx(0.002, rel=2e-3)
    assert np.all(h.reference == 0.002)
    b = mujoco.batch.Batch(model, 2, nthread=1)
    hb = loop.run_batch(plant, b, 1.5, controller=DisplacementController(pid, n=2),
                        reference=lambda t: np.array([0.002, 0.002]))
    np.testing.assert_array_equal(hb[0].x_m, h.x_m)
    np.testing.assert_array_equal(hb[1].voltage_v, h.voltage_v)


def test_divergence_stops_with_time_state_and_partial_history(model):
    plant = ToyPlant(model, x_limit_m=0.003)
    d = mujoco.MjData(model)
    with pytest.raises(SimulationDiverged) as info:
        loop.run(plant, d, 1.0, lambda t: 10.0, record_every=1)
    exc = info.value
    part = exc.partial
    assert not part.complete and 1 < len(part) < 1001
    assert exc.time_s == pytest.approx(part.time_s[-1] + 0.001, abs=1e-9)
    assert abs(exc.state["x_m"]) > 0.003 and np.all(np.abs(part.x_m) <= 0.003)


def test_a_non_finite_state_is_caught(model):
    m = mujoco.MjModel.from_xml_string(XML)
    m.actuator_gainprm[0, 0] = np.inf
    d = mujoco.MjData(m)
    with pytest.raises(SimulationDiverged, match="bad state|non-finite"):
        loop.run(ToyPlant(m), d, 0.05, lambda t: 5.0)


def test_bad_arguments_are_refused(model):
    plant = ToyPlant(model)
    d = mujoco.MjData(model)
    with pytest.raises(ParameterError, match="exactly one"):
        loop.run(plant, d, 0.1)
    with pytest.raises(ParameterError, match="record_every"):
        loop.run(plant, d, 0.1, signal, record_every=0)
    with pytest.raises(ParameterError, match="whole number|control"):
        loop.run(plant, d, 0.1, signal, control_dt_s=0.0015)
    with pytest.raises(AttributeError, match="no channel"):
        loop.History({"time_s": np.zeros(2)}).nothing
