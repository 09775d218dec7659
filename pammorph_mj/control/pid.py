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
from typing import NamedTuple

import numpy as np
import scipy.signal

from pammorph_mj.core.errors import ParameterError
from pammorph_mj.core.validation import check_choice, check_range
from pammorph_mj.control._batch import _as_batch, _check_batch
from pammorph_mj.physics.pneumatics import load_valve_spec

INCH_M = 0.0254

ANTIWINDUP_CHOICES = ("back-calculation", "clamping", "none")


def valve_defaults(params) -> None:
    """Fills a frozen params object's ``bias_v``, ``v_min``, ``v_max`` left None with the valve's
    neutral signal and input range (``pneumatics.toml [valve]``, their one source)."""
    if params.bias_v is None or params.v_min is None or params.v_max is None:
        valve = load_valve_spec()
        for name, value in (("bias_v", valve.neutral_v), ("v_min", valve.signal_min_v), ("v_max", valve.signal_max_v)):
            if getattr(params, name) is None:
                object.__setattr__(params, name, float(value))




# ---------------------------------------------------------------------------------------------
# PID parameters, state and the step law


@dataclasses.dataclass(frozen=True)
class Gains:
    """Parallel-form gains ``kp + ki / s + kd s`` (what a tuning rule gives, :mod:`.tuning`)."""

    kp: float
    ki: float
    kd: float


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
      bias_v: output at zero action, V; None: the valve's neutral signal (``pneumatics.toml [valve] neutral_v``).
      v_min, v_max: output saturation, V; None: the valve's input range (``[valve] signal_min_v``,
        ``signal_max_v``).
      direction: -1 or +1, sign of the action in the output (see the module docstring;
        -1 for the SPTA, where a lower valve voltage fills the PAM and increases the displacement).
      antiwindup: "back-calculation", "clamping" or "none".
      tracking_tau_s: back-calculation tracking time, s; None picks ``sqrt(Ti Td)`` (PID) or
        ``Ti`` (PI), and never less than ``dt_s``.
    """

    kp: float
    ki: float
    kd: float
    dt_s: float
    derivative_tau_s: float = 0.0
    bias_v: float | None = None
    v_min: float | None = None
    v_max: float | None = None
    direction: int = -1
    antiwindup: str = "back-calculation"
    tracking_tau_s: float | None = None

    def __post_init__(self):
        valve_defaults(self)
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
    def from_gains(cls, gains: Gains, dt_s: float, **kwargs) -> "PIDParams":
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
