"""Each plugin model is built with its plugins from the start and compiled once.

The builders (``spta.spta_spec``, ``cell.cell_spec``, ``xframe.build_spec``) compile nothing:
the plugin actuators replace the parts' motors in the uncompiled spec, and the ``home``
keyframe's line state is computed without a model (the SPTA: the PAM tendon is L0 - x; the
cell: qpos0, where the line's state is zero by the plugin's definition). The fd skin's mass
scaling takes the skin dofs' joint-space inertia from the bodies it builds
(``skin_sample.out_of_plane_joint_masses``), not from a compiled model.
"""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from pammorph_mj.models import cell, pam_actuator, spta, xframe
from pammorph_mj.sim.cell import CellSimulation
from pammorph_mj.sim.coupling import SptaSimulation


@pytest.fixture
def compiles(monkeypatch):
    """The list of specs compiled while the test runs (MjSpec.compile counted)."""
    seen = []
    original = mujoco.MjSpec.compile

    def counting(self, *args, **kwargs):
        seen.append(self)
        return original(self, *args, **kwargs)

    monkeypatch.setattr(mujoco.MjSpec, "compile", counting)
    return seen


def _home_line_state(model: mujoco.MjModel) -> tuple[np.ndarray, np.ndarray]:
    """(the home keyframe's act, the line at rest at atmospheric pressure in the keyframe's
    positions as PamLine computes it from the compiled model)."""
    data = mujoco.MjData(model)
    key = model.key("home").id
    mujoco.mj_resetDataKeyframe(model, data, key)
    mujoco.mj_forward(model, data)
    line = pam_actuator.PamLine(model)
    p = line.p0_pa
    vol = sum(line.table.lookup(p, float(e))[1] for e in line.contractions(data))
    return model.key_act[key].copy(), line.state_act(p, vol)


def test_spta_compiles_once(compiles):
    model = spta.spta_spec().compile()
    assert len(compiles) == 1
    act, rest = _home_line_state(model)
    assert act[1] != 0.0                      # the plate's home is not qpos0: the state is not trivial
    np.testing.assert_allclose(act, rest, rtol=0.0, atol=1e-18)   # kg / Pa: the same rest state


def test_spta_simulation_compiles_once(compiles):
    sim = SptaSimulation()
    assert len(compiles) == 1
    assert sim.spta.model is sim.model


def test_reduced_cell_compiles_once(compiles):
    model = cell.cell_spec(skin="reduced").compile()
    assert len(compiles) == 1
    act, rest = _home_line_state(model)
    np.testing.assert_allclose(act, rest, rtol=0.0, atol=1e-18)
    assert model.nu == 2 and model.key_ctrl[0, 0] == pytest.approx(4.8)
    CellSimulation(skin="reduced")
    assert len(compiles) == 2


@pytest.mark.parametrize("skin", ["fd", "fe"])
def test_skinned_cell_compiles_once(compiles, skin):
    spec = cell.cell_spec(skin=skin)
    assert not compiles
    model = spec.compile()
    assert len(compiles) == 1
    act, rest = _home_line_state(model)
    np.testing.assert_allclose(act, rest, rtol=0.0, atol=1e-18)
    CellSimulation(skin=skin)
    assert len(compiles) == 2


def test_xframe_compiles_once(compiles):
    xframe.build_spec(xframe.load_params()).compile()
    assert len(compiles) == 1
    xframe.XFrame(xframe.load_params())
    assert len(compiles) == 2


def test_skin_sample_compiles_once(compiles):
    """The skin sample's stable step and armature come from the bodies it builds (no compile);
    SkinSim compiles its spec once, and the model file's render compiles each builder once."""
    from pammorph_mj import model_files
    from pammorph_mj.models import skin_sample
    from pammorph_mj.physics.skin import load_skin
    from pammorph_mj.sim.skin_sample import SkinSim, sample_spec
    lay = skin_sample.layout(load_skin("skin1"), 0.5, skin_sample.MeshParams())
    spec = sample_spec(lay)[0]
    assert not compiles
    sim = SkinSim.create(lay)
    assert len(compiles) == 1 and sim.model.opt.timestep == spec.option.timestep
    compiles.clear()
    model_files.render(("skin", "cell"))
    assert len(compiles) == 2
