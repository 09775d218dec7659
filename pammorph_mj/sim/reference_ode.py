"""An independent ``scipy.integrate.solve_ivp`` integration of the SPTA equations (bench, tests).

The same model as :class:`pammorph_mj.sim.coupling.SptaSimulation` (the native plugin), written as one ODE and
integrated to a chosen ``rtol`` between control updates (zero-order hold of the valve signal):

  state y = (x, v, P, m_air, u_spool)
  x' = v
  M v' = F_pam(P, x / L0) - F_s(s0 + x) - M g - c v             (Eq. 3)
  P'   = Eq. 4 with V = V_pam(P, x / L0) + V_tube, dV/dt = dV/deps v / L0, the valve-port
         flows of :meth:`PneumaticLine.valve_flows` (orifice + tube loss) at the current P
  m'   = net flow
  u'   = (u_cmd - u) / tau          (tau = 0, the default: u = u_cmd, the state is unused)

The laws are the numpy reference's: :class:`PneumaticLine`'s valve flows, ``PamTable.lookup``,
:func:`pammorph_mj.physics.spring.spring_force`.

What it leaves out: the tube's transport delay L / c (a fractional delay line in the plugin,
2.22 steps = 0.22 ms for the 3 in tube at dt = 1e-4 s). An ODE has no delay line; compare
with a zero-length tube (:func:`zero_length_tube_simulation`) to remove it from both paths.
Plenum supplies are not represented (ideal regulator only).

The reference owns its own :class:`PneumaticLine` (used only for its flow functions), so
running it never touches the state of the simulation it was built from.
"""

from __future__ import annotations

import dataclasses
import math
from typing import Callable

import numpy as np

from pammorph_mj.physics import pneumatics as pn
from pammorph_mj.physics.spring import spring_force
from pammorph_mj.core.errors import ParameterError
from pammorph_mj.physics.pneumatics.chamber import pressure_rate
from pammorph_mj.physics.pneumatics.valve import check_voltage
from pammorph_mj.models import spta as spta_mod
from pammorph_mj.sim import coupling


@dataclasses.dataclass
class ReferenceHistory:
    """Samples at every control update (t = 0 included): time, plate displacement
    (x - x_home), plate position, PAM pressure, commanded voltage held over the next period."""

    time_s: np.ndarray
    displacement_m: np.ndarray
    x_m: np.ndarray
    p_pa: np.ndarray
    voltage_v: np.ndarray
    n_rhs: int


class ScipyReference:
    """The SPTA ODE of ``sim`` (its model parameters, tube, supply and valve) for solve_ivp."""

    def __init__(self, sim):
        self.sim = sim
        sp = sim.spta
        self.sp = sp
        self.prm = sp.params
        self.table = self.prm.pam.table
        self.L0 = sp.rest_length_m
        mech = self.prm.mechanics
        self.M, self.c, self.g = mech.moving_mass_kg, mech.damping_n_s_per_m, mech.gravity_m_s2
        self.s0 = self.prm.extension_at_zero_m
        self.curve = self.prm.spring
        if sim.supply.kind == "plenum":
            raise ParameterError("ScipyReference: plenum supplies are not represented (ideal supply only)")
        # a line of our own: valve_flows reads line.p and updates the fv13 warm start
        self.line = pn.PneumaticLine(sim.pneumatic_params, sim.tube, sim.supply, sim.dt, n=1, port=2)
        self.v_tube = float(self.line.tube_volume[0])
        pp = sim.pneumatic_params
        self.air, self.law, self.tau = pp.air, pp.chamber, pp.valve.spool_time_constant_s
        self.u_cmd = pp.valve.neutral_v
        self.n_rhs = 0

    # the equations -----------------------------------------------------------------------
    def flows(self, p_pa: float, u_v: float) -> tuple[float, float]:
        """(supply-path flow, exhaust-path flow) at the valve, kg/s, + into the PAM."""
        self.line.p[0] = p_pa
        check_voltage(u_v, self.sim.pneumatic_params.valve)   # the same signal-range refusal as the MuJoCo path
        q_in, q_ex = self.line.valve_flows(u_v)
        return float(q_in[0]), float(q_ex[0])

    def rhs(self, t, y):
        self.n_rhs += 1
        x, v, p, m, u = y
        eps = x / self.L0
        f, vol, dv = self.table.lookup(p, eps)
        fs = float(spring_force(self.s0 + x, self.curve))
        a = (f - fs - self.M * self.g - self.c * v) / self.M
        u_eff = u if self.tau > 0.0 else self.u_cmd   # tau = 0: the spool follows the command at once
        q_in, q_ex = self.flows(p, u_eff)
        inflow = max(q_in, 0.0) + max(q_ex, 0.0)
        outflow = max(-q_in, 0.0) + max(-q_ex, 0.0)
        dp = float(pressure_rate(p, vol + self.v_tube, dv * v / self.L0, inflow, outflow, self.air, self.law, m))
        du = (self.u_cmd - u) / self.tau if self.tau > 0.0 else 0.0
        return [v, a, dp, inflow - outflow, du]

    # running -------------------------------------------------------------------------------
    def initial_state(self) -> np.ndarray:
        """The state of ``sim`` now (call after ``sim.reset(...)``)."""
        sim = self.sim
        d = sim.data
        line = sim.line
        return np.array([sim.spta.plate_position(d), sim.spta.plate_velocity(d), line.pressure_pa(d),
                         line.mass_kg(d), line.spool_v(d)])

    def run(self, duration_s: float, valve: Callable[[float], float] | None = None, *, controller=None,
            reference: Callable[[float], float] | None = None, rtol: float = 1e-6,
            control_dt_s: float | None = None, method: str = "RK45") -> ReferenceHistory:
        """Integrates from the current state of ``sim`` (same signal timing as ``sim.run``).

        Open loop (``valve``: t -> V) or closed loop (``controller`` + ``reference``); the
        signal is sampled or the controller stepped at t = k control_dt_s on the displacement
        x - x_home, and held until the next update.
        """
        from scipy.integrate import solve_ivp
        if (valve is None) == (controller is None):
            raise ParameterError("give exactly one of valve= (open loop) or controller= (closed loop)")
        if control_dt_s is None:
            control_dt_s = controller.pid.dt_s if controller is not None else self.sim.plumbing.control_dt_s
        x_home = self.sim.x_home_m
        y = self.initial_state()
        self.line.reset(y[2], 0.0)
        self.n_rhs = 0
        scale = np.array([1e-3, 1e-1, 1e5, max(abs(y[3]), 1e-9), 1.0])
        atol = rtol * scale
        n = int(round(duration_s / control_dt_s))
        ts, xs, ps, us = [0.0], [y[0]], [y[2]], []
        for k in range(n):
            t = k * control_dt_s
            if controller is None:
                self.u_cmd = float(valve(t))
            else:
                self.u_cmd = float(controller.step(float(reference(t)), y[0] - x_home)[0])
            us.append(self.u_cmd)
            sol = solve_ivp(self.rhs, (t, t + control_dt_s), y, method=method, rtol=rtol, atol=atol)
            if not sol.success:
                raise RuntimeError(f"solve_ivp failed at t = {t:g} s: {sol.message}")
            y = sol.y[:, -1]
            ts.append(t + control_dt_s)
            xs.append(y[0])
            ps.append(y[2])
        us.append(us[-1] if us else self.u_cmd)
        x = np.array(xs)
        return ReferenceHistory(np.array(ts), x - x_home, x, np.array(ps), np.array(us), self.n_rhs)


def zero_length_tube_simulation(**kwargs):
    """An :class:`SptaSimulation` like the default but with a zero-length tube: no transport
    delay (and no tube loss or volume), and without the PAM's braid friction (the ODE has no dry
    friction), so the plugin simulation and the ODE have the same model."""
    plumbing = spta_mod.load_spta_pneumatics()
    plumbing = dataclasses.replace(plumbing, tube_length_in=0.0)
    if "spta" not in kwargs:
        prm = spta_mod.load_params()
        kwargs["spta"] = spta_mod.Spta(dataclasses.replace(
            prm, mechanics=dataclasses.replace(prm.mechanics, pam_frictionloss_n=0.0)))
    return coupling.SptaSimulation(plumbing=plumbing, **kwargs)


def compare(history, ref: ReferenceHistory) -> dict:
    """Max |difference| of displacement and pressure at the reference's sample times,
    relative to the MuJoCo run's peak-to-peak (over the whole run)."""
    dx = np.interp(ref.time_s, history.time_s, history.displacement_m) - ref.displacement_m
    dp = np.interp(ref.time_s, history.time_s, history.p_pa) - ref.p_pa
    ptp_x = float(np.ptp(history.displacement_m))
    ptp_p = float(np.ptp(history.p_pa))
    return {"x_rel_ptp": float(np.max(np.abs(dx)) / ptp_x) if ptp_x > 0 else math.inf,
            "p_rel_ptp": float(np.max(np.abs(dp)) / ptp_p) if ptp_p > 0 else math.inf,
            "ptp_x_m": ptp_x, "ptp_p_pa": ptp_p}
