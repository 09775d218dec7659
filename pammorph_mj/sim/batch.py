"""N SPTA simulations of one model stepped together by ``mujoco.batch.Batch``.

The callback path (:class:`pammorph_mj.sim.coupling.SptaSimulation`) computes the PAM and spring
forces and advances the pneumatics inside ``mjcb_control``. A batch refuses Python callbacks
(SPEC §3), so here the same sequence runs in numpy between batch steps, for all N at once:

1. after ``Batch.step(nstep=1, stage=mjSTAGE_VEL)`` the tendon lengths and velocities describe
   the state the next forces are computed from (what ``mjcb_control`` sees inside ``mj_step``);
2. PAM table F, V, dV/deps at (P_n, eps) and the spring tension at x, written to ``ctrl``;
3. one :class:`~pammorph_mj.physics.pneumatics.PneumaticLine` with ``n = N`` advances P_n -> P_{n+1}
   (Eq. 4, dV/dt = dV/deps deps/dt);
4. ``Batch.step`` integrates Eq. 3 with those forces.

The valve signal is held over a control period (a whole number of physics steps); it comes
from a per-simulation open-loop signal, or from one vectorised
:class:`~pammorph_mj.control.DisplacementController` with ``n = N`` and per-simulation
references. Supply pressure and tube may differ per simulation; the mechanics are shared.

Equality with N single callback runs: the mechanics are bit-identical (``Batch`` equals a loop
of ``mj_step``), the PAM lookup and spring here repeat the callback path's scalar arithmetic
in numpy (same operations, same order), and the controller is elementwise. What differs is the
pneumatic line: for N = 1 it runs a plain-float path, for N > 1 a numpy path (same equations,
different order of operations, about 1e-16 relative per step). ``tests/test_batch.py`` states
the resulting tolerance.
"""

from __future__ import annotations

import dataclasses
import math
from typing import Callable, Sequence

import mujoco
import mujoco.batch
import numpy as np

from pammorph_mj import control as ctl
from pammorph_mj.physics import pneumatics as pn
from pammorph_mj.models import spta as spta_mod
from pammorph_mj.physics import spring
from pammorph_mj.models.spta import SptaPneumatics, load_spta_pneumatics
from pammorph_mj.sim.coupling import SptaHistory
from pammorph_mj.core.errors import ParameterError, SimulationDiverged
from pammorph_mj.core.units import psig_to_pa
from pammorph_mj.core.validation import check_range

_FIELDS = [f.name for f in dataclasses.fields(SptaHistory)]
_BAD_WARNINGS = (mujoco.mjtWarning.mjWARN_BADQACC, mujoco.mjtWarning.mjWARN_BADQVEL,
                 mujoco.mjtWarning.mjWARN_BADQPOS)


class PamLookup:
    """Vectorised F, V, dV/deps of a :class:`~pammorph_mj.physics.pam.PamTable`, (N,) in, (N,) out.

    The arithmetic of ``PamTable.lookup`` (the callback path's scalar hot path) in numpy,
    operation for operation, so that a batch gives the callback path's numbers bit for bit.
    """

    def __init__(self, table):
        p, e = np.asarray(table.p_pa, float), np.asarray(table.eps, float)
        self.table = table
        self.p_grid, self.e_grid = p, e
        self.p0, self.p1, self.e0, self.e1 = float(p[0]), float(p[-1]), float(e[0]), float(e[-1])
        self.np_, self.ne = p.size, e.size
        self.uniform = bool(np.allclose(np.diff(p), p[1] - p[0], rtol=1e-9, atol=0.0)
                            and np.allclose(np.diff(e), e[1] - e[0], rtol=1e-9, atol=0.0))
        self.inv_dp = float((p.size - 1) / (p[-1] - p[0]))
        self.inv_de = float((e.size - 1) / (e[-1] - e[0]))
        # (np_ * ne, 3): F, V, dV per grid node, flat index i * ne + j
        self.fvd = np.stack([table.force_n, table.volume_m3, table.dvolume_deps_m3], axis=-1).reshape(-1, 3)

    def __call__(self, p_pa: np.ndarray, eps: np.ndarray):
        """(force_n, volume_m3, dvolume_deps_m3), each (N,). Raises ParameterError outside the table."""
        bad_p = ~((p_pa >= self.p0) & (p_pa <= self.p1))
        if bad_p.any():
            k = int(np.flatnonzero(bad_p)[0])
            raise ParameterError(f"p_pa={p_pa[k]!r} (simulation {k}) is outside the table range "
                                 f"[{self.p0:g}, {self.p1:g}]")
        bad_e = ~((eps >= self.e0) & (eps <= self.e1))
        if bad_e.any():
            k = int(np.flatnonzero(bad_e)[0])
            raise ParameterError(f"eps={eps[k]!r} (simulation {k}) is outside the table range "
                                 f"[{self.e0:g}, {self.e1:g}]")
        ne = self.ne
        if self.uniform:
            fp = (p_pa - self.p0) * self.inv_dp
            fe = (eps - self.e0) * self.inv_de
            i = np.minimum(fp.astype(np.int64), self.np_ - 2)   # int() truncates; fp >= 0
            j = np.minimum(fe.astype(np.int64), ne - 2)
            wp = fp - i
            we = fe - j
        else:
            pl, el = self.p_grid, self.e_grid
            i = np.clip(np.searchsorted(pl, p_pa, side="right") - 1, 0, self.np_ - 2)
            j = np.clip(np.searchsorted(el, eps, side="right") - 1, 0, ne - 2)
            wp = (p_pa - pl[i]) / (pl[i + 1] - pl[i])
            we = (eps - el[j]) / (el[j + 1] - el[j])
        k00 = i * ne + j
        k10 = k00 + ne
        t = self.fvd
        a00 = ((1.0 - wp) * (1.0 - we))[:, None]
        a01 = ((1.0 - wp) * we)[:, None]
        a10 = (wp * (1.0 - we))[:, None]
        a11 = (wp * we)[:, None]
        out = a00 * t[k00] + a01 * t[k00 + 1] + a10 * t[k10] + a11 * t[k10 + 1]
        return out[:, 0], out[:, 1], out[:, 2]


def spring_tension_like_scalar(extension_m: np.ndarray, curve: spring.SpringCurve) -> np.ndarray:
    """Spring tension (N) for (N,) extensions with the arithmetic of ``Spta.spring_force_scalar``.

    The same three pieces as :func:`pammorph_mj.physics.spring.spring_force`, evaluated as the callback
    path's hot path evaluates them (so that batch and callback agree bit for bit).
    """
    k1, k2, s1, s2 = curve.k_initial_n_per_m, curve.k_final_n_per_m, curve.knee_start_m, curve.knee_end_m
    a = 0.5 * (k2 - k1) / (s2 - s1)
    f2 = curve.force_at_knee_end_n
    s = extension_m
    u = s - s1
    knee = k1 * s1 + k1 * u + a * u * u
    return np.where(s <= 0.0, 0.0, np.where(s <= s1, k1 * s, np.where(s <= s2, knee, f2 + k2 * (s - s2))))


def _per_sim(value, n: int, name: str) -> np.ndarray:
    arr = np.asarray(value, dtype=float)
    if arr.ndim == 0:
        return np.full(n, float(arr))
    if arr.shape != (n,):
        raise ParameterError(f"{name} must be a scalar or have shape ({n},), got {arr.shape}")
    return arr.astype(float, copy=True)


def _signal(fn, n: int, name: str) -> Callable[[float], np.ndarray]:
    """t -> (N,) from a callable returning (N,) / a scalar, or from a sequence of N callables."""
    if fn is None:
        return None
    if callable(fn):
        return lambda t: _per_sim(fn(t), n, name)
    fns = list(fn)
    if len(fns) != n:
        raise ParameterError(f"{name}: need {n} signal functions, got {len(fns)}")
    return lambda t: np.array([float(f(t)) for f in fns])


class SptaBatch:
    """N SPTA simulations (one MuJoCo model) with vectorised pneumatics and control.

    Args:
      n: number of simulations.
      supply_pa: regulator pressure(s), absolute: a scalar or (N,).
      spta: a compiled :class:`~pammorph_mj.models.spta.Spta` (default from the package data).
      pneumatic_params: shared valve/orifice/chamber parameters (default ``pn.load_params()``).
      plumbing: tube and timing choices (default ``spta_pneumatics.toml``).
      tubes: one :class:`pn.Tube` for all, or N (default ``plumbing.tube()``).
      supplies: N :class:`pn.Supply` (overrides ``supply_pa``).
      physics_dt_s: overrides the model timestep.
      nthread: threads of the ``mujoco.batch.Batch`` (0: one per CPU).
    """

    def __init__(self, n: int, supply_pa=psig_to_pa(90.0), *, spta: spta_mod.Spta | None = None,
                 pneumatic_params: pn.PneumaticParams | None = None, plumbing: SptaPneumatics | None = None,
                 tubes: pn.Tube | Sequence[pn.Tube] | None = None, supplies: Sequence[pn.Supply] | None = None,
                 physics_dt_s: float | None = None, nthread: int = 1, persistent: bool = True):
        if isinstance(n, bool) or int(n) != n or n < 1:
            raise ParameterError(f"n={n!r} must be a positive integer")
        self.n = int(n)
        self.plumbing = plumbing if plumbing is not None else load_spta_pneumatics()
        self.spta = spta if spta is not None else spta_mod.Spta()
        dt = physics_dt_s if physics_dt_s is not None else self.plumbing.physics_dt_s
        if dt is not None and float(dt) != float(self.spta.model.opt.timestep):
            check_range("physics_dt_s", dt, 1e-7, 1e-3)
            self.spta = spta_mod.Spta(self.spta.params)   # never change a caller's model
            self.spta.model.opt.timestep = float(dt)
        self.model = self.spta.model
        self.dt = float(self.model.opt.timestep)
        self.pneumatic_params = pneumatic_params if pneumatic_params is not None else pn.load_params()
        self.tubes = tubes if tubes is not None else self.plumbing.tube()
        if supplies is None:
            supplies = [pn.Supply(float(p)) for p in _per_sim(supply_pa, self.n, "supply_pa")]
        self.supplies = list(supplies)
        self.line = pn.PneumaticLine(self.pneumatic_params, self.tubes, self.supplies, self.dt, n=self.n, port=2)
        self.batch = mujoco.batch.Batch(self.model, self.n, nthread=nthread, persistent=persistent)
        sp = self.spta
        self._qpos = self.batch.bind("qpos")
        self._qvel = self.batch.bind("qvel")
        self._ctrl = self.batch.bind("ctrl")
        self._time = self.batch.bind("time")
        self._ten_length = self.batch.bind("ten_length")
        self._ten_velocity = self.batch.bind("ten_velocity")
        self._lookup = PamLookup(sp.params.pam.table)
        self._curve = sp.params.spring
        self._s0 = sp.params.extension_at_zero_m
        self._spring_hi = float(self.model.actuator_ctrlrange[sp.spring_actuator_id, 1])
        home = sp.make_data("home")
        self.x_home_m = sp.plate_position(home)
        self.p_atm_pa = self.pneumatic_params.air.p_atm_pa
        self.reset()

    # state ---------------------------------------------------------------------------------
    def reset(self, p0_pa=None):
        """Back to t = 0: each plate at rest at the static equilibrium of its ``p0_pa`` (scalar
        or (N,), default atmospheric), PAM at that pressure, tube empty, valve at neutral."""
        sp = self.spta
        p0 = _per_sim(self.p_atm_pa if p0_pa is None else p0_pa, self.n, "p0_pa")
        self.batch.reset(keyframe=sp.home_key_id, stage=mujoco.mjtStage.mjSTAGE_NONE)
        cache = {}
        x = np.empty(self.n)
        f = np.empty(self.n)
        for k, p in enumerate(p0):
            if p not in cache:
                xk = spta_mod.static_equilibrium(float(p), sp.params)
                cache[p] = (xk, float(sp.params.pam.table.force(float(p), xk / sp.rest_length_m)))
            x[k], f[k] = cache[p]
        self._qpos[:, sp.qpos_adr] = x
        self._qvel[:] = 0.0
        self._ctrl[:, sp.pam_actuator_id] = f
        self._ctrl[:, sp.spring_actuator_id] = self._spring(x)
        self.batch.forward()
        eps = 1.0 - self._ten_length[:, sp.pam_tendon_id] / sp.rest_length_m
        vol0 = sp.params.pam.table.volume(p0, eps)
        self.line.reset(p0, vol0)
        self.voltage_v = np.full(self.n, self.pneumatic_params.valve.neutral_v)
        self._last = {"force_n": f.copy(), "spring_n": self._ctrl[:, sp.spring_actuator_id].copy(),
                      "volume_m3": np.asarray(vol0, float).copy(), "eps": eps,
                      "mdot_valve": np.zeros(self.n), "mdot_pam": np.zeros(self.n)}

    @property
    def pressure_pa(self) -> np.ndarray:
        return self.line.p.copy()

    def displacement_m(self) -> np.ndarray:
        return self._qpos[:, self.spta.qpos_adr] - self.x_home_m

    def _spring(self, x):
        f = spring_tension_like_scalar(self._s0 + x, self._curve)
        if np.any(f > self._spring_hi):
            k = int(np.flatnonzero(f > self._spring_hi)[0])
            raise ParameterError(f"spring force {f[k]:g} N at x = {x[k]:g} m (simulation {k}) exceeds the "
                                 f"actuator range [0, {self._spring_hi:g}] (plate beyond the PAM table's eps range)")
        return f

    def _apply_forces(self):
        """Forces of the current state written to ``ctrl``; returns (F, V, dV/dt)."""
        sp = self.spta
        tid = sp.pam_tendon_id
        eps = 1.0 - self._ten_length[:, tid] / sp.rest_length_m
        f, v, dv = self._lookup(self.line.p, eps)
        fs = self._spring(self._qpos[:, sp.qpos_adr])
        self._ctrl[:, sp.pam_actuator_id] = f
        self._ctrl[:, sp.spring_actuator_id] = fs
        last = self._last
        last["force_n"], last["spring_n"], last["volume_m3"], last["eps"] = f, fs, v, eps
        return v, dv * (-self._ten_velocity[:, tid] / sp.rest_length_m)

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
        ``duration_s``: a scalar, or (N,) per-simulation durations: all run to the longest and
        each history is cut at its own duration (so it equals a single run of that length).
        As on the callback path, ``eps``, forces and volume of a sample are those the last step's
        forces were computed from (the state one step before ``x_m`` and ``p_pa``).

        Raises:
          SimulationDiverged: a non-finite state, a PAM state outside the table or a MuJoCo
            warning in any simulation (``state['simulation']`` names the first);
            ``partial`` holds the histories so far.
        """
        n, sp, dt = self.n, self.spta, self.dt
        if (valve is None) == (controller is None):
            raise ParameterError("give exactly one of valve= (open loop) or controller= (closed loop)")
        controllers = None
        if controller is not None:
            if reference is None:
                raise ParameterError("a controller needs a reference (t -> displacement in m)")
            controllers = [controller] if isinstance(controller, ctl.DisplacementController) else list(controller)
            if sum(c.n for c in controllers) != n:
                raise ParameterError(f"the controllers have n={[c.n for c in controllers]}, the batch n={n}")
            if len({c.pid.dt_s for c in controllers}) != 1:
                raise ParameterError("all controllers of a batch need the same dt_s")
            controller = controllers[0]
            bounds = np.cumsum([0] + [c.n for c in controllers])
        durations = _per_sim(duration_s, n, "duration_s")
        for d_ in durations:
            check_range("duration_s", d_, 0.0, 1e4)
        control_dt_s, sub = ctl.loop_timing(dt, control_dt_s, self.plumbing.control_dt_s,
                                            controller, record_every)
        valve_fn = _signal(valve, n, "valve")
        ref_fn = _signal(reference, n, "reference")
        steps_each = np.array([int(round(d_ / dt)) for d_ in durations])
        n_steps = int(steps_each.max())
        n_rec = n_steps // record_every + 1
        rec = {k: np.empty((n_rec, n)) for k in _FIELDS}
        qadr, tid = sp.qpos_adr, sp.pam_tendon_id
        ref_now = np.full(n, math.nan)
        b = self.batch
        line = self.line
        last = self._last
        stage_vel = mujoco.mjtStage.mjSTAGE_VEL

        def sample(i):
            x = self._qpos[:, qadr]
            r = {"time_s": self._time, "voltage_v": self.voltage_v, "p_pa": line.p, "x_m": x,
                 "displacement_m": x - self.x_home_m, "eps": last["eps"],
                 "pam_force_n": last["force_n"], "spring_force_n": last["spring_n"],
                 "volume_m3": last["volume_m3"], "mdot_valve_kg_s": last["mdot_valve"],
                 "mdot_pam_kg_s": last["mdot_pam"], "reference_m": ref_now}
            for key, v in r.items():
                rec[key][i] = v

        def histories(upto):
            out = []
            for s in range(n):
                m_s = min(upto, steps_each[s] // record_every + 1)
                out.append(SptaHistory(**{k: v[:m_s, s].copy() for k, v in rec.items()}))
            return out

        def fail(message, i_rec, sim=0):
            state = {"simulation": sim, "x_m": float(self._qpos[sim, qadr]), "p_pa": float(line.p[sim]),
                     "voltage_v": float(self.voltage_v[sim])}
            raise SimulationDiverged(message, float(self._time[sim]), state, partial=histories(i_rec))

        # first sample: forces of the current state (the callback path's mj_forward)
        b.forward(stage=stage_vel)
        if controller is None:
            self.voltage_v = valve_fn(0.0)
        try:
            self._apply_forces()
        except ParameterError as exc:
            fail(f"PAM state outside its table ({exc})", 0)
        sample(0)
        i_rec = 1
        for k in range(n_steps):
            if k % sub == 0:
                t = k * dt
                if controller is None:
                    self.voltage_v = valve_fn(t)
                else:
                    ref_now = ref_fn(t)
                    y = self._qpos[:, qadr] - self.x_home_m
                    if len(controllers) == 1:
                        self.voltage_v = controller.step(ref_now, y)
                    else:
                        self.voltage_v = np.concatenate([c.step(ref_now[lo:hi], y[lo:hi]) for c, lo, hi
                                                         in zip(controllers, bounds[:-1], bounds[1:])])
            try:
                vol, dvdt = self._apply_forces()
            except ParameterError as exc:
                fail(f"PAM state outside its table ({exc})", i_rec)
            try:
                flows = line.step(self.voltage_v, vol, dvdt)
            except SimulationDiverged as exc:
                fail(str(exc), i_rec, int(exc.state.get("element", 0)))
            last["mdot_valve"] = flows.valve_net
            last["mdot_pam"] = flows.chamber_net
            try:
                b.step(nstep=1, stage=stage_vel)
            except mujoco.batch.SimulationError as exc:
                fail(f"MuJoCo error ({exc})", i_rec, int(exc.ids[0]) if len(exc.ids) else 0)
            w = b.warning
            bad = np.zeros(n, dtype=bool)
            for wid in _BAD_WARNINGS:
                bad |= w[:, int(wid), 1] > 0
            if bad.any():
                fail("MuJoCo reported a bad state", i_rec, int(np.flatnonzero(bad)[0]))
            if (k + 1) % record_every == 0:
                sample(i_rec)
                i_rec += 1
        if not np.all(np.isfinite(rec["x_m"][:i_rec])):
            fail("non-finite plate position", i_rec)
        return histories(i_rec)


# --------------------------------------------------------------------------------------------
# Grouping runs of different durations into batches
# --------------------------------------------------------------------------------------------

# Wall time per physics step (ms) on the reference machine (bench/results.json, SPTA with the
# fv13 tube): one simulation on the plain-float path, and a batch of N on the numpy path,
# whose cost is nearly independent of N (the fv13 iteration's numpy overhead dominates).
SINGLE_STEP_MS = 0.30
BATCH_STEP_MS = (2.0, 0.01)   # a + b N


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
      the single (callback or N = 1) path.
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
