"""The morphing cell's coupled simulation: MuJoCo mechanics + one valve/tee/two-PAM line (thesis §3.4.3).

The model it runs is built by :mod:`pammorph_mj.models.cell`; this module owns the state, the
coupling and the run loop, and the scene frames drawn from a running simulation.
"""

from __future__ import annotations
import dataclasses
import math
from typing import Callable
import mujoco
import numpy as np
from pammorph_mj import control as ctl
from pammorph_mj.physics import pam as pam_mod
from pammorph_mj.physics import pneumatics as pn
from pammorph_mj.core import units
from pammorph_mj.models import xframe
from pammorph_mj.core.errors import ParameterError, RunInterrupted, SimulationDiverged, interrupted
from pammorph_mj.scene.meshes import box_mesh
from pammorph_mj.scene.frames import SceneFrame
from pammorph_mj.core.validation import check_range
from pammorph_mj.models.cell import SKIN_BOND_M, CellParams, PREFIX, SKIN_TENDON, build_model, load_params, pam_table, skin_law


# --------------------------------------------------------------------------------------------
# The coupled simulation
# --------------------------------------------------------------------------------------------

@dataclasses.dataclass
class CellHistory:
    """Time series of one run, every ``record_every`` physics steps (t = 0 included).

    Attributes (1-D arrays of one length): time_s, voltage_v (commanded), p_pa (PAM absolute
    pressure), supply_pa, extension_m (cap displacement), strain (extension / active length),
    velocity_m_s (cap), eps (mean PAM contraction), pam_force_n (the PAM's own pull F, one PAM),
    skin_force_n (skin tendon tension, + pulling the cap inboard), volume_m3 (both PAMs, no tube),
    mdot_valve_kg_s (net at the valve, + into the PAMs), reference_strain (nan in open loop).
    """

    time_s: np.ndarray
    voltage_v: np.ndarray
    p_pa: np.ndarray
    supply_pa: np.ndarray
    extension_m: np.ndarray
    strain: np.ndarray
    velocity_m_s: np.ndarray
    eps: np.ndarray
    pam_force_n: np.ndarray
    skin_force_n: np.ndarray
    volume_m3: np.ndarray
    mdot_valve_kg_s: np.ndarray
    reference_strain: np.ndarray

    def tail(self, start_s: float) -> "CellHistory":
        sel = self.time_s >= start_s - 1e-12
        return CellHistory(**{f.name: getattr(self, f.name)[sel] for f in dataclasses.fields(self)})


_FIELDS = [f.name for f in dataclasses.fields(CellHistory)]


class CellSimulation:
    """The morphing cell: MuJoCo mechanics + one valve/tee/two-PAM line + optional controller.

    Args:
      params: cell parameters (default ``cell.toml``).
      supply_pa: regulator pressure, absolute.
      loaded: the skin under the out-of-plane load (:func:`build_spec`).
      physics_dt_s: overrides ``[numerics] timestep_s``.
      pneumatic_params: shared valve/orifice/chamber parameters (default ``pn.load_params()``).
    """

    def __init__(self, params: CellParams | None = None, supply_pa: float = units.kpa_gauge_to_pa(620.0), *,
                 loaded: bool = False, physics_dt_s: float | None = None,
                 pneumatic_params: pn.PneumaticParams | None = None, table: pam_mod.PamTable | None = None):
        params = params if params is not None else load_params()
        if physics_dt_s is not None:
            params = params.replace(numerics={"timestep_s": float(physics_dt_s)})
        self.params = params
        self.loaded = loaded
        self.model = build_model(params, loaded=loaded)
        self.data = mujoco.MjData(self.model)
        self.dt = float(self.model.opt.timestep)
        self.table = table if table is not None else pam_table()
        self.law = skin_law(params)
        m = self.model
        oid = lambda kind, name: mujoco.mj_name2id(m, kind, name)
        self._tendons = [oid(mujoco.mjtObj.mjOBJ_TENDON, PREFIX + t) for t in xframe.PAM_TENDONS]
        self._motors = [oid(mujoco.mjtObj.mjOBJ_ACTUATOR, PREFIX + a) for a in xframe.PAM_MOTORS]
        self._skin = oid(mujoco.mjtObj.mjOBJ_TENDON, SKIN_TENDON)
        cap = oid(mujoco.mjtObj.mjOBJ_JOINT, PREFIX + "cap_slide")
        self.cap_qpos, self.cap_dof = int(m.jnt_qposadr[cap]), int(m.jnt_dofadr[cap])
        self.home_key = oid(mujoco.mjtObj.mjOBJ_KEY, "home")
        xp = params.xframe
        self._la0 = xp.geometry.actuator_length_start_m
        self._l0 = xp.pam.active_length_m
        self._eta = params.mechanism.efficiency
        self.pneumatic_params = pneumatic_params if pneumatic_params is not None else pn.load_params()
        self.tube = params.pneumatics.tube()
        self.line = pn.PneumaticLine(self.pneumatic_params, self.tube, pn.Supply(float(supply_pa)), self.dt,
                                     n=1, port=2)
        self.p_atm_pa = self.pneumatic_params.air.p_atm_pa
        self.voltage_v = self.pneumatic_params.valve.neutral_v
        self._armed = False
        self._pending_error = None
        self.last = {}
        self.reset()

    # state ---------------------------------------------------------------------------------
    def reset(self, p0_pa: float | None = None) -> None:
        """Back to t = 0: the home keyframe (18 deg start, skin at rest length), PAMs at ``p0_pa``
        (default atmospheric), empty tube, valve at neutral. Positions are not pre-settled."""
        p0 = self.p_atm_pa if p0_pa is None else float(p0_pa)
        mujoco.mj_resetDataKeyframe(self.model, self.data, self.home_key)
        mujoco.mj_forward(self.model, self.data)
        eps = self.pam_contractions()
        vol0 = sum(self.table.lookup(p0, float(e))[1] for e in eps)
        self.line.reset(p0, vol0)
        self.voltage_v = self.pneumatic_params.valve.neutral_v
        self.last = {"force_n": 0.0, "volume_m3": vol0, "mdot_valve": 0.0}

    def set_supply_pressure(self, supply_pa: float) -> None:
        """Steps the (ideal) regulator to ``supply_pa`` (absolute)."""
        check_range("supply_pa", supply_pa, 1.0e5, 1.2e6)
        self.line.set_supply_pressure(supply_pa)

    @property
    def pressure_pa(self) -> float:
        return float(self.line.p[0])

    @property
    def supply_pa(self) -> float:
        return float(self.line.p_supply[0])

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
        m, d, i = self.model, self.data, self._skin
        return float(m.tendon_stiffness[i] * (d.ten_length[i] - m.tendon_lengthspring[i, 0])
                     + m.tendon_damping[i] * d.ten_velocity[i])

    def warnings(self) -> dict[str, int]:
        return {mujoco.mjtWarning(i).name: int(w.number) for i, w in enumerate(self.data.warning) if w.number}

    # the callback --------------------------------------------------------------------------
    def _callback(self, model, data):
        p = float(self.line.p[0])
        vol = dvdt = 0.0
        f_mean = 0.0
        try:
            for t, a in zip(self._tendons, self._motors):
                eps = (self._la0 - data.ten_length[t]) / self._l0
                f, v, dv = self.table.lookup(p, float(eps))
                data.ctrl[a] = self._eta * f
                vol += v
                dvdt += dv * (-data.ten_velocity[t] / self._l0)
                f_mean += 0.5 * f
        except ParameterError as exc:
            self._pending_error = exc
            data.ctrl[:] = 0.0
            return
        self.last["force_n"], self.last["volume_m3"] = f_mean, vol
        if not self._armed:
            return
        flows = self.line.step(self.voltage_v, vol, dvdt)
        self.last["mdot_valve"] = float(flows.valve_net[0])

    def installed(self):
        """Installs the coupling as ``mjcb_control`` for the block; restores the previous one."""
        from pammorph_mj.sim.coupling import control_callback
        return control_callback(self._callback, self)

    # running -------------------------------------------------------------------------------
    def run(self, duration_s: float, valve: Callable[[float], float] | None = None, *,
            controller: ctl.DisplacementController | None = None,
            reference: Callable[[float], float] | None = None,
            control_dt_s: float | None = None, record_every: int = 1,
            stop_when: Callable[["CellSimulation"], bool] | None = None,
            on_control: Callable[["CellSimulation"], None] | None = None) -> CellHistory:
        """Advances by ``duration_s`` from the current state.

        Exactly one of ``valve`` (open loop: t -> V) or ``controller`` + ``reference`` (closed
        loop: t -> reference strain; the controller sees extension in m) is given. The signal is
        updated every ``control_dt_s`` (a whole number of physics steps).

        Args:
          stop_when: checked every control period; True ends the run early.
          on_control: called every control period (e.g. scene frames).
        Raises:
          SimulationDiverged: non-finite state, a PAM state outside its table, or a MuJoCo
            warning; ``partial`` holds the history so far.
        """
        if (valve is None) == (controller is None):
            raise ParameterError("give exactly one of valve= (open loop) or controller= (closed loop)")
        if controller is not None and reference is None:
            raise ParameterError("a controller needs a reference (t -> strain)")
        check_range("duration_s", duration_s, 0.0, 1e4)
        control_dt_s, sub = ctl.loop_timing(self.dt, control_dt_s, self.params.pneumatics.control_dt_s,
                                            controller, record_every)
        n_steps = int(round(duration_s / self.dt))
        rec = {k: np.empty(n_steps // record_every + 1) for k in _FIELDS}
        m, d = self.model, self.data
        a_len = self.law.active_length_m
        ref_now = math.nan
        self._pending_error = None

        def sample(i):
            x = float(d.qpos[self.cap_qpos])
            rec["time_s"][i] = d.time
            rec["voltage_v"][i] = self.voltage_v
            rec["p_pa"][i] = self.line.p[0]
            rec["supply_pa"][i] = self.line.p_supply[0]
            rec["extension_m"][i] = x
            rec["strain"][i] = x / a_len
            rec["velocity_m_s"][i] = d.qvel[self.cap_dof]
            rec["eps"][i] = float(np.mean(self.pam_contractions()))
            rec["pam_force_n"][i] = self.last["force_n"]
            rec["skin_force_n"][i] = self.skin_force_n()
            rec["volume_m3"][i] = self.last["volume_m3"]
            rec["mdot_valve_kg_s"][i] = self.last["mdot_valve"]
            rec["reference_strain"][i] = ref_now

        def history(upto):
            return CellHistory(**{k: v[:upto].copy() for k, v in rec.items()})

        def fail(message, i_rec):
            state = {"extension_m": float(d.qpos[self.cap_qpos]), "p_pa": float(self.line.p[0]),
                     "voltage_v": float(self.voltage_v)}
            raise SimulationDiverged(message, float(d.time), state, partial=history(i_rec))

        bad = (mujoco.mjtWarning.mjWARN_BADQACC, mujoco.mjtWarning.mjWARN_BADQVEL, mujoco.mjtWarning.mjWARN_BADQPOS)
        with self.installed():
            mujoco.mj_forward(m, d)
            if self._pending_error is not None:
                fail(f"PAM state outside its table ({self._pending_error})", 0)
            sample(0)
            i_rec = 1
            self._armed = True
            try:
                for k in range(n_steps):
                    if k % sub == 0:
                        t = float(d.time)
                        if controller is not None:
                            ref_now = float(reference(t))
                            self.voltage_v = float(controller.step(ref_now * a_len, self.extension_m())[0])
                        else:
                            self.voltage_v = float(valve(t))
                        if on_control is not None:
                            on_control(self)
                        if stop_when is not None and k > 0 and stop_when(self):
                            break
                    try:
                        mujoco.mj_step(m, d)
                    except SimulationDiverged as exc:
                        fail(str(exc), i_rec)
                    if self._pending_error is not None:
                        fail(f"PAM state outside its table ({self._pending_error})", i_rec)
                    if any(d.warning[w].number for w in bad) or not math.isfinite(d.qpos[self.cap_qpos]):
                        fail("MuJoCo reported a bad state", i_rec)
                    if (k + 1) % record_every == 0:
                        sample(i_rec)
                        i_rec += 1
            except KeyboardInterrupt as exc:   # SIGINT/SIGTERM: hand back what was recorded
                if isinstance(exc, RunInterrupted):
                    raise
                raise interrupted(exc, d.time, {"extension_m": float(d.qpos[self.cap_qpos]),
                                                "p_pa": float(self.line.p[0])}, history(i_rec)) from None
            finally:
                self._armed = False
        return history(i_rec)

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
        return {"p_gauge_kpa": units.pa_to_kpa_gauge(self.pressure_pa), "strain": self.strain(),
                "pam_force_n": float(np.mean([self.table.lookup(self.pressure_pa, float(e))[0] for e in eps])),
                "skin_force_n": self.skin_force_n(), "eps": float(np.mean(eps)),
                "max_speed": float(np.max(np.abs(self.data.qvel))), "settle_s": float(self.data.time) - t0}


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
    return SceneFrame(time_s=float(d.time), transforms=tf, meshes={"skin": skin_mesh(sim)},
                      lines={"pams": pams, "skin_active": [np.array([skin_root, skin_tip])]},
                      radii={"pams": pam_radius, "skin_active": 0.001})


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
