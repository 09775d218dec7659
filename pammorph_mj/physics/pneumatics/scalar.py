"""Scalar (one simulation) fast path of the valve-port flows, in plain Python floats.

The numpy functions of :mod:`orifice` and :mod:`tubing` cost about 1.5 ms per step for one
simulation with the fv13 loss (numpy's per-call overhead on one-element arrays, measured by
``make bench``); a MuJoCo callback advancing one line per physics step needs far less. These
functions evaluate the same equations with :mod:`math` and are tested equal to the numpy path
to 1e-12 (tests/test_pneumatics.py). They are used by :class:`PneumaticLine` when N = 1.
"""

from __future__ import annotations

import math

from pammorph_mj.physics.pneumatics.air import Air
from pammorph_mj.physics.pneumatics.orifice import OrificeLaw


def mass_flow(area, p_u, p_d, air: Air, law: OrificeLaw, leak: bool) -> float:
    """Scalar :func:`pammorph_mj.physics.pneumatics.orifice.mass_flow`."""
    r = min(max(p_d / p_u, 0.0), 1.0)
    g = air.gamma
    if law.law == "iso6358":
        b = law.iso_b
        shape = 1.0 if r <= b else max(1.0 - ((r - b) / (1.0 - b)) ** 2, 0.0) ** law.iso_m
        c = area * 0.8414 * _c2(g) * math.sqrt(2.0 / air.rt) / law.iso_rho0_kg_m3
        return c * p_u * law.iso_rho0_kg_m3 * shape
    if law.law == "continuous":
        p_cr = air.critical_ratio
    else:
        p_cr = law.p_cr_leak if leak else law.p_cr
    if r <= p_cr:
        psi = _c2(g)
    else:
        s = r ** (1.0 / g)
        psi = math.sqrt(g / (g - 1.0) * max(s * (s - r), 0.0))
    cd = 0.8414 + r * (-0.1001 + r * (0.8415 + r * (-3.9 + r * (4.001 - 1.6827 * r))))
    return area * cd * p_u * psi * math.sqrt(2.0 / air.rt)


_C2 = {}


def _c2(g):
    v = _C2.get(g)
    if v is None:
        v = _C2[g] = (2.0 / (g + 1.0)) ** (1.0 / (g - 1.0)) * math.sqrt(g / (g + 1.0))
    return v


def fv13_flow(area, p_u, p_d, length, bore, tube_upstream, turbulent, air: Air, law: OrificeLaw, leak,
              tol=1e-11, max_iter=200, guess=None):
    """Scalar :func:`pammorph_mj.physics.pneumatics.tubing.fv13_flow`; returns (mdot, dp, residual, iterations)."""
    m0 = mass_flow(area, p_u, p_d, air, law, leak)
    if m0 <= 0.0:
        return 0.0, 0.0, 0.0, 0
    rho = 0.5 * (p_u + p_d) / air.rt
    a_t = math.pi * bore * bore / 4.0
    c_len = length / (2.0 * bore * rho * a_t * a_t)
    c_re = 4.0 / (math.pi * bore * air.viscosity_pa_s)
    m_switch = 2e4 / c_re
    if turbulent:
        k1 = 0.316 * c_re ** -0.25 * c_len
        k2 = 0.184 * c_re ** -0.2 * c_len
    else:
        k_lam = 64.0 / c_re * c_len

    def drop(m):
        m = max(m, 0.0)
        if turbulent:
            return k1 * m ** 1.75 if m <= m_switch else k2 * m ** 1.8
        return k_lam * m

    def residual(m):
        dp = drop(m)
        if tube_upstream:
            pu, pd = p_u - dp, p_d
        else:
            pu, pd = p_u, p_d + dp
        return m - (mass_flow(area, pu, pd, air, law, leak) if pu > pd else 0.0)

    lo, hi = 0.0, m0
    g_lo, g_hi = -m0, residual(m0)
    if abs(g_hi) <= tol * m0:
        return m0, drop(m0), abs(g_hi) / m0, 0
    m, g = hi, g_hi
    it = 0
    if guess is not None:
        # the same warm-started secant phase as the numpy path, then the bracketed fallback
        x0 = min(max(guess, 0.0), 1.0) * m0
        g0 = residual(x0)
        x1 = min(max(x0 - g0, 0.0), m0)
        g1 = residual(x1)
        for _ in range(6):
            if abs(g1) <= tol * m0:
                break
            denom = g1 - g0
            x2 = x1 - g1 * (x1 - x0) / denom if denom != 0 else x1
            x2 = min(max(x2, 0.0), m0)
            g2 = residual(x2)
            x0, g0, x1, g1 = x1, g1, x2, g2
            it += 1
        if abs(g1) <= tol * m0:
            return x1, drop(x1), abs(g1) / m0, it
    side = 0
    while it < max_iter:
        it += 1
        denom = g_hi - g_lo
        m = (lo * g_hi - hi * g_lo) / denom if denom != 0 else 0.5 * (lo + hi)
        g = residual(m)
        if abs(g) <= tol * m0:
            break
        if g > 0:
            hi, g_hi = m, g
            if side == 1:
                g_lo *= 0.5
            side = 1
        else:
            lo, g_lo = m, g
            if side == -1:
                g_hi *= 0.5
            side = -1
    return m, drop(m), abs(g) / m0, it
