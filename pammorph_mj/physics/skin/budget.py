"""In-plane stiffness budget of a morphing skin (thesis §3.3.4, §3.4.1, Fig. 50, 58, 74).

A skin is FMC + honeycomb + adhesive acting in parallel between the grips. The budget gives the
spanwise force per unit chordwise width each part needs at a skin strain, their sum, the
stiffness shares of Fig. 74, the adhesive shear check of §3.3.4 and the force the cell skin asks
of the actuator (the skin side of Fig. 50).

Constitutive law: **linear in engineering strain** for every part,

    n(eps) = k eps   [N/m of width],

with k built from secant moduli: Table 2 gives "approximate" moduli read from the stress-strain
curves of Fig. 51 over the working range, the honeycomb moduli of Fig. 65 are linear least-squares
fits over 67-133 % length, and the design of Fig. 50 and the measured skin curves of Fig. 58/73
are treated as straight lines by the thesis. A hyperelastic law would need constants the thesis
does not give, and fitted to the same secant at 100 % it would only redistribute force within the
range. A model that must reproduce this budget within 5 % over 0-100 % strain therefore needs a
law linear in engineering strain (e.g. linear springs or tendons between ribs): MuJoCo's 2-D flex
(Saint Venant-Kirchhoff) gives a nominal stress E lambda (lambda^2 - 1) / 2, which is within 5 %
of E eps only below 3.3 % strain (:func:`stvk_over_linear`).

Parts (all per unit chordwise width, spanwise strain eps of the active length):
  * FMC: the ribs (and Skin #2's rods) are bonded to the FMC, which does not stretch over them,
    so the free FMC strains eps / f, f = free share of a rib pitch; the rigid ribs and the
    chordwise fibres hold eps_1 = gamma_12 = 0, so the FMC's stiffness is A22 (Eq. 24), giving
    k = A22 / f.
  * adhesive: the adhesive that strains with the FMC, an equivalent film of thickness t_a, in
    plane strain like the FMC: k = E_a t_a / ((1 - nu_a^2) f).
  * honeycomb: Eq. 32 modulus over the depth b. The honeycomb works from ``rest_fraction`` of its
    as-built length (67 %, §3.3.1), so its strain is r (1 + eps) - 1: it pushes at small skin
    strain and pulls beyond eps = 1 / r - 1 (50 %). Its stiffness is k = r E1 b.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from pammorph_mj.physics.skin.materials import Skin
from pammorph_mj.core.errors import ParameterError
from pammorph_mj.core.validation import check_range

PARTS = ("fmc", "honeycomb", "adhesive")


@dataclasses.dataclass(frozen=True)
class Budget:
    """Force per width of each part of a skin on a strain grid.

    Attributes:
      strain: ``[n]`` skin (engineering) strain of the active length.
      force_per_width_n_per_m: part name ("fmc", "honeycomb", "adhesive", "total") -> ``[n]``.
      stiffness_n_per_m: part name -> d(force per width)/d(strain), constant (linear law).
    """

    skin: str
    strain: np.ndarray
    force_per_width_n_per_m: dict[str, np.ndarray]
    stiffness_n_per_m: dict[str, float]

    def share(self) -> dict[str, float]:
        """Each part's share of the total stiffness (Fig. 74)."""
        total = self.stiffness_n_per_m["total"]
        return {p: self.stiffness_n_per_m[p] / total for p in PARTS}


def fmc_stiffness_n_per_m(skin: Skin, transverse: str = "eq27") -> float:
    """A22 / f: the FMC between ribs, ribs and fibres holding eps_1 = gamma_12 = 0."""
    a22 = skin.fmc.response(transverse).a[1, 1]
    return float(a22 / skin.free_fraction)


def adhesive_stiffness_n_per_m(skin: Skin) -> float:
    """E_a t_a / ((1 - nu_a^2) f): the equivalent adhesive film, strained with the free FMC."""
    adh = skin.adhesive
    return float(adh.modulus_pa * skin.adhesive_film_m / ((1.0 - adh.poisson ** 2) * skin.free_fraction))


def honeycomb_stiffness_n_per_m(skin: Skin) -> float:
    """r E1 b: the honeycomb's force per width per unit skin strain."""
    hc = skin.honeycomb
    return float(hc.rest_fraction * hc.modulus_e1_pa() * hc.depth_m)


def honeycomb_strain(skin: Skin, strain):
    """Honeycomb strain relative to its as-built length at a skin strain: r (1 + eps) - 1."""
    r = skin.honeycomb.rest_fraction
    return r * (1.0 + np.asarray(strain, dtype=float)) - 1.0


def force_per_width(skin: Skin, strain, transverse: str = "eq27", honeycomb_preload: bool = True) -> Budget:
    """Spanwise force per chordwise width [N/m] of each part and in total, linear law.

    Args:
      skin: the skin.
      strain: ``[n]`` engineering strain of the active length, 0 = rest, 1 = 100 %.
      transverse: FMC micromechanics, "eq27" (the thesis's corrected one) or "eq19".
      honeycomb_preload: True: the honeycomb starts at ``rest_fraction`` of its as-built length
        (§3.3.1); False: it starts unstrained (force r E1 b eps, same stiffness).
    """
    strain = np.atleast_1d(np.asarray(strain, dtype=float))
    check_range("strain", strain, -0.5, 2.0)
    k = {
        "fmc": fmc_stiffness_n_per_m(skin, transverse),
        "honeycomb": honeycomb_stiffness_n_per_m(skin),
        "adhesive": adhesive_stiffness_n_per_m(skin),
    }
    k["total"] = sum(k[p] for p in PARTS)
    hc = skin.honeycomb
    if honeycomb_preload:
        hc_force = hc.force_per_width_n_per_m(honeycomb_strain(skin, strain))
    else:
        hc_force = k["honeycomb"] * strain
    forces = {"fmc": k["fmc"] * strain, "honeycomb": np.asarray(hc_force), "adhesive": k["adhesive"] * strain}
    forces["total"] = forces["fmc"] + forces["honeycomb"] + forces["adhesive"]
    return Budget(skin.name, strain, forces, k)


def fmc_strip_force_n(laminate_response, width_m: float, strain):
    """Force [N] on a free FMC strip (Fig. 58: 51 mm x 152 mm) pulled spanwise: E2 t_s w eps."""
    return laminate_response.spanwise_stiffness_n_per_m * width_m * np.asarray(strain, dtype=float)


def adhesive_shear_stress_pa(force_per_width_n_per_m, bond_depth_m: float):
    """§3.3.4: mean shear stress in the bond strip that transfers the FMC force, n / depth."""
    return np.asarray(force_per_width_n_per_m, dtype=float) / bond_depth_m


def adhesive_safety_factor(force_per_width_n_per_m, bond_depth_m: float, first_tear_pa: float):
    """First-tear shear strength over the shear stress the bond strip carries."""
    return first_tear_pa / adhesive_shear_stress_pa(force_per_width_n_per_m, bond_depth_m)


def bond_force_per_width_n_per_m(skin: Skin, strain: float, transverse: str = "eq27") -> float:
    """Force per width the FMC-to-substructure bond must transfer: the FMC plus its adhesive film.

    The substructure, not the FMC, is attached to the mechanism (§3.3.4), so the bond carries
    everything that strains with the FMC.
    """
    b = force_per_width(skin, [strain], transverse)
    return float(b.force_per_width_n_per_m["fmc"][0] + b.force_per_width_n_per_m["adhesive"][0])


def required_force_n(skin: Skin, extension_m, transverse: str = "eq27", margin: float = 0.0,
                     honeycomb_preload: bool = True):
    """Force [N] the actuator must supply to extend the skin's active region by ``extension_m``.

    The skin side of Fig. 50: total force per width times the chordwise width, at strain
    extension / active length. ``margin`` scales it up (the design of Fig. 50 added 15 %).

    Args:
      extension_m: ``[n]`` extension of the active length from rest (cell skin: 0 to 9.2 cm).
    """
    check_range("margin", margin, 0.0, 1.0)
    extension_m = np.atleast_1d(np.asarray(extension_m, dtype=float))
    strain = extension_m / skin.active_length_m
    b = force_per_width(skin, strain, transverse, honeycomb_preload)
    return (1.0 + margin) * b.force_per_width_n_per_m["total"] * skin.width_m


@dataclasses.dataclass(frozen=True)
class SkinLaw:
    """A skin's in-plane force F(x) = preload + k x (N, x = extension in m), from its budget.

    Attributes:
      stiffness_n_m: k.
      preload_n: F(0) (negative: the pre-compressed honeycomb pushes at rest).
      active_length_m: active region at rest.
      width_m: chord of the skin.
    """

    stiffness_n_m: float
    preload_n: float
    active_length_m: float
    width_m: float

    def force_n(self, extension_m):
        return self.preload_n + self.stiffness_n_m * np.asarray(extension_m, dtype=float)


def linear_law(skin: Skin, transverse: str = "eq27") -> SkinLaw:
    """Fits the linear law to :func:`required_force_n` over the active length and checks it is
    linear (to 1e-9 rel.): what one tendon spring, or n in series, can represent."""
    x = np.linspace(0.0, skin.active_length_m, 11)
    f = required_force_n(skin, x, transverse)
    k, f0 = np.polyfit(x, f, 1)
    if np.max(np.abs(f0 + k * x - f)) > 1e-9 * np.max(np.abs(f)):
        raise ParameterError("the skin budget is not linear in extension: a tendon spring cannot represent it")
    return SkinLaw(float(k), float(f0), float(skin.active_length_m), float(skin.width_m))


def stvk_over_linear(strain):
    """Nominal stress of a Saint Venant-Kirchhoff strip over the linear law at the same E.

    Uniaxial StVK: P = E lambda (lambda^2 - 1) / 2; linear: E eps; ratio (1 + eps)(2 + eps) / 2.
    """
    e = np.asarray(strain, dtype=float)
    return (1.0 + e) * (2.0 + e) / 2.0
