"""Connecting tubing between valve and chamber (thesis §2.3.6, Eq. 13–17).

* Transport delay (Eq. 13): the mass flow leaving the valve reaches the chamber L/c later.
  :class:`DelayLine` is a ring buffer, per batch element, exact to one time step.
* ``fv7`` (Eq. 14): the flow is multiplied by the Richer–Hurmuzlu attenuation
  phi = exp(-R_t R T L / (2 P_d c)), R_t = 32 mu / D^2 (laminar tube resistance).
* ``fv13`` (Eq. 15–17): the Darcy pressure drop dP = f rho u_m^2 L / (2 D) is added to the
  orifice's downstream pressure (inflow) or subtracted from its upstream pressure (exhaust), and
  the flow and the drop are iterated to a common solution. Friction factor laminar 64/Re
  (Eq. 16) or Blasius (Eq. 17). The iteration is solved as a bracketed root of
  g(m) = m - m_orifice(P_u - dP_ex(m), P_d + dP_in(m)), which has exactly one root in
  [0, m_orifice(P_u, P_d)]; a vectorised Illinois (regula falsi) iteration converges to
  |g| < tol * m_0 (tol 1e-12 by default).
* ``none``: no loss (the delay alone).
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from pammorph_mj.physics.pneumatics.air import Air
from pammorph_mj.physics.pneumatics.orifice import OrificeLaw, mass_flow
from pammorph_mj.core.validation import check_choice, check_range

LOSS_MODELS = ("none", "fv7", "fv13")
REGIMES = ("laminar", "turbulent")


@dataclasses.dataclass(frozen=True)
class Tube:
    """Tube geometry and loss model.

    Attributes:
      length_m: valve-to-chamber length L_t.
      bore_m: internal diameter D_t.
      loss_model: one of ``LOSS_MODELS``.
      inflow_regime, exhaust_regime: friction law of ``fv13`` per flow direction.
    """

    length_m: float
    bore_m: float = 0.00635
    loss_model: str = "fv13"
    inflow_regime: str = "turbulent"
    exhaust_regime: str = "laminar"

    def __post_init__(self):
        check_range("tube.length_m", self.length_m, 0.0, 20.0)
        check_range("tube.bore_m", self.bore_m, 1e-4, 0.05)
        check_choice("tube.loss_model", self.loss_model, LOSS_MODELS)
        check_choice("tube.inflow_regime", self.inflow_regime, REGIMES)
        check_choice("tube.exhaust_regime", self.exhaust_regime, REGIMES)

    @property
    def area_m2(self) -> float:
        return math.pi * self.bore_m**2 / 4.0

    @property
    def volume_m3(self) -> float:
        return self.area_m2 * self.length_m

    def delay_s(self, air: Air) -> float:
        """tau = L / c (Eq. 13)."""
        return self.length_m / air.speed_of_sound_m_s


def laminar_resistance(air: Air, bore_m):
    """R_t = 32 mu / D^2 (thesis §2.3.6), Pa s / m^2."""
    return 32.0 * air.viscosity_pa_s / np.asarray(bore_m) ** 2


def fv7_factor(p_d_pa, length_m, bore_m, air: Air):
    """Richer–Hurmuzlu attenuation phi of Eq. 14 in SI units (<= 1)."""
    r_t = laminar_resistance(air, bore_m)
    return np.exp(-r_t * air.rt / (2.0 * np.asarray(p_d_pa)) * np.asarray(length_m) / air.speed_of_sound_m_s)


def reynolds(mdot_kg_s, bore_m, air: Air):
    """Re_D = rho u_m D / mu = 4 |mdot| / (pi D mu)."""
    return 4.0 * np.abs(mdot_kg_s) / (math.pi * np.asarray(bore_m) * air.viscosity_pa_s)


def friction_factor(re, turbulent):
    """Moody friction factor: 64/Re (Eq. 16) or Blasius 0.316 Re^-1/4, 0.184 Re^-1/5 (Eq. 17)."""
    re = np.maximum(np.asarray(re, dtype=float), 1e-12)
    lam = 64.0 / re
    turb = np.where(re <= 2e4, 0.316 * re**-0.25, 0.184 * re**-0.2)
    return np.where(turbulent, turb, lam)


def darcy_pressure_drop(mdot_kg_s, p_mean_pa, length_m, bore_m, turbulent, air: Air):
    """Eq. 15: dP = f rho u_m^2 L / (2 D), rho from the mean pressure (ideal gas at T)."""
    d = np.asarray(bore_m)
    rho = np.asarray(p_mean_pa) / air.rt
    u_m = np.abs(mdot_kg_s) / (rho * math.pi * d**2 / 4.0)
    f = friction_factor(reynolds(mdot_kg_s, d, air), turbulent)
    return f * rho * u_m**2 * np.asarray(length_m) / (2.0 * d)


def _fv13_drop(p_u, p_d, length, bore, turb, air: Air):
    """The tube's pressure drop dP(m) of :func:`fv13_flow` (broadcast arrays in, function out).

    Eq. 15 with u_m = m / (rho A_t) and Re = 4 m / (pi D mu) collapses to dP = K m^n:
    laminar (Eq. 16) n = 1; Blasius (Eq. 17) n = 1.75 below Re = 2e4 and 1.8 above.
    rho comes from the mean of the two end pressures, as the thesis does.
    """
    rho = 0.5 * (p_u + p_d) / air.rt
    a_t = np.pi * bore**2 / 4.0
    c_len = length / (2.0 * bore * rho * a_t**2)        # dP = f m^2 c_len
    c_re = 4.0 / (np.pi * bore * air.viscosity_pa_s)    # Re = c_re m
    k_lam = 64.0 / c_re * c_len
    k_t1 = 0.316 * c_re**-0.25 * c_len
    k_t2 = 0.184 * c_re**-0.2 * c_len
    m_switch = 2e4 / c_re

    def drop(m):
        m = np.maximum(m, 0.0)
        return np.where(turb, np.where(m <= m_switch, k_t1 * m**1.75, k_t2 * m**1.8), k_lam * m)

    return drop


def _fv13_residual(drop, area, p_u, p_d, up, air: Air, law: OrificeLaw, leak):
    """g(m) = m - m_orifice(P_u - dP_ex(m), P_d + dP_in(m)) of :func:`fv13_flow`, returned with dP."""

    def residual(m):
        dp = drop(m)
        pu = np.where(up, p_u - dp, p_u)
        pd = np.where(up, p_d, p_d + dp)
        ok = pu > pd
        pu_safe = np.where(ok, pu, 1.0)
        flow = np.where(ok, mass_flow(area, pu_safe, np.where(ok, pd, 1.0), air, law, leak), 0.0)
        return m - flow, dp

    return residual


def _fv13_warm_start(residual, guess, m0, scale, tol, done, m, g):
    """Warm start of :func:`fv13_flow`: an unmasked secant iteration from the previous step's
    solution, which converges in two or three evaluations; the bracketed iteration takes over
    for any element that has not converged (a kink of the orifice law, a new flow direction).

    Returns (m, g, done, iterations) with the converged elements' m and g replaced."""
    shape = m0.shape
    it = 0
    top = np.maximum(m0, 0.0)
    x0 = np.minimum(np.maximum(np.broadcast_to(guess, shape), 0.0), 1.0) * top
    g0, _ = residual(x0)
    x1 = np.minimum(np.maximum(x0 - g0, 0.0), top)   # one fixed-point step m <- m_orifice(m)
    g1, _ = residual(x1)
    for _ in range(6):
        conv = np.abs(g1) <= tol * scale
        if np.all(conv | done):
            break
        denom = g1 - g0
        safe = denom != 0
        x2 = np.where(safe, x1 - g1 * (x1 - x0) / np.where(safe, denom, 1.0), x1)
        x2 = np.minimum(np.maximum(x2, 0.0), top)
        # a converged element keeps its value: each element's iterates are those it would
        # have alone, so a batch gives the numbers of its single runs
        x2 = np.where(conv, x1, x2)
        g2, _ = residual(x2)
        g2 = np.where(conv, g1, g2)
        x0, g0, x1, g1 = x1, g1, x2, g2
        it += 1
    conv = (np.abs(g1) <= tol * scale) & ~done
    return np.where(conv, x1, m), np.where(conv, g1, g), done | conv, it


def _fv13_illinois(residual, hi, g_hi, m, g, done, scale, tol, max_iter, it):
    """The bracketed Illinois (regula falsi) iteration of :func:`fv13_flow` on [0, m_0], for the
    elements not ``done``, until |g| <= tol * scale or ``max_iter`` iterations in all.

    Returns (m, g, iterations)."""
    shape = hi.shape
    lo = np.zeros(shape)
    g_lo = -hi.copy()                  # g(0) = -m0
    side = np.zeros(shape, dtype=int)
    while not np.all(done) and it < max_iter:
        it += 1
        denom = g_hi - g_lo
        m_new = np.where(denom != 0, (lo * g_hi - hi * g_lo) / np.where(denom != 0, denom, 1.0), 0.5 * (lo + hi))
        g_new, _ = residual(m_new)
        pos = g_new > 0
        # Illinois: halve the retained end's residual when the same side is kept twice
        hi = np.where(pos & ~done, m_new, hi)
        g_hi_new = np.where(pos & ~done, g_new, g_hi)
        lo = np.where(~pos & ~done, m_new, lo)
        g_lo_new = np.where(~pos & ~done, g_new, g_lo)
        g_lo = np.where(pos & ~done & (side == 1), 0.5 * g_lo_new, g_lo_new)
        g_hi = np.where(~pos & ~done & (side == -1), 0.5 * g_hi_new, g_hi_new)
        side = np.where(done, side, np.where(pos, 1, -1))
        m = np.where(done, m, m_new)
        g = np.where(done, g, g_new)
        done = done | (np.abs(g) <= tol * scale)
    return m, g, it


def fv13_flow(area_m2, p_u_pa, p_d_pa, length_m, bore_m, tube_upstream, turbulent, air: Air,
              law: OrificeLaw, leak=False, tol=1e-11, max_iter=200, guess=None):
    """Orifice flow with the Darcy tube loss solved self-consistently (Eq. 5, 15–17).

    Args:
      area_m2, p_u_pa, p_d_pa: orifice area and the pressures at the two ends of the
        orifice-plus-tube path (supply and chamber for inflow, chamber and atmosphere for exhaust).
      length_m, bore_m: tube geometry (arrays broadcastable with the pressures).
      tube_upstream: True where the tube lies upstream of the orifice (exhaust: the drop is
        subtracted from P_u), False where it lies downstream (inflow: added to P_d).
      turbulent: friction law selector, per element.
      tol: relative residual |g(m)| / m_0 at which to stop.
      guess: optional first estimate of m / m_0 per element (e.g. the previous step's), which
        narrows the bracket before the iteration; it changes the iteration count, not the root.
    Returns:
      (mdot, dp, residual, iterations): flow (kg/s, >= 0), the tube pressure drop (Pa), the final
      relative residual per element, and the number of iterations used.
    """
    p_u, p_d, area, up, turb, length, bore, leak = np.broadcast_arrays(
        np.asarray(p_u_pa, dtype=float), np.asarray(p_d_pa, dtype=float), np.asarray(area_m2, dtype=float),
        tube_upstream, turbulent, np.asarray(length_m, dtype=float), np.asarray(bore_m, dtype=float), leak)
    m0 = mass_flow(area, p_u, p_d, air, law, leak)
    residual = _fv13_residual(_fv13_drop(p_u, p_d, length, bore, turb, air), area, p_u, p_d, up, air, law, leak)

    hi = np.array(m0, dtype=float)
    g_hi, _ = residual(hi)             # g(m0) >= 0
    scale = np.where(m0 > 0, m0, 1.0)
    m = hi.copy()
    g = g_hi.copy()
    it = 0
    done = (m0 <= 0) | (np.abs(g_hi) <= tol * scale)
    m = np.where(m0 <= 0, 0.0, m)
    if guess is not None and not np.all(done):
        m, g, done, it = _fv13_warm_start(residual, guess, m0, scale, tol, done, m, g)
    m, g, it = _fv13_illinois(residual, hi, g_hi, m, g, done, scale, tol, max_iter, it)
    _, dp = residual(m)
    return m, dp, np.abs(g) / scale, it


class DelayLine:
    """Ring buffer delaying a batch of signals by a per-element whole number of steps.

    A value pushed at step n is returned at step n + k (k = round(delay / dt)); before that the
    line returns its initial value (0: Eq. 13's "no flow before L/c").
    """

    def __init__(self, delay_steps, n_batch: int):
        self.k = np.broadcast_to(np.asarray(delay_steps, dtype=int), (n_batch,)).copy()
        if np.any(self.k < 0):
            raise ValueError("delay steps must be >= 0")
        self.size = int(self.k.max()) + 1
        self.buf = np.zeros((self.size, n_batch))
        self.idx = 0
        self._cols = np.arange(n_batch)

    def reset(self):
        self.buf[:] = 0.0
        self.idx = 0

    def push_pop(self, value):
        """Stores ``value`` for this step and returns the value pushed k steps ago."""
        self.buf[self.idx] = value
        out = self.buf[(self.idx - self.k) % self.size, self._cols]
        self.idx = (self.idx + 1) % self.size
        return out

    def in_flight(self):
        """Sum of values pushed but not yet returned (times dt: the mass inside the tube)."""
        total = np.zeros(self.buf.shape[1])
        for j in range(1, self.size):
            # entry pushed j steps before the next push is still in flight if j < k + 1 ... i.e. j <= k
            pos = (self.idx - j) % self.size
            total += np.where(j <= self.k, self.buf[pos], 0.0)
        return total

    @staticmethod
    def steps_for(delay_s, dt_s):
        return np.rint(np.asarray(delay_s) / dt_s).astype(int)
