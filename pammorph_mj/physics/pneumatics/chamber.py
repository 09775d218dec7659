"""Chamber pressure with variable volume (thesis Eq. 4, after Richer and Hurmuzlu).

    dP/dt = R T / V (alpha_in mdot_in - alpha_out mdot_out) - alpha P (dV/dt) / V

alpha_in = 1.4 (adiabatic filling), alpha_out = 1.0 (isothermal exhaust), alpha = 1.2
(volume change). The mass of air in the chamber is integrated alongside, dm/dt = mdot_in -
mdot_out, so that mass conservation can be checked and the gas temperature implied by Eq. 4,
T_gas = P V / (m R), can be reported. With every alpha = 1 the model is isothermal and
P V = m R T holds exactly.

Eq. 4 has no temperature state, so with alpha_in != alpha_out the pressure drifts away from the
air mass actually delivered: a fill adds dm and raises P by 1.4 R T dm / V, and the exhaust
that brings P back down removes 1.4 dm. Cycled, the delivered mass falls by 0.4 dm per cycle
and becomes negative (tests/test_pneumatics.py). The ``energy`` model is the energy-consistent
alternative: adiabatic, with the gas temperature T_g = P V / (m R) as a state,

    dP/dt = gamma R / V (T_s mdot_in - T_g mdot_out) - gamma P (dV/dt) / V,

so that P V = m R T_g always holds. The default remains Eq. 4, the thesis's model.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from pammorph_mj.physics.pneumatics.air import Air
from pammorph_mj.core.validation import check_choice, check_range
from pammorph_mj.physics.pneumatics.orifice import sonic_term


@dataclasses.dataclass(frozen=True)
class ChamberLaw:
    """The polytropic coefficients of Eq. 4."""

    alpha_in: float = 1.4
    alpha_out: float = 1.0
    alpha_volume: float = 1.2
    model: str = "eq4"

    def __post_init__(self):
        for name in ("alpha_in", "alpha_out", "alpha_volume"):
            check_range(f"chamber.{name}", getattr(self, name), 1.0, 1.4)
        check_choice("chamber.model", self.model, ("eq4", "energy"))


def pressure_rate(p_pa, volume_m3, dvolume_dt_m3_s, mdot_in_kg_s, mdot_out_kg_s, air: Air, law: ChamberLaw,
                  mass_kg=None):
    """dP/dt of Eq. 4 (Pa/s); every argument may be an array of one batch shape.

    With ``law.model == "energy"`` the adiabatic energy balance is used instead, which needs the
    chamber's air mass ``mass_kg`` for the gas temperature.
    """
    if law.model == "energy":
        g = air.gamma
        t_gas = p_pa * volume_m3 / (mass_kg * air.gas_constant_j_per_kg_k)
        return (g * air.gas_constant_j_per_kg_k / volume_m3 * (air.temperature_k * mdot_in_kg_s - t_gas * mdot_out_kg_s)
                - g * p_pa * dvolume_dt_m3_s / volume_m3)
    return (air.rt / volume_m3 * (law.alpha_in * mdot_in_kg_s - law.alpha_out * mdot_out_kg_s)
            - law.alpha_volume * p_pa * dvolume_dt_m3_s / volume_m3)


def fill_rate_choked(area_m2, p_supply_pa, volume_m3, air: Air, law: ChamberLaw, cd):
    """Eq. 9: the constant dP/dt of a fixed vessel filled through a choked orifice."""
    return air.rt / volume_m3 * law.alpha_in * area_m2 * cd * sonic_term(air.gamma) * np.sqrt(2.0 / air.rt) * p_supply_pa


def gas_temperature(p_pa, volume_m3, mass_kg, air: Air):
    """Temperature implied by the ideal-gas law for the chamber's state."""
    return p_pa * volume_m3 / (mass_kg * air.gas_constant_j_per_kg_k)
