"""PAM braid friction as MuJoCo dry friction (frictionloss on the PAM tendons): its size from the
data files against Chou and Hannaford's 5 % of the blocked force (thesis §2.3.1), the SPTA's
quasi-static loop against the closed form, stability under noisy valve input and dt-halving."""

import numpy as np
import pytest

from pammorph_mj.core.units import kpa_gauge_to_pa, psig_to_pa
from pammorph_mj.experiments import cell_static
from pammorph_mj.models import cell, spta as spta_mod
from pammorph_mj.sim import cell as cell_sim
from pammorph_mj.sim import coupling

P90 = psig_to_pa(90.0)


def test_friction_values_are_five_percent_of_the_blocked_force():
    sp = spta_mod.load_params()
    assert sp.mechanics.pam_frictionloss_n == pytest.approx(0.05 * float(sp.pam.table.force(P90, 0.0)), abs=0.05)
    prm = cell.load_params()
    xt = cell.pam_table()
    assert prm.xframe.pam.braid_frictionloss_n == pytest.approx(0.05 * float(xt.force(P90, 0.0)), abs=0.05)
    # ... and they reach the compiled models, on the PAM tendons only
    m = cell.build_model(prm, skin="reduced")
    assert list(m.tendon_frictionloss) == [48.0, 48.0, 0.0]
    sim = coupling.SptaSimulation(psig_to_pa(30.0))
    fl = sim.model.tendon_frictionloss
    assert fl[sim.model.tendon("pam").id] == sp.mechanics.pam_frictionloss_n and np.count_nonzero(fl) == 1


def _spta_loop(dt_s=None, period_s=2.0):
    """Supply ramped 10 -> 90 -> 10 psig (triangle, ``period_s`` each way), valve fully open."""
    sim = coupling.SptaSimulation(psig_to_pa(10.0), physics_dt_s=dt_s)
    sim.reset(psig_to_pa(10.0))

    def valve(t):
        u = t / period_s
        sim.line.set_supply(sim.model, psig_to_pa(10.0 + 80.0 * (u if u <= 1.0 else 2.0 - u)))
        return 0.0

    h = sim.run(2.0 * period_s, valve, record_every=50)
    return sim, h.as_dict(), period_s


def _branch_eps(d, period_s, p_pa, rising):
    sel = d["time_s"] <= period_s if rising else d["time_s"] > period_s
    p, e = d["p_pa"][sel], d["eps"][sel]
    order = np.argsort(p)
    return float(np.interp(p_pa, p[order], e[order]))


@pytest.fixture(scope="module")
def spta_loop():
    return _spta_loop()


def test_spta_quasi_static_loop_width_is_the_closed_form_band(spta_loop):
    sim, d, period = spta_loop
    prm = sim.spta.params
    assert all(w.number == 0 for w in sim.data.warning)
    for psig in (30.0, 50.0, 70.0):
        p = psig_to_pa(psig)
        width = _branch_eps(d, period, p, False) - _branch_eps(d, period, p, True)
        band = (spta_mod.static_equilibrium_with_friction(p, prm, False)
                - spta_mod.static_equilibrium_with_friction(p, prm, True)) / prm.rest_length_m
        # measured (2 s ramps): 3.597e-3 vs 3.590e-3 at 30 psig, 3.538e-3 vs 3.532e-3 at 50
        assert band > 3e-3
        assert width == pytest.approx(band, rel=0.03), psig


def test_spta_loop_converges_when_the_step_is_halved(spta_loop):
    _, d, period = spta_loop
    _, d2, _ = _spta_loop(dt_s=0.5e-4)
    for psig in (30.0, 70.0):
        for rising in (True, False):
            a = _branch_eps(d, period, psig_to_pa(psig), rising)
            b = _branch_eps(d2, period, psig_to_pa(psig), rising)
            assert abs(a - b) < 2e-4, (psig, rising, a, b)


def test_no_mujoco_warning_under_noisy_valve_input_with_friction():
    rng = np.random.default_rng(7)
    volts = rng.uniform(0.0, 10.0, 500)
    sim = coupling.SptaSimulation(P90)
    h = sim.run(0.5, lambda t: float(volts[int(t / 0.001) % len(volts)]), record_every=10)
    assert all(w.number == 0 for w in sim.data.warning)
    assert np.ptp(h.as_dict()["eps"]) > 0.005
    prm = cell.load_params()
    cs = cell_sim.CellSimulation(prm, skin="reduced")
    cs.reset()
    hc = cs.run(0.8, lambda t: float(volts[int(t / 0.002) % len(volts)]), record_every=20)
    assert all(v == 0 for v in cs.warnings().values())
    assert np.ptp(hc.strain) > 0.05 and np.isfinite(hc.strain).all()


def test_cell_hysteresis_converges_when_the_step_is_halved():
    prm = cell.load_params()
    table = cell.pam_table()
    p_up = np.array([70.0, 345.0, 620.0])
    a = cell_static.sweep(prm, p_up, skin="reduced")
    b = cell_static.sweep(prm, p_up, physics_dt_s=0.5 * prm.numerics.timestep_s, skin="reduced")
    ha, hb = cell_static._hysteresis(a, 345.0), cell_static._hysteresis(b, 345.0)
    band = (cell.quasi_static_strain(prm, table, kpa_gauge_to_pa(345.0), branch="up")
            - cell.quasi_static_strain(prm, table, kpa_gauge_to_pa(345.0), branch="down"))
    assert ha == pytest.approx(hb, abs=1e-3)
    assert ha == pytest.approx(band, abs=2e-3)
