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
* ``model_parameters`` (the data files a point read) is kept in its point file, not in the table;
* ``--metric KEY`` keeps only the columns equal to KEY or under it (``--metric fmc.fmc1``).

Outputs in ``--out`` (default ``runs/sweep-<ID>/``): ``sweep.csv`` and ``sweep.parquet`` with
the grid columns first, then the metric columns, then ``point_id``; ``sweep.json`` with the
sweep's definition; and ``points/<point_id>.json``, one file per finished point, holding its
overrides and its whole summary. The point id is a hash of the experiment id, the quick flag and
the complete (checked) parameter set of the point, so re-running an interrupted sweep with the
same arguments computes only the missing points. A point file also carries the code version (a
hash of the package's sources and data, :func:`code_version`) and a digest of its own contents:
a file written by other code, or edited by hand, is recomputed. Rows follow the grid, never the
order in which points finished, and the wall time of a point is kept in its point file, not in
the table, so the table is the same (byte for byte) whichever executor ran it and however often
it was resumed.

Failures: every grid value is checked against the experiment's schema before any point runs. A
point that raises (a diverging simulation, a bug) is recorded as failed inside its worker and
sent back as data, so it never breaks the pool; a point whose worker process dies is retried
once alone in a fresh process. The others finish and are kept; the sweep then ends with
:class:`SweepIncomplete` (exit 3) naming the first failure, and a re-run retries only the failed
points. SIGINT/SIGTERM stop the pool and its workers (each worker also exits by itself within
about a second when the main process is gone). A Dask scheduler that cannot be reached within
``connect_timeout_s`` (default 10 s; whatever answers at the address, :mod:`pammorph_mj.core.scheduler`),
or that has no worker for ``worker_timeout_s`` (default 60 s), ends the sweep with one line. A
grid of more than :data:`CONFIRM_POINTS` points to run prints its size and an estimated time and
runs only with ``--yes``; that guard runs first, from the axes' lengths, before any point is
expanded. Options the chosen executor would ignore (``--workers`` with ``--serial`` or
``--scheduler``, the timeouts without ``--scheduler``) are refused.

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
from pammorph_mj.core import resources
from pammorph_mj.core import scheduler as dask_address
from pammorph_mj.output.recording import to_jsonable
from pammorph_mj.output.rundir import FolderLock, sync_dir, write_atomic

EXECUTORS = ("serial", "process", "dask")
POINTS = "points"
POINT_ID = "point_id"
_FILE_KEYS = {"experiment", "quick", "metrics", "grid"}
CONFIRM_POINTS = 64            # a grid with more points to run needs --yes
CONNECT_TIMEOUT_S = 10.0       # a Dask scheduler must answer within this
WORKER_TIMEOUT_S = 60.0        # a Dask scheduler without any worker for this long ends the sweep
# Rough wall time of one point (s) on one core of the 2-core development machine, for the
# --yes estimate only: (quick, full).
TYPICAL_POINT_S = {"cell-dynamic": (20.0, 120.0), "cell-static": (10.0, 30.0), "fixed-volume": (6.0, 60.0),
                   "fmc-design": (0.2, 0.5), "honeycomb-design": (0.2, 0.5), "skin-in-plane": (2.0, 10.0),
                   "skin-out-of-plane": (5.0, 60.0), "spta-closed-loop": (30.0, 300.0),
                   "spta-open-loop": (3.0, 30.0), "valve-char": (2.0, 10.0), "xframe": (5.0, 30.0)}


class SweepIncomplete(PammorphError):
    """Some points of a sweep failed; the finished ones are kept and a re-run retries the rest.

    Attributes:
      failures: point id -> error message, in grid order.
    """

    exit_status = 3

    def __init__(self, message: str, failures: dict[str, str]):
        super().__init__(message)
        self.failures = failures

    def __reduce__(self):
        return (type(self), (str(self), self.failures))


class SweepAborted(PammorphError):
    """The executor itself failed (scheduler unreachable, no workers); finished points are kept."""

    exit_status = 3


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
    except ValueError:   # an integer past Python's 4300-digit limit
        raise ParameterError(f"--grid {key}: a value has more than 4300 digits; give finite numbers") from None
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
        if key not in params and not key.startswith("model."):
            raise ParameterError(f"grid key {key!r} is not a parameter of {exp.id}; allowed: {sorted(params)} "
                                 "or a model parameter model.FILE.SECTION.KEY")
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


def code_version() -> str:
    """A 16-hex-digit hash of the package's sources and data (:func:`pammorph_mj.core.resources.code_version`).

    A point computed by other code carries another version and is recomputed."""
    return resources.code_version()


def _record_digest(record: Mapping[str, Any]) -> str:
    return hashlib.sha256(_canonical({k: v for k, v in record.items() if k != "digest"}).encode()).hexdigest()


def _init_worker(main_pid: int):
    """Pool/Dask worker start: leave SIGINT to the main process; exit when it is gone."""
    import signal
    import threading
    try:
        signal.signal(signal.SIGINT, signal.SIG_IGN)
    except ValueError:   # not the main thread (a threaded Dask worker): nothing to do
        pass
    if main_pid:
        parent = os.getppid()   # the main process, or the forkserver that exits with it

        def main_gone() -> bool:
            if os.getppid() != parent:
                return True
            try:
                os.kill(main_pid, 0)
            except ProcessLookupError:
                return True
            except PermissionError:
                return False
            try:   # killed but not yet reaped: a zombie still answers kill(pid, 0)
                with open(f"/proc/{main_pid}/stat") as fh:
                    return fh.read().rsplit(")", 1)[1].split()[0] in ("Z", "X")
            except (OSError, IndexError):
                return False

        def watch():
            while True:
                time.sleep(0.5)
                if main_gone():
                    os._exit(1)
        threading.Thread(target=watch, name="pammorph-orphan-watch", daemon=True).start()


def _run_point(experiment_id: str, quick: bool, overrides: dict[str, Any]) -> dict[str, Any]:
    """Runs one point (in whichever process or worker the executor chose); returns JSON data.

    Never raises for a failing point: the failure comes back as ``{"failure": {...}}``, plain
    data that crosses any process boundary."""
    os.environ.setdefault("MUJOCO_GL", "disable")
    t0 = time.perf_counter()
    try:
        from pammorph_mj import experiments   # the catalogue (~0.6 s): not when cli builds its parser from here
        result = experiments.get(experiment_id).run(quick=quick, overrides=overrides, option="--grid")
        return {"summary": to_jsonable(result.summary), "wall_time_s": time.perf_counter() - t0}
    except Exception as exc:  # noqa: BLE001 - recorded, the sweep goes on
        failure = {"error": type(exc).__name__, "message": " ".join(str(exc).split())}
        if getattr(exc, "time_s", None) is not None:
            failure["time_s"] = float(exc.time_s)
        return {"failure": failure, "wall_time_s": time.perf_counter() - t0}


def _write_point(path: Path, record: dict[str, Any]) -> None:
    record = {**record, "digest": _record_digest(record)}
    write_atomic(path, (json.dumps(record, indent=1, sort_keys=True) + "\n").encode())


def _read_point(path: Path, overrides: dict[str, Any], params: Mapping[str, Any] | None = None) -> dict[str, Any] | None:
    """A finished point's record, or None if absent, unreadable, tampered with, computed by other
    code or for other inputs."""
    try:
        with open(path) as fh:
            record = json.load(fh)
    except (OSError, UnicodeDecodeError, json.JSONDecodeError):
        return None
    if not isinstance(record, dict) or not isinstance(record.get("summary"), dict):
        return None
    if record.get("digest") != _record_digest(record):
        return None
    if record.get("code_version") != code_version():
        return None
    if _canonical(record.get("overrides")) != _canonical(overrides):
        return None
    if params is not None and _canonical(record.get("params")) != _canonical(dict(params)):
        return None
    return record


# ---------------------------------------------------------------------------------------------
# Summary -> row


def flatten_summary(summary: Mapping[str, Any], prefix: str = "") -> dict[str, Any]:
    """Numbers and booleans of a summary, nested dicts joined with dots; lists and strings skipped."""
    out: dict[str, Any] = {}
    for key, value in summary.items():
        name = f"{prefix}{key}"
        if key in ("notes", "model_parameters", "model_overrides") and not prefix:
            continue   # the point file keeps them; the grid columns name the overrides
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


def _failure(exc: BaseException, message: str | None = None) -> dict[str, Any]:
    return {"failure": {"error": type(exc).__name__, "message": message or " ".join(str(exc).split()) or repr(exc)}}


def _new_pool(workers):
    import multiprocessing
    from concurrent.futures import ProcessPoolExecutor
    # forkserver, not fork: the parent may hold threads (a dask client, BLAS, MuJoCo pools)
    # that a forked child would inherit in an unknown state.
    methods = multiprocessing.get_all_start_methods()
    ctx = multiprocessing.get_context("forkserver" if "forkserver" in methods else "spawn")
    return ProcessPoolExecutor(max_workers=workers, mp_context=ctx, initializer=_init_worker,
                               initargs=(os.getpid(),))


def _stop_pool(pool) -> None:
    """Cancels what has not started and ends every worker now (no waiting for running points)."""
    procs = list((getattr(pool, "_processes", None) or {}).values())
    pool.shutdown(wait=False, cancel_futures=True)
    for proc in procs:
        if proc.is_alive():
            proc.terminate()
    for proc in procs:
        proc.join(2.0)
        if proc.is_alive():
            proc.kill()
            proc.join(1.0)


def _execute_process(todo, experiment_id, quick, workers, on_result):
    from concurrent.futures import as_completed
    from concurrent.futures.process import BrokenProcessPool
    broken = []
    pool = _new_pool(workers)
    try:
        futures = {pool.submit(_run_point, experiment_id, quick, ov): (pid, ov) for pid, ov in todo}
        for fut in as_completed(futures):
            pid, ov = futures[fut]
            exc = fut.exception()
            if exc is None:
                on_result(pid, fut.result())
            elif isinstance(exc, BrokenProcessPool):
                broken.append((pid, ov))
            else:
                on_result(pid, _failure(exc))
    except BaseException:
        _stop_pool(pool)
        raise
    _stop_pool(pool) if broken else pool.shutdown(wait=True)
    # A worker died (killed, out of memory, a crash in native code) and took the pool with it:
    # the points it had not finished run again one at a time, so only the culprit fails.
    pool = None
    try:
        for pid, ov in broken:
            if pool is None:
                pool = _new_pool(1)
            try:
                data = pool.submit(_run_point, experiment_id, quick, ov).result()
            except BrokenProcessPool as exc:
                data = _failure(exc, "the worker process running this point died")
                _stop_pool(pool)
                pool = None
            on_result(pid, data)
    except BaseException:
        if pool is not None:
            _stop_pool(pool)
        raise
    if pool is not None:
        pool.shutdown(wait=True)


def _execute_dask(todo, experiment_id, quick, scheduler, on_result, connect_timeout_s, worker_timeout_s):
    import logging

    import distributed
    quiet = logging.getLogger("distributed")
    level = quiet.level
    quiet.setLevel(logging.CRITICAL)   # its reconnect chatter is not our one line
    own_client = not isinstance(scheduler, distributed.Client)
    addr = scheduler.scheduler_address if hasattr(scheduler, "scheduler_address") else scheduler
    try:
        if own_client:
            client = dask_address.connect(addr, connect_timeout_s)
        else:
            client = scheduler
            addr = getattr(client, "scheduler", None) and client.scheduler.address
        try:
            futures = {}
            for pid, ov in todo:
                fut = client.submit(_run_point, experiment_id, quick, ov, key=f"pammorph-{experiment_id}-{pid}",
                                    pure=False)
                futures[fut] = pid
            pending = set(futures)
            idle_since = None
            while pending:
                try:
                    done, pending = distributed.wait(pending, timeout=0.5, return_when="FIRST_COMPLETED")
                except TimeoutError:
                    done = set()
                for fut in done:
                    if fut.status == "finished":
                        on_result(futures[fut], fut.result())
                    else:
                        try:
                            exc = fut.exception()
                        except BaseException as err:  # noqa: BLE001 - cancelled, lost
                            exc = err
                        on_result(futures[fut], _failure(exc))
                if done or not pending:
                    continue
                try:
                    n_workers = len(client.scheduler_info().get("workers", {}))
                except (OSError, TimeoutError) as exc:
                    raise SweepAborted(f"lost the Dask scheduler {addr} ({type(exc).__name__}); "
                                       f"{len(pending)} points not run, the finished ones are kept") from None
                if n_workers:
                    idle_since = None
                elif idle_since is None:
                    idle_since = time.monotonic()
                elif time.monotonic() - idle_since > worker_timeout_s:
                    raise SweepAborted(f"the Dask scheduler {addr} has had no worker for {worker_timeout_s:g} s; "
                                       f"{len(pending)} points not run, the finished ones are kept; re-run to resume")
        except BaseException:
            try:
                client.cancel(list(futures))
            except Exception:  # noqa: BLE001 - the scheduler may be gone
                pass
            raise
        finally:
            if own_client:
                client.close(timeout=connect_timeout_s)
    finally:
        quiet.setLevel(level)


def _execute(todo: list[tuple[str, dict]], experiment_id: str, quick: bool, executor: str,
             workers: int | None, scheduler, on_result, connect_timeout_s: float = CONNECT_TIMEOUT_S,
             worker_timeout_s: float = WORKER_TIMEOUT_S):
    """Runs ``todo`` [(point id, overrides)], calling on_result(pid, data) for each; ``data``
    is a point's summary record or ``{"failure": ...}``."""
    if executor == "serial":
        for pid, ov in todo:
            on_result(pid, _run_point(experiment_id, quick, ov))
    elif executor == "process":
        _execute_process(todo, experiment_id, quick, workers, on_result)
    else:
        _execute_dask(todo, experiment_id, quick, scheduler, on_result, connect_timeout_s, worker_timeout_s)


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
    import io
    names = list(columns)
    n = len(columns[names[0]]) if names else 0
    fh = io.StringIO(newline="")
    writer = csv.writer(fh, lineterminator="\n")
    writer.writerow(names)
    for i in range(n):
        writer.writerow([_csv_cell(columns[c][i]) for c in names])
    return write_atomic(path, fh.getvalue().encode())


# ---------------------------------------------------------------------------------------------
# Public entry point


def estimate_s(experiment_id: str, quick: bool, n_points: int, executor: str, workers: int | None) -> float:
    """A rough wall time (s) of ``n_points`` points (:data:`TYPICAL_POINT_S`), for the --yes prompt."""
    per = TYPICAL_POINT_S.get(experiment_id, (10.0, 60.0))[0 if quick else 1]
    lanes = 1 if executor == "serial" else max(1, workers or os.cpu_count() or 1)
    return per * math.ceil(n_points / lanes)


def _duration(seconds: float) -> str:
    if seconds < 120:
        return f"{seconds:.0f} s"
    if seconds < 7200:
        return f"{seconds / 60:.0f} min"
    return f"{seconds / 3600:.1f} h"


def _check_executor(executor: str, workers, scheduler) -> None:
    """The executor, the pool size and the Dask scheduler's presence (ParameterError)."""
    if executor not in EXECUTORS:
        raise ParameterError(f"executor {executor!r} is not one of {list(EXECUTORS)}")
    if workers is not None and (not isinstance(workers, int) or isinstance(workers, bool) or workers < 1):
        raise ParameterError(f"workers={workers!r} must be an integer >= 1")
    if executor == "dask" and scheduler is None:
        raise ParameterError("executor 'dask' needs scheduler (an address tcp://HOST:PORT)")
    if isinstance(scheduler, str):
        dask_address.check_address(scheduler)


def _resolve_points(exp, experiment_id: str, quick: bool, overrides: list[dict]):
    """Every point's parameters checked before anything runs; the id hashes the checked values.

    Returns (point ids in grid order, pid -> overrides, pid -> resolved parameters)."""
    resolved = [exp.resolve(quick, ov, option="--grid") for ov in overrides]
    pids = [point_id(experiment_id, quick, prm) for prm in resolved]
    return pids, dict(zip(pids, overrides)), dict(zip(pids, resolved))


def _make_out_dir(out_dir: Path) -> None:
    """Creates the sweep folder if needed; ParameterError if it is a file or not writable."""
    if out_dir.exists() and not out_dir.is_dir():
        raise ParameterError(f"--out {out_dir}: exists and is not a folder")
    try:
        out_dir.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise ParameterError(f"--out {out_dir}: cannot create it ({exc.strerror or exc})") from None
    if not os.access(out_dir, os.W_OK | os.X_OK):
        raise ParameterError(f"--out {out_dir}: not writable")


def _stored_and_todo(points_dir: Path, pids: list[str], overrides: list[dict], params_of: dict):
    """The points already stored for their parameters (pid -> record) and those to run (pid -> overrides)."""
    records: dict[str, dict] = {}
    todo: dict[str, dict] = {}
    for pid, ov in zip(pids, overrides):
        if pid in records or pid in todo:
            continue
        rec = _read_point(points_dir / f"{pid}.json", ov, params_of[pid])
        if rec is not None:
            records[pid] = rec
        else:
            todo[pid] = ov
    return records, todo


def _check_size(experiment_id: str, quick: bool, n_todo: int, n_grid: int, confirm_above: int | None,
                executor: str, workers) -> None:
    """ParameterError (with the size and an estimate) if more than ``confirm_above`` points are to run."""
    if confirm_above is not None and n_todo > confirm_above:
        est = estimate_s(experiment_id, quick, n_todo, executor, workers)
        raise ParameterError(f"sweep {experiment_id}: {n_todo} points to run ({n_grid} in the grid), "
                             f"roughly {_duration(est)}; more than {confirm_above}: add --yes to run it")


def _check_size_first(experiment_id: str, quick: bool, grid: Mapping[str, Sequence], points_dir: Path,
                      confirm_above: int | None, executor: str, workers) -> None:
    """The size guard before any point is expanded or checked, in time independent of the grid:
    the grid's size from its axes, less the point files already stored (each can spare at most
    one point). What passes is checked again on the points actually to run."""
    if confirm_above is None:
        return
    n_grid = math.prod(len(v) for v in grid.values())
    if n_grid <= confirm_above:
        return
    try:
        n_stored = sum(1 for e in os.scandir(points_dir) if e.name.endswith(".json")) if points_dir.is_dir() else 0
    except OSError:
        n_stored = 0
    if n_grid - n_stored > confirm_above:
        _check_size(experiment_id, quick, n_grid - n_stored, n_grid, confirm_above, executor, workers)


def _raise_incomplete(experiment_id: str, failures: dict[str, str], pids: list[str], by_pid: dict,
                      n_finished: int, points_dir: Path):
    """SweepIncomplete naming the first failed point (grid order) and where the finished ones are."""
    ordered = {pid: failures[pid] for pid in dict.fromkeys(pids) if pid in failures}
    first = next(iter(ordered))
    raise SweepIncomplete(
        f"sweep {experiment_id}: {len(ordered)} of {len(set(pids))} points failed; first "
        f"{_canonical(by_pid[first])}: {ordered[first]}; the {n_finished} finished points are "
        f"kept in {points_dir}, re-run to retry the rest", ordered)


def _run_todo(todo: dict, records: dict, experiment_id: str, quick: bool, executor: str, workers, scheduler,
              points_dir: Path, by_pid: dict, params_of: dict, version: str, bar, connect_timeout_s: float,
              worker_timeout_s: float) -> dict[str, str]:
    """Runs the points ``todo``, each finished one written to ``points_dir`` (with the code
    ``version``) and added to ``records``; closes ``bar``.

    Returns the failed points' messages (pid -> "Error: message")."""
    failures: dict[str, str] = {}

    def on_result(pid, data):
        bar.update(1)
        if "failure" in data:
            f = data["failure"]
            failures[pid] = f"{f.get('error', 'Error')}: {f.get('message', '')}"
            return
        rec = {"experiment": experiment_id, "quick": bool(quick), "overrides": by_pid[pid],
               "params": params_of[pid], "code_version": version, **data}
        points_dir.mkdir(exist_ok=True)      # with the first finished point: a refused sweep leaves none
        _write_point(points_dir / f"{pid}.json", rec)
        records[pid] = rec

    try:
        if todo:
            _execute(list(todo.items()), experiment_id, quick, executor, workers, scheduler, on_result,
                     connect_timeout_s, worker_timeout_s)
    finally:
        bar.close()
    return failures


def _sweep_columns(grid: dict, overrides: list[dict], pids: list[str], records: dict, metrics) -> dict[str, list]:
    """The table: the grid's columns, then every metric found in any point, then the point ids."""
    rows = [select_metrics(records[pid]["summary"], metrics) for pid in pids]
    metric_names = list(dict.fromkeys(k for row in rows for k in row if k not in grid and k != POINT_ID))
    columns: dict[str, list] = {k: _grid_column([ov[k] for ov in overrides]) for k in grid}
    for name in metric_names:
        columns[name] = _column_values([row.get(name) for row in rows])
    columns[POINT_ID] = list(pids)
    return columns


def _write_tables(columns: dict[str, list], out_dir: Path) -> tuple[Path, Path]:
    """``sweep.csv`` and ``sweep.parquet`` (written to a temporary file, then moved)."""
    import pyarrow.parquet as pq
    csv_path = _write_csv(columns, out_dir / "sweep.csv")
    parquet_path = out_dir / "sweep.parquet"
    tmp = out_dir / ".sweep.parquet.tmp"
    try:
        pq.write_table(_arrow_table(columns), tmp)
        with open(tmp, "rb+") as fh:
            os.fsync(fh.fileno())
        os.replace(tmp, parquet_path)
    except BaseException:   # a full disk: no temporary file left behind
        tmp.unlink(missing_ok=True)
        raise
    sync_dir(out_dir)
    return csv_path, parquet_path


def run_sweep(experiment_id: str, grid: Mapping[str, Sequence], quick: bool = False,
              out_dir: Path | str | None = None, executor: str = "process", workers: int | None = None,
              scheduler=None, metrics: Sequence[str] | None = None, progress: bool = False,
              confirm_above: int | None = None, connect_timeout_s: float = CONNECT_TIMEOUT_S,
              worker_timeout_s: float = WORKER_TIMEOUT_S) -> SweepResult:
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
      confirm_above: refuse (ParameterError with the size and an estimate) when more points
        than this are to run; None: no limit (the CLI passes :data:`CONFIRM_POINTS` unless --yes).
      connect_timeout_s, worker_timeout_s: for "dask", see the module docstring.

    Returns:
      A :class:`SweepResult`; the table has one row per grid point in grid order.

    Raises:
      ParameterError: unknown experiment, grid key or value, executor, worker count, metric, an
        unreachable scheduler, a locked sweep folder; raised before any point runs.
      SweepIncomplete: some points failed; the others are kept in ``points/``.
      SweepAborted: the executor failed part-way (no Dask worker left, scheduler lost).
    """
    from pammorph_mj import experiments   # the catalogue (~0.6 s): not when cli builds its parser from here

    _check_executor(executor, workers, scheduler)
    exp = experiments.get(experiment_id)
    grid = _check_grid(exp, grid, quick)
    metrics = list(metrics) if metrics else None
    out_dir = Path(out_dir) if out_dir is not None else Path("runs") / f"sweep-{experiment_id}"

    _check_size_first(experiment_id, quick, grid, out_dir / POINTS, confirm_above, executor, workers)
    overrides = grid_points(grid)
    pids, by_pid, params_of = _resolve_points(exp, experiment_id, quick, overrides)
    _make_out_dir(out_dir)
    with FolderLock(out_dir):
        points_dir = out_dir / POINTS
        records, todo = _stored_and_todo(points_dir, pids, overrides, params_of)
        _check_size(experiment_id, quick, len(todo), len(overrides), confirm_above, executor, workers)
        n_reused = len(records)
        version = code_version()

        write_atomic(out_dir / "sweep.json", (json.dumps(
            {"experiment": experiment_id, "quick": bool(quick), "grid": grid, "metrics": metrics,
             "n_points": len(overrides)}, indent=2) + "\n").encode())

        bar = _progress(len(set(pids)), n_reused, f"sweep {experiment_id}", progress)
        failures = _run_todo(todo, records, experiment_id, quick, executor, workers, scheduler, points_dir,
                             by_pid, params_of, version, bar, connect_timeout_s, worker_timeout_s)
        if failures:
            _raise_incomplete(experiment_id, failures, pids, by_pid, len(records), points_dir)
        columns = _sweep_columns(grid, overrides, pids, records, metrics)
        csv_path, parquet_path = _write_tables(columns, out_dir)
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
    p.add_argument("--yes", action="store_true",
                   help=f"run a grid of more than {CONFIRM_POINTS} points (otherwise its size and an estimate are printed)")
    p.add_argument("--connect-timeout", type=float, default=None, metavar="S",
                   help=f"seconds to wait for the Dask scheduler (default {CONNECT_TIMEOUT_S:g})")
    p.add_argument("--worker-timeout", type=float, default=None, metavar="S",
                   help=f"seconds the Dask scheduler may go without workers (default {WORKER_TIMEOUT_S:g})")
    return p


def _refuse_unused(args: argparse.Namespace) -> None:
    """Options that the chosen executor would ignore are refused, naming what they need."""
    if args.workers is not None and (args.serial or args.scheduler):
        raise ParameterError(f"--workers {args.workers}: sizes the local process pool; "
                             f"{'--serial' if args.serial else '--scheduler'} uses none")
    for name in ("connect_timeout", "worker_timeout"):
        if getattr(args, name, None) is not None and not args.scheduler:
            raise ParameterError(f"--{name.replace('_', '-')}: applies to a Dask scheduler only; give --scheduler "
                                 "tcp://HOST:PORT or drop it")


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
    _refuse_unused(args)
    executor = "serial" if args.serial else ("dask" if args.scheduler else "process")
    metrics = list(args.metric) or spec.get("metrics")
    quick = bool(args.quick or spec.get("quick"))
    t0 = time.perf_counter()
    for name in ("connect_timeout", "worker_timeout"):
        value = getattr(args, name, None)
        if value is not None and not (math.isfinite(value) and value > 0):
            raise ParameterError(f"--{name.replace('_', '-')}={value!r} must be a positive number of seconds")
    res = run_sweep(experiment_id, grid, quick=quick, out_dir=args.out, executor=executor,
                    workers=args.workers, scheduler=args.scheduler, metrics=metrics,
                    progress=not args.no_progress,
                    confirm_above=None if getattr(args, "yes", False) else CONFIRM_POINTS,
                    connect_timeout_s=getattr(args, "connect_timeout", None) or CONNECT_TIMEOUT_S,
                    worker_timeout_s=getattr(args, "worker_timeout", None) or WORKER_TIMEOUT_S)
    print(f"sweep {experiment_id}: {res.n_points} points ({res.n_computed} run, {res.n_reused} reused), "
          f"{len(res.columns) - len(res.grid_keys) - 1} metrics -> {res.csv_path}, {res.parquet_path} "
          f"({time.perf_counter() - t0:.1f} s)")
    return 0
