"""The native skin forces (pammorph.skin) against the numpy operator they replace."""

import mujoco
import numpy as np
import pytest

import pammorph_mj  # noqa: F401 - registers the plugins
from pammorph_mj.models import skin_operator as so
from pammorph_mj.models import skin_sample as sm
from pammorph_mj.physics.skin import load_skin
from pammorph_mj.sim import skin_sample as skin_sim

MESH = sm.MeshParams(5, 3)


@pytest.mark.parametrize("name", ["skin1", "skin2", "cell_skin"])
def test_pitch_scaled_terms_equal_the_numpy_operator_at_other_strains(name):
    # the terms are built at 25 %; their pitch / tension scaling must give the operator that
    # out_of_plane_operators assembles from scratch at 0 % and 100 % (exact splitting: rounding)
    skin = load_skin(name)
    lay = sm.layout(skin, 0.25, MESH)
    terms = so.operator_terms(lay)
    law = so.tension_law(skin)
    for strain in (0.0, 1.0):
        lay2 = sm.layout(skin, strain, MESH)
        ref = sm.out_of_plane_operators(lay2).k_passive
        k = so.evaluate_terms(terms, lay2.pitch / lay.pitch, law.at(strain))
        assert abs(k - ref).max() <= 1e-12 * abs(ref).max()


@pytest.mark.parametrize("name", ["skin1", "skin2"])
def test_plugin_forces_equal_numpy_operator_and_follower_pressure(name):
    # random deformed state and a random per-triangle pressure field: the plugin's generalised
    # force (qfrc_passive minus MuJoCo's own tendon springs) equals -K u + J^T f_pressure
    lay = sm.layout(load_skin(name), 0.66, MESH)
    sim = skin_sim.SkinSim.create(lay)
    rng = np.random.default_rng(3)
    d = sim.data
    d.qpos[sim.q_index] = rng.normal(0.0, 2e-3, len(sim.q_index))
    sim.pressure_pa = rng.uniform(0.0, 1e4, sim.forces.ntriangle)
    mujoco.mj_forward(sim.model, d)
    ref = sim.reference_forces()
    plugin = d.qfrc_passive - d.qfrc_spring - d.qfrc_damper
    assert np.max(np.abs(plugin - ref)) <= 1e-9 * np.max(np.abs(ref))
    # the pressure part alone (u = 0 keeps only the follower load): also to 1e-9
    d.qpos[:] = 0.0
    d.qpos[sim.q_index[0]] = 1e-3   # a tilted triangle: y and x components too
    mujoco.mj_forward(sim.model, d)
    ref = sim.reference_forces()
    plugin = d.qfrc_passive - d.qfrc_spring - d.qfrc_damper
    assert np.max(np.abs(plugin - ref)) <= 1e-9 * np.max(np.abs(ref))


def test_pressure_input_is_state_reset_and_per_vertex():
    lay = sm.layout(load_skin("skin1"), 0.25, sm.MeshParams(3, 1))
    sim = skin_sim.SkinSim.create(lay)
    m, d = sim.model, sim.data
    field = np.linspace(100.0, 900.0, sim.forces.ntriangle)
    sim.forces.set_pressure(d, field)
    spec = mujoco.mjtState.mjSTATE_FULLPHYSICS
    state = np.empty(mujoco.mj_stateSize(m, spec))
    mujoco.mj_getState(m, d, state, spec)
    sim.pressure_pa = 0.0
    mujoco.mj_setState(m, d, state, spec)
    np.testing.assert_array_equal(sim.forces.pressure(d), field)   # mj_setState restores the field
    mujoco.mj_resetData(m, d)
    assert np.all(sim.forces.pressure(d) == 0.0)                    # reset: the `pressure` attribute
    nv = int(m.nflexvert)
    pv = np.arange(nv, dtype=float)
    sim.forces.set_pressure(d, pv)
    np.testing.assert_allclose(sim.forces.pressure(d), pv[sim.forces.triangles].mean(axis=1))
    with pytest.raises(Exception, match="pressure_pa has 7 values"):
        sim.forces.set_pressure(d, np.ones(7))


def test_flat_skin_uniform_pressure_matches_reference():
    # the flat, unloaded-geometry case the static solve uses: only z forces, same values
    lay = sm.layout(load_skin("skin1"), 0.0, sm.MeshParams(3, 1))
    sim = skin_sim.SkinSim.create(lay)
    sim.pressure_pa = 1000.0
    mujoco.mj_forward(sim.model, sim.data)
    ref = sim.reference_forces()
    plugin = sim.data.qfrc_passive - sim.data.qfrc_spring - sim.data.qfrc_damper
    np.testing.assert_allclose(plugin, ref, rtol=0, atol=1e-12)
    # and the vertex z dofs carry -p x their tributary area (interior vertex: hx hy)
    j = sim.model.joint("v_1_1_z")
    assert plugin[j.dofadr[0]] == pytest.approx(-1000.0 * lay.hx * lay.hy, rel=1e-12)


def test_bad_configuration_fails_compilation_naming_the_field():
    spec = mujoco.MjSpec()
    b = spec.worldbody.add_body(name="b")
    b.add_joint(name="j", type=mujoco.mjtJoint.mjJNT_SLIDE)
    b.add_geom(size=[0.01, 0, 0], mass=1.0)
    so.add_skin_forces(spec, flex="nope", ntriangle=2)
    with pytest.raises(ValueError, match="flex: no flex named 'nope'"):
        spec.compile()
