"""A dm_env environment for span tracking on the morphing cell (thesis §3.4.3).

Observation (dict of float64 arrays): ``span_m`` (1,) active length of the skin, ``velocity_m_s``
(1,) cap speed, ``pressure_pa`` (1,) PAM absolute pressure (both PAMs share one tee-fed line).
Action: valve voltage (1,) in [0, 10] V (outside: ParameterError, no clipping), held for one control period (``control_dt_s``, a whole
number of physics steps). Reward: -|span - target span| (m). Fixed episode length.
The target span is drawn per episode from ``[target_min_strain, target_max_strain]`` with the
environment's own seeded generator (deterministic for a given seed).
The cell carries its converged skin (``skin="fe"``, the default: the FE skin's Ritz coordinates
solved natively every step) under ``skin_pressure_kpa`` (uniform, the §3.4.2 load is 9.58 kPa);
``skin="fd"`` is the finite-difference flex skin, ``skin="reduced"`` the one-tendon skin
(unloaded only).
"""

from __future__ import annotations

import dm_env
import numpy as np
from dm_env import specs

from pammorph_mj.models import cell

from pammorph_mj.sim import cell as cell_sim

from pammorph_mj.core import units
from pammorph_mj.control import control_substeps
from pammorph_mj.core.errors import ParameterError
from pammorph_mj.core.inputs import Num, check_value, less_than
from pammorph_mj.physics.pam import pam_table_max_psig



class SpanTrackingEnv(dm_env.Environment):
    """Args:
      episode_steps: control periods per episode.
      control_dt_s: control period, s.
      supply_kpa: regulator pressure, kPa gauge.
      target_min_strain, target_max_strain: range of the episode's target strain.
      seed: generator seed.
      skin: "fe" (default), "fd" or "reduced" (:func:`pammorph_mj.models.cell.build_spec`);
        skin_pressure_kpa: the load on the fe or fd skin.
    """

    def __init__(self, episode_steps: int = 200, control_dt_s: float = 0.005, supply_kpa: float = 650.0,
                 target_min_strain: float = 0.2, target_max_strain: float = 0.9, seed: int = 0,
                 params: cell.CellParams | None = None, skin: str = cell.DEFAULT_SKIN, skin_pressure_kpa: float = 0.0):
        top_kpa = round(float(units.pa_to_kpa_gauge(units.psig_to_pa(pam_table_max_psig("xframe")))), 1)
        where = "SpanTrackingEnv"
        episode_steps = check_value("episode_steps", episode_steps, Num(1, 10**9, integer=True), where)
        control_dt_s = check_value("control_dt_s", control_dt_s, Num(0.0, 1.0, lo_open=True, unit="s"), where)
        supply_kpa = check_value("supply_kpa", supply_kpa,
                                 Num(0.0, top_kpa, lo_open=True, unit="kPa gauge (top of the PAM table)"), where)
        target_min_strain = check_value("target_min_strain", target_min_strain, Num(0.0, 1.5), where)
        target_max_strain = check_value("target_max_strain", target_max_strain, Num(0.0, 1.5), where)
        try:
            less_than("target_min_strain", "target_max_strain")(
                {"target_min_strain": target_min_strain, "target_max_strain": target_max_strain})
        except ParameterError as exc:
            raise ParameterError(f"{where}: {exc}") from None
        seed = check_value("seed", seed, Num(0, 2**63 - 1, integer=True), where)
        if skin not in cell.SKIN_MODELS:
            raise ParameterError(f"{where}: skin={skin!r} must be one of {', '.join(cell.SKIN_MODELS)}")
        skin_pressure_kpa = check_value("skin_pressure_kpa", skin_pressure_kpa, Num(0.0, 20.0, unit="kPa"), where)
        if skin == "reduced" and skin_pressure_kpa:
            raise ParameterError(f"{where}: skin='reduced' carries no pressure: skin_pressure_kpa must be 0")
        self._sim = cell_sim.CellSimulation(params, units.kpa_gauge_to_pa(supply_kpa), skin=skin,
                                            skin_pressure_pa=skin_pressure_kpa * 1e3)
        self._sub = control_substeps(self._sim.dt, control_dt_s)
        valve = self._sim.pneumatic_params.valve   # the valve's input range, pneumatics.toml [valve]
        self._signal_v = (float(valve.signal_min_v), float(valve.signal_max_v))
        self._control_dt = control_dt_s
        self._n = int(episode_steps)
        self._lo, self._hi = target_min_strain, target_max_strain
        self._rng = np.random.default_rng(seed)
        self._t = 0
        self._target_m = self._sim.law.active_length_m
        self._reset_next = True

    def _obs(self):
        s = self._sim
        return {"span_m": np.array([s.span_m()]), "velocity_m_s": np.array([s.velocity_m_s()]),
                "pressure_pa": np.array([s.pressure_pa])}

    @property
    def target_span_m(self) -> float:
        return self._target_m

    def reset(self) -> dm_env.TimeStep:
        self._sim.reset()
        self._sim.data.time = 0.0
        strain = float(self._rng.uniform(self._lo, self._hi))
        self._target_m = self._sim.law.active_length_m * (1.0 + strain)
        self._t = 0
        self._reset_next = False
        return dm_env.restart(self._obs())

    def step(self, action) -> dm_env.TimeStep:
        if self._reset_next:
            return self.reset()
        if isinstance(action, (bool, np.bool_)):
            raise ParameterError(f"action={action!r} is not a voltage (action_spec: shape (1,), float64)")
        try:
            arr = np.asarray(action, dtype=float)
        except (TypeError, ValueError):
            raise ParameterError(f"action={action!r} is not a number (action_spec: shape (1,), float64)") from None
        if arr.shape not in ((1,), ()):
            raise ParameterError(f"action has shape {arr.shape}; action_spec wants (1,) (one valve voltage)")
        v = float(arr.reshape(-1)[0])
        v_min, v_max = self._signal_v
        if not v_min <= v <= v_max:   # also rejects NaN
            raise ParameterError(f"action={v!r} outside [{v_min:g}, {v_max:g}] V (action_spec bounds)")
        self._sim.run(self._sub * self._sim.dt, lambda t: v, control_dt_s=self._sub * self._sim.dt,
                      record_every=self._sub)
        self._t += 1
        obs = self._obs()
        reward = -abs(float(obs["span_m"][0]) - self._target_m)
        if self._t >= self._n:
            self._reset_next = True
            return dm_env.truncation(reward, obs)
        return dm_env.transition(reward, obs)

    def observation_spec(self):
        return {"span_m": specs.Array((1,), np.float64, "span_m"),
                "velocity_m_s": specs.Array((1,), np.float64, "velocity_m_s"),
                "pressure_pa": specs.Array((1,), np.float64, "pressure_pa")}

    def action_spec(self):
        return specs.BoundedArray((1,), np.float64, *self._signal_v, "valve_voltage_v")

    def reward_spec(self):
        return specs.Array((), np.float64, "reward")
