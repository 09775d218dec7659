"""Air as an ideal gas (SPEC §1; thesis §2.3.3–2.3.6)."""

from __future__ import annotations

import dataclasses
import math

from pammorph_mj.core.validation import check_range


@dataclasses.dataclass(frozen=True)
class Air:
    """Properties of the working gas.

    Attributes:
      gas_constant_j_per_kg_k: specific gas constant R.
      temperature_k: supply / room temperature T (upstream temperature of Eq. 5).
      gamma: ratio of specific heats.
      p_atm_pa: atmospheric (exhaust) pressure.
      viscosity_pa_s: dynamic viscosity mu (Eq. 14, 16).
    """

    gas_constant_j_per_kg_k: float = 287.05
    temperature_k: float = 293.15
    gamma: float = 1.4
    p_atm_pa: float = 101325.0
    viscosity_pa_s: float = 1.81e-5

    def __post_init__(self):
        check_range("air.gas_constant_j_per_kg_k", self.gas_constant_j_per_kg_k, 1.0, 1e4)
        check_range("air.temperature_k", self.temperature_k, 150.0, 500.0)
        check_range("air.gamma", self.gamma, 1.0, 2.0, lo_open=True)
        check_range("air.p_atm_pa", self.p_atm_pa, 1e3, 2e5)
        check_range("air.viscosity_pa_s", self.viscosity_pa_s, 1e-6, 1e-3)

    @property
    def rt(self) -> float:
        """R T in J/kg."""
        return self.gas_constant_j_per_kg_k * self.temperature_k

    @property
    def speed_of_sound_m_s(self) -> float:
        """c = sqrt(gamma R T), the wave speed of the tube delay (Eq. 13)."""
        return math.sqrt(self.gamma * self.rt)

    @property
    def critical_ratio(self) -> float:
        """Theoretical choking ratio (2 / (gamma + 1))^(gamma / (gamma - 1)) = 0.528 for air."""
        g = self.gamma
        return (2.0 / (g + 1.0)) ** (g / (g - 1.0))

    def density(self, p_pa):
        """Ideal-gas density at pressure p and temperature T."""
        return p_pa / self.rt
