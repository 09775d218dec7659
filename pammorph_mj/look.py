"""Looks at recordings the way a new user does: in rerun's web viewer, in headless Chromium.

``python -m pammorph_mj.look RUNS_DIR [--out DIR] [--jobs N]`` (what ``make look`` runs) serves
the rerun web viewer once (``rerun --serve-web``), serves ``RUNS_DIR`` over HTTP, starts one
headless Chromium (software rendering: SwiftShader through ANGLE, the only renderer that works on
these machines) and opens every ``RUNS_DIR/<id>/recording.rrd`` in its own browser tab,
``N`` tabs at a time. Each tab is watched over the DevTools protocol until the viewer has drawn
the recording's views and the picture has stopped changing; that screenshot is saved as
``<out>/<id>.png``.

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

from pammorph_mj.output.plotframe import VIEW_BACKGROUND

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
        proc.terminate()
        try:
            proc.wait(10)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()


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
            msg = json.loads(ws.recv(timeout=120))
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


def _loaded(img: np.ndarray, n_views: int | None) -> bool:
    views = find_views(img)
    return bool(views) and (n_views is None or len(views) >= n_views)


def screenshot_recordings(rrds: dict[str, Path], out_dir: Path, *, jobs: int = 4, n_views: dict | None = None,
                          settle_s: float = 10.0, timeout_s: float = 240.0, poll_s: float = 5.0,
                          chromium: str | None = None) -> dict[str, Path]:
    """Opens each recording in the web viewer and saves ``<out_dir>/<name>.png``.

    Args:
      rrds: name -> recording file; all must lie under one common folder (it is served over HTTP).
      out_dir: where the screenshots go.
      jobs: tabs open at once.
      n_views: name -> number of views its blueprint lays out; a screenshot counts as loaded only
        when that many view regions are seen (without it: one).
      settle_s: after the views appear, the picture must stay unchanged this long.
      timeout_s: the last screenshot is kept after this long, loaded or not.
      poll_s: seconds between screenshots of a tab.
      chromium: the browser binary (default :func:`find_chromium`).
    Returns:
      name -> screenshot path.
    """
    from PIL import Image

    chromium = chromium or find_chromium()
    if chromium is None:
        raise RuntimeError("no chromium on PATH (apt-get install -y chromium)")
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    paths = {k: Path(v).resolve() for k, v in rrds.items()}
    root = Path(os.path.commonpath([p.parent for p in paths.values()]))
    n_views = n_views or {}
    done: dict[str, Path] = {}
    with tempfile.TemporaryDirectory(prefix="pammorph-look-") as tmp, _file_server(root) as files, \
            _viewer(Path(tmp)) as viewer, _browser(chromium, Path(tmp)) as endpoint:
        pending = list(paths)
        active: dict[str, dict] = {}
        while pending or active:
            while pending and len(active) < jobs:
                name = pending.pop(0)
                tab = _Tab(endpoint)
                rrd_url = files + "/" + quote(paths[name].relative_to(root).as_posix())
                tab.navigate(f"{viewer}/?url={quote(rrd_url, safe='')}")
                active[name] = {"tab": tab, "t0": time.monotonic(), "last": None, "since": None}
            time.sleep(poll_s)
            for name in list(active):
                st = active[name]
                img = st["tab"].screenshot()
                now = time.monotonic()
                same = st["last"] is not None and st["last"].shape == img.shape and np.array_equal(st["last"], img)
                if not _loaded(img, n_views.get(name)) or not same:
                    st["since"] = None if not _loaded(img, n_views.get(name)) else (st["since"] if same else now)
                st["last"] = img
                finished = st["since"] is not None and now - st["since"] >= settle_s
                if finished or now - st["t0"] > timeout_s:
                    path = out_dir / f"{name}.png"
                    Image.fromarray(img).save(path)
                    done[name] = path
                    st["tab"].close()
                    del active[name]
                    print(f"look: {name}: {path} after {now - st['t0']:.0f} s"
                          + ("" if finished else " (timed out, not settled)"), flush=True)
    return done


def main(argv=None) -> int:
    p = argparse.ArgumentParser(prog="python -m pammorph_mj.look", description=__doc__.splitlines()[0])
    p.add_argument("runs", type=Path, nargs="?", default=Path("runs"), help="folder of runs/<id>/recording.rrd")
    p.add_argument("--out", type=Path, default=None, help="screenshot folder (default RUNS/look)")
    p.add_argument("--jobs", type=int, default=4, help="browser tabs at once")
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
