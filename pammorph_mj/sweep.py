"""``pammorph sweep``: one experiment run over a grid of its parameters, gathered into a table.

    pammorph sweep ID --grid KEY=V1,V2,... [--grid ...] [--quick] [--metric KEY ...]
                      [--workers N | --scheduler tcp://HOST:PORT | --serial] [--out DIR]
    pammorph sweep --file SWEEP.toml [...]

The grid is the Cartesian product of the value lists, in the order the keys are given (the last
key varies fastest). Each point is ``experiments.get(ID).run(quick, overrides)`` and is reduced
to one row of scalar figures from its ``summary``:

* numbers and booleans at the top level keep their key; inside nested dicts they get dotted
  keys (``fmc.fmc1.e2_kpa_eq27``);
* lists are skipped (``cases``-style lists of dicts included), and so are strings: a list item
  can still be asked for explicitly with an integer path segment, ``--metric e1_over_e0.0.e1_over_e0``;
* ``--metric KEY`` keeps only the columns equal to KEY or under it (``--metric fmc.fmc1``).

Outputs in ``--out`` (default ``runs/sweep-<ID>/``): ``sweep.csv`` and ``sweep.parquet`` with
the grid columns first, then the metric columns, then ``point_id``; ``sweep.json`` with the
sweep's definition; and ``points/<point_id>.json``, one file per finished point, holding its
overrides and its whole summary. The point id is a hash of the experiment id, the quick flag and
the complete parameter set of the point, so re-running an interrupted sweep with the same
arguments computes only the missing points (changing an experiment's code does not change the
hash: delete ``points/`` then). Rows follow the grid, never the order in which points finished,
and the wall time of a point is kept in its point file, not in the table, so the table is the
same whichever executor ran it.

A sweep file is TOML::

    experiment = "fmc-design"
    quick = true                      # optional
    metrics = ["fmc.fmc1"]            # optional
    [grid]
    angle_max_deg = [20.0, 30.0]
    n_angles = [5, 7]
"""

from __future__ import annotations

import argparse
import dataclasses
import hashlib
import itertools
import json
import math
import os
import sys
import time
import tomllib
from pathlib import Path
from typing import Any, Mapping, Sequence

from pammorph_mj.core.errors import ParameterError, PammorphError

EXECUTORS = ("serial", "process", "dask")
POINTS = "points"
POINT_ID = "point_id"
_FILE_KEYS = {"experiment", "quick", "metrics", "grid"}


class SweepIncomplete(PammorphError):
    """Some points of a sweep failed; the finished ones are kept and a re-run retries the rest.

    Attributes:
      failures: point id -> error message, in grid order.
    """

    def __init__(self, message: str, failures: dict[str, str]):
        super().__init__(message)
        self.failures = failures


@dataclasses.dataclass(frozen=True)
class SweepResult:
    """What :func:`run_sweep` wrote.

    Attributes:
      columns: column name -> values, one per grid point in grid order; grid columns first.
      grid_keys: the grid's parameter names, in column order.
      csv_path, parquet_path: the table files.
      out_dir: the sweep folder (``points/`` inside it).
      n_computed: points run by this call.
      n_reused: points read back from ``points/`` without running.
    """

    columns: dict[str, list]
    grid_keys: tuple[str, ...]
    csv_path: Path
    parquet_path: Path
    out_dir: Path
    n_computed: int
    n_reused: int

    @property
    def n_points(self) -> int:
        return len(next(iter(self.columns.values()))) if self.columns else 0

    def table(self):
        """The table as a ``pyarrow.Table``."""
        return _arrow_table(self.columns)


# ---------------------------------------------------------------------------------------------
# Grid and points


def parse_grid_option(item: str) -> tuple[str, list]:
    """Parses one ``--grid KEY=V1,V2,...`` option; each value in TOML value syntax.

    The value list is read as the TOML array ``[V1,V2,...]``, so strings with commas and arrays
    (``fmcs=["fmc1"],["fmc1","fmc2"]``) work; a list that is not valid TOML is split on commas
    and kept as bare strings.
    """
    key, sep, values = item.partition("=")
    key = key.strip()
    if not sep or not key or not values.strip():
        raise ParameterError(f"--grid expects KEY=V1,V2,..., got {item!r}")
    try:
        parsed = tomllib.loads(f"v = [{values}]")["v"]
    except tomllib.TOMLDecodeError:
        parsed = [v.strip() for v in values.split(",")]
    return key, parsed


def load_sweep_file(path: Path) -> dict[str, Any]:
    """Reads a sweep TOML file into ``{"experiment", "quick", "metrics", "grid"}`` (all optional)."""
    path = Path(path)
    try:
        with open(path, "rb") as fh:
            raw = tomllib.load(fh)
    except FileNotFoundError:
        raise ParameterError(f"sweep file {str(path)!r} does not exist") from None
    except tomllib.TOMLDecodeError as exc:
        raise ParameterError(f"sweep file {path.name}: {exc}") from None
    unknown = sorted(set(raw) - _FILE_KEYS)
    if unknown:
        raise ParameterError(f"sweep file {path.name}: unknown key {unknown[0]!r}; allowed: {sorted(_FILE_KEYS)}")
    grid = raw.get("grid", {})
    if not isinstance(grid, dict):
        raise ParameterError(f"sweep file {path.name}: [grid] must be a table of KEY = [values]")
    metrics = raw.get("metrics")
    if metrics is not None and not (isinstance(metrics, list) and all(isinstance(m, str) for m in metrics)):
        raise ParameterError(f"sweep file {path.name}: metrics must be a list of strings")
    if "quick" in raw and not isinstance(raw["quick"], bool):
        raise ParameterError(f"sweep file {path.name}: quick must be true or false")
    return {"experiment": raw.get("experiment"), "quick": raw.get("quick"), "metrics": metrics,
            "grid": dict(grid)}


def _check_grid(exp, grid: Mapping[str, Sequence], quick: bool) -> dict[str, list]:
    if not grid:
        raise ParameterError("grid is empty: give at least one KEY with a list of values")
    params = exp.parameters(quick)
    out = {}
    for key, values in grid.items():
        if key not in params:
            raise ParameterError(f"grid key {key!r} is not a parameter of {exp.id}; allowed: {sorted(params)}")
        if isinstance(values, (str, bytes)) or not isinstance(values, Sequence) or len(values) == 0:
            raise ParameterError(f"grid key {key!r} needs a non-empty list of values, got {values!r}")
        out[key] = list(values)
    return out


def grid_points(grid: Mapping[str, Sequence]) -> list[dict[str, Any]]:
    """The Cartesian product of the grid, as override dicts; the last key varies fastest."""
    keys = list(grid)
    return [dict(zip(keys, combo)) for combo in itertools.product(*(grid[k] for k in keys))]


def _canonical(value) -> str:
    return json.dumps(value, sort_keys=True, separators=(",", ":"), ensure_ascii=True)


def point_id(experiment_id: str, quick: bool, params: Mapping[str, Any]) -> str:
    """A stable 16-hex-digit id of one point: its experiment, quick flag and full parameters."""
    blob = _canonical({"experiment": experiment_id, "quick": bool(quick), "params": dict(params)})
    return hashlib.sha256(blob.encode()).hexdigest()[:16]


def _run_point(experiment_id: str, quick: bool, overrides: dict[str, Any]) -> dict[str, Any]:
    """Runs one point (in whichever process or worker the executor chose); returns JSON data."""
    os.environ.setdefault("MUJOCO_GL", "disable")
    from pammorph_mj import experiments
    from pammorph_mj.output.recording import to_jsonable

    t0 = time.perf_counter()
    result = experiments.get(experiment_id).run(quick=quick, overrides=overrides)
    wall = time.perf_counter() - t0
    return {"summary": to_jsonable(result.summary), "wall_time_s": wall}


def _write_point(path: Path, record: dict[str, Any]) -> None:
    tmp = path.with_suffix(".json.tmp")
    with open(tmp, "w") as fh:
        json.dump(record, fh, indent=1, sort_keys=True)
        fh.write("\n")
    os.replace(tmp, path)  # a point file is either complete or absent


def _read_point(path: Path, overrides: dict[str, Any]) -> dict[str, Any] | None:
    try:
        with open(path) as fh:
            record = json.load(fh)
    except (FileNotFoundError, json.JSONDecodeError):
        return None
    if not isinstance(record, dict) or "summary" not in record:
        return None
    if _canonical(record.get("overrides")) != _canonical(overrides):
        return None
    return record


# ---------------------------------------------------------------------------------------------
# Summary -> row


def flatten_summary(summary: Mapping[str, Any], prefix: str = "") -> dict[str, Any]:
    """Numbers and booleans of a summary, nested dicts joined with dots; lists and strings skipped."""
    out: dict[str, Any] = {}
    for key, value in summary.items():
        name = f"{prefix}{key}"
        if key == "notes" and not prefix:
            continue
        if isinstance(value, Mapping):
            out.update(flatten_summary(value, name + "."))
        elif _is_scalar(value):
            out[name] = value
    return out


def _is_scalar(value) -> bool:
    return value is None or isinstance(value, (bool, int, float))


def _lookup(summary, path: str):
    node = summary
    for part in path.split("."):
        if isinstance(node, Mapping) and part in node:
            node = node[part]
        elif isinstance(node, list) and part.lstrip("-").isdigit() and -len(node) <= int(part) < len(node):
            node = node[int(part)]
        else:
            raise KeyError(path)
    return node


def select_metrics(summary: Mapping[str, Any], metrics: Sequence[str] | None) -> dict[str, Any]:
    """The row of one point: every flattened scalar, or only those named by ``metrics``.

    A metric is a dotted path: to a scalar (list items by integer index), or to a dict whose
    flattened scalars are all kept. Raises ParameterError naming a metric that matches nothing.
    """
    if not metrics:
        return flatten_summary(summary)
    row: dict[str, Any] = {}
    for metric in metrics:
        try:
            node = _lookup(summary, metric)
        except KeyError:
            node = KeyError
        if isinstance(node, Mapping):
            row.update(flatten_summary(node, metric + "."))
        elif node is not KeyError and _is_scalar(node):
            row[metric] = node
        else:
            available = sorted(flatten_summary(summary))
            raise ParameterError(f"metric {metric!r} is not a number or dict in the summary; "
                                 f"available: {', '.join(available[:40])}"
                                 + (" ..." if len(available) > 40 else ""))
    return row


# ---------------------------------------------------------------------------------------------
# Executors


def _progress(total: int, initial: int, desc: str, enabled: bool):
    from tqdm import tqdm
    return tqdm(total=total, initial=initial, desc=desc, unit="pt", disable=not enabled,
                file=sys.stderr, dynamic_ncols=True)


def _execute(todo: list[tuple[str, dict]], experiment_id: str, quick: bool, executor: str,
             workers: int | None, scheduler, on_done, on_fail):
    """Runs ``todo`` [(point id, overrides)], calling on_done(pid, data) / on_fail(pid, exc)."""
    if executor == "serial":
        for pid, ov in todo:
            try:
                data = _run_point(experiment_id, quick, ov)
            except Exception as exc:  # noqa: BLE001 - recorded, the sweep goes on
                on_fail(pid, exc)
            else:
                on_done(pid, data)
        return
    if executor == "process":
        import multiprocessing
        from concurrent.futures import ProcessPoolExecutor, as_completed
        # forkserver, not fork: the parent may hold threads (a dask client, BLAS, MuJoCo pools)
        # that a forked child would inherit in an unknown state.
        methods = multiprocessing.get_all_start_methods()
        ctx = multiprocessing.get_context("forkserver" if "forkserver" in methods else "spawn")
        with ProcessPoolExecutor(max_workers=workers, mp_context=ctx) as pool:
            futures = {pool.submit(_run_point, experiment_id, quick, ov): pid for pid, ov in todo}
            try:
                for fut in as_completed(futures):
                    exc = fut.exception()
                    if exc is not None:
                        on_fail(futures[fut], exc)
                    else:
                        on_done(futures[fut], fut.result())
            except BaseException:
                for fut in futures:
                    fut.cancel()
                raise
        return
    # dask
    import distributed
    own_client = not isinstance(scheduler, distributed.Client)
    if own_client:
        addr = scheduler.scheduler_address if hasattr(scheduler, "scheduler_address") else scheduler
        client = distributed.Client(addr)
    else:
        client = scheduler
    try:
        futures = {}
        for pid, ov in todo:
            fut = client.submit(_run_point, experiment_id, quick, ov, key=f"pammorph-{experiment_id}-{pid}",
                                pure=False)
            futures[fut] = pid
        try:
            for fut in distributed.as_completed(list(futures)):
                if fut.status == "error":
                    on_fail(futures[fut], fut.exception())
                else:
                    on_done(futures[fut], fut.result())
        except BaseException:
            client.cancel(list(futures))
            raise
    finally:
        if own_client:
            client.close()


# ---------------------------------------------------------------------------------------------
# Table writers


def _column_values(values: list) -> list:
    present = [v for v in values if v is not None]
    if present and all(isinstance(v, bool) for v in present):
        return values
    if present and all(isinstance(v, int) and not isinstance(v, bool) for v in present):
        return values
    if all(v is None or isinstance(v, (bool, int, float)) for v in values):
        return [None if v is None else float(v) for v in values]
    return [None if v is None else (v if isinstance(v, str) else _canonical(v)) for v in values]


def _grid_column(values: list) -> list:
    """Grid values as table cells: scalars stay, arrays and tables become canonical JSON text."""
    if all(_is_scalar(v) or isinstance(v, str) for v in values):
        kinds = {type(v) for v in values if v is not None}
        if len(kinds) <= 1 or kinds <= {int, float}:
            return _column_values(values)
    return [v if isinstance(v, str) else _canonical(v) for v in values]


def _arrow_table(columns: dict[str, list]):
    import pyarrow as pa
    return pa.table({name: pa.array(vals) for name, vals in columns.items()})


def _csv_cell(value) -> str:
    if value is None:
        return ""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, float):
        return repr(value) if math.isfinite(value) else ""
    return str(value)


def _write_csv(columns: dict[str, list], path: Path) -> Path:
    import csv
    names = list(columns)
    n = len(columns[names[0]]) if names else 0
    with open(path, "w", newline="") as fh:
        writer = csv.writer(fh, lineterminator="\n")
        writer.writerow(names)
        for i in range(n):
            writer.writerow([_csv_cell(columns[c][i]) for c in names])
    return path


# ---------------------------------------------------------------------------------------------
# Public entry point


def run_sweep(experiment_id: str, grid: Mapping[str, Sequence], quick: bool = False,
              out_dir: Path | str | None = None, executor: str = "process", workers: int | None = None,
              scheduler=None, metrics: Sequence[str] | None = None, progress: bool = False) -> SweepResult:
    """Runs ``experiment_id`` at every point of ``grid`` and writes the table.

    Args:
      experiment_id: an id of the catalogue.
      grid: parameter key -> non-empty list of values; every key a [params] key of the definition.
      quick: apply the definition's [quick] overrides first (the grid overrides them).
      out_dir: the sweep folder; default ``runs/sweep-<experiment_id>``.
      executor: "serial" (this process), "process" (a ProcessPoolExecutor of ``workers``) or
        "dask" (a distributed cluster at ``scheduler``).
      workers: process pool size (default: the number of CPUs); ignored otherwise.
      scheduler: for "dask": an address ``tcp://HOST:PORT``, a ``distributed.Client`` or a
        cluster object with ``scheduler_address``.
      metrics: dotted summary paths to keep (see :func:`select_metrics`); default all scalars.
        They are applied to the stored summaries after the points ran, so a misspelt metric
        costs no recomputation: fix it and re-run.
      progress: show a tqdm bar on stderr.

    Returns:
      A :class:`SweepResult`; the table has one row per grid point in grid order.

    Raises:
      ParameterError: unknown experiment, grid key, executor, worker count or metric.
      SweepIncomplete: some points raised; the others are kept in ``points/``.
    """
    from pammorph_mj import experiments

    if executor not in EXECUTORS:
        raise ParameterError(f"executor {executor!r} is not one of {list(EXECUTORS)}")
    if workers is not None and (not isinstance(workers, int) or isinstance(workers, bool) or workers < 1):
        raise ParameterError(f"workers={workers!r} must be an integer >= 1")
    if executor == "dask" and scheduler is None:
        raise ParameterError("executor 'dask' needs scheduler (an address tcp://HOST:PORT)")
    exp = experiments.get(experiment_id)
    grid = _check_grid(exp, grid, quick)
    metrics = list(metrics) if metrics else None
    out_dir = Path(out_dir) if out_dir is not None else Path("runs") / f"sweep-{experiment_id}"
    points_dir = out_dir / POINTS
    points_dir.mkdir(parents=True, exist_ok=True)

    base = exp.parameters(quick)
    overrides = grid_points(grid)
    pids = [point_id(experiment_id, quick, {**base, **ov}) for ov in overrides]
    records: dict[str, dict] = {}
    todo: dict[str, dict] = {}
    for pid, ov in zip(pids, overrides):
        if pid in records or pid in todo:
            continue
        rec = _read_point(points_dir / f"{pid}.json", ov)
        if rec is not None:
            records[pid] = rec
        else:
            todo[pid] = ov
    n_reused = len(records)
    by_pid = dict(zip(pids, overrides))
    failures: dict[str, str] = {}

    with open(out_dir / "sweep.json", "w") as fh:
        json.dump({"experiment": experiment_id, "quick": bool(quick), "grid": grid, "metrics": metrics,
                   "n_points": len(overrides)}, fh, indent=2)
        fh.write("\n")

    bar = _progress(len(set(pids)), n_reused, f"sweep {experiment_id}", progress)

    def on_done(pid, data):
        rec = {"experiment": experiment_id, "quick": bool(quick), "overrides": by_pid[pid], **data}
        _write_point(points_dir / f"{pid}.json", rec)
        records[pid] = rec
        bar.update(1)

    def on_fail(pid, exc):
        failures[pid] = f"{type(exc).__name__}: {exc}"
        bar.update(1)

    try:
        if todo:
            _execute(list(todo.items()), experiment_id, quick, executor, workers, scheduler, on_done, on_fail)
    finally:
        bar.close()

    if failures:
        ordered = {pid: failures[pid] for pid in dict.fromkeys(pids) if pid in failures}
        first = next(iter(ordered))
        raise SweepIncomplete(
            f"sweep {experiment_id}: {len(ordered)} of {len(set(pids))} points failed; first "
            f"{_canonical(by_pid[first])}: {ordered[first]}; the {len(records)} finished points are "
            f"kept in {points_dir}, re-run to retry the rest", ordered)

    rows = [select_metrics(records[pid]["summary"], metrics) for pid in pids]
    metric_names = list(dict.fromkeys(k for row in rows for k in row if k not in grid and k != POINT_ID))
    columns: dict[str, list] = {k: _grid_column([ov[k] for ov in overrides]) for k in grid}
    for name in metric_names:
        columns[name] = _column_values([row.get(name) for row in rows])
    columns[POINT_ID] = list(pids)

    import pyarrow.parquet as pq
    csv_path = _write_csv(columns, out_dir / "sweep.csv")
    parquet_path = out_dir / "sweep.parquet"
    pq.write_table(_arrow_table(columns), parquet_path)
    return SweepResult(columns, tuple(grid), csv_path, parquet_path, out_dir,
                       len(records) - n_reused, n_reused)


# ---------------------------------------------------------------------------------------------
# CLI


def add_sweep_parser(subparsers) -> argparse.ArgumentParser:
    """Adds the ``sweep`` subcommand to an argparse subparsers object; returns its parser."""
    p = subparsers.add_parser("sweep", help="run one experiment over a parameter grid into a table")
    p.add_argument("id", nargs="?", default=None, help="experiment id (or 'experiment' in --file)")
    p.add_argument("--file", type=Path, default=None, help="sweep TOML file: experiment, quick, metrics, [grid]")
    p.add_argument("--grid", action="append", default=[], metavar="KEY=V1,V2,...",
                   help="one grid axis; values in TOML syntax (repeat for more axes)")
    p.add_argument("--metric", action="append", default=[], metavar="KEY",
                   help="keep only this dotted summary key or subtree (repeatable)")
    p.add_argument("--quick", action="store_true", help="start from the definition's [quick] parameters")
    p.add_argument("--out", type=Path, default=None, help="output folder (default runs/sweep-ID)")
    p.add_argument("--workers", type=int, default=None, help="process pool size (default: CPU count)")
    p.add_argument("--scheduler", default=None, metavar="tcp://HOST:PORT",
                   help="run the points on this Dask distributed scheduler")
    p.add_argument("--serial", action="store_true", help="run the points one by one in this process")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    return p


def main_sweep(args: argparse.Namespace) -> int:
    """Runs ``pammorph sweep`` from parsed arguments; prints where the table went; returns 0."""
    spec = load_sweep_file(args.file) if args.file is not None else {"grid": {}}
    experiment_id = args.id or spec.get("experiment")
    if not experiment_id:
        raise ParameterError("sweep needs an experiment id (argument ID or 'experiment' in --file)")
    if args.id and spec.get("experiment") and spec["experiment"] != args.id:
        raise ParameterError(f"experiment {args.id!r} differs from {spec['experiment']!r} in {args.file}")
    grid = dict(spec.get("grid") or {})
    for item in args.grid:
        key, values = parse_grid_option(item)
        grid[key] = values
    if args.serial and args.scheduler:
        raise ParameterError("--serial and --scheduler exclude each other")
    executor = "serial" if args.serial else ("dask" if args.scheduler else "process")
    metrics = list(args.metric) or spec.get("metrics")
    quick = bool(args.quick or spec.get("quick"))
    t0 = time.perf_counter()
    res = run_sweep(experiment_id, grid, quick=quick, out_dir=args.out, executor=executor,
                    workers=args.workers, scheduler=args.scheduler, metrics=metrics,
                    progress=not args.no_progress)
    print(f"sweep {experiment_id}: {res.n_points} points ({res.n_computed} run, {res.n_reused} reused), "
          f"{len(res.columns) - len(res.grid_keys) - 1} metrics -> {res.csv_path}, {res.parquet_path} "
          f"({time.perf_counter() - t0:.1f} s)")
    return 0
