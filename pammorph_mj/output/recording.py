"""Writes an :class:`~pammorph_mj.output.results.ExperimentResult` to disk.

Outputs, in the experiment's folder:
  * ``recording.rrd``: a rerun recording. Time-series tables go onto the ``sim_time`` timeline
    as ``/<table>/<column>`` scalars, curves as 2-D line strips, the optional 3-D scene under
    ``/scene``; a blueprint lays out one view per figure panel. This is the only module that
    imports rerun.
  * ``<table>.csv`` for every table, with a header row of unit-carrying column names.
  * ``<figure>.png`` for every figure (matplotlib, Agg backend).
  * ``summary.json``: the named figures, plus ``notes``.

Headless by default; ``spawn=True`` also opens the rerun viewer.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np

from pammorph_mj.output.results import TIME, ExperimentResult, Figure, Table

APP_ID = "pammorph_mj"
TIMELINE = "sim_time"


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


def read_csv(path: Path) -> dict[str, np.ndarray]:
    """Reads a CSV written by :func:`write_csv` back into columns."""
    with open(path) as fh:
        header = fh.readline().strip().split(",")
    data = np.loadtxt(path, delimiter=",", skiprows=1, ndmin=2)
    return {name: data[:, i] for i, name in enumerate(header)}


def write_png(result: ExperimentResult, fig: Figure, path: Path) -> Path:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    n = len(fig.panels)
    ncols = max(1, min(fig.ncols, n))
    nrows = math.ceil(n / ncols)
    f, axes = plt.subplots(nrows, ncols, figsize=(6.0 * ncols, 3.0 * nrows + 0.6), squeeze=False)
    for ax, panel in zip(axes.flat, fig.panels):
        for line in panel.lines:
            t = result.table(line.table)
            ax.plot(t.columns[line.x], t.columns[line.y], line.style, label=line.label or line.y,
                    markersize=4, linewidth=1.2)
        ax.set_title(panel.title, fontsize=9)
        ax.set_xlabel(panel.xlabel)
        ax.set_ylabel(panel.ylabel)
        if panel.logx:
            from matplotlib.ticker import NullFormatter, ScalarFormatter
            ax.set_xscale("log")
            ax.xaxis.set_major_formatter(ScalarFormatter())
            ax.xaxis.set_minor_formatter(NullFormatter())
        ax.grid(True, alpha=0.3)
        if len(panel.lines) > 1:
            ax.legend(fontsize=7)
    for ax in list(axes.flat)[n:]:
        ax.set_visible(False)
    f.suptitle(fig.title, fontsize=11)
    f.tight_layout()
    f.savefig(path, dpi=110)
    plt.close(f)
    return path


def _entity(table: str, column: str) -> str:
    return f"/{table}/{column}"


def _blueprint(result: ExperimentResult):
    import rerun.blueprint as rrb

    views = []
    for fig in result.figures:
        for panel in fig.panels:
            tables = {ln.table: result.table(ln.table) for ln in panel.lines}
            if all(t.is_time_series for t in tables.values()):
                contents = [_entity(ln.table, ln.y) for ln in panel.lines]
                views.append(rrb.TimeSeriesView(name=f"{fig.name}: {panel.title}", origin="/",
                                                contents=contents))
            else:
                contents = [f"/curves/{fig.name}/{_slug(panel.title)}/**"]
                views.append(rrb.Spatial2DView(name=f"{fig.name}: {panel.title}", origin="/",
                                               contents=contents))
    if result.scene is not None:
        views.insert(0, rrb.Spatial3DView(name="scene", origin="/scene"))
    return rrb.Blueprint(rrb.Grid(*views), collapse_panels=False)


_PALETTE = [(0x4c, 0x72, 0xb0), (0x55, 0xa8, 0x68), (0x81, 0x72, 0xb2), (0x93, 0x78, 0x60),
            (0x8c, 0x8c, 0x8c), (0x64, 0xb5, 0xcd), (0xcc, 0xb9, 0x74)]
_KEYWORDS = [("skin", (0xf2, 0xa0, 0x5a)), ("fmc", (0xf2, 0xa0, 0x5a)), ("pam", (0xc4, 0x4e, 0x52)),
             ("spring", (0x55, 0xa8, 0x68)), ("pressure", (0xd6, 0x27, 0x28)), ("stringer", (0x33, 0x33, 0x33)),
             ("rib", (0x4c, 0x72, 0xb0)), ("frame", (0x9a, 0x9a, 0xa0))]


def _colour(entity: str):
    """A fixed colour per entity: by physical part where the name says it, else by a stable hash."""
    low = entity.lower()
    for key, rgb in _KEYWORDS:
        if key in low:
            return rgb
    import zlib
    return _PALETTE[zlib.crc32(entity.encode()) % len(_PALETTE)]


def _slug(text: str) -> str:
    return "".join(c if c.isalnum() else "_" for c in text).strip("_") or "panel"


def write_rrd(result: ExperimentResult, path: Path, spawn: bool = False) -> Path:
    import rerun as rr

    rec = rr.RecordingStream(APP_ID, recording_id=result.experiment_id)
    blueprint = _blueprint(result)
    if spawn:
        rec.spawn(default_blueprint=blueprint)
    rec.save(path, default_blueprint=blueprint)

    for table in result.tables:
        if not table.is_time_series or len(table) == 0:
            continue
        times = np.asarray(table.columns[TIME], dtype=float)
        for col, values in table.columns.items():
            if col == TIME:
                continue
            rec.send_columns(_entity(table.name, col),
                             indexes=[rr.TimeColumn(TIMELINE, duration=times)],
                             columns=rr.Scalars.columns(scalars=np.asarray(values, dtype=float)))

    # Curves (y against x) as 2-D line strips, one entity per line of a panel. Screen y points
    # down in a 2-D view, so y is negated; the PNG is the quantitative view.
    for fig in result.figures:
        for panel in fig.panels:
            if all(result.table(ln.table).is_time_series for ln in panel.lines):
                continue
            for i, ln in enumerate(panel.lines):
                t = result.table(ln.table)
                pts = np.column_stack([t.columns[ln.x], -np.asarray(t.columns[ln.y], dtype=float)])
                pts = pts[np.all(np.isfinite(pts), axis=1)]
                ent = f"/curves/{fig.name}/{_slug(panel.title)}/{i}_{_slug(ln.label or ln.y)}"
                if ln.style.strip("-") and "-" not in ln.style:
                    rec.log(ent, rr.Points2D(pts, radii=0.5), static=True)
                else:
                    rec.log(ent, rr.LineStrips2D([pts]), static=True)

    scene = result.scene
    if scene is not None:
        for ent, (verts, tris) in scene.static_meshes.items():
            rec.log(f"/scene/{ent}", rr.Mesh3D(vertex_positions=verts, triangle_indices=tris,
                                               albedo_factor=_colour(ent)), static=True)
        for frame in scene.frames:
            rec.set_time(TIMELINE, duration=frame.time_s)
            for ent, (trans, quat) in frame.transforms.items():
                rec.log(f"/scene/{ent}", rr.Transform3D(translation=trans, quaternion=rr.Quaternion(xyzw=quat)))
            for ent, (verts, tris) in frame.meshes.items():
                rec.log(f"/scene/{ent}", rr.Mesh3D(vertex_positions=verts, triangle_indices=tris,
                                                   albedo_factor=_colour(ent)))
            for ent, strips in frame.lines.items():
                rec.log(f"/scene/{ent}", rr.LineStrips3D(strips, radii=frame.radii.get(ent), colors=_colour(ent)))
    rec.flush()
    rec.disconnect()
    return path


def write_summary(result: ExperimentResult, path: Path) -> Path:
    data = dict(result.summary)
    data.setdefault("experiment", result.experiment_id)
    if result.notes:
        data["notes"] = list(result.notes)
    with open(path, "w") as fh:
        json.dump(to_jsonable(data), fh, indent=2, sort_keys=False)
        fh.write("\n")
    return path


def write_all(result: ExperimentResult, out_dir: Path, spawn: bool = False) -> list[Path]:
    """Writes every output of ``result`` into ``out_dir``; returns the paths written."""
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    paths = [write_csv(t, out_dir / f"{t.name}.csv") for t in result.tables]
    paths += [write_png(result, f, out_dir / f"{f.name}.png") for f in result.figures]
    paths.append(write_summary(result, out_dir / "summary.json"))
    paths.append(write_rrd(result, out_dir / "recording.rrd", spawn=spawn))
    return paths
