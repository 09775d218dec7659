"""MuJoCo skin model: plate operator vs Kirchhoff, follower pressure, in-plane law, statics."""

import json

import mujoco
import numpy as np
import pytest

from pammorph_mj.models import skin_sample as sm

from pammorph_mj.sim import skin_sample as skin_sim
from pammorph_mj.physics import plate as skin_plate
from pammorph_mj.experiments.skin_out_of_plane import plate_validation
from pammorph_mj.physics.skin import budget, load_skin

SMALL = sm.MeshParams(chord_vertices=5, rows_between_ribs=1)


def test_plate_validation_within_5pct_and_converged():
    data = sm.load_model_data()
    v = plate_validation(data.plate_validation.vertices)
    assert abs(v["rel_error"]) < 0.05  # w = 0.00126 q a^4 / D
    a, b = (plate_validation(n) for n in data.plate_validation.refine[-2:])
    assert abs(b["w_centre_m"] / a["w_centre_m"] - 1) < 0.02
    assert abs(b["rel_error"]) < abs(a["rel_error"]) < abs(v["rel_error"])  # converges from above


def test_pressure_resultant_on_cylinder_patch():
    # cylinder of radius R about the x axis, angle span +-phi, length L: projected area on z is
    # L * 2 R sin(phi), true area L * 2 R phi
    r, phi, length, p = 0.1, 0.8, 0.05, 1000.0
    nx, ny = 6, 41
    x = np.linspace(0, length, nx)
    th = np.linspace(-phi, phi, ny)
    X, T = np.meshgrid(x, th, indexing="xy")
    pos = np.stack([X.ravel(), r * np.sin(T.ravel()), r * np.cos(T.ravel())], 1)
    tris = skin_plate.grid_triangles(nx, ny)
    f = skin_plate.pressure_vertex_forces(pos, tris, p)
    area = skin_plate.triangle_areas(pos, tris).sum()
    np.testing.assert_allclose(f.sum(0), [0, 0, -p * length * 2 * r * np.sin(phi)], atol=1e-9 * p)
    # per-triangle |f| sums to p x area exactly; per-vertex sums to within chord-vs-arc error
    np.testing.assert_allclose(p * area, p * length * 2 * r * phi, rtol=1e-3)
    assert np.linalg.norm(f, axis=1).sum() == pytest.approx(p * area, rel=2e-3)


def test_zero_pressure_zero_deflection_and_linear_in_load():
    lay = sm.layout(load_skin("skin1"), 0.25, SMALL)
    w0, r0, _ = sm.static_deflection(lay, 0.0)
    assert np.all(w0 == 0) and np.all(r0 == 0)
    w1, r1, _ = sm.static_deflection(lay, 100.0)
    w2, r2, _ = sm.static_deflection(lay, 300.0)
    np.testing.assert_allclose(r2, 3 * r1, rtol=1e-9)
    assert r1[lay.n_ribs // 2] > 0


def test_skin_mesh_convergence_two_finest_within_5pct():
    skin = load_skin("skin1")
    out = []
    for m in (3, 5):
        lay = sm.layout(skin, 1.0, sm.MeshParams(5, m))
        w, r, _ = sm.static_deflection(lay, 9580.0)
        out.append(sm.measures(lay, w, r))
    assert abs(out[1][0] / out[0][0] - 1) < 0.05
    assert abs(out[1][1] / out[0][1] - 1) < 0.05


def test_stringer_beam_alone_matches_clamped_beam():
    # with no FMC tension and a negligible FMC, the ribs follow q L^4 / (384 EI) (clamped-clamped)
    skin = load_skin("skin1")
    lay = sm.layout(skin, 0.0, SMALL)
    ops = sm.out_of_plane_operators(lay)
    nf = len(ops.free_vertices)
    kb = ops.k_passive[nf:, nf:].toarray()
    q = 1000.0 * skin.width_m  # N/m on the beam
    nr = len(ops.interior_ribs)
    f = np.zeros(2 * nr)
    f[:nr] = q * lay.pitch
    u = np.linalg.solve(kb - ops.k_passive[nf:, :nf].toarray() @ np.linalg.solve(
        ops.k_passive[:nf, :nf].toarray(), ops.k_passive[:nf, nf:].toarray()), f)
    ei = lay.skin.stringer_count * sm.rod_bending_stiffness(135e9, lay.skin.stringer_diameter_m)
    length = skin.active_length_m
    assert u[nr // 2] == pytest.approx(q * length ** 4 / (384 * ei), rel=0.1)


@pytest.mark.parametrize("name", ["skin1", "skin2"])
def test_in_plane_law_matches_budget(name):
    skin = load_skin(name)
    e, f = skin_sim.simulate_in_plane(skin, n_samples=5)
    b = budget.force_per_width(skin, e).force_per_width_n_per_m["total"]
    assert e[-1] == pytest.approx(1.0, abs=0.01)
    assert np.max(np.abs(f - b)) / np.max(np.abs(b)) < 0.05


@pytest.mark.parametrize("name", ["skin1", "skin2"])
def test_mujoco_run_settles_to_static_solution(name):
    # the dynamic model (MuJoCo inertia, tendons, our explicit forces, follower pressure) must come
    # to rest at the linear static solution; 9.58 kPa gives ~0.6 mm rib deflection, so the
    # geometric nonlinearity is < 0.1 %
    lay = sm.layout(load_skin(name), 0.25, sm.MeshParams(3, 1))
    sim = skin_sim.SkinSim.create(lay)
    assert sim.model.opt.timestep < 2.0 / sim.omega_max
    res = sim.settle(9580.0)
    assert all(w.number == 0 for w in sim.data.warning)
    assert np.all(np.isfinite(sim.data.qpos))
    w, r, _ = sm.static_deflection(lay, 9580.0)
    rib, rel = sm.measures(lay, w, r)
    assert res["rib_deflection_m"][-1] == pytest.approx(rib, rel=0.01)
    assert res["fmc_rel_deflection_m"][-1] == pytest.approx(rel, rel=0.01)


def test_stable_step_from_mujoco_inertia():
    # omega_max of K u = w^2 M u with M = mj_fullM (armature included) must bound the step: the
    # step is courant x 2 / omega_max, and a dense generalised eigen solve agrees with eigsh
    import scipy.linalg as sl
    lay = sm.layout(load_skin("skin2"), 0.0, sm.MeshParams(3, 1))
    sim = skin_sim.SkinSim.create(lay)
    d = mujoco.MjData(sim.model)
    mujoco.mj_forward(sim.model, d)
    full = np.zeros((sim.model.nv, sim.model.nv))
    mujoco.mj_fullM(sim.model, d, full)
    m = full[np.ix_(sim.dof_index, sim.dof_index)]
    k = (sim.ops.k_passive + sim.ops.k_chain).toarray()
    lam = sl.eigh(k, m, eigvals_only=True)
    assert np.sqrt(lam.max()) == pytest.approx(sim.omega_max, rel=1e-4)
    assert np.sqrt(lam.min()) == pytest.approx(sim.omega_lowest, rel=1e-4)
    assert sim.model.opt.timestep == pytest.approx(sm.load_model_data().dynamic.courant * 2 / sim.omega_max)


def test_in_plane_model_compiles_and_steps_without_warnings():
    model = sm.build_spec(sm.layout(load_skin("skin1"), 0.0, SMALL), "in_plane").compile()
    d = mujoco.MjData(model)
    for _ in range(10):
        mujoco.mj_step(model, d)
    assert all(d.warning[i].number == 0 for i in range(len(d.warning)))


def test_calibrated_stringers_meet_thesis_criterion_for_skin1():
    # §3.4.2: of Skin #1's cases only 100 % strain at 9.58 kPa exceeds 2.5 mm
    from pammorph_mj.experiments import get
    from pammorph_mj.experiments.skin_out_of_plane import fig77_cases
    data = sm.load_model_data()
    exp = get("skin-out-of-plane")
    cases, _ = fig77_cases(exp.parameter_set(False, {"skins": ["skin1"]}), data, calibrated_stringers=True)
    over = [(c["strain"], c["load_kpa"]) for c in cases if c["rib_deflection_mm"] > 2.5]
    assert over == [(1.0, 9.58)]
    # and the uncalibrated skins.toml stringers do not (many cases over)
    unc, _ = fig77_cases(exp.parameter_set(False, {"skins": ["skin1"], "strains": [0.66], "loads_kpa": [9.58]}),
                         data, False)
    assert unc[0]["rib_deflection_mm"] > 2.5


def test_quick_experiment_writes_summary(tmp_path):
    from pammorph_mj import cli
    assert cli.main(["run", "skin-out-of-plane", "--quick", "--out", str(tmp_path)]) == 0
    s = json.loads((tmp_path / "summary.json").read_text())
    # the plate check of issue 6: within 5 % of Kirchhoff, the two finest meshes within 2 %
    assert s["plate_validation_rel_error"] < 0.05
    assert s["plate_mesh_convergence_rel_diff"] < 0.02
    assert {"cases", "plate_validation_rel_error", "step_cost", "step_cost_exponent",
            "cases_uncalibrated", "stringer_calibration"} <= set(s)
    assert len(s["step_cost"]) >= 3 and np.isfinite(s["step_cost_exponent"])
    dyn = s["dynamic_check"][0]
    assert dyn["mujoco_rib_deflection_mm"] == pytest.approx(dyn["static_rib_deflection_mm"], rel=0.01)
    assert set(s["cases"][0]) >= {"skin", "strain", "load_kpa", "rib_deflection_mm", "fmc_rel_deflection_mm"}
    # the converged model: >= 4 nested refinements, fourth-order convergence (bicubic elements;
    # the three finest give it), the default mesh within 2 % of Richardson's value on every
    # quantity, the FE plate on Navier and Levy
    rows = s["mesh_convergence"]
    assert len(rows) >= 4 and all({"vertices", "rib_mm", "fmc_rel_mm"} <= set(r) for r in rows)
    assert np.all(np.diff([r["vertices"] for r in rows]) > 0)
    assert all(o is not None and o > 3.0 for o in s["observed_order"].values())
    assert s["skin_mesh_convergence_error"] <= 0.02
    fe = s["fe_plate_validation"]
    assert abs(fe["navier_rel_error"]) < 1e-4 and abs(fe["levy_rel_error"]) < 1e-4
    for c in s["fig77_converged"]:
        # bonding the FMC over the rib tops leaves the rib and shortens the FMC's free span
        assert c["rib_deflection_mm"] == pytest.approx(c["grid_rib_deflection_mm"], rel=2e-3)
        assert c["fmc_relative_deflection_mm"] < c["grid_fmc_relative_deflection_mm"]


def test_skin_in_plane_experiment_simulated_curve_within_5pct_of_budget():
    from pammorph_mj.experiments import get, skin_in_plane
    params = get("skin-in-plane").parameter_set(False, {"n_strains": 3, "simulated_samples": 3})
    res = skin_in_plane.run(params, quick=True)
    err = res.summary["simulated_vs_budget_max_rel_error"]
    assert set(err) == {"skin1", "skin2"}
    assert all(e < 0.05 for e in err.values())
    # the StVK line is the closed form: 3x the elastic part at 100 % (lambda = 2: 2 * 3 / 2 = 3)
    t = {tb.name: tb for tb in res.tables}["fig73_simulated_skin1"]
    c = t.columns
    el_svk = c["stvk_flex_closed_form_n_per_cm"][-1] - c["budget_n_per_cm"][0]
    el_bud = c["budget_n_per_cm"][-1] - c["budget_n_per_cm"][0]
    lam = 1 + c["strain"][-1]
    assert el_svk / el_bud == pytest.approx(lam * (lam ** 2 - 1) / 2 / (lam - 1), rel=0.02)


def test_stable_step_is_deterministic():
    """The step comes from eigsh: with a fixed start vector two builds give the same bits."""
    from pammorph_mj.models import skin_sample as sm
    from pammorph_mj.physics.skin import load_skin
    from pammorph_mj.sim.skin_sample import SkinSim
    lay = sm.layout(load_skin("skin1"), 0.25, sm.MeshParams(chord_vertices=5, rows_between_ribs=1))
    a, b = SkinSim.create(lay), SkinSim.create(lay)
    assert a.model.opt.timestep == b.model.opt.timestep
    assert (a.omega_lowest, a.omega_max) == (b.omega_lowest, b.omega_max)
