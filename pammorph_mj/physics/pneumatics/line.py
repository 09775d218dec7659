"""One pneumatic line: supply -> valve port -> tube -> chamber, for a batch of N simulations.

The line owns the pneumatic state (chamber pressure and air mass, spool position, the tube's
delay lines, the plenum pressure) so that reset and re-run are exact. It is advanced one fixed
time step at a time by :meth:`PneumaticLine.step`, given the valve voltage and the chamber volume
and its rate (a fixed vessel, or a PAM whose volume follows the MuJoCo state).

Per step, with the state at t_n:
  1. the spool moves towards the commanded voltage (optional 5 ms lag);
  2. the valve's supply-side path and exhaust-side path give their mass flows from the end
     pressures (supply / atmosphere and chamber), with the tube loss of each element's model;
  3. the flows enter the tube's delay lines (Eq. 13) and leave them L/c later into the chamber;
  4. the chamber pressure (Eq. 4) and mass advance by one explicit Euler step; the plenum too.

Flows are signed positive into the chamber; reverse flow (chamber above supply, or below
atmosphere) is allowed, with the tube on the correct side of the orifice.
"""

from __future__ import annotations

import dataclasses
from typing import Sequence

import numpy as np

from pammorph_mj.core.errors import ParameterError, SimulationDiverged
from pammorph_mj.physics.pneumatics.air import Air
from pammorph_mj.physics.pneumatics.chamber import ChamberLaw, pressure_rate
from pammorph_mj.physics.pneumatics.orifice import OrificeLaw, mass_flow
from pammorph_mj.physics.pneumatics.supply import Supply, plenum_rate
from pammorph_mj.physics.pneumatics.tubing import DelayLine, Tube, fv7_factor, fv13_flow, isothermal_flow
from pammorph_mj.physics.pneumatics.valve import ValveAreas, ValveSpec, check_voltage, spool_step
from pammorph_mj.core.validation import check_choice, check_range


@dataclasses.dataclass(frozen=True)
class PneumaticParams:
    """Everything about the pneumatics that is not per simulation."""

    air: Air
    orifice: OrificeLaw
    chamber: ChamberLaw
    valve: ValveSpec
    areas: ValveAreas


@dataclasses.dataclass
class StepFlows:
    """Mass flows of one step, kg/s, each of shape (N,), positive into the chamber.

    valve_in / valve_ex: at the valve, through the supply path and the exhaust path.
    chamber_in / chamber_ex: the same after the tube delay, as they reach the chamber.
    """

    valve_in: np.ndarray
    valve_ex: np.ndarray
    chamber_in: np.ndarray
    chamber_ex: np.ndarray

    @property
    def valve_net(self):
        return self.valve_in + self.valve_ex

    @property
    def chamber_net(self):
        return self.chamber_in + self.chamber_ex


def path_flow(area, p_res, p_ch, tube_len, tube_bore, loss_fv7, loss_fv13, turb_into, turb_out_of,
              air: Air, law: OrificeLaw, leak, guess=None, loss_iso=None):
    """Signed flow (into the chamber positive) of an orifice between a reservoir and the tube.

    The tube lies between the orifice and the chamber: for flow into the chamber it is
    downstream of the orifice (its drop adds to the back pressure), for flow out of the chamber
    it is upstream (its drop lowers the orifice's upstream pressure).

    ``guess`` (an (N,) array of m / m_0, updated in place) warm-starts the fv13 iteration.
    ``loss_iso`` selects the isothermal compressible tube (tubing.isothermal_flow) per element.
    """
    into = p_res >= p_ch
    p_u = np.where(into, p_res, p_ch)
    p_d = np.where(into, p_ch, p_res)
    m = mass_flow(area, p_u, p_d, air, law, leak)
    if np.any(loss_fv7):
        # Eq. 14 with P_d the pressure downstream of the flow, as the thesis reads Richer-Hurmuzlu
        m = np.where(loss_fv7, m * fv7_factor(p_d, tube_len, tube_bore, air), m)
    if np.any(loss_fv13):
        sel = loss_fv13 & (m > 0)
        if np.any(sel):
            turb = np.where(into, turb_into, turb_out_of)
            m13, _, _, _ = fv13_flow(area[sel], p_u[sel], p_d[sel], tube_len[sel], tube_bore[sel],
                                     ~into[sel], turb[sel], air, law, leak[sel],
                                     guess=None if guess is None else guess[sel])
            if guess is not None:
                guess[sel] = m13 / m[sel]
            m = m.copy()
            m[sel] = m13
    if loss_iso is not None and np.any(loss_iso):
        sel = loss_iso & (m > 0)
        if np.any(sel):
            m_iso, _, _, _ = isothermal_flow(area[sel], p_u[sel], p_d[sel], tube_len[sel], tube_bore[sel],
                                             ~into[sel], air, law, leak[sel],
                                             guess=None if guess is None else guess[sel])
            if guess is not None:
                guess[sel] = m_iso / m[sel]
            m = m.copy()
            m[sel] = m_iso
    return np.where(into, m, -m)


class PneumaticLine:
    """A batch of N independent valve-port -> tube -> chamber lines.

    Args:
      params: shared pneumatic parameters.
      tubes: one Tube per simulation (length N), or one for all.
      supplies: one Supply per simulation, or one for all.
      port: valve port, 2 or 4.
      dt_s: fixed time step.
      n: batch size.
    """

    def __init__(self, params: PneumaticParams, tubes: Tube | Sequence[Tube], supplies: Supply | Sequence[Supply],
                 dt_s: float, n: int = 1, port: int = 2):
        check_range("dt_s", dt_s, 1e-7, 1e-2)
        check_choice("port", port, (2, 4))
        self.params = params
        self.n = int(n)
        self.dt = float(dt_s)
        self.port = port
        tubes = [tubes] * self.n if isinstance(tubes, Tube) else list(tubes)
        supplies = [supplies] * self.n if isinstance(supplies, Supply) else list(supplies)
        if len(tubes) != self.n or len(supplies) != self.n:
            raise ParameterError(f"need {self.n} tubes and supplies, got {len(tubes)} and {len(supplies)}")
        self.tubes, self.supplies = tubes, supplies
        air = params.air
        self.tube_len = np.array([t.length_m for t in tubes])
        self.tube_bore = np.array([t.bore_m for t in tubes])
        self.tube_volume = np.array([t.volume_m3 for t in tubes])
        self.fv7 = np.array([t.loss_model == "fv7" for t in tubes])
        self.fv13 = np.array([t.loss_model == "fv13" for t in tubes])
        self.iso = np.array([t.loss_model == "isothermal" for t in tubes])
        self.turb_into = np.array([t.inflow_regime == "turbulent" for t in tubes])
        self.turb_out = np.array([t.exhaust_regime == "turbulent" for t in tubes])
        self.delay_steps = DelayLine.steps_for([t.delay_s(air) for t in tubes], self.dt)
        self.plenum = np.array([s.kind == "plenum" for s in supplies])
        if self.plenum.any() and any(s != supplies[0] for s in supplies):
            raise ParameterError("supplies: a batch with a plenum supply needs one Supply shared by all elements")
        self.p_set = np.array([s.pressure_pa for s in supplies])
        self._plenum_supply = supplies[0]
        self.delay_in = DelayLine(self.delay_steps, self.n)
        self.delay_ex = DelayLine(self.delay_steps, self.n)
        self.reset()

    def reset(self, p0_pa=None, volume0_m3=1e-5, voltage0_v=None):
        """Sets the chamber to p0 (default atmospheric) and empties the tube's delay lines."""
        air = self.params.air
        p0 = np.full(self.n, air.p_atm_pa) if p0_pa is None else np.broadcast_to(np.asarray(p0_pa, float), (self.n,)).copy()
        self.p = p0
        self.m = p0 * (np.asarray(volume0_m3) + self.tube_volume) / air.rt
        self.u_eff = np.full(self.n, self.params.valve.neutral_v if voltage0_v is None else voltage0_v, dtype=float)
        self.p_supply = self.p_set.copy()
        self._p_atm = np.full(self.n, air.p_atm_pa)
        self._guess_in = np.ones(self.n)   # fv13 warm start: last m / m_0 of each path
        self._guess_ex = np.ones(self.n)
        self.delay_in.reset()
        self.delay_ex.reset()
        self.time_s = 0.0
        self.steps = 0

    def set_supply_pressure(self, p_pa):
        """Changes the regulator set pressure (absolute), e.g. a pressure step of a static test.

        An ideal supply follows at once; a plenum keeps its pressure and is refilled towards the
        new set point by its regulator.
        """
        p = np.broadcast_to(np.asarray(p_pa, dtype=float), (self.n,))
        check_range("supply pressure_pa", p, 1.0e5, 1.2e6)
        self.p_set = p.copy()
        self.p_supply = np.where(self.plenum, self.p_supply, self.p_set)
        if self.plenum.any():
            self._plenum_supply = dataclasses.replace(self._plenum_supply, pressure_pa=float(p[0]))

    def mass_in_tube(self):
        """Air that has left the valve but not yet reached the chamber (kg), per element."""
        return (self.delay_in.in_flight() + self.delay_ex.in_flight()) * self.dt

    def valve_flows(self, voltage_v):
        """Flows at the valve for the current state and a voltage, without advancing."""
        prm = self.params
        u = np.broadcast_to(np.asarray(voltage_v, dtype=float), (self.n,))
        a_in, a_ex = prm.areas.port(self.port, u)
        leak = prm.areas.in_deadband(u)
        args = (self.tube_len, self.tube_bore, self.fv7, self.fv13)
        q_in = path_flow(a_in, self.p_supply, self.p, *args, self.turb_into, self.turb_out,
                         prm.air, prm.orifice, leak, self._guess_in, self.iso)
        q_ex = path_flow(a_ex, self._p_atm, self.p, *args, self.turb_into, self.turb_out,
                         prm.air, prm.orifice, leak, self._guess_ex, self.iso)
        return q_in, q_ex

    def step(self, voltage_v, volume_m3, dvolume_dt_m3_s=0.0) -> StepFlows:
        """Advances the line by one time step.

        Args:
          voltage_v: commanded valve signal, (N,) or scalar, 0–10 V.
          volume_m3: chamber volume (PAM or vessel) without the tube, (N,) or scalar.
          dvolume_dt_m3_s: its rate of change.
        Returns:
          the flows of this step.
        Raises:
          SimulationDiverged: if a pressure becomes non-finite or non-positive.
        """
        prm = self.params
        air = prm.air
        u = np.asarray(voltage_v, dtype=float)
        if u.min() < prm.valve.signal_min_v or u.max() > prm.valve.signal_max_v or not np.isfinite(u).all():
            check_voltage(voltage_v, prm.valve)  # raises with the field and range
        self.u_eff = spool_step(self.u_eff, voltage_v, self.dt, prm.valve.spool_time_constant_s)
        q_in, q_ex = self.valve_flows(self.u_eff)
        c_in = self.delay_in.push_pop(q_in)
        c_ex = self.delay_ex.push_pop(q_ex)
        inflow = np.maximum(c_in, 0.0) + np.maximum(c_ex, 0.0)
        outflow = np.maximum(-c_in, 0.0) + np.maximum(-c_ex, 0.0)
        volume = np.asarray(volume_m3) + self.tube_volume
        dp = pressure_rate(self.p, volume, dvolume_dt_m3_s, inflow, outflow, air, prm.chamber, self.m)
        if np.any(self.plenum):
            dps, _ = plenum_rate(self.p_supply, q_in, self._plenum_supply, air, prm.orifice, prm.chamber)
            self.p_supply = np.where(self.plenum, self.p_supply + self.dt * dps, self.p_set)
        self.p = self.p + self.dt * dp
        self.m = self.m + self.dt * (inflow - outflow)
        self.time_s += self.dt
        self.steps += 1
        if not np.all(np.isfinite(self.p)) or np.any(self.p <= 0):
            bad = int(np.flatnonzero(~np.isfinite(self.p) | (self.p <= 0))[0])
            raise SimulationDiverged("chamber pressure left the physical range", self.time_s,
                                     {"element": bad, "p_pa": float(self.p[bad]), "voltage_v": float(np.broadcast_to(voltage_v, (self.n,))[bad])})
        return StepFlows(q_in, q_ex, c_in, c_ex)
