"""A fixed vessel on a pneumatic line: the rig of thesis §2.3.5–2.3.7 (Fig. 17, 21).

:func:`simulate_vessel` runs a batch of lines against a fixed volume for a voltage signal and
returns decimated histories together with the air-mass bookkeeping needed for conservation
checks.
"""

from __future__ import annotations

import dataclasses
from typing import Callable, Sequence

import numpy as np

from pammorph_mj.physics.pneumatics.chamber import gas_temperature
from pammorph_mj.physics.pneumatics.line import PneumaticLine, PneumaticParams
from pammorph_mj.physics.pneumatics.supply import Supply
from pammorph_mj.physics.pneumatics.tubing import Tube
from pammorph_mj.core.validation import check_range


@dataclasses.dataclass
class VesselHistory:
    """Histories of a batch of N fixed-vessel runs, sampled every ``record_every`` steps.

    Attributes:
      time_s: (T,) sample times.
      voltage_v, p_pa, mdot_valve_kg_s, mdot_chamber_kg_s, gas_temperature_k: (T, N).
      mass_kg: (N,) final air mass in vessel and tube volume; mass0_kg: initial.
      valve_mass_kg: (N,) time integral of the net valve flow (as the integrator applies it).
      tube_mass_kg: (N,) air in flight in the tube delay at the end.
      dt_s: the integration step.
    """

    time_s: np.ndarray
    voltage_v: np.ndarray
    p_pa: np.ndarray
    mdot_valve_kg_s: np.ndarray
    mdot_chamber_kg_s: np.ndarray
    gas_temperature_k: np.ndarray
    mass0_kg: np.ndarray
    mass_kg: np.ndarray
    valve_mass_kg: np.ndarray
    tube_mass_kg: np.ndarray
    dt_s: float
    pv_mass_kg: np.ndarray = None

    def pv_mass_drift_rel(self):
        """(P V / (R T) - m) / (P V / (R T)) at the end: 0 for an isothermal Eq. 4 (all alpha = 1)."""
        return (self.pv_mass_kg - self.mass_kg) / self.pv_mass_kg

    def mass_balance_rel_error(self):
        """|change of vessel air mass - (integrated net valve flow - air still in the tube)| / max mass."""
        expected = self.valve_mass_kg - self.tube_mass_kg
        actual = self.mass_kg - self.mass0_kg
        return np.abs(actual - expected) / np.maximum(self.mass_kg, self.mass0_kg)


def simulate_vessel(params: PneumaticParams, tubes: Sequence[Tube] | Tube, supply: Supply | Sequence[Supply],
                    volume_m3: float, signal: Callable[[float], np.ndarray], duration_s: float, dt_s: float,
                    n: int, record_every: int = 1, p0_pa=None, port: int = 2) -> VesselHistory:
    """Runs N vessel lines for ``duration_s``.

    Args:
      signal: t -> (N,) valve voltages at time t (the voltage is held over each step).
      record_every: keep every k-th step in the histories.
    """
    check_range("volume_m3", volume_m3, 1e-7, 1.0)
    check_range("duration_s", duration_s, 0.0, 1e4, lo_open=True)
    line = PneumaticLine(params, tubes, supply, dt_s, n=n, port=port)
    line.reset(p0_pa=p0_pa, volume0_m3=volume_m3)
    steps = int(round(duration_s / dt_s))
    rec = []
    vol = volume_m3 + line.tube_volume
    mass0 = line.m.copy()
    valve_mass = np.zeros(n)
    for i in range(steps):
        t = i * dt_s
        u = signal(t)
        flows = line.step(u, volume_m3)
        valve_mass += flows.valve_net * dt_s
        if i % record_every == 0:
            rec.append((t, np.broadcast_to(u, (n,)).copy(), line.p.copy(), flows.valve_net.copy(),
                        flows.chamber_net.copy(), gas_temperature(line.p, vol, line.m, params.air)))
    cols = list(zip(*rec))
    return VesselHistory(np.array(cols[0]) + dt_s, np.array(cols[1]), np.array(cols[2]), np.array(cols[3]),
                         np.array(cols[4]), np.array(cols[5]), mass0, line.m.copy(), valve_mass,
                         line.mass_in_tube(), dt_s, line.p * vol / params.air.rt)
