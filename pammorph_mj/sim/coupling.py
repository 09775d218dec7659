"""The SPTA simulation: the native plugin model driven by the one loop (:mod:`pammorph_mj.sim.loop`).

MuJoCo owns every physics step: the ``pammorph.pam`` actuator plugin advances the valve, tube
and chamber (its state is ``act`` and ``plugin_state``) and applies the PAM pull, the
``pammorph.spring`` plugin applies the three-piece spring (:func:`pammorph_mj.models.spta.spta_spec`).
Python runs only at control instants (open-loop signal or controller) and at recorded rows.
No MuJoCo callback is installed, so simulations in several threads do not interact.

:class:`SptaPlant` describes the apparatus to the loop (channels, measurement, checks);
:class:`SptaSimulation` owns one model and one ``MjData`` and keeps the API the experiments use.

Recorded rows (one every ``record_every`` physics steps, t = 0 included; the loop's time base):
``time_s``, ``voltage_v`` (the command held over the step), ``reference_m`` (nan in open loop),
``p_pa``, ``x_m``, ``displacement_m`` (x - x_home) of the state after the step, and, as MuJoCo
leaves them after ``mj_step``, the quantities of the step's own computation, i.e. of the state
one step earlier: ``eps`` (from ``ten_length``), ``pam_force_n`` and ``spring_force_n``
(``actuator_force``), ``mdot_pam_kg_s`` (``act_dot`` of the gas mass: the delayed flow reaching
the PAM). ``mdot_valve_kg_s`` is this step's net valve flow (the delay line's input in ``act``,
q_in + q_ex, both signed + into the PAM; without a delay line the chamber flow).
``volume_m3`` is V(p_pa, eps) of the row. That is the convention of the former callback path
except ``volume_m3`` (it used the pressure before the step) and the first row (now the
signal and flows of the first control period instead of the previous run's).

Displacement is the plate position relative to the home state (static equilibrium at
atmospheric PAM pressure), positive up = PAM contraction, as an LVDT zeroed at rest reads it.
"""

from __future__ import annotations

import copy
from typing import Callable

import mujoco
import numpy as np

from pammorph_mj import control as ctl
from pammorph_mj.physics import pneumatics as pn
from pammorph_mj.models import pam_actuator as pa
from pammorph_mj.models import spta as spta_mod
from pammorph_mj.models.spta import SptaPneumatics, load_spta_pneumatics
from pammorph_mj.core.errors import ParameterError
from pammorph_mj.core.units import psig_to_pa
from pammorph_mj.core.validation import check_range
from pammorph_mj.sim import loop

#: dof armature (kg) of the locked-plate model: the residual acceleration of the plate is
#: (net force, < 1e3 N) / armature < 1e-11 m/s^2, i.e. < 1e-13 m over 0.1 s (tests/test_spta_coupling.py).
LOCK_ARMATURE_KG = 1.0e14

SptaHistory = loop.History   # the one history type; the channels are listed in the module docstring


class SptaPlant:
    """The SPTA plugin model described to :mod:`pammorph_mj.sim.loop` (state views of one or N)."""

    reference_name = "reference_m"
    view_fields = ("qpos", "qvel", "act", "act_dot", "actuator_force", "ten_length", "plugin_state")

    def __init__(self, model: mujoco.MjModel, line: pa.PamLine, spta: spta_mod.Spta, x_home_m: float,
                 default_control_dt_s: float):
        self.model = model
        self.line = line
        self.default_control_dt_s = float(default_control_dt_s)
        self.valve_actuators = (line.supply_actuator,)
        self.x_home_m = float(x_home_m)
        qadr, dadr = spta.qpos_adr, spta.dof_adr
        a = line.act_adr
        p0 = line.p0_pa
        tid = line.tendons[0]
        l_rest, l_act = line.rest_length_m, line.active_length_m
        pam_id = model.actuator(spta_mod.PAM_ACTUATOR).id
        spring_id = model.actuator(spta_mod.SPRING_ACTUATOR).id
        table = line.table
        self.table = table
        self._qadr, self._dadr, self._a, self._tid = qadr, dadr, a, tid
        self._sadr = line.state_adr
        iq = line.layout.pending
        p = lambda v: p0 + v.act[..., a]
        eps = lambda v: (l_rest - v.ten_length[..., tid]) / l_act
        if iq >= 0:
            mdot_valve = lambda v: v.act[..., a + iq] + v.act[..., a + iq + 1]
        else:
            mdot_valve = lambda v: v.act_dot[..., a + 1]
        self.channels = {
            "p_pa": p,
            "x_m": lambda v: v.qpos[..., qadr],
            "displacement_m": lambda v: v.qpos[..., qadr] - self.x_home_m,
            "eps": eps,
            "pam_force_n": lambda v: v.actuator_force[..., pam_id],
            "spring_force_n": lambda v: v.actuator_force[..., spring_id],
            "volume_m3": lambda v: table.volume_or_nan(p(v), eps(v)),
            "mdot_valve_kg_s": mdot_valve,
            "mdot_pam_kg_s": lambda v: v.act_dot[..., a + 1],
        }
        self._p, self._eps = p, eps

    def with_model(self, model: mujoco.MjModel) -> "SptaPlant":
        """The same plant over another model of the same layout (e.g. the locked plate)."""
        other = copy.copy(self)
        other.model = model
        return other

    def measurement(self, view):
        """Plate displacement from home (m), what the LVDT reads."""
        return view.qpos[..., self._qadr] - self.x_home_m

    def check(self, view) -> str | None:
        bad = np.asarray(view.plugin_state[..., self._sadr]) > 0
        if not np.any(bad):
            return None
        j = int(np.flatnonzero(np.ravel(bad))[0])
        p = float(np.ravel(self._p(view))[j])
        e = float(np.ravel(self._eps(view))[j])
        (p_lo, p_hi), (e_lo, e_hi) = self.table.p_range_pa, self.table.eps_range
        return (f"PAM state outside its table: p_pa={p:.6g} (table [{p_lo:g}, {p_hi:g}]) or "
                f"eps={e:.6g} (table [{e_lo:g}, {e_hi:g}])" + (f" in simulation {j}" if bad.ndim else ""))

    def failure_state(self, view) -> dict:
        one = lambda x: float(np.ravel(x)[0])
        return {"x_m": one(view.qpos[..., self._qadr]), "v_m_s": one(view.qvel[..., self._dadr]),
                "p_pa": one(self._p(view)), "eps": one(self._eps(view)),
                "out_of_table_steps": one(view.plugin_state[..., self._sadr])}


class SptaSimulation:
    """SPTA mechanics and one pneumatic line, all in MuJoCo (native plugins), with an optional controller.

    Args:
      supply_pa: regulator pressure, absolute (``psig_to_pa(90)`` for the thesis's 90 psig).
      spta: a :class:`~pammorph_mj.models.spta.Spta` whose parameters (and accessors, scene) are used
        (default from the package data).
      pneumatic_params: shared valve/orifice/chamber parameters (default ``pn.load_params()``).
      plumbing: tube and timing choices (default ``spta_pneumatics.toml``).
      tube: overrides ``plumbing.tube()``.
      physics_dt_s: overrides the model timestep (and ``plumbing.physics_dt_s``).
      supply: an ideal :class:`pn.Supply`, overrides ``supply_pa``; a plenum is refused (the plugin
        models an ideal regulator).
    """

    def __init__(self, supply_pa: float = psig_to_pa(90.0), *, spta: spta_mod.Spta | None = None,
                 pneumatic_params: pn.PneumaticParams | None = None,
                 plumbing: SptaPneumatics | None = None, tube: pn.Tube | None = None,
                 physics_dt_s: float | None = None, supply: pn.Supply | None = None):
        self.plumbing = plumbing if plumbing is not None else load_spta_pneumatics()
        params = spta.params if spta is not None else spta_mod.load_params()
        dt = physics_dt_s if physics_dt_s is not None else self.plumbing.physics_dt_s
        if dt is None:
            dt = float(params.mechanics.timestep_s)
        check_range("physics_dt_s", dt, 1e-7, 1e-3)
        self.dt = float(dt)
        self.pneumatic_params = pneumatic_params if pneumatic_params is not None else pn.load_params()
        self.tube = tube if tube is not None else self.plumbing.tube()
        self.supply = supply if supply is not None else pn.Supply(float(supply_pa))
        if self.supply.kind != "ideal":
            raise ParameterError(f"supply.kind={self.supply.kind!r}: the SPTA simulation (native plugin) "
                                 "models an ideal regulator only")
        spec = spta_mod.spta_spec(params, pneumatic_params=self.pneumatic_params, tube=self.tube,
                                  supply=self.supply, timestep_s=self.dt)
        self.model = spec.compile()
        # the accessors read this model's data (same names as the mechanics model's)
        self.spta = spta if spta is not None else spta_mod.Spta(params, self.model)
        self.line = pa.PamLine(self.model)
        self.data = mujoco.MjData(self.model)
        self.home_key_id = self.model.key("home").id
        mujoco.mj_resetDataKeyframe(self.model, self.data, self.home_key_id)
        mujoco.mj_forward(self.model, self.data)
        self.x_home_m = self.spta.plate_position(self.data)
        self.p_atm_pa = self.pneumatic_params.air.p_atm_pa
        self.plant = SptaPlant(self.model, self.line, self.spta, self.x_home_m, self.plumbing.control_dt_s)
        self._locked = None
        self.reset()

    # state ---------------------------------------------------------------------------------
    def reset(self, p0_pa: float | None = None, static: bool = True):
        """Back to t = 0: plate at rest at the static equilibrium of ``p0_pa`` (default
        atmospheric; ``static=False``: at home), line at rest at that pressure (empty tube delay
        line, fv13 warm starts reset), valve at neutral."""
        p0 = self.p_atm_pa if p0_pa is None else float(p0_pa)
        m, d = self.model, self.data
        mujoco.mj_resetDataKeyframe(m, d, self.home_key_id)
        if static:
            d.qpos[self.spta.qpos_adr] = spta_mod.static_equilibrium(p0, self.spta.params)
            d.qvel[:] = 0.0
        mujoco.mj_forward(m, d)
        self.line.set_state(d, p0)
        d.ctrl[self.line.supply_actuator] = self.pneumatic_params.valve.neutral_v
        mujoco.mj_forward(m, d)

    @property
    def time_s(self) -> float:
        return float(self.data.time)

    @property
    def pressure_pa(self) -> float:
        return self.line.pressure_pa(self.data)

    @property
    def voltage_v(self) -> float:
        return float(self.data.ctrl[self.line.supply_actuator])

    def displacement_m(self) -> float:
        return self.spta.plate_position(self.data) - self.x_home_m

    def locked_model(self) -> mujoco.MjModel:
        """A copy of the model whose slide dof has an armature of :data:`LOCK_ARMATURE_KG`: with
        zero initial velocity the plate stays put (residual < 1e-13 m over 0.1 s), so the PAM
        volume is fixed, without any per-step Python. Same layout: it steps ``self.data``."""
        if self._locked is None:
            self._locked = copy.deepcopy(self.model)
            self._locked.dof_armature[self.spta.dof_adr] = LOCK_ARMATURE_KG
            # MuJoCo 4 keeps the constant part of the mass matrix (dof_M0): recompute it
            mujoco.mj_setConst(self._locked, mujoco.MjData(self._locked))
        return self._locked

    # running -------------------------------------------------------------------------------
    def run(self, duration_s: float, valve: Callable[[float], float] | None = None, *,
            controller: ctl.DisplacementController | None = None,
            reference: Callable[[float], float] | None = None,
            control_dt_s: float | None = None, record_every: int = 1,
            lock_plate: bool = False, on_sample: Callable[["SptaSimulation"], None] | None = None,
            sample_every: int = 0) -> SptaHistory:
        """Advances the simulation by ``duration_s`` from its current state (:func:`loop.run`).

        Exactly one of ``valve`` (open loop: t -> V) or ``controller`` + ``reference``
        (closed loop: t -> reference displacement, m) is given. The signal is updated every
        ``control_dt_s`` (default: the controller's ``pid.dt_s``, else ``plumbing.control_dt_s``),
        which must be a whole number of physics steps.

        Args:
          lock_plate: hold the plate where it is (the :meth:`locked_model`, velocity zeroed): a
            fixed PAM volume, for checking the pneumatics against an ODE solver.
          on_sample: called with this object every ``sample_every`` physics steps (t > 0; e.g.
            scene frames); ``sample_every`` must be a whole number of control periods.
        Raises:
          SimulationDiverged: a non-finite state, a pressure or contraction outside the PAM
            table (the plugin's out-of-table count) or a MuJoCo warning; ``partial`` holds the
            history so far.
          RunInterrupted: SIGINT/SIGTERM, with the history so far.
        """
        model = self.model
        if lock_plate:
            model = self.locked_model()
            self.data.qvel[self.spta.dof_adr] = 0.0
        plant = self.plant if not lock_plate else self.plant.with_model(model)
        on_control = None
        if on_sample is not None and sample_every:
            dt_c, sub = ctl.loop_timing(self.dt, control_dt_s, self.plumbing.control_dt_s, controller)
            if int(sample_every) != sample_every or sample_every < 1 or sample_every % sub:
                raise ParameterError(f"sample_every={sample_every!r} must be a positive multiple of the "
                                     f"control period ({sub} physics steps)")
            t0, dt, every = float(self.data.time), self.dt, int(sample_every)

            def on_control(d):
                k = int(round((d.time - t0) / dt))
                if k > 0 and k % every == 0:
                    on_sample(self)
        h = loop.run(plant, self.data, duration_s, valve, controller=controller, reference=reference,
                     control_dt_s=control_dt_s, record_every=record_every, on_control=on_control)
        if on_control is not None:
            on_control(self.data)     # the final state, as the loop visits no control instant there
        return h

    # conveniences --------------------------------------------------------------------------
    def steady_state(self, voltage_v: float = 0.0, duration_s: float = 0.3) -> SptaHistory:
        """Holds a constant valve signal (default 0 V: port 2 fully open to the supply)."""
        return self.run(duration_s, lambda t: voltage_v, record_every=max(1, int(round(1e-3 / self.dt))))
