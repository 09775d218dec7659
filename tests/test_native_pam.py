"""The native actuator plugins ``pammorph.pam`` and ``pammorph.spring`` (native/, issue 11).

Every physics test compares the plugin with something independent of it: the numpy/Python
reference (tests/reference_coupling.py: ``PneumaticLine``, ``PamTable.lookup`` and
``spring.spring_force`` between ``mj_step1`` and ``mj_step2``; ``CellSimulation`` for the tee),
a serial loop, a restored state, a finer time step, or ``spring.spring_force``.
"""

from __future__ import annotations

import dataclasses
import math
import threading

import mujoco
import mujoco.batch
import mujoco.rollout
import numpy as np
import pytest

from reference_coupling import ReferenceCell, ReferenceSpta
from pammorph_mj.core.errors import ParameterError
from pammorph_mj.models import pam_actuator as pa, spta
from pammorph_mj.physics import spring
from pammorph_mj.sim import cell as cell_sim
from pammorph_mj.physics import pam as pam_mod, pneumatics as pn
from pammorph_mj.core import plugins, units

P90 = units.psig_to_pa(90.0)
IN = units.in_to_m
REL_TOL = 1e-9   # plugin vs reference, relative pressure error, every step




@pytest.fixture(scope="module")
def base():
    return pn.load_params()


def test_registered_and_idempotent():
    assert plugins.registered()
    first = plugins.register()
    assert plugins.register() == first          # a second registration is a no-op
    mujoco.mj_loadPluginLibrary(str(first))     # even through MuJoCo itself
    assert plugins.library_path() == first


# --------------------------------------------------------------------------------------------
# helpers: the reference (Python coupling) and the plugin model on the same inputs
# --------------------------------------------------------------------------------------------

def run_plugin(model, data, line, valve, n_steps, sub, pressures=True):
    """Steps as SptaSimulation.run does: the valve signal is sampled every ``sub`` steps at the
    time since the start; returns the pressure after every step (index 0: the start)."""
    dt = model.opt.timestep
    out = np.empty(n_steps + 1)
    out[0] = line.pressure_pa(data)
    a = line.supply_actuator
    for k in range(n_steps):
        if k % sub == 0:
            data.ctrl[a] = valve(k * dt)
        mujoco.mj_step(model, data)
        out[k + 1] = line.pressure_pa(data)
    return out


def spta_case(valve, duration_s, *, tube, params=None, p0=None, supply_pa=P90, spta_params=None,
              timestep_s=None, drop_dvolume=False, plugin_params=None, config=None):
    """(reference pressures, plugin pressures, reference plate x, plugin plate x).

    ``plugin_params`` (default ``params``) builds the plugin line; ``config`` overrides some of
    its attributes."""
    params = params if params is not None else pn.load_params()
    sp = spta_params if spta_params is not None else spta.load_params()
    ref = ReferenceSpta(supply_pa, spta_params=sp, pneumatic_params=params, tube=tube, timestep_s=timestep_s)
    ref.reset(p0)
    x0 = ref.data.qpos.copy()
    p_ref, x_ref = ref.run(duration_s, valve)
    spec = spta.spta_spec(sp, pneumatic_params=plugin_params or params, tube=tube, supply=supply_pa,
                        timestep_s=ref.dt)
    inst = [p for p in spec.plugins if p.name == "pam_line"][0]
    cfg = {**inst.config, **(config or {})}
    if drop_dvolume:   # the plugin takes dV/deps by finite differences of V, as PamTable does
        del cfg["pam_dvolume"]
    inst.config = cfg
    model = spec.compile()
    data = mujoco.MjData(model)
    mujoco.mj_resetDataKeyframe(model, data, model.key("home").id)
    data.qpos[:] = x0
    mujoco.mj_forward(model, data)
    line = pa.PamLine(model)
    line.set_state(data, ref.p_atm_pa if p0 is None else p0)
    sub = int(round(ref.control_dt_s / ref.dt))
    n = len(p_ref) - 1
    xs = np.empty(n + 1)
    xs[0] = data.qpos[0]
    ps = np.empty(n + 1)
    ps[0] = line.pressure_pa(data)
    for k in range(n):
        if k % sub == 0:
            data.ctrl[line.supply_actuator] = valve(k * ref.dt)
        mujoco.mj_step(model, data)
        ps[k + 1] = line.pressure_pa(data)
        xs[k + 1] = data.qpos[0]
    assert line.out_of_table_steps(data) == 0
    return p_ref, ps, x_ref, xs


def rel_err(ref, got):
    return float(np.max(np.abs(got - ref) / ref))


def tube(length_in, loss="fv13", **kw):
    return pn.default_tube(IN(length_in), loss, inflow_regime="turbulent", exhaust_regime="turbulent", **kw)


sine = lambda f, amp=4.0: (lambda t: 4.8 + amp * math.sin(2 * math.pi * f * t))


def square(f):
    return lambda t: 0.5 if math.sin(2 * math.pi * f * t) >= 0 else 9.5


def triangle(f, amp):
    return lambda t: 4.8 + amp * (2.0 / math.pi) * math.asin(math.sin(2 * math.pi * f * t))


# --------------------------------------------------------------------------------------------
# plugin vs the numpy reference
# --------------------------------------------------------------------------------------------

CASES = {
    # name: (valve, duration, tube, params overrides, p0)
    "fill_3in_fv13": (lambda t: 0.0, 0.06, tube(3.0), {}, None),
    "exhaust_3in_fv13": (lambda t: 10.0, 0.06, tube(3.0), {}, P90),
    "sine15_24in_fv13": (sine(15.0), 0.1, tube(24.0), {}, None),
    "sine7_24in_fv13_laminar_exhaust": (sine(7.0), 0.1, pn.default_tube(IN(24.0), "fv13"), {}, None),
    "sine15_24in_fv7": (sine(15.0), 0.1, tube(24.0, "fv7"), {}, None),
    "square10_24in_none": (square(10.0), 0.1, tube(24.0, "none"), {}, None),
    "fill_exhaust_24in_energy": (lambda t: 0.0 if t < 0.03 else 10.0, 0.07, tube(24.0), {"model": "energy"}, None),
    "sine15_3in_energy": (sine(15.0), 0.08, tube(3.0), {"model": "energy"}, None),
    "sine20_3in_spool5ms": (sine(20.0), 0.06, tube(3.0), {"spool": 0.005}, None),
    "triangle_deadband_thesis_law": (triangle(5.0, 1.2), 0.1, tube(3.0), {"law": "thesis"}, P90 - 2e5),
    "sine15_24in_iso6358": (sine(15.0), 0.06, tube(24.0), {"law": "iso6358"}, None),
    "fill_48in_isothermal": (lambda t: 0.0, 0.06, tube(48.0, "isothermal"), {}, None),
    "exhaust_24in_isothermal": (lambda t: 10.0, 0.06, tube(24.0, "isothermal"), {}, P90),
    "sine15_24in_isothermal": (sine(15.0), 0.1, tube(24.0, "isothermal"), {}, None),
}


def case_params(over):
    law = over.get("law")
    params = pn.load_params(law=law, spool_time_constant_s=over.get("spool", 0.0))
    if "model" in over:
        params = dataclasses.replace(params, chamber=dataclasses.replace(params.chamber, model=over["model"]))
    return params


@pytest.mark.parametrize("name", sorted(CASES))
def test_spta_plugin_equals_reference(name):
    valve, duration, tb, over, p0 = CASES[name]
    params = case_params(over)
    ref, got, x_ref, x_got = spta_case(valve, duration, tube=tb, params=params, p0=p0)
    assert np.ptp(ref) > 1e4, "the case must move the pressure"
    err = rel_err(ref, got)
    assert err <= REL_TOL, f"{name}: max relative pressure error {err:.3g}"
    assert np.max(np.abs(x_got - x_ref)) <= 1e-9 * max(np.ptp(x_ref), 1e-6)


def test_port_4_reads_the_port_4_tables(base):
    """Port 4 of the plugin with the tables as they are equals port 2 of the reference with the
    port-2 and port-4 columns swapped (the 5/3 valve's other working port)."""
    a = base.areas
    swapped = dataclasses.replace(base, areas=pn.ValveAreas(a.voltage_v, a.in4, a.ex4, a.in2, a.ex2, a.deadband_v))
    ref, got, _, _ = spta_case(sine(15.0, 4.5), 0.06, tube=tube(3.0), params=swapped,
                               plugin_params=base, config={"port": "4"})
    assert np.ptp(ref) > 1e5
    assert rel_err(ref, got) <= REL_TOL


def test_measured_table_finite_difference_derivative(tmp_path):
    """A table read from CSV without dV/deps: the plugin's np.gradient port equals PamTable's."""
    sp = spta.load_params()
    f_csv, v_csv = tmp_path / "f.csv", tmp_path / "v.csv"
    sp.pam.table.to_csv(f_csv, v_csv)
    loaded = pam_mod.PamTable.from_csv(f_csv, v_csv)
    assert not np.array_equal(loaded.dvolume_deps_m3, sp.pam.table.dvolume_deps_m3)  # really differenced
    sp2 = dataclasses.replace(sp, pam=dataclasses.replace(sp.pam, table=loaded))
    ref, got, _, _ = spta_case(sine(12.0), 0.08, tube=tube(3.0), spta_params=sp2, drop_dvolume=True)
    assert rel_err(ref, got) <= REL_TOL


def test_cell_tee_two_pams_equals_reference():
    """The cell: one valve port, a tee, two PAMs (shared pressure, summed volume, eta F each):
    CellSimulation (plugin, one loop) against the former Python coupling (tests/reference_coupling)."""
    sim = cell_sim.CellSimulation(skin="reduced")   # the reference coupling has the one skin tendon
    sim.reset()
    valve = lambda t: 0.0 if t < 0.04 else (10.0 if t < 0.07 else 4.8)
    hist = sim.run(0.1, valve)
    ref = ReferenceCell(sim.supply_pa)
    ref.reset()
    ps, xs = ref.run(0.1, valve)
    line = sim.line
    assert len(line.actuators) == 2 and sim.model.actuator_actnum[line.actuators[1]] == 0
    assert line.force_scale == sim.params.mechanism.efficiency
    assert np.ptp(hist.p_pa) > 3e5 and np.ptp(hist.extension_m) > 0.03
    assert rel_err(ps, hist.p_pa) <= REL_TOL
    assert np.max(np.abs(xs - hist.extension_m)) <= 1e-9 * np.ptp(hist.extension_m)
    # the tension on each tendon is eta F(p, eps) of that PAM
    mujoco.mj_forward(sim.model, sim.data)
    p = line.pressure_pa(sim.data)
    for a, e in zip(line.actuators, line.contractions(sim.data)):
        assert sim.data.actuator_force[a] == pytest.approx(line.force_scale * sim.table.lookup(p, float(e))[0],
                                                           rel=1e-12)


def test_mass_conservation_and_energy_model_temperature():
    """Eq. 4 integrates the mass delivered; the energy model keeps P V = m R T_g exactly, and a
    closed line (neutral valve with zero leak) holds its mass."""
    params = case_params({"model": "energy"})
    ref, got, _, _ = spta_case(lambda t: 0.0, 0.03, tube=tube(3.0), params=params)
    assert rel_err(ref, got) <= REL_TOL
    # temperature after an adiabatic fill is above the supply temperature (T_g = P V / (m R))
    model = spta.spta_spec(pneumatic_params=params, tube=tube(3.0)).compile()
    data = mujoco.MjData(model)
    mujoco.mj_resetDataKeyframe(model, data, 0)
    mujoco.mj_forward(model, data)
    line = pa.PamLine(model)
    t_start = line.pressure_pa(data) * (line.volume_m3(data) + line.tube.volume_m3) / (
        line.mass_kg(data) * line.air.gas_constant_j_per_kg_k)
    assert t_start == pytest.approx(line.air.temperature_k, rel=1e-12)
    data.ctrl[0] = 0.0
    mujoco.mj_step(model, data, 300)
    mujoco.mj_forward(model, data)
    t_gas = line.pressure_pa(data) * (line.volume_m3(data) + line.tube.volume_m3) / (
        line.mass_kg(data) * line.air.gas_constant_j_per_kg_k)
    assert t_gas > line.air.temperature_k + 20.0


# --------------------------------------------------------------------------------------------
# state: get/set, batch, rollout, integrators, threads
# --------------------------------------------------------------------------------------------

@pytest.fixture(scope="module")
def spta24():
    """The SPTA with a 24 in fv13 tube (delay line of 18 steps)."""
    model = spta.spta_spec(tube=tube(24.0)).compile()
    return model


FULL = mujoco.mjtState.mjSTATE_FULLPHYSICS


def get_state(model, data, spec=FULL):
    s = np.empty(mujoco.mj_stateSize(model, spec))
    mujoco.mj_getState(model, data, s, spec)
    return s


def test_state_layout(spta24):
    line = pa.PamLine(spta24)
    assert line.layout.delay_steps == 18 and line.layout.na == 6
    assert spta24.na == 6 and spta24.npluginstate == 1 + 1 + 2 * 18


def test_get_set_state_bit_identical(spta24):
    m = spta24
    d = mujoco.MjData(m)
    mujoco.mj_resetDataKeyframe(m, d, 0)
    sig = sine(15.0)
    for k in range(400):           # mid-run: delay line full, fv13 warm starts set
        d.ctrl[0] = sig(d.time)
        mujoco.mj_step(m, d)
    saved = get_state(m, d)
    assert np.any(saved[-(2 + 2 * 18):] != 0.0)
    traj = []
    for k in range(200):
        d.ctrl[0] = sig(d.time)
        mujoco.mj_step(m, d)
        traj.append(get_state(m, d))
    mujoco.mj_setState(m, d, saved, FULL)
    for k in range(200):
        d.ctrl[0] = sig(d.time)
        mujoco.mj_step(m, d)
        assert np.array_equal(get_state(m, d), traj[k]), f"step {k} differs after mj_setState"


def test_batch_equals_serial_with_per_sim_supply(spta24):
    m = spta24
    line = pa.PamLine(m)
    supplies = np.array([units.psig_to_pa(p) for p in (30.0, 60.0, 90.0, 45.0, 75.0)])
    n, nstep = len(supplies), 300
    b = mujoco.batch.Batch(m, n, nthread=2)
    dynprm = b.expand("actuator_dynprm")        # nsim x nu x mjNDYN, applied before each call
    dynprm[:, line.supply_actuator, 0] = supplies
    b.reset(keyframe=0)
    ctrl = b.bind("ctrl")
    act = b.bind("act")
    sig = sine(15.0)
    for k in range(nstep):
        ctrl[:, 0] = sig(k * m.opt.timestep)
        b.step()
    batch_act = np.array(act)
    serial = []
    for i, ps in enumerate(supplies):
        mi = spta.spta_spec(tube=tube(24.0), supply=float(ps)).compile()
        di = mujoco.MjData(mi)
        mujoco.mj_resetDataKeyframe(mi, di, 0)
        for k in range(nstep):
            di.ctrl[0] = sig(k * mi.opt.timestep)
            mujoco.mj_step(mi, di)
        serial.append(di.act.copy())
    assert np.array_equal(batch_act, np.array(serial))
    # the supply matters: different pressures
    assert len(set(np.round(batch_act[:, 0], 3))) == n


def test_rollout_equals_serial_with_per_sim_supply(spta24):
    m = spta24
    line = pa.PamLine(m)
    models = []
    for p in (40.0, 90.0):
        mi = spta.spta_spec(tube=tube(24.0), supply=units.psig_to_pa(p)).compile()
        models.append(mi)
    d0 = mujoco.MjData(m)
    mujoco.mj_resetDataKeyframe(m, d0, 0)
    init = get_state(m, d0)
    nstep = 250
    sig = sine(15.0)
    ctrl = np.array([[sig(k * m.opt.timestep), 0.0] for k in range(nstep)])[None].repeat(2, 0)
    datas = [mujoco.MjData(m) for _ in range(2)]
    states, _ = mujoco.rollout.rollout(models, datas, np.stack([init, init]), ctrl)
    for i, mi in enumerate(models):
        di = mujoco.MjData(mi)
        mujoco.mj_setState(mi, di, init, FULL)
        for k in range(nstep):
            di.ctrl[:] = ctrl[i, k]
            mujoco.mj_step(mi, di)
            assert np.array_equal(get_state(mi, di), states[i, k]), f"sim {i} step {k}"
    # a rollout from the same initial state twice: nothing leaks between rollouts
    states2, _ = mujoco.rollout.rollout(models, datas, np.stack([init, init]), ctrl)
    assert np.array_equal(states, states2)
    assert line.pressure_pa(d0) == line.p0_pa


def _frictionless_spta():
    """The SPTA's parameters without the PAM's braid friction: the smooth model, for the
    integrators' order and the frictionless static equilibrium (tests/test_braid_friction.py
    checks the friction)."""
    params = spta.load_params()
    return dataclasses.replace(params, mechanics=dataclasses.replace(params.mechanics, pam_frictionloss_n=0.0))


def _fill_at(integrator, dt, t_end=0.02):
    tb = pn.default_tube(0.4e-3 * pn.Air().speed_of_sound_m_s, "fv13")   # L/c = 0.4 ms: whole steps
    spec = spta.spta_spec(_frictionless_spta(), tube=tb, timestep_s=dt)
    spec.option.integrator = integrator
    m = spec.compile()
    d = mujoco.MjData(m)
    mujoco.mj_resetDataKeyframe(m, d, 0)
    line = pa.PamLine(m)
    d.ctrl[0] = 2.0
    mujoco.mj_step(m, d, int(round(t_end / dt)))
    return line.pressure_pa(d), float(d.qpos[0])


INTEGRATORS = {"Euler": mujoco.mjtIntegrator.mjINT_EULER, "implicitfast": mujoco.mjtIntegrator.mjINT_IMPLICITFAST,
               "RK4": mujoco.mjtIntegrator.mjINT_RK4}


def test_integrators_converge_to_one_fill():
    """Euler, implicitfast and RK4 approach one fill as dt halves, at first order (the valve
    flows and the delay line are first-order in dt for every integrator)."""
    dts = [1e-4, 5e-5, 2.5e-5, 1.25e-5]
    res = {name: np.array([_fill_at(i, dt) for dt in dts]) for name, i in INTEGRATORS.items()}
    # common limit: Richardson (order 1) on the finest pair of each, averaged
    limits = {name: 2 * r[-1] - r[-2] for name, r in res.items()}
    lim = np.mean(list(limits.values()), axis=0)
    for name, r in res.items():
        err = np.abs(r[:, 0] - lim[0])
        orders = np.log2(err[:-1] / err[1:])
        assert np.all(err[1:] < err[:-1]), f"{name}: pressure error does not fall with dt: {err}"
        assert 0.7 < orders[-1] < 1.4, f"{name}: order {orders}"
        assert err[-1] / lim[0] < 2e-3
    spread = max(abs(limits[a][0] - limits[b][0]) for a in limits for b in limits) / lim[0]
    assert spread < 2e-4, f"the integrators' limits differ by {spread:.2g}"


def test_two_threads_equal_sequential(spta24):
    m = spta24
    sigs = [sine(15.0), square(10.0)]

    def run(sig, out, i):
        d = mujoco.MjData(m)
        mujoco.mj_resetDataKeyframe(m, d, 0)
        for k in range(1500):
            d.ctrl[0] = sig(k * m.opt.timestep)
            mujoco.mj_step(m, d)
        out[i] = get_state(m, d)

    seq = [None, None]
    for i, s in enumerate(sigs):
        run(s, seq, i)
    par = [None, None]
    threads = [threading.Thread(target=run, args=(s, par, i)) for i, s in enumerate(sigs)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert np.array_equal(seq[0], par[0]) and np.array_equal(seq[1], par[1])
    assert not np.array_equal(seq[0], seq[1])


# --------------------------------------------------------------------------------------------
# the spring plugin
# --------------------------------------------------------------------------------------------

def test_spring_plugin_equals_spring_force():
    params = spta.load_params()
    m = spta.spta_spec(params).compile()
    d = mujoco.MjData(m)
    aid = m.actuator(spta.SPRING_ACTUATOR).id
    c = params.spring
    s_pts = np.concatenate([np.linspace(-0.002, 0.01, 601), [0.0, c.knee_start_m, c.knee_end_m]])
    x = s_pts - params.extension_at_zero_m
    got = np.empty_like(x)
    for i, xi in enumerate(x):
        d.qpos[0] = xi
        mujoco.mj_forward(m, d)
        got[i] = d.actuator_force[aid]
    want = spring.spring_force(params.extension_at_zero_m + x, c)
    assert np.max(np.abs(got - want)) <= 1e-12 * np.max(want)
    assert np.all(got[x + params.extension_at_zero_m < 0] == 0.0)
    # Eq. 3: the springs pull the plate down (gear -1 on the slide), the PAM lifts it
    d.qpos[0] = 0.002
    mujoco.mj_forward(m, d)
    f_pam = d.actuator_force[m.actuator(spta.PAM_ACTUATOR).id]
    assert d.actuator_force[aid] > 100.0
    assert d.qfrc_actuator[0] == pytest.approx(f_pam - d.actuator_force[aid], rel=1e-12)


def test_spring_plugin_on_a_tendon_and_no_python_per_step():
    """The SPTA model steps without any Python callback: nothing is installed, and the plate
    lifts under pressure to the static equilibrium of Eq. 3."""
    assert mujoco.get_mjcb_control() is None
    params = _frictionless_spta()
    m = spta.spta_spec(params, supply=P90).compile()
    d = mujoco.MjData(m)
    mujoco.mj_resetDataKeyframe(m, d, 0)
    d.ctrl[0] = 0.0
    mujoco.mj_step(m, d, 5000)     # 0.5 s open to the 90 psig supply
    line = pa.PamLine(m)
    assert line.pressure_pa(d) == pytest.approx(P90, rel=1e-6)
    assert float(d.qpos[0]) == pytest.approx(spta.static_equilibrium(line.pressure_pa(d), params), abs=2e-7)


# --------------------------------------------------------------------------------------------
# configuration errors and the table files
# --------------------------------------------------------------------------------------------

def _compile_with(**changes):
    spec = spta.spta_spec()
    inst = [p for p in spec.plugins if p.name == "pam_line"][0]
    cfg = dict(inst.config)
    for k, v in changes.items():
        if k == "dynprm":
            spec.actuator(spta.PAM_ACTUATOR).dynprm = v
        elif k == "actdim":
            spec.actuator(spta.PAM_ACTUATOR).actdim = v
            spec.key("home").act = [0.0] * v
        elif v is None:
            cfg.pop(k)
        else:
            cfg[k] = v
    inst.config = cfg
    spec.compile()


@pytest.mark.parametrize("changes, message", [
    ({"tube_length": "-0.1"}, r"attribute tube_length=-0.1.* outside the allowed range \[0, 20\] m"),
    ({"tube_loss": "fv9"}, r"attribute tube_loss='fv9' is not one of: none, fv7, fv13, isothermal"),
    ({"gamma": "abc"}, r"attribute gamma='abc' is not a finite number"),
    ({"force_scale": "1.5"}, r"attribute force_scale=1.5 is outside the allowed range \(0, 1\]"),
    ({"spool_tau": "-1"}, r"attribute spool_tau=-1 is outside the allowed range \[0, 1\] s"),
    ({"rest_length": None}, r"attribute rest_length is required"),
    ({"valve_areas": "/nonexistent/areas.csv"},
     r"attribute valve_areas: '/nonexistent/areas.csv' is neither a <custom><text> element of the model nor a readable file"),
    ({"dynprm": [5e4] + [0] * 9}, r"dynprm\[0\] is the supply pressure .* outside the allowed range"),
    ({"actdim": 3}, r"actuator 'pam_pull' needs actdim=\"6\" \(got 3\)"),
    ({"port": "3"}, r"attribute port='3' is not one of: 2, 4"),
])
def test_bad_attributes_fail_compilation_naming_them(changes, message):
    with pytest.raises(ValueError, match=message):
        _compile_with(**changes)


def test_bad_spring_attribute():
    spec = spta.spta_spec()
    inst = [p for p in spec.plugins if p.plugin_name == plugins.SPRING_PLUGIN][0]
    inst.config = {**inst.config, "k_final": "1e9"}
    with pytest.raises(ValueError, match=r"pammorph.spring .*attribute k_final=1000000000 is outside"):
        spec.compile()


def test_tables_inside_the_model_round_trip(base):
    """The tables as the model's text elements read back to the same doubles."""
    table = spta.load_params().pam.table
    spec = spta.spta_spec()
    model = spec.compile()
    for key, arr in (("pam_force", table.force_n), ("pam_volume", table.volume_m3),
                     ("pam_dvolume", table.dvolume_deps_m3)):
        p, e, v = pam_mod.read_grid_text(pa.model_text(model, f"pam_line.{key}"))
        assert np.array_equal(p, table.p_pa) and np.array_equal(e, table.eps) and np.array_equal(v, arr)
    line = pa.PamLine(model)
    assert np.array_equal(line.table.force_n, table.force_n)


def test_a_table_may_be_a_csv_file(tmp_path):
    """An attribute naming no text element of the model is a CSV path (a hand-written model)."""
    spec = spta.spta_spec()
    inst = [p for p in spec.plugins if p.name == "pam_line"][0]
    path = tmp_path / "areas.csv"
    path.write_text(pa.model_text(spec.compile(), "pam_line.valve_areas"))
    inst.config = {**inst.config, "valve_areas": str(path)}
    spec.delete(spec.text("pam_line.valve_areas"))
    m = spec.compile()
    assert mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_TEXT, "pam_line.valve_areas") < 0
    d = mujoco.MjData(m)
    mujoco.mj_resetDataKeyframe(m, d, 0)
    d.ctrl[0] = 1.0
    mujoco.mj_step(m, d, 300)
    assert pa.PamLine(m).pressure_pa(d) > 2e5


def test_model_file_alone_describes_the_actuator(tmp_path):
    """The spec saved as exact MJCF recompiles, without any other file, to the same model:
    same plugin configuration and tables, bit-identical steps."""
    from pammorph_mj import model_files
    spec = spta.spta_spec(tube=tube(24.0))
    m1 = spec.compile()
    xml = model_files.exact_xml(spec)
    assert 'plugin="pammorph.pam"' in xml and 'name="pam_line.pam_force"' in xml
    (tmp_path / "spta_plugin.xml").write_text(xml)
    m2 = mujoco.MjModel.from_xml_path(str(tmp_path / "spta_plugin.xml"))
    out = []
    for m in (m1, m2):
        d = mujoco.MjData(m)
        mujoco.mj_resetDataKeyframe(m, d, 0)
        d.ctrl[0] = 1.0
        mujoco.mj_step(m, d, 300)
        out.append((pa.PamLine(m).pressure_pa(d), d.qpos.copy(), d.act.copy()))
    assert np.array_equal(m1.plugin_attr, m2.plugin_attr)
    assert np.array_equal(m1.text_data, m2.text_data)
    assert np.array_equal(m1.actuator_dynprm, m2.actuator_dynprm) and m1.na == m2.na
    assert out[0][0] == out[1][0] and out[0][0] > 2e5
    assert np.array_equal(out[0][1], out[1][1]) and np.array_equal(out[0][2], out[1][2])


def test_plenum_supply_is_refused():
    spec = spta.build_spec()
    with pytest.raises(ParameterError, match="ideal supply only"):
        pa.add_pam_line(spec, ["pam"], params=pn.load_params(), tube=tube(3.0),
                        supply=pn.Supply(P90, kind="plenum"), table=spta.load_params().pam.table,
                        rest_length_m=0.1, active_length_m=0.1)
