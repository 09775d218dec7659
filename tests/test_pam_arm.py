"""mjcf/pam_arm: an antagonistic McKibben pair on a hinge, plain MJCF with pammorph.pam.

Co-contraction stiffens the joint, opposite valve signals turn it both ways, MuJoCo warns of
nothing, and the tables in the file are the ideal McKibben muscle its header states.
"""

from __future__ import annotations

import math

import mujoco
import numpy as np
import pytest

from pammorph_mj.core import resources, units
from pammorph_mj.models import pam_actuator as pa
from pammorph_mj.physics import pam as pam_mod

SCENE = resources.data_root("mjcf") / "pam_arm" / "scene.xml"


@pytest.fixture(scope="module")
def model():
    return mujoco.MjModel.from_xml_path(str(SCENE))


def _settle(model, ctrl, seconds, supply_pa=None, torque_nm=0.0, data=None):
    if data is None:
        data = mujoco.MjData(model)
        mujoco.mj_resetDataKeyframe(model, data, 0)
    if supply_pa is not None:
        model.actuator_dynprm[:, 0] = supply_pa
    data.ctrl[:] = ctrl
    data.qfrc_applied[0] = torque_nm
    mujoco.mj_step(model, data, int(round(seconds / model.opt.timestep)))
    return data


def _warnings(data):
    return {mujoco.mjtWarning(i).name: int(w.number) for i, w in enumerate(data.warning) if w.number}


def _stiffness(model, supply_psig, torque_nm=0.3):
    """tau / theta with both valves filling at ``supply_psig`` (co-contraction)."""
    m = mujoco.MjModel.from_xml_path(str(SCENE))
    d = _settle(m, [0.0, 0.0], 1.0, supply_pa=units.psig_to_pa(supply_psig))
    theta0 = float(d.qpos[0])
    d = _settle(m, [0.0, 0.0], 1.5, torque_nm=torque_nm, data=d)
    assert not _warnings(d)
    lines = [pa.PamLine(m, n) for n in ("flexor", "extensor")]
    for line in lines:   # the valves hold both muscles at the supply
        assert line.pressure_pa(d) == pytest.approx(units.psig_to_pa(supply_psig), rel=1e-3)
    return torque_nm / (float(d.qpos[0]) - theta0), theta0


def test_co_contraction_stiffens_the_joint(model):
    k30, t30 = _stiffness(model, 30.0)
    k90, t90 = _stiffness(model, 90.0)
    assert abs(t30) < 1e-6 and abs(t90) < 1e-6          # symmetric pulls balance at 0
    assert k30 > 0 and k90 > 2.0 * k30, (k30, k90)
    # the ideal muscle's stiffness is linear in gauge pressure: r^2 / L0 x 2 |dF/deps|
    assert k90 / k30 == pytest.approx(3.0, rel=0.15)


@pytest.mark.parametrize("ctrl, sign", [([0.0, 10.0], 1.0), ([10.0, 0.0], -1.0)])
def test_opposite_voltages_move_it(model, ctrl, sign):
    d = _settle(model, ctrl, 0.6, supply_pa=units.psig_to_pa(90.0))
    assert sign * float(d.qpos[0]) > 0.3
    assert not _warnings(d)
    d = _settle(model, [4.8, 4.8], 0.2, data=d)    # neutral: held (the leak is slow)
    assert sign * float(d.qpos[0]) > 0.25 and not _warnings(d)


def test_the_tables_are_the_ideal_mckibben_muscle(model):
    d0, theta0, l0 = 0.0127, math.radians(25.0), 0.25
    area = math.pi * d0 ** 2 / 4
    p, eps, force = pam_mod.read_grid_text(pa.model_text(model, "arm.pam_force"))
    _, _, volume = pam_mod.read_grid_text(pa.model_text(model, "arm.pam_volume"))
    gauge = p[:, None] - units.P_ATM_PA if hasattr(units, "P_ATM_PA") else p[:, None] - 101325.0
    e = eps[None, :]
    f = np.maximum(0.0, area * gauge * (3 * (1 - e) ** 2 / math.tan(theta0) ** 2 - 1 / math.sin(theta0) ** 2))
    v = l0 * (1 - e) * area * (1 - (1 - e) ** 2 * math.cos(theta0) ** 2) / math.sin(theta0) ** 2
    np.testing.assert_allclose(force, f, rtol=5e-6, atol=1e-9)
    np.testing.assert_allclose(volume, np.broadcast_to(v, volume.shape), rtol=5e-6)
