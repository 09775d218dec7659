"""The cell's reduced converged skin (pammorph_mj.models.skin_rom, native/src/skinrom.c): the
native solve against its numpy twin, the reduction against the full FE model at pitches and
pressures outside its snapshots, and the skin="fe" cell in Batch and rollout bit for bit."""

import dataclasses

import mujoco
import mujoco.batch
import numpy as np
import pytest

from pammorph_mj.models import cell as cell_model
from pammorph_mj.models import cell_skin, skin_fe, skin_rom
from pammorph_mj.sim import cell as cell_sim
from pammorph_mj.sim import loop
from bit_identity import FULL, check_rollout_equals_serial, state as _state



@pytest.fixture(scope="module")
def rom():
    return skin_rom.cached_rom(cell_skin.cell_layout(cell_model.load_params(), 0.0))


def _tendon_model(rom, span_m, pressure_pa):
    """A cap on a slide pulling the skin tendon between two sites, with the plugin."""
    xml = """<mujoco><option timestep="0.0005"/><worldbody><site name="s0"/>
    <body name="cap"><joint name="cap" type="slide" axis="0 1 0"/><geom size="0.01" mass="0.1"/><site name="s1"/></body>
    </worldbody><tendon><spatial name="skin"><site site="s0"/><site site="s1"/></spatial></tendon></mujoco>"""
    spec = mujoco.MjSpec.from_string(xml)
    spec.body("cap").pos = [0.0, span_m, 0.0]
    skin_rom.add_plugin(spec, rom, "skin", pressure_pa)
    m = spec.compile()
    return m, mujoco.MjData(m), skin_rom.RomForces(m, rom)


@pytest.mark.parametrize("strain", [-0.08, 0.0, 0.31, 0.77, 1.0, 1.12])
def test_native_solve_equals_numpy_twin(rom, strain):
    # inside and outside the pitch nodes, uniform and chordwise fields, from rest and warm
    span = rom.n_cells * rom.rest_pitch_m * (1.0 + strain)
    m, d, f = _tendon_model(rom, span, 0.0)
    rng = np.random.default_rng(3)
    for modes in ([9580.0, 0.0, 0.0], [4000.0, 2500.0, -1200.0], [19000.0, -3000.0, 800.0]):
        a0 = rng.normal(0.0, 0.05, rom.rank)
        f.set_pressure(d, np.array(modes))
        f.set_a(d, a0)
        mujoco.mj_step(m, d)     # compute at the start's span, advance stores the solve
        ref = skin_rom.solve(rom, span / rom.n_cells, modes, a0)
        diag = f.diagnostics(d)
        assert diag["failed"] == 0 and ref.converged
        np.testing.assert_allclose(f.a(d), ref.a, rtol=0, atol=1e-9 * np.max(np.abs(ref.a)))
        assert abs(float(diag["end_pull_n"]) - ref.end_pull_n) <= 1e-9 * abs(ref.end_pull_n)
        d.qpos[:] = 0.0
        d.qvel[:] = 0.0


def _fe_reference(strain, modes):
    """The full FE model (the ROM's mesh) at ``strain`` under the chordwise modes: (centre rib,
    FMC relative sag, end pull change)."""
    params = cell_model.load_params()
    rp = skin_rom.load_rom_params()
    lay = cell_skin.cell_layout(params, strain)

    def op_at(p):
        op = skin_fe.assemble(lay, subdivision=rp.subdivision, pitch_m=p)
        return dataclasses.replace(op, f_unit=skin_rom.mode_loads(op, rp.pressure_modes) @ np.asarray(modes))

    pull, sol = skin_fe.end_pull(op_at, lambda p: skin_fe.tensions(lay.skin, p), lay.pitch, lay.n_ribs - 1, 1.0)
    rib, rel = skin_fe.measures(op_at(lay.pitch), sol.u)
    return rib, rel, pull, lay.pitch


#: strains and loads outside the snapshot set (snapshots at 12 strains over -0.05..1.05, the
#: loads there at N .. N + cQ(20 kPa) tension, one mode at a time)
CASES = [(0.13, [9580.0, 0.0, 0.0]), (0.13, [7664.0, 8622.0, -3832.0]), (0.47, [17000.0, 0.0, 0.0]),
         (0.47, [5000.0, -2000.0, 1000.0]), (0.88, [9580.0, 0.0, 0.0]), (0.88, [3000.0, 0.0, 0.0])]


@pytest.mark.parametrize("strain,modes", CASES)
def test_reduction_against_full_fe_model(rom, strain, modes):
    rib, rel, pull, pitch = _fe_reference(strain, modes)
    st = skin_rom.solve(rom, pitch, modes)
    r_rib, r_rel = skin_rom.measures(rom, st.a)
    assert st.converged
    assert abs(r_rib - rib) <= 1e-3 * abs(rib), (r_rib, rib)
    assert abs(r_rel - rel) <= 1e-3 * abs(rel), (r_rel, rel)
    assert abs(st.end_pull_n - pull) <= 2e-3 * abs(pull), (st.end_pull_n, pull)


def test_end_pull_is_the_derivative_of_the_reduced_potential(rom):
    # the envelope theorem on the reduction: d Pi*(L) / dL by a central difference of the solved
    # potential equals the end pull at fixed a
    modes = np.array([9580.0, 1000.0, -500.0])

    def pi_star(pitch):
        st = skin_rom.solve(rom, pitch, modes)
        a_m, g_m, b_m, n_t = rom.split(rom.at(pitch)[0])
        q = 0.5 * st.a @ g_m @ st.a
        return 0.5 * st.a @ a_m @ st.a + n_t * q + 0.5 * rom.stretch_c * q * q - modes @ (b_m.T @ st.a)

    p = 1.4 * rom.rest_pitch_m
    h = 1e-6 * p
    fd = (pi_star(p + h) - pi_star(p - h)) / (2 * h) / rom.n_cells
    assert abs(fd - skin_rom.solve(rom, p, modes).end_pull_n) <= 1e-5 * abs(fd)


INTEGRATORS = (("DISCRETE", None), ("IMPLICIT", None), ("IMPLICITFAST", None), ("EULER", 2e-5), ("RK4", 2e-5))


@pytest.mark.parametrize("integrator,dt_s", INTEGRATORS)
def test_fe_skin_cell_batch_and_rollout_equal_serial_under_noisy_inputs(integrator, dt_s):
    # noisy valve (0-10 V) and noisy skin pressure modes (0-19 kPa uniform, +-5 kPa chordwise)
    # every step: serial loop, Batch (two threads) and rollout agree bit for bit, no warning
    sim = cell_sim.CellSimulation(cell_model.load_params(), skin="fe", skin_pressure_pa=9580.0, physics_dt_s=dt_s)
    sim.model.opt.integrator = getattr(mujoco.mjtIntegrator, "mjINT_" + integrator)
    sim.reset()
    m, skin, valve = sim.model, sim.skin_rom, sim.line.supply_actuator
    nstep, nsim = 40, 2
    rng = np.random.default_rng(7)
    volts = rng.uniform(0.0, 10.0, (nsim, nstep))
    press = np.concatenate([rng.uniform(0.0, 19160.0, (nsim, nstep, 1)), rng.uniform(-5e3, 5e3, (nsim, nstep, 2))], -1)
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
        assert all(w.number == 0 for w in d.warning), (integrator, [w.number for w in d.warning])
        assert skin.diagnostics(d)["failed"] == 0
    b = mujoco.batch.Batch(m, nsim, nthread=2)
    b.reset(keyframe=sim.home_key)
    view = loop.BatchView(b, ("ctrl", "plugin_state"))
    view.plugin_state[:] = sim.data.plugin_state
    view.ctrl[:, valve] = sim.data.ctrl[valve]
    batched = np.empty_like(serial)
    for k in range(nstep):
        view.ctrl[:, valve] = volts[:, k]
        view.plugin_state[:, skin.slice] = press[:, k]
        b.step()
        for i in range(nsim):
            batched[i, k] = _state(m, b.get_data(i))
    np.testing.assert_array_equal(batched, serial)
    # rollout: the valve noise as control, each simulation's pressure (its last) in its initial state
    check_rollout_equals_serial(m, sim.data.ctrl, skin, init, volts, press, valve)


def test_fe_skin_cell_load_extends_the_held_cell_by_the_end_pull(rom):
    # the held cell at 620 kPa: loaded minus unloaded strain against the FE model's end pull
    # change over the in-plane law's stiffness (the PAMs' force barely changes over the shift)
    params = cell_model.load_params()
    held = {}
    for q in (0.0, 9580.0):
        sim = cell_sim.CellSimulation(params, skin="fe", skin_pressure_pa=q)
        held[q] = sim.hold_at_supply(sim.supply_pa)
    e0, e1 = held[0.0]["strain"], held[9580.0]["strain"]
    law = cell_model.skin_law(params)
    pull = skin_rom.solve(rom, rom.rest_pitch_m * (1.0 + e1), 9580.0).end_pull_n
    assert pull < 0.0 and e1 > e0
    # the shift is at most the pull over the skin law's stiffness (the PAMs' force falls as
    # the cell extends, which shortens it)
    assert 0.0 < (e1 - e0) * law.active_length_m <= -pull / law.stiffness_n_m * 1.05


def test_fe_skin_scene_and_drawing_follow_the_state(rom):
    # the rerun scene's FMC (numpy twin) and the plugin's drawing show the same deflection field
    sim = cell_sim.CellSimulation(cell_model.load_params(), skin="fe", skin_pressure_pa=9580.0)
    sim.data.ctrl[sim.line.supply_actuator] = 9.6
    mujoco.mj_step(sim.model, sim.data, nstep=200)
    frame = cell_sim.scene_frame(sim)
    verts, tris = frame.meshes["skin/fmc"]
    assert tris.max() < len(verts) and len(frame.lines["skin/ribs"]) == rom.n_ribs
    d = sim.skin_deflections()
    z_ribs = np.array([line[0][2] for line in frame.lines["skin/ribs"]])
    kc = (rom.n_ribs - 1) // 2
    assert abs((z_ribs[0] - z_ribs[kc]) - d["rib_deflection_m"]) < 1e-12
    scn = mujoco.MjvScene(sim.model, maxgeom=20000)
    mujoco.mjv_updateScene(sim.model, sim.data, mujoco.MjvOption(), mujoco.MjvPerturb(), mujoco.MjvCamera(),
                           mujoco.mjtCatBit.mjCAT_ALL, scn)
    lines = [scn.geoms[i] for i in range(scn.ngeom) if scn.geoms[i].type == mujoco.mjtGeom.mjGEOM_LINE]
    assert len(lines) > 100         # the FMC grid
    assert all(w.number == 0 for w in sim.data.warning)


def test_fe_skin_cell_model_is_self_contained(rom):
    # the reduction's tables are model text: the saved XML reloads, and its plugin solves as the
    # numpy twin of the tables built here (MuJoCo's XML rounds other numbers, not the text)
    spec = cell_model.cell_spec(cell_model.load_params(), skin="fe", skin_pressure_pa=9580.0)
    m = mujoco.MjModel.from_xml_string(spec.to_xml())
    d = mujoco.MjData(m)
    mujoco.mj_resetDataKeyframe(m, d, 0)
    f = skin_rom.RomForces(m, rom)
    mujoco.mj_forward(m, d)
    pitch = float(d.ten_length[mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_TENDON, cell_model.SKIN_TENDON)]) / rom.n_cells
    mujoco.mj_step(m, d)
    ref = skin_rom.solve(rom, pitch, 9580.0)
    np.testing.assert_allclose(f.a(d), ref.a, rtol=0, atol=1e-9 * np.max(np.abs(ref.a)))


def test_fe_skin_pressure_input_checks(rom):
    sim = cell_sim.CellSimulation(cell_model.load_params(), skin="fe")
    with pytest.raises(cell_sim.ParameterError, match="chordwise mode amplitudes"):
        sim.set_skin_pressure(np.ones(5))
    # a callable field: its Legendre projection (a quadratic field is represented exactly)
    half = 0.5 * (rom.xs[-1] - rom.xs[0])
    sim.set_skin_pressure(lambda x: 9580.0 * (1.0 + 0.5 * (x / half) + 0.3 * (x / half) ** 2))
    np.testing.assert_allclose(sim.skin_rom.pressure(sim.data), [9580.0 * 1.1, 9580.0 * 0.5, 9580.0 * 0.2], rtol=1e-12)


@pytest.mark.parametrize("dn_over_n_per_l", [0.0, 10.0])
def test_plugin_end_pull_on_a_strip_is_the_membrane_formula(dn_over_n_per_l):
    # one membrane cell of span L between held grips (tiny bending), reduced and stepped in
    # MuJoCo: the plugin's loaded-minus-unloaded end pull is (8/3) (delta / L)^2 (L N' - 3 N) per
    # width (the full FE model's test, tests/test_skin_fe.py, through the reduction)
    L, width, n, q = 0.01, 0.02, 100.0, 5000.0
    d_iso = np.array([[1.0, 0.3, 0.0], [0.3, 1.0, 0.0], [0.0, 0.0, 0.35]])
    d = d_iso * (1e-3 * L) ** 2 * n
    mesh = skin_fe.FEMeshParams(2, 32, 2, 100.0, 1, (1, 2, 4, 8))
    dn = dn_over_n_per_l * n / L

    def operator_at(p):
        return (skin_fe.assemble_plate(width, 2, p, 0.0, d, 0.0, 0.0, mesh, 1),
                skin_fe.Tensions(n + dn * (p - L), 0.0, 0.0))

    rp = dataclasses.replace(skin_rom.load_rom_params(), pressure_modes=1, snapshot_strains=6, tension_levels=1,
                             pitch_nodes=12, pressure_max_pa=q)
    rom = skin_rom.build_from(operator_at, L / 1.5, rp)       # L at strain 0.5
    m, dat, f = _tendon_model(rom, L, q)
    mujoco.mj_step(m, dat)
    st = f.diagnostics(dat)
    delta = float(rom.node_w[rom.mid_row[0], len(rom.xs) // 2] @ f.a(dat))
    assert delta == pytest.approx(q * L ** 2 / (8 * n), rel=0.01)
    formula = width * 8 / 3 * (delta / L) ** 2 * (L * dn - 3 * n)
    assert float(st["end_pull_n"]) == pytest.approx(formula, rel=0.01)
