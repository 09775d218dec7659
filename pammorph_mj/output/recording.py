"""Writes an :class:`~pammorph_mj.output.results.ExperimentResult` to disk.

Outputs, in the experiment's folder:
  * ``recording.rrd``: a rerun recording. Time-series tables go onto the ``sim_time`` timeline
    as ``/<table>/<column>`` scalars, curves (y against x) as plots with axes, ticks and a legend
    under ``/plots``, the optional 3-D scene under ``/scene``; a blueprint lays out one view per
    figure panel and frames the scene (:mod:`pammorph_mj.output.blueprints`, the other module that
    imports rerun).
  * ``<table>.csv`` for every table, with a header row of unit-carrying column names.
  * ``<figure>.png`` for every figure (matplotlib, Agg backend).
  * ``summary.json``: the named figures, plus ``notes``.

Headless: the viewer is opened only after the outputs are in place (:func:`find_viewer`,
:func:`open_viewer`, the CLI's ``--spawn``), so a viewer that cannot start loses no result.

Every file is written by Python (the recording is encoded in memory, then written like the
others), so a failed write (a full disk) raises ``OSError`` in the writing thread and never
leaves a writer thread of rerun's blocked on the file.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np

from pammorph_mj.output.results import ExperimentResult, Figure, Table

from pammorph_mj.output.blueprints import APP_ID, TIMELINE  # noqa: F401  (re-exported)
from pammorph_mj.output import blueprints, plotframe


def to_jsonable(value):
    """Converts numpy scalars/arrays (recursively) to plain JSON types; NaN/inf become None."""
    if isinstance(value, dict):
        return {str(k): to_jsonable(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [to_jsonable(v) for v in value]
    if isinstance(value, np.ndarray):
        return to_jsonable(value.tolist())
    if isinstance(value, (np.bool_, bool)):
        return bool(value)
    if isinstance(value, (np.integer,)):
        return int(value)
    if isinstance(value, (np.floating, float)):
        v = float(value)
        return v if math.isfinite(v) else None
    return value


def write_csv(table: Table, path: Path) -> Path:
    cols = list(table.columns)
    data = np.column_stack([np.asarray(table.columns[c], dtype=float) for c in cols]) if cols else np.empty((0, 0))
    np.savetxt(path, data, delimiter=",", header=",".join(cols), comments="", fmt="%.10g")
    return path


def write_parquet(table: Table, path: Path) -> Path:
    """The table's columns (float64) as a Parquet file."""
    import pyarrow as pa
    import pyarrow.parquet as pq
    pq.write_table(pa.table({c: np.asarray(v, dtype=float) for c, v in table.columns.items()}), path)
    return path


def read_csv(path: Path) -> dict[str, np.ndarray]:
    """Reads a CSV written by :func:`write_csv` back into columns."""
    with open(path) as fh:
        header = fh.readline().strip().split(",")
    data = np.loadtxt(path, delimiter=",", skiprows=1, ndmin=2)
    return {name: data[:, i] for i, name in enumerate(header)}


FORMATS = ("png", "svg", "pdf")


def _wrap(text: str, width_in: float, fontsize: float) -> str:
    """``text`` broken into lines that fit ``width_in`` inches at ``fontsize`` points."""
    import textwrap
    chars = max(20, int(width_in * 72 / (0.55 * fontsize)))
    return "\n".join(textwrap.wrap(text, chars)) or text


def _log_ticks(ax, values) -> None:
    """1-2-5 ticks labelled on a log x axis over up to ~3 decades (decades only beyond)."""
    from matplotlib.ticker import FixedLocator, NullFormatter, ScalarFormatter
    v = np.asarray(values, dtype=float)
    v = v[np.isfinite(v) & (v > 0)]
    if v.size == 0:
        return
    axis = plotframe.log_axis(float(v.min()), float(v.max()))
    ax.set_xscale("log")
    ax.xaxis.set_major_locator(FixedLocator(axis.ticks))
    ax.xaxis.set_major_formatter(ScalarFormatter())
    ax.xaxis.set_minor_formatter(NullFormatter())
    ax.set_xlim(axis.lo, axis.hi)


def _draw_panel(ax, result: ExperimentResult, panel, colours, width_in: float) -> None:
    xs = []
    for line in panel.lines:
        t = result.table(line.table)
        colour = tuple(c / 255 for c in colours[(line.table, line.y)])
        style = "".join(ch for ch in line.style if ch not in "kbgrcmyw") or "-"
        ax.plot(t.columns[line.x], t.columns[line.y], style, color=colour, label=line.label or line.y,
                markersize=4, linewidth=1.2)
        xs.append(np.asarray(t.columns[line.x], dtype=float))
    ax.set_title(_wrap(panel.title, width_in, 9), fontsize=9)
    ax.set_xlabel(panel.xlabel)
    ax.set_ylabel(panel.ylabel)
    if panel.logx and xs:
        _log_ticks(ax, np.concatenate(xs))
    if panel.logy:
        ax.set_yscale("log")
    if panel.categories:
        ax.set_xticks(range(len(panel.categories)), panel.categories, fontsize=8)
        ax.set_xlim(-0.5, len(panel.categories) - 0.5)
    ax.grid(True, alpha=0.3)
    if len(panel.lines) > 1:   # outside the plot box, never over the data
        ax.legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.01, 1.0), borderaxespad=0.0, frameon=False)


def write_png(result: ExperimentResult, fig: Figure, path: Path, formats=("png",)) -> list[Path]:
    """The figure as ``path`` with each of ``formats``' suffixes; colours from the one colour
    table the recording uses (:func:`pammorph_mj.output.plotframe.colour_table`)."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    colours = plotframe.colour_table(result)
    n = len(fig.panels)
    ncols = max(1, min(fig.ncols, n))
    nrows = math.ceil(n / ncols)
    legend_w = 2.4 if any(len(p.lines) > 1 for p in fig.panels) else 0.0
    f, axes = plt.subplots(nrows, ncols, figsize=((6.0 + legend_w) * ncols, 3.0 * nrows + 0.8), squeeze=False)
    for ax, panel in zip(axes.flat, fig.panels):
        _draw_panel(ax, result, panel, colours, 5.5)
    for ax in list(axes.flat)[n:]:
        ax.set_visible(False)
    f.suptitle(_wrap(fig.title, (6.0 + legend_w) * ncols - 0.5, 11), fontsize=11)
    f.tight_layout()
    out = []
    for fmt in formats:
        target = Path(path).with_suffix("." + fmt)
        f.savefig(target, dpi=110, bbox_inches="tight")
        out.append(target)
    plt.close(f)
    return out


def write_rrd(result: ExperimentResult, path: Path) -> Path:
    """The rerun recording: what is logged and how it is laid out is :mod:`pammorph_mj.output.blueprints`.

    Encoded in memory, blueprint first, then written in one piece by :func:`_write_bytes`."""
    import rerun as rr


    rec = rr.RecordingStream(blueprints.app_id(result.experiment_id), recording_id=result.experiment_id)
    memory = rec.memory_recording()
    rec.send_blueprint(blueprints.blueprint(result), make_active=True, make_default=True)
    blueprints.log_result(rec, result)
    rec.flush()
    data = memory.drain_as_bytes()
    rec.disconnect()
    return _write_bytes(path, data)


def _write_bytes(path: Path, data: bytes) -> Path:
    """Writes ``data`` to ``path``; a failed write (ENOSPC) removes the partial file and raises."""
    try:
        with open(path, "wb") as fh:
            fh.write(data)
    except OSError:
        Path(path).unlink(missing_ok=True)
        raise
    return Path(path)


def find_viewer() -> Path | None:
    """The ``rerun`` viewer executable: the one installed beside this interpreter (a virtual
    environment's ``bin/``, whether or not it is activated), else the first on ``PATH``."""
    import os
    import shutil
    import sys
    name = "rerun.exe" if os.name == "nt" else "rerun"
    beside = Path(sys.executable).parent / name
    if beside.is_file() and os.access(beside, os.X_OK):
        return beside
    found = shutil.which(name)
    return Path(found) if found else None


def open_viewer(viewer: Path, recording_path: Path):
    """Starts ``viewer`` on a written recording, detached (it outlives this process, which does
    not wait for it); returns the process."""
    import subprocess
    return subprocess.Popen([str(viewer), str(recording_path)], stdin=subprocess.DEVNULL,
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True)


def write_summary(result: ExperimentResult, path: Path) -> Path:
    """``summary.json``: the named figures; ``notes`` for users (how the results read against the
    thesis), ``internal_notes`` on how the model computes them."""
    data = dict(result.summary)
    data.setdefault("experiment", result.experiment_id)
    if result.notes:
        data["notes"] = list(result.notes)
    if getattr(result, "internal_notes", None):
        data["internal_notes"] = list(result.internal_notes)
    return _write_bytes(path, (json.dumps(to_jsonable(data), indent=2, sort_keys=False) + "\n").encode())


def write_all(result: ExperimentResult, out_dir: Path, formats=("png",), stage=None) -> list[Path]:
    """Writes every output of ``result`` into ``out_dir``; returns the paths written.

    ``formats``: the figure files (of :data:`FORMATS`); ``stage(name)``, if given, is called as
    each kind of output starts (the run's progress lines)."""
    stage = stage or (lambda name: None)
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    stage(f"writing {len(result.tables)} tables")
    paths = [write_csv(t, out_dir / f"{t.name}.csv") for t in result.tables]
    paths += [write_parquet(t, out_dir / f"{t.name}.parquet") for t in result.tables if t.parquet]
    stage(f"drawing {len(result.figures)} figures ({', '.join(formats)})")
    for f in result.figures:
        paths += write_png(result, f, out_dir / f"{f.name}.png", formats)
    paths.append(write_summary(result, out_dir / "summary.json"))
    stage("writing the rerun recording")
    paths.append(write_rrd(result, out_dir / "recording.rrd"))
    return paths
