"""The native PAM actuator (``pammorph.pam``) and spring (``pammorph.spring``) in an ``MjSpec``.

:func:`add_pam_line` adds one plugin instance (one pneumatic line: supply -> valve port ->
tube -> chamber) and one plugin actuator per PAM tendon fed by it, from the project's
parameter objects (:class:`~pammorph_mj.physics.pneumatics.PneumaticParams`,
:class:`~pammorph_mj.physics.pneumatics.Tube`, :class:`~pammorph_mj.physics.pneumatics.Supply`,
:class:`~pammorph_mj.physics.pam.PamTable` and the actuator geometry). :func:`add_spring` adds the
SPTA's nonlinear spring. The apparatus models with the plugins are
:func:`pammorph_mj.models.spta.spta_spec` and :func:`pammorph_mj.models.cell.cell_spec`.

The plugin's parameters are MJCF ``<config>`` attributes, declared once in the plugin's C
contract (:func:`pammorph_mj.core.plugins.contract`; ``native/README.md`` lists them). Its
tables are ``<custom><text>`` elements of the model, in the CSV formats the plugin reads
(:func:`add_table`), so a saved model (XML or MJB) describes the actuator completely.

Conventions of the plugin actuators:

* ``ctrl`` of the line's first actuator is the valve signal (V, 0-10, neutral 4.8); the
  others' ``ctrl`` is unused.
* ``dynprm[0]`` of the first actuator is the supply pressure (Pa, absolute):
  ``mujoco.batch.Batch.expand('actuator_dynprm')`` gives each simulation its own.
* ``actuator_force`` of each PAM actuator is its pull ``force_scale F(P, eps)`` (N, >= 0);
  gear -1 makes it the tendon tension.
* The line's state is MuJoCo state: ``act`` of the first actuator and the instance's
  ``plugin_state``; :class:`PamLine` reads and sets it by name.
"""

from __future__ import annotations

import dataclasses
import io
from pathlib import Path
from typing import Sequence

import mujoco
import numpy as np

from pammorph_mj.physics import pam as pam_mod
from pammorph_mj.core import plugins
from pammorph_mj.physics import pneumatics as pn
from pammorph_mj.physics.pneumatics.valve import PATHS
from pammorph_mj.core.errors import ParameterError
from pammorph_mj.core.validation import check_range


# --------------------------------------------------------------------------------------------
# Tables inside the model
# --------------------------------------------------------------------------------------------

def add_table(spec: mujoco.MjSpec, name: str, text: str) -> str:
    """Adds (or replaces) the ``<custom><text name=...>`` element holding one table and returns
    its name: a plugin attribute set to that name reads the table from the model."""
    old = spec.text(name)
    if old is not None:
        spec.delete(old)
    spec.add_text(name=name, data=text)
    return name


def model_text(model: mujoco.MjModel, value: str) -> str:
    """A table attribute's text: the model's ``<custom><text>`` of that name, else the file."""
    tid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_TEXT, value)
    if tid >= 0:
        start = int(model.text_adr[tid])
        return bytes(model.text_data[start:start + int(model.text_size[tid]) - 1]).decode()
    try:
        return Path(value).read_text()
    except OSError as exc:
        raise ParameterError(f"{value!r} is neither a text element of the model nor a readable file ({exc})") from None


def grid_text(p_pa, eps, values) -> str:
    """One PAM grid table as CSV (:func:`pammorph_mj.physics.pam.write_grid_csv`'s format,
    absolute pascals, ``repr`` precision: every number reads back to the same double)."""
    buf = io.StringIO()
    buf.write(",".join(["p_abs_pa"] + [repr(float(x)) for x in eps]) + "\n")
    for p, row in zip(p_pa, values):
        buf.write(",".join([repr(float(p))] + [repr(float(x)) for x in row]) + "\n")
    return buf.getvalue()


def valve_areas_text(areas: pn.ValveAreas) -> str:
    """Valve area tables in :meth:`ValveAreas.from_csv`'s format, ``repr`` precision."""
    buf = io.StringIO()
    buf.write("voltage_v,in2_m2,ex2_m2,in4_m2,ex4_m2\n")
    cols = [areas.voltage_v] + [getattr(areas, p) for p in PATHS]
    for row in zip(*cols):
        buf.write(",".join(repr(float(x)) for x in row) + "\n")
    return buf.getvalue()


def add_pam_tables(spec: mujoco.MjSpec, name: str, table: pam_mod.PamTable) -> dict[str, str]:
    """The PAM table as three text elements ``<name>.pam_force`` / ``.pam_volume`` /
    ``.pam_dvolume`` (the table's own dV/deps: analytic for a generated table).

    Returns:
      ``{"pam_force": name, "pam_volume": name, "pam_dvolume": name}``.
    """
    return {key: add_table(spec, f"{name}.{key}", grid_text(table.p_pa, table.eps, values))
            for key, values in (("pam_force", table.force_n), ("pam_volume", table.volume_m3),
                                ("pam_dvolume", table.dvolume_deps_m3))}


# --------------------------------------------------------------------------------------------
# Configuration
# --------------------------------------------------------------------------------------------

def _num(x: float) -> str:
    return repr(float(x))


def pam_config(spec: mujoco.MjSpec, name: str, params: pn.PneumaticParams, tube: pn.Tube,
               table: pam_mod.PamTable, *, rest_length_m: float, active_length_m: float,
               force_scale: float = 1.0, p0_pa: float | None = None, port: int = 2) -> dict[str, str]:
    """The ``<config>`` attributes of the ``pammorph.pam`` instance ``name``; its tables are
    added to ``spec`` as text elements named ``<name>.<attribute>``.

    Args:
      params: air, orifice law, chamber law, valve spec and area tables.
      tube: the valve-to-chamber tube (length, bore, loss model, fv13 regimes).
      table: the PAM's force/volume table.
      rest_length_m: the tendon length at which the PAM's contraction eps is zero.
      active_length_m: the PAM's active length L0: eps = (rest_length - L_tendon) / L0.
      force_scale: multiplies the pull (a mechanism efficiency, (0, 1]).
      p0_pa: the pressure of a reset state (default atmospheric).
      port: valve port, 2 or 4.
    """
    a, o, c, v = params.air, params.orifice, params.chamber, params.valve
    check_range("rest_length_m", rest_length_m, 0.0, 10.0, lo_open=True)
    check_range("active_length_m", active_length_m, 0.0, 2.0, lo_open=True)
    check_range("force_scale", force_scale, 0.0, 1.0, lo_open=True)
    if port not in (2, 4):
        raise ParameterError(f"port={port!r} must be 2 or 4")
    cfg = {
        "gas_constant": _num(a.gas_constant_j_per_kg_k), "temperature": _num(a.temperature_k),
        "gamma": _num(a.gamma), "p_atm": _num(a.p_atm_pa), "viscosity": _num(a.viscosity_pa_s),
        "orifice_law": o.law, "p_cr": _num(o.p_cr), "p_cr_leak": _num(o.p_cr_leak), "iso_b": _num(o.iso_b),
        "iso_m": _num(o.iso_m), "iso_rho0": _num(o.iso_rho0_kg_m3),
        "chamber_model": c.model, "alpha_in": _num(c.alpha_in), "alpha_out": _num(c.alpha_out),
        "alpha_volume": _num(c.alpha_volume), "p0": _num(a.p_atm_pa if p0_pa is None else p0_pa),
        "valve_areas": add_table(spec, f"{name}.valve_areas", valve_areas_text(params.areas)),
        "port": str(port),
        "deadband_low": _num(params.areas.deadband_v[0]), "deadband_high": _num(params.areas.deadband_v[1]),
        "neutral": _num(v.neutral_v), "spool_tau": _num(v.spool_time_constant_s),
        "tube_length": _num(tube.length_m), "tube_bore": _num(tube.bore_m), "tube_loss": tube.loss_model,
        "inflow_regime": tube.inflow_regime, "exhaust_regime": tube.exhaust_regime,
        **add_pam_tables(spec, name, table),
        "rest_length": _num(rest_length_m), "active_length": _num(active_length_m),
        "force_scale": _num(force_scale),
    }
    _check_names(plugins.PAM_PLUGIN, cfg)
    return cfg


def _check_names(plugin: str, cfg: dict) -> None:
    """Every key of ``cfg`` is declared by the plugin (a builder out of step fails here)."""
    unknown = set(cfg) - set(plugins.contract(plugin).names)
    if unknown:
        raise ParameterError(f"{plugin} declares no attribute {', '.join(sorted(unknown))}")


@dataclasses.dataclass(frozen=True)
class ActLayout:
    """Where a line's state sits (native/src/pam.c): ``act`` offsets of the first actuator
    (-1: absent) and the tube delay line's slots ``k`` (tau / dt rounded up; plugin_state holds
    2 + 2k values if k else 1)."""

    na: int
    spool: int
    pending: int
    guess: int
    delay_steps: int

    @property
    def nstate(self) -> int:
        return 2 + 2 * self.delay_steps if self.delay_steps >= 1 else 1


def act_layout(air: pn.Air, tube: pn.Tube, spool_tau_s: float, timestep_s: float) -> ActLayout:
    """The state layout the plugin needs for this tube, spool and physics step (the plugin's
    own layout function; the delay line's slots k = whole steps of tau / h, one more for a
    fractional remainder, Eq. 13)."""
    whole, frac = pn.split_delay(tube.length_m / air.speed_of_sound_m_s / timestep_s)
    k = int(whole) + int(frac > 0)     # ring slots of the fractional delay line
    na, spool, pending, guess = plugins.pam_act_layout(spool_tau_s, k, tube.loss_model == "fv13")
    return ActLayout(na, spool, pending, guess, k)


def reference_mass_kg(air: pn.Air, tube: pn.Tube, table: pam_mod.PamTable, p0_pa: float, eps0) -> float:
    """m0 exactly as pam.c computes it: gas at ``p0_pa`` filling the line's PAMs at their
    contractions ``eps0`` in qpos0 and the tube. ``act[1]`` is the gas mass minus m0."""
    vsum = 0.0
    for e in eps0:
        vsum += table.lookup(p0_pa, float(e))[1]
    return p0_pa * (vsum + tube.volume_m3) / air.rt


def rest_act(layout: ActLayout, air: pn.Air, tube: pn.Tube, p0_pa: float, m0_kg: float, p_pa: float,
             volume_m3: float, spool_offset_v: float = 0.0) -> np.ndarray:
    """The ``act`` block of a line at rest at ``p_pa`` with PAM volume ``volume_m3``: gas at the
    supply temperature filling PAMs and tube, empty delay line, the spool ``spool_offset_v``
    from neutral, fv13 warm starts reset (``p0_pa``, ``m0_kg``: the line's reference state)."""
    out = np.zeros(layout.na)
    out[0] = p_pa - p0_pa
    out[1] = p_pa * (volume_m3 + tube.volume_m3) / air.rt - m0_kg
    if layout.spool >= 0:
        out[layout.spool] = spool_offset_v
    return out


# --------------------------------------------------------------------------------------------
# Adding to a spec
# --------------------------------------------------------------------------------------------

def _activate(spec: mujoco.MjSpec, plugin_name: str) -> None:
    plugins.register()
    spec.activate_plugin(plugin_name)


def add_pam_line(spec: mujoco.MjSpec, tendons: Sequence[str], *, params: pn.PneumaticParams,
                 tube: pn.Tube, supply: pn.Supply | float, table: pam_mod.PamTable,
                 rest_length_m: float, active_length_m: float, force_scale: float = 1.0,
                 name: str = "pam_line", actuator_names: Sequence[str] | None = None,
                 p0_pa: float | None = None, port: int = 2) -> list:
    """Adds one ``pammorph.pam`` instance and one plugin actuator per tendon in ``tendons``.

    The PAMs on one line share its pressure; the chamber volume is the sum of theirs plus the
    tube's (the cell's tee). The extension declaration is added too. The spec's timestep
    fixes the tube delay in steps, hence the ``actdim`` of the first actuator: change
    ``spec.option.timestep`` before calling this.

    Args:
      supply: an ideal :class:`~pammorph_mj.physics.pneumatics.Supply` or its pressure (Pa, absolute);
        it becomes ``dynprm[0]`` of the first actuator.
      actuator_names: default ``<name>_<tendon>``.
    Returns:
      the new actuator specs, in tendon order (the first carries the line's ``act``).
    Raises:
      ParameterError: a plenum supply (not modelled by the plugin), or bad arguments.
    """
    if isinstance(supply, pn.Supply):
        if supply.kind != "ideal":
            raise ParameterError(f"supply.kind={supply.kind!r}: the native line models an ideal supply only")
        supply_pa = supply.pressure_pa
    else:
        supply_pa = float(supply)
    check_range("supply_pa", supply_pa, 1.0e5, 1.2e6)
    if not tendons:
        raise ParameterError("tendons: at least one PAM tendon is needed")
    names = list(actuator_names) if actuator_names is not None else [f"{name}_{t}" for t in tendons]
    if len(names) != len(tendons):
        raise ParameterError(f"actuator_names: {len(names)} names for {len(tendons)} tendons")
    _activate(spec, plugins.PAM_PLUGIN)
    cfg = pam_config(spec, name, params, tube, table, rest_length_m=rest_length_m,
                     active_length_m=active_length_m, force_scale=force_scale, p0_pa=p0_pa, port=port)
    instance = spec.add_plugin(name=name, plugin_name=plugins.PAM_PLUGIN, active=True)
    instance.config = cfg
    layout = act_layout(params.air, tube, params.valve.spool_time_constant_s, spec.option.timestep)
    out = []
    for i, (tendon, act_name) in enumerate(zip(tendons, names)):
        dynprm = np.zeros(mujoco.mjNDYN)
        dynprm[0] = supply_pa if i == 0 else 0.0
        act = spec.add_actuator(name=act_name, target=tendon, trntype=mujoco.mjtTrn.mjTRN_TENDON,
                                gear=[-1.0, 0, 0, 0, 0, 0], actdim=layout.na if i == 0 else 0,
                                dynprm=dynprm)
        if i == 0:
            act.ctrlrange = [0.0, 10.0]
            act.ctrllimited = mujoco.mjtLimited.mjLIMITED_TRUE
        act.plugin = instance
        act.plugin.active = True
        out.append(act)
    return out


def add_spring(spec: mujoco.MjSpec, curve, slack_length_m: float, *, joint: str | None = None,
               tendon: str | None = None, name: str = "spring") -> object:
    """Adds a ``pammorph.spring`` actuator (its own instance) on a joint or a tendon.

    The spring extension is ``s = L - slack_length_m`` with ``L`` the joint position or the
    tendon length; the actuator pulls (gear -1) with :func:`pammorph_mj.physics.spring.spring_force`.

    Args:
      curve: a :class:`pammorph_mj.physics.spring.SpringCurve`.
    """
    if (joint is None) == (tendon is None):
        raise ParameterError("give exactly one of joint= or tendon=")
    _activate(spec, plugins.SPRING_PLUGIN)
    instance = spec.add_plugin(name=f"{name}_instance", plugin_name=plugins.SPRING_PLUGIN, active=True)
    cfg = {"k_initial": _num(curve.k_initial_n_per_m), "knee_start": _num(curve.knee_start_m),
           "knee_end": _num(curve.knee_end_m), "k_final": _num(curve.k_final_n_per_m),
           "slack_length": _num(slack_length_m)}
    _check_names(plugins.SPRING_PLUGIN, cfg)
    instance.config = cfg
    trn = mujoco.mjtTrn.mjTRN_JOINT if joint is not None else mujoco.mjtTrn.mjTRN_TENDON
    act = spec.add_actuator(name=name, target=joint if joint is not None else tendon, trntype=trn,
                            gear=[-1.0, 0, 0, 0, 0, 0])
    act.plugin = instance
    act.plugin.active = True
    return act


# --------------------------------------------------------------------------------------------
# Runtime access by name
# --------------------------------------------------------------------------------------------

class PamLine:
    """One ``pammorph.pam`` instance of a compiled model, found by its name.

    Reads the line's pressure, gas mass and spool from ``MjData`` and sets a consistent state
    (:meth:`set_state`, the counterpart of :meth:`PneumaticLine.reset`).
    """

    def __init__(self, model: mujoco.MjModel, name: str = "pam_line"):
        self.model = model
        self.instance = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_PLUGIN, name)
        if self.instance < 0:
            raise ParameterError(f"no plugin instance named {name!r} in the model")
        self.name = name
        self.actuators = [a for a in range(model.nu) if model.actuator_plugin[a] == self.instance]
        cfg = plugins.contract(plugins.PAM_PLUGIN).config(model, self.instance)
        self.air = pn.Air(cfg["gas_constant"], cfg["temperature"], cfg["gamma"], cfg["p_atm"], cfg["viscosity"])
        self.tube = pn.Tube(cfg["tube_length"], cfg["tube_bore"], cfg["tube_loss"], cfg["inflow_regime"],
                            cfg["exhaust_regime"])
        self.p0_pa = cfg["p0"]
        self.neutral_v = cfg["neutral"]
        self.rest_length_m = cfg["rest_length"]
        self.active_length_m = cfg["active_length"]
        self.force_scale = cfg["force_scale"]
        grid = {k: pam_mod.read_grid_text(model_text(model, cfg[k]), cfg[k])
                for k in ("pam_force", "pam_volume", "pam_dvolume") if cfg[k]}
        f_p, f_e, f = grid["pam_force"]
        dv = grid["pam_dvolume"][2] if "pam_dvolume" in grid else None
        self.table = pam_mod.PamTable(f_p, f_e, f, grid["pam_volume"][2], dv)
        self.layout = act_layout(self.air, self.tube, cfg["spool_tau"], float(model.opt.timestep))
        self.act_adr = int(model.actuator_actadr[self.actuators[0]])
        self.state_adr = int(model.plugin_stateadr[self.instance])
        self.tendons = [int(model.actuator_trnid[a, 0]) for a in self.actuators]
        self.m0_kg = reference_mass_kg(self.air, self.tube, self.table, self.p0_pa,
                                       [(self.rest_length_m - float(model.tendon_length0[t])) / self.active_length_m
                                        for t in self.tendons])

    @property
    def supply_actuator(self) -> int:
        """The actuator whose ``ctrl`` is the valve signal and ``dynprm[0]`` the supply."""
        return self.actuators[0]

    def pressure_pa(self, data) -> float:
        return self.p0_pa + float(data.act[self.act_adr])

    def mass_kg(self, data) -> float:
        return self.m0_kg + float(data.act[self.act_adr + 1])

    def spool_v(self, data, ctrl_v: float | None = None) -> float:
        """Effective spool signal (V): the spool state, or the command without a lag."""
        if self.layout.spool >= 0:
            return self.neutral_v + float(data.act[self.act_adr + self.layout.spool])
        return float(data.ctrl[self.supply_actuator]) if ctrl_v is None else ctrl_v

    def contractions(self, data) -> np.ndarray:
        """eps of each PAM (as the plugin computes it) for the positions in ``data``."""
        return np.array([(self.rest_length_m - float(data.ten_length[t])) / self.active_length_m
                         for t in self.tendons])

    def volume_m3(self, data) -> float:
        """Gas volume of the PAMs (without the tube) at the current pressure and positions."""
        p = self.pressure_pa(data)
        return sum(self.table.lookup(p, float(e))[1] for e in self.contractions(data))

    def out_of_table_steps(self, data) -> int:
        """Steps that ended with the pressure or a contraction outside the PAM table."""
        return int(data.plugin_state[self.state_adr])

    def set_supply(self, model: mujoco.MjModel, supply_pa: float) -> None:
        check_range("supply_pa", supply_pa, 1.0e5, 1.2e6)
        model.actuator_dynprm[self.supply_actuator, 0] = supply_pa

    def state_act(self, p_pa: float, volume_m3: float, voltage_v: float | None = None) -> np.ndarray:
        """:func:`rest_act` of this line, the spool at ``voltage_v`` (default neutral)."""
        offset = (self.neutral_v if voltage_v is None else voltage_v) - self.neutral_v
        return rest_act(self.layout, self.air, self.tube, self.p0_pa, self.m0_kg, p_pa, volume_m3, offset)

    def set_state(self, data, p_pa: float, voltage_v: float | None = None) -> None:
        """Puts the line at rest at ``p_pa`` for the positions in ``data`` (after mj_forward):
        the plugin's counterpart of ``PneumaticLine.reset(p_pa, volume)``."""
        vol = sum(self.table.lookup(p_pa, float(e))[1] for e in self.contractions(data))
        data.act[self.act_adr:self.act_adr + self.layout.na] = self.state_act(p_pa, vol, voltage_v)
        data.plugin_state[self.state_adr:self.state_adr + self.layout.nstate] = 0.0
