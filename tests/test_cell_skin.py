"""The cell with its finite-difference (fd) skin (skin sample model on the cell's ribs) against the reduced cell
and the skin sample's static solution."""

from pathlib import Path

import numpy as np
import pytest

import pammorph_mj  # noqa: F401
from pammorph_mj.core import units
from pammorph_mj.core.errors import ParameterError
from pammorph_mj.models import cell, cell_skin, skin_sample as ss
from pammorph_mj.sim import cell as cell_sim

P_KPA = 300.0


def _frictionless(prm):
    import dataclasses
    return dataclasses.replace(prm, xframe=dataclasses.replace(
        prm.xframe, pam=dataclasses.replace(prm.xframe.pam, braid_frictionloss_n=0.0)))


@pytest.fixture(scope="module")
def held():
    # without the PAMs' braid friction, which would stop each hold anywhere inside its band (the
    # skin's statics are compared here; tests/test_braid_friction.py checks the friction)
    prm = _frictionless(cell.load_params())
    out = {}
    for key, skin, p in (("reduced", "reduced", 0.0), ("fd", "fd", 0.0), ("loaded", "fd", 9580.0)):
        sim = cell_sim.CellSimulation(prm, skin=skin, skin_pressure_pa=p)
        out[key] = (sim, sim.hold_at_supply(units.kpa_gauge_to_pa(P_KPA)))
    return prm, out


def test_full_and_reduced_cells_agree_unloaded(held):
    # the n cell tendons in series reproduce the one-tendon law exactly; unloaded the skin stays
    # flat, so the held strain must agree to the settle tolerance (1e-4 m/s over ~10 ms: < 1e-5)
    _, out = held
    assert abs(out["fd"][1]["strain"] - out["reduced"][1]["strain"]) < 1e-5
    assert abs(out["fd"][1]["rib_deflection_m"]) < 1e-6


def test_skin_reaction_pulls_by_the_fmc_stretch(held):
    # the operator's in-plane reaction at the loaded state: the membrane (tension) term pulls the
    # cap in (dE/dp > 0), by the FMC's stiffness times its arc-length excess less N w excess / p
    from pammorph_mj.models import skin_operator as so
    import mujoco

    prm, out = held
    sim = out["loaded"][0]
    m, d, info = sim.model, sim.data, sim.skin_info
    lay0 = info.layout
    qadr = [m.jnt_qposadr[mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, j)] for j in info.joints]
    u = d.qpos[qadr] - m.qpos0[qadr]
    pitch = cell_skin.cell_layout(prm, out["loaded"][1]["strain"]).pitch
    tension = so.tension_law(lay0.skin)
    membrane = [t for t in so.operator_terms(lay0) if t.tension]
    c = so.stretch_constant(tension, lay0.skin.width_m, lay0.n_ribs - 1, lay0.skin.rest_pitch_m)
    n = tension.at(pitch / lay0.skin.rest_pitch_m - 1.0)
    _, energy, de_dp = so.nonlinear_membrane(membrane, u, pitch, lay0.pitch, lay0.skin.rest_pitch_m, tension, c)
    q = energy / (n + 0.5 * c * (energy / n))     # E = N Q + c Q^2 / 2, c Q << N here
    excess = q / lay0.skin.width_m                 # Q = w (arc length excess), summed over cells
    k_fmc = tension.k_n_per_m / lay0.skin.rest_pitch_m * lay0.skin.width_m
    assert de_dp > 0
    assert de_dp == pytest.approx((k_fmc - (n + c * q) * lay0.skin.width_m / pitch) * excess, rel=1e-4)
    # one row between ribs: the excess of a cell sagging by delta is (delta / hy)^2 hy = 2 delta^2 / p
    # (the parabola's 8 delta^2 / (3 p) on a fine mesh, tests/test_skin_plugin.py: 25 % more)
    assert excess == pytest.approx(2 * out["loaded"][1]["fmc_rel_deflection_m"] ** 2 / pitch * (lay0.n_ribs - 1), rel=0.05)


def test_loaded_skin_sags_without_warnings(held):
    _, out = held
    assert out["loaded"][1]["rib_deflection_m"] > 1e-4
    assert all(v == 0 for v in out["loaded"][0].warnings().values())


def test_loaded_minus_unloaded_strain_is_the_static_prediction(held):
    # the load changes the skin's end pull by (8/3)(delta/L)^2 (L N' - 3N) per cell (a membrane;
    # the stringers' geometric push and the plate add to it): negative at this strain, so the
    # loaded cell extends more. The prediction: the static cell budget with the converged static
    # model's end-pull change (skin_fe, no rib tops as this cell's skin), +1.80e-3 strain; the
    # cell's one row of vertices between ribs is not mesh-converged (FMC relative sag +25 %),
    # measured +1.63e-3 (-9.5 %)

    prm, out = held
    measured = out["loaded"][1]["strain"] - out["fd"][1]["strain"]
    pa = units.kpa_gauge_to_pa(P_KPA)
    predicted = (cell.cell_loaded_strain(prm, cell.pam_table(), pa, 9580.0, subdivision=2, rib_top_m=0.0)
                 - cell.quasi_static_strain(prm, cell.pam_table(), pa))
    assert predicted > 0 and measured > 0
    assert measured == pytest.approx(predicted, rel=0.15)


def test_cell_skin_equals_skin_sample_static_solution(held):
    # the same model at the held strain and load, solved statically by the skin sample's code;
    # the sample's static solve has no gravity, so neither has this cell (gravity on the ribs and
    # the FMC adds 0.4 % to the cell's rib deflection: 1.20 % above the solve with it, mjcf/cell/README.md)
    prm, out = held
    sim = cell_sim.CellSimulation(prm, skin="fd", skin_pressure_pa=9580.0)
    sim.model.opt.gravity[:] = 0.0
    r = sim.hold_at_supply(units.kpa_gauge_to_pa(P_KPA))
    lay = cell_skin.cell_layout(prm, r["strain"])
    w, ribs, _ = ss.static_deflection(lay, 9580.0)
    rib, rel = ss.measures(lay, w, ribs)
    assert r["fmc_rel_deflection_m"] == pytest.approx(rel, rel=0.01)    # measured -0.22 %
    assert r["rib_deflection_m"] == pytest.approx(rib, rel=0.01)        # measured +0.81 %
    # with gravity: the rib deflection above the solve by 1.2 %
    assert out["loaded"][1]["rib_deflection_m"] / rib - 1 == pytest.approx(0.012, abs=0.002)


def test_reduced_skin_refuses_a_pressure():
    with pytest.raises(ParameterError, match="skin_pressure_pa"):
        cell.build_spec(cell.load_params(), skin="reduced", skin_pressure_pa=100.0)
    with pytest.raises(ParameterError, match="skin="):
        cell.build_spec(cell.load_params(), skin="half")


def test_skin_step_is_stable_at_the_cell_step():
    # the linear stability criterion of the split (K <= 4 M / h^2 + 2 D) with the built armature
    prm = cell.load_params()
    sim = cell_sim.CellSimulation(prm, skin="fd")
    for strain in (0.0, 1.0):
        assert cell_skin.stability_ratio(sim.model, sim.skin_info, prm, strain) <= prm.skin_full.courant ** 2 * 1.01


def test_fd_skin_scene_frame_carries_the_deformed_flex(held):
    # the scene's FMC mesh is the flex itself: its z deflection at the centre-rib's mid-cell
    # column equals the channel's, ribs and stringers follow the rib bodies
    _, out = held
    sim = out["loaded"][0]
    frame = cell_sim.scene_frame(sim)
    verts, tris = frame.meshes["skin/fmc"]
    assert verts.shape == (sim.model.nflexvert, 3) and tris.shape[1] == 3
    lay = sim.skin_info.layout
    z0 = float(sim.params.skin_full.z_m)
    kc = (lay.n_ribs - 1) // 2
    rib_z = z0 - frame.lines["skin/ribs"][kc][0][2]
    assert rib_z == pytest.approx(out["loaded"][1]["rib_deflection_m"], rel=1e-9)
    assert np.max(z0 - verts[:, 2]) > out["loaded"][1]["rib_deflection_m"]
    assert len(frame.lines["skin/stringers"]) == lay.skin.stringer_count
    assert len(frame.lines["skin/ribs"]) == lay.n_ribs and "pams" in frame.lines


def _square_wave_cycle(prm, duration_s=1.0, every=20):
    sim = cell_sim.CellSimulation(prm, skin="fd", skin_pressure_pa=9580.0)
    sim.reset()
    return sim, sim.run(duration_s, lambda t: 4.8 - 4.8 * np.sign(np.sin(2 * np.pi * t)), record_every=every)


def test_quasi_static_projection_reaches_the_settled_equilibrium(held):
    # the projection's equilibrium is the one the dynamic (mass-scaled) skin settles to: the
    # held loaded cell (quasi-static) against the same hold with stiff_modes = implicit_diagonal
    prm, _ = held
    dyn = cell_sim.CellSimulation(prm.replace(skin_full={"stiff_modes": "implicit_diagonal"}), skin="fd",
                                  skin_pressure_pa=9580.0)
    r_dyn = dyn.hold_at_supply(units.kpa_gauge_to_pa(P_KPA))
    # the mass-scaled sag creeps (tau ~ 1 s) below the settle criterion's speed: 3 s more
    dyn.run(3.0, lambda t: 0.0, record_every=1000)
    qs = cell_sim.CellSimulation(prm, skin="fd", skin_pressure_pa=9580.0)
    r_qs = qs.hold_at_supply(units.kpa_gauge_to_pa(P_KPA))
    qs.run(1.0, lambda t: 0.0, record_every=1000)
    assert dyn.strain() == pytest.approx(qs.strain(), abs=1e-6)
    d, d_qs = dyn.skin_deflections(), qs.skin_deflections()
    assert d["rib_deflection_m"] == pytest.approx(d_qs["rib_deflection_m"], rel=1e-4)
    assert d["fmc_rel_deflection_m"] == pytest.approx(d_qs["fmc_rel_deflection_m"], rel=1e-4)
    assert qs.quasi_static is not None and dyn.quasi_static is None
    # the projection settles the skin at once: the quasi-static hold needs less simulated time
    assert r_qs["settle_s"] <= r_dyn["settle_s"]


def _static_rib_deflection(prm, strains, pressure_pa: float = 9580.0):
    """The skin sample's static solve of the cell's skin at each strain: the quasi-static
    reference (the physical lowest skin mode is 135 Hz, so at 1 Hz the real skin is quasi-static
    to 5e-5)."""
    out = []
    for e in strains:
        lay = cell_skin.cell_layout(prm, float(e))
        w, ribs, _ = ss.static_deflection(lay, pressure_pa)
        out.append(ss.measures(lay, w, ribs)[0])
    return np.array(out)


def test_mass_scaling_lags_where_the_quasi_static_skin_does_not():
    # the stiff-mode treatment against the other on one case (mjcf/cell/README.md): 1 Hz square
    # wave, 9.58 kPa; the centre-rib deflection against the static solve at each recorded strain
    prm = cell.load_params()
    out = {}
    for mode in ("quasi_static", "implicit_diagonal"):
        h = _square_wave_cycle(prm.replace(skin_full={"stiff_modes": mode}), 1.0, 40)[1]
        qs = _static_rib_deflection(prm, h.strain)
        out[mode] = float(np.max(np.abs(h.rib_deflection_m - qs)) / np.max(qs))
    # quasi-static: measured 1.5 % (the cell's static state lies 1.2 % above the linear solve,
    # 0.4 % of it gravity); mass-scaled ribs: 83 % (the sag creeps after each extension)
    assert out["quasi_static"] < 0.03
    assert out["implicit_diagonal"] > 0.3


def test_halving_the_time_step_and_the_tolerance_changes_little():
    # 1 Hz square wave under 9.58 kPa. The cycle's extremes of strain and of the rib/FMC
    # deflections move < 1 % when the 0.5 ms step is halved; pointwise, 0.25 vs 0.125 ms and
    # quasi_static_tol_m vs half of it stay within 1 % of each channel's range. (Pointwise,
    # 0.5 vs 0.25 ms differ by 1.35 % in strain, 0.81 % rib, 2.4 % FMC relative: a timing shift
    # on the steep edges that the reduced cell shows as well, 1.40 % in strain: not the skin.)
    prm = cell.load_params()
    dt = prm.numerics.timestep_s
    runs = {key: _square_wave_cycle(p, 1.0, every)[1] for key, p, every in (
        ("base", prm, 20),
        ("half", prm.replace(numerics={"timestep_s": dt / 2}), 40),
        ("quarter", prm.replace(numerics={"timestep_s": dt / 4}), 80),
        ("half_tol", prm.replace(skin_full={"quasi_static_tol_m": prm.skin_full.quasi_static_tol_m / 2}), 20))}
    chans = ("strain", "rib_deflection_m", "fmc_rel_deflection_m")
    for ch in chans:
        a, b = runs["base"][ch], runs["half"][ch]
        for f in (np.max, np.min):
            assert abs(f(a) - f(b)) < 0.01 * np.ptp(a), (ch, f.__name__)
    for x, y in (("half", "quarter"), ("base", "half_tol")):
        assert len(runs[x]) == len(runs[y])
        for ch in chans:
            a, b = runs[x][ch], runs[y][ch]
            assert np.max(np.abs(a - b)) < 0.01 * np.ptp(a), (x, y, ch, np.max(np.abs(a - b)) / np.ptp(a))


def test_full_skin_cell_has_no_warnings_under_noisy_valve_input():
    prm = cell.load_params()
    sim = cell_sim.CellSimulation(prm, skin="fd", skin_pressure_pa=9580.0)
    rng = np.random.default_rng(3)
    volts = rng.uniform(0.0, 10.0, 400)
    sim.reset()
    h = sim.run(0.8, lambda t: float(volts[int(t / 0.002) % len(volts)]), record_every=20)
    assert all(v == 0 for v in sim.warnings().values())
    assert np.isfinite(h.rib_deflection_m).all() and np.ptp(h.strain) > 0.01


GOLDEN_PYTHON = Path(__file__).parent / "golden" / "cell_skin_quasi_static_python.csv"


def test_native_projection_equals_the_python_projection():
    # the recorded run of the Python projection it replaced (numpy Newton on MuJoCo's residual,
    # every 0.5 ms step, 1 Hz square wave under 9.58 kPa): strain to 1e-6, deflections to 1e-4
    # relative at every recorded instant (measured: 9.4e-9, 3.8e-7)
    text = [ln for ln in GOLDEN_PYTHON.read_text().splitlines() if not ln.startswith("#")]
    ref = np.genfromtxt(text, delimiter=",", names=True)
    prm = cell.load_params()
    sim = cell_sim.CellSimulation(prm, skin="fd", skin_pressure_pa=9580.0)
    sim.reset()
    dt = prm.numerics.timestep_s
    h = sim.run(1.0, lambda t: 4.8 - 4.8 * np.sign(np.sin(2 * np.pi * t)), record_every=20, control_dt_s=dt)
    np.testing.assert_allclose(h.time_s, ref["time_s"], rtol=0, atol=1e-12)
    assert np.max(np.abs(h.strain - ref["strain"])) < 1e-6
    assert np.ptp(ref["strain"]) > 0.5 and np.min(ref["rib_deflection_m"]) > 0
    for ch in ("rib_deflection_m", "fmc_rel_deflection_m"):
        assert np.max(np.abs(h[ch] / ref[ch] - 1.0)) < 1e-4, ch


def test_viewer_shows_the_experiments_quasi_static_skin():
    # `pammorph view cell --skin-pressure-kpa 9.58`: the home keyframe carries the same projected
    # skin as the experiments' cell under 9.58 kPa, the pressure slider starts there and moves the
    # plugin's input; stepping keeps the skin at its equilibrium without warnings
    import mujoco
    from pammorph_mj import viewer
    from pammorph_mj.models import skin_operator
    m = viewer.build("cell", 9.58)
    sim = cell_sim.CellSimulation(skin="fd", skin_pressure_pa=9580.0)
    d = mujoco.MjData(m)
    mujoco.mj_resetDataKeyframe(m, d, mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_KEY, "home"))
    np.testing.assert_array_equal(d.qpos, sim.data.qpos)
    act = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_ACTUATOR, viewer.PRESSURE_CONTROL)
    assert d.ctrl[act] == 9.58 and m.actuator_ctrlrange[act].tolist() == list(viewer.PRESSURE_RANGE_KPA)
    rib = int(m.jnt_qposadr[mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, "rib_5_z")])
    assert d.qpos[rib] < -1e-5          # loaded: the ribs sag
    skin = skin_operator.SkinForces(m)
    skin.set_pressure(d, 0.0)
    mujoco.mj_step(m, d, nstep=5)
    assert abs(d.qpos[rib]) < 0.02 * abs(sim.data.qpos[rib])   # unloaded: gravity only (measured 0.6 %)
    assert all(w.number == 0 for w in d.warning)
    with pytest.raises(ParameterError, match="skin_pressure_kpa"):
        viewer.build("cell", 50.0)


def test_a_projection_that_does_not_converge_stops_the_run():
    # one Newton iteration cannot reach 1e-9 m from the flat skin under 9.58 kPa: the native
    # solve flags it in the plugin state, the cell stops with the update and the iteration count
    from pammorph_mj.core.errors import SimulationDiverged
    prm = cell.load_params().replace(skin_full={"quasi_static_max_iterations": 1})
    with pytest.raises(SimulationDiverged, match=r"quasi-static solve did not converge: update .* after 1 iterations"):
        cell_sim.CellSimulation(prm, skin="fd", skin_pressure_pa=9580.0)
    sim = cell_sim.CellSimulation(skin="fd", skin_pressure_pa=9580.0)
    sim.run(0.002, lambda t: 0.0)
    d = sim.quasi_static.diagnostics(sim.data)
    assert d["failed"] == 0 and d["update"] < prm.skin_full.quasi_static_tol_m and 1 <= d["iterations"] <= 30


def test_the_skin_dofs_joint_masses_are_mujocos():
    """skin_sample.out_of_plane_joint_masses (the mass scaling's inertia, taken from the bodies
    without a compile) equals the diagonal of mj_fullM of the compiled cell less the armature it added."""
    import mujoco
    import numpy as np
    from pammorph_mj.models import cell, cell_skin
    from pammorph_mj.models import skin_operator as so
    from pammorph_mj.models import skin_sample as ss
    params = cell.load_params()
    model = cell.cell_spec(params, skin="fd").compile()
    lay = cell_skin.cell_layout(params, 0.0)
    ops = ss.out_of_plane_operators(lay)
    joints = so.unknown_joint_names(lay, ops)
    dofs = np.array([model.jnt_dofadr[model.joint(n).id] for n in joints])
    m_full = ss._joint_mass_matrix(model, joints)
    np.testing.assert_allclose(ss.out_of_plane_joint_masses(lay, ops), np.diag(m_full) - model.dof_armature[dofs],
                               rtol=1e-9, atol=0.0)
    assert not np.any(m_full - np.diag(np.diag(m_full)))   # no coupling between the unknowns
