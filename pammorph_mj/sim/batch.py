"""N SPTA simulations of one plugin model in a ``mujoco.batch.Batch``, through :func:`loop.run_batch`.

The same :class:`~pammorph_mj.sim.coupling.SptaPlant` as a single :class:`SptaSimulation`; the
loop advances all N with one ``Batch.rollout`` per control period, so no Python runs per
physics step and a batch equals N single runs bit for bit (tests/test_batch.py). Each
simulation has its own supply pressure (``dynprm[0]`` of the PAM actuator through
``Batch.expand('actuator_dynprm')``); the tube, valve and mechanics are shared (the tube's
delay fixes the model's ``actdim``).

:func:`plan_batches` groups runs of different durations into batches by a measured cost model.
"""

from __future__ import annotations

import math
from typing import Sequence

import mujoco
import mujoco.batch
import numpy as np

from pammorph_mj import control as ctl
from pammorph_mj.physics import pneumatics as pn
from pammorph_mj.models import spta as spta_mod
from pammorph_mj.models.spta import SptaPneumatics
from pammorph_mj.core.errors import ParameterError
from pammorph_mj.core.units import psig_to_pa
from pammorph_mj.sim import loop
from pammorph_mj.sim.coupling import SptaHistory, SptaSimulation


def _per_sim(value, n: int, name: str) -> np.ndarray:
    arr = np.asarray(value, dtype=float)
    if arr.ndim == 0:
        return np.full(n, float(arr))
    if arr.shape != (n,):
        raise ParameterError(f"{name} must be a scalar or have shape ({n},), got {arr.shape}")
    return arr.astype(float, copy=True)


class _Controllers:
    """Several vectorised controllers (same period) serving consecutive simulations of a batch."""

    def __init__(self, controllers: Sequence[ctl.DisplacementController]):
        self.controllers = list(controllers)
        if len({c.pid.dt_s for c in self.controllers}) != 1:
            raise ParameterError("all controllers of a batch need the same dt_s")
        self.pid = self.controllers[0].pid
        self.bounds = np.cumsum([0] + [c.n for c in self.controllers])
        self.n = int(self.bounds[-1])

    def step(self, reference_m, measurement_m):
        r = np.broadcast_to(np.asarray(reference_m, dtype=float), (self.n,))
        y = np.asarray(measurement_m, dtype=float)
        return np.concatenate([np.asarray(c.step(r[lo:hi], y[lo:hi]), dtype=float).reshape(-1)
                               for c, lo, hi in zip(self.controllers, self.bounds[:-1], self.bounds[1:])])


class SptaBatch:
    """N SPTA simulations (one plugin model, per-simulation supply) stepped by ``mujoco.batch``.

    Args:
      n: number of simulations.
      supply_pa: regulator pressure(s), absolute: a scalar or (N,).
      spta: a :class:`~pammorph_mj.models.spta.Spta` (its parameters; default from the package data).
      pneumatic_params: shared valve/orifice/chamber parameters (default ``pn.load_params()``).
      plumbing: tube and timing choices (default ``spta_pneumatics.toml``).
      tubes: one :class:`pn.Tube` for all (default ``plumbing.tube()``); a sequence must hold one tube.
      supplies: N ideal :class:`pn.Supply` (overrides ``supply_pa``).
      physics_dt_s: overrides the model timestep.
      nthread: threads of the ``mujoco.batch.Batch``.
    """

    def __init__(self, n: int, supply_pa=psig_to_pa(90.0), *, spta: spta_mod.Spta | None = None,
                 pneumatic_params: pn.PneumaticParams | None = None, plumbing: SptaPneumatics | None = None,
                 tubes: pn.Tube | Sequence[pn.Tube] | None = None, supplies: Sequence[pn.Supply] | None = None,
                 physics_dt_s: float | None = None, nthread: int = 1, persistent: bool = True):
        if isinstance(n, bool) or int(n) != n or n < 1:
            raise ParameterError(f"n={n!r} must be a positive integer")
        self.n = int(n)
        if tubes is not None and not isinstance(tubes, pn.Tube):
            tubes = list(tubes)
            if any(t != tubes[0] for t in tubes):
                raise ParameterError("tubes: a batch shares one tube (its delay fixes the model's actdim)")
            tubes = tubes[0]
        if supplies is not None:
            supplies = list(supplies)
            if len(supplies) != self.n:
                raise ParameterError(f"supplies: need {self.n}, got {len(supplies)}")
            for s in supplies:
                if s.kind != "ideal":
                    raise ParameterError(f"supplies: kind={s.kind!r}; the native line models an ideal regulator only")
            pressures = np.array([s.pressure_pa for s in supplies])
        else:
            pressures = _per_sim(supply_pa, self.n, "supply_pa")
        # one simulation as the template: its model, plant and reset states
        self.sim = SptaSimulation(float(pressures[0]), spta=spta, pneumatic_params=pneumatic_params,
                                  plumbing=plumbing, tube=tubes, physics_dt_s=physics_dt_s)
        s = self.sim
        self.spta, self.model, self.plant, self.plumbing = s.spta, s.model, s.plant, s.plumbing
        self.dt, self.x_home_m, self.p_atm_pa = s.dt, s.x_home_m, s.p_atm_pa
        self.pneumatic_params, self.tubes = s.pneumatic_params, s.tube
        for p in pressures:
            s.line.set_supply(self.model, float(p))     # range check, one line per value
        s.line.set_supply(self.model, float(pressures[0]))
        self.supply_pa = pressures
        self.batch = mujoco.batch.Batch(self.model, self.n, nthread=nthread, persistent=persistent)
        self.batch.expand("actuator_dynprm")[:, s.line.supply_actuator, 0] = pressures
        self._qpos = self.batch.bind("qpos")
        self.reset()

    # state ---------------------------------------------------------------------------------
    def reset(self, p0_pa=None):
        """Back to t = 0: each plate at rest at the static equilibrium of its ``p0_pa`` (scalar
        or (N,), default atmospheric), line at rest at that pressure, valve at neutral."""
        p0 = _per_sim(self.p_atm_pa if p0_pa is None else p0_pa, self.n, "p0_pa")
        self.batch.reset(stage=mujoco.mjtStage.mjSTAGE_NONE)
        fields = [f for f in ("qpos", "qvel", "act", "plugin_state", "ctrl") if getattr(self.sim.data, f).size]
        rows = {f: self.batch.bind(f) for f in fields}
        cache = {}
        for k, p in enumerate(p0):
            if p not in cache:
                self.sim.reset(float(p))
                cache[p] = {f: getattr(self.sim.data, f).copy() for f in fields}
            for f in fields:
                rows[f][k] = cache[p][f]
        self.batch.bind("time")[:] = 0.0
        self.batch.forward()

    @property
    def pressure_pa(self) -> np.ndarray:
        a = self.sim.line.act_adr
        return self.sim.line.p0_pa + self.batch.bind("act")[:, a].copy()

    def displacement_m(self) -> np.ndarray:
        return self._qpos[:, self.spta.qpos_adr] - self.x_home_m

    # running -------------------------------------------------------------------------------
    def run(self, duration_s, valve=None, *,
            controller: ctl.DisplacementController | Sequence[ctl.DisplacementController] | None = None,
            reference=None, control_dt_s: float | None = None, record_every: int = 1) -> list[SptaHistory]:
        """Advances all simulations from their current state; one history per simulation.

        Exactly one of ``valve`` (open loop: t -> (N,) volts, or a sequence of N functions
        t -> V) or ``controller`` + ``reference`` (t -> (N,) m, or N functions). ``controller``
        is one :class:`~pammorph_mj.control.DisplacementController` with ``n = N``, or several
        (same ``dt_s``) whose ``n`` add up to N, serving consecutive simulations (e.g. PI and PID
        in one batch). Controllers are stepped from their current state: reset them first.
        ``duration_s``: a scalar, or (N,) per-simulation durations (each history is cut at its
        own duration and equals a single run of that length).

        Raises:
          SimulationDiverged: in any simulation (``state['simulation']`` names the first);
            ``partial`` holds the histories so far.
        """
        if valve is not None and not callable(valve):
            valve = list(valve)
            if len(valve) != self.n:
                raise ParameterError(f"valve: need {self.n} signal functions, got {len(valve)}")
        if reference is not None and not callable(reference):
            reference = list(reference)
            if len(reference) != self.n:
                raise ParameterError(f"reference: need {self.n} signal functions, got {len(reference)}")
        if controller is not None:
            stack = _Controllers([controller] if isinstance(controller, ctl.DisplacementController)
                                 else list(controller))
            if stack.n != self.n:
                raise ParameterError(f"the controllers have n={[c.n for c in stack.controllers]}, "
                                     f"the batch n={self.n}")
            controller = stack.controllers[0] if len(stack.controllers) == 1 else stack
        return loop.run_batch(self.plant, self.batch, duration_s, valve, controller=controller,
                              reference=reference, control_dt_s=control_dt_s, record_every=record_every)


# --------------------------------------------------------------------------------------------
# Grouping runs of different durations into batches
# --------------------------------------------------------------------------------------------

# Wall time per physics step (ms), SPTA plugin model, fv13 3 in tube, dt 1e-4 s, closed loop
# (PID stepped every 1 ms, a row recorded every 1 ms), measured on the 2-core reference machine
# (shared with other jobs, load ~2), best of 3 (bench.run.loop_costs, results.json section a):
# one simulation through loop.run: 0.0129 ms; a batch of N through loop.run_batch (nthread 1):
# N = 2, 4, 8, 16, 32, 64: 0.0227, 0.0276, 0.0577, 0.0911, 0.157, 0.349 ms, fitted
# 0.0083 + 0.0052 N. (The former numpy path: 0.30 ms single, 2.0 + 0.01 N ms batched.)
SINGLE_STEP_MS = 0.0129
BATCH_STEP_MS = (0.0083, 0.0052)   # a + b N


def step_cost_ms(n: int, single_ms: float = SINGLE_STEP_MS, batch_ms: tuple = BATCH_STEP_MS) -> float:
    """Modelled wall time (ms) of one physics step of a batch of ``n`` simulations."""
    return single_ms if n == 1 else batch_ms[0] + batch_ms[1] * n


def plan_batches(durations_s, single_ms: float = SINGLE_STEP_MS, batch_ms: tuple = BATCH_STEP_MS,
                 max_n: int = 256) -> list[list[int]]:
    """Partitions runs into batches that minimise the modelled wall time.

    A batch runs to its longest member, costing ``duration x step_cost_ms(n)``; runs are taken
    longest first and split into consecutive groups by dynamic programming (exact for this cost
    model, which only depends on a group's longest run and its size).

    Returns:
      lists of indices into ``durations_s``, longest runs first; a group of one is best run on
      the single path (:class:`SptaSimulation`).
    """
    d = np.asarray(durations_s, dtype=float)
    order = list(np.argsort(-d, kind="stable"))
    n = len(order)
    best = [0.0] + [math.inf] * n
    cut = [0] * (n + 1)
    for i in range(1, n + 1):
        for j in range(max(0, i - max_n), i):
            c = best[j] + d[order[j]] * step_cost_ms(i - j, single_ms, batch_ms)
            if c < best[i]:
                best[i], cut[i] = c, j
    groups = []
    i = n
    while i > 0:
        groups.append([int(k) for k in order[cut[i]:i]])
        i = cut[i]
    return groups[::-1]
