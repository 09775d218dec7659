"""The x-frame linkage: closed forms, the MuJoCo model, its quasi-static solution, the experiment."""

import dataclasses
import json
import math

import mujoco
import numpy as np
import pytest

from pammorph_mj.core import units

from pammorph_mj.models import xframe

from pammorph_mj.sim import xframe as xframe_sim

from pammorph_mj.physics import linkage, pam
from pammorph_mj.core.errors import ParameterError
from pammorph_mj.experiments import xframe as xframe_exp

IN = units.INCH_M
PULL_N = 200.0  # summed PAM pull of the kinematics checks


@pytest.fixture(scope="module")
def params():
    # the linkage's closed forms (Eq. 1-2, virtual work) without the PAMs' braid friction; the
    # experiment test below runs the data file's friction in parts (b)/(c)
    p = xframe.load_params()
    assert p.pam.braid_frictionloss_n > 0.0
    return dataclasses.replace(p, pam=dataclasses.replace(p.pam, braid_frictionloss_n=0.0))


@pytest.fixture(scope="module")
def sweep(params):
    xf = xframe.XFrame(params)
    k = xframe_exp.kinematics(xf, 11, PULL_N, settle_s=0.05)
    k["warnings"] = xf.warnings()
    return k


# closed forms ------------------------------------------------------------------------------------

def test_design_geometry_from_thesis_numbers(params):
    g = params.geometry
    # L = 3.5 in / sin 18 deg; 7 in at asin(7 / L) = asin(2 sin 18 deg)
    assert g.leg_length_m == pytest.approx(3.5 * IN / math.sin(math.radians(18.0)), rel=1e-12)
    assert math.degrees(g.full_angle_rad) == pytest.approx(math.degrees(math.asin(2 * math.sin(math.radians(18)))))
    assert g.attach_distance_m == pytest.approx(0.5 * g.leg_length_m)  # L_ap / (L/2) = 1
    # stroke L (cos 18 - cos 38.17) = 1.868 in
    assert g.actuator_stroke_m / IN == pytest.approx(1.8678, abs=1e-4)
    assert params.required_contraction == pytest.approx(g.actuator_stroke_m / (9.0 * IN))


def test_eq1_is_virtual_work_of_eq2_geometry():
    # F_y dL_y = -F_x dL_a with L_y = L sin(theta), L_a = 2 L_ap cos(theta), for any L_ap
    leg, theta, h = 0.3, np.linspace(0.2, 1.2, 7), 1e-6
    for ratio in (1.0, 0.6):
        lap = 0.5 * ratio * leg
        d_ly = linkage.active_length(theta + h, leg) - linkage.active_length(theta - h, leg)
        d_la = linkage.actuator_length(theta + h, lap) - linkage.actuator_length(theta - h, lap)
        np.testing.assert_allclose(-d_la / d_ly, linkage.force_ratio(theta, ratio), rtol=1e-8)
        np.testing.assert_allclose(linkage.active_length(theta, leg) / linkage.actuator_length(theta, lap),
                                   linkage.length_ratio(theta, ratio), rtol=1e-12)


def test_free_contraction_closed_form():
    # 1 - cos(54.74 deg)/cos(theta0); zero at the neutral angle itself
    assert pam.ideal_free_contraction(math.radians(25.0)) == pytest.approx(
        1.0 - 1.0 / (math.sqrt(3.0) * math.cos(math.radians(25.0))), rel=1e-12)
    assert pam.ideal_free_contraction(xframe.NEUTRAL_BRAID_ANGLE_RAD) == pytest.approx(0.0, abs=1e-12)


def test_parameter_validation(params):
    g = params.geometry
    with pytest.raises(ParameterError, match="active_length_full_m"):
        dataclasses.replace(g, active_length_full_m=1.01 * g.leg_length_m)  # beyond a straight leg
    with pytest.raises(ParameterError, match="does not fit"):
        dataclasses.replace(params, pam=dataclasses.replace(params.pam, active_length_m=0.3))
    with pytest.raises(ParameterError, match="free contraction"):  # a 50 deg braid has 10 % stroke
        dataclasses.replace(params, pam=dataclasses.replace(params.pam, braid_angle_rad=math.radians(50)))
    with pytest.raises(ParameterError, match="unknown key"):
        doc = xframe.load_toml(xframe.resources.package_data("xframe.toml"))
        doc["numerics"]["timestep"] = 0.001
        xframe.params_from_mapping(doc)


# the model -------------------------------------------------------------------------------------

def test_every_element_named_and_home_is_the_18_deg_start(params):
    xf = xframe.XFrame(params)
    m = xf.model
    for obj, count in ((mujoco.mjtObj.mjOBJ_BODY, m.nbody), (mujoco.mjtObj.mjOBJ_JOINT, m.njnt),
                       (mujoco.mjtObj.mjOBJ_GEOM, m.ngeom), (mujoco.mjtObj.mjOBJ_SITE, m.nsite),
                       (mujoco.mjtObj.mjOBJ_TENDON, m.ntendon), (mujoco.mjtObj.mjOBJ_ACTUATOR, m.nu),
                       (mujoco.mjtObj.mjOBJ_EQUALITY, m.neq), (mujoco.mjtObj.mjOBJ_KEY, m.nkey)):
        start = 1 if obj == mujoco.mjtObj.mjOBJ_BODY else 0  # the world body
        for i in range(start, count):
            assert mujoco.mj_id2name(m, obj, i), f"unnamed {obj.name} {i}"
    np.testing.assert_allclose(np.degrees(xf.leg_angles_rad()), [18.0, 18.0], atol=1e-9)
    assert xf.active_length_m() == pytest.approx(3.5 * IN, abs=1e-9)
    np.testing.assert_allclose(xf.pam_lengths_m(), params.geometry.actuator_length_start_m, atol=1e-9)
    assert np.max(xf.pin_gaps_m()) < 1e-9


def test_xml_nominal_values_match_the_data_file(params):
    raw = mujoco.MjModel.from_xml_path(str(xframe.resources.data_path("mjcf", "xframe", "parts", "scene.xml")))
    built = xframe.build_model(params)
    d_raw, d_built = mujoco.MjData(raw), mujoco.MjData(built)
    mujoco.mj_forward(raw, d_raw)
    mujoco.mj_forward(built, d_built)
    np.testing.assert_allclose(d_raw.site_xpos, d_built.site_xpos, atol=2e-6)
    np.testing.assert_allclose(raw.actuator_gainprm[:, 0], built.actuator_gainprm[:, 0], rtol=1e-9)
    assert raw.opt.integrator == built.opt.integrator


def test_pam_motors_pull_only(params):
    xf = xframe.XFrame(params)
    np.testing.assert_array_equal(xf.model.actuator_ctrlrange[xf._motor, 0], 0.0)
    with pytest.raises(ParameterError, match="only pulls"):
        xf.set_pam_tension(-1.0)
    # a positive ctrl shortens the tendon: the cap moves out when the crosshead is soft
    xf.model.actuator_gainprm[xf._head, 0] = 0.0
    xf.model.actuator_biasprm[xf._head, 1:3] = 0.0
    xf.set_pam_tension(5.0)
    xf.step(200)
    assert np.all(xf.pam_tension_n() == 5.0)
    assert np.all(xf.pam_lengths_m() < params.geometry.actuator_length_start_m)
    assert xf.displacement_m() > 0.0


def test_steps_with_noisy_controls_without_warnings(params):
    xf = xframe.XFrame(params)
    rng = np.random.default_rng(0)
    lo, hi = xf.model.actuator_ctrlrange.T
    for _ in range(40):
        xf.data.ctrl[:] = lo + (hi - lo) * rng.uniform(size=xf.model.nu) * np.array([0.3, 0.3, 0.5])
        xf.step(50)
    assert all(w.number == 0 for w in xf.data.warning), xf.warnings()
    assert np.all(np.isfinite(xf.data.qpos))


# quasi-static kinematics ------------------------------------------------------------------------

def test_kinematics_match_eq1_eq2_over_the_travel(params, sweep):
    th = sweep["leg_angle_rad"]
    assert math.degrees(th[0]) == pytest.approx(18.0, abs=0.01)
    assert math.degrees(th[-1]) == pytest.approx(math.degrees(params.geometry.full_angle_rad), abs=0.01)
    # the thesis asks 1 %; the rigid-link solution is far closer (soft pins ~ 1e-5)
    assert sweep["max_force_rel_error"] < 0.01
    assert sweep["max_length_rel_error"] < 0.01
    assert sweep["max_force_rel_error"] < 1e-4 and sweep["max_length_rel_error"] < 1e-4
    assert sweep["warnings"] == {}


def test_virtual_work_consistent(sweep):
    # pointwise: the Jacobian ratio -dL_a/dL_y equals the simulated F_y / F_x
    np.testing.assert_allclose(sweep["vw_force_ratio"], sweep["force_ratio_sim"], rtol=0.01)
    # integral: F_y dL_y = F_x (-dL_a) over the travel (trapezoid over 11 points)
    assert abs(sweep["work_rel_error"]) < 0.01


def test_pin_constraint_violation_bound(params, sweep):
    # stated bound: 5 um (0.002 % of the leg) at 200 N summed pull over the whole travel
    assert np.max(sweep["max_pin_gap_m"]) < 5e-6
    # and the connected sites give the same L_y as the legs' own end sites
    np.testing.assert_allclose(sweep["active_length_m"],
                               linkage.active_length(sweep["leg_angle_rad"], params.geometry.leg_length_m),
                               rtol=1e-4)


def test_mechanism_stays_symmetric(params, sweep):
    assert np.max(sweep["symmetry_error_m"]) < 1e-9
    # a chordwise push on one root carrier is reacted by the centre guide and pins
    xf = xframe.XFrame(params)
    xframe_sim.hold(xf, 0.5 * params.geometry.travel_m, PULL_N)
    dof = xf.model.jnt_dofadr[mujoco.mj_name2id(xf.model, mujoco.mjtObj.mjOBJ_JOINT, "root_carrier_left_x")]
    xf.data.qfrc_applied[dof] = 20.0
    xf.step(400)
    assert xf.symmetry_error_m() < 5e-6
    assert xf.warnings() == {}


def test_other_attachment_ratio(params):
    # PAM sites on the legs at L_ap = 0.6 L/2: Eq. 1-2 with the ratio, still within 1 %
    g = dataclasses.replace(params.geometry, attach_ratio=0.6)
    pam = dataclasses.replace(params.pam, active_length_m=0.8 * g.actuator_length_start_m)
    p = dataclasses.replace(params, geometry=g, pam=pam)
    xf = xframe.XFrame(p)
    for x in (0.2 * g.travel_m, g.travel_m):
        pt = xframe_sim.hold(xf, x, PULL_N)
        th = pt.leg_angle_rad
        assert pt.output_force_n / pt.pam_tension_n == pytest.approx(linkage.force_ratio(th, 0.6), rel=0.01)
        assert pt.active_length_m / pt.pam_length_m == pytest.approx(linkage.length_ratio(th, 0.6), rel=0.01)


def test_force_curve_with_a_given_pam_pull(params):
    # any F(eps) callable: here a linear test pull, not a PAM model
    def pull(eps):
        return 400.0 * (1.0 - np.asarray(eps) / 0.3)

    xf = xframe.XFrame(params)
    fc = xframe_exp.force_curve(xf, pull, params.geometry.travel_m, 4, settle_s=0.05)
    expected = 2 * pull(fc["pam_contraction"]) * np.tan(fc["leg_angle_rad"])
    np.testing.assert_allclose(fc["output_force_n"], expected, rtol=0.01)
    x = xframe_exp.curve_intersection(fc["displacement_m"], fc["output_force_n"], 4000.0 * fc["displacement_m"])
    assert 0.0 < x < params.geometry.travel_m


# the experiment --------------------------------------------------------------------------------

def test_quick_experiment_writes_summary(tmp_path):
    from pammorph_mj import cli

    assert cli.main(["run", "xframe", "--quick", "--out", str(tmp_path)]) == 0
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert summary["ly_start_in"] == pytest.approx(3.5, abs=0.005)
    assert summary["ly_full_in"] == pytest.approx(7.0, abs=0.005)
    assert summary["kinematics_max_rel_error"] < 0.01
    for key in ("blocked_force_n", "force_curve", "max_extension_90psig"):
        assert key in summary
    curve = summary["force_curve"]
    assert all(set(p) == {"displacement_in", "force_n"} for p in curve)
    # from zero displacement (the blocked force) out to where the output force vanishes
    assert curve[0]["displacement_in"] == pytest.approx(0.0, abs=1e-3)
    assert curve[0]["force_n"] == pytest.approx(summary["blocked_force_n"])
    assert abs(curve[-1]["force_n"]) < 0.05 * summary["blocked_force_n"]
    assert summary["mujoco_warnings"] == {}
    assert (tmp_path / "kinematics.csv").exists() and (tmp_path / "recording.rrd").exists()
