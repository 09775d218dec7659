"""Ziegler-Nichols tuning from the ultimate gain, and relay feedback (Astrom-Hagglund)."""

from __future__ import annotations
import dataclasses
import math
from typing import Callable
import numpy as np
from pammorph_mj.core.errors import ParameterError
from pammorph_mj.core.validation import check_choice, check_range
from pammorph_mj.control.pid import Gains, valve_defaults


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
      bias_v, direction, v_min, v_max: as in :class:`PIDParams` (None: the valve's).
    """

    amplitude_v: float
    hysteresis_m: float = 0.0
    bias_v: float | None = None
    direction: int = -1
    v_min: float | None = None
    v_max: float | None = None

    def __post_init__(self):
        valve_defaults(self)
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
