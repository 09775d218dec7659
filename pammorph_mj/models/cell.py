"""The morphing cell (thesis §3.4.3, Fig. 78-79): x-frame + cell skin + one pneumatic line.

Composition (``mjcf/cell/README.md``): :func:`build_spec` loads ``mjcf/cell/parts/scene.xml`` and
attaches the x-frame spec of :func:`pammorph_mj.models.xframe.build_spec` to its frame
``xframe_mount`` (prefix ``xf_``) with ``MjSpec.attach``. The x-frame's MTS crosshead servo is
removed; the cell skin is one spatial tendon from the root fixture to the cap, a linear spring
whose stiffness and rest length reproduce ``skin.budget.required_force_n`` of the cell skin (the
budget is linear in extension, with the honeycomb's preload making the skin push at rest).

Strain = cap displacement / skin active length (9.1 cm): the skin is bonded to fixture and cap.

Mechanism losses: a transmission efficiency ``eta`` (``cell.toml [mechanism]``): the PAM tendon
carries ``eta F(p, eps)``. ``pam_force_n`` everywhere is the PAM's own pull F (the load cell in
line with one PAM of §3.4.3), before the loss.

Pneumatics: one valve port through a tee to both PAMs, the native ``pammorph.pam`` plugin
(:func:`cell_spec`: one instance, shared pressure, volume V_inboard + V_outboard + tube,
dV/dt = sum dV/deps deps/dt); :func:`build_spec` is the mechanical cell with the x-frame's two
motors, which ``cell_spec`` replaces by the plugin before anything is compiled.

:func:`quasi_static_strain` is the closed-form equilibrium (Eq. 1 x PAM table = skin budget),
the "lossless prediction" at ``efficiency = 1``. :class:`pammorph_mj.sim.cell.CellSimulation`
runs the cell through the one loop; :mod:`pammorph_mj.sim.cell` also draws its 3-D scene
(x-frame bodies, PAM lines, the stretching 34.3 x 14 cm skin mesh).
"""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path

import mujoco
import numpy as np

from pammorph_mj import control as ctl
from pammorph_mj.physics import pam as pam_mod
from pammorph_mj.physics import pneumatics as pn
from pammorph_mj.core import overrides, resources, units
from pammorph_mj.models import cell_skin, pam_actuator, skin_fe, skin_rom, xframe
from pammorph_mj.models.xframe import pam_geometry, pam_table  # the cell's PAMs are the x-frame's
from pammorph_mj.physics import linkage
from pammorph_mj.core.errors import ParameterError
from pammorph_mj.physics.skin import budget, load_skin
from pammorph_mj.core.validation import build, check_choice, check_range, load_toml

PREFIX = "xf_"
SKIN_BOND_M = 0.0254        # bonded inactive ends, root and tip (thesis §3.4.3)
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
class CellSkinFull:
    """The full skin of the cell (``cell.toml [skin_full]``, :mod:`pammorph_mj.models.cell_skin`)."""

    chord_vertices: int
    rows_between_ribs: int
    stringer_diameter_mm: float
    stringer_count: int
    courant: float
    damping_ratio_lowest_mode: float
    z_m: float
    stiff_modes: str = "quasi_static"
    pitch_reaction: bool = True
    quasi_static_tol_m: float = 1.0e-9
    quasi_static_max_iterations: int = 30
    tangent_pitch_step: float = 0.02

    def __post_init__(self):
        if not isinstance(self.pitch_reaction, bool):
            raise ParameterError(f"pitch_reaction={self.pitch_reaction!r} must be true or false")
        check_choice("stiff_modes", self.stiff_modes, {"quasi_static", "implicit_diagonal", "mass_scaling"})
        check_range("quasi_static_tol_m", self.quasi_static_tol_m, 0.0, 1.0e-4, lo_open=True)
        check_range("quasi_static_max_iterations", self.quasi_static_max_iterations, 1, 1000)
        check_range("tangent_pitch_step", self.tangent_pitch_step, 0.0, 0.5, lo_open=True)
        check_range("chord_vertices", self.chord_vertices, 3, 101)
        if self.chord_vertices % 2 == 0:
            raise ParameterError(f"chord_vertices={self.chord_vertices} must be odd (a column on the chord centre)")
        check_range("rows_between_ribs", self.rows_between_ribs, 1, 21)
        check_range("stringer_diameter_mm", self.stringer_diameter_mm, 0.0, 20.0, lo_open=True)
        check_range("stringer_count", self.stringer_count, 1, 1000)
        check_range("courant", self.courant, 0.0, 1.0, lo_open=True)
        check_range("damping_ratio_lowest_mode", self.damping_ratio_lowest_mode, 0.0, 10.0, lo_open=True)
        check_range("z_m", self.z_m, -0.5, 0.5)


@dataclasses.dataclass(frozen=True)
class CellParams:
    skin: CellSkin
    mechanism: CellMechanism
    pneumatics: CellPneumatics
    numerics: CellNumerics
    control: CellControl
    load: CellLoad
    xframe: xframe.XFrameParams
    skin_full: CellSkinFull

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
             "numerics": CellNumerics, "control": CellControl, "load": CellLoad, "skin_full": CellSkinFull}


def load_params(path: Path | str | None = None, xframe_path: Path | str | None = None) -> CellParams:
    """Reads ``pammorph_mj/data/cell.toml`` (and ``xframe.toml``)."""
    path = Path(path) if path is not None else resources.package_data("cell.toml")
    doc = load_toml(path)
    unknown = sorted(set(doc) - set(_SECTIONS))
    if unknown:
        raise ParameterError(f"unknown table [{unknown[0]}] in {path}")
    parts = {k: build(cls, doc.get(k, {}), f"{path} [{k}]") for k, cls in _SECTIONS.items()}
    return CellParams(**parts, xframe=xframe.load_params(xframe_path))

#: the cell's skins (mjcf/cell/README.md): "fe", the converged finite-element skin (FMC bonded over
#: the rib tops, mesh-converged) reduced to its Ritz coordinates and solved every step by the
#: ``pammorph.skinrom`` plugin ("Converged skin"); "fd", the skin sample's finite-difference flex
#: model on the cell's ribs, solved by the ``pammorph.skin`` plugin ("Finite-difference skin": one
#: vertex row between ribs, not mesh-converged, kept for comparison); "reduced", one tendon spring
#: from the skin budget, no out-of-plane load (fast studies)
SKIN_MODELS = ("fe", "fd", "reduced")
#: the skin every cell builder, CellSimulation and experiment use unless told: the converged skin
DEFAULT_SKIN = "fe"


# --------------------------------------------------------------------------------------------
# The skin law (the PAM table is the x-frame's: xframe.pam_table)
# --------------------------------------------------------------------------------------------

def tuned_pid(params: CellParams, ku_v_m: float, tu_s: float, gains: "ctl.Gains | None" = None):
    """(PIDParams, SensorParams): the cell's PID from its ultimate gain and period, Ziegler-Nichols
    (``[control] zn_kind``; or the given ``gains``) then the thesis's §2.5 experimental variant
    (``[control] integral_factor``, Butterworth ``filter_cutoff_hz``/``filter_order`` on the
    sensor) at the control period ``[pneumatics] control_dt_s``."""
    c = params.control
    g = gains if gains is not None else ctl.ziegler_nichols(ku_v_m, tu_s, c.zn_kind)
    return ctl.experimental_variant(ctl.PIDParams.from_gains(g, params.pneumatics.control_dt_s),
                                    c.filter_cutoff_hz, c.filter_order, c.integral_factor)


def skin_law(params: CellParams) -> budget.SkinLaw:
    """The cell skin's in-plane law (``[skin] name``, ``transverse``): its budget as one linear
    law, :func:`pammorph_mj.physics.skin.budget.linear_law`."""
    return budget.linear_law(load_skin(params.skin.name), params.skin.transverse)


# --------------------------------------------------------------------------------------------
# Closed-form quasi-static equilibrium (the "prediction")
# --------------------------------------------------------------------------------------------

def _kinematics(params: CellParams, extension_m):
    g = params.xframe.geometry
    th = linkage.angle_from_active_length(g.active_length_start_m + np.asarray(extension_m), g.leg_length_m)
    la = linkage.actuator_length(th, g.attach_distance_m)
    return th, params.xframe.pam_contraction(la)


BRANCHES = {"none": 0.0, "up": 1.0, "down": -1.0}


def available_force_n(params: CellParams, table: pam_mod.PamTable, p_pa: float, extension_m,
                      efficiency: float | None = None, branch: str = "none",
                      braid_friction_n: float | None = None):
    """Eq. 1 x PAM table: output force on the cap at a held extension, constant pressure (N).

    ``branch``: "none" without the braid friction; "up" with the PAMs contracting (the friction
    F_c of each PAM tendon against the pull: eta F - F_c), "down" extending (eta F + F_c).
    ``braid_friction_n`` (default the x-frame's ``braid_frictionloss_n``) is F_c."""
    eta = params.mechanism.efficiency if efficiency is None else efficiency
    f_c = params.xframe.pam.braid_frictionloss_n if braid_friction_n is None else braid_friction_n
    th, eps = _kinematics(params, extension_m)
    f = eta * table.force(np.full_like(eps, p_pa), eps) - BRANCHES[branch] * f_c
    return params.xframe.pam.count * f * linkage.force_ratio(th, params.xframe.geometry.attach_ratio)


def quasi_static_strain(params: CellParams, table: pam_mod.PamTable, p_pa: float,
                        efficiency: float | None = None, extra_extension_m: float = 0.0,
                        branch: str = "none", braid_friction_n: float | None = None) -> float:
    """Strain where the available force equals the skin force (bisection, 1e-10 m); with
    ``branch`` "up"/"down" the ends of the band the braid friction lets the cap stick in."""
    law = skin_law(params)
    g = params.xframe.geometry

    def residual(x):
        return float(available_force_n(params, table, p_pa, np.array([x]), efficiency, branch, braid_friction_n)[0]
                     - law.force_n(x + extra_extension_m))

    # the largest extension the PAM table covers
    la_min = g.actuator_length_start_m - table.eps_range[1] * params.xframe.pam.active_length_m
    th_max = math.acos(la_min / (2.0 * g.attach_distance_m))
    lo = 0.0
    hi = float(linkage.active_length(th_max, g.leg_length_m) - g.active_length_start_m) * (1 - 1e-9)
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

def build_spec(params: CellParams, *, skin: str = DEFAULT_SKIN, skin_pressure_pa: float = 0.0,
               scene: Path | str | None = None,
               info: list | None = None) -> mujoco.MjSpec:
    """The cell: ``mjcf/cell/parts/scene.xml`` (including ``parts/model.xml``) + the attached x-frame + the skin.

    Args:
      skin: "fe" (default: the skin tendon with the converged FE skin's out-of-plane response,
        reduced to a few Ritz coordinates: :mod:`pammorph_mj.models.skin_rom`), "fd" (the skin
        sample's finite-difference model on the cell's ribs, :mod:`pammorph_mj.models.cell_skin`)
        or "reduced" (one skin tendon spring from the budget, for fast studies; no out-of-plane load).
      skin_pressure_pa: fe or fd skin: the distributed pressure at reset (the plugin's input).
      info: if given, the fd skin's :class:`~pammorph_mj.models.cell_skin.FullSkinInfo` is appended.
    """
    if skin not in SKIN_MODELS:
        raise ParameterError(f"skin={skin!r} must be one of {SKIN_MODELS}")
    if skin == "reduced" and skin_pressure_pa:
        raise ParameterError(f"skin_pressure_pa={skin_pressure_pa!r}: the reduced skin carries no pressure (use skin='fe')")
    path = Path(scene) if scene is not None else resources.data_path("mjcf", "cell", "parts", "scene.xml")
    spec = mujoco.MjSpec.from_file(str(path))
    xp = params.xframe
    spec.option.timestep = params.numerics.timestep_s
    spec.option.integrator = mujoco.mjtIntegrator.mjINT_DISCRETE

    # the x-frame's model (mjcf/xframe/parts/model.xml), not its bench scene
    child = xframe.build_spec(xp, scene=resources.data_path("mjcf", "xframe", "parts", "model.xml"))
    child.option.timestep = params.numerics.timestep_s  # one step for both: no attach conflict
    child.delete(child.actuator(xframe.CROSSHEAD))   # no MTS: the skin loads the cap
    for key in xframe.STANDALONE_NUMERICS:           # so xframe.toml's step and servo have no effect here
        overrides.mark("xframe", f"numerics.{key}", used=False)
    for key in list(child.keys):
        child.delete(key)
    cap = child.body("cap")
    cap.add_site(name="skin_cap_edge", pos=[0.0, 0.0, 0.0], size=[0.002, 0, 0], group=3)
    # the moving skin mass under the tip bonded end: full chord, one bond length, outboard of the
    # cap edge. Reduced: the tip bonded end plus half the active region ([skin] moving_mass_kg);
    # full: the active region's ribs and FMC are bodies of their own, so only the bonded end's
    # share of that mass, bond / (bond + active / 2)
    chord = load_skin(params.skin.name).width_m
    law = skin_law(params)
    tip_mass = params.skin.moving_mass_kg
    if skin == "fd":
        tip_mass *= SKIN_BOND_M / (SKIN_BOND_M + 0.5 * law.active_length_m)
    cap.add_geom(name="skin_tip_mass", type=mujoco.mjtGeom.mjGEOM_BOX,
                 size=[0.5 * chord, 0.5 * SKIN_BOND_M, params.skin.tip_mass_half_thickness_m],
                 pos=[0.0, 0.5 * SKIN_BOND_M, params.skin.tip_mass_z_m], mass=tip_mass,
                 contype=0, conaffinity=0, group=2, rgba=[0.2, 0.7, 0.3, 1.0])
    child.joint("cap_slide").frictionloss = params.mechanism.cap_frictionloss_n
    spec.attach(child, frame="xframe_mount", prefix=PREFIX)

    # root bond edge: 9.1 cm inboard of the cap at rest
    root_y = xp.geometry.active_length_start_m - law.active_length_m
    spec.site("skin_root_edge").pos = [0.0, root_y, 0.0]
    if skin in ("reduced", "fe"):
        ten = spec.add_tendon(name=SKIN_TENDON, width=0.003, rgba=[0.2, 0.8, 0.3, 1.0])
        ten.wrap_site("skin_root_edge")
        ten.wrap_site(PREFIX + "skin_cap_edge")
        rest = law.active_length_m - law.preload_n / law.stiffness_n_m
        ten.stiffness = [law.stiffness_n_m, 0.0, 0.0]  # linear spring (higher coefficients zero)
        ten.springlength = [rest, rest]
        ten.damping = [params.skin.damping_ns_m, 0.0, 0.0]
        if skin == "fe":
            skin_rom.add_to_cell(spec, params, SKIN_TENDON, skin_pressure_pa)
    else:
        full = cell_skin.add_full_skin(spec, params, law, root_y_m=root_y, cap_body=PREFIX + "cap",
                                       cap_joint=PREFIX + "cap_slide", timestep_s=params.numerics.timestep_s,
                                       pressure_pa=skin_pressure_pa)
        if info is not None:
            info.append(full)
    spec.add_key(name="home")    # qpos0 (the x-frame's 18 deg start, the skin flat), controls zero
    return spec


def build_model(params: CellParams, **kw) -> mujoco.MjModel:
    return build_spec(params, **kw).compile()


# --------------------------------------------------------------------------------------------
# The cell with the native PAM line
# --------------------------------------------------------------------------------------------

def cell_spec(cell_params: CellParams | None = None, *, supply_pa: float | None = None,
              pneumatic_params: pn.PneumaticParams | None = None, table: pam_mod.PamTable | None = None,
              timestep_s: float | None = None, skin: str | None = None, skin_pressure_pa: float = 0.0,
              info: list | None = None) -> mujoco.MjSpec:
    """:func:`build_spec` with the two PAM motors replaced by one ``pammorph.pam`` line
    (instance ``pam_line``, the tee: shared pressure, summed volume), each PAM's pull scaled by
    the mechanism efficiency. The motors leave the spec before anything is compiled: the caller
    compiles the cell once.

    The actuators keep the motors' names (``xf_pam_inboard_motor`` carries the valve signal and
    the line's state); ``skin``, ``skin_pressure_pa`` and ``info`` go to :func:`build_spec`
    (full or reduced skin). The ``home`` keyframe has the valve at neutral and the line at rest
    at atmospheric pressure in qpos0, where the line's state is zero by the plugin's definition
    (``act`` is the pressure and gas mass less those of p0 in qpos0).
    """
    params = cell_params if cell_params is not None else load_params()
    if timestep_s is not None:
        params = params.replace(numerics={"timestep_s": float(timestep_s)})
    pneumatic_params = pneumatic_params if pneumatic_params is not None else pn.load_params()
    table = table if table is not None else pam_table()
    supply_pa = supply_pa if supply_pa is not None else units.kpa_gauge_to_pa(620.0)
    spec = build_spec(params, skin=skin if skin is not None else DEFAULT_SKIN, skin_pressure_pa=skin_pressure_pa,
                      info=info)
    names = [PREFIX + a for a in xframe.PAM_MOTORS]
    for name in names:
        spec.delete(spec.actuator(name))
    xp = params.xframe
    pam_actuator.add_pam_line(spec, [PREFIX + t for t in xframe.PAM_TENDONS], params=pneumatic_params,
                              tube=params.pneumatics.tube(), supply=supply_pa, table=table,
                              rest_length_m=xp.geometry.actuator_length_start_m,
                              active_length_m=xp.pam.active_length_m,
                              force_scale=params.mechanism.efficiency, actuator_names=names)
    spec.key("home").ctrl = [pneumatic_params.valve.neutral_v, 0.0]
    return spec


# --------------------------------------------------------------------------------------------
# The loaded skin's static strain (the skin FE's end pull in the closed form)
# --------------------------------------------------------------------------------------------

def cell_loaded_strain(params, table, p_pa: float, pressure_pa: float, tol: float = 1e-7, max_iter: int = 20,
                       **kw) -> float:
    """The cell's static strain at PAM pressure ``p_pa`` with the skin loaded by ``pressure_pa``:
    the closed form's balance (Eq. 1 x PAM table = skin budget, :func:`quasi_static_strain`)
    with the load's end-pull change (:func:`pammorph_mj.models.skin_fe.end_pull_change` on the
    cell skin at the strain) added to the skin force. Fixed point on the extension with the budget's
    slope (the end-pull change varies slowly with strain)."""
    law = skin_law(params)
    length = law.active_length_m
    x = quasi_static_strain(params, table, p_pa) * length

    def balance(x_m):
        return float(available_force_n(params, table, p_pa, np.array([x_m]))[0] - law.force_n(x_m))

    h = 1e-6 * length
    slope = (balance(x + h) - balance(x - h)) / (2 * h)
    for _ in range(max_iter):
        r = balance(x) - skin_fe.end_pull_change(cell_skin.cell_layout(params, x / length), pressure_pa, **kw)
        step = -r / slope
        x += step
        if abs(step) < tol * length:
            return x / length
    raise ParameterError(f"loaded cell strain at {p_pa:g} Pa did not converge in {max_iter} iterations")
