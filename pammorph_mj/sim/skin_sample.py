"""The skin sample stepped in MuJoCo: out-of-plane settling under pressure and in-plane stretch."""

from __future__ import annotations
import dataclasses
import math
import mujoco
import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spl
from pammorph_mj.core.errors import ParameterError
from pammorph_mj.physics.skin import budget
from pammorph_mj.physics.skin.materials import Skin
from pammorph_mj.physics import plate as skin_plate
from pammorph_mj.models import skin_operator
from pammorph_mj.sim import loop
from pammorph_mj.models.skin_sample import ModelData, OutOfPlaneOperators, SkinLayout, _joint_mass_matrix, _lowest_omega, out_of_plane_joint_masses, build_spec, layout, load_model_data, measures, out_of_plane_operators, tendon_spring, total_tension_n_per_m


def sample_spec(lay: SkinLayout, data: ModelData | None = None):
    """The out-of-plane skin sample's MjSpec with its stable step and damping, compiled by nobody:
    (spec, unknown joint names, operators, lowest and highest circular frequency, the unknowns'
    inertia with the armature). See :meth:`SkinSim.create`."""
    data = data or load_model_data()
    dyn = data.dynamic
    spec = build_spec(lay, "out_of_plane", data)
    ops = out_of_plane_operators(lay, data.fixture.stringer_ends)
    names = [f"v_{v % lay.nx}_{v // lay.nx}_z" for v in ops.free_vertices]
    names += [f"rib_{k}_z" for k in ops.interior_ribs] + [f"rib_{k}_rx" for k in ops.interior_ribs]
    k = (ops.k_passive + ops.k_chain).tocsc()
    mass = out_of_plane_joint_masses(lay, ops, data)   # the bodies build_spec made: no compile
    gersh = abs(k).sum(axis=1).A1
    arm = np.zeros(len(names))
    if dyn.relaxation_frequency_ratio > 0:
        cap = (dyn.relaxation_frequency_ratio * _lowest_omega(k, sp.diags(mass))) ** 2
        arm = np.maximum(0.0, gersh / cap - mass)
    omega_lowest = _lowest_omega(k, sp.diags(mass + arm))
    damping = 2.0 * dyn.damping_ratio_lowest_mode * omega_lowest * (mass + arm)
    for name, a, c in zip(names, arm, damping):
        j = spec.joint(name)
        j.armature = float(a)
        j.damping = [float(c), 0.0, 0.0]
    add_sample_skin_forces(spec, lay, ops, names)
    m_sp = sp.diags(mass + arm).tocsc()
    omega_lowest = _lowest_omega(k, m_sp)
    lam_max = spl.eigsh(k, k=1, M=m_sp, which="LA", return_eigenvectors=False, tol=1e-6,
                        v0=np.ones(k.shape[0]))  # fixed start: deterministic reruns
    omega_max = math.sqrt(float(lam_max[0]))
    spec.option.timestep = dyn.courant * 2.0 / omega_max
    return spec, names, ops, omega_lowest, omega_max, mass + arm


@dataclasses.dataclass
class SkinSim:
    """The out-of-plane skin model in MuJoCo with our plate, stringer and pressure forces.

    The forces are the native ``pammorph.skin`` passive plugin
    (:mod:`pammorph_mj.models.skin_operator`): -K u (FMC bending, relative membrane, stringers;
    the rib chain's string stiffness comes from MuJoCo's tendons) and the follower pressure on
    the current (deformed) triangles, both inside ``mj_step``: no Python runs per physics step.
    The pressure is the plugin's input (``plugin_state``), set by :attr:`pressure_pa`.
    :meth:`reference_forces` is the numpy reference of the same generalised forces.
    """

    lay: SkinLayout
    model: mujoco.MjModel
    data: mujoco.MjData
    ops: OutOfPlaneOperators
    q_index: np.ndarray
    dof_index: np.ndarray
    triangles: np.ndarray
    omega_lowest: float
    omega_max: float
    forces: skin_operator.SkinForces = None
    spec: mujoco.MjSpec | None = None   # the spec the model was compiled from (its timestep included)

    @property
    def pressure_pa(self) -> float:
        """The (uniform) pressure on the FMC [Pa]: the mean of the plugin's per-triangle input."""
        return float(np.mean(self.forces.pressure(self.data)))

    @pressure_pa.setter
    def pressure_pa(self, value) -> None:
        self.forces.set_pressure(self.data, value)

    @classmethod
    def create(cls, lay: SkinLayout, data: ModelData | None = None) -> "SkinSim":
        """Compile the out-of-plane model with a stable step and critical damping of its lowest mode.

        The plate, stringer and tendon forces are explicit (Euler integrates only the joint
        damping implicitly), so the step must satisfy dt < 2 / omega_max of the generalised
        eigenproblem K u = omega^2 M u with K the assembled stiffness (ours plus the tendons')
        and M MuJoCo's own joint-space inertia (``mj_fullM``, armature included). Both extremes
        are computed from those matrices (``eigsh``), not estimated.

        Dynamic relaxation (``relaxation_frequency_ratio`` > 0): armature is added to the dofs
        whose Gershgorin frequency exceeds ratio x the lowest mode. It is set in the MjSpec and
        the model recompiled: the FMC vertex bodies are "simple" bodies whose inertia MuJoCo
        computes once at compile time, so changing ``model.dof_armature`` afterwards is silently
        ignored for them (the cause of the earlier NaN runs: the step was sized for an armature
        the vertices never had).
        """
        data = data or load_model_data()
        spec, names, ops, omega_lowest, omega_max, mass = sample_spec(lay, data)
        model = spec.compile()
        m_full = _joint_mass_matrix(model, names)
        if not (np.allclose(np.diag(m_full), mass, rtol=1e-9) and not np.any(m_full - np.diag(np.diag(m_full)))):
            raise ParameterError("MuJoCo's inertia of the skin's unknowns is not the one the step was sized for")
        model_data = mujoco.MjData(model)
        jids = np.array([model.joint(n).id for n in names])
        q_index, dof_index = model.jnt_qposadr[jids], model.jnt_dofadr[jids]
        return cls(lay, model, model_data, ops, q_index, dof_index, skin_plate.grid_triangles(lay.nx, lay.ny),
                   omega_lowest, omega_max, skin_operator.SkinForces(model), spec)

    def vertex_positions(self) -> np.ndarray:
        return np.array(self.data.flexvert_xpos)

    # the skin sample as a plant of the one loop (pammorph_mj.sim.loop): the run's input signal
    # is the pressure on the FMC (the plugin's per-triangle input), no actuator
    valve_actuators = ()
    view_fields = ("qpos", "qvel", "flexvert_xpos", "plugin_state")

    @property
    def default_control_dt_s(self) -> float:
        return float(self.model.opt.timestep)

    @property
    def channels(self) -> dict:
        lay, nv = self.lay, int(self.model.nflexvert)
        rib_q = {k: int(self.model.joint(f"rib_{k}_z").qposadr[0]) for k in self.ops.interior_ribs}

        def both(v):
            w = -np.asarray(v.flexvert_xpos).reshape(*np.shape(v.flexvert_xpos)[:-1], nv, 3)[..., 2]
            ribs = np.zeros((*w.shape[:-1], lay.n_ribs))
            for k, q in rib_q.items():
                ribs[..., k] = -v.qpos[..., q]
            flat_w, flat_r = w.reshape(-1, nv), ribs.reshape(-1, lay.n_ribs)
            out = np.array([measures(lay, a, b) for a, b in zip(flat_w, flat_r)]).reshape(*w.shape[:-1], 2)
            return out
        return {"pressure_pa": lambda v: np.mean(v.plugin_state[..., self.forces.slice], axis=-1),
                "rib_deflection_m": lambda v: both(v)[..., 0],
                "fmc_rel_deflection_m": lambda v: both(v)[..., 1]}

    def apply_input(self, view, values) -> None:
        """The run's signal is a uniform pressure (Pa): one value per simulation."""
        v = np.asarray(values, dtype=float)
        if isinstance(view, mujoco.MjData):
            self.forces.set_pressure(view, float(v[0]))
        else:   # a batch view: (nsim, ntriangle) inputs
            view.plugin_state[:, self.forces.slice] = v[:, None]

    def measurement(self, view):
        return view.qpos[..., 0]

    def check(self, view):
        return None

    def failure_state(self, view) -> dict:
        return {"pressure_pa": float(np.mean(view.plugin_state[self.forces.slice]))}

    def step(self, nstep: int = 1):
        """``nstep`` physics steps (the plugin applies the skin forces inside each)."""
        mujoco.mj_step(self.model, self.data, nstep)

    def reference_forces(self) -> np.ndarray:
        """The numpy reference of the plugin's generalised force ``[nv]`` at the current state
        (after ``mj_forward``): -K u on the skin's joints plus the follower pressure
        (``physics.plate.pressure_vertex_forces``) mapped through each vertex body's Jacobian."""
        m, d = self.model, self.data
        out = np.zeros(m.nv)
        out[self.dof_index] -= self.ops.k_passive @ d.qpos[self.q_index]
        pos = np.array(d.flexvert_xpos)
        out += vertex_generalized_forces(m, d, skin_plate.pressure_vertex_forces(
            pos, self.triangles, self.forces.pressure(d)), pos)
        return out

    def deflections(self):
        """(downward grid deflection [nx ny], rib deflection [n_ribs]) [m] from the state."""
        w = -np.array(self.data.flexvert_xpos[:, 2])
        ribs = np.zeros(self.lay.n_ribs)
        for k in self.ops.interior_ribs:
            ribs[k] = -self.data.qpos[self.model.joint(f"rib_{k}_z").qposadr[0]]
        return w, ribs

    def settle(self, pressure_pa: float, data: ModelData | None = None, record_every: int = 0):
        """Ramp the pressure from 0 (smoothstep) and hold until rest; returns the time series.

        Returns:
          dict of arrays: time_s, pressure_pa, rib_deflection_m, fmc_rel_deflection_m, and
          ``frames`` (list of (time, vertex positions)) every ``record_every`` steps.
        """
        dyn = (data or load_model_data()).dynamic
        period = 2.0 * math.pi / self.omega_lowest
        dt = float(self.model.opt.timestep)
        t_ramp, t_end = dyn.ramp_periods * period, (dyn.ramp_periods + dyn.settle_periods) * period
        n = int(math.ceil(t_end / dt))
        every = record_every or max(1, n // 200)
        n = -(-n // every) * every          # whole recording intervals: the last row is the end
        # the pressure input is updated once per control period (the ramp has >= 100 updates);
        # MuJoCo runs the steps between with no Python
        chunk = max(1, min(every, int(t_ramp / dt / 100)))
        frames = []

        def frame(d):
            if record_every and int(round(d.time / dt)) % every == 0:
                frames.append((d.time, np.array(d.flexvert_xpos), np.array(d.xpos)))

        def ramp(t):
            x = min(t / t_ramp, 1.0)
            return pressure_pa * x * x * (3.0 - 2.0 * x)
        h = loop.run(self, self.data, n * dt, ramp, control_dt_s=chunk * dt, record_every=every, on_control=frame)
        if record_every:
            frame_end = (self.data.time, self.vertex_positions(), np.array(self.data.xpos))
            frames.append(frame_end)
        out = {k: h[k] for k in ("time_s", "pressure_pa", "rib_deflection_m", "fmc_rel_deflection_m")}
        res = {k: np.array(v) for k, v in out.items()}
        res["frames"] = frames
        res["steps"] = n
        return res


def add_sample_skin_forces(spec: mujoco.MjSpec, lay: SkinLayout, ops: OutOfPlaneOperators, joint_names) -> None:
    """The sample's ``pammorph.skin`` instance: its operator terms at the set strain (the grips
    give the pitch), the FMC tension law, the follower pressure on flex ``fmc``."""
    ntri = 2 * (lay.nx - 1) * (lay.ny - 1)
    skin_operator.add_skin_forces(
        spec, terms=skin_operator.operator_terms(lay), joints=joint_names, pitch_ref_m=lay.pitch,
        pitch_rest_m=lay.skin.rest_pitch_m, n_cells=lay.n_ribs - 1, pitch_bodies=("rib_0", f"rib_{lay.n_ribs - 1}"),
        tension=skin_operator.tension_law(lay.skin), flex="fmc", ntriangle=ntri)


def vertex_generalized_forces(model, data, forces, vert_xpos) -> np.ndarray:
    """Generalised force ``[nv]`` of point forces ``[nvert, 3]`` on the flex vertices (J^T f per
    vertex body, ``mj_applyFT``): the reference of the plugin's spatial-force accumulation."""
    out = np.zeros(model.nv)
    zero = np.zeros(3)
    for v, b in enumerate(model.flex_vertbodyid):
        if b == 0 or not np.any(forces[v]):
            continue
        mujoco.mj_applyFT(model, data, np.asarray(forces[v], float), zero, np.asarray(vert_xpos[v], float), int(b), out)
    return out


#: grip target updates per period of the chain's lowest mode (the in-plane run's control period)
GRIP_UPDATES_PER_PERIOD = 50


class _GripPlant:
    """The skin sample on its tensile grip as a plant of the one loop: the run's input signal is
    the grip servo's target (m)."""

    view_fields = ("qpos",)

    def __init__(self, model, grip_qpos: int, grip_actuator: int):
        self.model, self._q = model, int(grip_qpos)
        self.valve_actuators = (int(grip_actuator),)
        self.default_control_dt_s = float(model.opt.timestep)
        self.channels = {"grip_m": lambda v: v.qpos[..., self._q]}

    def measurement(self, view):
        return view.qpos[..., self._q]

    def check(self, view):
        return None

    def failure_state(self, view) -> dict:
        return {"grip_m": float(view.qpos[self._q])}


def simulate_in_plane(skin: Skin, n_samples: int = 21, data: ModelData | None = None):
    """Stretch the rib chain quasi-statically in MuJoCo from 0 to ``strain_max``; the grip force.

    The last rib's servo moves to each of ``n_samples`` hold points in one period of the chain's
    lowest axial mode and holds for ``hold_periods`` periods before the sample. Returns (strain [n], force per width [n] N/m) sampled evenly.
    """
    data = data or load_model_data()
    lay = layout(skin, 0.0, dataclasses.replace(data.mesh, rows_between_ribs=1))
    model = build_spec(lay, "in_plane", data).compile()
    d = mujoco.MjData(model)
    k_total = budget.force_per_width(skin, [0.0]).stiffness_n_per_m["total"]
    kt, _ = tendon_spring(total_tension_n_per_m(skin, 0.0), k_total, skin.width_m, skin.rest_pitch_m)
    mass = float(model.body_mass[model.body("rib_1").id])
    n_cells = lay.n_ribs - 1
    omega1 = 2.0 * math.sqrt(kt / mass) * math.sin(math.pi / (4 * n_cells + 2))  # fixed-free chain
    omega_max = 2.0 * math.sqrt((kt + data.in_plane.actuator_kp_over_chain * kt / n_cells) / mass)
    model.opt.timestep = 0.5 * 2.0 / omega_max
    period = 2 * math.pi / omega1
    grip = model.joint(f"rib_{n_cells}_y")
    plant = _GripPlant(model, grip.qposadr[0], model.actuator("grip").id)
    length0 = skin.active_length_m
    strains, forces = [], []
    targets = np.linspace(0.0, data.in_plane.strain_max, n_samples)
    dt = float(model.opt.timestep)
    # the grip target is updated GRIP_UPDATES_PER_PERIOD times per period (the one loop's control
    # period); MuJoCo runs the steps between with no Python
    sub = max(1, int(round(period / dt / GRIP_UPDATES_PER_PERIOD)))
    n = -(-int(math.ceil(data.in_plane.hold_periods * period / dt)) // sub) * sub
    prev = 0.0
    for target in targets:
        # move to the next hold point in one period (smoothstep), then settle
        def ramp(t, a=prev, b=target):
            x = min(t / period, 1.0)
            return length0 * (a + (b - a) * x * x * (3 - 2 * x))
        loop.run(plant, d, n * dt, ramp, control_dt_s=sub * dt, record_every=n)
        prev = target
        strains.append(d.qpos[grip.qposadr[0]] / length0)
        forces.append(d.actuator_force[plant.valve_actuators[0]] / skin.width_m)
    return np.array(strains), np.array(forces)
