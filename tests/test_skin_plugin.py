"""The native skin forces (pammorph.skin) against the numpy operator they replace."""

import mujoco
import numpy as np
import pytest
import scipy.sparse as sp
from scipy.sparse.linalg import spsolve as sp_solve

import pammorph_mj  # noqa: F401 - registers the plugins
from pammorph_mj.models import skin_operator as so
from pammorph_mj.models import skin_sample as sm
from pammorph_mj.physics import plate as skin_plate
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


def test_membrane_strip_sag_and_end_pull_match_the_closed_form():
    # a tensioned strip (span L, tension N per width) under a uniform pressure p: sag
    # delta = p L^2 / (8 N), the surface longer than the span by 8 delta^2 / (3 L); the operator's
    # in-plane reaction (pitch_energy_derivative) on the tension term is the FMC stretch it
    # needs, (dN/dp) x width x excess (a pull), less the geometric N x width x excess / L
    ny, nx, hx, span, n_cells = 201, 3, 0.01, 0.1, 1
    tension = so.TensionLaw(0.0, 1135.8)       # the cell FMC's law (N/m), at 60 % strain
    rest = span / 1.6
    n = tension.at(span / rest - 1.0)
    free = np.arange(nx, (ny - 1) * nx)
    k = skin_plate.membrane_stiffness_y(nx, ny, hx, span / (ny - 1), 1.0).tocsr()[free][:, free]
    width = hx * (nx - 1)
    tx = np.full(nx, hx)
    tx[[0, -1]] *= 0.5
    p = 9580.0
    load = np.tile(tx * span / (ny - 1), ny - 2) * p
    w = sp_solve(n * k, load)
    delta = w.reshape(ny - 2, nx)[(ny - 2) // 2, 0]
    assert delta == pytest.approx(p * span ** 2 / (8 * n), rel=1e-4)
    term = so.OperatorTerm(-1.0, True, sp.csr_matrix(k))
    excess = 8 * delta ** 2 / (3 * span)
    c = so.stretch_constant(tension, width, n_cells, rest)
    _, energy, de_dp = so.nonlinear_membrane([term], w, span, span, rest, tension, c)
    # Q = N-free membrane energy = w x excess; the FMC tension of the stretched length
    assert energy == pytest.approx(n * width * excess + 0.5 * tension.k_n_per_m / rest * width * excess ** 2, rel=1e-3)
    expected = (tension.k_n_per_m / rest - (n + tension.k_n_per_m * excess / rest) / span) * width * excess
    assert de_dp > 0   # the energy grows with the span: the cap is pulled in
    assert de_dp == pytest.approx(expected, rel=1e-3)
    # and by a finite difference of the same energy (the derivative the plugin applies)
    e_at = lambda pm: so.nonlinear_membrane([term], w, pm, span, rest, tension, c)[1]
    h = 1e-7
    assert de_dp == pytest.approx((e_at(span + h) - e_at(span - h)) / (2 * h), rel=1e-6)
    # the z-force is the energy's gradient too
    f, _, _ = so.nonlinear_membrane([term], w, span, span, rest, tension, c)
    dw = np.zeros_like(w)
    dw[len(w) // 2] = 1e-9
    fd = -(so.nonlinear_membrane([term], w + dw, span, span, rest, tension, c)[1]
           - so.nonlinear_membrane([term], w - dw, span, span, rest, tension, c)[1]) / 2e-9
    assert f[len(w) // 2] == pytest.approx(fd, rel=1e-5)


def test_plugin_pitch_reaction_equals_the_numpy_energy_derivative():
    # the cell's fd skin with a random out-of-plane state and no pressure: qfrc of the plugin
    # = -K(p) u on the skin joints + J_cap^T (0, -dE/dp / n, 0) on the cap rib
    from pammorph_mj.models import cell
    from pammorph_mj.sim import cell as cell_sim

    prm = cell.load_params()
    sim = cell_sim.CellSimulation(prm, skin="fd")
    m, d, info = sim.model, sim.data, sim.skin_info
    lay0 = info.layout
    jid = [mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, j) for j in info.joints]
    qadr, dadr = m.jnt_qposadr[jid], m.jnt_dofadr[jid]
    rng = np.random.default_rng(5)
    d.qpos[qadr] = m.qpos0[qadr] + rng.normal(0.0, 2e-4, len(jid))
    mujoco.mj_forward(m, d)
    n_cells = lay0.n_ribs - 1
    first, last = (mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, f"rib_{k}") for k in (0, n_cells))
    pitch = abs(d.xpos[last, 1] - d.xpos[first, 1]) / n_cells
    terms = so.operator_terms(lay0)
    if prm.skin_full.stiff_modes in ("implicit_diagonal", "quasi_static"):
        terms = terms + [so.OperatorTerm(0.0, False, sp.csr_matrix(-sp.diags(np.array(info.implicit_stiffness))))]
    tension = so.tension_law(lay0.skin)
    u = d.qpos[qadr] - m.qpos0[qadr]
    c = so.stretch_constant(tension, lay0.skin.width_m, n_cells, lay0.skin.rest_pitch_m)
    f, _, de_dp = so.nonlinear_membrane(terms, u, pitch, lay0.pitch, lay0.skin.rest_pitch_m, tension, c)
    ref = np.zeros(m.nv)
    ref[dadr] = f
    jacp = np.zeros((3, m.nv))
    mujoco.mj_jacBody(m, d, jacp, None, last)
    ref += jacp[1] * (-de_dp / n_cells)
    plugin = d.qfrc_passive - d.qfrc_spring - d.qfrc_damper
    assert abs(de_dp) > 0
    assert np.max(np.abs(plugin - ref)) <= 1e-9 * np.max(np.abs(ref))


def test_rib_tops_shorten_the_fmc_span_only():
    # b = 0 is the sample's static solve; b = 1.5 mm leaves the rib deflection (stringers, pitch)
    # and cuts the FMC's relative sag; membrane-dominated (100 %) by ~((p - b) / p)^2, plate-
    # dominated (0 %) by more (between ^2 and ^4)
    data = sm.load_model_data()
    for strain, lo_pow, hi_pow in ((0.0, 2.0, 4.0), (1.0, 0.5, 2.5)):
        lay = sm.layout(load_skin("skin1"), strain, data.mesh, True)
        w0, r0, _ = sm.static_deflection(lay, 9580.0, data.fixture.stringer_ends)
        wb, rb = so.rib_top_static_deflection(lay, 9580.0, 0.0)
        assert np.allclose(wb, w0, rtol=0, atol=1e-12) and np.allclose(rb, r0, rtol=0, atol=1e-12)
        w1, r1 = so.rib_top_static_deflection(lay, 9580.0)
        rib0, rel0 = sm.measures(lay, w0, r0)
        rib1, rel1 = sm.measures(lay, w1, r1)
        assert rib1 == pytest.approx(rib0, rel=1e-3)
        r = (lay.pitch - lay.skin.honeycomb.rib_thickness_m) / lay.pitch
        assert r ** hi_pow <= rel1 / rel0 <= r ** lo_pow
