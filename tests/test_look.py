"""The recordings as a user sees them: rerun's web viewer in headless Chromium.

The browser test (marker ``browser``; ``make test-browser``, run by ``.ci/run``) opens every
quick recording and the report recording, waits until the viewer itself reports each recording
loaded (its state, read from the page), and fails when a view on screen is missing, empty or
degenerate, when two curves of a panel are closer in colour than MIN_DELTA_E, when a legend box
sits over a curve, or when a time-series view names no y quantity. Without a Chromium it is
skipped with the reason. The screenshot analysis and the state decoding are tested on made-up
inputs first, so the browser test cannot pass by measuring nothing.
"""

import itertools
import json
import time

import numpy as np
import pytest

from pammorph_mj.output import blueprints, plotframe
from pammorph_mj.output.results import ExperimentResult, Figure, Line, Panel, Table

from pammorph_mj import look
from pammorph_mj.output.plotframe import VIEW_BACKGROUND

#: every view: at least this share of its pixels differs from the background
MIN_DRAWN_SHARE = 0.01
#: plots and time series: the coloured (curve) pixels span at least this share of the view's
#: width and of its height (a flat line, the bug of issue 16, spans a few pixels of height)
MIN_CURVE_BOX = (0.35, 0.30)
#: 3-D views: parts fill at most this share (a camera inside the parts fills the view), touch
#: at most one border, and span at least MIN_PARTS_BOX of the view
MAX_SCENE_SHARE = 0.85
MIN_PARTS_BOX = (0.25, 0.20)
#: two curves of one panel differ at least this much in colour (CIE76 Delta E)
MIN_DELTA_E = plotframe.MIN_DELTA_E
#: pixels of a curve's colour that count as the curve being drawn in a view
MIN_COLOUR_PX = 10


def _canvas(h=300, w=400):
    img = np.full((h, w, 3), 255, np.uint8)                 # the viewer's chrome: white bars
    img[20:140, 10:390] = VIEW_BACKGROUND                   # view 1
    img[160:290, 10:390] = VIEW_BACKGROUND                  # view 2 ...
    img[160:290, 390] = 223                                 # ... a 1 px separator ...
    img[160:290, 391:399] = VIEW_BACKGROUND                 # ... and a sliver of view: not a view
    return img


def check_view(kind, stats):
    """Problems of one view (empty list: fine)."""
    bad = []
    if stats.drawn_share < MIN_DRAWN_SHARE:
        bad.append(f"empty: {stats.drawn_share:.1%} of its pixels drawn")
    if kind in ("plot", "timeseries"):
        w, h = stats.colour_box
        if w < MIN_CURVE_BOX[0] or h < MIN_CURVE_BOX[1]:
            bad.append(f"curves span only {w:.0%} x {h:.0%} of the view")
    if kind == "colourbar" and stats.colour_box[0] < 0.3:
        bad.append(f"colour bar spans only {stats.colour_box[0]:.0%} of its view")
    if kind == "scene":
        if stats.drawn_share > MAX_SCENE_SHARE:
            bad.append(f"parts fill {stats.drawn_share:.0%} of the view (camera inside?)")
        if stats.edges_touched > 1:
            bad.append(f"parts cut off at {stats.edges_touched} borders")
        if stats.ink_box[0] < MIN_PARTS_BOX[0] or stats.ink_box[1] < MIN_PARTS_BOX[1]:
            bad.append(f"parts span only {stats.ink_box[0]:.0%} x {stats.ink_box[1]:.0%}")
    return bad


def test_views_are_found_and_a_flat_curve_is_caught():
    img = _canvas()
    # view 1: a frame (encloses background: still one view) and a rising red curve
    img[30, 30:370] = img[130, 30:370] = img[30:131, 30] = img[30:131, 370] = (40, 40, 40)
    for x in range(40, 360):
        y = int(125 - (x - 40) * 90 / 320)
        img[y:y + 2, x] = (214, 39, 40)
    # view 2: a flat blue line, and a light grid (cuts the background, not the view)
    img[225:227, 40:360] = (31, 119, 180)
    img[160:290, 200] = img[200, 10:390] = (234, 233, 229)
    boxes = look.find_views(img)
    assert boxes == [(10, 20, 390, 140), (10, 160, 390, 290)]
    good, flat = (look.view_stats(img, b) for b in boxes)
    assert check_view("plot", good) == []
    assert any("curves span" in p for p in check_view("plot", flat))
    assert any("empty" in p for p in check_view("plot", look.view_stats(_canvas(), boxes[0])))


def test_a_scene_cut_off_by_the_camera_is_caught():
    img = _canvas()
    img[20:140, 10:390][:, :] = (242, 160, 90)            # parts over the whole view
    img[60:80, 150:250] = VIEW_BACKGROUND
    framed = _canvas()
    framed[50:110, 100:300] = (70, 100, 140)
    cut = look.view_stats(img, (10, 20, 390, 140))
    ok = look.view_stats(framed, (10, 20, 390, 140))
    assert check_view("scene", ok) == []
    assert {"parts fil", "parts cut"} <= {p[:9] for p in check_view("scene", cut)}


def _pb(field, value) -> bytes:
    """One length-delimited protobuf field."""
    data = value.encode() if isinstance(value, str) else value
    return bytes([field << 3 | 2, len(data)]) + data


def test_the_viewer_state_tells_loading_from_loaded():
    waiting = _pb(1, "http://x/recording.rrd") + _pb(7, _pb(1, "http://x/r.rrd") + _pb(2, "Waiting for data on http://x/r.rrd"))
    st = look.ViewerState.decode(waiting)
    assert st.pending == ("Waiting for data on http://x/r.rrd",) and not st.loaded
    view = _pb(1, "uuid") + _pb(2, "TimeSeries") + _pb(3, "strain: active-region strain (-)")
    loaded = _pb(1, "about:recording") + _pb(2, "Recording:app:rec") + _pb(5, view) + _pb(5, view)
    st = look.ViewerState.decode(loaded)
    assert st.loaded and st.recording == "Recording:app:rec"
    assert st.views == (("TimeSeries", "strain: active-region strain (-)"),)   # listed once
    assert not look.ViewerState.decode(_pb(2, "Recording:app:rec")).loaded    # no views yet


def test_the_browser_check_adapts_to_the_machine():
    assert 1 <= look.cores() and look.load_factor() >= 1.0
    import os
    expect = max(1.0, os.getloadavg()[0] / look.cores())
    assert abs(look.load_factor() - expect) < 0.5 * expect   # load moves between the two reads


def test_a_legend_over_a_curve_is_caught():
    img = _canvas()
    for x in range(20, 380):                                      # a curve across view 1
        img[80:82, x] = (31, 119, 180)
    clear, over = img.copy(), img.copy()
    clear[25:45, 300:385] = 255                                   # a legend above the curve
    over[70:95, 300:385] = 255                                    # one on it: the curve ends at its edges
    box = (10, 20, 390, 140)
    assert look.legend_boxes(clear, box) == [(300, 25, 385, 45)]
    assert look.curve_pixels_at_legend(clear, box) == 0
    assert look.curve_pixels_at_legend(over, box) > 0
    assert look.colour_present(img, box, (31, 119, 180)) >= 2 * 360 - 20
    assert look.colour_present(img, box, (230, 97, 1)) == 0


def test_curves_of_a_panel_get_distinct_colours_shared_by_png_and_recording():
    t = np.linspace(0.0, 1.0, 5)
    table = Table("a", {"time_s": t, **{f"y{i}": t * i for i in range(9)}})
    panels = (Panel("all", "time (s)", "y (-)", tuple(Line("a", "time_s", f"y{i}", f"curve {i}") for i in range(9))),
              Panel("two", "time (s)", "y (-)", (Line("a", "time_s", "y8", "curve 8"), Line("a", "time_s", "y0", "k--"))))
    res = ExperimentResult("x", [table], [Figure("f", "f", panels)], {})
    colours = plotframe.colour_table(res)
    for panel in panels:
        cs = [colours[(ln.table, ln.y)] for ln in panel.lines]
        assert min(plotframe.delta_e(a, b) for a, b in itertools.combinations(cs, 2)) >= MIN_DELTA_E
    # the palette itself: every pair at least MIN_DELTA_E apart
    assert min(plotframe.delta_e(a, b) for a, b in itertools.combinations(plotframe.PALETTE, 2)) >= MIN_DELTA_E


def _panel_colours(result):
    """(figure, panel, [colour of each line]) of every panel."""
    colours = plotframe.colour_table(result)
    return [(f, p, [colours[(ln.table, ln.y)] for ln in p.lines]) for f in result.figures for p in f.panels]


@pytest.mark.browser
@pytest.mark.skipif(look.find_chromium() is None,
                    reason="no chromium on PATH (apt-get install -y chromium, or run make look)")
def test_every_recording_reads_well_in_the_web_viewer(quick_recordings, tmp_path):
    from PIL import Image

    rrds = {exp_id: out / "recording.rrd" for exp_id, (_, out) in quick_recordings.items()}
    expected = {exp_id: [v.kind for v in blueprints.visible_views(blueprints.view_specs(res))]
                for exp_id, (res, _) in quick_recordings.items()}
    # the report recording over every experiment (its first tab: the first experiment)
    report = blueprints.ReportRecording(tmp_path / "runs" / blueprints.REPORT_RRD)
    for res, _ in quick_recordings.values():
        report.add(res)
    rrds["report"] = report.close()
    first = next(iter(quick_recordings.values()))[0]
    expected["report"] = [v.kind for v in blueprints.visible_views(blueprints.view_specs(first, "/" + first.experiment_id))]
    # the folder served over HTTP must hold them all
    root = tmp_path / "served"
    root.mkdir()
    for name, path in rrds.items():
        (root / name).mkdir()
        (root / name / "recording.rrd").symlink_to(path)
    t0 = time.monotonic()
    shots = look.screenshot_recordings({n: root / n / "recording.rrd" for n in rrds}, tmp_path / "look",
                                       jobs=look.cores(), n_views={n: len(k) for n, k in expected.items()})
    print(f"{len(shots)} screenshots in {time.monotonic() - t0:.0f} s (load factor {look.load_factor():.1f})")
    report = json.loads((tmp_path / "look" / "look.json").read_text())
    problems = [f"{name}: the viewer never reported it loaded ({r.get('pending') or r.get('error')}, "
                f"{r.get('attempts')} attempts)" for name, r in report.items() if not r.get("loaded")]
    results = {exp_id: (res, "/") for exp_id, (res, _) in quick_recordings.items()}
    results["report"] = (first, "/" + first.experiment_id)
    for name, kinds in expected.items():
        if name not in shots:
            problems.append(f"{name}: no screenshot")
            continue
        problems += _check_screenshot(name, kinds, shots[name], report.get(name, {}), *results[name])
    assert not problems, "\n".join(problems)


def _check_screenshot(name, kinds, shot, page, result, root):
    """Problems of one recording's screenshot and of what its page reported."""
    from PIL import Image

    img = np.asarray(Image.open(shot).convert("RGB"))
    boxes = look.find_views(img)
    if len(boxes) != len(kinds):
        return [f"{name}: {len(boxes)} views on screen, the blueprint lays out {len(kinds)}"]
    problems = []
    specs = blueprints.visible_views(blueprints.view_specs(result, root))
    panels = {(blueprints.series_view_name(p) if not plotframe.is_curve_panel(result, p) else p.title): (p, cs)
              for _, p, cs in _panel_colours(result)}
    shown = {(k, n) for k, n in page.get("views", [])}
    for spec, box in zip(specs, boxes):
        where = f"{name}: {spec.kind} view {spec.name!r} at {box}"
        problems += [f"{where}: {p}" for p in check_view(spec.kind, look.view_stats(img, box))]
        if spec.kind not in ("plot", "timeseries") or spec.name not in panels:
            continue
        panel, colours = panels[spec.name]
        pairs = [(a, b) for a, b in itertools.combinations(zip(panel.lines, colours), 2)]
        for (la, ca), (lb, cb) in pairs:
            if plotframe.delta_e(ca, cb) < MIN_DELTA_E:
                problems.append(f"{where}: {la.label or la.y!r} and {lb.label or lb.y!r} differ by "
                                f"Delta E {plotframe.delta_e(ca, cb):.0f} < {MIN_DELTA_E:g}")
        # look.colour_present sees chromatic pixels only (the grey frame and text are not curves):
        # a black reference line (a limit) is left out of the count
        chromatic = {c for c in colours if max(c) - min(c) >= 40}
        drawn = sum(look.colour_present(img, box, c) >= MIN_COLOUR_PX for c in chromatic)
        if drawn < min(2, len(chromatic)):
            problems.append(f"{where}: {drawn} of its {len(chromatic)} chromatic curve colours are on screen")
        if spec.kind == "timeseries":
            if look.curve_pixels_at_legend(img, box) > 0:
                problems.append(f"{where}: a legend box sits over a curve "
                                f"({look.curve_pixels_at_legend(img, box)} curve pixels at its edge)")
            if not panel.ylabel or panel.ylabel not in spec.name:
                problems.append(f"{where}: the view names no y quantity")
            elif ("TimeSeries", spec.name) not in shown:
                problems.append(f"{where}: the page lists no time-series view of that name (y label)")
    return problems
