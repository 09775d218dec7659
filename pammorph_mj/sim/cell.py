"""The morphing cell's simulation: MuJoCo mechanics with the native valve/tee/two-PAM line (thesis §3.4.3).

The model (:func:`pammorph_mj.models.cell.cell_spec`) carries the pneumatics as one
``pammorph.pam`` plugin instance: one valve port feeds both PAMs through the tee (shared
pressure, summed volume), each PAM pulls with the mechanism efficiency times its table force.
Every per-step law runs inside MuJoCo; :class:`CellSimulation` is the cell's adapter to the one
loop (:mod:`pammorph_mj.sim.loop`): its channels, its measurement (cap extension, m) and its
checks (a PAM state outside its table ends the run, as the Python reference raised there).
It also holds the quasi-static procedures (hold a supply to equilibrium, sweep) and the scene
frames drawn from a running simulation.
"""

from __future__ import annotations

import math
from typing import Callable

import mujoco
import numpy as np

from pammorph_mj import control as ctl
from pammorph_mj.core import units
from pammorph_mj.core.errors import ParameterError, RunInterrupted, SimulationDiverged
from pammorph_mj.core.validation import check_range
from pammorph_mj.models import cell_skin, pam_actuator, skin_operator, skin_rom, xframe
from pammorph_mj.models.cell import DEFAULT_SKIN, SKIN_BOND_M, CellParams, PREFIX, SKIN_TENDON, cell_spec, load_params, pam_table, skin_law
from pammorph_mj.physics import pam as pam_mod
from pammorph_mj.physics import pneumatics as pn
from pammorph_mj.scene.frames import SceneFrame
from pammorph_mj.scene.meshes import box_mesh
from pammorph_mj.sim import loop

#: the channels of a cell run (besides time_s, voltage_v and reference_strain), 1-D each:
#: p_pa (PAM absolute pressure), supply_pa, extension_m (cap displacement), strain (extension /
#: active length), velocity_m_s (cap), eps (mean PAM contraction), pam_force_n (the PAM's own
#: pull F, one PAM), skin_force_n (skin tendon tension, + pulling the cap inboard), volume_m3
#: (both PAMs, no tube), mdot_valve_kg_s (net at the valve, + into the PAMs). As MuJoCo's
#: derived fields after a step, eps, forces and volume are those the last step was computed from.
CellHistory = loop.History


class CellSimulation:
    """The morphing cell: MuJoCo mechanics + the native valve/tee/two-PAM line, run by the one loop.

    Args:
      params: cell parameters (default ``cell.toml``).
      supply_pa: regulator pressure, absolute.
      skin: "fe" (default: the skin tendon with the converged FE skin's out-of-plane response
        reduced to its Ritz coordinates, solved by the ``pammorph.skinrom`` plugin every step:
        :mod:`pammorph_mj.models.skin_rom`, :attr:`skin_rom`), "fd" (the skin sample's
        finite-difference model on the cell's ribs: FMC flex, plate operator, stringers, follower
        pressure; :mod:`pammorph_mj.models.cell_skin`) or "reduced" (one tendon spring from the
        budget, unloaded only: for fast studies; mjcf/cell/README.md).
      skin_pressure_pa: fe or fd skin: the distributed pressure on the FMC (uniform; a field
        can be set with :meth:`set_skin_pressure`), kept through :meth:`reset`.
      physics_dt_s: overrides ``[numerics] timestep_s``.
      pneumatic_params: shared valve/orifice/chamber parameters (default ``pn.load_params()``).
      table: the PAM table (default the x-frame PAM's, :func:`pammorph_mj.models.cell.pam_table`).
    """

    def __init__(self, params: CellParams | None = None, supply_pa: float = units.kpa_gauge_to_pa(620.0), *,
                 skin: str = DEFAULT_SKIN, skin_pressure_pa: float = 0.0, physics_dt_s: float | None = None,
                 pneumatic_params: pn.PneumaticParams | None = None, table: pam_mod.PamTable | None = None):
        params = params if params is not None else load_params()
        if physics_dt_s is not None:
            params = params.replace(numerics={"timestep_s": float(physics_dt_s)})
        self.params = params
        self.pneumatic_params = pneumatic_params if pneumatic_params is not None else pn.load_params()
        self.table = table if table is not None else pam_table()
        check_range("supply_pa", supply_pa, 1.0e5, 1.2e6)
        self.skin = skin
        info: list = []
        self.model = cell_spec(params, supply_pa=float(supply_pa), pneumatic_params=self.pneumatic_params,
                               table=self.table, skin=skin,
                               skin_pressure_pa=float(skin_pressure_pa), info=info).compile()
        self.skin_info = info[0] if info else None
        if skin == "fd":
            cell_skin.compiled(self.model)
        self.skin_forces = skin_operator.SkinForces(self.model) if skin == "fd" else None
        #: the plugin's quasi-static projection of the skin's out-of-plane dofs after every step
        #: (fd skin, ``[skin_full] stiff_modes = "quasi_static"``: its diagnostics), else None
        self.quasi_static = (self.skin_forces if self.skin_forces is not None and self.skin_forces.quasi_static
                             else None)
        #: the converged FE skin's reduced solve (skin="fe": :mod:`pammorph_mj.models.skin_rom`), else None
        self.skin_rom = (skin_rom.RomForces(self.model, skin_rom.cached_rom(cell_skin.cell_layout(params, 0.0)))
                         if skin == "fe" else None)
        self._skin_pressure = skin_pressure_pa
        self._built_pressure = ()
        self.data = mujoco.MjData(self.model)
        self.dt = float(self.model.opt.timestep)
        self.law = skin_law(params)
        self.line = pam_actuator.PamLine(self.model, "pam_line")
        self._flags = self._failure_flags()
        m = self.model
        oid = lambda kind, name: mujoco.mj_name2id(m, kind, name)
        self._tendons = [oid(mujoco.mjtObj.mjOBJ_TENDON, PREFIX + t) for t in xframe.PAM_TENDONS]
        self._pams = list(self.line.actuators)
        if skin == "fd":
            n = self.skin_info.layout.n_ribs - 1
            self._skin = oid(mujoco.mjtObj.mjOBJ_TENDON, f"skin_cell_{n - 1}")   # the cell on the cap
            lay = self.skin_info.layout
            self._kc = (lay.n_ribs - 1) // 2
            self._rib_z = [int(m.jnt_qposadr[oid(mujoco.mjtObj.mjOBJ_JOINT, f"rib_{k}_z")]) if 0 < k < n else -1
                           for k in range(n + 1)]
            self._z0 = float(params.skin_full.z_m)
        else:
            self._skin = oid(mujoco.mjtObj.mjOBJ_TENDON, SKIN_TENDON)
        cap = oid(mujoco.mjtObj.mjOBJ_JOINT, PREFIX + "cap_slide")
        self.cap_qpos, self.cap_dof = int(m.jnt_qposadr[cap]), int(m.jnt_dofadr[cap])
        self.home_key = oid(mujoco.mjtObj.mjOBJ_KEY, "home")
        self._project_home()
        self._built_pressure = self.skin_forces.pressure(self.data) if self.skin_forces is not None else ()
        xp = params.xframe
        self._la0 = xp.geometry.actuator_length_start_m
        self._l0 = xp.pam.active_length_m
        self._eta = params.mechanism.efficiency
        self.tube = params.pneumatics.tube()
        self.p_atm_pa = self.pneumatic_params.air.p_atm_pa
        self.valve_actuators = (self.line.supply_actuator,)
        self.default_control_dt_s = params.pneumatics.control_dt_s
        self.channels = self._channels()
        self.reset()

    # the loop's view of the cell -------------------------------------------------------------
    def _channels(self) -> dict[str, Callable]:
        line, adr, lay = self.line, self.line.act_adr, self.line.layout
        supply_act, skin, a_len = self.line.supply_actuator, self._skin, self.law.active_length_m
        k_skin = float(self.model.tendon_stiffness[skin])
        l_skin = float(self.model.tendon_lengthspring[skin, 0])
        c_skin = float(self.model.tendon_damping[skin])
        tendons, pams, table = self._tendons, self._pams, self.table

        def pressure(v):
            return line.p0_pa + v.act[..., adr]

        def eps_each(v):
            return (self._la0 - v.ten_length[..., tendons]) / self._l0

        def valve_flow(v):
            if lay.pending >= 0:
                return v.act[..., adr + lay.pending] + v.act[..., adr + lay.pending + 1]   # both signed into the PAMs
            return v.act_dot[..., adr + 1]     # no delay line: the valve flow reaches the PAMs

        chans = {
            "p_pa": pressure,
            "supply_pa": lambda v: np.broadcast_to(self.model.actuator_dynprm[supply_act, 0],
                                                   np.shape(v.qpos[..., 0])).copy(),
            "extension_m": lambda v: v.qpos[..., self.cap_qpos],
            "strain": lambda v: v.qpos[..., self.cap_qpos] / a_len,
            "velocity_m_s": lambda v: v.qvel[..., self.cap_dof],
            "eps": lambda v: eps_each(v).mean(axis=-1),
            "pam_force_n": lambda v: v.actuator_force[..., pams].mean(axis=-1) / self._eta,
            "skin_force_n": lambda v: (k_skin * (v.ten_length[..., skin] - l_skin) + c_skin * v.ten_velocity[..., skin]),
            "volume_m3": lambda v: table.volume_or_nan(pressure(v)[..., None], eps_each(v)).sum(axis=-1),
            "mdot_valve_kg_s": valve_flow,
        }
        if self.skin == "fd":
            sl, kc, rz = self.skin_info.layout, self._kc, self._rib_z
            # FMC at mid-cell after the centre rib, chord centre: its z slide (1 row between
            # ribs: the mid-cell row; else the two rows around mid-cell averaged, as measures())
            j_mid = sl.rib_rows[kc] + (sl.m + 1) // 2
            ic = sl.nx // 2
            rows = [j_mid] if (sl.m + 1) % 2 == 0 else [j_mid, j_mid + 1]
            mids = [int(self.model.jnt_qposadr[mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_JOINT, f"v_{ic}_{j}_z")])
                    for j in rows]

            def rib_w(v, k):
                return -v.qpos[..., rz[k]] if rz[k] >= 0 else np.zeros(np.shape(v.qpos[..., 0]))

            def fmc_rel(v):
                w_mid = -np.mean([v.qpos[..., q] for q in mids], axis=0)
                return w_mid - 0.5 * (rib_w(v, kc) + rib_w(v, kc + 1))

            sadr = self.skin_forces.slice
            chans.update({
                "rib_deflection_m": lambda v: rib_w(v, kc),
                "fmc_rel_deflection_m": fmc_rel,
                "skin_pressure_pa": lambda v: np.mean(v.plugin_state[..., sadr], axis=-1),
            })
        if self.skin_rom is not None:
            chans.update(self._rom_channels(chans["skin_force_n"]))
        return chans

    def _rom_channels(self, tendon_force) -> dict[str, Callable]:
        """skin="fe": the end pull in the skin force, the deflections from the Ritz coordinates."""
        rom, sr = self.skin_rom.rom, self.skin_rom
        kc = (rom.n_ribs - 1) // 2
        rib_c = rom.rib_w[kc - 1]
        rib_n = rom.rib_w[kc] if kc + 1 < rom.n_ribs - 1 else np.zeros(rom.rank)
        mid = rom.node_w[rom.mid_row[kc], len(rom.xs) // 2] - 0.5 * (rib_c + rib_n)
        pull = sr.diag_adr + skin_rom.DIAGNOSTICS.index("end_pull_n")
        return {
            "skin_force_n": lambda v: tendon_force(v) + v.plugin_state[..., pull],
            "rib_deflection_m": lambda v: v.plugin_state[..., sr.a_slice] @ rib_c,
            "fmc_rel_deflection_m": lambda v: v.plugin_state[..., sr.a_slice] @ mid,
            "skin_pressure_pa": lambda v: v.plugin_state[..., sr.slice.start],
        }

    view_fields = ("qpos", "qvel", "act", "act_dot", "ctrl", "actuator_force", "ten_length", "ten_velocity",
                   "plugin_state")

    def measurement(self, view):
        return view.qpos[..., self.cap_qpos]

    def _failure_flags(self) -> np.ndarray:
        """Where in plugin_state the PAM table flag and the skin solves' failed flags sit."""
        idx = [self.line.state_adr]
        if self.quasi_static is not None:
            qs = self.quasi_static
            idx.append(qs.state_adr + qs.ntriangle + skin_operator.QUASI_STATIC_DIAGNOSTICS.index("failed"))
        if self.skin_rom is not None:
            idx.append(self.skin_rom.diag_adr + skin_rom.DIAGNOSTICS.index("failed"))
        return np.array(idx)

    def check(self, view) -> str | None:
        # one read of every flag a control instant (max: the cheapest reduction); the messages
        # only when one is raised
        if not view.plugin_state[..., self._flags].max() > 0:
            return None
        if (view.plugin_state[..., self.line.state_adr] > 0).any():
            return "PAM state outside its table (pressure or contraction beyond the PAM table)"
        if self.quasi_static is not None:
            d = self.quasi_static.diagnostics(view)
            if (d["failed"] > 0).any():
                return (f"the skin's quasi-static solve did not converge: update {float(np.max(d['update'])):.3g} m "
                        f"after {int(np.max(d['iterations']))} iterations "
                        f"(quasi_static_tol_m = {self.params.skin_full.quasi_static_tol_m:g})")
        if self.skin_rom is not None:
            d = self.skin_rom.diagnostics(view)
            if (d["failed"] > 0).any():
                return (f"the skin's reduced solve did not converge: update {float(np.max(d['update'])):.3g} "
                        f"after {int(np.max(d['iterations']))} iterations")
        return None

    def failure_state(self, view) -> dict:
        return {"extension_m": float(view.qpos[self.cap_qpos]),
                "p_pa": float(self.line.p0_pa + view.act[self.line.act_adr]),
                "voltage_v": float(view.ctrl[self.line.supply_actuator])}

    # state ---------------------------------------------------------------------------------
    def reset(self, p0_pa: float | None = None) -> None:
        """Back to t = 0: the home keyframe (18 deg start, skin at rest length), PAMs at ``p0_pa``
        (default atmospheric), empty tube, valve at neutral. Positions are not pre-settled but for
        the quasi-static skin, set to its static equilibrium (at rest)."""
        mujoco.mj_resetDataKeyframe(self.model, self.data, self.home_key)
        mujoco.mj_forward(self.model, self.data)
        if p0_pa is not None:
            self.line.set_state(self.data, float(p0_pa))
        if self.skin_forces is not None:
            self.skin_forces.set_pressure(self.data, self._skin_pressure)
        self.data.ctrl[self.line.supply_actuator] = self.pneumatic_params.valve.neutral_v
        if self.skin_rom is not None:
            self._rom_equilibrium()
        mujoco.mj_forward(self.model, self.data)
        if self.quasi_static is not None and not np.array_equal(self.skin_forces.pressure(self.data),
                                                                self._built_pressure):
            self._project_from_flat()    # another pressure field than the home keyframe's

    def _project_home(self) -> None:
        """The quasi-static skin: the home keyframe's skin at its static equilibrium under the
        build pressure, so that every reset to it (this loop's, a Batch's, a rollout's initial
        state) starts from the same projected state."""
        if self.quasi_static is None:
            return
        m, d = self.model, self.data
        self._flat_home_qpos = m.key_qpos[self.home_key].copy()
        mujoco.mj_resetDataKeyframe(m, d, self.home_key)
        mujoco.mj_forward(m, d)
        self._project()
        m.key_qpos[self.home_key] = d.qpos

    def _project_from_flat(self) -> None:
        """The home state's skin under the current pressure field, projected from the flat skin
        as the keyframe was: the same field gives the same state bit for bit, whatever the build
        pressure."""
        self.data.qpos[:] = self._flat_home_qpos
        mujoco.mj_forward(self.model, self.data)
        self._project()

    def _project(self) -> None:
        """The quasi-static skin to equilibrium now (after a reset or a new pressure field)."""
        if self.quasi_static is not None and (message := self.quasi_static.project(self.model, self.data)):
            raise SimulationDiverged(message, float(self.data.time), self.failure_state(self.data))

    def _rom_equilibrium(self) -> None:
        """skin="fe": the pressure input. The Ritz coordinates stay those of the reset (0, as a
        Batch's or a rollout's reset): the first step's Newton starts from them, so every path
        reaches the same state bit for bit (the deflection channels read 0 until that step)."""
        self.skin_rom.set_pressure(self.data, self._skin_pressure)

    def set_skin_pressure(self, pressure_pa) -> None:
        """The distributed pressure on the FMC (Pa), kept by reset. skin="fe": uniform, the
        chordwise modes' amplitudes or a callable of the chord coordinate
        (:func:`pammorph_mj.models.skin_rom.column_pressures`); skin="fd": uniform, per triangle
        or per flex vertex (:meth:`pammorph_mj.models.skin_operator.SkinForces.set_pressure`)."""
        if self.skin_rom is not None:
            self._skin_pressure = pressure_pa if callable(pressure_pa) else np.array(pressure_pa, dtype=float)
            self._rom_equilibrium()
            mujoco.mj_forward(self.model, self.data)
            return
        if self.skin_forces is None:
            raise ParameterError("skin='reduced' carries no pressure: use skin='fe'")
        at_home = (self.data.time == 0.0 and self.quasi_static is not None
                   and np.array_equal(self.data.qpos, self.model.key_qpos[self.home_key]))
        self.skin_forces.set_pressure(self.data, pressure_pa)
        self._skin_pressure = np.array(pressure_pa, dtype=float)
        mujoco.mj_forward(self.model, self.data)
        if at_home:      # at reset: the skin at its equilibrium under the new field
            self._project_from_flat()

    def put_uniform_skin_pressure(self, view, pressure_pa) -> None:
        """Writes a uniform FMC pressure (Pa; one per simulation of a batch ``view``, or a scalar)
        into the skin plugin's pressure input in ``view.plugin_state``: the fe skin's uniform mode
        (its chordwise modes zero), the fd skin's every triangle. For a loop's ``apply_input``."""
        p = np.asarray(pressure_pa, dtype=float)
        if self.skin_rom is not None:
            s = self.skin_rom.slice
            skin_rom.put_uniform_pressure(view.plugin_state, s.start, s.stop - s.start, p)
        elif self.skin_forces is not None:
            view.plugin_state[..., self.skin_forces.slice] = p[..., None]
        else:
            raise ParameterError("skin='reduced' carries no pressure: use skin='fe'")

    def skin_deflections(self) -> dict:
        """fe or fd skin: centre-rib and FMC relative deflection (m, downward positive)."""
        ch = self.channels
        return {"rib_deflection_m": float(ch["rib_deflection_m"](self.data)),
                "fmc_rel_deflection_m": float(ch["fmc_rel_deflection_m"](self.data))}

    def set_supply_pressure(self, supply_pa: float) -> None:
        """Steps the (ideal) regulator to ``supply_pa`` (absolute)."""
        self.line.set_supply(self.model, supply_pa)

    @property
    def pressure_pa(self) -> float:
        return self.line.pressure_pa(self.data)

    @property
    def supply_pa(self) -> float:
        return float(self.model.actuator_dynprm[self.line.supply_actuator, 0])

    @property
    def voltage_v(self) -> float:
        return float(self.data.ctrl[self.line.supply_actuator])

    def extension_m(self) -> float:
        """Cap displacement from rest = stretch of the skin's active region."""
        return float(self.data.qpos[self.cap_qpos])

    def strain(self) -> float:
        return self.extension_m() / self.law.active_length_m

    def span_m(self) -> float:
        """Active length of the skin (m): 9.1 cm at rest, 18.2 cm at 100 %."""
        return self.law.active_length_m + self.extension_m()

    def velocity_m_s(self) -> float:
        return float(self.data.qvel[self.cap_dof])

    def pam_contractions(self) -> np.ndarray:
        return (self._la0 - self.data.ten_length[self._tendons]) / self._l0

    def skin_force_n(self) -> float:
        """Skin tension on the cap (N, + inboard), the tendon's spring + damper force."""
        return float(self.channels["skin_force_n"](self.data))

    def warnings(self) -> dict[str, int]:
        return {mujoco.mjtWarning(i).name: int(w.number) for i, w in enumerate(self.data.warning) if w.number}

    # running -------------------------------------------------------------------------------
    def run(self, duration_s: float, valve: Callable[[float], float] | None = None, *,
            controller: ctl.DisplacementController | None = None,
            reference: Callable[[float], float] | None = None,
            control_dt_s: float | None = None, record_every: int = 1,
            stop_when: Callable[["CellSimulation"], bool] | None = None,
            on_control: Callable[["CellSimulation"], None] | None = None) -> CellHistory:
        """Advances by ``duration_s`` from the current state (:func:`pammorph_mj.sim.loop.run`).

        Exactly one of ``valve`` (open loop: t -> V) or ``controller`` + ``reference`` (closed
        loop: t -> reference strain; the controller sees extension in m) is given; t is the time
        since the start of this run. The signal is updated every ``control_dt_s`` (a whole
        number of physics steps).

        Args:
          stop_when: checked every control period; True ends the run early.
          on_control: called every control period (e.g. scene frames).
        Raises:
          SimulationDiverged: non-finite state, a PAM state outside its table, or a MuJoCo
            warning; ``partial`` holds the history so far.
        """
        if controller is not None and reference is None:
            raise ParameterError("a controller needs a reference (t -> strain)")
        a_len = self.law.active_length_m
        ref_m = None if reference is None else (lambda t: reference(t) * a_len)
        try:
            h = loop.run(self, self.data, duration_s, valve, controller=controller, reference=ref_m,
                         control_dt_s=control_dt_s, record_every=record_every,
                         on_control=None if on_control is None else (lambda d: on_control(self)),
                         stop_when=None if stop_when is None else (lambda d: stop_when(self)))
        except SimulationDiverged as exc:
            if exc.partial is not None:
                exc.partial = _with_reference_strain(exc.partial, a_len)
            raise
        except RunInterrupted as exc:
            if exc.partial is not None:
                exc.partial = _with_reference_strain(exc.partial, a_len)
            raise
        return _with_reference_strain(h, a_len)

    # quasi-static ----------------------------------------------------------------------------
    def settled(self) -> bool:
        """Every |qvel| below ``equilibrium_speed_m_s`` and the PAMs at the supply pressure."""
        n = self.params.numerics
        return (float(np.max(np.abs(self.data.qvel))) < n.equilibrium_speed_m_s
                and abs(self.pressure_pa - self.supply_pa) < n.equilibrium_pressure_pa)

    def hold_at_supply(self, supply_pa: float, min_s: float = 0.02,
                       on_control: Callable[["CellSimulation"], None] | None = None) -> dict:
        """Steps the regulator to ``supply_pa``, valve fully open (0 V: port 2 to supply), and runs
        until :meth:`settled` (checked after ``min_s``).

        Returns:
          dict: p_gauge_kpa (PAM), strain, pam_force_n, skin_force_n, eps, max_speed, settle_s.
        Raises:
          SimulationDiverged: not settled within ``[numerics] max_settle_s``.
        """
        self.set_supply_pressure(supply_pa)
        t0 = float(self.data.time)
        n = self.params.numerics
        h = self.run(n.max_settle_s, lambda t: 0.0, record_every=max(1, int(round(n.max_settle_s / self.dt))),
                     on_control=on_control, stop_when=lambda s: float(s.data.time) - t0 >= min_s and s.settled())
        if not self.settled():
            raise SimulationDiverged(f"no equilibrium within {n.max_settle_s} s at {supply_pa:g} Pa",
                                     float(self.data.time), {"max_speed": float(np.max(np.abs(self.data.qvel))),
                                                             "p_pa": self.pressure_pa}, partial=h)
        mujoco.mj_forward(self.model, self.data)
        eps = self.pam_contractions()
        out = {"p_gauge_kpa": units.pa_to_kpa_gauge(self.pressure_pa), "strain": self.strain(),
               "pam_force_n": float(np.mean(self.table.force(self.pressure_pa, eps))),
               "skin_force_n": self.skin_force_n(), "eps": float(np.mean(eps)),
               "max_speed": float(np.max(np.abs(self.data.qvel))), "settle_s": float(self.data.time) - t0}
        if self.skin_forces is not None or self.skin_rom is not None:
            out.update(self.skin_deflections())
        return out


def _with_reference_strain(h: loop.History, active_length_m: float) -> loop.History:
    """The loop records the controller's reference (m of extension); the cell reports strain."""
    cols = dict(h.columns)
    cols["reference_strain"] = cols.pop("reference") / active_length_m
    return loop.History(cols, h.complete)


def static_sweep(sim: CellSimulation, p_gauge_kpa,
                 on_control: Callable[[CellSimulation], None] | None = None) -> list[dict]:
    """Holds each supply pressure in turn (in the given order) to equilibrium; one dict per point.
    ``on_control`` is called every control period (e.g. :class:`SceneRecorder`)."""
    return [sim.hold_at_supply(units.kpa_gauge_to_pa(float(p)), on_control=on_control) for p in p_gauge_kpa]


# --------------------------------------------------------------------------------------------
# 3-D scene (rerun): x-frame legs and cap as rigid meshes, PAMs as lines, the skin as a mesh
# --------------------------------------------------------------------------------------------

_SCENE_BODIES = ("root_carrier_left", "root_carrier_right", "centre_carrier", "leg_a", "leg_b", "cap",
                 "cap_carrier_left", "cap_carrier_right")
SKIN_Z_M = -0.0145          # drawn just below the root fixture (z = -1.3 cm) so the frame stays visible


def scene_static(model: mujoco.MjModel) -> dict:
    """Box meshes of every box geom: world geoms in world coordinates (entity = geom name), body
    geoms in body coordinates under ``<body>/<geom>`` (posed by :func:`scene_frame`)."""
    meshes = {}
    for g in range(model.ngeom):
        if model.geom_type[g] != mujoco.mjtGeom.mjGEOM_BOX:
            continue
        v, t = box_mesh(model.geom_size[g])
        rot = np.empty(9)
        mujoco.mju_quat2Mat(rot, model.geom_quat[g])
        v = v @ rot.reshape(3, 3).T + model.geom_pos[g]
        body = int(model.geom_bodyid[g])
        name = model.geom(g).name
        meshes[name if body == 0 else f"{model.body(body).name}/{name}"] = (v, t)
    return meshes


def skin_mesh(sim: "CellSimulation", n_active: int = 8) -> tuple[np.ndarray, np.ndarray]:
    """The 34.3 x 14 cm skin as a rectangle mesh in the current state: the root bonded end on the
    fixture, the active region (9.1 cm at rest) stretched uniformly to the cap edge, the tip
    bonded end on the cap. Vertices (4 (n_active + 3), 3) in world coordinates."""
    d, m = sim.data, sim.model
    root = float(d.site_xpos[mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_SITE, "skin_root_edge")][1])
    tip = float(d.site_xpos[mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_SITE, PREFIX + "skin_cap_edge")][1])
    ys = np.concatenate([[root - SKIN_BOND_M], np.linspace(root, tip, n_active + 1), [tip + SKIN_BOND_M]])
    half = 0.5 * sim.law.width_m
    xs = np.linspace(-half, half, 4)
    v = np.array([[x, y, SKIN_Z_M] for y in ys for x in xs])
    nx = xs.size
    tris = []
    for j in range(ys.size - 1):
        for i in range(nx - 1):
            a, b = j * nx + i, j * nx + i + 1
            c, e = a + nx, b + nx
            tris += [[a, b, e], [a, e, c]]
    return v, np.array(tris)


def scene_frame(sim: "CellSimulation") -> SceneFrame:
    """Poses of the moving bodies, the PAMs as lines between their end sites (their current
    length) and the stretched skin mesh, at the current state (after ``mj_forward`` or a step)."""
    m, d = sim.model, sim.data
    tf = {}
    for body in _SCENE_BODIES:
        bid = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, PREFIX + body)
        w, x, y, z = d.xquat[bid]
        tf[PREFIX + body] = (d.xpos[bid].copy(), np.array([x, y, z, w]))
    pams = [np.array([d.site_xpos[m.wrap_objid[m.tendon_adr[t] + k]] for k in range(m.tendon_num[t])])
            for t in sim._tendons]
    skin_root = d.site_xpos[mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_SITE, "skin_root_edge")].copy()
    skin_tip = d.site_xpos[mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_SITE, PREFIX + "skin_cap_edge")].copy()
    pam_radius = 0.5 * sim.params.xframe.pam.braid_diameter_m   # the rest braid diameter
    if sim.skin in ("fd", "fe"):
        meshes, lines, radii = fd_skin_scene(sim) if sim.skin == "fd" else fe_skin_scene(sim)
        return SceneFrame(time_s=float(d.time), transforms=tf, meshes=meshes, lines={"pams": pams, **lines},
                          radii={"pams": pam_radius, **radii})
    return SceneFrame(time_s=float(d.time), transforms=tf, meshes={"skin": skin_mesh(sim)},
                      lines={"pams": pams, "skin_active": [np.array([skin_root, skin_tip])]},
                      radii={"pams": pam_radius, "skin_active": 0.001})


def fd_skin_scene(sim: "CellSimulation") -> tuple[dict, dict, dict]:
    """The fd skin's scene parts in the current state: the deformed FMC flex mesh
    (``skin/fmc``: every flex vertex in world coordinates and the flex's triangles; the viewer
    colours it by z - z(first frame), the out-of-plane deflection), the ribs as chordwise lines
    through their bodies (``skin/ribs``) and the stringers as polylines through the ribs at
    mid-depth (``skin/stringers``). Returns (meshes, lines, radii) for a :class:`SceneFrame`."""
    m, d = sim.model, sim.data
    flex = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_FLEX, "fmc")
    adr, num = int(m.flex_vertadr[flex]), int(m.flex_vertnum[flex])
    verts = np.array(d.flexvert_xpos[adr:adr + num])
    tris = np.array(sim.skin_forces.triangles)
    lay = sim.skin_info.layout
    skin = lay.skin
    half = 0.5 * skin.width_m
    ribs = [mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, f"rib_{k}") for k in range(lay.n_ribs)]
    rib_lines = [np.stack([d.xpos[b] - [half, 0.0, 0.0], d.xpos[b] + [half, 0.0, 0.0]]) for b in ribs]
    depth = skin.honeycomb.depth_m
    xs = skin.stringer_positions_m() - half
    stringers = [np.array([[x, d.xpos[b][1], d.xpos[b][2] - depth / 2] for b in ribs]) for x in xs]
    return ({"skin/fmc": (verts, tris)}, {"skin/ribs": rib_lines, "skin/stringers": stringers},
            {"skin/stringers": skin.stringer_diameter_m / 2})


class SceneRecorder:
    """An ``on_control`` hook that appends a :func:`scene_frame` every ``period_s`` of simulated time
    (the first call always records)."""

    def __init__(self, period_s: float):
        check_range("period_s", period_s, 0.0, 10.0, lo_open=True)
        self.period_s = float(period_s)
        self.frames = []
        self._next = -math.inf

    def __call__(self, sim: "CellSimulation") -> None:
        t = float(sim.data.time)
        if t >= self._next - 1e-12:
            self.frames.append(scene_frame(sim))
            self._next = t + self.period_s


def _grid_triangles(n_rows: int, nx: int) -> np.ndarray:
    """Two triangles per quad of an ``n_rows`` x ``nx`` row-major vertex grid."""
    a = (np.arange(n_rows - 1)[:, None] * nx + np.arange(nx - 1)[None, :]).ravel()
    b, c, e = a + 1, a + 1 + nx, a + nx
    return np.stack([np.stack([a, b, c], axis=1), np.stack([a, c, e], axis=1)], axis=1).reshape(-1, 3)


def fe_skin_scene(sim: "CellSimulation", stride: int | None = None) -> tuple[dict, dict, dict]:
    """skin="fe": :func:`fd_skin_scene`'s parts from the reduced converged skin's state (the
    numpy twin of the plugin's drawing, true scale): the FMC on the FE node grid (every
    ``stride``-th row, default the plugin's, and the rib centre lines), the ribs and stringers
    through the ribs' deflection. The grid's rows, triangles and the skin's dimensions are built
    once per simulation and stride."""
    m, d, sr = sim.model, sim.data, sim.skin_rom
    rom = sr.rom
    stride = stride or skin_rom.load_rom_params().visual_stride
    cache = sim.__dict__.setdefault("_fe_scene_parts", {})
    if stride not in cache:
        rows, rib_rows = skin_rom.visual_rows(rom, stride)
        skin = cell_skin.cell_skin(sim.params)
        cache[stride] = (rows, rib_rows, _grid_triangles(len(rows), len(rom.xs)), 0.5 * skin.width_m,
                         skin.honeycomb.depth_m, skin.stringer_positions_m() - 0.5 * skin.width_m,
                         skin.stringer_diameter_m / 2,
                         mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_SITE, "skin_root_edge"))
    rows, rib_rows, tris, half, depth, string_x, string_r, root = cache[stride]
    o = d.site_xpos[root]
    pitch = float(d.ten_length[sim._skin]) / rom.n_cells
    xs, ys, w = skin_rom.field(rom, sr.a(d), pitch)
    z = o[2] + sim.params.skin_full.z_m
    shape = (len(rows), len(xs))
    verts = np.stack([np.broadcast_to(o[0] + xs[None, :], shape), np.broadcast_to(o[1] + ys[rows][:, None], shape),
                      z - w[rows]], axis=-1).reshape(-1, 3)
    centre = verts[np.asarray(rib_rows) * len(xs) + len(xs) // 2]
    dx = np.array([half, 0.0, 0.0])
    rib_lines = [np.stack([c - dx, c + dx]) for c in centre]
    stringers = [np.column_stack([np.full(len(centre), x), centre[:, 1], centre[:, 2] - depth / 2]) for x in string_x]
    return ({"skin/fmc": (verts, tris)}, {"skin/ribs": rib_lines, "skin/stringers": stringers},
            {"skin/stringers": string_r})
