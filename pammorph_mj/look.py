"""Looks at recordings the way a new user does: in rerun's web viewer, in headless Chromium.

``python -m pammorph_mj.look RUNS_DIR [--out DIR] [--jobs N]`` (what ``make look`` runs) serves
the rerun web viewer once (``rerun --serve-web``), serves ``RUNS_DIR`` over HTTP, starts one
headless Chromium (software rendering: SwiftShader through ANGLE, the only renderer that works on
these machines) and opens every ``RUNS_DIR/<id>/recording.rrd`` in its own browser tab,
``N`` tabs at a time (at most the machine's cores). Each tab is watched over the DevTools
protocol until the viewer itself reports the recording fully loaded (its Viewer Control state,
``window._handle.viewer_state()``, read from the page: the recording is active, no data source is
still waiting or loading, its views are listed) and its views are drawn; that screenshot is saved
as ``<out>/<id>.png``, with what the page reported in ``<out>/look.json``. Time limits scale with
the machine's load (:func:`load_factor`), and a view that does not load in time is opened once
more in a fresh tab before it counts as failed.

The views are found in a screenshot by their background: every view of our blueprints is drawn on
:data:`pammorph_mj.output.plotframe.VIEW_BACKGROUND`, a colour the viewer's own panels never use, so each
view is one connected region of that colour (:func:`find_views`), and :func:`view_stats` measures
what is drawn inside it.

This module drives external programs (``rerun``, ``chromium``) and imports neither rerun nor
matplotlib.
"""

from __future__ import annotations

import argparse
import base64
import contextlib
import dataclasses
import functools
import http.server
import io
import json
import os
import shutil
import signal
import socket
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path
from urllib.parse import quote
from urllib.request import urlopen

import numpy as np

from pammorph_mj.output.plotframe import VIEW_BACKGROUND, lab

CHROMIUM_NAMES = ("chromium", "chromium-browser", "google-chrome")
#: Chromium flags of the one recipe that renders the web viewer here (SPEC §3).
CHROMIUM_FLAGS = ("--headless=new", "--no-sandbox", "--use-angle=swiftshader", "--enable-unsafe-swiftshader",
                  "--disable-background-networking", "--disable-component-update", "--disable-sync",
                  "--no-first-run", "--disable-quic", "--disable-background-timer-throttling",
                  "--disable-renderer-backgrounding", "--disable-backgrounding-occluded-windows")
WIDTH_PX, HEIGHT_PX = 1600, 1000


def find_chromium() -> str | None:
    """The path of a Chromium binary on PATH (or ``$CHROMIUM``), else None."""
    env = os.environ.get("CHROMIUM")
    if env:
        return env if shutil.which(env) else None
    for name in CHROMIUM_NAMES:
        path = shutil.which(name)
        if path:
            return path
    return None


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _wait_http(url: str, timeout_s: float) -> None:
    t_end = time.monotonic() + timeout_s
    while True:
        try:
            with urlopen(url, timeout=2):
                return
        except OSError:
            if time.monotonic() > t_end:
                raise RuntimeError(f"nothing answers at {url} after {timeout_s:g} s")
            time.sleep(0.3)


class _CorsHandler(http.server.SimpleHTTPRequestHandler):
    def end_headers(self):
        self.send_header("Access-Control-Allow-Origin", "*")
        super().end_headers()

    def log_message(self, *args):  # quiet
        pass


@contextlib.contextmanager
def _file_server(root: Path):
    """Serves ``root`` over HTTP on a free port (CORS open, the viewer fetches the .rrd files)."""
    handler = functools.partial(_CorsHandler, directory=str(root))
    server = http.server.ThreadingHTTPServer(("127.0.0.1", 0), handler)
    thread = threading.Thread(target=server.serve_forever, daemon=True)
    thread.start()
    try:
        yield f"http://127.0.0.1:{server.server_address[1]}"
    finally:
        server.shutdown()
        server.server_close()


@contextlib.contextmanager
def _process(cmd: list[str], log: Path):
    with open(log, "wb") as fh:
        proc = subprocess.Popen(cmd, stdout=fh, stderr=subprocess.STDOUT, start_new_session=True)
    try:
        yield proc
    finally:
        # the whole process group: .venv/bin/rerun is a wrapper whose viewer is its child, and
        # chromium runs a tree of processes
        _signal_group(proc, signal.SIGTERM)
        try:
            proc.wait(10)
        except subprocess.TimeoutExpired:
            _signal_group(proc, signal.SIGKILL)
            proc.wait()
        time.sleep(0.5)
        _signal_group(proc, signal.SIGKILL)   # children that outlived their parent


def _signal_group(proc: subprocess.Popen, sig) -> None:
    """Sends ``sig`` to the process group ``proc`` leads (it was started in a session of its own)."""
    with contextlib.suppress(ProcessLookupError, PermissionError):
        os.killpg(proc.pid, sig)


def _rerun_binary() -> str:
    here = Path(sys.executable).parent / "rerun"
    return str(here) if here.exists() else (shutil.which("rerun") or "rerun")


@contextlib.contextmanager
def _viewer(work: Path):
    """The rerun web viewer's app bundle over HTTP; yields its base URL."""
    web, grpc = _free_port(), _free_port()
    cmd = [_rerun_binary(), "--serve-web", "--web-viewer-port", str(web), "--port", str(grpc)]
    with _process(cmd, work / "rerun.log"):
        url = f"http://127.0.0.1:{web}"
        _wait_http(url, 60)
        yield url


@contextlib.contextmanager
def _browser(chromium: str, work: Path):
    """One headless Chromium; yields its DevTools HTTP endpoint."""
    profile = work / "profile"
    profile.mkdir()
    cmd = [chromium, *CHROMIUM_FLAGS, "--remote-debugging-port=0", f"--user-data-dir={profile}",
           f"--window-size={WIDTH_PX},{HEIGHT_PX}", "about:blank"]
    with _process(cmd, work / "chromium.log"):
        port_file = profile / "DevToolsActivePort"
        t_end = time.monotonic() + 60
        while not (port_file.is_file() and port_file.read_text().strip()):
            if time.monotonic() > t_end:
                raise RuntimeError(f"chromium wrote no DevToolsActivePort; see {work / 'chromium.log'}")
            time.sleep(0.2)
        port = int(port_file.read_text().split()[0])
        endpoint = f"http://127.0.0.1:{port}"
        _wait_http(endpoint + "/json/version", 30)
        yield endpoint


CALL_TIMEOUT_S = 60.0      # one DevTools call on an idle machine (scaled by load_factor)


def cores() -> int:
    """CPUs this process may run on."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except (AttributeError, OSError):
        return max(1, os.cpu_count() or 1)


def load_factor() -> float:
    """How much slower than idle the machine is: 1-minute load average per core, at least 1."""
    try:
        return max(1.0, os.getloadavg()[0] / cores())
    except OSError:
        return 1.0


def _varint(b: bytes, i: int) -> tuple[int, int]:
    out = shift = 0
    while True:
        c = b[i]
        i += 1
        out |= (c & 0x7F) << shift
        shift += 7
        if c < 0x80:
            return out, i


def protobuf_fields(b: bytes) -> list[tuple[int, object]]:
    """(field number, value) of one protobuf message: ints for varints, bytes otherwise."""
    i, out = 0, []
    while i < len(b):
        key, i = _varint(b, i)
        field, wire = key >> 3, key & 7
        if wire == 0:
            v, i = _varint(b, i)
        elif wire == 1:
            v, i = b[i:i + 8], i + 8
        elif wire == 5:
            v, i = b[i:i + 4], i + 4
        elif wire == 2:
            n, i = _varint(b, i)
            v, i = b[i:i + n], i + n
        else:
            raise ValueError(f"protobuf wire type {wire}")
        out.append((field, v))
    return out


@dataclasses.dataclass(frozen=True)
class ViewerState:
    """The parts of the viewer's ``GetStateResponse`` (Viewer Control API) this check reads.

    Attributes:
      recording: the active recording's id ("" before one is loaded).
      pending: status lines of data sources still waiting or loading
        ("Waiting for data on http://...").
      views: (kind, name) of the views its blueprint shows (``TimeSeries``, ``Spatial2D``, ...).
    """

    recording: str
    pending: tuple[str, ...]
    views: tuple[tuple[str, str], ...]

    @classmethod
    def decode(cls, raw: bytes) -> "ViewerState":
        rec, pending, views = "", [], []
        for field, v in protobuf_fields(raw):
            if field == 2 and isinstance(v, bytes):
                rec = v.decode(errors="replace")
            elif field == 7 and isinstance(v, bytes):
                sub = dict(protobuf_fields(v))
                pending.append(sub.get(2, b"").decode(errors="replace") or "loading")
            elif field == 5 and isinstance(v, bytes):
                sub = dict(protobuf_fields(v))
                views.append((sub.get(2, b"").decode(errors="replace"), sub.get(3, b"").decode(errors="replace")))
        return cls(rec, tuple(pending), tuple(dict.fromkeys(views)))

    @property
    def loaded(self) -> bool:
        """The viewer holds the recording whole: active, nothing pending, views laid out."""
        return bool(self.recording) and not self.pending and bool(self.views)


class _Tab:
    """One page target over the DevTools protocol (synchronous websocket client)."""

    def __init__(self, endpoint: str):
        from websockets.sync.client import connect

        with urlopen(endpoint + "/json/version") as r:
            browser_ws = json.load(r)["webSocketDebuggerUrl"]
        self._stack = contextlib.ExitStack()
        self._browser = self._stack.enter_context(connect(browser_ws, max_size=None, open_timeout=30))
        self._id = 0
        target = self._call(self._browser, "Target.createTarget", url="about:blank", newWindow=True)
        self.target_id = target["targetId"]
        port = endpoint.rsplit(":", 1)[1]
        self._ws = self._stack.enter_context(connect(f"ws://127.0.0.1:{port}/devtools/page/{self.target_id}",
                                                     max_size=None, open_timeout=30))
        self._call(self._ws, "Emulation.setDeviceMetricsOverride", width=WIDTH_PX, height=HEIGHT_PX,
                   deviceScaleFactor=1, mobile=False)

    def _call(self, ws, method: str, **params):
        self._id += 1
        ws.send(json.dumps({"id": self._id, "method": method, "params": params}))
        while True:
            msg = json.loads(ws.recv(timeout=CALL_TIMEOUT_S * load_factor()))
            if msg.get("id") == self._id:
                if "error" in msg:
                    raise RuntimeError(f"{method}: {msg['error']}")
                return msg.get("result", {})

    def navigate(self, url: str) -> None:
        self._call(self._ws, "Page.navigate", url=url)

    def screenshot(self) -> np.ndarray:
        from PIL import Image

        data = self._call(self._ws, "Page.captureScreenshot", format="png")["data"]
        return np.asarray(Image.open(io.BytesIO(base64.b64decode(data))).convert("RGB"))

    def viewer_state(self) -> "ViewerState | None":
        """What the viewer reports about its recording (None before the app has started)."""
        r = self._call(self._ws, "Runtime.evaluate", returnByValue=True, expression=(
            "(() => { try { return window._handle ? Array.from(window._handle.viewer_state()) : null; }"
            " catch (e) { return null; } })()"))
        value = r.get("result", {}).get("value")
        return None if value is None else ViewerState.decode(bytes(value))

    def close(self) -> None:
        with contextlib.suppress(Exception):
            self._call(self._browser, "Target.closeTarget", targetId=self.target_id)
        with contextlib.suppress(Exception):
            self._stack.close()


# --------------------------------------------------------------------------------------------
# screenshots -> views
# --------------------------------------------------------------------------------------------

BACKGROUND_TOL = 6        # |channel - background| at most this counts as background
MIN_VIEW_PX = 80 * 60     # a smaller region is not a view
MIN_VIEW_SIDE_PX = 60     # nor a thinner one (the time bar)
MIN_BACKGROUND_SHARE = 0.3  # a view is mostly its background


@dataclasses.dataclass(frozen=True)
class ViewStats:
    """What is drawn in one view of a screenshot.

    Attributes:
      box: (x0, y0, x1, y1) pixel rectangle of the view's background region, exclusive ends.
      drawn_share: share of the rectangle's pixels that differ from the background.
      ink_box: bounding box of those pixels as shares of the view: (width, height).
      colour_box: the same for saturated (coloured: curves, parts) pixels only; (0, 0) if none.
      edges_touched: how many of the view's four borders (a 3 px band) have drawn pixels: a
        3-D camera inside or too near its parts cuts them at two or more borders.
    """

    box: tuple[int, int, int, int]
    drawn_share: float
    ink_box: tuple[float, float]
    colour_box: tuple[float, float]
    edges_touched: int


def background_mask(img: np.ndarray, colour=VIEW_BACKGROUND, tol: int = BACKGROUND_TOL) -> np.ndarray:
    """Pixels of ``img`` ([h, w, 3] uint8) within ``tol`` of ``colour`` in every channel."""
    return np.all(np.abs(img.astype(int) - np.asarray(colour[:3], dtype=int)) <= tol, axis=2)


def chrome_mask(img: np.ndarray) -> np.ndarray:
    """The viewer's own chrome around the views: white bars (title, tab and time bars) and the
    1 px neutral grey separators between views."""
    im = img.astype(int)
    lo, hi = im.min(axis=2), im.max(axis=2)
    return (lo >= 250) | ((hi - lo <= 1) & (lo >= 205) & (hi <= 235))


def find_views(img: np.ndarray) -> list[tuple[int, int, int, int]]:
    """Rectangles (x0, y0, x1, y1) of the views in a screenshot, in reading order.

    A view is a connected region without the viewer's chrome (:func:`chrome_mask`) at least
    :data:`MIN_BACKGROUND_SHARE` of which is view background: what is drawn on a view (grid
    lines, curves, labels, parts) stays inside its region, the chrome separates views. Regions
    smaller than :data:`MIN_VIEW_PX`, thinner than :data:`MIN_VIEW_SIDE_PX` or inside another
    region are not views.
    """
    from scipy import ndimage

    bg = background_mask(img)
    labels, n = ndimage.label(~chrome_mask(img))
    boxes = []
    for k, sl in enumerate(ndimage.find_objects(labels), start=1):
        if sl is None:
            continue
        y0, y1, x0, x1 = sl[0].start, sl[0].stop, sl[1].start, sl[1].stop
        if (x1 - x0) * (y1 - y0) < MIN_VIEW_PX or x1 - x0 < MIN_VIEW_SIDE_PX or y1 - y0 < MIN_VIEW_SIDE_PX:
            continue
        if np.count_nonzero(bg[sl] & (labels[sl] == k)) >= MIN_BACKGROUND_SHARE * (x1 - x0) * (y1 - y0):
            boxes.append((x0, y0, x1, y1))
    inside = lambda a, b: a != b and b[0] <= a[0] and b[1] <= a[1] and a[2] <= b[2] and a[3] <= b[3]  # noqa: E731
    boxes = [a for a in boxes if not any(inside(a, b) for b in boxes)]
    return sorted(boxes, key=lambda b: (b[1] // 20, b[0]))


def _span(mask: np.ndarray) -> tuple[float, float]:
    ys, xs = np.nonzero(mask)
    if xs.size == 0:
        return 0.0, 0.0
    h, w = mask.shape
    return (xs.max() - xs.min() + 1) / w, (ys.max() - ys.min() + 1) / h


def view_stats(img: np.ndarray, box) -> ViewStats:
    """Measures the view ``box`` of ``img`` (see :class:`ViewStats`)."""
    x0, y0, x1, y1 = box
    sub = img[y0:y1, x0:x1].astype(int)
    drawn = ~background_mask(sub)
    sat = sub.max(axis=2) - sub.min(axis=2)
    coloured = drawn & (sat >= 60)
    band = 3
    edges = sum(bool(e.any()) for e in (drawn[:band], drawn[-band:], drawn[:, :band], drawn[:, -band:]))
    return ViewStats(box=tuple(int(v) for v in box), drawn_share=float(drawn.mean()), ink_box=_span(drawn),
                     colour_box=_span(coloured), edges_touched=int(edges))


MIN_LEGEND_PX = 300        # a white box inside a view at least this large is a legend
LEGEND_FILL = 0.6          # ... and at least this share of its bounding box white (the rest: its text)
RING_PX = (2, 5)           # the band outside a legend box where a curve that runs under it shows


def legend_boxes(img: np.ndarray, box) -> list[tuple[int, int, int, int]]:
    """Legend boxes (x0, y0, x1, y1, in ``img`` pixels) drawn inside the view ``box``: rerun draws a
    time-series legend as an opaque white, nearly rectangular box over the plot."""
    from scipy import ndimage

    x0, y0, x1, y1 = box
    sub = img[y0:y1, x0:x1].astype(int)
    white = sub.min(axis=2) >= 250
    labels, _ = ndimage.label(white)
    out = []
    for k, sl in enumerate(ndimage.find_objects(labels), start=1):
        if sl is None:
            continue
        h, w = sl[0].stop - sl[0].start, sl[1].stop - sl[1].start
        if h * w >= MIN_LEGEND_PX and np.count_nonzero(labels[sl] == k) >= LEGEND_FILL * h * w and h < 0.9 * (y1 - y0):
            out.append((x0 + sl[1].start, y0 + sl[0].start, x0 + sl[1].stop, y0 + sl[0].stop))
    return out


def curve_pixels_at_legend(img: np.ndarray, box) -> int:
    """Coloured (curve) pixels in the band just outside the view's legend boxes: a curve cut off
    at a legend's edge runs under it (0: the legend sits clear of every curve)."""
    worst = 0
    x0, y0, x1, y1 = box
    a, b = RING_PX
    sat = img.astype(int).max(axis=2) - img.astype(int).min(axis=2) >= 60
    for lx0, ly0, lx1, ly1 in legend_boxes(img, box):
        outer = np.zeros(img.shape[:2], bool)
        inner = np.zeros(img.shape[:2], bool)
        outer[max(ly0 - b, y0):min(ly1 + b, y1), max(lx0 - b, x0):min(lx1 + b, x1)] = True
        inner[max(ly0 - a, y0):min(ly1 + a, y1), max(lx0 - a, x0):min(lx1 + a, x1)] = True
        worst = max(worst, int(np.count_nonzero(sat & outer & ~inner)))
    return worst


def colour_present(img: np.ndarray, box, rgb, max_delta_e: float = 12.0) -> int:
    """Pixels of the view ``box`` within ``max_delta_e`` (CIE76) of the colour ``rgb``."""

    x0, y0, x1, y1 = box
    sub = img[y0:y1, x0:x1].reshape(-1, 3)
    sat = sub.max(axis=1).astype(int) - sub.min(axis=1) >= 40
    if not sat.any():
        return 0
    d = np.linalg.norm(lab(sub[sat]) - lab(np.asarray(rgb, float)), axis=1)
    return int(np.count_nonzero(d <= max_delta_e))


def _drawn(img: np.ndarray, n_views: int | None) -> bool:
    views = find_views(img)
    return bool(views) and (n_views is None or len(views) >= n_views)


@dataclasses.dataclass
class _Open:
    """One recording open in a tab."""

    name: str
    tab: "_Tab"
    t0: float
    limit_s: float
    attempt: int
    state: ViewerState | None = None
    loaded_at: float | None = None
    img: np.ndarray | None = None


def screenshot_recordings(rrds: dict[str, Path], out_dir: Path, *, jobs: int = 2, n_views: dict | None = None,
                          timeout_s: float = 240.0, poll_s: float = 3.0, retries: int = 1,
                          chromium: str | None = None) -> dict[str, Path]:
    """Opens each recording in the web viewer and saves ``<out_dir>/<name>.png``.

    Args:
      rrds: name -> recording file; all must lie under one common folder (it is served over HTTP).
      out_dir: where the screenshots go; ``look.json`` there records, per recording, whether the
        viewer reported it loaded, after how long, in how many attempts, and the views it listed.
      jobs: tabs open at once (at most :func:`cores`).
      n_views: name -> number of views its blueprint lays out; the screenshot is taken once the
        viewer reports the recording loaded and that many view regions are drawn (without it: one).
      timeout_s: a tab's time limit on an idle machine, scaled by :func:`load_factor` when the tab
        opens; a recording not loaded by then is opened again (``retries`` times) in a fresh tab,
        then its last screenshot is kept and marked not loaded.
      poll_s: seconds between looks at a tab.
      chromium: the browser binary (default :func:`find_chromium`).
    Returns:
      name -> screenshot path.
    """
    chromium = chromium or find_chromium()
    if chromium is None:
        raise RuntimeError("no chromium on PATH (apt-get install -y chromium)")
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    paths = {k: Path(v).resolve() for k, v in rrds.items()}
    root = Path(os.path.commonpath([p.parent for p in paths.values()]))
    jobs = max(1, min(jobs, cores()))
    report: dict[str, dict] = {}
    with tempfile.TemporaryDirectory(prefix="pammorph-look-") as tmp, _file_server(root) as files, \
            _viewer(Path(tmp)) as viewer, _browser(chromium, Path(tmp)) as endpoint:
        pending = [(name, 1) for name in paths]
        active: dict[str, _Open] = {}
        while pending or active:
            while pending and len(active) < jobs:
                name, attempt = pending.pop(0)
                tab = _Tab(endpoint)
                rrd_url = files + "/" + quote(paths[name].relative_to(root).as_posix())
                tab.navigate(f"{viewer}/?url={quote(rrd_url, safe='')}")
                active[name] = _Open(name, tab, time.monotonic(), timeout_s * load_factor(), attempt)
            time.sleep(poll_s)
            for name in list(active):
                done = _poll(active[name], n_views or {}, out_dir, report, poll_s)
                if done is None:
                    continue
                del active[name]
                if done == "retry":
                    pending.append((name, report[name]["attempts"] + 1))
    (out_dir / "look.json").write_text(json.dumps(report, indent=1) + "\n")
    return {name: Path(r["path"]) for name, r in report.items() if r.get("path")}


def _poll(op: _Open, n_views: dict, out_dir: Path, report: dict, poll_s: float):
    """One look at a tab: None (keep watching), "saved", or "retry"."""
    from PIL import Image

    now = time.monotonic()
    try:
        op.state = op.tab.viewer_state() or op.state
        if op.state is not None and op.state.loaded and op.loaded_at is None:
            op.loaded_at = now
        # the screenshot once the viewer has had a frame to draw what it reported loaded
        if op.loaded_at is not None and now - op.loaded_at >= poll_s:
            op.img = op.tab.screenshot()
            if _drawn(op.img, n_views.get(op.name)):
                return _save(op, out_dir, report, loaded=True)
    except (TimeoutError, OSError, RuntimeError) as exc:   # a DevTools call that timed out: the tab is gone
        report[op.name] = {"attempts": op.attempt, "error": f"{type(exc).__name__}: {exc}"}
        op.limit_s = -1.0
    if now - op.t0 <= op.limit_s:
        return None
    if op.attempt <= 1:   # one more try, in a fresh tab
        report[op.name] = {**report.get(op.name, {}), "attempts": op.attempt}
        op.tab.close()
        print(f"look: {op.name}: not loaded after {now - op.t0:.0f} s; opening it again", flush=True)
        return "retry"
    with contextlib.suppress(Exception):
        op.img = op.tab.screenshot()
    return _save(op, out_dir, report, loaded=False)


def _save(op: _Open, out_dir: Path, report: dict, loaded: bool) -> str:
    from PIL import Image

    now = time.monotonic()
    path = out_dir / f"{op.name}.png"
    if op.img is not None:
        Image.fromarray(op.img).save(path)
    st = op.state
    report[op.name] = {**report.get(op.name, {}), "path": str(path) if op.img is not None else None,
                       "loaded": loaded, "attempts": op.attempt, "seconds": round(now - op.t0, 1),
                       "time_limit_s": round(op.limit_s, 1), "recording": st.recording if st else "",
                       "pending": list(st.pending) if st else [], "views": [list(v) for v in st.views] if st else []}
    op.tab.close()
    print(f"look: {op.name}: {path} after {now - op.t0:.0f} s" + ("" if loaded else " (NOT loaded)"), flush=True)
    return "saved"


def main(argv=None) -> int:
    p = argparse.ArgumentParser(prog="python -m pammorph_mj.look", description=__doc__.splitlines()[0])
    p.add_argument("runs", type=Path, nargs="?", default=Path("runs"), help="folder of runs/<id>/recording.rrd")
    p.add_argument("--out", type=Path, default=None, help="screenshot folder (default RUNS/look)")
    p.add_argument("--jobs", type=int, default=cores(), help="browser tabs at once (at most the cores)")
    p.add_argument("--timeout", type=float, default=240.0, help="seconds before a tab's last picture is kept")
    args = p.parse_args(argv)
    rrds = {d.name: d / "recording.rrd" for d in sorted(args.runs.iterdir()) if (d / "recording.rrd").is_file()}
    if (args.runs / "report.rrd").is_file():
        rrds["report"] = args.runs / "report.rrd"
    if not rrds:
        print(f"look: no */recording.rrd under {args.runs}", file=sys.stderr)
        return 2
    t0 = time.monotonic()
    shots = screenshot_recordings(rrds, args.out or args.runs / "look", jobs=args.jobs, timeout_s=args.timeout)
    print(f"look: {len(shots)} screenshots in {time.monotonic() - t0:.0f} s")
    from PIL import Image

    for name, path in shots.items():
        img = np.asarray(Image.open(path).convert("RGB"))
        stats = [view_stats(img, b) for b in find_views(img)]
        print(f"  {path}: {len(stats)} views; drawn " + ", ".join(f"{s.drawn_share:.0%}" for s in stats))
    return 0


if __name__ == "__main__":
    sys.exit(main())
