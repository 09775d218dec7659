"""What a recording shows when it is opened: the logged entities and the blueprint that lays them out.

:func:`log_result` logs an :class:`~pammorph_mj.output.results.ExperimentResult` under an entity
``root``; :func:`view_specs` lists the views of its blueprint (one per figure panel, one per 3-D
scene) and :func:`blueprint` builds them. Both take the same ``root``, so one experiment's
recording (root ``/``) and the report recording of every experiment (:class:`ReportRecording`,
root ``/<id>``) share one code path.

* Time series: ``<root>/<table>/<column>`` scalars on the ``sim_time`` timeline, shown in
  rerun's time-series view (it plots against a timeline; it is the native view for these).
* Curves (a panel whose x is not time): a plot laid out by :mod:`pammorph_mj.output.plotframe`
  under ``<root>/plots/<figure>/<panel>/``: axes scaled to the plot box, ticks with values,
  axis labels and a legend, in a 2-D view whose visual bounds frame exactly that plot. This is
  interactive (zoom, hover shows the data values of a curve) and, unlike a custom timeline, takes
  any x: the cell's pressure goes up and back down, a timeline would have to be monotone.
* Scenes: ``<root>/scene/...`` in a 3-D view with z up, parts coloured by role, the skin
  coloured by deflection with a colour bar, and an orbital camera set in the blueprint from the
  scene's bounding box (:mod:`pammorph_mj.output.scene_view`).

Every view is drawn on :data:`~pammorph_mj.output.plotframe.VIEW_BACKGROUND`. Besides
:mod:`pammorph_mj.output.recording`, this is the one module that imports rerun.
"""

from __future__ import annotations

import dataclasses
import re
from pathlib import Path

import numpy as np

from pammorph_mj.output import plotframe, scene_view
from pammorph_mj.output.results import TIME, ExperimentResult
from pammorph_mj.output import rundir

APP_ID = "pammorph_mj"
TIMELINE = "sim_time"
MAX_GRID_VIEWS = 6        # more views than this: one tab per figure
SCENE_KINDS = ("scene", "colourbar")   # the views of the scene column
#: width / height of the 3-D view: half of a 16:10 window beside the plots, less the viewer's bars
SCENE_ASPECT = 0.8


def _slug(text: str) -> str:
    return re.sub(r"_+", "_", "".join(c if c.isalnum() else "_" for c in text)).strip("_") or "panel"


def _join(root: str, *parts: str) -> str:
    return "/" + "/".join(p.strip("/") for p in (root, *parts) if p.strip("/"))


@dataclasses.dataclass(frozen=True)
class ViewSpec:
    """One view of a blueprint.

    Attributes:
      kind: ``"timeseries"``, ``"plot"`` (2-D plot frame) or ``"scene"`` (3-D).
      name: the view's title.
      figure: the figure it belongs to ("" for a scene).
      origin: entity the view is rooted at.
      contents: entity paths (with ``/**``) it shows.
      bounds: (x0, x1, y0, y1) visual bounds of a plot.
      camera: eye of a scene.
      legend_corner: where a time-series view puts its legend (``top-right``, ...).
      y_range: a time-series view's y range (head room for its legend), None: rerun's own.
    """

    kind: str
    name: str
    figure: str
    origin: str
    contents: tuple[str, ...]
    bounds: tuple[float, float, float, float] | None = None
    camera: scene_view.Camera | None = None
    legend_corner: str = "top-right"
    y_range: tuple[float, float] | None = None


def plot_entity(root: str, fig_name: str, panel_title: str) -> str:
    return _join(root, "plots", fig_name, _slug(panel_title))


def scene_title(result: ExperimentResult) -> str:
    """The 3-D view's title: the case on screen."""
    return f"3-D: {result.scene_caption or result.experiment_id}"


def series_view_name(panel, width: int = 42) -> str:
    """A time-series view's title: its y quantity with unit (rerun's time-series view draws no axis
    label of its own), after the panel's title when both fit in ``width`` characters."""
    y, title = panel.ylabel.strip(), panel.title.strip()
    if not y or y == title:
        return title
    both = f"{title}: {y}"
    return both if len(both) <= width or not title else y


def view_specs(result: ExperimentResult, root: str = "/") -> list[ViewSpec]:
    """The views of ``result``'s blueprint, in order: the scene first (with the flat colour bar
    of its skin deflection below it when the skin deflects), then every panel."""
    specs = []
    if result.scene is not None:
        lo, hi = scene_view.bounding_box(result.scene)
        specs.append(ViewSpec("scene", scene_title(result), "", _join(root, "scene"), (_join(root, "scene") + "/**",),
                              camera=scene_view.camera(lo, hi, aspect=SCENE_ASPECT)))
        if scene_view.deforming_meshes(result.scene):
            ent = _join(root, "scene_scale")
            specs.append(ViewSpec("colourbar", "skin out-of-plane deflection |w|", "", ent, (ent + "/**",),
                                  bounds=scene_view.FLAT_BAR_BOUNDS))
    for fig in result.figures:
        for panel in fig.panels:
            name = panel.title
            if plotframe.is_curve_panel(result, panel):
                ent = plot_entity(root, fig.name, panel.title)
                lay = plotframe.layout(result, panel)
                specs.append(ViewSpec("plot", name, fig.name, ent, (ent + "/**",), bounds=lay.bounds))
            else:
                contents = tuple(_join(root, ln.table, ln.y) for ln in panel.lines)
                corner, y_range = series_legend(result, panel)
                specs.append(ViewSpec("timeseries", series_view_name(panel), fig.name, root, contents,
                                      legend_corner=corner, y_range=y_range))
    return specs


#: a time-series view's size on screen as the legend estimate assumes it (a 3 x 3 grid of a 1600 x
#: 1000 window beside a scene), and rerun's legend geometry in pixels
SERIES_VIEW_PX = (340.0, 230.0)
SERIES_LEGEND_CHAR_PX, SERIES_LEGEND_ROW_PX, SERIES_LEGEND_PAD_PX, SERIES_LEGEND_MARGIN_PX = 7.0, 20.0, 36.0, 16.0


def series_legend(result: ExperimentResult, panel) -> tuple[str, tuple[float, float] | None]:
    """Where a time-series view puts its legend: (corner, y range). The corner its curves cross
    least; when every corner is crossed, the y range gets head room at the top for the legend
    (rerun draws it inside the plot), as much as the legend's estimated height."""
    cols = [(np.asarray(result.table(ln.table).columns[TIME], float),
             np.asarray(result.table(ln.table).columns[ln.y], float)) for ln in panel.lines]
    t = np.concatenate([c[0] for c in cols])
    y = np.concatenate([c[1] for c in cols])
    ok = np.isfinite(t) & np.isfinite(y)
    if not ok.any():
        return "top-right", None
    lo, hi = float(y[ok].min()), float(y[ok].max())
    t_lo, t_hi = float(t[ok].min()), float(t[ok].max())
    span_t, span_y = (t_hi - t_lo) or 1.0, (hi - lo) or 1.0
    pts = np.vstack([plotframe._densify(np.column_stack([plotframe.BOX_W * (tt - t_lo) / span_t,
                                                         plotframe.BOX_H * (1 - (yy - lo) / span_y)])[
        np.isfinite(tt) & np.isfinite(yy)]) for tt, yy in cols])
    names = [ln.label or ln.y for ln in panel.lines]
    w = plotframe.BOX_W * (SERIES_LEGEND_CHAR_PX * max(map(len, names)) + SERIES_LEGEND_PAD_PX) / SERIES_VIEW_PX[0]
    # with a margin: a curve passing within a few pixels of the box reads as running under it
    h = plotframe.BOX_H * (SERIES_LEGEND_ROW_PX * len(names) + 12.0 + SERIES_LEGEND_MARGIN_PX) / SERIES_VIEW_PX[1]
    best, count = "top-right", None
    for corner in plotframe.LEGEND_CORNERS[:4]:
        vert, horiz = corner.split("-")
        x0 = 0.0 if horiz == "left" else plotframe.BOX_W - w
        y0 = 0.0 if vert == "top" else plotframe.BOX_H - h
        n = int(np.count_nonzero((pts[:, 0] >= x0) & (pts[:, 0] <= x0 + w) & (pts[:, 1] >= y0) & (pts[:, 1] <= y0 + h)))
        if count is None or n < count:
            best, count = corner, n
    if count == 0:
        return best, None
    share = min(0.65, h / plotframe.BOX_H)          # of the view's height the legend needs
    return "top-right", (lo - 0.03 * span_y, hi + span_y * (share / (1.0 - share) + 0.03))


def visible_views(specs: list[ViewSpec]) -> list[ViewSpec]:
    """The views on screen when the blueprint of ``specs`` opens (the first tab of tabbed
    figures), in reading order: the scene (top left), the panels row by row, then the scene's
    colour bar (bottom left, below every panel's top)."""
    scene = [s for s in specs if s.kind == "scene"]
    bar = [s for s in specs if s.kind == "colourbar"]
    panels = [s for s in specs if s.kind not in SCENE_KINDS]
    if len(panels) > MAX_GRID_VIEWS:
        panels = [s for s in panels if s.figure == panels[0].figure]
    return scene + panels + bar   # the colour bar, under the scene, is the lowest view


def _view(spec: ViewSpec):
    import rerun.blueprint as rrb

    bg = list(plotframe.VIEW_BACKGROUND)
    if spec.kind == "scene":
        c = spec.camera
        return rrb.Spatial3DView(name=spec.name, origin=spec.origin, contents=list(spec.contents), background=bg,
                                 line_grid=rrb.LineGrid3D(visible=False),
                                 eye_controls=rrb.EyeControls3D(kind="Orbital", position=c.position,
                                                                look_target=c.look_target, eye_up=c.eye_up))
    if spec.kind in ("plot", "colourbar"):
        x0, x1, y0, y1 = spec.bounds
        return rrb.Spatial2DView(name=spec.name, origin=spec.origin, contents=list(spec.contents), background=bg,
                                 visual_bounds=rrb.VisualBounds2D(x_range=[x0, x1], y_range=[y0, y1]))
    corner = {"top-right": rrb.Corner2D.RightTop, "top-left": rrb.Corner2D.LeftTop,
              "bottom-right": rrb.Corner2D.RightBottom, "bottom-left": rrb.Corner2D.LeftBottom}[spec.legend_corner]
    return rrb.TimeSeriesView(name=spec.name, origin=spec.origin, contents=list(spec.contents),
                              background=rrb.archetypes.PlotBackground(color=bg, show_grid=True),
                              plot_legend=rrb.PlotLegend(corner=corner),
                              axis_y=rrb.ScalarAxis(range=spec.y_range) if spec.y_range else None)


def layout(specs: list[ViewSpec], titles: dict[str, str] | None = None, name: str | None = None):
    """A container of the views: the scene beside the plots; the plots in one grid, or one tab
    per figure when there are more than :data:`MAX_GRID_VIEWS` of them."""
    import rerun.blueprint as rrb

    titles = titles or {}
    scene = [_view(s) for s in specs if s.kind in SCENE_KINDS]
    if len(scene) == 2:   # the 3-D view above its flat colour bar
        scene = [rrb.Vertical(*scene, row_shares=[7, 1])]
    panels = [s for s in specs if s.kind not in SCENE_KINDS]
    figures = list(dict.fromkeys(s.figure for s in panels))

    def grid(views, gname=None):
        if scene:  # the plots share the screen with the scene: wide views, stacked
            cols = 1 if len(views) <= 3 else 2
        else:
            cols = 1 if len(views) == 1 else (2 if len(views) <= 4 else 3)
        return rrb.Grid(*views, grid_columns=cols, name=gname)

    if len(panels) <= MAX_GRID_VIEWS:
        plots = grid([_view(s) for s in panels], name if not scene else None) if panels else None
    else:
        names = tab_names(figures, titles)
        plots = rrb.Tabs(*[grid([_view(s) for s in panels if s.figure == f], names[f]) for f in figures],
                         name=name if not scene else None)
    if scene and plots is not None:
        return rrb.Horizontal(*scene, plots, column_shares=[1, 1], name=name)
    if scene:
        return rrb.Horizontal(*scene, name=name)
    return plots


#: characters the tab bar shows without scrolling (the plots' half of a 1600 px window)
TAB_BAR_CHARS = 100


def tab_names(figures: list[str], titles: dict[str, str]) -> dict[str, str]:
    """One tab name per figure: its title when all titles fit the tab bar together; otherwise
    titles that fit their share, and the figure's file name for the others, so no tab hides
    behind the bar's scroll arrow."""
    full = {f: titles.get(f, f) for f in figures}
    if sum(len(t) + 4 for t in full.values()) <= TAB_BAR_CHARS:
        return full
    share = TAB_BAR_CHARS // max(len(figures), 1) - 4
    return {f: t if len(t) <= share else f for f, t in full.items()}


def blueprint(result: ExperimentResult, root: str = "/"):
    """The blueprint of ``result``'s recording (panels of the viewer collapsed: the views get the room)."""
    specs = view_specs(result, root)
    return _wrap(layout(specs, {f.name: f.title for f in result.figures}, name=result.experiment_id))


def _wrap(container):
    import rerun.blueprint as rrb

    if container is None:   # nothing to show (e.g. a run that failed before recording anything)
        container = rrb.Grid()
    return rrb.Blueprint(container, rrb.BlueprintPanel(state="collapsed"), rrb.SelectionPanel(state="collapsed"),
                         rrb.TimePanel(state="collapsed", timeline=TIMELINE, play_state="Following"))


# --------------------------------------------------------------------------------------------
# logging
# --------------------------------------------------------------------------------------------

def log_plot(rec, entity: str, lay: plotframe.PlotLayout) -> None:
    """Logs one plot layout under ``entity`` (all static). Line and marker sizes are in screen
    points (negative radii), so they look the same at any zoom, like the PNG's."""
    import rerun as rr

    ink = list(plotframe.INK)
    rec.log(f"{entity}/axes/grid", rr.LineStrips2D(list(lay.grid), colors=[list(plotframe.GRID)], radii=-0.6),
            static=True)
    rec.log(f"{entity}/axes/frame", rr.LineStrips2D([lay.frame] + list(lay.tick_marks), colors=[ink], radii=-0.9),
            static=True)
    rec.log(f"{entity}/axes/text", rr.Points2D([t[:2] for t in lay.text], labels=[t[2] for t in lay.text],
                                               colors=[ink], radii=0.01, show_labels=True), static=True)
    for i, c in enumerate(lay.curves):
        ent = f"{entity}/{i}_{_slug(c.label)}"
        if c.strips:
            rec.log(f"{ent}/line", rr.LineStrips2D(list(c.strips), colors=[list(c.colour)], radii=-1.4,
                                                   show_labels=False), static=True)
        if len(c.markers):
            rec.log(f"{ent}/markers", rr.Points2D(c.markers, colors=[list(c.colour)], radii=-3.0, show_labels=False),
                    static=True)
        # the data values beside the drawing: the selection and hover panels show them
        rec.log(ent, rr.AnyValues(x=c.x, y=c.y), static=True)
        if i < len(lay.legend):
            lx, ly, text, colour = lay.legend[i]
            rec.log(f"{ent}/legend", rr.Points2D([[lx, ly]], labels=[text], colors=[list(colour)], radii=0.01,
                                                show_labels=True), static=True)


def _log_series_styles(rec, result: ExperimentResult, root: str) -> None:
    """Each plotted time series gets its curve's name in words and its colour from the one
    colour table the PNGs use."""
    import rerun as rr

    colours = plotframe.colour_table(result)
    seen = set()
    for fig in result.figures:
        for panel in fig.panels:
            if plotframe.is_curve_panel(result, panel):
                continue
            for ln in panel.lines:
                if (ln.table, ln.y) in seen:
                    continue
                seen.add((ln.table, ln.y))
                rec.log(_join(root, ln.table, ln.y), rr.SeriesLines(colors=[list(colours[(ln.table, ln.y)])],
                                                                    names=[ln.label or ln.y], widths=[1.5]),
                        static=True)


def _log_tables(rec, result: ExperimentResult, root: str) -> None:
    import rerun as rr

    _log_series_styles(rec, result, root)
    for table in result.tables:
        if not table.is_time_series or len(table) == 0:
            continue
        times = np.asarray(table.columns[TIME], dtype=float)
        for col, values in table.columns.items():
            if col == TIME:
                continue
            rec.send_columns(_join(root, table.name, col), indexes=[rr.TimeColumn(TIMELINE, duration=times)],
                             columns=rr.Scalars.columns(scalars=np.asarray(values, dtype=float)))


def _log_scene(rec, scene, root: str, t_start: float | None = None) -> None:
    import rerun as rr

    base = _join(root, "scene")
    rec.log(base, rr.ViewCoordinates.RIGHT_HAND_Z_UP, static=True)
    for ent, (verts, tris) in scene.static_meshes.items():
        rec.log(f"{base}/{ent}", rr.Mesh3D(vertex_positions=verts, triangle_indices=tris,
                                           albedo_factor=scene_view.role_colour(ent)), static=True)
    deforming = scene_view.deforming_meshes(scene)
    z0 = {ent: np.asarray(scene.frames[0].meshes[ent][0])[:, 2] for ent in deforming}
    if deforming:   # the colour scale, flat, in its own 2-D view under the 3-D one
        image, labels = scene_view.flat_colour_bar(max(deforming.values()))
        scale = _join(root, "scene_scale")
        rec.log(f"{scale}/bar", rr.Image(image), static=True)
        rec.log(f"{scale}/labels", rr.Points2D([p for p, _ in labels], labels=[t for _, t in labels],
                                               colors=[list(plotframe.INK)], radii=0.01, show_labels=True),
                static=True)
    for k, frame in enumerate(scene.frames):
        # the first frame also stands at the start of the timeline (a time series may begin
        # before the scene's first frame), so the parts are drawn at every time
        times = [frame.time_s] if k or t_start is None or t_start >= frame.time_s else [t_start, frame.time_s]
        for t in times:
            rec.set_time(TIMELINE, duration=t)
            _log_frame(rec, base, frame, deforming, z0)


def _log_frame(rec, base: str, frame, deforming: dict, z0: dict) -> None:
    import rerun as rr

    for ent, (trans, quat) in frame.transforms.items():
        rec.log(f"{base}/{ent}", rr.Transform3D(translation=trans, quaternion=rr.Quaternion(xyzw=quat)))
    for ent, (verts, tris) in frame.meshes.items():
        if ent in deforming:
            colours = scene_view.deflection_colours(verts, z0[ent], max(deforming.values()))
            rec.log(f"{base}/{ent}", rr.Mesh3D(vertex_positions=verts, triangle_indices=tris, vertex_colors=colours))
        else:
            rec.log(f"{base}/{ent}", rr.Mesh3D(vertex_positions=verts, triangle_indices=tris,
                                               albedo_factor=scene_view.role_colour(ent)))
    for ent, strips in frame.lines.items():
        radius = frame.radii.get(ent, scene_view.LINE_RADII_M.get(scene_view.role(ent)))
        rec.log(f"{base}/{ent}", rr.LineStrips3D(strips, radii=radius, colors=scene_view.role_colour(ent)))


def log_result(rec, result: ExperimentResult, root: str = "/") -> None:
    """Logs every table, plot and the scene of ``result`` under ``root`` into ``rec``."""
    _log_tables(rec, result, root)
    for fig in result.figures:
        for panel in fig.panels:
            if plotframe.is_curve_panel(result, panel):
                log_plot(rec, plot_entity(root, fig.name, panel.title), plotframe.layout(result, panel))
    if result.scene is not None:
        starts = [float(np.min(t.columns[TIME])) for t in result.tables if t.is_time_series and len(t)]
        _log_scene(rec, result.scene, root, min(starts) if starts else None)


def app_id(experiment_id: str) -> str:
    """One application id per experiment: the viewer keeps one blueprint per application, so
    recordings opened together each keep their own layout."""
    return f"{APP_ID}-{experiment_id}"


# --------------------------------------------------------------------------------------------
# one recording over every experiment
# --------------------------------------------------------------------------------------------

REPORT_RRD = "report.rrd"


class ReportRecording:
    """``runs/report.rrd``: every experiment of a ``run all`` under ``/<id>``, one tab each.

    Experiments are logged as they finish (:meth:`add`), so their results need not stay in
    memory; the recording is encoded in memory (rerun's file writer, which can hang on a full
    disk, is not used) and :meth:`close` sends the blueprint that lays out all of them, then
    writes the file in one piece: a temporary file renamed over ``path``, removed if the write
    fails (ENOSPC), so a failed report leaves no file that looks complete.
    """

    def __init__(self, path: Path | str):
        import rerun as rr

        self.path = Path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self._rec = rr.RecordingStream(app_id("report"), recording_id="report")
        self._memory = self._rec.memory_recording()
        self._tabs = []

    def add(self, result: ExperimentResult) -> None:
        root = "/" + result.experiment_id
        log_result(self._rec, result, root)
        import rerun.blueprint as rrb

        tab = layout(view_specs(result, root), {f.name: f.title for f in result.figures}, name=result.experiment_id)
        self._tabs.append(tab if tab is not None else rrb.Grid(name=result.experiment_id))  # nothing to plot

    def close(self) -> Path:
        import rerun.blueprint as rrb

        self._rec.send_blueprint(_wrap(rrb.Tabs(*self._tabs, name="experiments")), make_active=True,
                                 make_default=True)
        self._rec.flush()
        data = self._memory.drain_as_bytes()
        self._rec.disconnect()
        return rundir.write_atomic(self.path, data)


# --------------------------------------------------------------------------------------------
# reading a recording back (tests, and anyone checking what a file holds)
# --------------------------------------------------------------------------------------------

_VIEW_KINDS = {"3D": "scene", "2D": "plot", "TimeSeries": "timeseries"}


def read_views(path: Path | str) -> list[dict]:
    """The views of a recording's blueprint as stored in the file: dicts with ``kind`` (scene,
    plot, timeseries), ``name``, ``origin``, and ``bounds`` (x0, x1, y0, y1) of a 2-D view or
    ``eye`` (position, look_target, eye_up) of a 3-D view when the blueprint sets them."""
    from rerun.chunk import RrdReader

    reader = RrdReader(path)
    views: dict[str, dict] = {}
    for store in reader.blueprints():
        for chunk in reader.stream(store=store):
            parts = chunk.entity_path.strip("/").split("/")
            if parts[0] != "view" or len(parts) < 2:
                continue
            view = views.setdefault(parts[1], {"bounds": None, "eye": None})
            rb = chunk.to_record_batch()
            cols = {n: rb.column(n).to_pylist()[-1] for n in rb.schema.names if ":" in n}
            if "ViewBlueprint:class_identifier" in cols:
                view["kind"] = _VIEW_KINDS.get(cols["ViewBlueprint:class_identifier"][0], "other")
                view["name"] = (cols.get("ViewBlueprint:display_name") or [""])[0]
                view["origin"] = (cols.get("ViewBlueprint:space_origin") or ["/"])[0]
            if "VisualBounds2D:range" in cols:
                r = cols["VisualBounds2D:range"][0]
                view["bounds"] = (*r["x_range"], *r["y_range"])
            if "EyeControls3D:position" in cols:
                view["eye"] = tuple(tuple(cols[f"EyeControls3D:{k}"][0]) if cols.get(f"EyeControls3D:{k}") else None
                                    for k in ("position", "look_target", "eye_up"))
    return [v for v in views.values() if "kind" in v]


def read_entities(path: Path | str, prefix: str = "/") -> dict[str, dict[str, list]]:
    """Every logged row under ``prefix``: entity -> component column name -> list of row values
    (static and temporal rows together, in file order; a duration timeline such as ``sim_time``
    in seconds)."""
    import pyarrow as pa
    from rerun.chunk import RrdReader

    out: dict[str, dict[str, list]] = {}
    pre = prefix.rstrip("/") + "/"
    for chunk in RrdReader(path).stream():
        ent = chunk.entity_path
        if not (ent + "/").startswith(pre):
            continue
        rb = chunk.to_record_batch()
        comps = out.setdefault(ent, {})
        for name in rb.schema.names:
            if name.startswith("rerun.controls") or name in ("log_time",):
                continue
            col = rb.column(name)
            if pa.types.is_timestamp(col.type):
                continue
            if pa.types.is_duration(col.type):  # a duration timeline, as seconds
                comps.setdefault(name, []).extend((np.asarray(col.cast(pa.int64()).to_pylist()) * 1e-9).tolist())
                continue
            comps.setdefault(name, []).extend(col.to_pylist())
    return out
