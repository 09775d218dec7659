"""What a run that did not finish leaves behind: an ExperimentResult made of its partial work.

A run loop that diverges raises :class:`~pammorph_mj.core.errors.SimulationDiverged` and one that is
interrupted raises :class:`~pammorph_mj.core.errors.RunInterrupted`; both carry ``partial``, the
history recorded so far (a dataclass of equal-length arrays, or a list of them for a batch), and
the time and state of the failure. :func:`failure_result` turns that into a result the usual
writers handle: one ``partial*.csv`` per history, a plot of it, and a summary with
``"complete": false`` and a ``failure`` record. It reports no figure it did not compute.
"""

from __future__ import annotations

import dataclasses
from typing import Any, Mapping

import numpy as np

from pammorph_mj.output.results import TIME, ExperimentResult, Figure, Line, Panel, Table

_MAX_PANELS = 6


def _tables_of(partial) -> list[Table]:
    items = partial if isinstance(partial, (list, tuple)) else [partial]
    tables = []
    for i, item in enumerate(items):
        if item is None:
            continue
        if dataclasses.is_dataclass(item):
            cols = {f.name: getattr(item, f.name) for f in dataclasses.fields(item)}
        elif isinstance(item, Mapping):
            cols = dict(item)
        elif isinstance(getattr(item, "columns", None), Mapping):   # a sim.loop.History
            cols = dict(item.columns)
        else:
            continue
        arrays = {k: np.asarray(v, dtype=float) for k, v in cols.items()
                  if isinstance(v, (np.ndarray, list, tuple)) and np.ndim(v) == 1}
        lengths = {len(v) for v in arrays.values()}
        if not arrays or len(lengths) != 1:
            continue
        name = "partial" if len(items) == 1 else f"partial_{i}"
        tables.append(Table(name, arrays))
    return tables


def _figure(table: Table) -> Figure | None:
    if TIME not in table.columns or len(table) == 0:
        return None
    ys = [c for c in table.columns if c != TIME and np.any(np.isfinite(table.columns[c]))][:_MAX_PANELS]
    if not ys:
        return None
    panels = tuple(Panel(y, "time (s)", y, (Line(table.name, TIME, y),)) for y in ys)
    return Figure(table.name, f"{table.name}: recorded until the failure", panels, ncols=2)


def failure_result(experiment_id: str, exc: BaseException, kind: str,
                   params: Mapping[str, Any] | None = None, wall_time_s: float | None = None) -> ExperimentResult:
    """The result of a run that ended with ``exc`` ("diverged" or "interrupted")."""
    tables = _tables_of(getattr(exc, "partial", None))
    figures = [f for f in (_figure(t) for t in tables) if f is not None]
    failure = {"kind": kind, "error": type(exc).__name__, "message": str(exc) or kind}
    if getattr(exc, "time_s", None) is not None:
        failure["time_s"] = float(exc.time_s)
    if getattr(exc, "state", None):
        failure["state"] = dict(exc.state)
    summary: dict[str, Any] = {"experiment": experiment_id, "complete": False, "failure": failure,
                               "partial_tables": [t.name for t in tables],
                               "partial_samples": [len(t) for t in tables]}
    if params is not None:
        summary["parameters"] = dict(params)
    if wall_time_s is not None:
        summary["wall_time_s"] = wall_time_s
    notes = [f"This run did not finish ({kind}): only the history recorded up to the failure is kept; "
             "no figure of the experiment's summary was computed."]
    if not tables:
        notes.append("The failure happened outside a recorded simulation run: there is no partial history.")
    return ExperimentResult(experiment_id, tables, figures, summary, notes=notes)
