"""Valve area characterisation from fixed-vessel pressure histories (thesis §2.3.5, Eq. 8–12).

Filling (supply at constant P_u, chamber the downstream side) in the choked range gives
Eq. 9, dP/dt = (R T / V) alpha_in A C_d C2 sqrt(2/(R T)) P_u; exhausting (chamber the upstream
side) gives Eq. 11, ln(P/P_0) = -(R T / V) alpha_out A C_d C2 sqrt(2/(R T)) t. The thesis treats
C_d as a constant; Eq. 7 makes it depend on P_d/P_u, so here both fits keep C_d(r(t)) inside the
regressor, which reduces to Eq. 9 and Eq. 12 when C_d is constant:

    fill:     P(t) - P(t0)   = A * k alpha_in P_u  * int C_d(r) dt
    exhaust:  ln(P(t)/P(t0)) = -A * k alpha_out    * int C_d(r) dt,     k = (R T / V) C2 sqrt(2/(R T))

A is then the least-squares slope (through the origin) over the samples in the choked range
(r <= the law's critical ratio). The regressor's integral uses the trapezoid rule on the samples.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from pammorph_mj.core.errors import ParameterError
from pammorph_mj.physics.pneumatics.air import Air
from pammorph_mj.physics.pneumatics.chamber import ChamberLaw
from pammorph_mj.physics.pneumatics.orifice import OrificeLaw, discharge_coefficient, sonic_term
from pammorph_mj.core.validation import check_choice
from pammorph_mj.physics.pneumatics.supply import Supply
from pammorph_mj.physics.pneumatics.tubing import Tube
from pammorph_mj.physics.pneumatics.vessel import simulate_vessel


@dataclasses.dataclass(frozen=True)
class AreaFit:
    area_m2: float
    n_samples: int
    rms_residual: float  # in the fitted quantity (Pa for fills, ln units for exhausts)


def _choked_ratio(air: Air, law: OrificeLaw) -> float:
    if law.law == "thesis":
        return law.p_cr
    if law.law == "iso6358":
        return law.iso_b
    return air.critical_ratio


def _cumtrapz(y, t):
    out = np.zeros_like(y)
    out[1:] = np.cumsum(0.5 * (y[1:] + y[:-1]) * np.diff(t))
    return out


def fit_fill_area(t_s, p_pa, p_supply_pa, volume_m3, air: Air, law: OrificeLaw, chamber: ChamberLaw) -> AreaFit:
    """Inflow area from a fill history of a fixed vessel (Eq. 9), choked samples only."""
    t, p = np.asarray(t_s, float), np.asarray(p_pa, float)
    r = p / p_supply_pa
    sel = r <= _choked_ratio(air, law)
    if sel.sum() < 3:
        raise ParameterError("fill history: fewer than 3 samples in the choked range")
    t, p, r = t[sel], p[sel], r[sel]
    k = air.rt / volume_m3 * sonic_term(air.gamma) * np.sqrt(2.0 / air.rt)
    x = k * chamber.alpha_in * p_supply_pa * _cumtrapz(discharge_coefficient(r), t)
    y = p - p[0]
    area = float(x @ y / (x @ x))
    return AreaFit(area, int(sel.sum()), float(np.sqrt(np.mean((y - area * x) ** 2))))


def fit_exhaust_area(t_s, p_pa, volume_m3, air: Air, law: OrificeLaw, chamber: ChamberLaw) -> AreaFit:
    """Exhaust area from an exhaust history of a fixed vessel (Eq. 11–12), choked samples only."""
    t, p = np.asarray(t_s, float), np.asarray(p_pa, float)
    r = air.p_atm_pa / p
    sel = r <= _choked_ratio(air, law)
    if sel.sum() < 3:
        raise ParameterError("exhaust history: fewer than 3 samples in the choked range")
    t, p, r = t[sel], p[sel], r[sel]
    k = air.rt / volume_m3 * sonic_term(air.gamma) * np.sqrt(2.0 / air.rt)
    x = -k * chamber.alpha_out * _cumtrapz(discharge_coefficient(r), t)
    y = np.log(p / p[0])
    area = float(x @ y / (x @ x))
    return AreaFit(area, int(sel.sum()), float(np.sqrt(np.mean((y - area * x) ** 2))))


def synthetic_histories(params, port: int, direction: str, voltages_v, p_supply_pa: float, volume_m3: float,
                        duration_s: float, dt_s: float, tube=None, noise_pa: float = 0.0, seed: int = 0):
    """Simulated fixed-vessel fill ("in") or exhaust ("ex") histories, one per voltage (batched).

    Returns (t, p[T, N]) with optional Gaussian sensor noise of standard deviation ``noise_pa``.
    """
    check_choice("direction", direction, ("in", "ex"))
    v = np.asarray(voltages_v, dtype=float)
    tube = tube if tube is not None else Tube(length_m=0.0, loss_model="none")
    p0 = params.air.p_atm_pa if direction == "in" else p_supply_pa
    hist = simulate_vessel(params, tube, Supply(p_supply_pa), volume_m3, lambda t: v, duration_s, dt_s, v.size,
                           p0_pa=p0, port=port)
    p = hist.p_pa
    if noise_pa > 0:
        p = p + np.random.default_rng(seed).normal(0.0, noise_pa, p.shape)
    # prepend the initial state so that the fit's reference sample is the true start
    t = np.concatenate([[0.0], hist.time_s])
    p = np.vstack([np.full((1, v.size), p0), p])
    return t, p


def characterise(params, port: int, direction: str, voltages_v, t_s, p_pa, p_supply_pa, volume_m3):
    """Fits one area per voltage from histories p[T, N] (Eq. 9 for fills, Eq. 12 for exhausts)."""
    fits = []
    for j in range(len(voltages_v)):
        if direction == "in":
            fits.append(fit_fill_area(t_s, p_pa[:, j], p_supply_pa, volume_m3, params.air, params.orifice, params.chamber))
        else:
            fits.append(fit_exhaust_area(t_s, p_pa[:, j], volume_m3, params.air, params.orifice, params.chamber))
    return fits
