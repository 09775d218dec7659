"""Displacement feedback for the single-PAM test apparatus (thesis §2.4–2.5, Fig. 34–47).

The loop of Fig. 34: the error between a reference displacement and the measured PAM
displacement drives a PI or PID law whose action ``u`` (volts) is added to the valve's neutral
signal (4.8 V) and clipped to the valve's 0–10 V input range::

    v = clip(bias_v + direction * u, v_min, v_max)

**Sign convention.** Displacement is PAM contraction, positive when the muscle shortens. In the
plant model, a signal *below* the neutral 4.8 V connects port 2 to the supply, the PAM fills and
contracts, so the displacement *increases*. A positive error (reference above measurement)
therefore has to *lower* the voltage: ``direction = -1`` (the default). ``direction = +1`` is for a
plant plumbed the other way round. Gains are always non-negative; the sign lives in
``direction`` only.

**Discretisation** (one call = one control period ``dt_s``, all terms in volts):

* proportional: ``P_k = kp e_k`` with ``e_k = r_k - y_k``;
* integral: forward (explicit) Euler, ``u_k`` uses ``I_k`` and then
  ``I_{k+1} = I_k + ki dt e_k (+ anti-windup term)``, the form of Åström & Wittenmark;
* derivative on the measurement (no kick on reference steps), filtered by a first-order lag of
  time constant ``derivative_tau_s``, ``D(s) = -kd s / (1 + tau s) Y(s)``, discretised by
  **backward Euler**: ``D_k = tau/(tau+dt) D_{k-1} - kd/(tau+dt) (y_k - y_{k-1})``. Backward
  Euler is stable for every ``tau >= 0`` and reduces to the plain backward difference at
  ``tau = 0``. ``derivative_tau_from_n`` gives the usual ``tau = Td / N``.

**Anti-windup.** ``antiwindup="back-calculation"`` (default) feeds the saturation excess back
into the integrator, ``I_{k+1} += dt / Tt (u_sat_k - u_k)``, with tracking time ``Tt`` (default
``sqrt(Ti Td)`` for PID, ``Ti`` for PI, never below ``dt``). ``"clamping"`` is conditional
integration: the integrator is frozen while the output is saturated and the error would drive
it further into saturation. ``"none"`` integrates regardless (for comparison only).

**Experimental variant** (§2.5): the dSPACE implementation used the Ziegler–Nichols
proportional and derivative gains, about a quarter of the integral gain, and a low-pass
Butterworth on the sensor (50 Hz; a 2 Hz one was also studied). :class:`SensorParams` adds that
filter and an ADC quantiser in front of the PID; the controller runs at ``dt_s`` and the caller
holds its output over ``control_substeps(physics_dt_s, dt_s)`` physics steps (zero-order hold).
The thesis gives neither the filter order, the control rate nor the ADC resolution: they are
parameters here.

Everything is vectorised over a batch axis: one controller object steps N independent loops,
error arrays of shape (N,) give voltage arrays of shape (N,); a scalar is N = 1.
"""

from __future__ import annotations

import dataclasses
import functools
import math
from typing import Callable, NamedTuple

import numpy as np
import scipy.signal

from pammorph_mj.errors import ParameterError
from pammorph_mj.validation import check_choice, check_range

INCH_M = 0.0254
VALVE_NEUTRAL_V = 4.8

ANTIWINDUP_CHOICES = ("back-calculation", "clamping", "none")


# ---------------------------------------------------------------------------------------------
# Timing


def control_substeps(physics_dt_s: float, control_dt_s: float) -> int:
    """Number of physics steps in one control period.

    Args:
      physics_dt_s: the MuJoCo / pneumatics time step, s.
      control_dt_s: the controller's sample period, s.
    Returns:
      The integer ``control_dt_s / physics_dt_s`` (>= 1).
    Raises:
      ParameterError: unless the ratio is a whole number within 1e-9 relative.
    """
    check_range("physics_dt_s", physics_dt_s, 0.0, lo_open=True)
    check_range("control_dt_s", control_dt_s, 0.0, lo_open=True)
    ratio = control_dt_s / physics_dt_s
    n = round(ratio)
    if n < 1 or abs(ratio - n) > 1e-9 * ratio:
        raise ParameterError(
            f"control_dt_s={control_dt_s!r} must be a whole multiple (>= 1) of "
            f"physics_dt_s={physics_dt_s!r}; the ratio is {ratio!r}")
    return int(n)


def loop_timing(physics_dt_s: float, control_dt_s, default_control_dt_s: float, controller=None,
                record_every: int = 1) -> tuple[float, int]:
    """Checks the timing arguments of a coupled run and returns (control_dt_s, substeps).

    The one place where every simulation (SPTA, batch, cell) resolves its control period:
    ``control_dt_s`` defaults to the controller's ``pid.dt_s``, else ``default_control_dt_s``; it
    must equal the controller's period and be a whole number of physics steps; ``record_every``
    must be a positive integer.
    """
    if control_dt_s is None:
        control_dt_s = controller.pid.dt_s if controller is not None else default_control_dt_s
    if controller is not None and abs(controller.pid.dt_s - control_dt_s) > 1e-12 * control_dt_s:
        raise ParameterError(f"control_dt_s={control_dt_s!r} differs from the controller's "
                             f"dt_s={controller.pid.dt_s!r}")
    sub = control_substeps(physics_dt_s, control_dt_s)
    if isinstance(record_every, bool) or int(record_every) != record_every or record_every < 1:
        raise ParameterError(f"record_every={record_every!r} must be a positive integer")
    return float(control_dt_s), sub


# ---------------------------------------------------------------------------------------------
# PID parameters, state and the step law


def derivative_tau_from_n(kp: float, kd: float, n: float) -> float:
    """Derivative filter time constant ``tau = Td / N = kd / (kp N)``, s.

    ``N`` (typically 5–20) bounds the high-frequency gain of the derivative at ``kp N``.
    """
    check_range("kp", kp, 0.0, lo_open=True)
    check_range("kd", kd, 0.0)
    check_range("n", n, 0.0, lo_open=True)
    return kd / (kp * n)


@dataclasses.dataclass(frozen=True)
class PIDParams:
    """Gains and limits of the displacement PID (PI when ``kd == 0``).

    Attributes:
      kp: proportional gain, V/m (>= 0).
      ki: integral gain, V/(m s) (>= 0); ``ki = kp / Ti``.
      kd: derivative gain, V s/m (>= 0); ``kd = kp Td``.
      dt_s: control period, s.
      derivative_tau_s: first-order filter time constant on the derivative, s (>= 0).
      bias_v: output at zero action, V; the valve's neutral signal.
      v_min, v_max: output saturation, V (the valve accepts 0–10 V).
      direction: -1 or +1, sign of the action in the output (see the module docstring;
        -1 for the lead's plant, where a lower voltage increases the displacement).
      antiwindup: "back-calculation", "clamping" or "none".
      tracking_tau_s: back-calculation tracking time, s; None picks ``sqrt(Ti Td)`` (PID) or
        ``Ti`` (PI), and never less than ``dt_s``.
    """

    kp: float
    ki: float
    kd: float
    dt_s: float
    derivative_tau_s: float = 0.0
    bias_v: float = VALVE_NEUTRAL_V
    v_min: float = 0.0
    v_max: float = 10.0
    direction: int = -1
    antiwindup: str = "back-calculation"
    tracking_tau_s: float | None = None

    def __post_init__(self):
        check_range("kp", self.kp, 0.0)
        check_range("ki", self.ki, 0.0)
        check_range("kd", self.kd, 0.0)
        check_range("dt_s", self.dt_s, 0.0, 1.0, lo_open=True)
        check_range("derivative_tau_s", self.derivative_tau_s, 0.0)
        check_range("v_min", self.v_min, -100.0, 100.0)
        check_range("v_max", self.v_max, self.v_min, 100.0, lo_open=True)
        check_range("bias_v", self.bias_v, self.v_min, self.v_max)
        check_choice("direction", self.direction, (-1, 1))
        check_choice("antiwindup", self.antiwindup, ANTIWINDUP_CHOICES)
        if self.tracking_tau_s is not None:
            check_range("tracking_tau_s", self.tracking_tau_s, self.dt_s)

    @functools.cached_property
    def tracking_time_s(self) -> float:
        """The back-calculation tracking time actually used, s."""
        if self.tracking_tau_s is not None:
            return float(self.tracking_tau_s)
        if self.ki > 0.0 and self.kp > 0.0:
            ti = self.kp / self.ki
            tt = math.sqrt(ti * self.kd / self.kp) if self.kd > 0.0 else ti
        else:
            tt = self.dt_s
        return max(tt, self.dt_s)

    @classmethod
    def from_gains(cls, gains: "Gains", dt_s: float, **kwargs) -> "PIDParams":
        """PIDParams with ``kp, ki, kd`` taken from ``gains`` (e.g. :func:`ziegler_nichols`)."""
        return cls(kp=gains.kp, ki=gains.ki, kd=gains.kd, dt_s=dt_s, **kwargs)

    def replace(self, **changes) -> "PIDParams":
        """A copy with some fields changed (validated again)."""
        return dataclasses.replace(self, **changes)


class PIDState(NamedTuple):
    """State of N independent PID loops; every field has shape (N,).

    Attributes:
      integral_v: integrator output I_k, V (action units, before ``direction``).
      derivative_v: filtered derivative term D_{k-1}, V.
      y_prev_m: previous (filtered) measurement, m.
      primed: False until the first measurement has been seen (no derivative kick).
    """

    integral_v: np.ndarray
    derivative_v: np.ndarray
    y_prev_m: np.ndarray
    primed: np.ndarray


def pid_initial_state(n: int, integral_v=0.0) -> PIDState:
    """Rest state of ``n`` loops (integrator at ``integral_v``, derivative unprimed)."""
    n = _check_batch(n)
    return PIDState(
        integral_v=np.broadcast_to(np.asarray(integral_v, dtype=float), (n,)).copy(),
        derivative_v=np.zeros(n),
        y_prev_m=np.zeros(n),
        primed=np.zeros(n, dtype=bool),
    )


def pid_step(params: PIDParams, state: PIDState, reference_m, measurement_m):
    """One control period of N PID loops.

    Args:
      params: gains and limits.
      state: the loops' state before this sample.
      reference_m: reference displacement, m, shape (N,) or scalar.
      measurement_m: measured (already filtered and quantised) displacement, m, shape (N,).
    Returns:
      ``(voltage_v, new_state)``: valve signal, shape (N,), within [v_min, v_max]; the state
      for the next sample. The inputs are not modified.
    """
    n = state.integral_v.shape[0]
    r = _as_batch(reference_m, n, "reference_m")
    y = _as_batch(measurement_m, n, "measurement_m")
    dt = params.dt_s
    tau = params.derivative_tau_s

    e = r - y
    y_prev = np.where(state.primed, state.y_prev_m, y)
    d = (tau * state.derivative_v - params.kd * (y - y_prev)) / (tau + dt)
    u = params.kp * e + state.integral_v + d
    v_unsat = params.bias_v + params.direction * u
    v = np.minimum(np.maximum(v_unsat, params.v_min), params.v_max)

    increment = params.ki * dt * e
    if params.antiwindup == "back-calculation":
        u_sat = params.direction * (v - params.bias_v)
        integral = state.integral_v + increment + (dt / params.tracking_time_s) * (u_sat - u)
    elif params.antiwindup == "clamping":
        dv = params.direction * increment
        frozen = ((v_unsat > params.v_max) & (dv > 0.0)) | ((v_unsat < params.v_min) & (dv < 0.0))
        integral = np.where(frozen, state.integral_v, state.integral_v + increment)
    else:
        integral = state.integral_v + increment

    primed = state.primed if state.primed.all() else np.ones(n, dtype=bool)
    return v, PIDState(integral_v=integral, derivative_v=d, y_prev_m=y.copy(), primed=primed)


# ---------------------------------------------------------------------------------------------
# Sensor: ADC quantisation and Butterworth low-pass


def quantise(value, bits: int, lo: float, hi: float):
    """Ideal ``bits``-bit ADC over [lo, hi]: clip, round to the nearest code, reconstruct.

    Code ``c = clip(round((x - lo) / q), 0, 2**bits - 1)`` with ``q = (hi - lo) / 2**bits``;
    returns ``lo + c q`` (rounding half to even, deterministic).
    """
    q = (hi - lo) / 2.0**bits
    code = np.round((np.asarray(value, dtype=float) - lo) / q)
    code = np.minimum(np.maximum(code, 0.0), 2.0**bits - 1.0)
    return lo + code * q


def butterworth_sos(order: int, cutoff_hz: float, fs_hz: float) -> np.ndarray:
    """Low-pass Butterworth as second-order sections, shape (n_sections, 6).

    Designed with ``scipy.signal.butter(order, cutoff_hz, output='sos', fs=fs_hz)``.
    """
    check_range("order", order, 1, 12)
    if int(order) != order:
        raise ParameterError(f"order={order!r} must be an integer in [1, 12]")
    check_range("fs_hz", fs_hz, 0.0, lo_open=True)
    check_range("cutoff_hz", cutoff_hz, 0.0, fs_hz / 2.0, lo_open=True, hi_open=True)
    return scipy.signal.butter(int(order), cutoff_hz, btype="low", output="sos", fs=fs_hz)


def sos_initial_state(sos: np.ndarray, n: int, x0=0.0) -> np.ndarray:
    """Filter state, shape (n_sections, 2, N), at rest (``x0 = 0``) or settled at input ``x0``.

    The settled state is ``scipy.signal.sosfilt_zi(sos) * x0`` per batch member.
    """
    n = _check_batch(n)
    x0 = np.broadcast_to(np.asarray(x0, dtype=float), (n,))
    if not np.any(x0):
        return np.zeros((sos.shape[0], 2, n))
    return scipy.signal.sosfilt_zi(sos)[:, :, None] * x0[None, None, :]


def sos_step(sos: np.ndarray, zi: np.ndarray, x):
    """One sample through cascaded second-order sections, direct form II transposed.

    The same recurrence as ``scipy.signal.sosfilt`` (``a0 = 1``)::

        y    = b0 x + z0
        z0' = b1 x - a1 y + z1
        z1' = b2 x - a2 y

    Args:
      sos: (n_sections, 6) coefficients ``[b0, b1, b2, 1, a1, a2]``.
      zi: (n_sections, 2, N) state; updated in place.
      x: input sample, shape (N,).
    Returns:
      The output sample, shape (N,).
    """
    cur = np.asarray(x, dtype=float)
    for s in range(sos.shape[0]):
        b0, b1, b2, _, a1, a2 = sos[s]
        new = b0 * cur + zi[s, 0]
        zi[s, 0] = b1 * cur - a1 * new + zi[s, 1]
        zi[s, 1] = b2 * cur - a2 * new
        cur = new
    return cur


@dataclasses.dataclass(frozen=True)
class SensorParams:
    """Displacement sensor chain in front of the controller: ADC, then low-pass filter.

    Attributes:
      filter_order: Butterworth order; 0 means no filter.
      filter_cutoff_hz: -3 dB frequency, Hz (thesis: 50 Hz in the experiment, 2 Hz studied).
      adc_bits: ADC resolution; 0 means an ideal (unquantised) measurement.
      adc_min_m, adc_max_m: displacement mapped to the ADC's full scale, m.
    """

    filter_order: int = 0
    filter_cutoff_hz: float = 50.0
    adc_bits: int = 0
    adc_min_m: float = -0.0254
    adc_max_m: float = 0.0254

    def __post_init__(self):
        for name in ("filter_order", "adc_bits"):
            value = getattr(self, name)
            if isinstance(value, bool) or int(value) != value:
                raise ParameterError(f"{name}={value!r} must be an integer")
        check_range("filter_order", self.filter_order, 0, 12)
        check_range("filter_cutoff_hz", self.filter_cutoff_hz, 0.0, lo_open=True)
        check_range("adc_bits", self.adc_bits, 0, 32)
        check_range("adc_min_m", self.adc_min_m, -1.0, 1.0)
        check_range("adc_max_m", self.adc_max_m, self.adc_min_m, 1.0, lo_open=True)


# ---------------------------------------------------------------------------------------------
# The stateful controller used by the experiments


class DisplacementController:
    """N displacement loops: sensor chain (ADC, Butterworth) followed by the PID law.

    Parameters are immutable; the state (``pid_state``, ``filter_state``) is held here and
    advanced by :meth:`step`, one call per control period. Hold the returned voltage over
    ``control_substeps(physics_dt_s, pid.dt_s)`` physics steps.

    Args:
      pid: gains, limits and control period.
      sensor: ADC and filter; the filter is designed at ``fs = 1 / pid.dt_s``.
      n: batch size.
    """

    def __init__(self, pid: PIDParams, sensor: SensorParams | None = None, n: int = 1):
        self.pid = pid
        self.sensor = sensor if sensor is not None else SensorParams()
        self.n = _check_batch(n)
        if self.sensor.filter_order > 0:
            self.sos = butterworth_sos(self.sensor.filter_order, self.sensor.filter_cutoff_hz,
                                       1.0 / pid.dt_s)
        else:
            self.sos = None
        self.reset()

    def reset(self, measurement_m=0.0, integral_v=0.0):
        """Back to rest; the filter starts settled at ``measurement_m`` (m)."""
        self.pid_state = pid_initial_state(self.n, integral_v)
        self.filter_state = (None if self.sos is None
                             else sos_initial_state(self.sos, self.n, measurement_m))

    def measure(self, measurement_m):
        """Sensor chain only: quantise then filter, shape (N,). Advances the filter state."""
        y = _as_batch(measurement_m, self.n, "measurement_m")
        s = self.sensor
        if s.adc_bits > 0:
            y = quantise(y, s.adc_bits, s.adc_min_m, s.adc_max_m)
        if self.sos is not None:
            y = sos_step(self.sos, self.filter_state, y)
        return y

    def step(self, reference_m, measurement_m):
        """One control period: returns the valve signal, V, shape (N,)."""
        y = self.measure(measurement_m)
        v, self.pid_state = pid_step(self.pid, self.pid_state, reference_m, y)
        return v


def experimental_variant(pid: PIDParams, cutoff_hz: float = 50.0, order: int = 2,
                         integral_factor: float = 0.25, adc_bits: int = 0,
                         adc_min_m: float = -0.0254, adc_max_m: float = 0.0254):
    """The §2.5 controller: simulated ZN gains with the integral gain scaled (about 1/4) and a
    low-pass Butterworth on the sensor.

    Returns:
      ``(pid_params, sensor_params)``.
    """
    check_range("integral_factor", integral_factor, 0.0)
    return (pid.replace(ki=pid.ki * integral_factor),
            SensorParams(filter_order=order, filter_cutoff_hz=cutoff_hz, adc_bits=adc_bits,
                         adc_min_m=adc_min_m, adc_max_m=adc_max_m))


# ---------------------------------------------------------------------------------------------
# Ziegler–Nichols tuning


@dataclasses.dataclass(frozen=True)
class Oscillation:
    """Measured oscillation of a response.

    Attributes:
      growth_per_period: ratio of the swing amplitude one period later to now (>1 grows);
        0 when fewer than three extrema were found (no sustained oscillation), inf when the
        response is not finite.
      period_s: mean period, s (nan when not measurable).
      n_extrema: number of extrema used.
    """

    growth_per_period: float
    period_s: float
    n_extrema: int


def _extrema(t, y):
    """Times and values of strict local extrema, refined by a parabola through 3 samples."""
    dy = np.diff(y)
    sign = np.sign(dy)
    # carry the last non-zero slope sign across flat stretches
    nz = np.flatnonzero(sign)
    if nz.size < 2:
        return np.empty(0), np.empty(0), np.empty(0, dtype=bool)
    s = sign[nz]
    turn = np.flatnonzero(s[1:] != s[:-1])
    idx = nz[turn + 1]            # y[idx] is the sample at which the slope changed sign
    is_max = s[turn] > 0
    times = np.empty(idx.size)
    vals = np.empty(idx.size)
    for j, i in enumerate(idx):
        y0, y1, y2 = y[i - 1], y[i], y[i + 1]
        den = y0 - 2.0 * y1 + y2
        h = t[i + 1] - t[i]
        if den != 0.0 and abs(t[i] - t[i - 1] - h) <= 1e-9 * h:
            off = 0.5 * (y0 - y2) / den
            off = min(max(off, -1.0), 1.0)
            times[j] = t[i] + off * h
            vals[j] = y1 - 0.25 * (y0 - y2) * off
        else:
            times[j] = t[i]
            vals[j] = y1
    return times, vals, is_max


def _longest_run(mask):
    """(start, stop) of the longest run of True in ``mask`` (the first one on ties)."""
    best = (0, 0)
    i, n = 0, mask.size
    while i < n:
        if mask[i]:
            j = i
            while j < n and mask[j]:
                j += 1
            if j - i > best[1] - best[0]:
                best = (i, j)
            i = j
        else:
            i += 1
    return best


def measure_oscillation(t_s, y, discard_s: float = 0.0, rel_floor: float = 1e-10) -> Oscillation:
    """Growth ratio per period and period of an oscillating response.

    Swings are the absolute differences of successive extrema (so a constant offset does not
    matter). ``log(swing)`` is fitted by least squares against the swing time; the slope
    ``sigma`` gives ``growth = exp(sigma T)`` with ``T`` the mean interval between maxima.
    A swing smaller than ``rel_floor`` times the magnitude of its extrema is round-off (a
    settled response); only the longest run of genuine swings is used.

    Args:
      t_s: sample times, s, shape (M,), increasing.
      y: response, shape (M,).
      discard_s: samples before this time are ignored (transient).
    """
    t = np.asarray(t_s, dtype=float)
    y = np.asarray(y, dtype=float)
    if not np.all(np.isfinite(y)):
        return Oscillation(math.inf, math.nan, 0)
    keep = t >= discard_s
    times, vals, is_max = _extrema(t[keep], y[keep])
    if times.size < 3:
        return Oscillation(0.0, math.nan, int(times.size))
    swing = np.abs(np.diff(vals))
    swing_t = 0.5 * (times[1:] + times[:-1])
    level = np.maximum(np.abs(vals[1:]), np.abs(vals[:-1]))
    ok = swing > rel_floor * level
    start, stop = _longest_run(ok)
    if stop - start < 2:
        return Oscillation(0.0, math.nan, int(times.size))
    swing, swing_t = swing[start:stop], swing_t[start:stop]
    used_t, used_max = times[start:stop + 1], is_max[start:stop + 1]
    tmax = used_t[used_max]
    period = (float(np.mean(np.diff(tmax))) if tmax.size >= 2
              else 2.0 * float(np.mean(np.diff(used_t))))
    sigma = np.polyfit(swing_t, np.log(swing), 1)[0]
    return Oscillation(float(math.exp(sigma * period)), period, int(stop - start + 1))


@dataclasses.dataclass(frozen=True)
class UltimateGain:
    """Result of :func:`ultimate_gain`.

    Attributes:
      ku: ultimate (critical) proportional gain, in the units of the simulated ``kp``.
      tu_s: ultimate period, s.
      growth_per_period: growth ratio measured at ``ku`` (close to 1).
      iterations: number of closed-loop simulations run.
    """

    ku: float
    tu_s: float
    growth_per_period: float
    iterations: int


def ultimate_gain(simulate: Callable[[float], tuple], kp_lo: float, kp_hi: float, *,
                  rtol: float = 1e-4, discard_s: float = 0.0, max_iter: int = 60,
                  max_expand: int = 20) -> UltimateGain:
    """Ultimate gain and period by bisection on sustained oscillation (Ziegler–Nichols).

    ``simulate(kp)`` runs the closed loop under P-only control with gain ``kp`` (from a step or
    an initial offset) and returns ``(t_s, y)``. The loop is called unstable when the swing
    growth per period (:func:`measure_oscillation`) exceeds 1. ``kp_lo`` must be stable; if
    ``kp_hi`` is not unstable it is doubled up to ``max_expand`` times. The bracket is halved
    until ``(hi - lo) <= rtol * hi``; ``ku`` is its midpoint and ``tu`` the period measured at
    ``ku``. Deterministic: the same ``simulate`` gives the same ``ku`` bit for bit.

    Raises:
      ParameterError: if ``kp_lo`` is unstable or no unstable ``kp_hi`` is found.
    """
    check_range("kp_lo", kp_lo, 0.0, lo_open=True)
    check_range("kp_hi", kp_hi, kp_lo, lo_open=True)
    check_range("rtol", rtol, 0.0, 0.5, lo_open=True)
    calls = 0

    def growth(kp):
        nonlocal calls
        calls += 1
        t, y = simulate(kp)
        return measure_oscillation(t, y, discard_s)

    if growth(kp_lo).growth_per_period > 1.0:
        raise ParameterError(f"kp_lo={kp_lo!r} already gives a growing oscillation; lower it")
    lo, hi = float(kp_lo), float(kp_hi)
    for _ in range(max_expand + 1):
        if growth(hi).growth_per_period > 1.0:
            break
        lo, hi = hi, 2.0 * hi
    else:
        raise ParameterError(
            f"kp_hi={kp_hi!r}: no growing oscillation up to {hi / 2.0:g}; raise kp_hi")
    for _ in range(max_iter):
        if hi - lo <= rtol * hi:
            break
        mid = 0.5 * (lo + hi)
        if growth(mid).growth_per_period > 1.0:
            hi = mid
        else:
            lo = mid
    ku = 0.5 * (lo + hi)
    osc = growth(ku)
    return UltimateGain(ku=ku, tu_s=osc.period_s, growth_per_period=osc.growth_per_period,
                        iterations=calls)


@dataclasses.dataclass(frozen=True)
class Gains:
    """Parallel-form gains ``kp + ki / s + kd s``."""

    kp: float
    ki: float
    kd: float


ZN_RULES = {
    # kind: (kp / ku, Ti / Tu or None, Td / Tu)
    "P": (0.5, None, 0.0),
    "PI": (0.45, 1.0 / 1.2, 0.0),
    "PID": (0.6, 0.5, 0.125),
}


def ziegler_nichols(ku: float, tu_s: float, kind: str = "PID") -> Gains:
    """Classic Ziegler–Nichols ultimate-gain table.

    P: kp = 0.5 ku. PI: kp = 0.45 ku, Ti = Tu / 1.2. PID: kp = 0.6 ku, Ti = Tu / 2, Td = Tu / 8.
    Returns ``ki = kp / Ti`` and ``kd = kp Td``.
    """
    check_range("ku", ku, 0.0, lo_open=True)
    check_range("tu_s", tu_s, 0.0, lo_open=True)
    check_choice("kind", kind, tuple(ZN_RULES))
    a, ti_ratio, td_ratio = ZN_RULES[kind]
    kp = a * ku
    ki = 0.0 if ti_ratio is None else kp / (ti_ratio * tu_s)
    return Gains(kp=kp, ki=ki, kd=kp * td_ratio * tu_s)


# ---------------------------------------------------------------------------------------------
# Relay feedback (Åström–Hägglund)


@dataclasses.dataclass(frozen=True)
class RelayParams:
    """Relay with hysteresis for the Åström–Hägglund experiment.

    Attributes:
      amplitude_v: relay half-amplitude d, V: action is +d or -d.
      hysteresis_m: switching band eps, m (>= 0): switch up below -eps, down above +eps.
      bias_v, direction, v_min, v_max: as in :class:`PIDParams`.
    """

    amplitude_v: float
    hysteresis_m: float = 0.0
    bias_v: float = VALVE_NEUTRAL_V
    direction: int = -1
    v_min: float = 0.0
    v_max: float = 10.0

    def __post_init__(self):
        check_range("amplitude_v", self.amplitude_v, 0.0, lo_open=True)
        check_range("hysteresis_m", self.hysteresis_m, 0.0)
        check_choice("direction", self.direction, (-1, 1))
        check_range("v_max", self.v_max, self.v_min, lo_open=True)
        check_range("bias_v", self.bias_v, self.v_min, self.v_max)


def relay_step(params: RelayParams, high, error_m):
    """One relay sample for N loops.

    Args:
      high: (N,) bool, the relay's current side (True = +d).
      error_m: (N,) reference minus measurement, m.
    Returns:
      ``(voltage_v, new_high)``.
    """
    e = np.asarray(error_m, dtype=float)
    high = np.where(e > params.hysteresis_m, True, np.where(e < -params.hysteresis_m, False, high))
    u = np.where(high, params.amplitude_v, -params.amplitude_v)
    v = np.clip(params.bias_v + params.direction * u, params.v_min, params.v_max)
    return v, high


def relay_estimate(t_s, y, amplitude_v: float, hysteresis_m: float = 0.0,
                   discard_s: float = 0.0) -> tuple[float, float]:
    """Ultimate gain and period from a relay limit cycle (describing function).

    ``ku = 4 d / (pi a)`` (with hysteresis ``4 d / (pi sqrt(a^2 - eps^2))``), ``a`` the mean
    half peak-to-peak amplitude of the output swings after ``discard_s``, ``tu`` their period.
    """
    check_range("amplitude_v", amplitude_v, 0.0, lo_open=True)
    t = np.asarray(t_s, dtype=float)
    y = np.asarray(y, dtype=float)
    keep = t >= discard_s
    times, vals, is_max = _extrema(t[keep], y[keep])
    if times.size < 4:
        raise ParameterError("relay_estimate: fewer than 4 extrema after discard_s; "
                             "run the relay experiment longer")
    a = 0.5 * float(np.mean(np.abs(np.diff(vals))))
    if a <= hysteresis_m:
        raise ParameterError(f"hysteresis_m={hysteresis_m!r} must be below the oscillation "
                             f"amplitude {a:g}")
    tmax = times[is_max]
    tu = float(np.mean(np.diff(tmax))) if tmax.size >= 2 else 2.0 * float(np.mean(np.diff(times)))
    ku = 4.0 * amplitude_v / (math.pi * math.sqrt(a * a - hysteresis_m * hysteresis_m))
    return ku, tu


# ---------------------------------------------------------------------------------------------
# References


def sine_reference(t_s, peak_to_peak_m: float, freq_hz: float, offset_m: float = 0.0,
                   phase_rad: float = 0.0):
    """``offset + (pp / 2) sin(2 pi f t + phase)``, m."""
    check_range("peak_to_peak_m", peak_to_peak_m, 0.0)
    check_range("freq_hz", freq_hz, 0.0)
    t = np.asarray(t_s, dtype=float)
    return offset_m + 0.5 * peak_to_peak_m * np.sin(2.0 * np.pi * freq_hz * t + phase_rad)


ROTOR_HARMONICS = ((1, 1.0), (3, 1.0 / 8.0), (4, 1.0 / 10.0), (5, 1.0 / 12.0))


def rotor_reference(t_s, peak_to_peak_m: float = 0.1 * INCH_M, fundamental_hz: float = 7.0,
                    offset_m: float = 0.0):
    """The 4-blade active-rotor input (§2.4.2, Fig. 40, 47), m.

    A sine of ``peak_to_peak_m`` at ``fundamental_hz`` (0.1 in at 7 Hz) plus its 3rd, 4th and
    5th harmonics (N-1, N, N+1 for N = 4 blades) at 1/8, 1/10 and 1/12 of its amplitude.
    """
    check_range("fundamental_hz", fundamental_hz, 0.0)
    t = np.asarray(t_s, dtype=float)
    out = np.full(t.shape, float(offset_m))
    for harmonic, rel in ROTOR_HARMONICS:
        out = out + rel * sine_reference(t, peak_to_peak_m, harmonic * fundamental_hz)
    return out


# ---------------------------------------------------------------------------------------------
# Frequency response


def bode_point(t_s, reference, response, freq_hz: float, discard_s: float = 0.0):
    """Gain (dB) and phase (deg) of ``response`` relative to ``reference`` at one frequency.

    Both signals are fitted by least squares with ``a sin(wt) + b cos(wt) + c`` over the
    largest whole number of periods that ends at the last sample and starts after
    ``discard_s``. Phase is wrapped to (-180, 180]; a lag is negative.

    Args:
      t_s: times, s, shape (M,).
      reference, response: shape (..., M); leading axes are a batch.
      freq_hz: the excitation frequency, Hz.
    Returns:
      ``(gain_db, phase_deg)``, floats or arrays of the batch shape.
    """
    check_range("freq_hz", freq_hz, 0.0, lo_open=True)
    t = np.asarray(t_s, dtype=float)
    period = 1.0 / freq_hz
    t_end = t[-1]
    avail = t_end - max(discard_s, t[0])
    n_periods = math.floor(avail / period + 1e-9)
    if n_periods < 1:
        raise ParameterError(
            f"bode_point: less than one period of {freq_hz:g} Hz after discard_s={discard_s:g}")
    # whole periods ending at the last sample: t in (t_end - n T, t_end]
    start = t_end - n_periods * period
    sel = t > start + 1e-9 * period
    w = 2.0 * np.pi * freq_hz
    ts = t[sel]
    basis = np.stack([np.sin(w * ts), np.cos(w * ts), np.ones_like(ts)], axis=1)
    r = np.asarray(reference, dtype=float)[..., sel]
    y = np.asarray(response, dtype=float)[..., sel]
    coef_r = np.linalg.lstsq(basis, np.moveaxis(r.reshape(-1, ts.size), 0, 1), rcond=None)[0]
    coef_y = np.linalg.lstsq(basis, np.moveaxis(y.reshape(-1, ts.size), 0, 1), rcond=None)[0]
    pr = coef_r[0] + 1j * coef_r[1]
    py = coef_y[0] + 1j * coef_y[1]
    if np.any(np.abs(pr) <= 1e-12 * np.max(np.abs(r), initial=0.0)) or np.any(pr == 0.0):
        raise ParameterError(f"bode_point: the reference has no component at {freq_hz:g} Hz")
    h = py / pr
    gain_db = (20.0 * np.log10(np.abs(h))).reshape(r.shape[:-1])
    phase = np.degrees(np.angle(h))
    phase = np.where(phase <= -180.0, phase + 360.0, phase).reshape(r.shape[:-1])
    if gain_db.ndim == 0:
        return float(gain_db), float(phase)
    return gain_db, phase


def _first_crossing(freq_hz, value, level):
    """First f where ``value`` drops to ``level`` or below, linearly interpolated; nan if none."""
    f = np.asarray(freq_hz, dtype=float)
    v = np.asarray(value, dtype=float)
    if f.ndim != 1 or f.shape != v.shape or f.size < 1:
        raise ParameterError("freq_hz and the sweep values must be 1-D arrays of equal length")
    if np.any(np.diff(f) <= 0.0):
        raise ParameterError("freq_hz must be strictly increasing")
    below = np.flatnonzero(v <= level)
    if below.size == 0:
        return math.nan
    i = below[0]
    if i == 0:
        return float(f[0]) if v[0] == level else math.nan
    return float(f[i - 1] + (level - v[i - 1]) * (f[i] - f[i - 1]) / (v[i] - v[i - 1]))


def f_phase45_hz(freq_hz, phase_deg, lag_deg: float = 45.0) -> float:
    """First sweep frequency at which the phase lag reaches ``lag_deg`` (default 45 deg).

    The phase is unwrapped along the sweep and interpolated linearly between sweep points.
    Returns nan if the lag never reaches ``lag_deg``, or is already beyond it at the first point.
    """
    ph = np.degrees(np.unwrap(np.radians(np.asarray(phase_deg, dtype=float))))
    return _first_crossing(freq_hz, ph, -abs(lag_deg))


def f_gain3db_hz(freq_hz, gain_db, band_db: float = 3.0) -> float:
    """First sweep frequency at which the gain leaves ``±band_db`` (default 3 dB).

    Interpolated linearly on the bound that is crossed. Returns nan if the gain stays within
    the band, or is already outside it at the first point.
    """
    g = np.asarray(gain_db, dtype=float)
    # distance inside the band: >= 0 inside, crosses 0 at whichever bound is left
    margin = band_db - np.abs(g)
    f = np.asarray(freq_hz, dtype=float)
    out = np.flatnonzero(margin < 0.0)
    if out.size == 0:
        _first_crossing(f, margin, 0.0)   # validates the arrays
        return math.nan
    i = out[0]
    if i == 0:
        return math.nan
    bound = band_db if g[i] > 0.0 else -band_db
    return float(f[i - 1] + (bound - g[i - 1]) * (f[i] - f[i - 1]) / (g[i] - g[i - 1]))


# ---------------------------------------------------------------------------------------------
# helpers


def _check_batch(n) -> int:
    if isinstance(n, bool) or int(n) != n or n < 1:
        raise ParameterError(f"n={n!r} must be a positive integer batch size")
    return int(n)


def _as_batch(value, n, name):
    arr = np.asarray(value, dtype=float)
    if arr.ndim == 0:
        return np.full(n, float(arr))
    if arr.shape != (n,):
        raise ParameterError(f"{name} must be a scalar or have shape ({n},), got {arr.shape}")
    return arr
