"""What a recording shows when opened, read back from the ``.rrd`` file itself: every y-against-x
panel is a plot whose curves fill its view and whose tick values label the geometry truly; every
3-D view has a camera in the blueprint that frames all the logged parts; parts exist from the
first instant of the timeline; the deforming skin is coloured by its deflection."""

import math

import numpy as np
import pytest

from pammorph_mj.output import blueprints, plotframe, scene_view

from pammorph_mj import experiments
from pammorph_mj.output.results import TIME

IDS = list(experiments.catalogue())
#: the curves of a plot (lines and markers together) span at least this share of the view's
#: visual bounds, along x and along y (the plot box is ~0.81 x 0.71 of the bounds, the data
#: ~0.93 of the box)
MIN_SPAN_OF_VIEW = 0.6
#: a 3-D view's parts, seen from its camera, reach at least this share of the half field of view
#: (not a dot in the middle) and all lie inside it
MIN_FILL_OF_FOV = 0.3


def _curve_panels(result):
    return [(fig, p) for fig in result.figures for p in fig.panels if plotframe.is_curve_panel(result, p)]


def _points(comps):
    pts = []
    for strips in comps.get("LineStrips2D:strips", []):
        pts += [np.asarray(s, dtype=float).reshape(-1, 2) for s in strips]
    for pos in comps.get("Points2D:positions", []):
        pts.append(np.asarray(pos, dtype=float).reshape(-1, 2))
    return np.vstack(pts) if pts else np.empty((0, 2))


@pytest.mark.parametrize("exp_id", IDS)
def test_every_curve_panel_is_a_plot_that_fills_its_view(quick_recordings, exp_id):
    result, out = quick_recordings[exp_id]
    rrd = out / "recording.rrd"
    views = {v["origin"]: v for v in blueprints.read_views(rrd)   # the scene's flat colour bar is a 2-D view too
             if v["kind"] == "plot" and not v["origin"].endswith("/scene_scale")}
    panels = _curve_panels(result)
    assert len(views) == len(panels)
    ents = blueprints.read_entities(rrd, "/plots")
    for fig, panel in panels:
        origin = blueprints.plot_entity("/", fig.name, panel.title)
        view = views[origin]
        assert view["name"] == panel.title
        x0, x1, y0, y1 = view["bounds"]
        rows = np.array([np.asarray(ents[e]["Points2D:positions"][0], dtype=float)[0] for e in ents
                         if e.startswith(origin + "/") and e.endswith("/legend")]).reshape(-1, 2)
        if len(rows):   # the legend stands outside the box, below or right of it: measure the plot beside it
            if rows[:, 1].min() > plotframe.BOX_H:
                y1 = rows[:, 1].min() - plotframe.LEGEND_ROW
            else:
                assert rows[:, 0].min() > plotframe.BOX_W
                x1 = plotframe.BOX_W + 8.0
        curves = np.vstack([_points(c) for e, c in ents.items()
                            if e.startswith(origin + "/") and e.rsplit("/", 1)[1] in ("line", "markers")
                            and "/axes/" not in e])
        span_x = np.ptp(curves[:, 0]) / (x1 - x0)
        span_y = np.ptp(curves[:, 1]) / (y1 - y0)
        assert span_x >= MIN_SPAN_OF_VIEW and span_y >= MIN_SPAN_OF_VIEW, (origin, span_x, span_y)
        assert np.all((curves[:, 0] >= x0) & (curves[:, 0] <= x1) & (curves[:, 1] >= y0) & (curves[:, 1] <= y1))
        # labels: both axis labels and one legend entry per line are written in the view
        texts = [t for e, c in ents.items() if e.startswith(origin + "/") for ts in c.get("Points2D:labels", [])
                 for t in ts]
        assert any(panel.xlabel in t for t in texts) and any(panel.ylabel in t for t in texts)
        legend = [e for e in ents if e.startswith(origin + "/") and e.endswith("/legend")]
        assert len(legend) == (len(panel.lines) if len(panel.lines) > 1 else 0)


def _tick_fit(ents, origin, axis, log, categories=()):
    """(values, view coordinates) of the numeric tick labels of one axis of a logged plot (a
    category's value is its index)."""
    comps = ents[origin + "/axes/text"]
    pos = np.asarray(comps["Points2D:positions"][0], dtype=float)
    labels = comps["Points2D:labels"][0]
    vals, coords = [], []
    for (px, py), lab in zip(pos, labels):
        try:
            v = float(categories.index(lab)) if categories else float(lab)
        except ValueError:
            continue
        if axis == "x" and py > plotframe.BOX_H:
            vals.append(v), coords.append(px)
        if axis == "y" and px < 0:
            vals.append(v), coords.append(py)
    vals = np.log10(vals) if log else np.asarray(vals)
    return np.asarray(vals), np.asarray(coords)


@pytest.mark.parametrize("exp_id", IDS)
def test_tick_values_label_the_curves_truly(quick_recordings, exp_id):
    """Reading a curve's ends off the drawn ticks gives the data's own extremes (as a user would
    read the plot): a linear (or log) map through the tick labels carries the data values onto
    the logged geometry."""
    result, out = quick_recordings[exp_id]
    ents = blueprints.read_entities(out / "recording.rrd", "/plots")
    for fig, panel in _curve_panels(result):
        origin = blueprints.plot_entity("/", fig.name, panel.title)
        fits = {}
        for axis in ("x", "y"):
            log = panel.logx if axis == "x" else panel.logy
            vals, coords = _tick_fit(ents, origin, axis, log, panel.categories if axis == "x" else ())
            assert len(vals) >= 2, (origin, axis)
            fits[axis] = np.polyfit(vals, coords, 1)
            assert np.max(np.abs(np.polyval(fits[axis], vals) - coords)) < 1e-3  # ticks evenly placed
        for e, c in ents.items():
            if not (e.startswith(origin + "/") and "x" in c and e.count("/") == origin.count("/") + 1):
                continue
            x, y = np.asarray(c["x"], dtype=float), np.asarray(c["y"], dtype=float)
            if panel.logx:
                x = np.log10(x)
            if panel.logy:
                y = np.log10(y)
            drawn = np.vstack([_points(ents[s]) for s in (e + "/line", e + "/markers") if s in ents])
            for k, data in ((0, x), (1, y)):
                expect = np.polyval(fits["xy"[k]], [data.min(), data.max()])
                got = [drawn[:, k].min(), drawn[:, k].max()]
                assert np.allclose(sorted(expect), got, atol=1e-3 * plotframe.BOX_W), (e, k, expect, got)


def _scene_points(ents, origin):
    """Every logged 3-D vertex under ``origin`` at every logged pose of its posed ancestor."""
    poses = {e: list(zip(c["Transform3D:translation"], c["Transform3D:quaternion"]))
             for e, c in ents.items() if "Transform3D:translation" in c}
    pts = []
    for e, c in ents.items():
        geo = [np.asarray(v, dtype=float).reshape(-1, 3) for v in c.get("Mesh3D:vertex_positions", [])]
        geo += [np.asarray(s, dtype=float).reshape(-1, 3) for strips in c.get("LineStrips3D:strips", [])
                for s in strips]
        geo += [np.asarray(v, dtype=float).reshape(-1, 3) for v in c.get("Points3D:positions", [])]
        if not geo:
            continue
        anc = [p for p in poses if (e + "/").startswith(p + "/")]
        v = np.vstack(geo)
        if not anc:
            pts.append(v)
            continue
        for t, q in poses[max(anc, key=len)]:
            pts.append(scene_view._rotate(v, np.ravel(q)) + np.ravel(t))
    return np.vstack(pts)


@pytest.mark.parametrize("exp_id", IDS)
def test_blueprint_names_a_camera_that_frames_each_3d_view(quick_recordings, exp_id):
    result, out = quick_recordings[exp_id]
    rrd = out / "recording.rrd"
    scenes = [v for v in blueprints.read_views(rrd) if v["kind"] == "scene"]
    assert len(scenes) == (result.scene is not None)
    for view in scenes:
        assert view["eye"] is not None, f"{exp_id}: no camera in the blueprint"
        eye, target, up = (np.asarray(v, dtype=float) for v in view["eye"])
        np.testing.assert_allclose(up, scene_view.UP)
        ents = blueprints.read_entities(rrd, view["origin"])
        assert ents[view["origin"]]["ViewCoordinates:xyz"], "scene has no up axis"
        pts = _scene_points(ents, view["origin"])
        f = (target - eye) / np.linalg.norm(target - eye)
        r = np.cross(f, up)
        r /= np.linalg.norm(r)
        u = np.cross(r, f)
        rel = pts - eye
        depth = rel @ f
        assert np.all(depth > 0), "parts behind the camera"
        tan_half = math.tan(scene_view.FOV_Y_RAD / 2)
        sx = np.abs(rel @ r) / depth / (tan_half * blueprints.SCENE_ASPECT)
        sy = np.abs(rel @ u) / depth / tan_half
        assert sx.max() <= 1.0 and sy.max() <= 1.0, f"{exp_id}: parts outside the view ({sx.max():.2f}, {sy.max():.2f})"
        assert max(sx.max(), sy.max()) >= MIN_FILL_OF_FOV, f"{exp_id}: the apparatus is a dot"
        # the camera looks at the middle of the parts
        lo, hi = pts.min(axis=0), pts.max(axis=0)
        assert np.linalg.norm(target - 0.5 * (lo + hi)) <= 0.25 * np.linalg.norm(hi - lo)


@pytest.mark.parametrize("exp_id", [i for i in IDS])
def test_scene_parts_exist_from_the_first_instant(quick_recordings, exp_id):
    """Scrubbing to any time shows every part: each time-varying scene entity has a row at (or
    before) the earliest time of the whole recording."""
    result, out = quick_recordings[exp_id]
    if result.scene is None:
        pytest.skip(f"{exp_id} has no 3-D scene")
    ents = blueprints.read_entities(out / "recording.rrd", "/")
    starts = [float(np.min(t.columns[TIME])) for t in result.tables if t.is_time_series and len(t)]
    t0 = min(starts + [result.scene.frames[0].time_s])
    for e, c in ents.items():
        if e.startswith("/scene/") and "sim_time" in c:
            first = min(c["sim_time"])
            assert first <= t0 + 1e-9, (e, first, t0)


def test_skin_is_coloured_by_its_deflection_on_one_scale(quick_recordings):
    result, out = quick_recordings["skin-out-of-plane"]
    ents = blueprints.read_entities(out / "recording.rrd", "/scene")
    skin = ents["/scene/skin/fmc"]
    z0 = np.asarray(skin["Mesh3D:vertex_positions"][0])[:, 2]
    verts, cols = np.asarray(skin["Mesh3D:vertex_positions"][-1]), np.asarray(skin["Mesh3D:vertex_colors"][-1])
    dz = np.abs(verts[:, 2] - z0)
    assert dz.max() > 1e-4  # the loaded skin deflects
    rgb = np.stack([(cols >> 24) & 255, (cols >> 16) & 255, (cols >> 8) & 255], axis=1)
    # the colour is the colour map of the deflection on the scale of the largest deflection
    expect = scene_view.colormap(dz / dz.max())
    assert np.max(np.abs(rgb.astype(int) - expect.astype(int))) <= 1
    assert len({tuple(c) for c in rgb}) > 10  # not one uniform colour
    bar = blueprints.read_entities(out / "recording.rrd", "/scene_scale")["/scene_scale/labels"]["Points2D:labels"][0]
    assert any(f"{1e3 * dz.max():.2f} mm" == t for t in bar), bar
