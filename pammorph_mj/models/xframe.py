"""The x-frame span-extension linkage (thesis §1.3.3, Eq. 1-2, Fig. 4-5) in MuJoCo.

Geometry (our reading of Fig. 5a; see ``mjcf/xframe/README.md``). One scissor bay: two legs of
length ``L`` pinned together at their midpoints, ``theta`` the angle of a leg from the chordwise
axis. The inboard pair of leg ends runs on a chordwise rail fixed to the wing, the outboard pair
on a chordwise rail in the wingtip cap, and the cap slides spanwise. A PAM is attached to each
leg at distance ``L_ap`` from the centre pin, chordwise across the frame, one across the inboard
and one across the outboard half. Then

* active length (spanwise distance between the pinned ends): ``L_y = L sin(theta)``;
* PAM (actuator) length, chordwise between its attachments: ``L_a = 2 L_ap cos(theta)``;
* Eq. 2, ``L_y / L_a = (L/2) / L_ap * tan(theta)``, is the ratio of the two;
* Eq. 1, ``F_y / F_x = L_ap / (L/2) * tan(theta)``, follows by virtual work,
  ``F_y dL_y = -F_x dL_a``, with ``F_x`` the *summed* tension of the PAMs (both PAMs have the
  same length and length change) and ``F_y`` the spanwise force the linkage exerts on the cap.

The thesis design is ``L_ap / (L/2) = 1`` (PAMs across the pinned ends), 18 deg start, L_y from
3.5 in to 7 in at 100 % extension; one bay meets both (:class:`XFrameGeometry`).

MuJoCo model: ``mjcf/xframe/parts/scene.xml`` (including ``parts/model.xml``), dimensions pushed in from
``pammorph_mj/data/xframe.toml`` through :func:`build_spec`. :class:`XFrame` gives named
accessors; :func:`hold` and :func:`quasi_static_sweep` find the static output force on a
position-held cap for a known PAM pull; :func:`motion_direction` and
:func:`virtual_work_force_ratio` give the same ratio from the constraint and tendon Jacobians.
"""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path

import mujoco
import numpy as np

from pammorph_mj.core import overrides, resources, units
from pammorph_mj.core.errors import ParameterError, SimulationDiverged
from pammorph_mj.core.validation import build, check_range, load_toml
from pammorph_mj.physics.linkage import actuator_length, angle_from_active_length
from pammorph_mj.physics import pam as pam_mod
from pammorph_mj.physics.pam import NEUTRAL_BRAID_ANGLE_RAD, ideal_free_contraction


PAM_TENDONS = ("pam_inboard", "pam_outboard")
PAM_MOTORS = ("pam_inboard_motor", "pam_outboard_motor")
CROSSHEAD = "crosshead"
PINS = (  # (equality name, site on the leg, site on the carrier)
    ("pin_root_left", "leg_a_inboard_end", "root_pin_left"),
    ("pin_root_right", "leg_b_inboard_end", "root_pin_right"),
    ("pin_cap_right", "leg_a_outboard_end", "cap_pin_right"),
    ("pin_cap_left", "leg_b_outboard_end", "cap_pin_left"),
)
SLIDES = ("root_carrier_left_x", "root_carrier_right_x", "centre_guide_y",
          "cap_slide", "cap_carrier_left_x", "cap_carrier_right_x")
HINGES = ("leg_a_pivot", "leg_b_pivot")




# --------------------------------------------------------------------------------------------
# Parameters
# --------------------------------------------------------------------------------------------

@dataclasses.dataclass(frozen=True)
class XFrameGeometry:
    """Design geometry of the one-bay scissor (SI).

    Attributes:
      start_angle_rad: leg angle from the chordwise axis at zero displacement.
      active_length_start_m: L_y at the start.
      active_length_full_m: L_y at 100 % extension.
      attach_ratio: L_ap / (L/2), at most 1 (attachments on the legs).
    """

    start_angle_rad: float
    active_length_start_m: float
    active_length_full_m: float
    attach_ratio: float

    def __post_init__(self):
        check_range("start_angle_rad", self.start_angle_rad, 0.0, math.pi / 2, lo_open=True, hi_open=True)
        check_range("active_length_start_m", self.active_length_start_m, 0.0, 1.0, lo_open=True)
        check_range("attach_ratio", self.attach_ratio, 0.0, 1.0, lo_open=True)
        check_range("active_length_full_m", self.active_length_full_m, self.active_length_start_m,
                    self.leg_length_m, lo_open=True, hi_open=True)

    @property
    def leg_length_m(self) -> float:
        """L = L_y0 / sin(theta0)."""
        return self.active_length_start_m / math.sin(self.start_angle_rad)

    @property
    def attach_distance_m(self) -> float:
        """L_ap, from the centre pin along a leg."""
        return 0.5 * self.attach_ratio * self.leg_length_m

    @property
    def full_angle_rad(self) -> float:
        """Leg angle at 100 % extension, asin(L_y1 / L)."""
        return float(angle_from_active_length(self.active_length_full_m, self.leg_length_m))

    @property
    def travel_m(self) -> float:
        """Cap displacement from start to 100 % extension."""
        return self.active_length_full_m - self.active_length_start_m

    @property
    def actuator_length_start_m(self) -> float:
        return float(actuator_length(self.start_angle_rad, self.attach_distance_m))

    @property
    def actuator_length_full_m(self) -> float:
        return float(actuator_length(self.full_angle_rad, self.attach_distance_m))

    @property
    def actuator_stroke_m(self) -> float:
        """PAM shortening from start to 100 % extension (each PAM)."""
        return self.actuator_length_start_m - self.actuator_length_full_m


@dataclasses.dataclass(frozen=True)
class XFrameStructure:
    """Sizes and masses of the parts (SI). Only the dynamics of a sweep depend on them."""

    leg_width_m: float
    leg_thickness_m: float
    leg_density_kg_m3: float
    pin_carrier_mass_kg: float
    cap_mass_kg: float
    cap_chord_m: float

    def __post_init__(self):
        check_range("leg_width_m", self.leg_width_m, 0.0, 0.1, lo_open=True)
        check_range("leg_thickness_m", self.leg_thickness_m, 0.0, 0.05, lo_open=True)
        check_range("leg_density_kg_m3", self.leg_density_kg_m3, 100.0, 20000.0)
        check_range("pin_carrier_mass_kg", self.pin_carrier_mass_kg, 0.0, 10.0, lo_open=True)
        check_range("cap_mass_kg", self.cap_mass_kg, 0.0, 100.0, lo_open=True)
        check_range("cap_chord_m", self.cap_chord_m, 0.0, 5.0, lo_open=True)


@dataclasses.dataclass(frozen=True)
class XFrameNumerics:
    """Numerical settings of the MuJoCo model (SI)."""

    timestep_s: float
    pin_timeconst_s: float
    pin_impedance: float
    hinge_damping_nms_rad: float
    slide_damping_ns_m: float
    hinge_armature_kgm2: float
    slide_armature_kg: float
    crosshead_kp_n_m: float
    crosshead_kv_ns_m: float

    def __post_init__(self):
        check_range("timestep_s", self.timestep_s, 0.0, 0.01, lo_open=True)
        check_range("pin_timeconst_s", self.pin_timeconst_s, 2.0 * self.timestep_s, 1.0)
        check_range("pin_impedance", self.pin_impedance, 0.5, 1.0, hi_open=True)
        check_range("hinge_damping_nms_rad", self.hinge_damping_nms_rad, 0.0, 1.0)
        check_range("slide_damping_ns_m", self.slide_damping_ns_m, 0.0, 100.0)
        check_range("hinge_armature_kgm2", self.hinge_armature_kgm2, 0.0, 1.0)
        check_range("slide_armature_kg", self.slide_armature_kg, 0.0, 10.0)
        check_range("crosshead_kp_n_m", self.crosshead_kp_n_m, 0.0, 1e7, lo_open=True)
        check_range("crosshead_kv_ns_m", self.crosshead_kv_ns_m, 0.0, 1e5)


@dataclasses.dataclass(frozen=True)
class XFramePam:
    """What the linkage needs to know about its PAMs (SI); the force model is pam.py's.

    Attributes:
      count: number of PAMs (one per tendon of the model).
      max_tension_n: upper ctrlrange bound of each PAM motor.
      active_length_m: rest active (braided) length L0.
      braid_angle_rad: rest braid angle from the PAM axis.
      braid_diameter_m: rest braid diameter.
      braid_frictionloss_n: dry (Coulomb) braid/bladder friction of each PAM, MuJoCo
        ``frictionloss`` on its tendon (N; 0: none).
    """

    count: int
    max_tension_n: float
    active_length_m: float
    braid_angle_rad: float
    braid_diameter_m: float
    braid_frictionloss_n: float = 0.0

    def __post_init__(self):
        if self.count != len(PAM_TENDONS):
            raise ParameterError(f"count={self.count!r}: the model has {len(PAM_TENDONS)} PAM tendons")
        check_range("max_tension_n", self.max_tension_n, 0.0, 1e5, lo_open=True)
        check_range("active_length_m", self.active_length_m, 0.0, 2.0, lo_open=True)
        check_range("braid_angle_rad", self.braid_angle_rad, 0.0, NEUTRAL_BRAID_ANGLE_RAD,
                    lo_open=True, hi_open=True)
        check_range("braid_diameter_m", self.braid_diameter_m, 0.0, 0.2, lo_open=True)
        check_range("braid_frictionloss_n", self.braid_frictionloss_n, 0.0, 1e3)

    @property
    def free_contraction(self) -> float:
        """Ideal free contraction 1 - cos(54.74 deg)/cos(theta0)."""
        return float(ideal_free_contraction(self.braid_angle_rad))


@dataclasses.dataclass(frozen=True)
class XFrameParams:
    """Everything :func:`build_spec` needs; cross-checks that the PAM fits the linkage."""

    geometry: XFrameGeometry
    structure: XFrameStructure
    numerics: XFrameNumerics
    pam: XFramePam

    def __post_init__(self):
        if self.end_fitting_length_m <= 0.0:
            raise ParameterError(
                f"pam active_length_m={self.pam.active_length_m:g} does not fit the pin-to-pin span "
                f"{self.geometry.actuator_length_start_m:g} m at the start")
        if self.required_contraction >= self.pam.free_contraction:
            raise ParameterError(
                f"the linkage needs PAM contraction {self.required_contraction:.3f} at 100 % extension, "
                f"beyond the ideal free contraction {self.pam.free_contraction:.3f} of its braid angle")

    @property
    def end_fitting_length_m(self) -> float:
        """Length of each PAM end fitting: (pin-to-pin span at start - active length) / 2."""
        return 0.5 * (self.geometry.actuator_length_start_m - self.pam.active_length_m)

    @property
    def required_contraction(self) -> float:
        """PAM contraction ratio at 100 % extension, stroke / rest active length."""
        return self.geometry.actuator_stroke_m / self.pam.active_length_m

    def pam_contraction(self, actuator_length_m):
        """PAM contraction ratio at a pin-to-pin span, (L_a0 - L_a) / L0 (shape of the input).

        The PAM is at its rest length at the start; end fittings are rigid.
        """
        return (self.geometry.actuator_length_start_m - np.asarray(actuator_length_m)) / self.pam.active_length_m


def _deg(name, value):
    check_range(name, value, -360.0, 360.0)
    return math.radians(value)


def params_from_mapping(doc: dict, context: str = "") -> XFrameParams:
    """Builds :class:`XFrameParams` from the tables of ``xframe.toml`` (inches, degrees)."""
    unknown = sorted(set(doc) - {"geometry", "structure", "numerics", "pam"})
    if unknown:
        raise ParameterError(f"unknown table [{unknown[0]}] in {context}")
    try:
        g, s, n, p = (dict(doc[k]) for k in ("geometry", "structure", "numerics", "pam"))
    except KeyError as exc:
        raise ParameterError(f"missing table [{exc.args[0]}] in {context}") from None
    geometry = build(XFrameGeometry, {
        "start_angle_rad": _deg("start_angle_deg", g.pop("start_angle_deg", 0.0)),
        "active_length_start_m": units.in_to_m(g.pop("active_length_start_in", 0.0)),
        "active_length_full_m": units.in_to_m(g.pop("active_length_full_in", 0.0)),
        **g}, f"{context} [geometry]")
    structure = build(XFrameStructure, {
        "leg_width_m": units.in_to_m(s.pop("leg_width_in", 0.0)),
        "leg_thickness_m": units.in_to_m(s.pop("leg_thickness_in", 0.0)),
        "cap_chord_m": units.in_to_m(s.pop("cap_chord_in", 0.0)),
        **s}, f"{context} [structure]")
    numerics = build(XFrameNumerics, n, f"{context} [numerics]")
    pg = dict(p.pop("geometry", {}))
    p.pop("grid", None)  # the table grid is pam.py's business
    angle = pg.get("braid_angle_deg", 0.0)
    if pg.get("braid_angle_from", "axis") == "radial":
        angle = 90.0 - angle
    pam = build(XFramePam, {
        "active_length_m": units.in_to_m(pg.get("active_length_in", 0.0)),
        "braid_angle_rad": _deg("braid_angle_deg", angle),
        "braid_diameter_m": units.in_to_m(pg.get("braid_diameter_in", 0.0)),
        **p}, f"{context} [pam]")
    return XFrameParams(geometry, structure, numerics, pam)


def load_params(path: Path | str | None = None) -> XFrameParams:
    """Reads ``pammorph_mj/data/xframe.toml`` (or ``path``)."""
    path = Path(path) if path is not None else resources.package_data("xframe.toml")
    return params_from_mapping(load_toml(path), str(path))


# --------------------------------------------------------------------------------------------
# The PAM's table (xframe.toml [pam.geometry], [pam.grid])
# --------------------------------------------------------------------------------------------

def pam_geometry(xframe_path: Path | str | None = None) -> pam_mod.McKibbenGeometry:
    """The x-frame PAM's geometry (``xframe.toml [pam.geometry]``)."""
    path = Path(xframe_path) if xframe_path is not None else resources.package_data("xframe.toml")
    return pam_mod.geometry_from_mapping(load_toml(path)["pam"]["geometry"], f"{path} [pam.geometry]")


def pam_table(xframe_path: Path | str | None = None) -> pam_mod.PamTable:
    """The x-frame PAM's force/volume table (``xframe.toml [pam.geometry]``, ``[pam.grid]``)."""
    path = Path(xframe_path) if xframe_path is not None else resources.package_data("xframe.toml")
    doc = load_toml(path)["pam"]
    geom = pam_mod.geometry_from_mapping(doc["geometry"], f"{path} [pam.geometry]")
    grid = build(pam_mod.TableGrid, doc["grid"], f"{path} [pam.grid]")
    return pam_mod.PamTable.from_model(geom, grid.p_pa(), grid.eps())


# --------------------------------------------------------------------------------------------
# MJCF through MjSpec
# --------------------------------------------------------------------------------------------

def _quat_z(angle_rad: float) -> list[float]:
    return [math.cos(0.5 * angle_rad), 0.0, 0.0, math.sin(0.5 * angle_rad)]


# [numerics] keys that only the x-frame's own bench model uses (the cell takes its own step and
# has no crosshead servo)
STANDALONE_NUMERICS = ("timestep_s", "crosshead_kp_n_m", "crosshead_kv_ns_m")


def build_spec(params: XFrameParams, scene: Path | str | None = None) -> mujoco.MjSpec:
    """Loads ``mjcf/xframe/parts/scene.xml`` and sets every dimension and setting from ``params``.

    The linkage is built at its start angle, so the ``home`` keyframe (all joints at zero) is
    the 18 deg start of the thesis.
    """
    path = Path(scene) if scene is not None else resources.data_path("mjcf", "xframe", "parts", "scene.xml")
    spec = mujoco.MjSpec.from_file(str(path))
    g, s, n = params.geometry, params.structure, params.numerics
    if scene is None:   # the x-frame on its own bench: its step and crosshead servo are the model's
        for key in STANDALONE_NUMERICS:
            overrides.mark("xframe", f"numerics.{key}", used=True)
    half = 0.5 * g.leg_length_m
    lap = g.attach_distance_m
    th0 = g.start_angle_rad
    c0, s0 = half * math.cos(th0), half * math.sin(th0)

    spec.option.timestep = n.timestep_s
    spec.option.integrator = mujoco.mjtIntegrator.mjINT_DISCRETE

    spec.body("root_carrier_left").pos = [-c0, 0.0, 0.0]
    spec.body("root_carrier_right").pos = [c0, 0.0, 0.0]
    spec.body("centre_carrier").pos = [0.0, s0, 0.0]
    spec.body("cap").pos = [0.0, g.active_length_start_m, 0.0]
    spec.body("cap_carrier_left").pos = [-c0, 0.0, 0.0]
    spec.body("cap_carrier_right").pos = [c0, 0.0, 0.0]
    spec.body("leg_a").quat = _quat_z(th0)
    spec.body("leg_b").quat = _quat_z(math.pi - th0)
    for leg, z_sign in (("leg_a", 1.0), ("leg_b", -1.0)):
        bar = spec.geom(f"{leg}_bar")
        bar.size = [half, 0.5 * s.leg_width_m, 0.5 * s.leg_thickness_m]
        bar.pos = [0.0, 0.0, z_sign * 0.55 * s.leg_thickness_m]  # legs stacked, not touching
        bar.density = s.leg_density_kg_m3
        spec.site(f"{leg}_inboard_end").pos = [-half, 0.0, 0.0]
        spec.site(f"{leg}_outboard_end").pos = [half, 0.0, 0.0]
        spec.site(f"{leg}_pam_inboard").pos = [-lap, 0.0, 0.0]
        spec.site(f"{leg}_pam_outboard").pos = [lap, 0.0, 0.0]
    for name in ("root_carrier_left_block", "root_carrier_right_block", "centre_carrier_block",
                 "cap_carrier_left_block", "cap_carrier_right_block"):
        spec.geom(name).mass = s.pin_carrier_mass_kg
    cap = spec.geom("cap_plate")
    cap.mass = s.cap_mass_kg
    cap.size = [0.5 * s.cap_chord_m, cap.size[1], cap.size[2]]
    rail = spec.geom("root_rail")
    rail.size = [0.5 * s.cap_chord_m, rail.size[1], rail.size[2]]

    for name in HINGES:
        spec.joint(name).damping = [n.hinge_damping_nms_rad, 0.0, 0.0]
        spec.joint(name).armature = n.hinge_armature_kgm2
    for name in SLIDES:
        spec.joint(name).damping = [n.slide_damping_ns_m, 0.0, 0.0]
        spec.joint(name).armature = n.slide_armature_kg
    for name, _, _ in PINS:
        eq = spec.equality(name)
        eq.solref = [n.pin_timeconst_s, 1.0]
        eq.solimp = [n.pin_impedance, n.pin_impedance, 0.001, 0.5, 2.0]
    for name in PAM_MOTORS:
        spec.actuator(name).ctrlrange = [0.0, params.pam.max_tension_n]
    for name in PAM_TENDONS:
        # braid friction as a dry-friction constraint of the solver, as stiff as the pins
        # (a softer one creeps under a held load below the friction force)
        ten = spec.tendon(name)
        ten.frictionloss = params.pam.braid_frictionloss_n
        ten.solref_friction = [n.pin_timeconst_s, 1.0]
        ten.solimp_friction = [n.pin_impedance, n.pin_impedance, 0.001, 0.5, 2.0]
    head = spec.actuator(CROSSHEAD)
    head.set_to_position(kp=n.crosshead_kp_n_m, kv=n.crosshead_kv_ns_m)
    head.ctrlrange = [-g.travel_m, 2.0 * g.travel_m]  # room for the servo offset F/kp
    return spec


def build_model(params: XFrameParams) -> mujoco.MjModel:
    """Compiles :func:`build_spec`."""
    return build_spec(params).compile()


class XFrame:
    """A compiled x-frame with named accessors; SI throughout.

    Attributes:
      params: the parameters it was built from.
      model, data: MuJoCo model and data, reset to the ``home`` keyframe.
    """

    def __init__(self, params: XFrameParams, model: mujoco.MjModel | None = None):
        self.params = params
        self.model = model if model is not None else build_model(params)
        self.data = mujoco.MjData(self.model)
        m = self.model
        self._site = {name: mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_SITE, name)
                      for name in (s for _, a, b in PINS for s in (a, b))}
        self._tendon = np.array([mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_TENDON, t) for t in PAM_TENDONS])
        self._motor = np.array([mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_ACTUATOR, a) for a in PAM_MOTORS])
        self._head = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_ACTUATOR, CROSSHEAD)
        self._eq = np.array([mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_EQUALITY, e) for e, _, _ in PINS])
        cap_joint = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, "cap_slide")
        self.cap_dof = int(m.jnt_dofadr[cap_joint])
        self.cap_qpos = int(m.jnt_qposadr[cap_joint])
        self.reset()

    @classmethod
    def from_data_file(cls, path: Path | str | None = None) -> "XFrame":
        return cls(load_params(path))

    def reset(self) -> None:
        """Resets to the ``home`` keyframe and runs forward kinematics."""
        key = mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_KEY, "home")
        mujoco.mj_resetDataKeyframe(self.model, self.data, key)
        mujoco.mj_forward(self.model, self.data)

    # state -------------------------------------------------------------------------------------
    def site(self, name: str) -> np.ndarray:
        return self.data.site_xpos[self._site[name]]

    def leg_angles_rad(self) -> np.ndarray:
        """Angles of leg A and leg B from the chordwise axis, from their end sites, shape (2,)."""
        a = self.site("leg_a_outboard_end") - self.site("leg_a_inboard_end")
        b = self.site("leg_b_outboard_end") - self.site("leg_b_inboard_end")
        return np.array([math.atan2(a[1], a[0]), math.atan2(b[1], -b[0])])

    def active_length_m(self) -> float:
        """L_y: mean spanwise distance from the root pins to the cap pins."""
        root = 0.5 * (self.site("root_pin_left")[1] + self.site("root_pin_right")[1])
        cap = 0.5 * (self.site("cap_pin_left")[1] + self.site("cap_pin_right")[1])
        return float(cap - root)

    def displacement_m(self) -> float:
        """Cap displacement from the start (the cap slide's joint position)."""
        return float(self.data.qpos[self.cap_qpos])

    def pam_lengths_m(self) -> np.ndarray:
        """L_a of each PAM tendon (inboard, outboard), shape (2,)."""
        return self.data.ten_length[self._tendon].copy()

    def set_pam_tension(self, tension_n) -> None:
        """Sets each PAM motor's pull (N, >= 0); a scalar sets both."""
        t = np.broadcast_to(np.asarray(tension_n, dtype=float), (len(PAM_MOTORS),))
        if np.any(t < 0.0):
            raise ParameterError(f"tension_n={tension_n!r}: a PAM only pulls (>= 0)")
        self.data.ctrl[self._motor] = t

    def pam_tension_n(self) -> np.ndarray:
        """Pull each PAM motor applies, shape (2,)."""
        return self.data.actuator_force[self._motor].copy()

    def set_crosshead(self, displacement_m: float) -> None:
        self.data.ctrl[self._head] = displacement_m

    def output_force_n(self) -> float:
        """F_y: spanwise force of the linkage on the cap, = minus the crosshead force at rest."""
        return float(-self.data.actuator_force[self._head])

    def pin_gaps_m(self) -> np.ndarray:
        """Distance between the two sites of each connect constraint, shape (4,)."""
        return np.array([np.linalg.norm(self.site(a) - self.site(b)) for _, a, b in PINS])

    def symmetry_error_m(self) -> float:
        """Largest departure from mirror symmetry about the centreline x = 0.

        The chordwise sums of mirrored pins, and L/2 times the difference of the leg angles.
        """
        pairs = (("root_pin_left", "root_pin_right"), ("cap_pin_left", "cap_pin_right"),
                 ("leg_a_inboard_end", "leg_b_inboard_end"), ("leg_b_outboard_end", "leg_a_outboard_end"))
        err = [abs(self.site(a)[0] + self.site(b)[0]) for a, b in pairs]
        th = self.leg_angles_rad()
        err.append(0.5 * self.params.geometry.leg_length_m * abs(th[0] - th[1]))
        return float(max(err))

    def warnings(self) -> dict[str, int]:
        """MuJoCo warnings raised so far, by name (empty if none)."""
        out = {}
        for i, w in enumerate(self.data.warning):
            if w.number:
                out[mujoco.mjtWarning(i).name] = int(w.number)
        return out

    def step(self, n: int = 1) -> None:
        mujoco.mj_step(self.model, self.data, nstep=n)
        if not np.all(np.isfinite(self.data.qpos)):
            raise SimulationDiverged("x-frame state not finite", float(self.data.time),
                                     {"qpos": self.data.qpos.tolist()})


# --------------------------------------------------------------------------------------------
# Virtual work from the Jacobians
# --------------------------------------------------------------------------------------------

def motion_direction(xf: XFrame) -> np.ndarray:
    """Unit velocity (nv,) of the linkage's single mobility, oriented to extend the cap.

    The null space of the in-plane rows of the pin constraints' Jacobian (world x and y of each
    connect), from an SVD: the right-singular vector of the smallest singular value.
    """
    m, d = xf.model, xf.data
    mujoco.mj_forward(m, d)
    rows = []
    for name, a, b in PINS:
        jpa, jpb = np.zeros((3, m.nv)), np.zeros((3, m.nv))
        mujoco.mj_jacSite(m, d, jpa, None, xf._site[a])
        mujoco.mj_jacSite(m, d, jpb, None, xf._site[b])
        rows.append((jpa - jpb)[:2])
    jac = np.vstack(rows)
    _, sv, vt = np.linalg.svd(jac)
    v = vt[-1]
    if sv[-2] < 1e-6 * sv[0]:
        raise SimulationDiverged("x-frame has more than one mobility", float(d.time), {"sv": sv.tolist()})
    return v if v[xf.cap_dof] >= 0.0 else -v


def tendon_jacobian(xf: XFrame) -> np.ndarray:
    """dL_a/dq of the PAM tendons, shape (2, nv), from the sparse ``data.ten_J``."""
    m, d = xf.model, xf.data
    mujoco.mj_forward(m, d)
    dense = np.zeros((len(xf._tendon), m.nv))
    for row, t in enumerate(xf._tendon):  # ten_J is sparse (row pointers live in mjModel)
        adr, nnz = m.ten_J_rowadr[t], m.ten_J_rownnz[t]
        dense[row, m.ten_J_colind[adr:adr + nnz]] = d.ten_J[adr:adr + nnz]
    return dense


def virtual_work_force_ratio(xf: XFrame) -> float:
    """F_y / F_x by virtual work: F_y dL_y = -sum_i T_i dL_a,i with equal T_i = F_x / n.

    Uses the tendon Jacobian along :func:`motion_direction`; dL_y is the cap slide's velocity.
    """
    v = motion_direction(xf)
    d_la = tendon_jacobian(xf) @ v
    return float(-np.mean(d_la) / v[xf.cap_dof])
