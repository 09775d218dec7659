"""The SPTA's nonlinear return spring (thesis §2.3.2, Eq. 3, Fig. 14): three C1-joined pieces."""

from __future__ import annotations
import dataclasses
import math
import numpy as np
from pammorph_mj.core.validation import check_range


# --------------------------------------------------------------------------------------------
# Parameters
# --------------------------------------------------------------------------------------------

@dataclasses.dataclass(frozen=True)
class SpringCurve:
    """Total tension of the four springs vs extension s (thesis §2.3.2, Fig. 14): three pieces.

    ``k_initial`` up to ``knee_start``; the slope then falls linearly to ``k_final`` at
    ``knee_end``; ``k_final`` beyond. Zero for s < 0 (slack). C1-continuous and increasing.
    """

    k_initial_n_per_m: float
    knee_start_m: float
    knee_end_m: float
    k_final_n_per_m: float

    def __post_init__(self):
        check_range("k_initial_n_per_m", self.k_initial_n_per_m, 0.0, 1e8, lo_open=True)
        check_range("knee_start_m", self.knee_start_m, 0.0, 0.1)
        check_range("knee_end_m", self.knee_end_m, self.knee_start_m, 0.2, lo_open=True)
        check_range("k_final_n_per_m", self.k_final_n_per_m, 0.0, self.k_initial_n_per_m, lo_open=True)

    @property
    def force_at_knee_start_n(self) -> float:
        return self.k_initial_n_per_m * self.knee_start_m

    @property
    def force_at_knee_end_n(self) -> float:
        d = self.knee_end_m - self.knee_start_m
        return self.force_at_knee_start_n + 0.5 * (self.k_initial_n_per_m + self.k_final_n_per_m) * d

    def pieces(self) -> list[tuple[float, float, np.ndarray]]:
        """The three polynomials as (s_lo, s_hi, coefficients in powers of s, highest first)."""
        k1, k2, s1, s2 = self.k_initial_n_per_m, self.k_final_n_per_m, self.knee_start_m, self.knee_end_m
        a = 0.5 * (k2 - k1) / (s2 - s1)  # F = F1 + k1 u + a u^2, u = s - s1
        f1 = k1 * s1
        quad = np.array([a, k1 - 2 * a * s1, f1 - k1 * s1 + a * s1**2])
        lin3 = np.array([k2, self.force_at_knee_end_n - k2 * s2])
        return [(0.0, s1, np.array([k1, 0.0])), (s1, s2, quad), (s2, math.inf, lin3)]


def spring_force(extension_m, curve: SpringCurve):
    """Total spring tension (N, >= 0) at spring extension ``extension_m`` (any shape)."""
    s = np.asarray(extension_m, dtype=float)
    k1, k2, s1, s2 = curve.k_initial_n_per_m, curve.k_final_n_per_m, curve.knee_start_m, curve.knee_end_m
    u = np.clip(s, s1, s2) - s1
    knee = k1 * u + 0.5 * (k2 - k1) / (s2 - s1) * u**2
    return np.where(s <= 0.0, 0.0,
                    k1 * np.minimum(s, s1) + knee + k2 * np.maximum(s - s2, 0.0))


def spring_rate(extension_m, curve: SpringCurve):
    """dF/ds of :func:`spring_force` (N/m)."""
    s = np.asarray(extension_m, dtype=float)
    k1, k2, s1, s2 = curve.k_initial_n_per_m, curve.k_final_n_per_m, curve.knee_start_m, curve.knee_end_m
    frac = (np.clip(s, s1, s2) - s1) / (s2 - s1)
    return np.where(s < 0.0, 0.0, k1 + (k2 - k1) * frac)
