"""The recordings as a user sees them: rerun's web viewer in headless Chromium.

The browser test (marker ``browser``; ``make test-browser``, run by ``.ci/run``) opens every
quick recording and the report recording, and fails when a view on screen is missing, empty or
degenerate. Without a Chromium it is skipped with the reason. The screenshot analysis itself is
tested on drawn images first, so the browser test cannot pass by measuring nothing.
"""

import time

import numpy as np
import pytest

from pammorph_mj.output import blueprints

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
                                       jobs=4, n_views={n: len(k) for n, k in expected.items()})
    print(f"{len(shots)} screenshots in {time.monotonic() - t0:.0f} s")
    problems = []
    for name, kinds in expected.items():
        img = np.asarray(Image.open(shots[name]).convert("RGB"))
        boxes = look.find_views(img)
        if len(boxes) != len(kinds):
            problems.append(f"{name}: {len(boxes)} views on screen, the blueprint lays out {len(kinds)}")
            continue
        for kind, box in zip(kinds, boxes):
            problems += [f"{name}: {kind} view at {box}: {p}" for p in check_view(kind, look.view_stats(img, box))]
    assert not problems, "\n".join(problems)
