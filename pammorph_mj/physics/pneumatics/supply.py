"""Air supply: an ideal regulator, or a regulator feeding a finite plenum (thesis §2.2, Fig. 9).

The SPTA's 130 in^3 plenum downstream of the regulator cut upstream transients by about 70 %.
The finite-plenum model is a volume at the regulator's set pressure, refilled through an
orifice whose area opens in proportion to the pressure error (a proportional regulator):

    A_reg = A_reg_max * clip((P_set - P_plenum) / droop, 0, 1),

fed from the shop line. Its pressure follows Eq. 4 with the valve's draw as outflow.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from pammorph_mj.physics.pneumatics.air import Air
from pammorph_mj.physics.pneumatics.chamber import ChamberLaw
from pammorph_mj.physics.pneumatics.orifice import OrificeLaw, mass_flow
from pammorph_mj.core.validation import check_choice, check_range

KINDS = ("ideal", "plenum")


@dataclasses.dataclass(frozen=True)
class Supply:
    """Supply parameters (values and sources in data/pneumatics.toml).

    Attributes:
      pressure_pa: regulator set pressure, absolute.
      kind: ``ideal`` (constant pressure) or ``plenum``.
      plenum_volume_m3, line_pressure_pa, regulator_area_m2, regulator_droop_pa: the plenum model.
    """

    pressure_pa: float
    kind: str = "ideal"
    plenum_volume_m3: float = 130 * 0.0254**3
    line_pressure_pa: float = 1.0e6
    regulator_area_m2: float = 2.0e-5
    regulator_droop_pa: float = 2.0e4

    def __post_init__(self):
        check_range("supply.pressure_pa", self.pressure_pa, 1.0e5, 1.2e6)
        check_choice("supply.kind", self.kind, KINDS)
        check_range("supply.plenum_volume_m3", self.plenum_volume_m3, 1e-6, 1.0)
        check_range("supply.line_pressure_pa", self.line_pressure_pa, self.pressure_pa, 3.0e6)
        check_range("supply.regulator_area_m2", self.regulator_area_m2, 0.0, 1e-3)
        check_range("supply.regulator_droop_pa", self.regulator_droop_pa, 1.0, 1e6)


def regulator_flow(p_plenum_pa, supply: Supply, air: Air, law: OrificeLaw):
    """Refill flow of the proportional regulator into the plenum, kg/s."""
    opening = np.clip((supply.pressure_pa - p_plenum_pa) / supply.regulator_droop_pa, 0.0, 1.0)
    return mass_flow(supply.regulator_area_m2 * opening, supply.line_pressure_pa, p_plenum_pa, air, law)


def plenum_rate(p_plenum_pa, mdot_draw_kg_s, supply: Supply, air: Air, law: OrificeLaw, chamber: ChamberLaw):
    """dP/dt of the plenum (Eq. 4 with fixed volume): regulator inflow minus the valve's draw."""
    m_in = regulator_flow(p_plenum_pa, supply, air, law)
    return air.rt / supply.plenum_volume_m3 * (chamber.alpha_in * m_in - chamber.alpha_out * mdot_draw_kg_s), m_in
