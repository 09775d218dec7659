"""A y-against-x panel laid out as a plot for a rerun 2-D view: frame, ticks, labels, legend.

rerun's time-series view plots against a timeline, so a curve whose x is a pressure or a strain
(not monotone: the cell goes up and back down) has no native plot there. Logged as a 2-D line
strip in raw units it is unreadable: a 2-D view keeps one scale for both axes, so 550 kPa against
a strain of 0.85 is a flat line. :func:`layout` therefore maps each axis of a
:class:`~pammorph_mj.output.results.Panel` onto a fixed plot box of :data:`BOX_W` x :data:`BOX_H` view
units (log10 for ``logx``), and adds what a plot needs to be read: a frame, "nice" ticks with
their values, the axis labels and a legend whose entries are written in their line's colour.
rerun draws labels at a fixed screen size and centred on their anchor, so the anchors sit in
margins sized for that.

Pure numpy; :mod:`pammorph_mj.output.blueprints` logs the result with rerun. Screen y points down in a
2-D view, so larger values get smaller view y.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from pammorph_mj.output.results import ExperimentResult, Panel

#: Background of every view of our blueprints (a "paper" colour the viewer's panels never use;
#: the screenshot check finds views by it).
VIEW_BACKGROUND = (246, 244, 236)
INK = (40, 40, 40)                 # frame, ticks, tick values, axis labels
GRID = (214, 211, 200)
BOX_W, BOX_H = 160.0, 100.0        # plot box in view units
PAD = 0.04                         # data range padding, share of the span on each side
TICK_LEN = 2.0
LEGEND_ROW = 9.0                   # view units between legend rows
LEGEND_CHARS = 48                  # longer legend texts are cut (the entity keeps the full label)
#: Line colours, in the order of a panel's lines: one table for the PNG (matplotlib) and the
#: recording (rerun), so a curve has one colour in both. Dark, saturated colours far apart in
#: CIELAB (every pair at least :data:`MIN_DELTA_E` apart, tested): readable on the paper
#: background. A style that names a colour (``"k--"``) keeps it.
PALETTE = [(31, 119, 180), (230, 97, 1), (44, 160, 44), (214, 39, 40), (148, 103, 189),
           (140, 86, 75), (227, 119, 194), (23, 190, 207), (188, 189, 34)]
MIN_DELTA_E = 20.0
_STYLE_COLOURS = {"k": (20, 20, 20), "r": (214, 39, 40), "b": (31, 119, 180), "g": (44, 160, 44),
                  "m": (227, 119, 194), "c": (23, 190, 207), "y": (188, 189, 34)}


def lab(rgb) -> np.ndarray:
    """CIELAB (D65) of sRGB colours ``rgb`` (0-255, [..., 3])."""
    c = np.asarray(rgb, dtype=float) / 255.0
    c = np.where(c <= 0.04045, c / 12.92, ((c + 0.055) / 1.055) ** 2.4)
    m = np.array([[0.4124, 0.3576, 0.1805], [0.2126, 0.7152, 0.0722], [0.0193, 0.1192, 0.9505]])
    xyz = c @ m.T / np.array([0.95047, 1.0, 1.08883])
    f = np.where(xyz > (6 / 29) ** 3, np.cbrt(xyz), xyz / (3 * (6 / 29) ** 2) + 4 / 29)
    return np.stack([116 * f[..., 1] - 16, 500 * (f[..., 0] - f[..., 1]), 200 * (f[..., 1] - f[..., 2])], axis=-1)


def delta_e(a, b) -> float:
    """CIE76 colour difference of two sRGB colours."""
    return float(np.linalg.norm(lab(a) - lab(b)))


def colour_table(result: ExperimentResult) -> dict[tuple[str, str], tuple[int, int, int]]:
    """One colour per plotted curve (table, column) over every panel of ``result``: a curve keeps
    its colour in every panel and in both outputs, and the curves of one panel differ (a curve
    first met in a panel takes the first palette colour no other curve of that panel has)."""
    out: dict[tuple[str, str], tuple[int, int, int]] = {}
    for fig in result.figures:
        for panel in fig.panels:
            taken = {out[(ln.table, ln.y)] for ln in panel.lines if (ln.table, ln.y) in out}
            for i, ln in enumerate(panel.lines):
                key = (ln.table, ln.y)
                if key in out:
                    continue
                named = next((_STYLE_COLOURS[ch] for ch in ln.style if ch in _STYLE_COLOURS), None)
                free = [c for c in PALETTE if c not in taken]
                if named is not None and named not in taken:
                    out[key] = named
                else:
                    out[key] = free[0] if free else PALETTE[i % len(PALETTE)]
                taken.add(out[key])
    return out


@dataclasses.dataclass(frozen=True)
class Axis:
    """One axis: data limits, ticks (data values) and their printed values."""

    lo: float
    hi: float
    log: bool
    ticks: tuple[float, ...]
    tick_labels: tuple[str, ...]
    minor: tuple[float, ...] = ()

    def to_unit(self, v) -> np.ndarray:
        """Data values -> [0, 1] along the axis."""
        v = np.asarray(v, dtype=float)
        if self.log:
            with np.errstate(divide="ignore", invalid="ignore"):
                v = np.log10(v)
            return (v - math.log10(self.lo)) / (math.log10(self.hi) - math.log10(self.lo))
        return (v - self.lo) / (self.hi - self.lo)


@dataclasses.dataclass(frozen=True)
class Curve:
    """One line of the panel in view units.

    Attributes:
      label: legend text.
      colour: RGB.
      strips: polylines ([n, 2] each) to draw: the whole line, or its dashes for ``--``/``:``.
      markers: [m, 2] marker positions (empty when the style has none).
      x, y: the finite data values, for hover and tests.
    """

    label: str
    colour: tuple[int, int, int]
    strips: tuple[np.ndarray, ...]
    markers: np.ndarray
    x: np.ndarray
    y: np.ndarray
    symbol: str


@dataclasses.dataclass(frozen=True)
class PlotLayout:
    """Everything drawn for one panel, in view units (x right, y down; plot box [0, W] x [0, H])."""

    xaxis: Axis
    yaxis: Axis
    curves: tuple[Curve, ...]
    frame: np.ndarray                          # closed polyline of the plot box
    tick_marks: tuple[np.ndarray, ...]         # short segments
    grid: tuple[np.ndarray, ...]               # light lines at the major ticks
    text: tuple[tuple[float, float, str], ...] # (x, y, text) anchors for tick values and axis labels
    legend: tuple[tuple[float, float, str, tuple[int, int, int]], ...]
    bounds: tuple[float, float, float, float]  # x0, x1, y0, y1 of the view to show

    def view_x(self, v):
        return BOX_W * self.xaxis.to_unit(v)

    def view_y(self, v):
        return BOX_H * (1.0 - self.yaxis.to_unit(v))


def nice_step(span: float, n: int = 5) -> float:
    """A step of 1, 2, 2.5 or 5 x 10^k giving about ``n`` intervals over ``span`` (> 0)."""
    raw = span / max(n, 1)
    k = math.floor(math.log10(raw))
    for m in (1.0, 2.0, 2.5, 5.0, 10.0):
        if m * 10 ** k >= raw * 0.999:
            return m * 10 ** k
    return 10.0 ** (k + 1)


def _fmt(values: np.ndarray, step: float) -> list[str]:
    big = max(abs(float(values.min())), abs(float(values.max())))
    if big >= 1e5 or (step < 1e-3 and big > 0):
        return [f"{v:.3g}" for v in values]
    dec = max(0, -math.floor(math.log10(step) + 1e-9))
    if abs(step / 10 ** math.floor(math.log10(step)) - 2.5) < 1e-6:
        dec += 1
    out = []
    for v in values:
        text = f"{v:.{dec}f}"
        out.append(f"{0.0:.{dec}f}" if float(text) == 0.0 else text)  # no "-0.0"
    return out


def linear_axis(lo: float, hi: float, n: int = 5) -> Axis:
    """Padded limits around data [lo, hi] and ticks inside them."""
    if not (math.isfinite(lo) and math.isfinite(hi)):
        lo, hi = 0.0, 1.0
    if hi - lo <= 1e-12 * max(1.0, abs(lo), abs(hi)):
        half = 0.1 * abs(lo) if lo != 0 else 1.0
        lo, hi = lo - half, hi + half
    span = hi - lo
    lo, hi = lo - PAD * span, hi + PAD * span
    step = nice_step(hi - lo, n)
    first = math.ceil(lo / step - 1e-9) * step
    ticks = np.arange(first, hi + 1e-9 * step, step)
    ticks = ticks[(ticks >= lo - 1e-9 * step) & (ticks <= hi + 1e-9 * step)]
    return Axis(lo, hi, False, tuple(float(t) for t in ticks), tuple(_fmt(ticks, step)))


def log_axis(lo: float, hi: float) -> Axis:
    """Limits padded in log10 around positive data [lo, hi]; 1-2-5 values labelled (decades only over
    more than ~3 decades), 2..9 as minor ticks."""
    if not (lo > 0 and math.isfinite(hi) and hi >= lo):
        lo, hi = 1.0, 10.0
    a, b = math.log10(lo), math.log10(hi)
    if b - a < 1e-9:
        a, b = a - 0.5, b + 0.5
    span = b - a
    a, b = a - PAD * span, b + PAD * span
    decades = [10.0 ** k for k in range(math.ceil(a - 1e-9), math.floor(b + 1e-9) + 1)]
    minor = [m * 10.0 ** k for k in range(math.floor(a), math.ceil(b) + 1) for m in range(2, 10)
             if a <= math.log10(m * 10.0 ** k) <= b]
    if len(decades) < 2 or b - a <= 3.5:  # up to ~3 decades: label the 1-2-5 values too
        decades = sorted(set(decades) | {v for v in minor if round(v / 10 ** math.floor(math.log10(v))) in (2, 5)})
    labels = [f"{v:g}" for v in decades]
    return Axis(10 ** a, 10 ** b, True, tuple(decades), tuple(labels), tuple(minor))


def _dashes(pts: np.ndarray, on: float, off: float) -> list[np.ndarray]:
    """Splits a polyline (view units) into dashes ``on`` long with gaps ``off``."""
    if len(pts) < 2:
        return [pts]
    seg = np.linalg.norm(np.diff(pts, axis=0), axis=1)
    s = np.concatenate([[0.0], np.cumsum(seg)])
    total = s[-1]
    if total <= on:
        return [pts]
    def piece(a, b):
        ts = np.concatenate([[a], s[(s > a) & (s < b)], [b]])
        return np.column_stack([np.interp(ts, s, pts[:, 0]), np.interp(ts, s, pts[:, 1])])

    out, spans = [], []
    start, end = 0.0, 0.0
    while start < total:
        end = min(start + on, total)
        out.append(piece(start, end))
        spans.append((start, end))
        start = end + off
    if end < total:  # the line ends in a gap: a last short dash marks where the data ends
        out.append(piece(max(end, total - 0.5 * on), total))
        spans.append((max(end, total - 0.5 * on), total))
    # an extreme of the curve (a peak) that falls in a gap gets a short dash of its own, so the
    # drawn curve reaches the data's extremes
    for k in {int(np.argmin(pts[:, 0])), int(np.argmax(pts[:, 0])), int(np.argmin(pts[:, 1])), int(np.argmax(pts[:, 1]))}:
        se = s[k]
        if not any(a <= se <= b for a, b in spans):
            a, b = max(0.0, se - 0.25 * on), min(total, se + 0.25 * on)
            out.append(piece(a, b))
            spans.append((a, b))
    return out


def _symbol(style: str) -> tuple[bool, bool, str, str]:
    """(draws a line, draws markers, dash kind, legend symbol) of a matplotlib format string."""
    markers = any(c in style for c in "os^vd*x+.")
    if "--" in style:
        dash = "--"
    elif ":" in style:
        dash = ":"
    elif "-." in style:
        dash = "-."
    else:
        dash = "-" if ("-" in style or not markers) else ""
    line = dash != ""
    sym = {"-": "\u2014", "--": "- -", ":": "\u00b7\u00b7\u00b7", "-.": "-\u00b7", "": ""}[dash]
    if markers:
        sym = (sym + "\u25cf" + sym) if sym else "\u25cf"
    return line, markers, dash, sym


def layout(result: ExperimentResult, panel: Panel) -> PlotLayout:
    """Lays out ``panel`` (its lines read from ``result``'s tables) as a plot in view units."""
    data = []
    for ln in panel.lines:
        t = result.table(ln.table)
        x = np.asarray(t.columns[ln.x], dtype=float)
        y = np.asarray(t.columns[ln.y], dtype=float)
        ok = np.isfinite(x) & np.isfinite(y)
        if panel.logx:
            ok &= x > 0
        if panel.logy:
            ok &= y > 0
        data.append((ln, x[ok], y[ok]))
    xs = np.concatenate([d[1] for d in data]) if data else np.empty(0)
    ys = np.concatenate([d[2] for d in data]) if data else np.empty(0)
    lo_x, hi_x = (float(xs.min()), float(xs.max())) if xs.size else (0.0, 1.0)
    lo_y, hi_y = (float(ys.min()), float(ys.max())) if ys.size else (0.0, 1.0)
    if panel.categories:
        n = len(panel.categories)
        xaxis = Axis(-0.5, n - 0.5, False, tuple(float(i) for i in range(n)), tuple(panel.categories))
    else:
        xaxis = log_axis(lo_x, hi_x) if panel.logx else linear_axis(lo_x, hi_x)
    yaxis = log_axis(lo_y, hi_y) if panel.logy else linear_axis(lo_y, hi_y)
    vx = lambda v: BOX_W * xaxis.to_unit(v)  # noqa: E731
    vy = lambda v: BOX_H * (1.0 - yaxis.to_unit(v))  # noqa: E731

    colours = colour_table(result)
    curves = []
    for i, (ln, x, y) in enumerate(data):
        pts = np.column_stack([vx(x), vy(y)])
        line, markers, dash, sym = _symbol(ln.style)
        strips: list[np.ndarray] = []
        if line and len(pts) >= 2:
            if dash == "--":
                strips = _dashes(pts, 5.0, 3.0)
            elif dash == ":":
                strips = _dashes(pts, 1.2, 2.0)
            elif dash == "-.":
                strips = _dashes(pts, 5.0, 2.0)
            else:
                strips = [pts]
        mk = pts if (markers or len(pts) < 2) else np.empty((0, 2))
        curves.append(Curve(ln.label or ln.y, colours[(ln.table, ln.y)], tuple(strips), mk, x, y, sym))

    frame = np.array([[0, 0], [BOX_W, 0], [BOX_W, BOX_H], [0, BOX_H], [0, 0]], dtype=float)
    marks, grid, text = [], [], []
    # category names longer than their slot alternate between two rows
    slot = BOX_W / max(len(xaxis.ticks), 1)
    stagger = bool(panel.categories) and any(CHAR_W * len(c) > slot for c in panel.categories)
    for k, (t, lab) in enumerate(zip(xaxis.ticks, xaxis.tick_labels)):
        x = float(vx(t))
        marks.append(np.array([[x, BOX_H], [x, BOX_H + TICK_LEN]]))
        grid.append(np.array([[x, 0.0], [x, BOX_H]]))
        text.append((x, BOX_H + TICK_LEN + 4.5 + (CATEGORY_STAGGER if stagger and k % 2 else 0.0), lab))
    for t in xaxis.minor:
        x = float(vx(t))
        marks.append(np.array([[x, BOX_H], [x, BOX_H + 0.6 * TICK_LEN]]))
    for t in yaxis.minor:
        y = float(vy(t))
        marks.append(np.array([[-0.6 * TICK_LEN, y], [0.0, y]]))
    for t, lab in zip(yaxis.ticks, yaxis.tick_labels):
        y = float(vy(t))
        marks.append(np.array([[-TICK_LEN, y], [0.0, y]]))
        grid.append(np.array([[0.0, y], [BOX_W, y]]))
        text.append((-TICK_LEN - 3.0 - 2.2 * len(lab), y, lab))
    x_label_y = BOX_H + 17.0 + (CATEGORY_STAGGER if stagger else 0.0)
    text.append((BOX_W / 2, x_label_y, panel.xlabel + (" (log scale)" if panel.logx else "")))
    text.append((BOX_W / 2, -9.0, "\u2191 " + panel.ylabel + (" (log scale)" if panel.logy else "")))  # centred above the box: never cut off
    legend = _legend(curves, x_label_y + LEGEND_ROW + 1.0) if len(curves) > 1 else ()
    below = bool(legend) and legend[0][1] > BOX_H
    bottom = max([x_label_y + 7.0] + [y + 1.2 * LEGEND_ROW for _, y, _, _ in legend])
    right = BOX_W + 8.0 if below or not legend else BOX_W + 8.0 + legend_width([t for _, _, t, _ in legend])
    bounds = (-30.0, right, -17.0, bottom)
    return PlotLayout(xaxis, yaxis, tuple(curves), frame, tuple(marks), tuple(grid), tuple(text),
                      tuple(legend), bounds)


LEGEND_ROWS_BELOW = 4       # more legend rows than this stand right of the box instead
CATEGORY_STAGGER = 8.0    # view units between the two rows of staggered category names
#: view units per character of a label (rerun draws labels at a fixed screen size; this is the
#: width at the plot's usual on-screen scale, with some to spare)
CHAR_W = 4.0


def _densify(strip: np.ndarray, step: float = 1.0) -> np.ndarray:
    """Points along a polyline at most ``step`` apart (a segment crossing a box has points in it)."""
    if len(strip) < 2:
        return strip
    seg = np.linalg.norm(np.diff(strip, axis=0), axis=1)
    s = np.concatenate([[0.0], np.cumsum(seg)])
    t = np.linspace(0.0, s[-1], max(2, int(s[-1] / step) + 1))
    return np.column_stack([np.interp(t, s, strip[:, 0]), np.interp(t, s, strip[:, 1])])


def legend_box(texts: list[str], corner: str) -> tuple[float, float, float, float]:
    """(x0, y0, x1, y1) of a legend of ``texts`` in ``corner`` of the plot box (view units):
    ``top-left``, ``top-right``, ``bottom-left``, ``bottom-right``, ``top-centre``, ``bottom-centre``."""
    w = CHAR_W * max((len(t) for t in texts), default=0) + 4.0
    h = LEGEND_ROW * len(texts) + 2.0
    vert, horiz = corner.split("-")
    x0 = {"left": 2.0, "right": BOX_W - 2.0 - w, "centre": 0.5 * (BOX_W - w)}[horiz]
    y0 = 1.5 if vert == "top" else BOX_H - 1.5 - h
    return x0, y0, x0 + w, y0 + h


LEGEND_CORNERS = ("top-right", "top-left", "bottom-right", "bottom-left", "top-centre", "bottom-centre")


def emptiest_corner(points: np.ndarray, texts: list[str], corners=LEGEND_CORNERS) -> tuple[str, int]:
    """The legend corner over the fewest of ``points`` (view units), and that count; ties go
    to the earlier of ``corners``."""
    best = ("top-right", 1 << 60)
    for corner in corners:
        x0, y0, x1, y1 = legend_box(texts, corner)
        n = int(np.count_nonzero((points[:, 0] >= x0) & (points[:, 0] <= x1) & (points[:, 1] >= y0)
                                 & (points[:, 1] <= y1))) if len(points) else 0
        if n < best[1]:
            best = (corner, n)
    return best


def _legend(curves, top: float) -> tuple:
    """Legend rows outside the plot box, so never over the data (a row's text is centred on its
    anchor): up to :data:`LEGEND_ROWS_BELOW` rows under the box, below the x-axis label (``top``:
    the first row's view y); more beside the box, right of it, from its top."""
    texts = [f"{c.symbol}  " + (c.label if len(c.label) <= LEGEND_CHARS else c.label[:LEGEND_CHARS - 1] + "\u2026")
             for c in curves]
    if len(texts) <= LEGEND_ROWS_BELOW:
        return tuple((0.5 * BOX_W, top + LEGEND_ROW * k, t, c.colour) for k, (t, c) in enumerate(zip(texts, curves)))
    x = BOX_W + 6.0 + 0.5 * legend_width(texts)
    return tuple((x, 4.0 + LEGEND_ROW * k, t, c.colour) for k, (t, c) in enumerate(zip(texts, curves)))


def legend_width(texts) -> float:
    """Estimated width of legend rows in view units."""
    return CHAR_W * max((len(t) for t in texts), default=0) + 4.0


def legend_extent(lay: "PlotLayout") -> tuple[float, float, float, float] | None:
    """(x0, y0, x1, y1) of a layout's legend in view units (None without one)."""
    if not lay.legend:
        return None
    w = CHAR_W * max(len(t) for _, _, t, _ in lay.legend) + 4.0
    xc = lay.legend[0][0]
    return xc - 0.5 * w, lay.legend[0][1] - 0.5 * LEGEND_ROW - 1.0, xc + 0.5 * w, lay.legend[-1][1] + 0.5 * LEGEND_ROW + 1.0


def is_curve_panel(result: ExperimentResult, panel: Panel) -> bool:
    """A panel not drawn against time (some line's table has no ``time_s``): a plot frame."""
    return not all(result.table(ln.table).is_time_series for ln in panel.lines)
