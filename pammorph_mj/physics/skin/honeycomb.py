"""Zero-Poisson honeycomb substructure: modified Gibson-Ashby stiffness, thesis §3.3.1-3.3.2.

A cell (Fig. 60) is a pair of parallel ribs joined by a v-shaped bending member: two legs of
length l, thickness t and depth b, each at the angle theta to the ribs, meeting at an apex that
is free to move parallel to the ribs. Stretching the cell perpendicular to the ribs bends each
leg as a guided (both ends rotation-fixed) Euler-Bernoulli beam (Eq. 28):

    delta = F cos(theta) l^3 / (12 E0 I),  I = b t^3 / 12,
    sigma_1 = F / (c b)   (Eq. 29),   eps_1 = delta cos(theta) / (h / 2)   (Eq. 30),
    E1 / E0 = (t / l)^3 sin(theta) / ((c / l) cos^2(theta))   (Eq. 32).

Eq. 32 follows from Eq. 28-31 only when h = 2 l sin(theta): each leg spans half the cell height,
i.e. the legs reach the ribs. :class:`HoneycombCell` therefore derives l from h and theta and
refuses a given l that does not connect, and refuses legs of neighbouring cells that intersect.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from pammorph_mj.core.errors import ParameterError
from pammorph_mj.core.validation import check_range

#: Smallest leg slenderness l / t accepted: Eq. 28 is Euler-Bernoulli beam theory.
MIN_SLENDERNESS = 5.0
#: Relative mismatch accepted between a given leg length and h / (2 sin theta).
CONNECT_RTOL = 0.01


def leg_length(cell_height_m, angle_rad):
    """Leg length l = h / (2 sin theta) for legs that reach both ribs."""
    return np.asarray(cell_height_m, dtype=float) / (2.0 * np.sin(angle_rad))


def e1_over_e0(thickness_m, leg_length_m, cell_width_m, angle_rad):
    """Eq. 32: E1 / E0 = (t / l)^3 sin(theta) / ((c / l) cos^2(theta)). Broadcasts."""
    t_l = np.asarray(thickness_m, dtype=float) / leg_length_m
    c_l = np.asarray(cell_width_m, dtype=float) / leg_length_m
    return t_l ** 3 * np.sin(angle_rad) / (c_l * np.cos(angle_rad) ** 2)


def e1_over_e0_fixed_height(thickness_m, cell_height_m, cell_width_m, angle_rad):
    """Eq. 32 at fixed t, h, c (Fig. 62): 4 t^3 sin^3(theta) / (c h^2 cos^2(theta))."""
    return e1_over_e0(thickness_m, leg_length(cell_height_m, angle_rad), cell_width_m, angle_rad)


def axial_correction(thickness_m, leg_length_m, angle_rad):
    """Factor on Eq. 32 when the legs also stretch axially (Eq. 32 takes them inextensible).

    A vertical force F on a leg with a free apex has components F cos(theta) across the leg
    (bending stiffness k_b = 12 E0 I / l^3) and F sin(theta) along it (k_a = E0 b t / l); the
    rib-normal compliance is cos^2/k_b + sin^2/k_a, so E1 is reduced by
    1 / (1 + (k_b / k_a) tan^2(theta)) with k_b / k_a = (t / l)^2.
    """
    ratio = (np.asarray(thickness_m, dtype=float) / leg_length_m) ** 2
    return 1.0 / (1.0 + ratio * np.tan(angle_rad) ** 2)


def leg_deflection(global_strain, cell_height_m, angle_rad):
    """Transverse deflection delta of one leg at global strain eps_1 (inverse of Eq. 30)."""
    return np.asarray(global_strain, dtype=float) * cell_height_m / (2.0 * np.cos(angle_rad))


def local_bending_strain(global_strain, thickness_m, leg_length_m, cell_height_m, angle_rad):
    """Peak surface strain from bending of a leg, 3 delta t / l^2 (guided beam, M_max = F_perp l / 2).

    With h = 2 l sin(theta) this is 3 (t / l) tan(theta) eps_1.
    """
    delta = leg_deflection(global_strain, cell_height_m, angle_rad)
    return 3.0 * delta * thickness_m / leg_length_m ** 2


def local_axial_strain(global_strain, e1_over_e0_value, cell_width_m, thickness_m, angle_rad):
    """Membrane strain of a leg from the axial force component F sin(theta), F = E1 eps_1 c b."""
    return np.asarray(global_strain, dtype=float) * e1_over_e0_value * cell_width_m * np.sin(angle_rad) / thickness_m


@dataclasses.dataclass(frozen=True)
class HoneycombCell:
    """Geometry and material of one zero-Poisson honeycomb cell (Fig. 60).

    Attributes:
      name: identifier in ``skin/honeycomb.toml``.
      angle_deg: theta, bending member to rib angle.
      member_thickness_m: t, in-plane thickness of a leg.
      cell_height_m: h, rib pitch as built (stretch direction).
      cell_width_m: c, pitch of the V's along the rib.
      depth_m: b, out-of-plane depth.
      modulus_pa, poisson: E0 and nu of the material.
      rib_thickness_m: in-plane thickness of a rib (geometry for the skin model; Eq. 30 takes the
        ribs as rigid and of negligible thickness, as the thesis does).
      rib_raise_m: height of the rib's raised bonding edge above the legs (Fig. 71a).
      rest_fraction: honeycomb length at 0 % skin strain over its as-built length.
      member_length_m: l; None derives it from h and theta, a value is checked against them.
      description: free text.
    """

    name: str
    angle_deg: float
    member_thickness_m: float
    cell_height_m: float
    cell_width_m: float
    depth_m: float
    modulus_pa: float
    poisson: float
    rib_thickness_m: float = 0.0
    rib_raise_m: float = 0.0
    rest_fraction: float = 1.0
    member_length_m: float | None = None
    description: str = ""

    def __post_init__(self):
        where = f"honeycomb {self.name!r}: "
        check_range(where + "angle_deg", self.angle_deg, 0.0, 80.0, lo_open=True)
        check_range(where + "member_thickness_m", self.member_thickness_m, 0.0, 0.01, lo_open=True)
        check_range(where + "cell_height_m", self.cell_height_m, 0.0, 0.2, lo_open=True)
        check_range(where + "cell_width_m", self.cell_width_m, 0.0, 0.5, lo_open=True)
        check_range(where + "depth_m", self.depth_m, 0.0, 0.1, lo_open=True)
        check_range(where + "modulus_pa", self.modulus_pa, 1e3, 1e12)
        check_range(where + "poisson", self.poisson, -1.0, 0.5, lo_open=True)
        check_range(where + "rib_thickness_m", self.rib_thickness_m, 0.0, self.cell_height_m, hi_open=True)
        check_range(where + "rib_raise_m", self.rib_raise_m, 0.0, 0.01)
        check_range(where + "rest_fraction", self.rest_fraction, 0.1, 1.0)
        theta = self.angle_rad
        t, h, c = self.member_thickness_m, self.cell_height_m, self.cell_width_m
        l_connect = float(leg_length(h, theta))
        if self.member_length_m is not None:
            check_range(where + "member_length_m", self.member_length_m, 0.0, 1.0, lo_open=True)
            if abs(self.member_length_m - l_connect) > CONNECT_RTOL * l_connect:
                raise ParameterError(
                    f"{where}bending members do not connect to the ribs: 2 l sin(theta) = "
                    f"{2 * self.member_length_m * math.sin(theta) * 1e3:.3f} mm but the cell height is "
                    f"{h * 1e3:.3f} mm; use l = h / (2 sin theta) = {l_connect * 1e3:.3f} mm or omit member_length_m")
        l = self.leg_length_m
        envelope = l * math.cos(theta) + t / math.sin(theta)
        if envelope > c:
            raise ParameterError(
                f"{where}bending members of neighbouring cells intersect: a V needs "
                f"l cos(theta) + t / sin(theta) = {envelope * 1e3:.2f} mm but cell_width is "
                f"{c * 1e3:.2f} mm; widen the cell or raise angle_deg above "
                f"{math.degrees(min_valid_angle(t, h, c)):.2f} deg")
        if h < 2.0 * t / math.cos(theta):
            raise ParameterError(
                f"{where}the two legs of a V overlap: cell height {h * 1e3:.2f} mm < 2 t / cos(theta) = "
                f"{2 * t / math.cos(theta) * 1e3:.2f} mm")
        if l < MIN_SLENDERNESS * t:
            raise ParameterError(
                f"{where}legs are not slender beams: l / t = {l / t:.2f} < {MIN_SLENDERNESS:g} "
                "(Eq. 28 is Euler-Bernoulli theory)")

    @property
    def angle_rad(self) -> float:
        return math.radians(self.angle_deg)

    @property
    def leg_length_m(self) -> float:
        """l: the given member length, else h / (2 sin theta)."""
        if self.member_length_m is not None:
            return self.member_length_m
        return float(leg_length(self.cell_height_m, self.angle_rad))

    def e1_over_e0(self) -> float:
        """Eq. 32 for this cell."""
        return float(e1_over_e0(self.member_thickness_m, self.leg_length_m, self.cell_width_m, self.angle_rad))

    def modulus_e1_pa(self) -> float:
        """E1 = E0 (E1 / E0): the equivalent modulus over the cell reference area c b."""
        return self.modulus_pa * self.e1_over_e0()

    def force_per_width_n_per_m(self, honeycomb_strain):
        """Force per unit rib length (chordwise width) at a honeycomb strain: E1 b eps_1."""
        return self.modulus_e1_pa() * self.depth_m * np.asarray(honeycomb_strain, dtype=float)

    def local_strain(self, global_strain):
        """Peak local strain in a leg at global strain eps_1: bending plus axial, same sign as eps_1."""
        theta = self.angle_rad
        bend = local_bending_strain(global_strain, self.member_thickness_m, self.leg_length_m,
                                    self.cell_height_m, theta)
        axial = local_axial_strain(global_strain, self.e1_over_e0(), self.cell_width_m,
                                   self.member_thickness_m, theta)
        return bend + axial

    def with_angle(self, angle_deg: float) -> "HoneycombCell":
        """The same t, h, c, b at another angle (the leg length follows), as in Fig. 62."""
        return dataclasses.replace(self, angle_deg=float(angle_deg), member_length_m=None)


def min_valid_angle(thickness_m: float, cell_height_m: float, cell_width_m: float) -> float:
    """Smallest theta [rad] at which the V's fit the cell width: (h/2) cot(theta) + t / sin(theta) = c.

    Solved in closed form: with u = tan(theta / 2), cot = (1 - u^2) / (2u) and 1 / sin = (1 + u^2) / (2u),
    so (h/2)(1 - u^2) + t (1 + u^2) = 2 c u, a quadratic in u.
    """
    h2, t, c = cell_height_m / 2.0, thickness_m, cell_width_m
    qa, qb, qc = t - h2, -2.0 * c, h2 + t
    if abs(qa) < 1e-15:
        u = -qc / qb
    else:
        disc = qb * qb - 4.0 * qa * qc
        roots = [(-qb - math.sqrt(disc)) / (2.0 * qa), (-qb + math.sqrt(disc)) / (2.0 * qa)]
        u = min(r for r in roots if 0.0 < r <= 1.0)
    return 2.0 * math.atan(u)
