"""Compressible mass flow through an orifice (thesis Eq. 5–7; ISO 6358).

Three laws, all vectorised over arrays of any (broadcastable) shape:

* ``continuous`` (default): Eq. 5 and 6 with the discharge coefficient of Eq. 7, switching from
  the sonic term C2 to the subsonic term C1 at the *theoretical* critical ratio
  r* = (2/(gamma+1))^(gamma/(gamma-1)) = 0.528, where C1(r*) = C2 exactly. The flow is then
  continuous in r = P_d/P_u and, since C1 falls for r > r* and Eq. 7's C_d falls monotonically on
  [0, 1], non-increasing in r.
* ``thesis``: Eq. 5 literally, with the thesis's critical ratio P_cr (0.3, or 0.1 in the
  valve's deadband). Between P_cr and 0.528 it uses C1, which is smaller than C2 at P_cr and rises
  towards 0.528: the law jumps down at P_cr and then increases with r. Offered for comparison only.
* ``iso6358``: q_m = C P_u rho_0 sqrt(T_0/T) for r <= b, times [1 - ((r-b)/(1-b))^2]^m above,
  with the sonic conductance C obtained from the same area as C = A C_d(0) C2 sqrt(2/(R T)) / rho_0
  so that the three laws agree at r -> 0.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from pammorph_mj.physics.pneumatics.air import Air
from pammorph_mj.core.validation import check_choice, check_range

LAWS = ("continuous", "thesis", "iso6358")


@dataclasses.dataclass(frozen=True)
class OrificeLaw:
    """Which flow law, and its constants.

    Attributes:
      law: one of ``LAWS``.
      p_cr: critical ratio of the literal thesis law in normal operation (thesis §2.3.5: 0.3).
      p_cr_leak: its critical ratio in the valve's deadband leak (thesis §2.3.5: 0.1).
      iso_b: ISO 6358 critical pressure ratio b.
      iso_m: ISO 6358 subsonic index m (0.5 is the standard's elliptic law).
      iso_rho0_kg_m3: ISO 8778 reference density rho_0 (1.185 kg/m^3 at 20 °C, 100 kPa).
    """

    law: str = "continuous"
    p_cr: float = 0.3
    p_cr_leak: float = 0.1
    iso_b: float = 0.3
    iso_m: float = 0.5
    iso_rho0_kg_m3: float = 1.185

    def __post_init__(self):
        check_choice("orifice.law", self.law, LAWS)
        check_range("orifice.p_cr", self.p_cr, 0.0, 1.0, hi_open=True)
        check_range("orifice.p_cr_leak", self.p_cr_leak, 0.0, 1.0, hi_open=True)
        check_range("orifice.iso_b", self.iso_b, 0.0, 1.0, hi_open=True)
        check_range("orifice.iso_m", self.iso_m, 0.1, 2.0)
        check_range("orifice.iso_rho0_kg_m3", self.iso_rho0_kg_m3, 0.1, 10.0)


def discharge_coefficient(r):
    """C_d(r) of Eq. 7 (Pugi et al.), r = P_d / P_u in [0, 1]."""
    r = np.asarray(r, dtype=float)
    return 0.8414 + r * (-0.1001 + r * (0.8415 + r * (-3.9 + r * (4.001 - 1.6827 * r))))


def sonic_term(gamma: float) -> float:
    """C2 of Eq. 6: (2/(gamma+1))^(1/(gamma-1)) sqrt(gamma/(gamma+1)); 0.4842 for air."""
    return (2.0 / (gamma + 1.0)) ** (1.0 / (gamma - 1.0)) * np.sqrt(gamma / (gamma + 1.0))


def subsonic_term(r, gamma: float):
    """C1 of Eq. 6: sqrt(gamma/(gamma-1) [r^(2/gamma) - r^((gamma+1)/gamma)])."""
    r = np.minimum(np.maximum(np.asarray(r, dtype=float), 0.0), 1.0)
    s = r ** (1.0 / gamma)  # r^(2/g) - r^((g+1)/g) = s^2 - r s
    return np.sqrt(gamma / (gamma - 1.0) * np.maximum(s * (s - r), 0.0))


def choked_flow(area_m2, p_u_pa, air: Air, cd=None):
    """Choked mass flow of Eq. 8: A C_d C2 sqrt(2/(R T)) P_u, with C_d = C_d(0) unless given."""
    if cd is None:
        cd = discharge_coefficient(0.0)
    return area_m2 * cd * sonic_term(air.gamma) * np.sqrt(2.0 / air.rt) * p_u_pa


def sonic_conductance_from_area(area_m2, air: Air, law: OrificeLaw):
    """ISO 6358 sonic conductance C (m^3/(s Pa)) equivalent to an area at r -> 0."""
    return choked_flow(area_m2, 1.0, air) / law.iso_rho0_kg_m3


def mass_flow(area_m2, p_u_pa, p_d_pa, air: Air, law: OrificeLaw, leak=False):
    """Mass flow from the upstream to the downstream side of an orifice, kg/s, >= 0.

    Zero when p_d >= p_u (the caller orients the flow; see :func:`signed_mass_flow`).

    Args:
      area_m2: orifice area A, any shape.
      p_u_pa, p_d_pa: absolute pressures, broadcastable with ``area_m2``.
      air: gas properties.
      law: the flow law.
      leak: boolean (array) selecting the deadband critical ratio of the literal thesis law.
    """
    p_u = np.asarray(p_u_pa, dtype=float)
    r = np.minimum(np.maximum(np.asarray(p_d_pa, dtype=float) / p_u, 0.0), 1.0)
    g = air.gamma
    scale = np.sqrt(2.0 / air.rt)
    if law.law == "iso6358":
        b, m = law.iso_b, law.iso_m
        sub = np.maximum(1.0 - ((r - b) / (1.0 - b)) ** 2, 0.0) ** m
        shape = np.where(r <= b, 1.0, sub)
        c = sonic_conductance_from_area(area_m2, air, law)
        return c * p_u * law.iso_rho0_kg_m3 * shape
    c2 = sonic_term(g)
    if law.law == "continuous":
        p_cr = air.critical_ratio
    else:
        p_cr = np.where(leak, law.p_cr_leak, law.p_cr)
    psi = np.where(r <= p_cr, c2, subsonic_term(r, g))
    return area_m2 * discharge_coefficient(r) * p_u * psi * scale


def signed_mass_flow(area_m2, p_1_pa, p_2_pa, air: Air, law: OrificeLaw, leak=False):
    """Mass flow from side 1 to side 2 (negative when it runs from 2 to 1)."""
    p1 = np.asarray(p_1_pa, dtype=float)
    p2 = np.asarray(p_2_pa, dtype=float)
    forward = p1 >= p2
    hi = np.where(forward, p1, p2)
    lo = np.where(forward, p2, p1)
    m = mass_flow(area_m2, hi, lo, air, law, leak)
    return np.where(forward, m, -m)
