"""Tests of pammorph_mj.control against hand computations and closed forms."""

import math

import numpy as np
import pytest
import scipy.signal
from numpy.testing import assert_allclose, assert_array_equal
from scipy.optimize import brentq

from pammorph_mj import control as c
from pammorph_mj.core.errors import ParameterError


# ---------------------------------------------------------------------------------------------
# simulated plants (closed-loop P control from a unit step; y(0) = 0)


def simulate_triple_lag(kp, dt=0.01, t_end=40.0):
    """G(s) = 1 / (s + 1)^3 under u = kp (1 - y), RK4 with plain floats."""
    x1 = x2 = x3 = 0.0
    n = int(round(t_end / dt))
    ys = np.empty(n + 1)
    ys[0] = 0.0

    def f(a, b, y):
        return kp * (1.0 - y) - a, a - b, b - y

    h = dt
    for k in range(n):
        a1 = f(x1, x2, x3)
        a2 = f(x1 + 0.5 * h * a1[0], x2 + 0.5 * h * a1[1], x3 + 0.5 * h * a1[2])
        a3 = f(x1 + 0.5 * h * a2[0], x2 + 0.5 * h * a2[1], x3 + 0.5 * h * a2[2])
        a4 = f(x1 + h * a3[0], x2 + h * a3[1], x3 + h * a3[2])
        x1 += h / 6.0 * (a1[0] + 2.0 * a2[0] + 2.0 * a3[0] + a4[0])
        x2 += h / 6.0 * (a1[1] + 2.0 * a2[1] + 2.0 * a3[1] + a4[1])
        x3 += h / 6.0 * (a1[2] + 2.0 * a2[2] + 2.0 * a3[2] + a4[2])
        ys[k + 1] = x3
    return np.arange(n + 1) * dt, ys


DELAY_T_S, DELAY_L_S = 1.0, 0.5


def simulate_delay_lag(kp, dt=2e-3, t_end=30.0):
    """G(s) = exp(-L s) / (T s + 1), exact ZOH step of the lag, delay as a sample buffer."""
    nd = int(round(DELAY_L_S / dt))
    a = math.exp(-dt / DELAY_T_S)
    n = int(round(t_end / dt))
    buf = [0.0] * nd
    y = 0.0
    ys = np.empty(n + 1)
    ys[0] = 0.0
    for k in range(n):
        buf.append(kp * (1.0 - y))
        y = a * y + (1.0 - a) * buf[k]
        ys[k + 1] = y
    return np.arange(n + 1) * dt, ys


def first_order_sine_response(t, freq_hz, tau_s):
    """Exact y of tau y' + y = sin(w t), y(0) = 0 (steady state plus the decaying transient)."""
    w = 2.0 * np.pi * freq_hz
    wt = w * tau_s
    return (np.sin(w * t) - wt * np.cos(w * t) + wt * np.exp(-t / tau_s)) / (1.0 + wt * wt)


# ---------------------------------------------------------------------------------------------
# PID law


def test_pi_steps_equal_hand_computation():
    # constant error 0.1 m, kp = 2 V/m, ki = 10 V/(m s), dt = 0.01 s:
    # u_k = kp e + k ki dt e = 0.2 + 0.01 k
    p = c.PIDParams(kp=2.0, ki=10.0, kd=0.0, dt_s=0.01, direction=1)
    s = c.pid_initial_state(1)
    out = []
    for _ in range(3):
        v, s = c.pid_step(p, s, 0.1, 0.0)
        out.append(v[0])
    assert_allclose(out, [5.0, 5.01, 5.02], rtol=0, atol=1e-12)
    # the lead's plant: direction -1 mirrors about the bias
    p = p.replace(direction=-1)
    s = c.pid_initial_state(1)
    out = []
    for _ in range(3):
        v, s = c.pid_step(p, s, 0.1, 0.0)
        out.append(v[0])
    assert_allclose(out, [4.6, 4.59, 4.58], rtol=0, atol=1e-12)


def test_pid_steps_equal_hand_computation():
    # r = 0, y = 0, 0.01, 0.03; kp 2, ki 10, kd 0.05, tau 0.01, dt 0.01 (backward Euler D):
    # k=0: primed, D=0, u=0                    -> v 4.8,    I=0
    # k=1: D=(0.01*0 - 0.05*0.01)/0.02=-0.025, P=-0.02, u=-0.045  -> v 4.755, I=-0.001
    # k=2: D=(0.01*-0.025 - 0.05*0.02)/0.02=-0.0625, P=-0.06, u=-0.1235 -> v 4.6765
    p = c.PIDParams(kp=2.0, ki=10.0, kd=0.05, dt_s=0.01, derivative_tau_s=0.01, direction=1)
    s = c.pid_initial_state(1)
    out = []
    for y in (0.0, 0.01, 0.03):
        v, s = c.pid_step(p, s, 0.0, y)
        out.append(v[0])
    assert_allclose(out, [4.8, 4.755, 4.6765], rtol=0, atol=1e-12)
    assert_allclose(s.integral_v, [-0.001 - 0.003], atol=1e-15)
    assert_allclose(s.derivative_v, [-0.0625], atol=1e-15)


def test_derivative_acts_on_measurement_only():
    p = c.PIDParams(kp=0.0, ki=0.0, kd=1.0, dt_s=0.001, derivative_tau_s=0.01, direction=1)
    s = c.pid_initial_state(1)
    v0, s = c.pid_step(p, s, 0.0, 0.0)
    v1, s = c.pid_step(p, s, 0.5, 0.0)   # reference step, measurement still
    assert v0[0] == v1[0] == 4.8


def test_derivative_filter_ramp_response():
    # y = a t, D(s) = -kd s / (1 + tau s): discrete D_k = -kd a (1 - beta^k), beta = tau/(tau+dt);
    # the continuous response is -kd a (1 - exp(-t/tau)), backward Euler is within kd a h/2.
    kd, tau, dt, a = 0.5, 0.02, 1e-3, 1.0
    p = c.PIDParams(kp=0.0, ki=0.0, kd=kd, dt_s=dt, derivative_tau_s=tau, direction=1)
    s = c.pid_initial_state(1)
    k = np.arange(200)
    out = np.empty(k.size)
    for i in k:
        v, s = c.pid_step(p, s, 0.0, a * i * dt)
        out[i] = v[0] - p.bias_v
    beta = tau / (tau + dt)
    assert_allclose(out, -kd * a * (1.0 - beta**k), rtol=0, atol=1e-12)
    assert_allclose(out, -kd * a * (1.0 - np.exp(-k * dt / tau)), rtol=0,
                    atol=kd * a * 0.5 * dt / tau)
    assert out[-1] == pytest.approx(-kd * a, rel=1e-4)


def test_derivative_tau_from_n():
    assert c.derivative_tau_from_n(kp=4.0, kd=0.2, n=10.0) == pytest.approx(0.005)


def test_output_is_saturated():
    p = c.PIDParams(kp=1e4, ki=1e3, kd=10.0, dt_s=1e-3, derivative_tau_s=1e-3)
    s = c.pid_initial_state(4)
    rng = np.random.default_rng(1)
    for _ in range(200):
        v, s = c.pid_step(p, s, rng.normal(size=4), rng.normal(size=4))
        assert np.all(v >= 0.0) and np.all(v <= 10.0)
    v, s = c.pid_step(p, s, [1.0, -1.0, 1.0, -1.0], [0.0, 0.0, 0.0, 0.0])
    assert_array_equal(v, [0.0, 10.0, 0.0, 10.0])   # direction -1: positive error -> low voltage


def _windup_run(antiwindup):
    """PI (kp 1, ki 100, Ti = 0.01 s) saturated high for 2 s with e = +1, then e = -0.1."""
    p = c.PIDParams(kp=1.0, ki=100.0, kd=0.0, dt_s=1e-3, direction=1, antiwindup=antiwindup)
    s = c.pid_initial_state(1)
    for _ in range(2000):
        v, s = c.pid_step(p, s, 1.0, 0.0)
    assert v[0] == 10.0
    integral_at_flip = s.integral_v[0]
    after = []
    for _ in range(1000):
        v, s = c.pid_step(p, s, 0.0, 0.1)
        after.append(v[0])
    return p, integral_at_flip, np.array(after)


def test_back_calculation_bounds_integrator_and_releases_at_once():
    p, integral, after = _windup_run("back-calculation")
    # equilibrium of I += ki dt e + dt/Tt (u_sat - u): u - u_sat = Tt ki e, so
    # I = u_sat - kp e + Tt ki e = 5.2 - 1 + 0.01 * 100 = 5.2 V
    assert p.tracking_time_s == pytest.approx(0.01)
    assert integral == pytest.approx(5.2 - 1.0 + 0.01 * 100.0, abs=1e-9)
    assert after[0] < 10.0   # u = -0.1 + 5.2 = 5.1 < 5.2: out of saturation on the first sample


def test_clamping_freezes_integrator_and_releases_at_once():
    p, integral, after = _windup_run("clamping")
    # frozen at the first sample that saturated: 4.2 < I <= 4.2 + ki dt e
    assert 4.2 - 1e-9 <= integral <= 4.2 + 0.1 + 1e-9
    assert after[0] < 10.0


def test_without_antiwindup_the_integrator_runs_away():
    p, integral, after = _windup_run("none")
    assert integral == pytest.approx(100.0 * 2.0, rel=1e-3)   # ki * t * e
    assert np.all(after == 10.0)   # still saturated a whole second after the error reversed


# ---------------------------------------------------------------------------------------------
# sensor chain


@pytest.mark.parametrize("order,cutoff_hz", [(2, 2.0), (2, 50.0), (3, 50.0), (4, 2.0)])
def test_butterworth_recurrence_equals_sosfilt(order, cutoff_hz):
    fs = 1000.0
    sos = c.butterworth_sos(order, cutoff_hz, fs)
    assert_allclose(sos, scipy.signal.butter(order, cutoff_hz, output="sos", fs=fs))
    x = np.random.default_rng(order).normal(size=(3, 2000))
    zi = c.sos_initial_state(sos, 3)
    out = np.stack([c.sos_step(sos, zi, x[:, k]) for k in range(x.shape[1])], axis=1)
    assert_allclose(out, scipy.signal.sosfilt(sos, x, axis=-1), rtol=0, atol=1e-12)
    # -3 dB at the cutoff
    _, h = scipy.signal.sosfreqz(sos, worN=[cutoff_hz], fs=fs)
    assert abs(h[0]) == pytest.approx(1.0 / math.sqrt(2.0), rel=1e-9)


def test_settled_filter_state_passes_a_constant():
    sos = c.butterworth_sos(2, 50.0, 1000.0)
    zi = c.sos_initial_state(sos, 2, x0=[0.003, -0.001])
    for _ in range(50):
        y = c.sos_step(sos, zi, np.array([0.003, -0.001]))
    assert_allclose(y, [0.003, -0.001], rtol=1e-12)


def test_butterworth_rejects_cutoff_above_nyquist():
    with pytest.raises(ParameterError, match="cutoff_hz"):
        c.butterworth_sos(2, 600.0, 1000.0)
    with pytest.raises(ParameterError, match="cutoff_hz"):
        c.DisplacementController(c.PIDParams(1.0, 0.0, 0.0, dt_s=0.01),
                                 c.SensorParams(filter_order=2, filter_cutoff_hz=50.0))


def test_quantise():
    q = 2.0 / 2**12
    x = np.linspace(-0.99, 0.99, 1001)
    xq = c.quantise(x, 12, -1.0, 1.0)
    assert np.max(np.abs(xq - x)) <= q / 2 + 1e-15
    assert_allclose((xq + 1.0) / q, np.round((xq + 1.0) / q), atol=1e-9)  # on the code grid
    assert_array_equal(c.quantise([-5.0, 5.0], 12, -1.0, 1.0), [-1.0, -1.0 + 4095 * q])


def test_controller_sensor_chain_is_quantise_then_sosfilt():
    pid = c.PIDParams(kp=100.0, ki=50.0, kd=1.0, dt_s=1e-3, derivative_tau_s=2e-3)
    pid, sensor = c.experimental_variant(pid, cutoff_hz=50.0, order=2, adc_bits=10,
                                         adc_min_m=-0.01, adc_max_m=0.01)
    assert pid.ki == pytest.approx(12.5)
    ctrl = c.DisplacementController(pid, sensor, n=1)
    y = 0.004 * np.sin(np.arange(300) * 0.05)
    got = np.array([ctrl.measure(v)[0] for v in y])
    want = scipy.signal.sosfilt(ctrl.sos, c.quantise(y, 10, -0.01, 0.01))
    assert_allclose(got, want, rtol=0, atol=1e-12)


def test_batch_equals_independent_scalar_controllers():
    pid = c.PIDParams(kp=800.0, ki=2000.0, kd=5.0, dt_s=1e-3, derivative_tau_s=1e-3)
    sensor = c.SensorParams(filter_order=2, filter_cutoff_hz=50.0, adc_bits=14)
    n = 5
    rng = np.random.default_rng(7)
    r = rng.normal(scale=0.005, size=(400, n))
    y = rng.normal(scale=0.005, size=(400, n))
    batch = c.DisplacementController(pid, sensor, n=n)
    singles = [c.DisplacementController(pid, sensor, n=1) for _ in range(n)]
    saturated = 0
    for k in range(400):
        vb = batch.step(r[k], y[k])
        vs = np.array([singles[i].step(r[k, i], y[k, i])[0] for i in range(n)])
        assert_array_equal(vb, vs)
        saturated += np.count_nonzero((vb == 0.0) | (vb == 10.0))
    assert saturated > 0   # the comparison covered the saturated branch as well


def test_pi_removes_steady_state_error_on_a_sampled_first_order_plant():
    # plant: tau y' = K (4.8 - v) - y (voltage below neutral raises y), physics 1e-4 s,
    # controller at 1 kHz, output held (ZOH) over the substeps.
    physics_dt, control_dt, tau, gain = 1e-4, 1e-3, 0.05, 0.002
    sub = c.control_substeps(physics_dt, control_dt)
    pid = c.PIDParams(kp=200.0, ki=4000.0, kd=0.0, dt_s=control_dt)
    ctrl = c.DisplacementController(pid, n=2)
    y = np.zeros(2)
    r = np.array([0.001, 0.002])
    for _ in range(4000):   # 4 s; the slow closed-loop pole is about 5.7 /s
        v = ctrl.step(r, y)
        for _ in range(sub):
            y = y + physics_dt / tau * (gain * (4.8 - v) - y)
    assert_allclose(y, r, rtol=1e-6)


# ---------------------------------------------------------------------------------------------
# timing


def test_control_substeps():
    assert c.control_substeps(0.0001, 0.001) == 10
    assert c.control_substeps(0.002, 0.002) == 1
    with pytest.raises(ParameterError, match="control_dt_s"):
        c.control_substeps(0.0003, 0.001)
    with pytest.raises(ParameterError):
        c.control_substeps(0.001, 0.0001)   # shorter than one physics step


# ---------------------------------------------------------------------------------------------
# Ziegler-Nichols and relay


def test_ultimate_gain_of_triple_lag():
    # (s+1)^3 + ku = 0 on the imaginary axis: w = sqrt(3), ku = 8
    res = c.ultimate_gain(simulate_triple_lag, 1.0, 20.0, discard_s=5.0)
    assert res.ku == pytest.approx(8.0, rel=0.02)
    assert res.tu_s == pytest.approx(2.0 * math.pi / math.sqrt(3.0), rel=0.02)
    again = c.ultimate_gain(simulate_triple_lag, 1.0, 20.0, discard_s=5.0)
    assert again.ku == res.ku and again.tu_s == res.tu_s   # bit for bit


def test_ultimate_gain_of_delay_plus_lag():
    # phase -w L - atan(w T) = -pi, ku = sqrt(1 + (w T)^2)
    w = brentq(lambda w: w * DELAY_L_S + math.atan(w * DELAY_T_S) - math.pi, 0.1, 20.0)
    res = c.ultimate_gain(simulate_delay_lag, 1.0, 2.0, discard_s=3.0)   # kp_hi gets doubled
    assert res.ku == pytest.approx(math.sqrt(1.0 + (w * DELAY_T_S) ** 2), rel=0.02)
    assert res.tu_s == pytest.approx(2.0 * math.pi / w, rel=0.02)


def test_ultimate_gain_rejects_unstable_lower_bracket():
    with pytest.raises(ParameterError, match="kp_lo"):
        c.ultimate_gain(simulate_triple_lag, 10.0, 20.0, discard_s=5.0)


def test_measure_oscillation_of_damped_sine():
    t = np.linspace(0.0, 20.0, 20001)
    y = 3.0 + np.exp(-0.1 * t) * np.sin(2.0 * np.pi * 0.5 * t)
    osc = c.measure_oscillation(t, y)
    assert osc.period_s == pytest.approx(2.0, rel=1e-4)
    assert osc.growth_per_period == pytest.approx(math.exp(-0.2), rel=1e-3)
    assert c.measure_oscillation(t, 1.0 - np.exp(-t)).growth_per_period == 0.0
    # coarse sampling (26 samples a period): the parabolic refinement of the extrema keeps it
    t = np.arange(0.0, 12.0, 0.07)
    y = np.exp(0.02 * t) * np.sin(2.0 * np.pi * t / 1.83 + 0.4)
    osc = c.measure_oscillation(t, y)
    assert osc.period_s == pytest.approx(1.83, rel=1e-4)
    assert osc.growth_per_period == pytest.approx(math.exp(0.02 * 1.83), rel=1e-4)


def test_measure_oscillation_of_fast_growth_from_small_start():
    # growth by 1e17 over the record: the early swings are small but genuine
    t = np.linspace(0.0, 40.0, 40001)
    y = 0.9 + 1e-3 * np.exp(1.0 * t) * np.sin(2.0 * np.pi * t)
    osc = c.measure_oscillation(t, y)
    assert osc.growth_per_period == pytest.approx(math.e, rel=1e-3)
    assert osc.period_s == pytest.approx(1.0, rel=1e-4)


def test_ziegler_nichols_tables():
    tu = 2.0
    g = c.ziegler_nichols(8.0, tu, "P")
    assert (g.kp, g.ki, g.kd) == (4.0, 0.0, 0.0)
    g = c.ziegler_nichols(8.0, tu, "PI")
    assert g.kp == pytest.approx(3.6) and g.ki == pytest.approx(3.6 / (tu / 1.2)) and g.kd == 0.0
    g = c.ziegler_nichols(8.0, tu, "PID")
    assert g.kp == pytest.approx(4.8)
    assert g.ki == pytest.approx(4.8 / (tu / 2.0))
    assert g.kd == pytest.approx(4.8 * tu / 8.0)
    with pytest.raises(ParameterError, match="kind"):
        c.ziegler_nichols(8.0, tu, "PD")
    p = c.PIDParams.from_gains(g, dt_s=1e-3, derivative_tau_s=0.01)
    assert (p.kp, p.ki, p.kd, p.derivative_tau_s) == (g.kp, g.ki, g.kd, 0.01)


def test_relay_feedback_on_triple_lag():
    # describing-function estimate: a few percent off the exact ku = 8, tu = 2 pi / sqrt 3
    p = c.RelayParams(amplitude_v=1.0, bias_v=0.0, direction=1, v_min=-10.0, v_max=10.0)
    dt, n = 2e-3, 15000
    x1 = x2 = x3 = 0.0
    high = np.array([True])
    ys = np.empty(n + 1)
    ys[0] = 0.0
    for k in range(n):
        v, high = c.relay_step(p, high, np.array([-x3]))
        u = float(v[0])
        # exact ZOH step of three unit lags in series for constant u (triangular Toeplitz form)
        a = math.exp(-dt)
        d1, d2 = x1 - u, x2 - u
        d3 = x3 - u
        x1 = u + a * d1
        x2 = u + a * (d2 + dt * d1)
        x3 = u + a * (d3 + dt * d2 + 0.5 * dt * dt * d1)
        ys[k + 1] = x3
    ku, tu = c.relay_estimate(np.arange(n + 1) * dt, ys, 1.0, discard_s=15.0)
    assert ku == pytest.approx(8.0, rel=0.05)
    assert tu == pytest.approx(2.0 * math.pi / math.sqrt(3.0), rel=0.03)


# ---------------------------------------------------------------------------------------------
# references and frequency response


def test_sine_reference():
    t = np.arange(0.0, 1.0, 1e-4)
    r = c.sine_reference(t, 0.1 * c.INCH_M, 5.0, offset_m=0.003)
    assert r.max() - r.min() == pytest.approx(0.1 * c.INCH_M, rel=1e-6)
    assert r.mean() == pytest.approx(0.003, rel=1e-9)


def test_rotor_reference_harmonic_content():
    t = np.arange(0.0, 1.0, 1e-4)   # seven whole periods of 7 Hz
    r = c.rotor_reference(t, peak_to_peak_m=0.002, offset_m=0.001)
    amp = 0.001
    for f, rel in ((7.0, 1.0), (21.0, 1 / 8), (28.0, 1 / 10), (35.0, 1 / 12), (14.0, 0.0)):
        a = 2.0 * np.mean(r * np.sin(2 * np.pi * f * t))
        assert a == pytest.approx(rel * amp, abs=1e-12)
    assert r.mean() == pytest.approx(0.001, rel=1e-9)


def test_bode_point_of_first_order_lag():
    tau = 1.0 / (2.0 * np.pi * 5.0)   # corner at 5 Hz
    t = np.arange(0.0, 3.0, 1e-4)
    for f in (1.0, 5.0, 13.0, 40.0):
        ref = np.sin(2.0 * np.pi * f * t)
        resp = first_order_sine_response(t, f, tau)
        gain, phase = c.bode_point(t, ref, resp, f, discard_s=0.5)
        assert gain == pytest.approx(-10.0 * math.log10(1.0 + (f / 5.0) ** 2), abs=0.1)
        assert phase == pytest.approx(-math.degrees(math.atan(f / 5.0)), abs=0.5)
    # batch axis, and a reference with its own phase and offset
    ref = 2.0 + np.sin(2.0 * np.pi * 5.0 * t + 0.3)
    resp = np.stack([0.5 * np.sin(2.0 * np.pi * 5.0 * t + 0.3 - 0.2),
                     2.0 * np.sin(2.0 * np.pi * 5.0 * t + 0.3 + 0.1)])
    gain, phase = c.bode_point(t, np.broadcast_to(ref, resp.shape), resp, 5.0)
    assert_allclose(gain, 20 * np.log10([0.5, 2.0]), atol=1e-9)
    assert_allclose(phase, np.degrees([-0.2, 0.1]), atol=1e-9)
    with pytest.raises(ParameterError, match="no component"):
        c.bode_point(t, np.ones_like(t), resp[0], 5.0)


def test_f_phase45_and_f_gain3db_of_first_order_lag():
    fc = 6.0
    tau = 1.0 / (2.0 * np.pi * fc)
    t = np.arange(0.0, 4.0, 2e-4)
    freqs = np.geomspace(0.5, 42.0, 20)
    gains, phases = [], []
    for f in freqs:
        g, p = c.bode_point(t, np.sin(2 * np.pi * f * t), first_order_sine_response(t, f, tau),
                            f, discard_s=0.5)
        gains.append(g)
        phases.append(p)
    assert c.f_phase45_hz(freqs, phases) == pytest.approx(fc, rel=0.02)
    # |G| = 1/sqrt(2) at fc: -3.01 dB, so -3 dB is met just below fc
    f3 = fc * math.sqrt(10 ** 0.3 - 1.0)
    assert c.f_gain3db_hz(freqs, gains) == pytest.approx(f3, rel=0.02)


def test_sweep_crossings_interpolate_linearly():
    f = np.array([1.0, 2.0, 4.0, 8.0])
    assert c.f_gain3db_hz(f, [0.0, 1.0, 5.0, 0.0]) == pytest.approx(2.0 + 2.0 * 2.0 / 4.0)
    assert c.f_gain3db_hz(f, [0.0, -1.0, -2.0, -4.0]) == pytest.approx(4.0 + 4.0 * 1.0 / 2.0)
    assert math.isnan(c.f_gain3db_hz(f, [0.0, 1.0, 2.0, 2.9]))
    # phase unwrapped across the sweep: -170 -> +170 is a further 20 deg of lag
    assert c.f_phase45_hz(f, [-10.0, -30.0, -60.0, -90.0]) == pytest.approx(2.0 + 2.0 * 15 / 30)
    assert c.f_phase45_hz(f, [-10.0, -100.0, -170.0, 170.0], lag_deg=185.0) == pytest.approx(
        4.0 + 4.0 * 15.0 / 20.0)
    assert math.isnan(c.f_phase45_hz(f, [-1.0, -2.0, -3.0, -4.0]))
    with pytest.raises(ParameterError, match="increasing"):
        c.f_phase45_hz([2.0, 1.0], [0.0, -50.0])


# ---------------------------------------------------------------------------------------------
# validation


@pytest.mark.parametrize("field,value", [("kp", -1.0), ("ki", -1.0), ("kd", -0.1),
                                         ("dt_s", 0.0), ("direction", 0), ("bias_v", 11.0),
                                         ("antiwindup", "reset"), ("tracking_tau_s", 1e-6)])
def test_pid_params_reject_bad_fields_by_name(field, value):
    base = dict(kp=1.0, ki=1.0, kd=0.0, dt_s=1e-3)
    base[field] = value
    with pytest.raises(ParameterError, match=field):
        c.PIDParams(**base)


def test_sensor_params_and_batch_shape_validation():
    with pytest.raises(ParameterError, match="adc_bits"):
        c.SensorParams(adc_bits=2.5)
    with pytest.raises(ParameterError, match="adc_max_m"):
        c.SensorParams(adc_min_m=0.01, adc_max_m=0.0)
    ctrl = c.DisplacementController(c.PIDParams(1.0, 0.0, 0.0, dt_s=1e-3), n=3)
    with pytest.raises(ParameterError, match="measurement_m"):
        ctrl.step(0.0, np.zeros(2))


def test_loop_timing_resolves_and_refuses():
    pid = c.PIDParams(kp=1.0, ki=0.0, kd=0.0, dt_s=1e-3)
    ctrl = c.DisplacementController(pid)
    assert c.loop_timing(1e-4, None, 2e-3) == (2e-3, 20)          # open loop: the default period
    assert c.loop_timing(1e-4, None, 2e-3, ctrl) == (1e-3, 10)       # closed loop: the controller's
    with pytest.raises(ParameterError, match="differs from the controller"):
        c.loop_timing(1e-4, 2e-3, 2e-3, ctrl)
    with pytest.raises(ParameterError, match="record_every"):
        c.loop_timing(1e-4, None, 1e-3, record_every=0)
    with pytest.raises(ParameterError):
        c.loop_timing(1e-4, 3e-4 + 1e-5, 1e-3)                    # not a whole number of steps
