"""Reference signals (sine, 4-blade rotor), open-loop valve signals (sine, triangle, square about
the valve's neutral) and frequency-response figures (Bode points, corners)."""

from __future__ import annotations
import math
import numpy as np
from scipy import signal as sps
from pammorph_mj.core.errors import ParameterError
from pammorph_mj.core.validation import check_range
from pammorph_mj.control.pid import INCH_M
from pammorph_mj.physics.pneumatics import load_valve_spec
from pammorph_mj.physics.pneumatics.valve import check_voltage


# ---------------------------------------------------------------------------------------------
# Open-loop valve signals (§2.3.7-2.3.8, Fig. 21-27, 31-33)

SHAPES = ("sine", "triangle", "square")


def waveform(shape: str, phase):
    """Unit waveform in [-1, 1] of the given shape at phase 2 pi f t; all start rising from 0."""
    if shape == "sine":
        return np.sin(phase)
    if shape == "triangle":
        return sps.sawtooth(phase + np.pi / 2, width=0.5)
    if shape == "square":
        return sps.square(phase)
    raise ParameterError(f"signal {shape!r} is not one of {list(SHAPES)}")


def valve_signal(shape, freq_hz, amplitude_v, t, valve=None):
    """The valve's neutral (4.8 V) minus amplitude x waveform: the first half-cycle opens port 2
    to the supply. ``valve``: a :class:`~pammorph_mj.physics.pneumatics.ValveSpec` (default
    ``pneumatics.toml [valve]``).

    Raises ParameterError if the signal leaves the valve's input range (amplitude too large)."""
    valve = valve if valve is not None else load_valve_spec()
    u = valve.neutral_v - amplitude_v * waveform(shape, 2 * np.pi * freq_hz * t)
    return check_voltage(u, valve, f"valve signal (neutral {valve.neutral_v:g} V - amplitude {amplitude_v:g} V)")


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
