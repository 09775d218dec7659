"""Prandtl's lifting line, solved by Glauert's Fourier series over the full (asymmetric) span.

The wing runs from y = -s_left to y = +s_right (s > 0, y to the right, measured from the
aircraft's plane of symmetry). With b = s_left + s_right, y_c = (s_right - s_left) / 2 and
y = y_c - (b/2) cos(theta), theta in [0, pi] (0 at the left tip), the circulation is

    Gamma(theta) = 2 b V sum_{n=1}^{N} A_n sin(n theta)

with every n (odd and even: an asymmetric wing has even terms). Prandtl's equation at each
collocation station theta_j = j pi / (N + 1) (Anderson, *Fundamentals of Aerodynamics*, §5.3.3;
Glauert, *The Elements of Aerofoil and Airscrew Theory*, ch. XI) is

    sum_n A_n sin(n theta_j) [4 b / (a0 c_j) + n / sin(theta_j)] = alpha_j - alpha_L0,j

a linear system in A. Closed forms on the coefficients (reference area S, span b, AR = b^2/S):

    CL = pi AR A_1,    CDi = pi AR sum n A_n^2,    e = A_1^2 / sum n A_n^2,
    lift per span / q = 2 Gamma / V,    alpha_i(theta) = sum n A_n sin(n theta) / sin(theta),
    roll / q = -int y (2 Gamma/V) dy = -pi b^2 (y_c A_1 - b A_2 / 4)

(roll positive right wing down, body axes: x forward, y right, z down). The model assumes an
unswept wing, attached flow and a linear section (cl = a0 (alpha - alpha_L0)); the elliptic
wing is its exact solution (one term), which the tests check.
"""

from __future__ import annotations

import dataclasses
import math
from typing import Callable

import numpy as np

from pammorph_mj.core.errors import ParameterError
from pammorph_mj.core.validation import check_range

SpanFunction = Callable[[np.ndarray], np.ndarray]


@dataclasses.dataclass(frozen=True)
class LiftingLineSolution:
    """Glauert coefficients of one wing and what follows from them.

    Attributes:
      coefficients: ``[N]`` A_1 .. A_N.
      span_m: b = s_left + s_right.
      y_center_m: (s_right - s_left) / 2, the wing's mid-span station.
      area_m2: planform area int c dy (Fejer's rule on the stations, as every span integral here).
      theta: ``[N]`` collocation angles; y_m ``[N]`` their stations.
      chord_m, alpha_rad, alpha_zero_lift_rad, lift_slope_per_rad: ``[N]`` section data there.
    """

    coefficients: np.ndarray
    span_m: float
    y_center_m: float
    area_m2: float
    theta: np.ndarray
    y_m: np.ndarray
    chord_m: np.ndarray
    alpha_rad: np.ndarray
    alpha_zero_lift_rad: np.ndarray
    lift_slope_per_rad: np.ndarray

    @property
    def n_modes(self) -> int:
        return len(self.coefficients)

    @property
    def aspect_ratio(self) -> float:
        return self.span_m**2 / self.area_m2

    # --- wing totals (coefficients on the wing's own area and span) ---
    @property
    def lift_coefficient(self) -> float:
        return math.pi * self.aspect_ratio * float(self.coefficients[0])

    @property
    def induced_drag_coefficient(self) -> float:
        n = np.arange(1, self.n_modes + 1)
        return math.pi * self.aspect_ratio * float(np.sum(n * self.coefficients**2))

    @property
    def span_efficiency(self) -> float:
        n = np.arange(1, self.n_modes + 1)
        return float(self.coefficients[0] ** 2 / np.sum(n * self.coefficients**2))

    # --- dimensional, per unit dynamic pressure ---
    @property
    def lift_over_q_m2(self) -> float:
        """L / q = pi b^2 A_1 [m^2]."""
        return math.pi * self.span_m**2 * float(self.coefficients[0])

    @property
    def induced_drag_over_q_m2(self) -> float:
        n = np.arange(1, self.n_modes + 1)
        return math.pi * self.span_m**2 * float(np.sum(n * self.coefficients**2))

    @property
    def roll_moment_over_q_m3(self) -> float:
        """Rolling moment / q about the plane of symmetry, positive right wing down [m^3]."""
        a1 = float(self.coefficients[0])
        a2 = float(self.coefficients[1]) if self.n_modes > 1 else 0.0
        return -math.pi * self.span_m**2 * (self.y_center_m * a1 - self.span_m * a2 / 4.0)

    # --- distributions ---
    def _theta_of(self, y_m):
        y = np.asarray(y_m, dtype=float)
        c = (self.y_center_m - y) / (0.5 * self.span_m)
        if np.any(np.abs(c) > 1.0 + 1e-12):
            raise ParameterError(f"stations outside the span [{self.y_center_m - self.span_m / 2:g}, "
                                 f"{self.y_center_m + self.span_m / 2:g}] m")
        return np.arccos(np.clip(c, -1.0, 1.0))

    def circulation_over_v_m(self, y_m=None):
        """Gamma / V [m] at stations ``y_m`` (default: the collocation stations)."""
        th = self.theta if y_m is None else self._theta_of(y_m)
        n = np.arange(1, self.n_modes + 1)
        return 2.0 * self.span_m * (np.sin(np.multiply.outer(th, n)) @ self.coefficients)

    def lift_per_span_over_q_m(self, y_m=None):
        """Section lift per unit span / q = c cl = 2 Gamma / V [m]."""
        return 2.0 * self.circulation_over_v_m(y_m)

    def induced_angle_rad(self, y_m=None):
        """Downwash angle alpha_i = w / V (finite at the tips for a finite series)."""
        th = self.theta if y_m is None else self._theta_of(y_m)
        th = np.clip(th, 1e-9, math.pi - 1e-9)
        n = np.arange(1, self.n_modes + 1)
        return (np.sin(np.multiply.outer(th, n)) @ (n * self.coefficients)) / np.sin(th)

    @property
    def section_cl(self):
        """cl at the collocation stations."""
        return self.lift_per_span_over_q_m() / self.chord_m

    @property
    def span_weights_m(self):
        """Weights w_j with int f dy ~ sum w_j f(y_j) for a smooth section quantity f(y) (chord,
        profile drag): Fejer's second rule on the stations."""
        return 0.5 * self.span_m * fejer_weights(self.n_modes)

    @property
    def circulation_weights_m(self):
        """Weights for integrands built from the circulation (lift, roll, induced drag): the
        trapezoidal rule in theta, (b/2) sin(theta_j) pi / (N + 1), exact for them because
        sin(n theta) sin(theta) (times cos(theta), or a second Fourier sum) is a trigonometric
        polynomial of degree < 2 (N + 1)."""
        return 0.5 * self.span_m * np.sin(self.theta) * math.pi / (self.n_modes + 1)


def fejer_weights(n_nodes: int) -> np.ndarray:
    """Fejer's second rule on u = cos(theta_j), theta_j = j pi / (n_nodes + 1): int_{-1}^{1} f du.

    Exact for polynomials of degree n_nodes - 1 in u; spectrally accurate for smooth f (Waldvogel,
    BIT 46 (2006) 195-202). The lifting line's collocation stations are these nodes.
    """
    n = n_nodes + 1
    th = np.arange(1, n) * math.pi / n
    k = np.arange(1, n // 2 + 1)
    s = np.sin(np.outer(th, 2 * k - 1)) @ (1.0 / (2 * k - 1))
    return 4.0 * np.sin(th) / n * s


def solve(s_left_m: float, s_right_m: float, chord_m: SpanFunction, alpha_rad: SpanFunction,
          alpha_zero_lift_rad: SpanFunction, lift_slope_per_rad: float | SpanFunction,
          n_modes: int = 48) -> LiftingLineSolution:
    """Solves Prandtl's lifting-line equation on the full span.

    Args:
      s_left_m, s_right_m: semispans to the left and right tips (> 0) [m].
      chord_m, alpha_rad, alpha_zero_lift_rad: functions of the station y [m] (arrays in, arrays
        out): chord, geometric angle of attack (incl. twist), zero-lift angle (incl. flaps).
      lift_slope_per_rad: section lift slope a0, a number or a function of y.
      n_modes: N, the number of Fourier terms and collocation stations.
    """
    check_range("s_left_m", s_left_m, 0.0, 1.0e3, lo_open=True)
    check_range("s_right_m", s_right_m, 0.0, 1.0e3, lo_open=True)
    check_range("n_modes", n_modes, 1, 400)
    b = float(s_left_m + s_right_m)
    yc = 0.5 * float(s_right_m - s_left_m)
    j = np.arange(1, n_modes + 1)
    th = j * math.pi / (n_modes + 1)
    y = yc - 0.5 * b * np.cos(th)
    c = np.broadcast_to(np.asarray(chord_m(y), dtype=float), y.shape).copy()
    a = np.broadcast_to(np.asarray(alpha_rad(y), dtype=float), y.shape).copy()
    a0l = np.broadcast_to(np.asarray(alpha_zero_lift_rad(y), dtype=float), y.shape).copy()
    slope = lift_slope_per_rad(y) if callable(lift_slope_per_rad) else lift_slope_per_rad
    a0 = np.broadcast_to(np.asarray(slope, dtype=float), y.shape).copy()
    check_range("chord_m", c, 0.0, 1.0e3, lo_open=True)
    check_range("lift_slope_per_rad", a0, 0.0, 20.0, lo_open=True)
    n = np.arange(1, n_modes + 1)
    sn = np.sin(np.outer(th, n))
    m = sn * (4.0 * b / (a0 * c))[:, None] + sn * n[None, :] / np.sin(th)[:, None]
    coef = np.linalg.solve(m, a - a0l)
    return LiftingLineSolution(coef, b, yc, float(np.sum(0.5 * b * fejer_weights(n_modes) * c)),
                               th, y, c, a, a0l, a0)
