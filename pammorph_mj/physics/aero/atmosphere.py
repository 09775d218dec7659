"""The flight condition: the International Standard Atmosphere at an altitude and an airspeed.

The atmosphere is AeroSandbox's ``Atmosphere(method="isa")``, its exact reproduction of the ISA
(ISO 2533:1975 / U.S. Standard Atmosphere 1976: troposphere T = 288.15 K - 6.5 K/km h,
p = 101325 Pa (T/288.15)^5.2559, Sutherland's viscosity law). We take density, pressure,
temperature, dynamic viscosity and the speed of sound from it; nothing else.

The laboratory air of the pneumatics (SPEC §1: 293.15 K, 101325 Pa) is a different thing: that
is the air inside the PAMs, this is the air the wing flies through.
"""

from __future__ import annotations

import dataclasses
import functools

from pammorph_mj.core.validation import check_range

G_M_S2 = 9.80665  # standard gravity (ISO 80000-3)


@dataclasses.dataclass(frozen=True)
class Atmosphere:
    """ISA properties at one geopotential altitude (SI)."""

    altitude_m: float
    density_kg_m3: float
    pressure_pa: float
    temperature_k: float
    dynamic_viscosity_pa_s: float
    speed_of_sound_m_s: float


@functools.lru_cache(maxsize=64)
def isa(altitude_m: float) -> Atmosphere:
    """The International Standard Atmosphere at ``altitude_m`` (AeroSandbox, method "isa").

    Args:
      altitude_m: geopotential altitude above mean sea level, -500 to 20000 m (troposphere and
        the lower stratosphere; a UAV flies well inside it).
    """
    check_range("altitude_m", altitude_m, -500.0, 20000.0)
    import aerosandbox as asb

    a = asb.Atmosphere(altitude=float(altitude_m), method="isa")
    return Atmosphere(float(altitude_m), float(a.density()), float(a.pressure()), float(a.temperature()),
                      float(a.dynamic_viscosity()), float(a.speed_of_sound()))


@dataclasses.dataclass(frozen=True)
class FlightCondition:
    """Where and how fast the wing flies, and the load factor it must carry.

    Attributes:
      altitude_m: geopotential altitude [m].
      airspeed_m_s: true airspeed [m/s].
      load_factor: lift / weight the wing must produce when trimmed (1 in cruise).
    """

    altitude_m: float
    airspeed_m_s: float
    load_factor: float = 1.0

    def __post_init__(self):
        check_range("altitude_m", self.altitude_m, -500.0, 20000.0)
        check_range("airspeed_m_s", self.airspeed_m_s, 0.0, 150.0, lo_open=True)
        check_range("load_factor", self.load_factor, -5.0, 10.0)

    @property
    def atmosphere(self) -> Atmosphere:
        return isa(self.altitude_m)

    @property
    def dynamic_pressure_pa(self) -> float:
        """q = rho V^2 / 2 [Pa]."""
        return 0.5 * self.atmosphere.density_kg_m3 * self.airspeed_m_s**2

    @property
    def mach(self) -> float:
        return self.airspeed_m_s / self.atmosphere.speed_of_sound_m_s

    def reynolds(self, chord_m: float) -> float:
        """Chord Reynolds number rho V c / mu."""
        check_range("chord_m", chord_m, 0.0, 100.0, lo_open=True)
        a = self.atmosphere
        return a.density_kg_m3 * self.airspeed_m_s * chord_m / a.dynamic_viscosity_pa_s
