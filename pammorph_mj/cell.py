"""The morphing cell (thesis §3.4.3, Fig. 78-79): x-frame + cell skin + one pneumatic line.

Composition (``mjcf/cell/README.md``): :func:`build_spec` loads ``mjcf/cell/cell.xml`` and
attaches the x-frame spec of :func:`pammorph_mj.xframe.build_spec` to its frame
``xframe_mount`` (prefix ``xf_``) with ``MjSpec.attach``. The x-frame's MTS crosshead servo is
removed; the cell skin is one spatial tendon from the root fixture to the cap, a linear spring
whose stiffness and rest length reproduce ``skin.budget.required_force_n`` of the cell skin (the
budget is linear in extension, with the honeycomb's preload making the skin push at rest).

Strain = cap displacement / skin active length (9.1 cm): the skin is bonded to fixture and cap.

Mechanism losses: a transmission efficiency ``eta`` (``cell.toml [mechanism]``): the PAM tendon
carries ``eta F(p, eps)``. ``pam_force_n`` everywhere is the PAM's own pull F (the load cell in
line with one PAM of §3.4.3), before the loss.

Pneumatics: one valve port through a tee to both PAMs (one :class:`~pammorph_mj.pneumatics.PneumaticLine`,
volume V_inboard + V_outboard + tube, dV/dt = sum dV/deps deps/dt).

:func:`quasi_static_strain` is the closed-form equilibrium (Eq. 1 x PAM table = skin budget),
the "lossless prediction" at ``efficiency = 1``. :class:`CellSimulation` is the coupled
simulation, designed as :class:`pammorph_mj.coupling.SptaSimulation`: it owns model, data, line
and controller; an ``mjcb_control`` callback applies the PAM pulls and advances the line.

:func:`scene_static`, :func:`scene_frame` and :class:`SceneRecorder` (an ``on_control`` hook)
build the rerun 3-D scene: x-frame bodies, PAM lines, the stretching 34.3 x 14 cm skin mesh.
"""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path
from typing import Callable

import mujoco
import numpy as np

from pammorph_mj import control as ctl
from pammorph_mj import pam as pam_mod
from pammorph_mj import pneumatics as pn
from pammorph_mj import resources, units, xframe
from pammorph_mj.errors import ParameterError, RunInterrupted, SimulationDiverged, interrupted
from pammorph_mj.meshes import box_mesh
from pammorph_mj.results import SceneFrame
from pammorph_mj.skin import budget, load_skin
from pammorph_mj.validation import build, check_range, load_toml

PREFIX = "xf_"
SKIN_TENDON = "skin"


# --------------------------------------------------------------------------------------------
# Parameters (pammorph_mj/data/cell.toml)
# --------------------------------------------------------------------------------------------

@dataclasses.dataclass(frozen=True)
class CellSkin:
    name: str
    transverse: str
    damping_ns_m: float
    moving_mass_kg: float
    tip_mass_half_thickness_m: float
    tip_mass_z_m: float

    def __post_init__(self):
        check_range("damping_ns_m", self.damping_ns_m, 0.0, 1e4)
        check_range("moving_mass_kg", self.moving_mass_kg, 0.0, 10.0, lo_open=True)
        check_range("tip_mass_half_thickness_m", self.tip_mass_half_thickness_m, 0.0, 0.05, lo_open=True)
        check_range("tip_mass_z_m", self.tip_mass_z_m, -0.5, 0.5)


@dataclasses.dataclass(frozen=True)
class CellMechanism:
    efficiency: float
    cap_frictionloss_n: float = 0.0

    def __post_init__(self):
        check_range("efficiency", self.efficiency, 0.0, 1.0, lo_open=True)
        check_range("cap_frictionloss_n", self.cap_frictionloss_n, 0.0, 1e3)


@dataclasses.dataclass(frozen=True)
class CellPneumatics:
    plumbing: str
    tube_length_in: float
    loss_model: str
    inflow_regime: str
    exhaust_regime: str
    control_dt_s: float

    def __post_init__(self):
        if self.plumbing != "tee":
            raise ParameterError(f"plumbing={self.plumbing!r}: only 'tee' (one line for both PAMs) is modelled")
        check_range("tube_length_in", self.tube_length_in, 0.0, 500.0)
        check_range("control_dt_s", self.control_dt_s, 1e-6, 0.1)

    def tube(self) -> pn.Tube:
        return pn.default_tube(units.in_to_m(self.tube_length_in), self.loss_model,
                               inflow_regime=self.inflow_regime, exhaust_regime=self.exhaust_regime)


@dataclasses.dataclass(frozen=True)
class CellNumerics:
    timestep_s: float
    equilibrium_speed_m_s: float
    equilibrium_pressure_pa: float
    max_settle_s: float

    def __post_init__(self):
        check_range("timestep_s", self.timestep_s, 1e-6, 0.005)
        check_range("equilibrium_speed_m_s", self.equilibrium_speed_m_s, 0.0, 1.0, lo_open=True)
        check_range("equilibrium_pressure_pa", self.equilibrium_pressure_pa, 0.0, 1e5, lo_open=True)
        check_range("max_settle_s", self.max_settle_s, 0.0, 100.0, lo_open=True)


@dataclasses.dataclass(frozen=True)
class CellControl:
    zn_kind: str
    integral_factor: float
    filter_cutoff_hz: float
    filter_order: int
    kp_lo_v_m: float
    kp_hi_v_m: float
    p_only_kp_v_m: float
    large_signal_ku_v_m: float
    large_signal_tu_s: float
    zn_mid_strain: float = 0.5
    zn_step_strain: float = 0.05
    zn_hold_s: float = 0.6
    zn_window_s: float = 1.0
    zn_sustained_p2p_strain: float = 0.05
    zn_hold_kp_v_m: float = 100.0
    zn_hold_ki_v_m_s: float = 2000.0

    def __post_init__(self):
        check_range("kp_lo_v_m", self.kp_lo_v_m, 0.0, lo_open=True)
        check_range("kp_hi_v_m", self.kp_hi_v_m, self.kp_lo_v_m, lo_open=True)
        check_range("p_only_kp_v_m", self.p_only_kp_v_m, 0.0, 1e5, lo_open=True)
        check_range("large_signal_ku_v_m", self.large_signal_ku_v_m, 0.0, 1e6, lo_open=True)
        check_range("large_signal_tu_s", self.large_signal_tu_s, 0.0, 10.0, lo_open=True)
        check_range("zn_mid_strain", self.zn_mid_strain, 0.06, 0.95)
        check_range("zn_step_strain", self.zn_step_strain, 0.0, 0.3, lo_open=True)
        check_range("zn_hold_s", self.zn_hold_s, 0.0, 10.0, lo_open=True)
        check_range("zn_window_s", self.zn_window_s, 0.1, 10.0)
        check_range("zn_sustained_p2p_strain", self.zn_sustained_p2p_strain, 0.0, 1.0, lo_open=True)


@dataclasses.dataclass(frozen=True)
class CellLoad:
    pressure_kpa: float
    deflection_mm: float

    def __post_init__(self):
        check_range("pressure_kpa", self.pressure_kpa, 0.0, 100.0)
        check_range("deflection_mm", self.deflection_mm, 0.0, 50.0)


@dataclasses.dataclass(frozen=True)
class CellParams:
    skin: CellSkin
    mechanism: CellMechanism
    pneumatics: CellPneumatics
    numerics: CellNumerics
    control: CellControl
    load: CellLoad
    xframe: xframe.XFrameParams

    def replace(self, **sections) -> "CellParams":
        """A copy with whole sections or single fields changed, e.g.
        ``replace(mechanism={"efficiency": 1.0})``."""
        out = {}
        for key, value in sections.items():
            if isinstance(value, dict):
                out[key] = dataclasses.replace(getattr(self, key), **value)
            else:
                out[key] = value
        return dataclasses.replace(self, **out)


_SECTIONS = {"skin": CellSkin, "mechanism": CellMechanism, "pneumatics": CellPneumatics,
             "numerics": CellNumerics, "control": CellControl, "load": CellLoad}


def load_params(path: Path | str | None = None, xframe_path: Path | str | None = None) -> CellParams:
    """Reads ``pammorph_mj/data/cell.toml`` (and ``xframe.toml``)."""
    path = Path(path) if path is not None else resources.package_data("cell.toml")
    doc = load_toml(path)
    unknown = sorted(set(doc) - set(_SECTIONS))
    if unknown:
        raise ParameterError(f"unknown table [{unknown[0]}] in {path}")
    parts = {k: build(cls, doc.get(k, {}), f"{path} [{k}]") for k, cls in _SECTIONS.items()}
    return CellParams(**parts, xframe=xframe.load_params(xframe_path))


# --------------------------------------------------------------------------------------------
# The skin law and the PAM table
# --------------------------------------------------------------------------------------------

@dataclasses.dataclass(frozen=True)
class SkinLaw:
    """The cell skin's in-plane force F(x) = preload + k x (N, x = extension in m), from the budget.

    Attributes:
      stiffness_n_m: k.
      preload_n: F(0) (negative: the pre-compressed honeycomb pushes at rest).
      active_length_m: active region at rest.
      width_m: chord of the skin.
    """

    stiffness_n_m: float
    preload_n: float
    active_length_m: float
    width_m: float

    def force_n(self, extension_m):
        return self.preload_n + self.stiffness_n_m * np.asarray(extension_m, dtype=float)


def skin_law(params: CellParams) -> SkinLaw:
    """Fits the linear law to ``budget.required_force_n`` and checks it is linear (to 1e-9 rel.)."""
    skin = load_skin(params.skin.name)
    x = np.linspace(0.0, skin.active_length_m, 11)
    f = budget.required_force_n(skin, x, params.skin.transverse)
    k, f0 = np.polyfit(x, f, 1)
    if np.max(np.abs(f0 + k * x - f)) > 1e-9 * np.max(np.abs(f)):
        raise ParameterError("the skin budget is not linear in extension: a tendon spring cannot represent it")
    return SkinLaw(float(k), float(f0), float(skin.active_length_m), float(skin.width_m))


def pam_table(xframe_path: Path | str | None = None) -> pam_mod.PamTable:
    """The x-frame PAM's force/volume table (``xframe.toml [pam.geometry]``, ``[pam.grid]``)."""
    path = Path(xframe_path) if xframe_path is not None else resources.package_data("xframe.toml")
    doc = load_toml(path)["pam"]
    geom = pam_mod.geometry_from_mapping(doc["geometry"], f"{path} [pam.geometry]")
    grid = build(pam_mod.TableGrid, doc["grid"], f"{path} [pam.grid]")
    return pam_mod.PamTable.from_model(geom, grid.p_pa(), grid.eps())


def load_extension_m(params: CellParams, active_length_m: float | None = None) -> float:
    """Extra stretch of the skin sagging under the out-of-plane load: pi^2 delta^2 / (4 l)."""
    law_l = active_length_m if active_length_m is not None else 2.0 * load_skin(params.skin.name).active_length_m
    delta = 1e-3 * params.load.deflection_mm
    return math.pi ** 2 * delta ** 2 / (4.0 * law_l)


# --------------------------------------------------------------------------------------------
# Closed-form quasi-static equilibrium (the "prediction")
# --------------------------------------------------------------------------------------------

def _kinematics(params: CellParams, extension_m):
    g = params.xframe.geometry
    th = xframe.angle_from_active_length(g.active_length_start_m + np.asarray(extension_m), g.leg_length_m)
    la = xframe.actuator_length(th, g.attach_distance_m)
    return th, params.xframe.pam_contraction(la)


def available_force_n(params: CellParams, table: pam_mod.PamTable, p_pa: float, extension_m,
                      efficiency: float | None = None):
    """Eq. 1 x PAM table: output force on the cap at a held extension, constant pressure (N)."""
    eta = params.mechanism.efficiency if efficiency is None else efficiency
    th, eps = _kinematics(params, extension_m)
    f = table.force(np.full_like(eps, p_pa), eps)
    return eta * params.xframe.pam.count * f * xframe.force_ratio(th, params.xframe.geometry.attach_ratio)


def quasi_static_strain(params: CellParams, table: pam_mod.PamTable, p_pa: float,
                        efficiency: float | None = None, extra_extension_m: float = 0.0) -> float:
    """Strain where the available force equals the skin force (bisection, 1e-10 m)."""
    law = skin_law(params)
    g = params.xframe.geometry

    def residual(x):
        return float(available_force_n(params, table, p_pa, np.array([x]), efficiency)[0]
                     - law.force_n(x + extra_extension_m))

    # the largest extension the PAM table covers
    la_min = g.actuator_length_start_m - table.eps_range[1] * params.xframe.pam.active_length_m
    th_max = math.acos(la_min / (2.0 * g.attach_distance_m))
    lo = 0.0
    hi = float(xframe.active_length(th_max, g.leg_length_m) - g.active_length_start_m) * (1 - 1e-9)
    if residual(lo) <= 0.0:
        return 0.0
    if residual(hi) > 0.0:
        raise ParameterError(f"p_pa={p_pa!r}: no equilibrium inside the PAM table's contraction range")
    while hi - lo > 1e-10:
        mid = 0.5 * (lo + hi)
        if residual(mid) > 0.0:
            lo = mid
        else:
            hi = mid
    return 0.5 * (lo + hi) / law.active_length_m


def calibrate_efficiency(params: CellParams, table: pam_mod.PamTable, p_gauge_kpa: float = 585.0,
                         strain: float = 0.95) -> float:
    """eta that puts the quasi-static strain at ``p_gauge_kpa`` on ``strain`` (bisection)."""
    p = units.kpa_gauge_to_pa(p_gauge_kpa)
    lo, hi = 0.3, 1.0
    if quasi_static_strain(params, table, p, 1.0) < strain:
        raise ParameterError(f"even the lossless model stays below strain {strain} at {p_gauge_kpa} kPa")
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        if quasi_static_strain(params, table, p, mid) < strain:
            lo = mid
        else:
            hi = mid
    return 0.5 * (lo + hi)


# --------------------------------------------------------------------------------------------
# MJCF through MjSpec
# --------------------------------------------------------------------------------------------

def build_spec(params: CellParams, *, loaded: bool = False, scene: Path | str | None = None) -> mujoco.MjSpec:
    """The cell: ``mjcf/cell/cell.xml`` + the attached x-frame + the skin tendon.

    Args:
      loaded: True: the skin under the out-of-plane load of ``[load]`` (its rest length shortened
        by :func:`load_extension_m`).
    """
    path = Path(scene) if scene is not None else resources.data_path("mjcf", "cell", "cell.xml")
    spec = mujoco.MjSpec.from_file(str(path))
    xp = params.xframe
    spec.option.timestep = params.numerics.timestep_s
    spec.option.integrator = mujoco.mjtIntegrator.mjINT_DISCRETE

    child = xframe.build_spec(xp)
    child.option.timestep = params.numerics.timestep_s  # one step for both: no attach conflict
    child.delete(child.actuator(xframe.CROSSHEAD))   # no MTS: the skin loads the cap
    for key in list(child.keys):
        child.delete(key)
    for name in ("light", "top"):   # the x-frame scene's bench furniture
        for getter in (child.light, child.camera):
            el = getter(name)
            if el is not None:
                child.delete(el)
    floor = child.geom("floor")
    if floor is not None:
        child.delete(floor)
    cap = child.body("cap")
    cap.add_site(name="skin_cap_edge", pos=[0.0, 0.0, 0.0], size=[0.002, 0, 0], group=3)
    # the moving skin mass under the tip bonded end: full chord, one bond length, outboard of the cap edge
    chord = load_skin(params.skin.name).width_m
    cap.add_geom(name="skin_tip_mass", type=mujoco.mjtGeom.mjGEOM_BOX,
                 size=[0.5 * chord, 0.5 * SKIN_BOND_M, params.skin.tip_mass_half_thickness_m],
                 pos=[0.0, 0.5 * SKIN_BOND_M, params.skin.tip_mass_z_m], mass=params.skin.moving_mass_kg,
                 contype=0, conaffinity=0, group=2, rgba=[0.2, 0.7, 0.3, 1.0])
    child.joint("cap_slide").frictionloss = params.mechanism.cap_frictionloss_n
    spec.attach(child, frame="xframe_mount", prefix=PREFIX)

    law = skin_law(params)
    # root bond edge: 9.1 cm inboard of the cap at rest
    spec.site("skin_root_edge").pos = [0.0, xp.geometry.active_length_start_m - law.active_length_m, 0.0]
    ten = spec.add_tendon(name=SKIN_TENDON, width=0.003, rgba=[0.2, 0.8, 0.3, 1.0])
    ten.wrap_site("skin_root_edge")
    ten.wrap_site(PREFIX + "skin_cap_edge")
    rest = law.active_length_m - law.preload_n / law.stiffness_n_m
    if loaded:
        rest -= load_extension_m(params)
    ten.stiffness = [law.stiffness_n_m, 0.0, 0.0]  # linear spring (higher coefficients zero)
    ten.springlength = [rest, rest]
    ten.damping = [params.skin.damping_ns_m, 0.0, 0.0]
    model = spec.compile()
    spec.add_key(name="home", qpos=[0.0] * model.nq, ctrl=[0.0] * model.nu)
    return spec


def build_model(params: CellParams, **kw) -> mujoco.MjModel:
    return build_spec(params, **kw).compile()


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
        from pammorph_mj.coupling import control_callback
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
SKIN_BOND_M = 0.0254        # bonded inactive ends, root and tip (thesis §3.4.3)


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
