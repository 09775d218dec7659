"""The Single PAM Test Apparatus in MuJoCo: model building, named accessors, spring, statics.

Thesis §2.2-2.3, Eq. 3: ``M x'' + F_f + F_s = F_p - W`` with x the plate (PAM) position,
positive up = PAM contraction. The model is ``mjcf/spta/parts/scene.xml``; the parameters of
``pammorph_mj/data/spta.toml`` and of the PAM data file reach it through ``MjSpec``.

* x = qpos of ``plate_slide``, 0 where the PAM has its rest active length L0, so the
  contraction ratio is ``eps = 1 - L_tendon / L0 = x / L0``.
* ``F_p``: the PAM pull: ``ctrl`` of the ``pam_pull`` motor (N, >= 0) in :func:`build_spec` and
  :func:`mechanics_spec`; the ``pammorph.pam`` plugin in :func:`spta_spec`.
* ``F_s``: the four springs' total tension, :func:`spring_force` of the spring extension
  ``s = extension_at_zero + x``, applied by the native ``pammorph.spring`` actuator
  ``spring_pull`` (:func:`mechanics_spec`). MuJoCo's own tendon springs are linear (with an
  optional dead band), so they cannot hold this softening two-rate curve.
* ``F_f``: viscous, the joint damping of ``plate_slide``. ``W``: gravity on the plate's mass.
* The PAM pressure is MuJoCo state (``act``) of the plugin model (``pam_actuator.PamLine``).
"""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path

import mujoco
import numpy as np
from scipy.optimize import brentq

from pammorph_mj.physics import pam as pam_mod
from pammorph_mj.physics import pneumatics as pn
from pammorph_mj.core.units import in_to_m, psig_to_pa
from pammorph_mj.core import resources
from pammorph_mj.core.errors import ParameterError
from pammorph_mj.scene.meshes import box_mesh, cylinder_mesh
from pammorph_mj.scene.frames import Scene, SceneFrame
from pammorph_mj.core.validation import build, check_range, load_toml
from pammorph_mj.models import pam_actuator
from pammorph_mj.physics.spring import SpringCurve, spring_force

PAM_ACTUATOR = "pam_pull"
SPRING_ACTUATOR = "spring_pull"
JOINT = "plate_slide"
PAM_TENDON = "pam"
SPRING_TENDONS = ("spring_1", "spring_2", "spring_3", "spring_4")




@dataclasses.dataclass(frozen=True)
class SptaMechanics:
    moving_mass_kg: float
    damping_n_s_per_m: float
    gravity_m_s2: float
    timestep_s: float
    pam_frictionloss_n: float = 0.0
    friction_timeconst_s: float = 2.0e-4
    friction_impedance: float = 0.9999

    def __post_init__(self):
        check_range("moving_mass_kg", self.moving_mass_kg, 0.0, 100.0, lo_open=True)
        check_range("damping_n_s_per_m", self.damping_n_s_per_m, 0.0, 1e5)
        check_range("gravity_m_s2", self.gravity_m_s2, 0.0, 100.0)
        check_range("timestep_s", self.timestep_s, 1e-7, 1e-2)
        check_range("pam_frictionloss_n", self.pam_frictionloss_n, 0.0, 1e3)
        # below 2 steps MuJoCo's refsafe (on by default) uses 2 steps
        check_range("friction_timeconst_s", self.friction_timeconst_s, 0.0, 1.0, lo_open=True)
        check_range("friction_impedance", self.friction_impedance, 0.5, 1.0, hi_open=True)


@dataclasses.dataclass(frozen=True)
class SpringInstallation:
    k_initial_n_per_m: float
    knee_start_m: float
    knee_end_m: float
    k_final_n_per_m: float
    extension_at_zero_m: float

    def __post_init__(self):
        check_range("extension_at_zero_m", self.extension_at_zero_m, -0.05, 0.1)


@dataclasses.dataclass(frozen=True, eq=False)
class SptaParams:
    """Everything that defines the SPTA model.

    Attributes:
      mechanics: moving mass, viscous damping, gravity, timestep.
      spring: the springs' force curve.
      extension_at_zero_m: spring extension when x = 0 (installation, calibrated).
      pam: the PAM geometry and tables.
    """

    mechanics: SptaMechanics
    spring: SpringCurve
    extension_at_zero_m: float
    pam: pam_mod.PamData

    def __post_init__(self):
        check_range("extension_at_zero_m", self.extension_at_zero_m, -0.05, 0.1)

    @property
    def rest_length_m(self) -> float:
        return self.pam.geometry.active_length_m

    @property
    def weight_n(self) -> float:
        return self.mechanics.moving_mass_kg * self.mechanics.gravity_m_s2

    def with_spring_installation(self, extension_at_zero_m: float) -> "SptaParams":
        return dataclasses.replace(self, extension_at_zero_m=extension_at_zero_m)


def load_params(path: Path | str | None = None) -> SptaParams:
    """Reads ``spta.toml`` (default: the package's) and the PAM data file it names."""
    path = Path(path) if path is not None else resources.package_data("spta.toml")
    doc = load_toml(path)
    allowed = {"pam_file", "mechanics", "spring"}
    unknown = sorted(set(doc) - allowed)
    if unknown:
        raise ParameterError(f"unknown key {unknown[0]!r} in {path}; allowed keys: {sorted(allowed)}")
    if "pam_file" not in doc:
        raise ParameterError(f"missing key 'pam_file' in {path}")
    mech = build(SptaMechanics, doc.get("mechanics", {}), f"{path} [mechanics]")
    inst = build(SpringInstallation, doc.get("spring", {}), f"{path} [spring]")
    curve = SpringCurve(inst.k_initial_n_per_m, inst.knee_start_m, inst.knee_end_m, inst.k_final_n_per_m)
    pam_path = path.parent / doc["pam_file"]
    pam_data = pam_mod.load_pam(path=pam_path)
    return SptaParams(mech, curve, inst.extension_at_zero_m, pam_data)


# --------------------------------------------------------------------------------------------
# Statics (pure)
# --------------------------------------------------------------------------------------------

def net_static_force(x_m, p_pa, params: SptaParams):
    """F_p - F_s - W at rest (N) for plate position x and PAM pressure p (any shapes)."""
    eps = np.asarray(x_m, dtype=float) / params.rest_length_m
    f_pam = params.pam.table.force(p_pa, eps)
    f_spring = spring_force(params.extension_at_zero_m + np.asarray(x_m, dtype=float), params.spring)
    return f_pam - f_spring - params.weight_n


def static_equilibrium(p_pa: float, params: SptaParams) -> float:
    """Plate position x (m) where F_p(P, x/L0) = F_s(x) + W (Eq. 3 at rest), by brentq.

    The net force decreases with x (the PAM pull falls and the spring tension rises), so the
    root inside the table's eps range is unique. Raises ParameterError if there is none.
    """
    lo_eps, hi_eps = params.pam.table.eps_range
    lo, hi = lo_eps * params.rest_length_m, hi_eps * params.rest_length_m
    g_lo = float(net_static_force(lo, p_pa, params))
    g_hi = float(net_static_force(hi, p_pa, params))
    if not (g_lo >= 0.0 >= g_hi):
        raise ParameterError(
            f"p_pa={p_pa!r}: no static equilibrium with eps in [{lo_eps:g}, {hi_eps:g}]"
            f" (net force {g_lo:.3g} N at the bottom, {g_hi:.3g} N at the top)")
    return brentq(lambda x: float(net_static_force(x, p_pa, params)), lo, hi, xtol=1e-15, rtol=1e-15)


def static_equilibrium_with_friction(p_pa: float, params: SptaParams, rising: bool) -> float:
    """The two ends of the band where the plate can stick at pressure p_pa with the braid
    friction F_c (``pam_frictionloss_n``): F_p - F_s - W = +F_c where the PAM has been
    contracting (``rising``: pressure going up, the friction holds the plate back) and -F_c
    where it has been extending. With F_c = 0 both are :func:`static_equilibrium`."""
    f_c = params.mechanics.pam_frictionloss_n * (1.0 if rising else -1.0)
    lo_eps, hi_eps = params.pam.table.eps_range
    lo, hi = lo_eps * params.rest_length_m, hi_eps * params.rest_length_m

    def g(x):
        return float(net_static_force(x, p_pa, params)) - f_c

    if not (g(lo) >= 0.0 >= g(hi)):
        raise ParameterError(f"p_pa={p_pa!r}: no static equilibrium with friction {f_c:+g} N in the table's eps range")
    return brentq(g, lo, hi, xtol=1e-15, rtol=1e-15)


def static_strain(p_pa: float, params: SptaParams) -> float:
    """PAM contraction ratio at the static equilibrium for pressure p_pa."""
    return static_equilibrium(p_pa, params) / params.rest_length_m


def spring_tension(x_m, params: SptaParams):
    """Total spring tension (N) at plate position(s) x (any shape), for batched stepping."""
    return spring_force(params.extension_at_zero_m + np.asarray(x_m, dtype=float), params.spring)


def calibrate_spring_installation(params: SptaParams, p_pa: float, eps_target: float) -> float:
    """Spring extension at x = 0 that puts the equilibrium at eps_target for pressure p_pa."""
    x = eps_target * params.rest_length_m
    need = float(params.pam.table.force(p_pa, eps_target)) - params.weight_n
    if need <= 0.0:
        raise ParameterError(f"eps_target={eps_target!r}: the PAM does not lift the plate there")
    s = brentq(lambda s: float(spring_force(s, params.spring)) - need, 0.0, 1.0, xtol=1e-15)
    return s - x


# --------------------------------------------------------------------------------------------
# Model
# --------------------------------------------------------------------------------------------

def scene_path() -> Path:
    return resources.data_path("mjcf", "spta", "parts", "scene.xml")


def _home_state(params: SptaParams) -> tuple[float, float, float]:
    """(x, PAM pull, spring pull) of the static equilibrium at atmospheric pressure."""
    p = params.pam.geometry.p_atm_pa
    x = static_equilibrium(p, params)
    f_pam = float(params.pam.table.force(p, x / params.rest_length_m))
    f_spring = float(spring_force(params.extension_at_zero_m + x, params.spring))
    return x, f_pam, f_spring


def _parts_spec(params: SptaParams) -> mujoco.MjSpec:
    """``mjcf/spta/parts/scene.xml`` with ``params`` pushed into its bodies, joint and tendons
    (the actuators and the keyframe are the callers')."""
    spec = mujoco.MjSpec.from_file(str(scene_path()))
    mech = params.mechanics
    spec.option.timestep = mech.timestep_s
    spec.option.gravity = [0.0, 0.0, -mech.gravity_m_s2]

    # plate height: tendon length at qpos = 0 equals the PAM's rest active length
    frame, plate = spec.body("frame"), spec.body("plate")
    top_z = frame.pos[2] + spec.site("pam_top").pos[2]
    plate.pos = [plate.pos[0], plate.pos[1], top_z - params.rest_length_m - spec.site("pam_bottom").pos[2]]

    plate.mass = mech.moving_mass_kg
    # inertia of a 100 mm square plate of that mass; irrelevant for the slide dof
    plate.inertia = mech.moving_mass_kg * np.array([0.1**2 / 12, 0.1**2 / 12, 0.1**2 / 6])
    plate.explicitinertial = True
    spec.joint(JOINT).damping = [mech.damping_n_s_per_m, 0.0, 0.0]  # linear term only
    ten = spec.tendon(PAM_TENDON)
    ten.width = 0.5 * params.pam.geometry.braid_diameter_m
    ten.frictionloss = mech.pam_frictionloss_n          # braid/bladder dry friction (spta.toml)
    ten.solref_friction = [mech.friction_timeconst_s, 1.0]
    imp = mech.friction_impedance
    ten.solimp_friction = [imp, imp, 0.001, 0.5, 2.0]
    return spec


def build_spec(params: SptaParams | None = None) -> mujoco.MjSpec:
    """Loads ``mjcf/spta/parts/scene.xml`` and pushes ``params`` into it (see model.xml header):
    the PAM pull and the spring are the parts' Python-driven motors."""
    params = params if params is not None else load_params()
    spec = _parts_spec(params)
    table = params.pam.table
    spec.actuator(PAM_ACTUATOR).ctrlrange = [0.0, table.max_force_n]
    s_top = params.extension_at_zero_m + table.eps_range[1] * params.rest_length_m
    spec.actuator(SPRING_ACTUATOR).ctrlrange = [0.0, float(spring_force(s_top, params.spring))]

    x, f_pam, f_spring = _home_state(params)
    key = spec.key("home")
    key.qpos = [x]
    key.qvel = [0.0]
    key.ctrl = [f_pam, f_spring]
    return spec


def mechanics_spec(params: SptaParams | None = None) -> mujoco.MjSpec:
    """:func:`build_spec` with ``spring_pull`` the native ``pammorph.spring`` (the mechanics with
    the PAM pull as ``ctrl`` of the ``pam_pull`` motor, N); the simulation with the pneumatic line
    is :func:`spta_spec`."""
    params = params if params is not None else load_params()
    spec = build_spec(params)
    key = spec.key("home")
    qpos, ctrl = list(key.qpos), list(key.ctrl)
    spec.delete(spec.actuator(SPRING_ACTUATOR))
    # s = x + extension_at_zero: slack at x = -extension_at_zero
    pam_actuator.add_spring(spec, params.spring, -params.extension_at_zero_m, joint=JOINT, name=SPRING_ACTUATOR)
    key.qpos = qpos
    key.ctrl = ctrl
    return spec


def spta_spec(spta_params: SptaParams | None = None, *, pneumatic_params: pn.PneumaticParams | None = None,
              tube: pn.Tube | None = None, supply: pn.Supply | float | None = None,
              timestep_s: float | None = None) -> mujoco.MjSpec:
    """The SPTA with its native actuators: ``pam_pull`` a ``pammorph.pam`` line (instance
    ``pam_line``) on tendon ``pam`` and ``spring_pull`` a ``pammorph.spring`` on ``plate_slide``,
    in place of the parts' motors. Nothing is compiled here: the caller compiles it once.

    Defaults are those of :class:`pammorph_mj.sim.coupling.SptaSimulation` (90 psig, the tube of
    ``spta_pneumatics.toml``). The ``home`` keyframe holds the static equilibrium at
    atmospheric pressure with the line at rest there and the valve at neutral.
    """
    params = spta_params if spta_params is not None else load_params()
    pneumatic_params = pneumatic_params if pneumatic_params is not None else pn.load_params()
    tube = tube if tube is not None else load_spta_pneumatics().tube()
    supply = supply if supply is not None else psig_to_pa(90.0)
    spec = _parts_spec(params)
    if timestep_s is not None:
        spec.option.timestep = float(timestep_s)
    for name in (PAM_ACTUATOR, SPRING_ACTUATOR):    # the plugin actuators take the motors' names
        spec.delete(spec.actuator(name))
    l0 = params.rest_length_m
    pam_actuator.add_pam_line(spec, [PAM_TENDON], params=pneumatic_params, tube=tube, supply=supply,
                              table=params.pam.table, rest_length_m=l0, active_length_m=l0,
                              actuator_names=[PAM_ACTUATOR])
    # s = x + extension_at_zero: slack at x = -extension_at_zero
    pam_actuator.add_spring(spec, params.spring, -params.extension_at_zero_m, joint=JOINT, name=SPRING_ACTUATOR)
    x_home = _home_state(params)[0]
    key = spec.key("home")
    key.qpos = [x_home]
    key.ctrl = [pneumatic_params.valve.neutral_v, 0.0]
    key.act = _home_act(params, pneumatic_params, tube, spec.option.timestep, x_home)
    return spec


def _home_act(params: SptaParams, pneumatic_params: pn.PneumaticParams, tube: pn.Tube, timestep_s: float,
              x_m: float) -> np.ndarray:
    """The line's ``act`` at rest at atmospheric pressure with the plate at ``x_m``. The PAM
    tendon is ``L0 - x`` long (the plate sits where it is L0 at x = 0, :func:`_parts_spec`),
    so its contraction is the plugin's ``(L0 - L) / L0`` without compiling the model."""
    air, l0 = pneumatic_params.air, params.rest_length_m
    p = air.p_atm_pa
    layout = pam_actuator.act_layout(air, tube, pneumatic_params.valve.spool_time_constant_s, timestep_s)
    table = params.pam.table
    m0 = pam_actuator.reference_mass_kg(air, tube, table, p, [(l0 - l0) / l0])
    volume = table.lookup(p, (l0 - (l0 - x_m)) / l0)[1]
    return pam_actuator.rest_act(layout, air, tube, p, m0, p, volume)


class Spta:
    """A compiled SPTA mechanics model (:func:`mechanics_spec`) with named accessors (the
    ``Physics`` of dm_control suites). The accessors read any ``MjData`` of an SPTA model (this
    one or the plugin model of :func:`spta_spec`: same bodies, joint, tendons and actuator
    names); positions in m, forces in N.

    Args:
      params: default the package's ``spta.toml``.
      model: an SPTA model already compiled (e.g. :func:`spta_spec`'s); default
        :func:`mechanics_spec` compiled here.
    """

    def __init__(self, params: SptaParams | None = None, model: mujoco.MjModel | None = None):
        self.params = params if params is not None else load_params()
        self.model = model if model is not None else mechanics_spec(self.params).compile()
        m = self.model
        self.joint_id = m.joint(JOINT).id
        self.qpos_adr = int(m.jnt_qposadr[self.joint_id])
        self.dof_adr = int(m.jnt_dofadr[self.joint_id])
        self.pam_tendon_id = m.tendon(PAM_TENDON).id
        self.spring_tendon_ids = [m.tendon(n).id for n in SPRING_TENDONS]
        self.pam_actuator_id = m.actuator(PAM_ACTUATOR).id
        self.spring_actuator_id = m.actuator(SPRING_ACTUATOR).id
        self.home_key_id = m.key("home").id
        self.rest_length_m = self.params.rest_length_m
        self._s0 = self.params.extension_at_zero_m

    def make_data(self, keyframe: str | None = "home") -> mujoco.MjData:
        """New MjData, reset to ``keyframe`` (None: qpos0) and forwarded."""
        data = mujoco.MjData(self.model)
        if keyframe is not None:
            mujoco.mj_resetDataKeyframe(self.model, data, self.model.key(keyframe).id)
        mujoco.mj_forward(self.model, data)
        return data

    # state -----------------------------------------------------------------------------------
    def plate_position(self, data) -> float:
        """x (m), up positive, 0 at the PAM's rest length."""
        return float(data.qpos[self.qpos_adr])

    def plate_velocity(self, data) -> float:
        return float(data.qvel[self.dof_adr])

    def pam_length(self, data) -> float:
        """Active length of the PAM = length of tendon ``pam`` (m)."""
        return float(data.ten_length[self.pam_tendon_id])

    def pam_length_rate(self, data) -> float:
        return float(data.ten_velocity[self.pam_tendon_id])

    def pam_contraction(self, data) -> float:
        """eps = 1 - L / L0 (positive = contraction)."""
        return 1.0 - float(data.ten_length[self.pam_tendon_id]) / self.rest_length_m

    def pam_contraction_rate(self, data) -> float:
        """deps/dt (1/s), for the chamber ODE's dV/dt = dV/deps deps/dt."""
        return -float(data.ten_velocity[self.pam_tendon_id]) / self.rest_length_m

    def spring_extension(self, data) -> float:
        return self._s0 + float(data.qpos[self.qpos_adr])

    # forces ----------------------------------------------------------------------------------
    def pam_force(self, data) -> float:
        """PAM pull (N) as MuJoCo applied it: the actuator force (= ctrl; gear -1 makes it tension)."""
        return float(data.actuator_force[self.pam_actuator_id])

    # statics ---------------------------------------------------------------------------------
    def static_equilibrium(self, p_pa: float) -> float:
        return static_equilibrium(p_pa, self.params)

    def set_static_state(self, data, p_pa: float) -> float:
        """Puts ``data`` at rest at the static equilibrium for p_pa (ctrl set); returns x."""
        x = static_equilibrium(p_pa, self.params)
        data.qpos[self.qpos_adr] = x
        data.qvel[:] = 0.0
        data.ctrl[self.pam_actuator_id] = float(self.params.pam.table.force(p_pa, x / self.rest_length_m))
        mujoco.mj_forward(self.model, data)
        return x


# --------------------------------------------------------------------------------------------
# 3-D scene for rerun (results.Scene / SceneFrame)
# --------------------------------------------------------------------------------------------

def _geom_mesh(model, gid):
    size = model.geom_size[gid]
    if model.geom_type[gid] == mujoco.mjtGeom.mjGEOM_BOX:
        return box_mesh(size)
    if model.geom_type[gid] == mujoco.mjtGeom.mjGEOM_CYLINDER:
        return cylinder_mesh(size[0], size[1])
    return None


def _helix(p0, p1, radius, turns=12, n=240):
    t = np.linspace(0.0, 1.0, n)
    axis = p1 - p0
    ref = np.array([1.0, 0.0, 0.0]) if abs(axis[0]) < 0.9 * np.linalg.norm(axis) else np.array([0.0, 1.0, 0.0])
    u = np.cross(axis, ref)
    u /= np.linalg.norm(u)
    w = np.cross(axis / np.linalg.norm(axis), u)
    ang = 2 * math.pi * turns * t
    # straight eye-hook ends, coil in the middle 80 %
    r = radius * np.clip(np.minimum(t, 1 - t) / 0.1, 0.0, 1.0)
    return p0 + t[:, None] * axis + (r * np.cos(ang))[:, None] * u + (r * np.sin(ang))[:, None] * w


def scene_static(spta: Spta) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """Meshes logged once: the fixed frame in world coordinates, and the plate's parts in
    the plate body's frame under ``plate/...`` (moved by the ``plate`` transform of each frame).
    """
    m = spta.model
    data = spta.make_data(None)
    plate_id = m.body("plate").id
    out = {}
    for gid in range(m.ngeom):
        mesh = _geom_mesh(m, gid)
        if mesh is None:
            continue
        v, t = mesh
        name = m.geom(gid).name
        if m.geom_bodyid[gid] == plate_id:
            rot = np.eye(3)
            q = m.geom_quat[gid]
            mujoco.mju_quat2Mat(rot.ravel(), q)
            out[f"plate/{name}"] = (v @ rot.T + m.geom_pos[gid], t)
        elif m.geom_bodyid[gid] == m.body("frame").id:
            out[f"frame/{name}"] = (v @ data.geom_xmat[gid].reshape(3, 3).T + data.geom_xpos[gid], t)
    return out


def scene_frame(spta: Spta, data, time_s: float | None = None) -> SceneFrame:
    """Time-varying part of the scene for the state in ``data`` (after mj_forward/mj_step).

    The plate transform, the springs as helices, and the PAM as a cylinder of its current
    active length and braid diameter (McKibben kinematics, :func:`pam.braid_diameter`).
    """
    m = spta.model
    plate = m.body("plate").id
    quat_wxyz = data.xquat[plate]
    frame = SceneFrame(time_s=float(data.time if time_s is None else time_s))
    frame.transforms["plate"] = (data.xpos[plate].copy(), np.array([*quat_wxyz[1:], quat_wxyz[0]]))
    springs = []
    for n in range(1, 5):
        p0 = data.site(f"plate_hook_{n}").xpos.copy()
        p1 = data.site(f"base_hook_{n}").xpos.copy()
        springs.append(_helix(p0, p1, radius=0.006))
    frame.lines["springs"] = springs
    frame.radii["springs"] = 0.0008
    top = data.site("pam_top").xpos
    bottom = data.site("pam_bottom").xpos
    length = float(np.linalg.norm(top - bottom))
    # drawing only: the braid formula is kept in its geometric range; a state outside the PAM
    # table has already been refused by the simulation
    eps = min(max(1.0 - length / spta.rest_length_m, -0.5), 0.6)
    diameter = float(pam_mod.braid_diameter(eps, spta.params.pam.geometry))
    v, t = cylinder_mesh(0.5 * diameter, 0.5 * length)
    frame.meshes["pam"] = (v + 0.5 * (top + bottom), t)  # the PAM hangs vertically
    return frame


def scene(spta: Spta, frames: list[SceneFrame] | None = None) -> Scene:
    """A :class:`Scene` with the static meshes and the given frames."""
    return Scene(static_meshes=scene_static(spta), frames=list(frames or []))


# --------------------------------------------------------------------------------------------
# SPTA-specific pneumatic choices (pammorph_mj/data/spta_pneumatics.toml)
# --------------------------------------------------------------------------------------------

@dataclasses.dataclass(frozen=True)
class SptaPneumatics:
    """Choices for the SPTA's plumbing and loop timing (values and reasons in the data file).

    Attributes:
      tube_length_in: valve port 2 to PAM, in.
      loss_model: tube loss model ("none", "fv7", "fv13").
      inflow_regime, exhaust_regime: fv13 friction law per direction.
      control_dt_s: controller sample period, s.
      physics_dt_s: MuJoCo and pneumatics step, s (None: the SPTA model's timestep).
    """

    tube_length_in: float = 3.0
    loss_model: str = "fv13"
    inflow_regime: str = "turbulent"
    exhaust_regime: str = "turbulent"
    control_dt_s: float = 1.0e-3
    physics_dt_s: float | None = None

    def tube(self, path: Path | str | None = None) -> pn.Tube:
        return pn.default_tube(in_to_m(self.tube_length_in), self.loss_model, path=path,
                               inflow_regime=self.inflow_regime, exhaust_regime=self.exhaust_regime)


def load_spta_pneumatics(path: Path | str | None = None) -> SptaPneumatics:
    """Reads ``spta_pneumatics.toml`` (default: the package's)."""
    path = Path(path) if path is not None else resources.package_data("spta_pneumatics.toml")
    doc = load_toml(path)
    fields = {f.name for f in dataclasses.fields(SptaPneumatics)}
    unknown = sorted(set(doc) - fields)
    if unknown:
        raise ParameterError(f"unknown key {unknown[0]!r} in {path}; allowed keys: {sorted(fields)}")
    out = SptaPneumatics(**doc)
    check_range("tube_length_in", out.tube_length_in, 0.0, 500.0)
    check_range("control_dt_s", out.control_dt_s, 1e-6, 0.1)
    return out
