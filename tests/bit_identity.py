"""What the Batch / rollout bit-identity tests of the skinned cells share: the full physics
state, and the rollout of a noisy valve against the serial loop step by step."""

from __future__ import annotations

import mujoco
import mujoco.rollout
import numpy as np

FULL = mujoco.mjtState.mjSTATE_FULLPHYSICS


def state(m, d) -> np.ndarray:
    out = np.empty(mujoco.mj_stateSize(m, FULL))
    mujoco.mj_getState(m, d, out, FULL)
    return out


def no_warnings(d) -> bool:
    return all(w.number == 0 for w in d.warning)


def check_rollout_equals_serial(m, ctrl0, skin, init, volts, press, valve: int) -> None:
    """``mujoco.rollout`` of the valve noise ``volts`` [nsim, nstep] as control, each simulation
    from ``init`` with its last pressure ``press[i, -1]`` set through ``skin.set_pressure``,
    equals mj_step from the same state bit for bit at every step, with no MuJoCo warning."""
    nsim, nstep = volts.shape
    inits = np.stack([init] * nsim)
    d0 = mujoco.MjData(m)
    for i in range(nsim):
        mujoco.mj_setState(m, d0, init, FULL)
        skin.set_pressure(d0, press[i, -1])
        inits[i] = state(m, d0)
    ctrl_seq = np.repeat(np.array(ctrl0)[None, None], nsim, 0).repeat(nstep, 1)
    ctrl_seq[:, :, valve] = volts
    states, _ = mujoco.rollout.rollout(m, [mujoco.MjData(m) for _ in range(nsim)], inits, ctrl_seq)
    for i in range(nsim):
        d = mujoco.MjData(m)
        mujoco.mj_setState(m, d, inits[i], FULL)
        for k in range(nstep):
            d.ctrl[valve] = volts[i, k]
            mujoco.mj_step(m, d)
            np.testing.assert_array_equal(states[i, k], state(m, d), err_msg=f"rollout {i} step {k}")
        assert no_warnings(d)
