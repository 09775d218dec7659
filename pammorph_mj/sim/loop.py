"""The one simulation loop: every apparatus, one driver for one simulation and one for a batch.

MuJoCo owns the per-physics-step work (mechanics, and through the ``pammorph.pam`` actuator
plugin the valve, tube and chamber). Python runs only at control instants, a whole number
``sub`` of physics steps apart (:func:`pammorph_mj.control.loop_timing`)::

    k = 0, 1, ... physics steps since the start of the run; t = k dt
    at each control instant (k % sub == 0): the law (open-loop signal or controller) -> ctrl,
        on_control, then stop_when (from the second instant on) may end the run
    advance gcd(sub, record_every) steps in one mj_step(nstep=...) call; a row is recorded
    every record_every steps

**One time base.** The open-loop signal and the reference are functions of the time since the
start of the run, ``t = k dt``; the recorded ``time_s`` is MuJoCo's ``data.time``. The first
row is the state at the start (after ``mj_forward``): a run of ``n`` recording intervals has
``n + 1`` rows.

**Recording.** A row stores the raw MuJoCo fields the plant's channels read (``view_fields``);
the channels are evaluated once, vectorised over all rows, when the run ends (or fails). A
channel is a function of a state view whose arrays have the field's shape with leading axes
(one simulation: ``data.qpos``; rows x simulations when evaluated), indexed ``[..., i]``, so the
same function serves MjData, a batch and the recorded history. Channels must depend on the
state only (and on model fields that do not change during the run).

**One divergence policy.** After every ``mj_step`` call: a MuJoCo reset (MuJoCo resets the data
when it finds a non-finite or huge position, velocity or acceleration, and the clock goes back)
and the plant's own check (e.g. a PAM state outside its table); at every recorded row also
MuJoCo's warning counters and the finiteness of ``act``. The run then stops with
:class:`SimulationDiverged` giving the time, the plant's state and the history recorded so far
(``partial``); SIGINT/SIGTERM likewise give :class:`RunInterrupted` with the partial history.

A :class:`Plant` describes an apparatus to the loop without owning a loop. :func:`run` drives
one ``MjData``; :func:`run_batch` drives a ``mujoco.batch.Batch`` of N simulations of one model
behind the same arguments (per-simulation signals or a vectorised controller), one
``Batch.rollout`` per control period, so no Python runs per physics step there either and a
batch run equals N single runs bit for bit.
"""

from __future__ import annotations

import dataclasses
import math
from typing import Callable, Mapping, Protocol, Sequence

import mujoco
import mujoco.batch
import numpy as np

from pammorph_mj.control import loop_timing
from pammorph_mj.core.errors import ParameterError, RunInterrupted, SimulationDiverged, interrupted
from pammorph_mj.core.validation import check_range

BAD_WARNINGS = (mujoco.mjtWarning.mjWARN_BADQACC, mujoco.mjtWarning.mjWARN_BADQVEL,
                mujoco.mjtWarning.mjWARN_BADQPOS)

#: MjData fields a plant's channels may read (the default ``view_fields``).
VIEW_FIELDS = ("qpos", "qvel", "act", "act_dot", "ctrl", "actuator_force", "actuator_length",
               "actuator_velocity", "ten_length", "ten_velocity", "sensordata", "plugin_state")


class Plant(Protocol):
    """What the loop needs to know of an apparatus (an adapter over its model).

    Attributes:
      model: the compiled model.
      channels: recorded name -> function(view) -> value per simulation (see the module doc).
      valve_actuators: indices of the actuators whose ``ctrl`` is the valve signal (V).
      default_control_dt_s: the apparatus's control period when the caller gives none.
      view_fields (optional): the MjData fields the channels read (default :data:`VIEW_FIELDS`).
      reference_name (optional): the name of the reference column (default ``reference``).
      apply_input (optional): ``apply_input(view, values (N,))`` writes the run's input signal
        into the state (default: ``ctrl`` of ``valve_actuators``), e.g. the skin's pressure.
    """

    model: mujoco.MjModel
    channels: Mapping[str, Callable]
    valve_actuators: Sequence[int]
    default_control_dt_s: float

    def measurement(self, view):
        """What a controller sees, per simulation (m)."""

    def check(self, view) -> str | None:
        """A failure message if the state left the model's valid range, else None."""

    def failure_state(self, view) -> dict:
        """Named state values (floats) to report with a failure, for one simulation."""


class History:
    """Time series of one run: ``time_s`` plus one 1-D array per channel, all of one length.

    Channels read as attributes (``h.p_pa``) or items (``h["p_pa"]``); ``fields`` names them in
    recording order. ``complete`` is False for the part of a run that failed.
    """

    def __init__(self, columns: Mapping[str, np.ndarray], complete: bool = True):
        lengths = {len(v) for v in columns.values()}
        if len(lengths) > 1:
            raise ParameterError(f"history columns differ in length: {sorted(lengths)}")
        self.columns = dict(columns)
        self.complete = complete

    @property
    def fields(self) -> tuple[str, ...]:
        return tuple(self.columns)

    def __getattr__(self, name):
        columns = self.__dict__.get("columns", {})
        if name in columns:
            return columns[name]
        raise AttributeError(f"history has no channel {name!r}; channels: {sorted(columns)}")

    def __getitem__(self, name):
        return self.columns[name]

    def __len__(self) -> int:
        return len(self.columns["time_s"])

    def last(self, duration_s: float) -> np.ndarray:
        """Boolean mask of the rows in the final ``duration_s``."""
        return self.time_s >= self.time_s[-1] - duration_s - 1e-12

    def tail(self, start_s: float) -> "History":
        """The rows at or after ``start_s``."""
        sel = self.time_s >= start_s - 1e-12
        return History({k: v[sel] for k, v in self.columns.items()}, self.complete)

    def head(self, n_rows: int) -> "History":
        """The first ``n_rows`` rows."""
        return History({k: v[:n_rows] for k, v in self.columns.items()}, self.complete)

    def as_dict(self) -> dict[str, np.ndarray]:
        return dict(self.columns)


@dataclasses.dataclass(frozen=True)
class Timing:
    """Control period and recording interval of a run, in physics steps."""

    dt_s: float
    sub: int            # physics steps per control period
    record_every: int   # physics steps per recorded row
    chunk: int          # physics steps per mj_step call: gcd(sub, record_every)
    n_steps: int


def timing(plant: Plant, duration_s: float, control_dt_s, controller, record_every: int) -> Timing:
    check_range("duration_s", duration_s, 0.0, 1e4)
    if isinstance(record_every, bool) or int(record_every) != record_every or record_every < 1:
        raise ParameterError(f"record_every={record_every!r} must be a positive whole number of physics steps")
    dt = float(plant.model.opt.timestep)
    _, sub = loop_timing(dt, control_dt_s, plant.default_control_dt_s, controller)
    record_every = int(record_every)
    return Timing(dt, sub, record_every, math.gcd(sub, record_every), int(round(duration_s / dt)))


def _law(valve, controller, reference, n: int):
    """The control-instant law: (t, measurement) -> (valve volts (n,), reference (n,))."""
    if (valve is None) == (controller is None):
        raise ParameterError("give exactly one of valve= (open loop) or controller= (closed loop)")
    if controller is not None and reference is None:
        raise ParameterError("a controller needs a reference (t -> measurement units)")
    nan = np.full(n, math.nan)

    def per_sim(fn, t):
        if isinstance(fn, (list, tuple)):
            if len(fn) != n:
                raise ParameterError(f"{len(fn)} signal functions for {n} simulations")
            return np.array([float(f(t)) for f in fn])
        v = np.asarray(fn(t), dtype=float)
        return np.full(n, float(v)) if v.ndim == 0 else np.broadcast_to(v, (n,))   # (the scalar case is per step)

    if controller is None:
        return lambda t, measurement: (per_sim(valve, t), nan)

    def closed(t, measurement):
        r = per_sim(reference, t)
        return np.asarray(controller.step(r, measurement), dtype=float).reshape(n), r
    return closed


class _Stacked:
    """Recorded raw fields (rows x simulations x dim) read like a state view."""

    def __init__(self, arrays: Mapping[str, np.ndarray]):
        self._arrays = arrays

    def __getattr__(self, name):
        arrays = self.__dict__["_arrays"]
        if name in arrays:
            return arrays[name]
        raise AttributeError(f"{name} is not recorded: add it to the plant's view_fields")


class _Recorder:
    """Rows of raw fields; :meth:`histories` evaluates the channels once, vectorised."""

    def __init__(self, plant: Plant, n_rows: int, n: int, sizes: Mapping[str, int]):
        self.plant, self.n = plant, n
        self.fields = tuple(getattr(plant, "view_fields", VIEW_FIELDS))
        self.raw = {f: np.empty((n_rows, n, sizes[f])) for f in self.fields}
        self.time = np.empty((n_rows, n))
        self.voltage = np.empty((n_rows, n))
        self.reference = np.empty((n_rows, n))
        self.i = 0
        self.rows = np.full(n, n_rows)   # rows kept per simulation (per-simulation durations)

    def sample(self, view, voltage, reference):
        """One row from a state view of one simulation (MjData) or of all (batch arrays)."""
        i = self.i
        for f in self.fields:   # multi-dimensional fields (flexvert_xpos) are stored flat
            self.raw[f][i] = np.reshape(getattr(view, f), (self.n, -1))
        self.time[i] = view.time
        self.voltage[i] = voltage
        self.reference[i] = reference
        self.i += 1

    def block(self, arrays: Mapping[str, np.ndarray], time, voltage, reference):
        """Several rows at once: arrays (rows, n, dim) per field, time (rows, n)."""
        i, j = self.i, self.i + len(time)
        for f in self.fields:
            self.raw[f][i:j] = np.reshape(arrays[f], (j - i, self.n, -1))
        self.time[i:j] = time
        self.voltage[i:j] = voltage
        self.reference[i:j] = reference
        self.i = j

    def histories(self, complete: bool) -> list[History]:
        k = self.i
        view = _Stacked({f: a[:k] for f, a in self.raw.items()})
        ref_name = getattr(self.plant, "reference_name", "reference")
        cols = {"time_s": self.time[:k], "voltage_v": self.voltage[:k], ref_name: self.reference[:k]}
        for name, fn in self.plant.channels.items():
            cols[name] = np.broadcast_to(np.asarray(fn(view), dtype=float), (k, self.n))
        return [History({name: np.array(v[:min(k, self.rows[j]), j]) for name, v in cols.items()}, complete)
                for j in range(self.n)]


def _sizes(model: mujoco.MjModel, data, fields) -> dict[str, int]:
    return {f: int(np.size(getattr(data, f)) // (1 if isinstance(data, mujoco.MjData) else data.qpos.shape[0]))
            for f in fields}


def _applier(plant: Plant, batch: bool):
    """``(view, values (N,)) -> None``: the plant's ``apply_input`` or ctrl of its valve actuators."""
    custom = getattr(plant, "apply_input", None)
    if custom is not None:
        return custom
    idx = list(plant.valve_actuators)
    if batch:
        def to_ctrl(view, values):
            view.ctrl[:, idx] = np.asarray(values)[:, None]
    elif len(idx) == 1:       # one valve (every apparatus): a scalar store, the cheapest
        i = idx[0]

        def to_ctrl(view, values):
            view.ctrl[i] = values[0]
    else:
        def to_ctrl(view, values):
            view.ctrl[idx] = values[0]
    return to_ctrl


def _row_failure(data: mujoco.MjData) -> str | None:
    """What is wrong with a state about to be recorded: MuJoCo's warnings, a non-finite act."""
    bad = _warnings(data)
    if bad:
        return "MuJoCo reported a bad state (" + ", ".join(bad) + ")"
    if data.act.size and not np.isfinite(data.act).all():
        return "non-finite act"
    return None


def _warnings(data: mujoco.MjData) -> list[str]:
    return [mujoco.mjtWarning(w).name for w in BAD_WARNINGS if data.warning[w].number]


def run(plant: Plant, data: mujoco.MjData, duration_s: float, valve: Callable[[float], float] | None = None, *,
        controller=None, reference: Callable[[float], float] | None = None,
        control_dt_s: float | None = None, record_every: int = 1,
        on_control: Callable[[mujoco.MjData], None] | None = None,
        stop_when: Callable[[mujoco.MjData], bool] | None = None) -> History:
    """Advances ``data`` by ``duration_s`` (from its current state) and records the plant's channels.

    Args:
      valve: open loop, t (s since the start of the run) -> valve signal (V).
      controller: closed loop: ``controller.step(reference, measurement) -> (1,)`` volts, called
        once per control period with ``plant.measurement(data)``.
      reference: t -> reference (the measurement's units), with ``controller``.
      control_dt_s: control period (default: the controller's ``pid.dt_s``, else the plant's).
      record_every: physics steps per recorded row.
      on_control: called with ``data`` at every control instant (scene frames, logging).
      stop_when: checked at every control instant after the first; True ends the run.
    Returns:
      History: ``time_s``, ``voltage_v``, the reference (nan in open loop) and the plant's channels.
    Raises:
      SimulationDiverged: see the module docstring; ``partial`` holds the history so far.
      RunInterrupted: SIGINT/SIGTERM during the run, with the partial history.
    """
    tm = timing(plant, duration_s, control_dt_s, controller, record_every)
    law = _law(valve, controller, reference, 1)
    m = plant.model
    fields = tuple(getattr(plant, "view_fields", VIEW_FIELDS))
    rec = _Recorder(plant, tm.n_steps // tm.record_every + 1, 1, _sizes(m, data, fields))
    for w in BAD_WARNINGS:
        data.warning[w].number = 0
    apply = _applier(plant, batch=False)
    dt = tm.dt_s

    def fail(message):
        raise SimulationDiverged(message, float(data.time), plant.failure_state(data),
                                 partial=rec.histories(complete=False)[0])

    voltage, ref = law(0.0, plant.measurement(data))
    apply(data, voltage)
    mujoco.mj_forward(m, data)
    message = plant.check(data)
    if message:
        fail(message)
    rec.sample(data, voltage[0], ref[0])
    k = 0
    try:
        while k < tm.n_steps:
            if k % tm.sub == 0:
                if k > 0:
                    voltage, ref = law(k * dt, plant.measurement(data))
                    apply(data, voltage)
                if on_control is not None:
                    on_control(data)
                if stop_when is not None and k > 0 and stop_when(data):
                    break
            n = min(tm.chunk, tm.n_steps - k)
            t_before = data.time
            mujoco.mj_step(m, data, nstep=n)
            k += n
            if data.time < t_before + (n - 0.5) * dt:     # MuJoCo reset the data: a bad state
                fail("MuJoCo reported a bad state (" + (", ".join(_warnings(data)) or "reset") + ")")
            message = plant.check(data) or (_row_failure(data) if k % tm.record_every == 0 else None)
            if message:
                fail(message)
            if k % tm.record_every == 0:
                rec.sample(data, voltage[0], ref[0])
    except KeyboardInterrupt as exc:   # SIGINT/SIGTERM: stop with what was recorded
        if isinstance(exc, RunInterrupted):
            raise
        raise interrupted(exc, data.time, plant.failure_state(data),
                          rec.histories(complete=False)[0]) from None
    return rec.histories(complete=True)[0]


class BatchView:
    """The live (nsim, ...) arrays of a ``mujoco.batch.Batch``, read by field name."""

    def __init__(self, batch, fields=("time", *VIEW_FIELDS)):
        self._arrays = {f: batch.bind(f) for f in fields}

    def __getattr__(self, name):
        arrays = self.__dict__.get("_arrays", {})
        if name in arrays:
            return arrays[name]
        raise AttributeError(name)


class _Row:
    """Simulation ``j`` of a batch view, read like one MjData."""

    def __init__(self, view, j):
        self._view, self._j = view, j

    def __getattr__(self, name):
        return getattr(self.__dict__["_view"], name)[self.__dict__["_j"]]


def _first_failing(plant: Plant, view, sims) -> int | None:
    """The first of ``sims`` (indices into a batch) whose own state the plant's check refuses."""
    for j in sims:
        if plant.check(_Row(view, int(j))):
            return int(j)
    return None


class _BatchGuard:
    """The failure checks of :func:`run_batch`, on the simulations still inside their own
    duration (``own_steps``): one that has ended keeps stepping (the batch runs to the longest)
    but its history is cut, and its later state is no failure."""

    def __init__(self, plant, view, rec, own_steps, dt_s):
        self.plant, self.view, self.rec, self.own_steps, self.dt_s = plant, view, rec, own_steps, dt_s

    def fail(self, message, sims):
        j = int(np.asarray(sims)[0])
        state = {"simulation": j, **self.plant.failure_state(_Row(self.view, j))}
        raise SimulationDiverged(message, float(self.view.time[j]), state,
                                 partial=self.rec.histories(complete=False))

    def check(self, k: int) -> np.ndarray:
        """The plant's check after ``k`` steps; returns the live simulations."""
        live = np.flatnonzero(self.own_steps >= k)
        if self.plant.check(self.view):
            j = _first_failing(self.plant, self.view, live)
            if j is not None:
                self.fail(self.plant.check(_Row(self.view, j)) or "the plant refused the state", [j])
        return live

    def after_block(self, k: int, t_before, nstep: int) -> None:
        live = self.check(k)
        view = self.view
        # a simulation whose warning counters rise stops stepping: its clock lags
        stalled = np.intersect1d(np.flatnonzero(view.time < t_before + (nstep - 0.5) * self.dt_s), live)
        if stalled.size:
            self.fail("MuJoCo reported a bad state (the simulation stopped stepping)", stalled)
        if view.act.size:
            bad = np.intersect1d(np.flatnonzero(~np.isfinite(view.act).all(axis=-1)), live)
            if bad.size:
                self.fail("non-finite act", bad)


def run_batch(plant: Plant, batch, duration_s: float, valve=None, *, controller=None, reference=None,
              control_dt_s: float | None = None, record_every: int = 1) -> list[History]:
    """N simulations of ``plant.model`` in a ``mujoco.batch.Batch``, from their current states.

    The arguments are those of :func:`run`, vectorised: ``valve`` is one function for all
    (returning a scalar or (N,)) or a list of N functions; ``controller`` steps N loops
    (``step(reference (N,), measurement (N,)) -> (N,)``); ``reference`` likewise. Between
    control instants one ``Batch.rollout`` call advances every simulation ``sub`` steps and
    records the fields after each, so a batch run equals N :func:`run` calls bit for bit. A
    simulation that diverges fails the whole call (``partial``: every history so far).

    ``duration_s`` may be (N,) per-simulation durations: every simulation runs to the longest
    and each history is cut at its own duration, so it equals a single run of that length
    (the simulations past their end keep stepping, unchecked: a state after its own end is no
    failure; their final MjData state is that of the
    longest duration).
    """
    fields = tuple(getattr(plant, "view_fields", VIEW_FIELDS))
    view = BatchView(batch, ("time", *fields, *(("ctrl",) if "ctrl" not in fields else ())))
    n = view.qpos.shape[0]
    durations = np.broadcast_to(np.asarray(duration_s, dtype=float), (n,)) if np.ndim(duration_s) == 0 \
        else np.asarray(duration_s, dtype=float)
    if durations.shape != (n,):
        raise ParameterError(f"duration_s must be a scalar or have shape ({n},), got {durations.shape}")
    for d_ in durations:
        check_range("duration_s", d_, 0.0, 1e4)
    tm = timing(plant, float(durations.max()), control_dt_s, controller, record_every)
    law = _law(valve, controller, reference, n)
    rec = _Recorder(plant, tm.n_steps // tm.record_every + 1, n, _sizes(plant.model, view, fields))
    rec.rows = np.array([int(round(d_ / tm.dt_s)) // tm.record_every + 1 for d_ in durations])
    apply = _applier(plant, batch=True)
    record = [mujoco.mjtState.mjSTATE_TIME, *fields]

    guard = _BatchGuard(plant, view, rec, np.array([int(round(d_ / tm.dt_s)) for d_ in durations]), tm.dt_s)
    own_steps = guard.own_steps

    batch.forward()
    voltage, ref = law(0.0, plant.measurement(view))
    apply(view, voltage)
    batch.forward()
    guard.check(0)
    rec.sample(view, voltage, ref)
    k = 0
    try:
        while k < tm.n_steps:
            if k % tm.sub == 0 and k > 0:
                voltage, ref = law(k * tm.dt_s, plant.measurement(view))
                apply(view, voltage)
            ends = own_steps[own_steps > k]   # a block also ends where a simulation's duration does
            nstep = min(tm.sub - k % tm.sub, tm.n_steps - k, int(ends.min()) - k if ends.size else tm.n_steps)
            t_before = view.time.copy()
            try:
                out = batch.rollout(nstep, record=record)
            except mujoco.batch.SimulationError as exc:
                guard.fail(f"MuJoCo raised: {exc}", exc.ids)
            rows = [j for j in range(nstep) if (k + j + 1) % tm.record_every == 0]
            if rows:
                rec.block({f: out[f][:, rows].swapaxes(0, 1) for f in fields},
                          out[mujoco.mjtState.mjSTATE_TIME][:, rows, 0].T, voltage, ref)
            k += nstep
            guard.after_block(k, t_before, nstep)
    except KeyboardInterrupt as exc:   # SIGINT/SIGTERM: stop with what was recorded
        if isinstance(exc, RunInterrupted):
            raise
        raise interrupted(exc, float(view.time[0]), plant.failure_state(_Row(view, 0)),
                          rec.histories(complete=False)) from None
    return rec.histories(complete=True)
