"""Tests of the SPTA MuJoCo model, its spring and its statics (thesis §2.2-2.3.2, Eq. 3)."""


import mujoco
import numpy as np
import pytest

from pammorph_mj.physics import pam

from pammorph_mj.models import spta

from pammorph_mj.physics import spring

from pammorph_mj.core import units
from pammorph_mj.core.errors import ParameterError

PARAMS = spta.load_params()
SPTA = spta.Spta(PARAMS)
MODEL = SPTA.model
P90 = units.psig_to_pa(90.0)

OBJECTS = {
    "body": (mujoco.mjtObj.mjOBJ_BODY, MODEL.nbody),
    "joint": (mujoco.mjtObj.mjOBJ_JOINT, MODEL.njnt),
    "geom": (mujoco.mjtObj.mjOBJ_GEOM, MODEL.ngeom),
    "site": (mujoco.mjtObj.mjOBJ_SITE, MODEL.nsite),
    "tendon": (mujoco.mjtObj.mjOBJ_TENDON, MODEL.ntendon),
    "actuator": (mujoco.mjtObj.mjOBJ_ACTUATOR, MODEL.nu),
    "sensor": (mujoco.mjtObj.mjOBJ_SENSOR, MODEL.nsensor),
    "key": (mujoco.mjtObj.mjOBJ_KEY, MODEL.nkey),
    "material": (mujoco.mjtObj.mjOBJ_MATERIAL, MODEL.nmat),
    "light": (mujoco.mjtObj.mjOBJ_LIGHT, MODEL.nlight),
    "camera": (mujoco.mjtObj.mjOBJ_CAMERA, MODEL.ncam),
}


def _warnings(data):
    members = mujoco.mjtWarning.__members__
    return {name: data.warning[int(w)].number for name, w in members.items() if name != "mjNWARNING"}


@pytest.mark.parametrize("kind", sorted(OBJECTS))
def test_every_element_is_named(kind):
    obj, n = OBJECTS[kind]
    assert n > 0
    names = [mujoco.mj_id2name(MODEL, obj, i) for i in range(n)]
    assert all(names), f"unnamed {kind}: {names}"
    assert len(set(names)) == n


def test_parameters_reach_the_compiled_model():
    mech = PARAMS.mechanics
    plate = MODEL.body("plate").id
    assert MODEL.body_subtreemass[plate] == pytest.approx(mech.moving_mass_kg)
    assert MODEL.dof_damping[SPTA.dof_adr] == pytest.approx(mech.damping_n_s_per_m)
    assert MODEL.opt.timestep == pytest.approx(mech.timestep_s)
    np.testing.assert_allclose(MODEL.opt.gravity, [0, 0, -mech.gravity_m_s2])
    # only the plate moves: one slide dof
    assert MODEL.nq == MODEL.nv == 1
    assert MODEL.jnt_type[SPTA.joint_id] == mujoco.mjtJoint.mjJNT_SLIDE
    # the PAM actuator's range is the table's force range: pull only
    np.testing.assert_allclose(MODEL.actuator_ctrlrange[SPTA.pam_actuator_id], [0, PARAMS.pam.table.max_force_n])
    assert MODEL.actuator_ctrllimited[SPTA.pam_actuator_id]


def test_tendon_length_is_the_pam_active_length():
    data = SPTA.make_data(None)  # qpos = 0
    assert SPTA.pam_length(data) == pytest.approx(PARAMS.rest_length_m, abs=1e-12)
    assert SPTA.pam_contraction(data) == pytest.approx(0.0, abs=1e-12)
    # lifting the plate by dx shortens the PAM by dx: eps = x / L0, springs lengthen by dx
    dx = 2.5e-3
    data.qpos[SPTA.qpos_adr] = dx
    data.qvel[SPTA.dof_adr] = 0.1
    mujoco.mj_forward(MODEL, data)
    assert SPTA.pam_contraction(data) == pytest.approx(dx / PARAMS.rest_length_m, rel=1e-10)
    assert SPTA.pam_contraction_rate(data) == pytest.approx(0.1 / PARAMS.rest_length_m, rel=1e-10)
    assert SPTA.plate_velocity(data) == pytest.approx(0.1)
    rest = SPTA.make_data(None)
    for tid in SPTA.spring_tendon_ids:
        assert data.ten_length[tid] - rest.ten_length[tid] == pytest.approx(dx, rel=1e-10)


def test_sign_convention_positive_ctrl_pulls():
    # x such that the spring is slack (s = extension_at_zero + x < 0): only the PAM motor acts
    data = SPTA.make_data(None)
    data.qpos[SPTA.qpos_adr] = -PARAMS.extension_at_zero_m - 1e-4
    data.ctrl[:] = 0.0
    data.ctrl[SPTA.pam_actuator_id] = 100.0
    mujoco.mj_forward(MODEL, data)
    assert data.actuator_force[SPTA.spring_actuator_id] == 0.0
    # plate lifted by 100 N against gravity
    assert data.qfrc_actuator[SPTA.dof_adr] == pytest.approx(100.0)
    assert SPTA.pam_force(data) == pytest.approx(100.0)
    assert data.sensor("pam_force").data[0] == pytest.approx(100.0)  # actuator units: pull
    # the spring plugin pulls the plate down with spring_force(s)
    data.ctrl[:] = 0.0
    data.qpos[SPTA.qpos_adr] = 1e-3
    mujoco.mj_forward(MODEL, data)
    f_s = float(spring.spring_force(PARAMS.extension_at_zero_m + 1e-3, PARAMS.spring))
    assert f_s > 50.0
    assert data.qfrc_actuator[SPTA.dof_adr] == pytest.approx(-f_s, rel=1e-12)


def test_home_keyframe_is_a_static_equilibrium_with_pretension():
    data = SPTA.make_data("home")
    # M x'' = F_p - F_s - W = 0; compare with the size of the forces involved
    weight = PARAMS.weight_n
    assert abs(data.qacc[SPTA.dof_adr]) * PARAMS.mechanics.moving_mass_kg < 1e-9 * weight
    x = SPTA.plate_position(data)
    f_pam = float(PARAMS.pam.table.force(units.P_ATM_PA, x / PARAMS.rest_length_m))
    assert data.ctrl[SPTA.pam_actuator_id] == pytest.approx(f_pam)
    pretension = data.actuator_force[SPTA.spring_actuator_id]
    assert pretension > 0.0  # springs are pre-tensioned at home ...
    assert f_pam == pytest.approx(pretension + weight)  # ... and the passive PAM carries it
    assert x < 0.0  # which stretches the unpressurised PAM a little
    # stays there when stepped (the spring plugin applies the springs each step)
    mujoco.mj_step(MODEL, data, 2000)
    assert SPTA.plate_position(data) == pytest.approx(x, abs=1e-9)


def test_steps_under_noisy_tendon_forces_without_warnings():
    rng = np.random.default_rng(20090101)
    data = SPTA.make_data("home")
    n = int(round(2.0 / MODEL.opt.timestep))
    f_mean = 0.5 * float(PARAMS.pam.table.force(P90, 0.0))
    eps = np.empty(n)
    for k in range(n):
        data.ctrl[SPTA.pam_actuator_id] = float(np.clip(f_mean + 150.0 * rng.standard_normal(), 0.0, 2 * f_mean))
        mujoco.mj_step(MODEL, data)
        eps[k] = SPTA.pam_contraction(data)
    assert all(v == 0 for v in _warnings(data).values()), _warnings(data)
    assert np.all(np.isfinite(data.qpos)) and np.all(np.isfinite(data.qvel))
    lo, hi = PARAMS.pam.table.eps_range
    assert lo < eps.min() < eps.max() < hi
    assert data.time == pytest.approx(2.0)


def test_free_oscillation_decays_at_the_damping_rate():
    # about a static state, small motion: x'' = -(k/M) x - (c/M) x'; the envelope decays
    # as exp(-c t / 2M) whatever the stiffness (constant PAM force, springs on the linear piece).
    # The viscous term alone: the PAM's braid friction (31.6 N) would hold a 10 um offset.
    import dataclasses
    free = dataclasses.replace(PARAMS, mechanics=dataclasses.replace(PARAMS.mechanics, pam_frictionloss_n=0.0))
    SPTA = spta.Spta(free)
    MODEL = SPTA.model
    data = SPTA.make_data(None)
    x_eq = SPTA.set_static_state(data, P90)
    f_pam = data.ctrl[SPTA.pam_actuator_id]
    s_eq = PARAMS.extension_at_zero_m + x_eq
    k = float(spring.spring_rate(s_eq, PARAMS.spring))
    data.qpos[SPTA.qpos_adr] = x_eq + 1e-5
    mujoco.mj_forward(MODEL, data)
    m, c = PARAMS.mechanics.moving_mass_kg, PARAMS.mechanics.damping_n_s_per_m
    t_end = 0.1
    peaks = []
    prev = None
    for _ in range(int(round(t_end / MODEL.opt.timestep))):
        data.ctrl[SPTA.pam_actuator_id] = f_pam
        mujoco.mj_step(MODEL, data)
        dx = SPTA.plate_position(data) - x_eq
        if prev is not None and prev[1] > 0 and data.qvel[0] <= 0:
            peaks.append((data.time, dx))
        prev = (dx, data.qvel[0])
    t, a = np.array(peaks).T
    rate = -np.polyfit(t, np.log(a), 1)[0]
    assert rate == pytest.approx(c / (2 * m), rel=0.05)
    period = np.mean(np.diff(t))
    wd = np.sqrt(k / m - (c / (2 * m)) ** 2)
    assert period == pytest.approx(2 * np.pi / wd, rel=0.03)


def test_static_equilibrium_at_90_psig_is_about_3_percent():
    eps = spta.static_strain(P90, PARAMS)
    assert 0.025 <= eps <= 0.035
    x = eps * PARAMS.rest_length_m
    residual = spta.net_static_force(x, P90, PARAMS)
    assert abs(float(residual)) < 1e-6
    # "not loaded beyond their initial steeper spring rate": still short of the final rate
    assert PARAMS.extension_at_zero_m + x < PARAMS.spring.knee_end_m


def test_static_strain_rises_with_pressure():
    psig = np.array([0.0, 10.0, 30.0, 60.0, 90.0, 110.0])
    eps = np.array([spta.static_strain(units.psig_to_pa(p), PARAMS) for p in psig])
    assert np.all(np.diff(eps) > 0)


def test_static_equilibrium_refused_outside_the_table():
    stiff = PARAMS.with_spring_installation(-0.05)  # springs slack: the PAM pulls past eps_max
    with pytest.raises(ParameterError, match="no static equilibrium"):
        spta.static_equilibrium(P90, stiff)


def test_calibration_recovers_the_installation():
    target = 0.03
    s0 = spta.calibrate_spring_installation(PARAMS, P90, target)
    assert spta.static_strain(P90, PARAMS.with_spring_installation(s0)) == pytest.approx(target, abs=1e-9)


def test_spring_is_continuous_monotone_and_follows_its_pieces():
    c = PARAMS.spring
    s = np.linspace(-0.002, 2 * c.knee_end_m, 20001)
    f = spring.spring_force(s, c)
    assert np.all(f >= 0.0)
    assert np.all(np.diff(f) >= 0.0)
    assert np.all(np.diff(f[s > 0]) > 0.0)
    # continuity of value and slope at each joint of the pieces
    pieces = c.pieces()
    for (lo, hi, left), (_, _, right) in zip(pieces[:-1], pieces[1:]):
        assert np.polyval(left, hi) == pytest.approx(np.polyval(right, hi), rel=1e-12)
        assert np.polyval(np.polyder(left), hi) == pytest.approx(np.polyval(np.polyder(right), hi), rel=1e-12)
    # the vectorised law is the pieces
    for lo, hi, coef in pieces:
        ss = s[(s > lo) & (s < hi)]
        np.testing.assert_allclose(spring.spring_force(ss, c), np.polyval(coef, ss), rtol=1e-12)
    assert float(spring.spring_force(-1e-3, c)) == 0.0  # slack
    # two-part rate: steep initial slope, then the actual spring constant
    np.testing.assert_allclose(spring.spring_rate([0.5 * c.knee_start_m, 2 * c.knee_end_m], c),
                               [c.k_initial_n_per_m, c.k_final_n_per_m])
    h = 1e-9
    mid = 0.5 * (c.knee_start_m + c.knee_end_m)
    fd = (spring.spring_force(mid + h, c) - spring.spring_force(mid - h, c)) / (2 * h)
    assert float(spring.spring_rate(mid, c)) == pytest.approx(float(fd), rel=1e-5)


def test_spring_curve_rejects_bad_pieces():
    with pytest.raises(ParameterError, match="knee_end_m"):
        spring.SpringCurve(1e5, 0.004, 0.003, 2e4)
    with pytest.raises(ParameterError, match="k_final_n_per_m"):
        spring.SpringCurve(1e5, 0.003, 0.006, 2e5)


def test_params_file_rejects_unknown_keys(tmp_path):
    bad = tmp_path / "spta.toml"
    src = spta.resources.package_data("spta.toml").read_text()
    bad.write_text(src.replace("moving_mass_kg", "moving_mas_kg"))
    (tmp_path / "pam_spta.toml").write_text(spta.resources.package_data("pam_spta.toml").read_text())
    with pytest.raises(ParameterError, match="moving_mas_kg"):
        spta.load_params(bad)


def test_scene_frame_draws_the_pam_with_the_braid_diameter():
    data = SPTA.make_data(None)
    x = SPTA.set_static_state(data, P90)
    static = spta.scene_static(SPTA)
    assert "frame/beam_web" in static and "plate/plate" in static
    frame = spta.scene_frame(SPTA, data)
    verts, tris = frame.meshes["pam"]
    assert tris.max() < len(verts)
    radius = np.hypot(verts[:, 0], verts[:, 1]).max()
    eps = x / PARAMS.rest_length_m
    assert 2 * radius == pytest.approx(float(pam.braid_diameter(eps, PARAMS.pam.geometry)), rel=1e-9)
    assert np.ptp(verts[:, 2]) == pytest.approx(SPTA.pam_length(data), rel=1e-9)
    assert 2 * radius > PARAMS.pam.geometry.braid_diameter_m  # contracted -> fatter
    assert len(frame.lines["springs"]) == 4
    trans, quat = frame.transforms["plate"]
    assert trans[2] == pytest.approx(data.xpos[MODEL.body("plate").id][2])
    np.testing.assert_allclose(quat, [0, 0, 0, 1])
    sc = spta.scene(SPTA, [frame])
    assert sc.frames[0] is frame


def test_deterministic():
    def run():
        rng = np.random.default_rng(3)
        data = SPTA.make_data("home")
        for _ in range(500):
            data.ctrl[SPTA.pam_actuator_id] = float(rng.uniform(0, 400))
            mujoco.mj_step(MODEL, data)
        return data.qpos.copy(), data.qvel.copy()
    a, b = run(), run()
    np.testing.assert_array_equal(a[0], b[0])
    np.testing.assert_array_equal(a[1], b[1])


def test_spring_tension_is_the_spring_law_of_the_extension():
    np.testing.assert_array_equal(spta.spring_tension(np.array([0.0, 1e-3]), PARAMS),
                                  spring.spring_force(PARAMS.extension_at_zero_m + np.array([0.0, 1e-3]), PARAMS.spring))
