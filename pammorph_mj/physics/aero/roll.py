"""Roll of the span-morphing UAV: the wing's roll moment as a table of the two tip strains, and
the airframe's one-degree-of-freedom roll (docs/aero.md).

The lifting line is linear in the angle-of-attack distribution, and a steady roll rate adds
p y / V to it, so at a fixed root angle of attack the rolling-moment coefficient is exactly

    Cl(eps_L, eps_R, p_hat) = Cl0(eps_L, eps_R) + Cl_p(eps_L, eps_R) p_hat,   p_hat = p b0 / (2 V)

(both on the rest wing's S0 b0, positive right wing down). :class:`RollTable` solves the lifting
line on a grid of strain pairs once per flight condition and interpolates bilinearly, so a
control loop at 1 kHz reads the wing's moment at its current extensions without a solve per
period (tests: the table against direct solves). It also tabulates the lift on each tip's
morphing cell, the air load that changes with the cell's own extension.

The airframe: I_xx p' = q S0 b0 Cl. With Cl0 held over a control period dt the solution is
exponential (:func:`roll_rate_step`), exact for the linear model whatever dt.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from pammorph_mj.core.validation import check_range
from pammorph_mj.physics.aero.atmosphere import FlightCondition
from pammorph_mj.physics.aero.wing import UavWing

_P_HAT = 0.01   # the roll-rate parameter of the damping solve (any value: the model is linear in it)


def _cell_lift_over_q_m2(wing: UavWing, sol, strain: float, tip: str) -> float:
    """int c cl dy over the cell(s) of one tip, / q [m^2] (Gauss-Legendre on the cell's span)."""
    cp = wing.params.cell
    n = wing.params.wing.cells_per_tip
    y0 = wing.cell_inboard_station_m(0, strain)
    y1 = y0 + n * (cp.span_rest_m + cp.active_rest_m * strain)
    g, w = np.polynomial.legendre.leggauss(48)
    y = y0 + 0.5 * (y1 - y0) * (g + 1.0)
    wy = y if tip == "right" else -y
    return float(0.5 * (y1 - y0) * np.sum(w * sol.lift_per_span_over_q_m(wy)))


@dataclasses.dataclass(frozen=True)
class RollTable:
    """Cl0, Cl_p and the cells' lift on a grid of (left, right) strains at one flight condition.

    Attributes:
      strains: ``[n]`` grid of each tip's strain, 0 .. max_strain.
      cl0, clp: ``[n, n]`` indexed [left, right].
      cell_lift_left_over_q_m2, cell_lift_right_over_q_m2: ``[n, n]`` lift on each tip's cells / q.
      alpha_deg: the wing's root angle of attack (held).
      dynamic_pressure_pa, airspeed_m_s, reference_area_m2, reference_span_m: of the condition.
    """

    strains: np.ndarray
    cl0: np.ndarray
    clp: np.ndarray
    cell_lift_left_over_q_m2: np.ndarray
    cell_lift_right_over_q_m2: np.ndarray
    alpha_deg: float
    dynamic_pressure_pa: float
    airspeed_m_s: float
    reference_area_m2: float
    reference_span_m: float

    @classmethod
    def build(cls, wing: UavWing, flight: FlightCondition, n_grid: int = 11, mean_strain: float = 0.5,
              alpha_deg: float | None = None) -> "RollTable":
        """Solves the lifting line at every grid pair (2 n_grid^2 solves).

        Args:
          alpha_deg: held angle of attack; default the trim of the symmetric wing at ``mean_strain``
            (the aircraft trimmed at the mean extension the roll command works about).
        """
        check_range("n_grid", n_grid, 2, 201)
        s = np.linspace(0.0, wing.params.cell.max_strain, n_grid)
        a = wing.trim_alpha_deg(flight, mean_strain, mean_strain) if alpha_deg is None else float(alpha_deg)
        cl0 = np.empty((n_grid, n_grid))
        clp = np.empty_like(cl0)
        lift_l = np.empty_like(cl0)
        lift_r = np.empty_like(cl0)
        for i, el in enumerate(s):
            for j, er in enumerate(s):
                st = wing.solve(flight, a, el, er, drag=False)
                cl0[i, j] = st.roll_moment_coefficient
                clp[i, j] = (wing.solve(flight, a, el, er, drag=False, roll_rate_hat=_P_HAT).roll_moment_coefficient
                             - cl0[i, j]) / _P_HAT
                lift_l[i, j] = _cell_lift_over_q_m2(wing, st.solution, el, "left")
                lift_r[i, j] = _cell_lift_over_q_m2(wing, st.solution, er, "right")
        return cls(s, cl0, clp, lift_l, lift_r, a, flight.dynamic_pressure_pa, flight.airspeed_m_s,
                   wing.reference_area_m2, wing.reference_span_m)

    def _interp(self, table, strain_left, strain_right):
        s = self.strains
        el = np.clip(np.asarray(strain_left, dtype=float), s[0], s[-1])
        er = np.clip(np.asarray(strain_right, dtype=float), s[0], s[-1])
        h = s[1] - s[0]
        i = np.clip(((el - s[0]) / h).astype(int), 0, s.size - 2)
        j = np.clip(((er - s[0]) / h).astype(int), 0, s.size - 2)
        u = (el - s[i]) / h
        v = (er - s[j]) / h
        return ((1 - u) * (1 - v) * table[i, j] + u * (1 - v) * table[i + 1, j]
                + (1 - u) * v * table[i, j + 1] + u * v * table[i + 1, j + 1])

    def coefficients(self, strain_left, strain_right):
        """(Cl0, Cl_p) at the strain pairs (arrays broadcast), bilinear in the grid."""
        return self._interp(self.cl0, strain_left, strain_right), self._interp(self.clp, strain_left, strain_right)

    def roll_moment_coefficient(self, strain_left, strain_right, roll_rate_rad_s=0.0):
        """Cl of the strain pairs at roll rate p [rad/s]."""
        cl0, clp = self.coefficients(strain_left, strain_right)
        return cl0 + clp * self.roll_rate_hat(roll_rate_rad_s)

    def roll_rate_hat(self, roll_rate_rad_s):
        return np.asarray(roll_rate_rad_s, dtype=float) * self.reference_span_m / (2.0 * self.airspeed_m_s)

    def cell_lift_n(self, strain_left, strain_right):
        """(lift on the left tip's cells, on the right tip's) [N] at p = 0."""
        q = self.dynamic_pressure_pa
        return (q * self._interp(self.cell_lift_left_over_q_m2, strain_left, strain_right),
                q * self._interp(self.cell_lift_right_over_q_m2, strain_left, strain_right))

    def differential_slope(self, mean_strain: float = 0.5, half_range: float = 0.4) -> float:
        """dCl0 / d(eps_R - eps_L) about ``mean_strain`` (least squares over +/- half_range)."""
        d = np.linspace(-2 * half_range, 2 * half_range, 9)
        cl0, _ = self.coefficients(mean_strain - d / 2, mean_strain + d / 2)
        return float(np.polyfit(d, cl0, 1)[0])

    def roll_moment_n_m(self, cl) -> np.ndarray:
        return self.dynamic_pressure_pa * self.reference_area_m2 * self.reference_span_m * np.asarray(cl)


def roll_rate_step(roll_rate_rad_s, cl0, clp, dt_s: float, table: RollTable, roll_inertia_kg_m2: float):
    """One period of I_xx p' = q S b (Cl0 + Cl_p p b / 2V) with Cl0, Cl_p held: the exact solution.

    Args:
      roll_rate_rad_s, cl0, clp: arrays of one shape (one entry per aircraft).
    Returns:
      p after ``dt_s`` [rad/s].
    """
    check_range("roll_inertia_kg_m2", roll_inertia_kg_m2, 0.0, lo_open=True)
    k = table.roll_moment_n_m(1.0) / roll_inertia_kg_m2          # q S b / I  [1/s^2]
    a = k * np.asarray(cl0, dtype=float)                         # [rad/s^2]
    b = k * np.asarray(clp, dtype=float) * table.reference_span_m / (2.0 * table.airspeed_m_s)   # [1/s], < 0
    p = np.asarray(roll_rate_rad_s, dtype=float)
    small = np.abs(b * dt_s) < 1e-12
    safe_b = np.where(small, -1.0, b)
    p_inf = -a / safe_b
    return np.where(small, p + a * dt_s, p_inf + (p - p_inf) * np.exp(safe_b * dt_s))


def roll_mode_time_constant_s(table: RollTable, roll_inertia_kg_m2: float, strain: float = 0.5) -> float:
    """tau = -I / (q S b Cl_p b / 2V) of the symmetric wing at ``strain``."""
    _, clp = table.coefficients(strain, strain)
    return float(-roll_inertia_kg_m2 / (table.roll_moment_n_m(clp) * table.reference_span_m
                                        / (2.0 * table.airspeed_m_s)))


def steady_roll_rate_rad_s(table: RollTable, strain_left: float, strain_right: float) -> float:
    """p at which the roll damping balances the differential's moment: -Cl0 / Cl_p x 2V / b."""
    cl0, clp = table.coefficients(strain_left, strain_right)
    return float(-cl0 / clp * 2.0 * table.airspeed_m_s / table.reference_span_m)


__all__ = ["RollTable", "roll_mode_time_constant_s", "roll_rate_step", "steady_roll_rate_rad_s"]
