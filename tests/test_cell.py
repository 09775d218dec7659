"""Morphing cell (thesis §3.4.3): composition, equilibrium, static curve, calibration, timestep."""

import mujoco
import numpy as np
import pytest

from pammorph_mj.models import cell

from pammorph_mj.sim import cell as cell_sim

from pammorph_mj.core import units
from pammorph_mj.experiments import cell_static


@pytest.fixture(scope="module")
def params():
    return cell.load_params()


@pytest.fixture(scope="module")
def table():
    return cell.pam_table()


@pytest.fixture(scope="module")
def sweep(params):
    # the x-frame and line physics, unloaded: the one-tendon skin (it holds the fd skin's
    # unloaded strain to < 1e-7, tests/test_cell_skin.py) is ~10x faster
    return cell_static.sweep(params, np.array([70.0, 300.0, 585.0, 620.0]), skin="reduced")


def test_model_composed_and_steps_without_warnings(params):
    m = cell.build_model(params, skin="reduced")
    names = [m.tendon(i).name for i in range(m.ntendon)]
    assert names == ["xf_pam_inboard", "xf_pam_outboard", "skin"]
    assert m.nu == 2  # the x-frame's crosshead servo is removed
    d = mujoco.MjData(m)
    rng = np.random.default_rng(0)
    for _ in range(400):
        d.ctrl[:] = rng.uniform(0.0, 300.0, m.nu)
        mujoco.mj_step(m, d)
    assert not any(w.number for w in d.warning)
    assert np.all(np.isfinite(d.qpos))


def test_skin_tendon_reproduces_budget(params):
    from pammorph_mj.physics.skin import budget, load_skin
    skin = load_skin(params.skin.name)
    sim = cell_sim.CellSimulation(params, skin="reduced")   # the one skin tendon is the budget
    m, d = sim.model, sim.data
    for x in (0.0, 0.03, 0.09):
        d.qpos[:] = 0.0
        d.qpos[sim.cap_qpos] = x  # only the cap moved: the skin tendon sees the extension directly
        d.qvel[:] = 0.0
        mujoco.mj_forward(m, d)
        assert sim.skin_force_n() == pytest.approx(float(budget.required_force_n(skin, x)[0]), rel=1e-9, abs=1e-9)


def test_equilibrium_reached_and_speed_bounded(params, sweep):
    assert np.all(sweep["max_speed"] < params.numerics.equilibrium_speed_m_s)
    assert np.all(np.abs(sweep["p_gauge_kpa"] - np.r_[[70, 300, 585, 620, 585, 300, 70]]) < 0.2 + 1e-9)
    assert sweep["warnings"] == {}


def test_static_curve_monotone_and_matches_closed_form(params, table, sweep):
    up = sweep["up"] == 1
    assert np.all(np.diff(sweep["strain"][up]) > 0)
    # the braid friction's band: the closed form's path through the held pressures (after the
    # first point, which a pressure step from rest leaves anywhere inside its band)
    path = cell_static.friction_path(params, table, sweep["p_gauge_kpa"], float(sweep["strain"][0]))
    np.testing.assert_allclose(sweep["strain"], path, atol=2e-3)
    lo = cell.quasi_static_strain(params, table, units.kpa_gauge_to_pa(float(sweep["p_gauge_kpa"][0])), branch="up")
    hi = cell.quasi_static_strain(params, table, units.kpa_gauge_to_pa(float(sweep["p_gauge_kpa"][0])), branch="down")
    assert lo - 2e-3 <= sweep["strain"][0] <= hi + 2e-3


def test_braid_friction_gives_hysteresis_and_the_up_branch_lies_below_the_thesis(params, table, sweep):
    # 48 N of dry friction per PAM: the down branch above the up branch by the closed form's band
    p = units.kpa_gauge_to_pa(300.0)
    band = (cell.quasi_static_strain(params, table, p, branch="down")
            - cell.quasi_static_strain(params, table, p, branch="up"))
    assert band > 0.1
    hyst = cell_static.strain_at(sweep, 300.0) - cell_static.strain_at(sweep, 300.0, rising=False)
    assert hyst == pytest.approx(-band, abs=2e-3)
    # the documented disagreement: with Chou and Hannaford's 5 % the up branch lies below the
    # thesis's 95 % at 585 kPa (closed form 0.901); without friction it would lie above (0.960)
    e585 = cell_static.strain_at(sweep, 585.0)
    assert 0.88 < e585 < 0.95 - 0.02
    assert cell.quasi_static_strain(params, table, units.kpa_gauge_to_pa(585.0), branch="none") > 0.95


def test_calibration_recovers_efficiency(params, table):
    # the bisection finds eta back from a strain simulated with a known eta
    p = units.kpa_gauge_to_pa(500.0)
    target = cell.quasi_static_strain(params, table, p, 0.9)
    assert cell.calibrate_efficiency(params, table, 500.0, target) == pytest.approx(0.9, abs=1e-6)
    # losses lower the strain
    assert cell.quasi_static_strain(params, table, p, 0.9) < cell.quasi_static_strain(params, table, p, 1.0)


def test_halving_timestep_changes_strain_below_1pct(params, sweep):
    half = cell_static.sweep(params, np.array([70.0, 300.0, 585.0, 620.0]),
                             physics_dt_s=0.5 * params.numerics.timestep_s, skin="reduced")
    for p in (585.0, 620.0):
        a, b = cell_static.strain_at(sweep, p), cell_static.strain_at(half, p)
        assert abs(b / a - 1.0) < 0.01


def _quick_summary(tmp_path, exp_id):
    import json
    from pammorph_mj.cli import main
    assert main(["run", exp_id, "--quick", "--out", str(tmp_path)]) == 0
    return json.loads((tmp_path / "summary.json").read_text())


# the quick cell-static run's physics: tests/test_cell_static_full.py (fe skin, loaded curves)


def test_quick_cell_dynamic_physics(tmp_path):
    import tomllib
    from pammorph_mj.core import resources
    s = _quick_summary(tmp_path, "cell-dynamic")
    exp = tomllib.loads(resources.data_path("experiments", "cell-dynamic.toml").read_text())
    run_params = {**exp["params"], **exp.get("quick", {})}
    lo, hi = run_params["ref_min_strain"], run_params["ref_max_strain"]
    # the open-loop 1 Hz square wave covers the reference stroke but its bottom: the 48 N braid
    # friction per PAM stops the retraction inside its band at atmospheric pressure (closed form
    # 0.056 to 0.138; measured 0.121), above ref_min_strain
    band_top = cell.quasi_static_strain(cell.load_params(), cell.pam_table(), units.kpa_gauge_to_pa(0.0), branch="down")
    assert lo < s["cycle_strain_min"] < band_top and s["cycle_strain_max"] > hi
    assert s["cycle_strain_max"] - s["cycle_strain_min"] > 0.8
    assert s["tracking_rms_strain"] < TRACKING_RMS_BOUND
    assert s["tracking_saturated_fraction"] < 0.05
    assert s["mujoco_warnings"] == {}
    # the converged skin (the default) under the §3.4.2 9.58 kPa as a real pressure on the FMC
    assert s["skin_model"] == "fe" and run_params["skin"] == "fe"
    assert s["loaded_skin_pressure_pa"] == pytest.approx(1e3 * run_params["load_kpa"], rel=1e-12)
    assert s["loaded_skin_pressure_pa"] == pytest.approx(9580.0, rel=1e-12)
    assert s["loaded_cycle_strain_min"] < band_top and s["loaded_cycle_strain_max"] > hi
    assert s["loaded_tracking_rms_strain"] < TRACKING_RMS_BOUND
    assert 0.0 < s["loaded_cycle_rib_deflection_mm_max"] < 2.5     # sags, within the §3.4.2 2.5 mm limit
    assert "load_extra_stretch_m" not in s                          # the sag proxy is gone


# --- closed-loop span tracking and the ultimate gain (cell-dynamic) -------------------------

def _quick_tracking_rms(pid, sensor):
    from pammorph_mj.experiments import cell_dynamic
    sim = cell_sim.CellSimulation(supply_pa=units.kpa_gauge_to_pa(650.0), skin="reduced")   # unloaded: fast skin
    ref = lambda t: 0.10 + 0.85 * 0.5 * (1.0 - np.cos(2.0 * np.pi * t))   # 1 Hz, 0.10 -> 0.95 strain
    _, rms, _, sat = cell_dynamic.tracking(sim, pid, sensor, ref, 2.0, 1.0, record_every=10)
    return rms, sat


# Bound: the mid-stroke ZN PID tracked a 1 Hz 0.10-0.95 cycle at ~0.025 strain RMS without the
# braid friction (cell-dynamic, table "tuning"), 0.060 with the 48 N per PAM (quick run: stick-slip,
# and the bottom 0.10 lies below the friction band's top at atmospheric pressure, 0.138); ZN on
# the first version's historical large-signal Ku/Tu (cell.toml [control]) gave 0.315 with the
# valve saturated ~90 % of the time. 0.08 (7 mm span) separates them.
TRACKING_RMS_BOUND = 0.08


@pytest.fixture(scope="module")
def mid_stroke_u(params):
    """The mid-stroke ultimate gain, measured here with a coarse bisection (bracket 300-700 V/m,
    rtol 0.1: 5 simulations) instead of copied from a run. (Without the braid friction Ku was
    293 V/m; with the 48 N per PAM the quick cell-dynamic run finds 473 V/m.)"""
    from pammorph_mj.experiments import cell_dynamic
    sim = cell_sim.CellSimulation(params, units.kpa_gauge_to_pa(650.0), skin="reduced")   # unloaded: fast skin
    prm = params.replace(control={"kp_lo_v_m": 300.0, "kp_hi_v_m": 700.0})
    return cell_dynamic.mid_stroke_ultimate_gain(sim, prm, rtol=0.1)


def test_mid_stroke_zn_tracks_1hz_cycle_and_large_signal_zn_does_not(params, mid_stroke_u):
    from pammorph_mj.experiments import cell_dynamic
    good = cell_dynamic.pid_from_ultimate(mid_stroke_u["ku_v_m"], mid_stroke_u["tu_s"], "ZN", params)
    rms, sat = _quick_tracking_rms(*good)
    assert rms < TRACKING_RMS_BOUND and sat < 0.05
    c = params.control
    bad = cell_dynamic.pid_from_ultimate(c.large_signal_ku_v_m, c.large_signal_tu_s, "ZN", params)
    rms_bad, sat_bad = _quick_tracking_rms(*bad)
    assert rms_bad > TRACKING_RMS_BOUND and sat_bad > 0.5   # the bang-bang limit cycle


def test_mid_stroke_p_loop_onset_of_sustained_oscillation(params, mid_stroke_u):
    # below the onset only a deadband chatter survives, above it a valve-saturation limit cycle:
    # the ultimate gain lies between 300 and 700 V/m (the first version's 2625 V/m does not)
    u = mid_stroke_u
    assert u["p2p_below_strain"] < params.control.zn_sustained_p2p_strain <= u["p2p_above_strain"]
    assert 300.0 < u["ku_v_m"] < 700.0
    assert 0.015 < u["tu_s"] < 0.06


def test_zero_moving_mass_rejected(params):
    from pammorph_mj.core.errors import ParameterError
    with pytest.raises(ParameterError, match=r"moving_mass_kg=0.0 is outside the allowed range \(0, 10\]"):
        params.replace(skin={"moving_mass_kg": 0.0})


def test_scene_skin_stretches_with_cap(params):
    sim = cell_sim.CellSimulation(params, skin="reduced")   # the reduced skin's rectangle mesh
    mujoco.mj_forward(sim.model, sim.data)
    f0 = cell_sim.scene_frame(sim)
    v0, tris = f0.meshes["skin"]
    assert np.ptp(v0[:, 0]) == pytest.approx(0.343)                                    # chord
    assert np.ptp(v0[:, 1]) == pytest.approx(0.091 + 2 * 0.0254, abs=1e-9)             # 14.2 cm span
    assert tris.max() < len(v0)
    sim.data.qpos[sim.cap_qpos] = 0.5 * 0.091
    mujoco.mj_forward(sim.model, sim.data)
    v1 = cell_sim.scene_frame(sim).meshes["skin"][0]
    assert np.ptp(v1[:, 1]) - np.ptp(v0[:, 1]) == pytest.approx(0.5 * 0.091, abs=1e-9)  # active region only
    static = cell_sim.scene_static(sim.model)
    assert "xf_leg_a/xf_leg_a_bar" in static and "root_fixture" in static
    # PAM lines have the tendons' current lengths
    for line, t in zip(cell_sim.scene_frame(sim).lines["pams"], sim._tendons):
        assert np.linalg.norm(line[-1] - line[0]) == pytest.approx(sim.data.ten_length[t], rel=1e-9)


def test_valve_flow_channel_is_net_inflow_and_balances_the_gas_mass():
    """mdot_valve_kg_s is the net flow into the line at the valve (+ filling, - exhausting), and
    its time integral equals the gas the line gained plus what is still in flight in the tube."""
    from pammorph_mj.sim import cell as cell_sim
    sim = cell_sim.CellSimulation(skin="reduced")   # the line's mass balance: any skin, the fast one
    sim.reset()
    m0 = sim.line.mass_kg(sim.data)
    valve = lambda t: 0.0 if t < 0.05 else 10.0
    h = sim.run(0.1, valve)
    fill, exhaust = h.time_s <= 0.05, h.time_s > 0.06
    assert np.all(h.mdot_valve_kg_s[fill][1:] >= 0.0) and np.mean(h.mdot_valve_kg_s[fill]) > 0.0
    assert np.mean(h.mdot_valve_kg_s[exhaust]) < 0.0
    # mass balance: sum of this-step valve flows x dt = gained mass + mass in the delay line
    lay, st = sim.line.layout, sim.line.state_adr
    in_flight = float(np.sum(sim.data.plugin_state[st + 2:st + 2 + 2 * lay.delay_steps])) * sim.dt
    delivered = float(np.sum(h.mdot_valve_kg_s[1:])) * sim.dt
    gained = sim.line.mass_kg(sim.data) - m0
    assert delivered == pytest.approx(gained + in_flight, rel=1e-9, abs=1e-12)
