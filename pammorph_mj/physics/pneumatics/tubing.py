"""Connecting tubing between valve and chamber (thesis §2.3.6, Eq. 13–17).

* Transport delay (Eq. 13): the mass flow leaving the valve reaches the chamber L/c later.
  :class:`DelayLine` delays by a fractional number of steps (linear interpolation between the
  two neighbouring steps), per batch element, delivering every pushed value exactly once.
* ``fv7`` (Eq. 14): the flow is multiplied by the Richer–Hurmuzlu attenuation
  phi = exp(-R_t R T L / (2 P_d c)), R_t = 32 mu / D^2 (laminar tube resistance).
* ``fv13`` (Eq. 15–17): the Darcy pressure drop dP = f rho u_m^2 L / (2 D) is added to the
  orifice's downstream pressure (inflow) or subtracted from its upstream pressure (exhaust), and
  the flow and the drop are iterated to a common solution. Friction factor laminar 64/Re
  (Eq. 16) or Blasius (Eq. 17). The iteration is solved as a bracketed root of
  g(m) = m - m_orifice(P_u - dP_ex(m), P_d + dP_in(m)), which has exactly one root in
  [0, m_orifice(P_u, P_d)]; a vectorised Illinois (regula falsi) iteration converges to
  |g| < tol * m_0 (tol 1e-12 by default).
* ``isothermal``: compressible isothermal pipe flow (Fanno-type flow at the supply temperature,
  the tube long against its bore so that the wall keeps the gas at T): along the tube
  p_1^2 - p_2^2 = G^2 R T (f L / D + 2 ln(p_1 / p_2)), G = mdot / A_t, with choking where the
  velocity reaches the isothermal limit sqrt(R T) (p = G sqrt(R T)) at the tube's exit. The
  friction factor is Churchill's (1977) single correlation for a smooth tube, continuous
  through laminar, transitional and turbulent flow (64/Re below Re ~ 2000). Solved with the
  orifice like ``fv13`` (same bracketed iteration on the flow), the tube's inlet pressure from
  Newton iterations of the isothermal relation; the exhaust flow is bounded by the tube's
  choked flow. Not a thesis model: the thesis's ``fv13`` takes the density at the mean of the
  two end pressures and has no choking.
* ``none``: no loss (the delay alone).
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from pammorph_mj.physics.pneumatics.air import Air
from pammorph_mj.physics.pneumatics.orifice import OrificeLaw, mass_flow
from pammorph_mj.core.validation import check_choice, check_range

LOSS_MODELS = ("none", "fv7", "fv13", "isothermal")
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


def churchill_friction_factor(re):
    """Darcy friction factor of a smooth tube, Churchill (1977), all Reynolds numbers:
    f = 8 [(8/Re)^12 + (A + B)^-1.5]^(1/12), A = (2.457 ln(Re/7)^0.9)^16 (roughness 0),
    B = (37530/Re)^16. Continuous and smooth through the transition; 64/Re in the laminar
    limit, within ~2 % of Blasius at Re 4e3-1e5."""
    re = np.maximum(np.asarray(re, dtype=float), 1e-12)
    a = (2.457 * 0.9 * np.log(np.maximum(re / 7.0, 1.0 + 1e-12))) ** 16
    b = (37530.0 / re) ** 16
    return 8.0 * ((8.0 / re) ** 12 + (a + b) ** -1.5) ** (1.0 / 12.0)


_NEWTON_MAX = 60
_NEWTON_TOL = 1e-15


def _iso_inlet_pressure(a, k_fric, p_exit):
    """p_1 > p_exit of p_1^2 - p_e^2 = a (K + 2 ln(p_1 / p_e)), a = G^2 R T (Newton; the
    function is convex and increasing there, and the start sqrt(p_e^2 + a K) lies left of the
    root, so the iterates approach it from the right after the first step)."""
    p1 = np.sqrt(p_exit**2 + a * k_fric)
    for _ in range(_NEWTON_MAX):
        f = p1 * p1 - p_exit * p_exit - a * (k_fric + 2.0 * np.log(p1 / p_exit))
        step = f / (2.0 * p1 - 2.0 * a / p1)
        p1 = p1 - step
        if np.all(np.abs(step) <= _NEWTON_TOL * p1):
            break
    return p1


def _iso_outlet_pressure(a, k_fric, p_in):
    """p_2 in (sqrt(a), p_in) of p_in^2 - p_2^2 = a (K + 2 ln(p_in / p_2)) where the tube is not
    choked (Newton from sqrt(p_in^2 - a K), right of the root of a convex increasing function)."""
    p2 = np.sqrt(np.maximum(p_in * p_in - a * k_fric, a))
    for _ in range(_NEWTON_MAX):
        f = p2 * p2 - p_in * p_in + a * (k_fric + 2.0 * np.log(p_in / p2))
        step = f / (2.0 * p2 - 2.0 * a / p2)
        p2 = p2 - step
        if np.all(np.abs(step) <= _NEWTON_TOL * p2):
            break
    return p2


def _iso_k(m, length, bore, air: Air):
    """K = f L / D with Churchill's f at the flow's Reynolds number."""
    return churchill_friction_factor(reynolds(m, bore, air)) * length / bore


def isothermal_choked_flow(p_in_pa, length_m, bore_m, air: Air):
    """The largest flow (kg/s) an isothermal tube passes from an inlet pressure: exit velocity
    sqrt(R T), i.e. 1/r^2 = 1 + K - 2 ln r with r = p_exit / p_in, mdot = A p_in r / sqrt(R T);
    K follows the flow (fixed point, the friction factor varies as Re^-0.2 at most)."""
    p_in, length, bore = np.broadcast_arrays(np.asarray(p_in_pa, float), np.asarray(length_m, float),
                                             np.asarray(bore_m, float))
    a_t = np.pi * bore**2 / 4.0
    sq = math.sqrt(air.rt)

    def image(m):
        k = _iso_k(m, length, bore, air)
        # y = 1/r^2: y - ln y = 1 + K, Newton from y0 = 1 + K + ln(1 + K) (left of the root)
        y = 1.0 + k + np.log(1.0 + k)
        for _ in range(_NEWTON_MAX):
            step = (y - np.log(y) - 1.0 - k) / (1.0 - 1.0 / y)
            y = y - step
            if np.all(np.abs(step) <= _NEWTON_TOL * y):
                break
        return a_t * p_in / np.sqrt(y) / sq

    # m = image(m) by the secant method on m - image(m), from a fixed-point step
    x0 = a_t * p_in / sq * 0.5
    s0 = x0 - image(x0)
    x1 = x0 - s0
    for _ in range(_NEWTON_MAX):
        s1 = x1 - image(x1)
        if np.all(np.abs(s1) <= 1e-14 * x1):
            break
        den = s1 - s0
        x2 = np.where(den != 0, x1 - s1 * (x1 - x0) / np.where(den != 0, den, 1.0), x1)
        x0, s0, x1 = x1, s1, x2
    return x1


def isothermal_tube_pressures(m, p_known, length, bore, tube_upstream, air: Air):
    """(p_inlet, p_outlet) of the tube carrying ``m`` (kg/s, >= 0).

    ``tube_upstream`` False (inflow: the chamber pressure ``p_known`` is downstream): the exit
    pressure is the chamber's, or the choked exit pressure G sqrt(R T) if higher; the inlet
    follows. True (exhaust: ``p_known`` is the chamber at the inlet): the exit pressure, or
    min(G sqrt(R T), p_in) where ``m`` exceeds the choked flow (callers bound ``m`` by
    :func:`isothermal_choked_flow`)."""
    a_t = np.pi * bore**2 / 4.0
    m = np.maximum(m, 1e-30)
    a = (m / a_t) ** 2 * air.rt
    k = _iso_k(m, length, bore, air)
    sqa = np.sqrt(a)
    p_exit = np.maximum(p_known, sqa)
    # exhaust elements get a = 0 in the inflow Newton iteration (root p_exit at once)
    p_in_inflow = _iso_inlet_pressure(np.where(tube_upstream, 0.0, a), k, p_exit)
    choked = a * (1.0 + k + np.log(p_known**2 / a)) >= p_known**2
    # choked and inflow elements get a = 0 in the exhaust Newton iteration (root p_known at once)
    skip = choked | ~np.asarray(tube_upstream, dtype=bool)
    p_out = np.where(choked, np.minimum(sqa, p_known), _iso_outlet_pressure(np.where(skip, 0.0, a), k, p_known))
    return np.where(tube_upstream, p_known, p_in_inflow), np.where(tube_upstream, p_out, p_exit)


def isothermal_flow(area_m2, p_u_pa, p_d_pa, length_m, bore_m, tube_upstream, air: Air,
                    law: OrificeLaw, leak=False, tol=1e-11, max_iter=200, guess=None):
    """Orifice flow in series with an isothermal tube (the ``isothermal`` loss model).

    Same ends and arguments as :func:`fv13_flow` (no friction regime: Churchill's factor
    covers both). The flow is the root of g(m) = m - m_orifice on [0, hi], hi the orifice's
    lossless flow, and for exhaust also at most the tube's choked flow; where g(hi) <= 0 there
    the tube is choked and passes hi. ``guess`` (m / hi of the previous step) warm-starts it as
    :func:`fv13_flow`'s (the iteration count changes, not the root). Returns (mdot, dp, residual, iterations) like
    :func:`fv13_flow`; dp is the tube's pressure drop."""
    p_u, p_d, area, up, length, bore, leak = np.broadcast_arrays(
        np.asarray(p_u_pa, dtype=float), np.asarray(p_d_pa, dtype=float), np.asarray(area_m2, dtype=float),
        tube_upstream, np.asarray(length_m, dtype=float), np.asarray(bore_m, dtype=float), leak)
    m0 = mass_flow(area, p_u, p_d, air, law, leak)
    p_ch = np.where(up, p_u, p_d)

    def residual(m):
        p_in, p_out = isothermal_tube_pressures(m, p_ch, length, bore, up, air)
        pu = np.where(up, p_out, p_u)
        pd = np.where(up, p_d, p_in)
        ok = pu > pd
        flow = np.where(ok, mass_flow(area, np.where(ok, pu, 1.0), np.where(ok, pd, 1.0), air, law, leak), 0.0)
        return m - flow, p_in - p_out

    hi = m0
    # the tube's choked flow bounds the exhaust only where m0 itself would choke it (else m0 is
    # below the choked flow already)
    m0f = np.maximum(m0, 1e-30)
    a0 = (m0f / (np.pi * bore**2 / 4.0)) ** 2 * air.rt
    k0 = _iso_k(m0f, length, bore, air)
    chk = up & (m0 > 0) & (a0 * (1.0 + k0 + np.log(p_u**2 / a0)) >= p_u**2)
    if np.any(chk):
        hi = np.where(chk, np.minimum(m0, isothermal_choked_flow(np.where(chk, p_u, 1e5), length, bore, air)), m0)
    g_hi, _ = residual(hi)
    scale = np.where(m0 > 0, m0, 1.0)
    done = (m0 <= 0) | (g_hi <= tol * scale)
    m = np.where(m0 <= 0, 0.0, hi)
    g = np.where(done, 0.0, g_hi)
    it = 0
    if guess is not None and not np.all(done):
        m, g, done, it = _fv13_warm_start(residual, guess, hi, scale, tol, done, m, g)
    m, g, it = _fv13_illinois(residual, hi, g_hi, m, g, done, scale, tol, max_iter, it)
    _, dp = residual(m)
    return m, np.where(m > 0, dp, 0.0), np.abs(g) / scale, it


def split_delay(delay_steps):
    """A delay in (fractional) steps d = tau / dt as k = floor(d) and f = d - k.

    A delay within 1e-9 of a whole number of steps is taken as whole (f = 0), so that a delay
    meant as k steps is not split by rounding of tau / dt. The native plugin does the same
    (native/src/pam.c, split_delay)."""
    d = np.asarray(delay_steps, dtype=float)
    whole = np.abs(d - np.rint(d)) <= 1e-9
    k = np.where(whole, np.rint(d), np.floor(d)).astype(int)
    f = np.where(whole, 0.0, d - k)
    return k, f


class DelayLine:
    """Fractional transport delay (Eq. 13) of a batch of flows, by linear interpolation.

    A delay of d = k + f steps (k whole, 0 <= f < 1): a value q pushed at step n is delivered
    as a = (1 - f) q at step n + k and q - a at step n + k + 1, so every value pushed is
    delivered exactly once, in full (mass is conserved to rounding of one subtraction), and the
    output is the linear interpolation between the two neighbouring steps,
    (1 - f) q_{n-k} + f q_{n-k-1}. The line is a schedule: slot j holds what is due j steps from
    now; its sum is the air in flight. Before anything arrives the line returns 0 (Eq. 13's
    "no flow before L/c"). With f = 0 it is the whole-step delay.

    Args:
      delay_steps: tau / dt per element (float; see :func:`split_delay`).
      n_batch: batch size.
    """

    def __init__(self, delay_steps, n_batch: int):
        d = np.broadcast_to(np.asarray(delay_steps, dtype=float), (n_batch,))
        if np.any(d < 0) or not np.all(np.isfinite(d)):
            raise ValueError("delay steps must be finite and >= 0")
        self.k, self.frac = split_delay(d)
        self.size = int((self.k + (self.frac > 0)).max()) + 1
        self.buf = np.zeros((self.size, n_batch))
        self.idx = 0
        self._cols = np.arange(n_batch)
        self._split = self.frac > 0

    def reset(self):
        self.buf[:] = 0.0
        self.idx = 0

    def push_pop(self, value):
        """Schedules ``value`` (this step's input) and returns what is due at this step."""
        q = np.broadcast_to(np.asarray(value, dtype=float), self.k.shape)
        a = np.where(self._split, (1.0 - self.frac) * q, q)
        cols = self._cols
        self.buf[(self.idx + self.k) % self.size, cols] += a
        if np.any(self._split):
            s = self._split
            self.buf[(self.idx + self.k[s] + 1) % self.size, cols[s]] += q[s] - a[s]
        out = self.buf[self.idx].copy()
        self.buf[self.idx] = 0.0
        self.idx = (self.idx + 1) % self.size
        return out

    def in_flight(self):
        """Sum of what is scheduled but not yet delivered (times dt: the mass inside the tube)."""
        return self.buf.sum(axis=0)

    @staticmethod
    def steps_for(delay_s, dt_s):
        """tau / dt as a (fractional) number of steps."""
        return np.asarray(delay_s, dtype=float) / dt_s
