"""Physics tests of the pneumatic stack (thesis Eq. 4–17)."""

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from pammorph_mj.physics import pneumatics as pn
from pammorph_mj.physics.pneumatics import tubing as _tubing
from pammorph_mj.core.errors import ParameterError
from pammorph_mj.physics.pneumatics.characterisation import characterise, synthetic_histories
from pammorph_mj.physics.pneumatics.vessel import simulate_vessel
from pammorph_mj.core.units import in3_to_m3, in_to_m, psig_to_pa

PRM = pn.load_params()
AIR = PRM.air
LAW = PRM.orifice
V15 = in3_to_m3(15.0)
P90 = psig_to_pa(90.0)


# ---------------------------------------------------------------- orifice (Eq. 5-7)

def test_choked_limit_equals_closed_form():
    area = 1e-5
    p_u = 7e5
    # Eq. 5 for P_d/P_u -> 0: A C_d(0) P_u C2 sqrt(2/(R T)), C2 = (2/2.4)^2.5 sqrt(1.4/2.4)
    c2 = (2 / 2.4) ** 2.5 * math.sqrt(1.4 / 2.4)
    expected = area * 0.8414 * p_u * c2 * math.sqrt(2 / (287.05 * 293.15))
    for law in pn.LAWS:
        got = pn.mass_flow(area, p_u, 1e-9 * p_u, AIR, pn.OrificeLaw(law=law))
        assert got == pytest.approx(expected, rel=1e-9), law


def test_sonic_and_subsonic_terms_meet_at_critical_ratio():
    assert pn.subsonic_term(AIR.critical_ratio, AIR.gamma) == pytest.approx(pn.sonic_term(AIR.gamma), rel=1e-12)
    assert AIR.critical_ratio == pytest.approx(0.5283, abs=1e-4)


@pytest.mark.parametrize("law", ["continuous", "iso6358"])
@settings(max_examples=200, deadline=None)
@given(p_u=st.floats(1.2e5, 1.2e6), r1=st.floats(0.0, 1.0), r2=st.floats(0.0, 1.0))
def test_default_laws_non_increasing_in_pressure_ratio(law, p_u, r1, r2):
    lo, hi = sorted((r1, r2))
    olaw = pn.OrificeLaw(law=law)
    m_lo = pn.mass_flow(1e-5, p_u, lo * p_u, AIR, olaw)
    m_hi = pn.mass_flow(1e-5, p_u, hi * p_u, AIR, olaw)
    assert m_hi <= m_lo * (1 + 1e-12)


@pytest.mark.parametrize("law", ["continuous", "iso6358"])
def test_default_laws_continuous(law):
    olaw = pn.OrificeLaw(law=law)
    m0 = pn.mass_flow(1e-5, 7e5, 0.0, AIR, olaw)
    # no jump anywhere: the largest step between neighbours shrinks with the grid spacing
    # (up to r = 0.999: the subsonic branches have an infinite slope at r = 1, like sqrt(1 - r))
    jumps = []
    for n in (20001, 200001):
        r = np.linspace(0, 0.999, n)
        jumps.append(np.max(np.abs(np.diff(pn.mass_flow(1e-5, 7e5, r * 7e5, AIR, olaw)))))
    assert jumps[0] < 1e-2 * m0 and jumps[1] < 0.2 * jumps[0]
    # and the two branches meet at the switch
    r_c = AIR.critical_ratio if law == "continuous" else olaw.iso_b
    a, b = pn.mass_flow(1e-5, 7e5, np.array([r_c * (1 - 1e-12), r_c * (1 + 1e-12)]) * 7e5, AIR, olaw)
    assert a == pytest.approx(b, rel=1e-9)


def test_literal_thesis_law_is_discontinuous_and_non_monotonic():
    olaw = pn.OrificeLaw(law="thesis", p_cr=0.3)
    below, above = pn.mass_flow(1e-5, 7e5, np.array([0.2999, 0.3001]) * 7e5, AIR, olaw)
    assert above < 0.95 * below            # jumps down at P_cr
    # with a constant C_d (as Eq. 8-12 treat it) the subsonic branch rises again up to 0.528
    c1 = pn.subsonic_term(np.array([0.31, 0.5]), AIR.gamma)
    assert c1[1] > c1[0]


@pytest.mark.parametrize("law", pn.LAWS)
def test_zero_flow_at_equal_pressures(law):
    p = np.array([1.2e5, 4e5, 8e5])
    assert np.all(pn.mass_flow(1e-5, p, p, AIR, pn.OrificeLaw(law=law)) == 0.0)
    assert np.all(pn.signed_mass_flow(1e-5, p, p, AIR, pn.OrificeLaw(law=law)) == 0.0)


def test_signed_flow_antisymmetric():
    q12 = pn.signed_mass_flow(1e-5, 5e5, 2e5, AIR, LAW)
    q21 = pn.signed_mass_flow(1e-5, 2e5, 5e5, AIR, LAW)
    assert q12 > 0 and q21 == -q12


def test_bad_law_named_in_error():
    with pytest.raises(ParameterError, match="orifice.law"):
        pn.OrificeLaw(law="magic")


# ---------------------------------------------------------------- chamber (Eq. 4, 9)

def test_closed_vessel_holds_pressure():
    # neutral voltage with zero leak: every path closed
    prm = pn.load_params(leak_area_fraction=0.0)
    h = simulate_vessel(prm, pn.Tube(0.0, loss_model="none"), pn.Supply(P90), V15, lambda t: 4.8, 0.1, 1e-4, 1,
                        p0_pa=4e5)
    assert np.all(h.p_pa == 4e5)


def test_choked_fill_rate_matches_eq9():
    # supply far above the vessel: choked throughout the first 2 ms
    prm = PRM
    area = float(prm.areas.area("in2", 2.0))
    h = simulate_vessel(prm, pn.Tube(0.0, loss_model="none"), pn.Supply(1.0e6), V15, lambda t: 2.0, 2e-3, 1e-6, 1)
    p = np.concatenate([[AIR.p_atm_pa], h.p_pa[:, 0]])
    t = np.concatenate([[0.0], h.time_s])
    r = p / 1.0e6
    cd = pn.discharge_coefficient(r)
    slope = np.diff(p) / np.diff(t)
    expected = pn.fill_rate_choked(area, 1.0e6, V15, AIR, prm.chamber, cd[:-1])   # Eq. 9 at each step's C_d
    np.testing.assert_allclose(slope, expected, rtol=1e-9)
    # and with C_d frozen at its initial value, the initial slope is Eq. 9 exactly
    assert slope[0] == pytest.approx(float(pn.fill_rate_choked(area, 1.0e6, V15, AIR, prm.chamber, cd[0])), rel=1e-12)


def test_air_mass_conserved_over_fill_exhaust_cycle_with_tubing():
    tubes = [pn.default_tube(in_to_m(24), "fv13"), pn.default_tube(in_to_m(24), "fv7"), pn.default_tube(in_to_m(4), "none")]
    sig = lambda t: 0.0 if (t % 0.2) < 0.1 else 10.0
    h = simulate_vessel(PRM, tubes, pn.Supply(P90), V15, sig, 0.4, 5e-5, 3)
    assert np.all(h.mass_balance_rel_error() < 1e-6)
    # the tube's in-flight air matters: without it the balance would not close
    assert np.all(np.abs(h.tube_mass_kg[:2]) > 1e3 * 1e-6 * np.abs(h.mass_kg[:2]))


def test_energy_chamber_is_mass_consistent_over_cycles():
    # the energy-consistent chamber keeps P V = m R T_gas with a real temperature state, so
    # cycling returns the delivered mass to the ideal-gas mass; Eq. 4 (alpha_in 1.4, alpha_out 1.0)
    # does not: after two 0.2 s cycles its delivered mass has become negative.
    import dataclasses
    sig = lambda t: 0.0 if (t % 0.2) < 0.1 else 10.0
    eq4 = simulate_vessel(PRM, pn.Tube(0.0), pn.Supply(P90), V15, sig, 0.4, 5e-5, 1)
    assert eq4.mass_kg[0] < 0
    energy = dataclasses.replace(PRM, chamber=pn.ChamberLaw(model="energy"))
    h = simulate_vessel(energy, pn.Tube(0.0), pn.Supply(P90), V15, sig, 0.4, 5e-5, 1)
    assert h.mass_kg[0] > 0
    assert h.mass_balance_rel_error()[0] < 1e-9
    t_gas = h.gas_temperature_k[:, 0]
    # adiabatic filling heats the gas above the supply temperature, exhaust cools it below
    assert t_gas.max() > 1.1 * AIR.temperature_k and t_gas.min() < 0.9 * AIR.temperature_k


def test_isothermal_eq4_keeps_ideal_gas_law():
    prm = pn.load_params()
    import dataclasses
    iso = dataclasses.replace(prm, chamber=pn.ChamberLaw(1.0, 1.0, 1.0))
    sig = lambda t: 0.0 if (t % 0.2) < 0.1 else 10.0
    h = simulate_vessel(iso, pn.default_tube(in_to_m(24), "fv13"), pn.Supply(P90), V15, sig, 0.4, 5e-5, 1)
    assert abs(h.pv_mass_drift_rel()[0]) < 1e-9
    # while the thesis's alpha_in = 1.4 leaves P V / (R T) above the delivered mass after a cycle
    h2 = simulate_vessel(prm, pn.default_tube(in_to_m(24), "fv13"), pn.Supply(P90), V15, sig, 0.4, 5e-5, 1)
    assert h2.pv_mass_drift_rel()[0] > 0.05


# ---------------------------------------------------------------- tubing (Eq. 13-17)

def test_fv13_converges_and_reduces_flow():
    area = np.full(4, PRM.areas.in2[0])
    p_u = np.full(4, P90)
    p_d = np.array([1.5e5, 3e5, 5e5, 6.5e5])
    m0 = pn.mass_flow(area, p_u, p_d, AIR, LAW)
    for turbulent in (True, False):
        for upstream in (True, False):
            m, dp, res, it = pn.fv13_flow(area, p_u, p_d, 0.6096, 0.00635, upstream, turbulent, AIR, LAW, tol=1e-12)
            assert np.all(res < 1e-9), res
            assert np.all(m < m0) and np.all(m > 0)
            # the solution is self-consistent: the flow through the orifice at the shifted pressures is m
            pu = p_u - dp if upstream else p_u
            pd = p_d if upstream else p_d + dp
            np.testing.assert_allclose(pn.mass_flow(area, pu, pd, AIR, LAW), m, rtol=1e-9)


def test_fv13_laminar_drop_is_hagen_poiseuille():
    # Eq. 15 with f = 64/Re is dP = 32 mu u L / D^2 (Hagen-Poiseuille)
    m, rho, L, D = 1e-4, 3.0, 0.6, 0.00635
    p_mean = rho * AIR.rt
    u = m / (rho * math.pi * D**2 / 4)
    expected = 32 * AIR.viscosity_pa_s * u * L / D**2
    assert pn.darcy_pressure_drop(m, p_mean, L, D, False, AIR) == pytest.approx(expected, rel=1e-12)


def test_fv7_factor_at_most_one_and_monotone_in_length():
    p = np.linspace(1.1e5, 1e6, 50)
    phi = pn.fv7_factor(p, 0.6096, 0.00635, AIR)
    assert np.all(phi <= 1.0) and np.all(phi > 0)
    assert pn.fv7_factor(2e5, 0.0, 0.00635, AIR) == 1.0
    assert pn.fv7_factor(2e5, 1.0, 0.00635, AIR) < pn.fv7_factor(2e5, 0.5, 0.00635, AIR)


def test_delay_line_whole_steps_exact():
    dl = pn.DelayLine([0, 3, 7], 3)
    out = np.array([dl.push_pop(np.full(3, float(i + 1))) for i in range(12)])
    np.testing.assert_array_equal(out[:, 0], np.arange(1, 13))
    np.testing.assert_array_equal(out[:, 1], [0, 0, 0] + list(range(1, 10)))
    np.testing.assert_array_equal(out[:, 2], [0] * 7 + list(range(1, 6)))


def test_delay_line_fractional_interpolates_and_delivers_everything_once():
    d = np.array([0.3, 2.75, 5.5, 3.0 + 1e-12])
    k, f = pn.split_delay(d)
    np.testing.assert_array_equal(k, [0, 2, 5, 3])
    np.testing.assert_allclose(f, [0.3, 0.75, 0.5, 0.0])
    dl = pn.DelayLine(d, 4)
    rng = np.random.default_rng(3)
    q = rng.normal(size=(40, 4))
    out = np.array([dl.push_pop(row) for row in q])
    for j in range(3):
        # (1 - f) q_{n-k} + f q_{n-k-1}, zero before the line fills
        qpad = np.concatenate([np.zeros(k[j] + 1), q[:, j]])
        want = (1 - f[j]) * qpad[1:len(q) + 1] + f[j] * qpad[:len(q)]
        np.testing.assert_allclose(out[:, j], want, rtol=0, atol=1e-14)
    np.testing.assert_array_equal(out[3:, 3], q[:-3, 3])
    # conservation: what went in = what came out + what is in flight, to rounding
    np.testing.assert_allclose(q.sum(axis=0), out.sum(axis=0) + dl.in_flight(), rtol=0, atol=1e-13)
    # a constant input comes out unchanged once the line is full (DC gain exactly 1)
    dl2 = pn.DelayLine([2.37], 1)
    outs = [dl2.push_pop(np.array([0.1]))[0] for _ in range(6)]
    assert outs[:2] == [0.0, 0.0] and outs[2] == pytest.approx(0.1 * 0.63) and outs[4] == pytest.approx(0.1, rel=1e-15)


def test_line_mass_conserved_with_fractional_delay():
    dt = 1.1e-4                       # 24 in tube: tau / dt = 15.98..., a fractional delay
    tube = pn.default_tube(in_to_m(24), "fv13")
    line = pn.PneumaticLine(PRM, tube, pn.Supply(P90), dt, n=2)
    assert line.delay_in.frac[0] > 0.01
    line.reset(volume0_m3=V15)
    m_start = line.m.copy()
    delivered = np.zeros(2)
    rng = np.random.default_rng(0)
    for i in range(3000):
        u = np.clip(4.8 + 4.0 * np.sin(2 * np.pi * 20 * i * dt) + rng.normal(0, 0.5, 2), 0, 10)
        fl = line.step(u, V15)
        delivered += dt * fl.valve_net
    np.testing.assert_allclose(line.m + line.mass_in_tube(), m_start + delivered, rtol=1e-12)


def test_line_flow_reaches_chamber_after_l_over_c():
    dt = 1e-5
    tube = pn.default_tube(in_to_m(24), "none")
    d = tube.delay_s(AIR) / dt
    k, f = pn.split_delay(d)
    k = int(k)
    line = pn.PneumaticLine(PRM, tube, pn.Supply(P90), dt, n=1)
    line.reset(volume0_m3=V15)
    arrivals = []
    for i in range(k + 3):
        fl = line.step(0.0, V15)
        arrivals.append(float(fl.chamber_in[0]))
    # nothing before floor(L/c / dt) steps, then the first flow's share 1 - f, then the rest
    assert all(a == 0.0 for a in arrivals[:k]) and arrivals[k] > 0
    assert f > 0 and arrivals[k] < arrivals[k + 1]


# ---------------------------------------------------------------- convergence

def test_halving_time_step_changes_fill_p_max_by_less_than_half_percent():
    tubes = [pn.default_tube(in_to_m(24), "fv13"), pn.default_tube(in_to_m(4), "fv7")]
    sig = lambda t: 0.0 if t < 0.05 else 4.8
    p_max = []
    for dt in (1e-4, 5e-5):
        h = simulate_vessel(PRM, tubes, pn.Supply(P90), V15, sig, 0.06, dt, 2)
        p_max.append(h.p_pa.max(axis=0))
    rel = np.abs(p_max[0] - p_max[1]) / p_max[1]
    assert np.all(rel < 0.005), rel


# ---------------------------------------------------------------- valve characterisation (Eq. 8-12)

@pytest.mark.parametrize("port,direction,voltages", [
    (2, "in", [0.5, 1.5, 2.5, 3.5, 4.0]),
    (2, "ex", [5.6, 6.5, 8.0, 10.0]),
    (4, "in", [5.6, 6.5, 8.0, 10.0]),
    (4, "ex", [0.5, 1.5, 2.5, 3.5, 4.0]),
])
def test_valve_characterisation_round_trip(port, direction, voltages):
    t, p = synthetic_histories(PRM, port, direction, voltages, P90, V15, 0.4, 2e-5)
    fits = characterise(PRM, port, direction, voltages, t, p, P90, V15)
    truth = PRM.areas.area(f"{direction}{port}", np.array(voltages))
    got = np.array([f.area_m2 for f in fits])
    np.testing.assert_allclose(got, truth, rtol=0.02)


def test_valve_area_csv_round_trip(tmp_path):
    path = tmp_path / "areas.csv"
    PRM.areas.to_csv(path)
    back = pn.ValveAreas.from_csv(path, PRM.areas.deadband_v)
    for name in ("voltage_v", "in2", "ex2", "in4", "ex4"):
        np.testing.assert_allclose(getattr(back, name), getattr(PRM.areas, name), rtol=1e-9)
    prm = pn.load_params(areas_csv=path)
    assert prm.areas.area("in2", 1.0) == pytest.approx(PRM.areas.area("in2", 1.0), rel=1e-9)


def test_valve_geometry_of_default_tables():
    a = PRM.areas
    # port 2 fills below the deadband, port 4 above; both leak inside it
    assert a.area("in2", 0.0) > 0 and a.area("in2", 6.0) == 0 and a.area("ex2", 3.0) == 0
    assert a.area("in4", 10.0) > 0 and a.area("in4", 3.0) == 0 and a.area("ex4", 6.0) == 0
    leak = a.area("in2", 4.8)
    assert 0 < leak < 0.05 * a.area("in2", 0.0)
    # the datasheet point: 700 l/min (standard) from 7 bar abs to 6 bar abs fully open
    m = pn.mass_flow(a.area("in2", 0.0), 7e5 + 1325, 6e5 + 1325, AIR, LAW)
    assert m == pytest.approx(700e-3 / 60 * 1.185, rel=1e-9)


def test_voltage_out_of_range_named():
    line = pn.PneumaticLine(PRM, pn.Tube(0.0), pn.Supply(P90), 1e-4)
    with pytest.raises(ParameterError, match=r"valve voltage.*\[0, 10\]"):
        line.step(11.0, V15)


def test_misspelt_valve_key_named(tmp_path):
    bad = tmp_path / "p.toml"
    bad.write_text("[valve]\nneutral_volt = 4.8\n")
    with pytest.raises(ParameterError, match="neutral_volt"):
        pn.load_params(bad)


def test_finite_plenum_sags_during_a_fill_and_recovers():
    dt = 5e-5
    plenum = pn.Supply(P90, kind="plenum", line_pressure_pa=psig_to_pa(120.0))
    sig = lambda t: 0.0 if t < 0.15 else 4.8
    ideal = simulate_vessel(PRM, pn.default_tube(in_to_m(4)), pn.Supply(P90), V15, sig, 0.6, dt, 1)
    line = pn.PneumaticLine(PRM, pn.default_tube(in_to_m(4)), plenum, dt)
    line.reset(volume0_m3=V15)
    p_supply, p_vessel = [], []
    for i in range(int(round(0.6 / dt))):
        line.step(sig(i * dt), V15)
        p_supply.append(float(line.p_supply[0]))
        p_vessel.append(float(line.p[0]))
    p_supply, p_vessel = np.array(p_supply), np.array(p_vessel)
    # the fill's draw pulls the 130 in^3 plenum below its set point ...
    assert p_supply.min() < P90 - 5e3
    # ... so the vessel fills more slowly than from an ideal source ...
    i20 = int(round(0.02 / dt)) - 1
    assert p_vessel[i20] < ideal.p_pa[i20, 0]
    # ... and with the valve closed the regulator brings the plenum back to within its droop
    assert abs(p_supply[-1] - P90) < plenum.regulator_droop_pa


@pytest.mark.parametrize("tau", [0.0, 0.005])
def test_spool_state_keeps_its_batch_shape(tau):
    from pammorph_mj.physics.pneumatics.valve import spool_step
    u = spool_step(np.full(3, 4.8), 2.0, 1e-4, tau)
    assert u.shape == (3,)
    if tau == 0.0:
        assert np.all(u == 2.0)
    else:
        # first-order lag: one step covers 1 - exp(-dt/tau) of the way
        np.testing.assert_allclose(u, 4.8 - 2.8 * (1 - np.exp(-1e-4 / 0.005)), rtol=1e-12)


# --------------------------------------------------------------------------------------------
# the isothermal compressible tube against fluids (ChEDL) and its limits
# --------------------------------------------------------------------------------------------

def test_churchill_friction_factor_equals_fluids_and_is_continuous():
    fluids = pytest.importorskip("fluids")
    re = np.geomspace(10.0, 1e6, 60)
    got = _tubing.churchill_friction_factor(re)
    want = [fluids.friction.Churchill_1977(r, 0.0) for r in re]
    np.testing.assert_allclose(got, want, rtol=1e-12)
    # no jump anywhere: across Blasius's 2e4 switch and the laminar-turbulent transition
    for r0 in (2e3, 2.3e3, 4e3, 2e4):
        lo, hi = _tubing.churchill_friction_factor([r0 * (1 - 1e-9), r0 * (1 + 1e-9)])
        assert abs(hi - lo) / lo < 1e-7
    assert _tubing.churchill_friction_factor(100.0) == pytest.approx(0.64, rel=1e-9)   # 64/Re


@pytest.mark.parametrize("length_in", [4.0, 12.0, 24.0, 48.0])
def test_isothermal_tube_equals_fluids_isothermal_gas(length_in):
    fluids = pytest.importorskip("fluids")
    L, D = in_to_m(length_in), 0.00635
    tb = _tubing
    for p2 in np.linspace(1.0e5, 7.0e5, 7):
        for m in (2e-5, 3e-4, 3e-3, 1.5e-2):
            p_in, p_out = tb.isothermal_tube_pressures(np.array([m]), np.array([p2]), L, D, np.array([False]), AIR)
            if p_out[0] > p2:          # choked at the exit: fluids' formula needs the exit pressure
                assert p_out[0] == pytest.approx(m / (math.pi * D**2 / 4) * math.sqrt(AIR.rt), rel=1e-12)
            fd = float(tb.churchill_friction_factor(tb.reynolds(m, D, AIR)))
            # fluids refuses an exit exactly at its critical pressure (rounding): a hair above
            p_exit = p_out[0] * (1 + 1e-12) if p_out[0] > p2 else p_out[0]
            m_fl = fluids.isothermal_gas(p_in[0] / AIR.rt, fd, P1=p_in[0], P2=p_exit, L=L, D=D)
            assert m_fl == pytest.approx(m, rel=1e-5 if p_out[0] > p2 else 1e-8), (p2, m)
    for p1 in np.linspace(1.0e5, 7.0e5, 7):
        mc = float(tb.isothermal_choked_flow(p1, L, D, AIR))
        fd = float(tb.churchill_friction_factor(tb.reynolds(mc, D, AIR)))
        p_crit = fluids.P_isothermal_critical_flow(p1, fd, D, L)
        assert mc / (math.pi * D**2 / 4) * math.sqrt(AIR.rt) == pytest.approx(p_crit, rel=1e-10)
        # the exhaust branch at the choked flow ends at the critical pressure
        _, p_out = tb.isothermal_tube_pressures(np.array([mc * (1 - 1e-9)]), np.array([p1]), L, D, np.array([True]), AIR)
        assert p_out[0] == pytest.approx(p_crit, rel=1e-3)


def test_isothermal_path_flow_limits():
    tb = _tubing
    # a third of the valve's full area: the full area (3.7e-5 m^2 effective) exceeds the 1/4 in
    # bore, whose own isothermal choking (u = sqrt(R T)) then limits even a zero-length tube
    a = PRM.areas.in2[0] / 3
    # a zero-length tube is the orifice alone; a long tube passes less; no flow without a drop
    m0 = float(pn.mass_flow(a, 6e5, 2e5, AIR, PRM.orifice))
    for up in (False, True):
        m, dp, res, _ = tb.isothermal_flow(a, 6e5, 2e5, 1e-9, 0.00635, up, AIR, PRM.orifice)
        assert float(m) == pytest.approx(m0, rel=1e-6)
        m24, dp24, res24, _ = tb.isothermal_flow(a, 6e5, 2e5, in_to_m(24), 0.00635, up, AIR, PRM.orifice)
        assert float(m24) < m0 and float(dp24) > 0 and float(res24) < 1e-10
    m, _, _, _ = tb.isothermal_flow(a, 3e5, 3e5, in_to_m(24), 0.00635, True, AIR, PRM.orifice)
    assert float(m) == 0.0
    # the exhaust of a 24 in tube is bounded by its choked flow at low vessel pressure
    p_v = np.linspace(1.2e5, 2.0e5, 5)
    m_ex, _, _, _ = tb.isothermal_flow(np.full(5, a), p_v, np.full(5, AIR.p_atm_pa), in_to_m(24), 0.00635,
                                       np.ones(5, bool), AIR, PRM.orifice)
    assert np.all(m_ex <= tb.isothermal_choked_flow(p_v, in_to_m(24), 0.00635, AIR) * (1 + 1e-12))


def test_isothermal_line_mass_conserved_and_batch_equals_single():
    dt = 1e-4
    tubes = [pn.default_tube(in_to_m(L), "isothermal") for L in (4.0, 24.0)]
    line = pn.PneumaticLine(PRM, tubes, pn.Supply(P90), dt, n=2)
    line.reset(volume0_m3=V15)
    m_start, delivered = line.m.copy(), np.zeros(2)
    for i in range(800):
        u = 0.0 if i < 400 else 9.6
        fl = line.step(np.full(2, u), V15)
        delivered += dt * fl.valve_net
    np.testing.assert_allclose(line.m + line.mass_in_tube(), m_start + delivered, rtol=1e-12)
    single = pn.PneumaticLine(PRM, tubes[1], pn.Supply(P90), dt, n=1)
    single.reset(volume0_m3=V15)
    for i in range(800):
        single.step(0.0 if i < 400 else 9.6, V15)
    assert single.p[0] == pytest.approx(line.p[1], rel=1e-10)
