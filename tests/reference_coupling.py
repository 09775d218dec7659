"""The readable reference of the SPTA coupling, for tests only: numpy laws between mj_step1 and mj_step2.

The mechanics model is :func:`pammorph_mj.models.spta.build_spec` (PAM and spring as motors);
per physics step, with the positions and velocities of t_n from ``mj_step1``:

1. eps = 1 - L / L0 and deps/dt = -L' / L0 from the PAM tendon;
2. F, V, dV/deps = ``PamTable.lookup(P_n, eps)``; the spring tension ``physics.spring.spring_force``;
   both written to ``ctrl``;
3. the numpy :class:`~pammorph_mj.physics.pneumatics.PneumaticLine` advances P_n -> P_{n+1}
   with dV/dt = dV/deps deps/dt;
4. ``mj_step2`` integrates Eq. 3 with those forces.

No MuJoCo callback is installed. This is the former ``mjcb_control`` coupling (the order
``native/src/pam.c`` repeats), kept as the independent reference of the native plugin
(tests/test_native_pam.py compares them at 1e-9).
"""

from __future__ import annotations

import mujoco
import numpy as np

from pammorph_mj.models import spta as spta_mod
from pammorph_mj.physics import pneumatics as pn
from pammorph_mj.physics.spring import spring_force


class ReferenceSpta:
    """SPTA mechanics (motor model) and one numpy pneumatic line, stepped without callbacks."""

    def __init__(self, supply_pa: float, *, spta_params=None, pneumatic_params=None, tube=None,
                 timestep_s: float | None = None):
        self.params = spta_params if spta_params is not None else spta_mod.load_params()
        self.pneumatic_params = pneumatic_params if pneumatic_params is not None else pn.load_params()
        plumbing = spta_mod.load_spta_pneumatics()
        self.tube = tube if tube is not None else plumbing.tube()
        spec = spta_mod.build_spec(self.params)
        if timestep_s is not None:
            spec.option.timestep = float(timestep_s)
        self.model = spec.compile()
        self.dt = float(self.model.opt.timestep)
        self.data = mujoco.MjData(self.model)
        self.line = pn.PneumaticLine(self.pneumatic_params, self.tube, pn.Supply(float(supply_pa)), self.dt, n=1)
        m = self.model
        self.tid = m.tendon(spta_mod.PAM_TENDON).id
        self.qadr = int(m.jnt_qposadr[m.joint(spta_mod.JOINT).id])
        self.pam_id = m.actuator(spta_mod.PAM_ACTUATOR).id
        self.spring_id = m.actuator(spta_mod.SPRING_ACTUATOR).id
        self.L0 = self.params.rest_length_m
        self.table = self.params.pam.table
        self.p_atm_pa = self.pneumatic_params.air.p_atm_pa
        self.control_dt_s = plumbing.control_dt_s

    def reset(self, p0_pa: float | None = None) -> None:
        """Plate at rest at the static equilibrium of p0 (default atmospheric), line at rest."""
        p0 = self.p_atm_pa if p0_pa is None else float(p0_pa)
        m, d = self.model, self.data
        mujoco.mj_resetDataKeyframe(m, d, m.key("home").id)
        d.qpos[self.qadr] = spta_mod.static_equilibrium(p0, self.params)
        d.qvel[:] = 0.0
        mujoco.mj_forward(m, d)
        eps = 1.0 - d.ten_length[self.tid] / self.L0
        self.line.reset(p0, float(self.table.volume(p0, eps)))

    def step(self, voltage_v: float) -> None:
        m, d = self.model, self.data
        mujoco.mj_step1(m, d)
        eps = 1.0 - d.ten_length[self.tid] / self.L0
        deps_dt = -d.ten_velocity[self.tid] / self.L0
        f, vol, dv = self.table.lookup(float(self.line.p[0]), float(eps))
        d.ctrl[self.pam_id] = f
        d.ctrl[self.spring_id] = float(spring_force(self.params.extension_at_zero_m + d.qpos[self.qadr],
                                                    self.params.spring))
        self.line.step(voltage_v, vol, dv * deps_dt)
        mujoco.mj_step2(m, d)

    def run(self, duration_s: float, valve, control_dt_s: float | None = None):
        """(pressure (n+1,), plate x (n+1,)) after every step, index 0 the start; the valve
        signal sampled every control period at the time since the start."""
        sub = int(round((control_dt_s or self.control_dt_s) / self.dt))
        n = int(round(duration_s / self.dt))
        p, x = np.empty(n + 1), np.empty(n + 1)
        p[0], x[0] = self.line.p[0], self.data.qpos[self.qadr]
        u = valve(0.0)
        for k in range(n):
            if k % sub == 0:
                u = valve(k * self.dt)
            self.step(u)
            p[k + 1], x[k + 1] = self.line.p[0], self.data.qpos[self.qadr]
        return p, x


class ReferenceCell:
    """The morphing cell's former coupling, for tests only: the mechanical cell (x-frame motors,
    :func:`pammorph_mj.models.cell.build_model`) and one numpy line feeding both PAMs through
    the tee (shared pressure, V = V_inboard + V_outboard, each motor pulling eta F(P, eps_j)),
    stepped with ``mj_step1`` / ctrl / ``mj_step2``."""

    def __init__(self, supply_pa: float, *, cell_params=None, pneumatic_params=None, table=None):
        from pammorph_mj.models import cell, xframe
        self.params = cell_params if cell_params is not None else cell.load_params()
        self.pneumatic_params = pneumatic_params if pneumatic_params is not None else pn.load_params()
        self.table = table if table is not None else cell.pam_table()
        self.model = cell.build_model(self.params, skin="reduced")   # the reduced cell's reference
        self.dt = float(self.model.opt.timestep)
        self.data = mujoco.MjData(self.model)
        self.line = pn.PneumaticLine(self.pneumatic_params, self.params.pneumatics.tube(),
                                     pn.Supply(float(supply_pa)), self.dt, n=1, port=2)
        m = self.model
        self.tendons = [m.tendon(cell.PREFIX + t).id for t in xframe.PAM_TENDONS]
        self.motors = [m.actuator(cell.PREFIX + a).id for a in xframe.PAM_MOTORS]
        self.cap_qpos = int(m.jnt_qposadr[m.joint(cell.PREFIX + "cap_slide").id])
        xp = self.params.xframe
        self.la0, self.l0 = xp.geometry.actuator_length_start_m, xp.pam.active_length_m
        self.eta = self.params.mechanism.efficiency
        self.control_dt_s = self.params.pneumatics.control_dt_s

    def reset(self) -> None:
        """The home keyframe, PAMs and tube at atmospheric pressure."""
        m, d = self.model, self.data
        mujoco.mj_resetDataKeyframe(m, d, m.key("home").id)
        mujoco.mj_forward(m, d)
        p0 = self.pneumatic_params.air.p_atm_pa
        vol = sum(self.table.lookup(p0, float((self.la0 - d.ten_length[t]) / self.l0))[1] for t in self.tendons)
        self.line.reset(p0, vol)

    def step(self, voltage_v: float) -> None:
        m, d = self.model, self.data
        mujoco.mj_step1(m, d)
        p = float(self.line.p[0])
        vol = dvdt = 0.0
        for t, a in zip(self.tendons, self.motors):
            f, v, dv = self.table.lookup(p, float((self.la0 - d.ten_length[t]) / self.l0))
            d.ctrl[a] = self.eta * f
            vol += v
            dvdt += dv * (-d.ten_velocity[t] / self.l0)
        self.line.step(voltage_v, vol, dvdt)
        mujoco.mj_step2(m, d)

    def run(self, duration_s: float, valve):
        """(pressure (n+1,), cap extension (n+1,)) after every step, index 0 the start."""
        sub = int(round(self.control_dt_s / self.dt))
        n = int(round(duration_s / self.dt))
        p, x = np.empty(n + 1), np.empty(n + 1)
        p[0], x[0] = self.line.p[0], self.data.qpos[self.cap_qpos]
        u = valve(0.0)
        for k in range(n):
            if k % sub == 0:
                u = valve(k * self.dt)
            self.step(u)
            p[k + 1], x[k + 1] = self.line.p[0], self.data.qpos[self.cap_qpos]
        return p, x
