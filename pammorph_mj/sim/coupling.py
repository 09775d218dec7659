"""The SPTA as one multiphysics simulation: MuJoCo mechanics + valve/tube/PAM-chamber pneumatics.

Thesis §2.3 (Eq. 3 and Eq. 4) and §2.4 (Fig. 34). :class:`SptaSimulation` owns everything that
has state: the MuJoCo model and data, the :class:`~pammorph_mj.physics.pneumatics.PneumaticLine` (one
line, port 2 of the valve feeding the PAM through a short tube) and, for a closed loop, the
:class:`~pammorph_mj.control.DisplacementController`. ``reset()`` puts all of it back to the
initial state, so a re-run is bit-identical.

One physics step of length dt, state at t_n (explicit, first order in time):

1. MuJoCo computes positions and velocities and calls ``mjcb_control``;
2. the callback reads the PAM tendon's length and velocity (contraction eps and deps/dt), looks
   up F(P_n, eps), V(P_n, eps) and dV/deps in the PAM table, writes F as the PAM pull and the
   spring tension F_s(x) as the spring pull (both ``ctrl``), then advances the valve, tube and
   chamber from P_n to P_{n+1} with V + V_tube and dV/dt = dV/deps deps/dt (Eq. 4);
3. MuJoCo integrates Eq. 3 with those forces (Euler integrator, the model's choice).

The valve signal is held over a control period of a whole number of physics steps
(:func:`pammorph_mj.control.control_substeps`): an open-loop signal function is sampled, or the
controller stepped, at the start of each period on the plate displacement.

The callback is global to MuJoCo: :meth:`SptaSimulation.installed` installs it and restores
the previous one afterwards; :meth:`SptaSimulation.run` uses it. Calls of ``mj_forward`` outside
a run (with the callback installed) apply the forces of the current state but do not advance
the pneumatics.

Displacement is the plate position relative to the home state (static equilibrium at
atmospheric PAM pressure), positive up = PAM contraction, as an LVDT zeroed at rest reads it.
"""

from __future__ import annotations

import contextlib
import dataclasses
import math
from typing import Callable

import mujoco
import numpy as np

from pammorph_mj import control as ctl
from pammorph_mj.physics import pneumatics as pn
from pammorph_mj.models import spta as spta_mod
from pammorph_mj.models.spta import SptaPneumatics, load_spta_pneumatics
from pammorph_mj.core.errors import ParameterError, RunInterrupted, SimulationDiverged, interrupted
from pammorph_mj.core.units import psig_to_pa
from pammorph_mj.core.validation import check_range


@contextlib.contextmanager
def control_callback(callback, owner=None):
    """Installs ``callback`` as MuJoCo's global ``mjcb_control`` for a ``with`` block and puts
    back whatever was installed before, also when the block raises. Yields ``owner``."""
    previous = mujoco.get_mjcb_control()
    mujoco.set_mjcb_control(callback)
    try:
        yield owner
    finally:
        mujoco.set_mjcb_control(previous)




# --------------------------------------------------------------------------------------------
# Result of a run
# --------------------------------------------------------------------------------------------

@dataclasses.dataclass
class SptaHistory:
    """Time series of one run, sampled every ``record_every`` physics steps (t = 0 included).

    Attributes (all 1-D arrays of one length):
      time_s, voltage_v (commanded valve signal), p_pa (PAM absolute pressure),
      x_m (plate position, 0 at the PAM rest length), displacement_m (x - x_home),
      eps (PAM contraction), pam_force_n, spring_force_n, volume_m3 (PAM gas volume without
      the tube), mdot_valve_kg_s (net flow at the valve, + into the PAM),
      mdot_pam_kg_s (net flow reaching the PAM after the tube delay), reference_m (closed loop
      reference displacement, nan in open loop).
    """

    time_s: np.ndarray
    voltage_v: np.ndarray
    p_pa: np.ndarray
    x_m: np.ndarray
    displacement_m: np.ndarray
    eps: np.ndarray
    pam_force_n: np.ndarray
    spring_force_n: np.ndarray
    volume_m3: np.ndarray
    mdot_valve_kg_s: np.ndarray
    mdot_pam_kg_s: np.ndarray
    reference_m: np.ndarray

    def last(self, duration_s: float) -> np.ndarray:
        """Boolean mask of the samples in the final ``duration_s``."""
        return self.time_s >= self.time_s[-1] - duration_s - 1e-12

    def tail(self, start_s: float) -> "SptaHistory":
        sel = self.time_s >= start_s - 1e-12
        return SptaHistory(**{f.name: getattr(self, f.name)[sel] for f in dataclasses.fields(self)})


_FIELDS = [f.name for f in dataclasses.fields(SptaHistory)]


# --------------------------------------------------------------------------------------------
# The coupled simulation
# --------------------------------------------------------------------------------------------

class SptaSimulation:
    """SPTA mechanics (MuJoCo) coupled to one pneumatic line, with an optional controller.

    Args:
      supply_pa: regulator pressure, absolute (``psig_to_pa(90)`` for the thesis's 90 psig).
      spta: a compiled :class:`~pammorph_mj.models.spta.Spta` (default from the package data).
      pneumatic_params: shared valve/orifice/chamber parameters (default ``pn.load_params()``).
      plumbing: tube and timing choices (default ``spta_pneumatics.toml``).
      tube: overrides ``plumbing.tube()``.
      physics_dt_s: overrides the model timestep (and ``plumbing.physics_dt_s``).
      supply: a full :class:`pn.Supply` (e.g. a plenum), overrides ``supply_pa``.
    """

    def __init__(self, supply_pa: float = psig_to_pa(90.0), *, spta: spta_mod.Spta | None = None,
                 pneumatic_params: pn.PneumaticParams | None = None,
                 plumbing: SptaPneumatics | None = None, tube: pn.Tube | None = None,
                 physics_dt_s: float | None = None, supply: pn.Supply | None = None):
        self.plumbing = plumbing if plumbing is not None else load_spta_pneumatics()
        self.spta = spta if spta is not None else spta_mod.Spta()
        self.model = self.spta.model
        dt = physics_dt_s if physics_dt_s is not None else self.plumbing.physics_dt_s
        if dt is not None and float(dt) != float(self.model.opt.timestep):
            check_range("physics_dt_s", dt, 1e-7, 1e-3)
            # a model of our own: never change the timestep of a caller's Spta
            self.spta = spta_mod.Spta(self.spta.params)
            self.model = self.spta.model
            self.model.opt.timestep = float(dt)
        self.dt = float(self.model.opt.timestep)
        self.pneumatic_params = pneumatic_params if pneumatic_params is not None else pn.load_params()
        self.tube = tube if tube is not None else self.plumbing.tube()
        self.supply = supply if supply is not None else pn.Supply(float(supply_pa))
        self.line = pn.PneumaticLine(self.pneumatic_params, self.tube, self.supply, self.dt, n=1, port=2)
        self.data = self.spta.make_data("home")
        self.x_home_m = self.spta.plate_position(self.data)
        self.p_atm_pa = self.pneumatic_params.air.p_atm_pa
        self._armed = False
        self._lock_qpos = None
        self.voltage_v = self.pneumatic_params.valve.neutral_v
        self.last = {}
        self.reset()

    # state ---------------------------------------------------------------------------------
    def reset(self, p0_pa: float | None = None, static: bool = True):
        """Back to t = 0: plate at the static equilibrium of ``p0_pa`` (default atmospheric),
        PAM at that pressure, empty tube delay lines, valve at neutral."""
        p0 = self.p_atm_pa if p0_pa is None else float(p0_pa)
        mujoco.mj_resetDataKeyframe(self.model, self.data, self.spta.home_key_id)
        if static:
            self.spta.set_static_state(self.data, p0)
        else:
            mujoco.mj_forward(self.model, self.data)
        eps = self.spta.pam_contraction(self.data)
        vol0 = float(self.spta.params.pam.table.volume(p0, eps))
        self.line.reset(p0, vol0)
        self.voltage_v = self.pneumatic_params.valve.neutral_v
        self._lock_qpos = None
        self.last = {"force_n": float(self.data.ctrl[self.spta.pam_actuator_id]),
                     "spring_n": float(self.data.ctrl[self.spta.spring_actuator_id]),
                     "volume_m3": vol0, "mdot_valve": 0.0, "mdot_pam": 0.0}

    @property
    def time_s(self) -> float:
        return float(self.data.time)

    @property
    def pressure_pa(self) -> float:
        return float(self.line.p[0])

    def displacement_m(self) -> float:
        return self.spta.plate_position(self.data) - self.x_home_m

    # the callback --------------------------------------------------------------------------
    def _callback(self, model, data):
        p = float(self.line.p[0])
        try:
            f, vol, dv_deps, deps_dt = self.spta.apply_pam(data, p)
            fs = self.spta.apply_spring(data)
        except ParameterError as exc:
            self._pending_error = exc
            data.ctrl[:] = 0.0
            return
        self.last["force_n"], self.last["spring_n"], self.last["volume_m3"] = f, fs, vol
        if not self._armed:
            return
        flows = self.line.step(self.voltage_v, vol, dv_deps * deps_dt)
        self.last["mdot_valve"] = float(flows.valve_net[0])
        self.last["mdot_pam"] = float(flows.chamber_net[0])

    def installed(self):
        """Installs the coupling as ``mjcb_control`` for the duration of the block."""
        return control_callback(self._callback, self)

    # running -------------------------------------------------------------------------------
    def run(self, duration_s: float, valve: Callable[[float], float] | None = None, *,
            controller: ctl.DisplacementController | None = None,
            reference: Callable[[float], float] | None = None,
            control_dt_s: float | None = None, record_every: int = 1,
            lock_plate: bool = False, on_sample: Callable[["SptaSimulation"], None] | None = None,
            sample_every: int = 0) -> SptaHistory:
        """Advances the simulation by ``duration_s`` from its current state.

        Exactly one of ``valve`` (open loop: t -> V) or ``controller`` + ``reference``
        (closed loop: t -> reference displacement, m) is given. The signal is updated every
        ``control_dt_s`` (default: the controller's ``pid.dt_s``, else ``plumbing.control_dt_s``),
        which must be a whole number of physics steps.

        Args:
          lock_plate: hold the plate where it is (qpos fixed, qvel 0 each step): a fixed PAM
            volume, for checking the pneumatics against an ODE solver.
          on_sample: called with this object every ``sample_every`` steps (e.g. scene frames).
        Raises:
          SimulationDiverged: a non-finite state, a pressure or contraction outside the PAM
            table or a MuJoCo warning; ``partial`` holds the history so far.
        """
        if (valve is None) == (controller is None):
            raise ParameterError("give exactly one of valve= (open loop) or controller= (closed loop)")
        if controller is not None and reference is None:
            raise ParameterError("a controller needs a reference (t -> displacement in m)")
        check_range("duration_s", duration_s, 0.0, 1e4)
        control_dt_s, sub = ctl.loop_timing(self.dt, control_dt_s, self.plumbing.control_dt_s,
                                            controller, record_every)
        n_steps = int(round(duration_s / self.dt))
        n_rec = n_steps // record_every + 1
        rec = {k: np.empty(n_rec) for k in _FIELDS}
        m, d, sp = self.model, self.data, self.spta
        qadr, dadr = sp.qpos_adr, sp.dof_adr
        if lock_plate:
            self._lock_qpos = float(d.qpos[qadr])
        ref_now = math.nan
        self._pending_error = None

        def sample(i):
            x = float(d.qpos[qadr])
            lst = self.last
            rec["time_s"][i] = d.time
            rec["voltage_v"][i] = self.voltage_v
            rec["p_pa"][i] = self.line.p[0]
            rec["x_m"][i] = x
            rec["displacement_m"][i] = x - self.x_home_m
            rec["eps"][i] = 1.0 - d.ten_length[sp.pam_tendon_id] / sp.rest_length_m
            rec["pam_force_n"][i] = lst["force_n"]
            rec["spring_force_n"][i] = lst["spring_n"]
            rec["volume_m3"][i] = lst["volume_m3"]
            rec["mdot_valve_kg_s"][i] = lst["mdot_valve"]
            rec["mdot_pam_kg_s"][i] = lst["mdot_pam"]
            rec["reference_m"][i] = ref_now

        def history(upto):
            return SptaHistory(**{k: v[:upto].copy() for k, v in rec.items()})

        def fail(message, i_rec, extra=None):
            state = {"x_m": float(d.qpos[qadr]), "v_m_s": float(d.qvel[dadr]), "p_pa": float(self.line.p[0]),
                     "voltage_v": float(self.voltage_v), **(extra or {})}
            raise SimulationDiverged(message, float(d.time), state, partial=history(i_rec))

        # the first sample: forces of the current state
        with self.installed():
            mujoco.mj_forward(m, d)
            if controller is None:
                self.voltage_v = float(valve(0.0))
            sample(0)
            i_rec = 1
            self._armed = True
            try:
                for k in range(n_steps):
                    if k % sub == 0:
                        t = k * self.dt   # time since the start of this run, s
                        if controller is None:
                            self.voltage_v = float(valve(t))
                        else:
                            ref_now = float(reference(t))
                            self.voltage_v = float(controller.step(ref_now, self.displacement_m())[0])
                    if self._lock_qpos is not None:
                        d.qpos[qadr] = self._lock_qpos
                        d.qvel[dadr] = 0.0
                    try:
                        mujoco.mj_step(m, d)
                    except SimulationDiverged as exc:
                        fail(str(exc), i_rec)
                    if self._pending_error is not None:
                        fail(f"PAM state outside its table ({self._pending_error})", i_rec)
                    if d.warning[mujoco.mjtWarning.mjWARN_BADQACC].number or \
                            d.warning[mujoco.mjtWarning.mjWARN_BADQVEL].number or \
                            d.warning[mujoco.mjtWarning.mjWARN_BADQPOS].number:
                        fail("MuJoCo reported a bad state", i_rec)
                    if self._lock_qpos is not None:
                        d.qpos[qadr] = self._lock_qpos
                        d.qvel[dadr] = 0.0
                    if (k + 1) % record_every == 0:
                        sample(i_rec)
                        i_rec += 1
                    if on_sample is not None and sample_every and (k + 1) % sample_every == 0:
                        on_sample(self)
            except KeyboardInterrupt as exc:   # SIGINT/SIGTERM: hand back what was recorded
                if isinstance(exc, RunInterrupted):
                    raise
                raise interrupted(exc, d.time, {"x_m": float(d.qpos[qadr]), "p_pa": float(self.line.p[0])},
                                  history(i_rec)) from None
            finally:
                self._armed = False
        if not np.all(np.isfinite(rec["x_m"][:i_rec])):
            fail("non-finite plate position", i_rec)
        return history(i_rec)

    # conveniences --------------------------------------------------------------------------
    def steady_state(self, voltage_v: float = 0.0, duration_s: float = 0.3) -> SptaHistory:
        """Holds a constant valve signal (default 0 V: port 2 fully open to the supply)."""
        return self.run(duration_s, lambda t: voltage_v, record_every=max(1, int(round(1e-3 / self.dt))))


def bare_step_cost_s(spta: spta_mod.Spta | None = None, n_steps: int = 2000) -> tuple[float, float]:
    """Wall time per step (s) of a bare ``mj_step`` of the SPTA model and of the coupled step.

    For the report only (never asserted): returns (bare, coupled).
    """
    import time
    sim = SptaSimulation(spta=spta)
    m = sim.model
    d = mujoco.MjData(m)
    mujoco.mj_resetDataKeyframe(m, d, sim.spta.home_key_id)
    t = time.perf_counter()
    for _ in range(n_steps):
        mujoco.mj_step(m, d)
    bare = (time.perf_counter() - t) / n_steps
    t = time.perf_counter()
    sim.run(n_steps * sim.dt, lambda t: 3.8, record_every=n_steps)
    coupled = (time.perf_counter() - t) / n_steps
    return bare, coupled
