"""``pammorph view`` opens framed on the model: a screenshot of MuJoCo's viewer under Xvfb.

Each model is opened as ``pammorph view`` opens it (``pammorph_mj.viewer.load`` handed to
``mujoco.viewer.launch`` as its loader), with the side panels hidden so that the 3-D view is
the window and the floor planes transparent so that only the apparatus counts. It runs on a
virtual X display; the window is found through Xlib and screenshotted until it has left the
viewer's loading screen and two grabs a second apart measure the same. As the browser check measures a view, the check measures
what is drawn: the share of the window's pixels the model covers and the span of its ink. The
analysis is tested on drawn images first, so the screenshot test cannot pass by measuring
nothing. Without Xvfb (Debian: apt-get install xvfb) the screenshot test is skipped with that
reason.
"""

from __future__ import annotations

import ctypes
import ctypes.util
import dataclasses
import os
import shutil
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from pammorph_mj import viewer

BACKGROUND_MAX = 40        # a pixel whose channels are all <= this is the (black) background
LOADING_RGB = (51, 76, 102)  # the viewer's "LOADING..." screen fills the window with this colour
MIN_DRAWN_SHARE = 0.03     # the model covers at least this share of the window (a slender arm: 6 %)
MIN_SPAN = 0.4             # and its ink spans at least this share of the window's width or height


@dataclasses.dataclass(frozen=True)
class Framing:
    drawn_share: float                  # share of the window's pixels that are not background
    span: tuple[float, float]           # ink box width / window width, height / window height
    edges_touched: int                  # window borders (3 px band) with ink on them


def framing_of(img: np.ndarray) -> Framing:
    """What the model covers in a window screenshot (H x W x 3, uint8)."""
    ink = img[..., :3].max(axis=-1) > BACKGROUND_MAX
    if not ink.any():
        return Framing(0.0, (0.0, 0.0), 0)
    rows, cols = np.flatnonzero(ink.any(axis=1)), np.flatnonzero(ink.any(axis=0))
    span = ((cols[-1] - cols[0] + 1) / ink.shape[1], (rows[-1] - rows[0] + 1) / ink.shape[0])
    band = 3
    edges = sum(bool(e.any()) for e in (ink[:band], ink[-band:], ink[:, :band], ink[:, -band:]))
    return Framing(float(ink.mean()), span, edges)


def loading(img: np.ndarray) -> bool:
    """The viewer's loading screen (most of the window in its one colour)."""
    return float(np.all(img[..., :3] == LOADING_RGB, axis=-1).mean()) > 0.5


def check(f: Framing) -> list[str]:
    bad = []
    if f.drawn_share < MIN_DRAWN_SHARE:
        bad.append(f"the model covers {f.drawn_share:.1%} of the window (< {MIN_DRAWN_SHARE:.0%})")
    if max(f.span) < MIN_SPAN:
        bad.append(f"its ink spans {f.span[0]:.0%} x {f.span[1]:.0%} of the window (< {MIN_SPAN:.0%})")
    if f.edges_touched >= 3:
        bad.append(f"it touches {f.edges_touched} window borders: cut off by the camera")
    return bad


def _canvas(h=300, w=400):
    return np.zeros((h, w, 3), np.uint8)


def test_the_check_passes_a_framed_model_and_catches_a_speck_and_a_cut_off_one():
    framed = _canvas()
    framed[60:240, 80:320] = (230, 200, 60)
    assert check(framing_of(framed)) == []
    speck = _canvas()
    speck[140:160, 190:215] = (230, 200, 60)          # ~0.4 %: what the viewer showed unframed
    assert len(check(framing_of(speck))) == 2
    cut = _canvas()
    cut[:, :] = (230, 200, 60)
    assert any("cut off" in b for b in check(framing_of(cut)))
    assert framing_of(_canvas()).drawn_share == 0.0
    screen = _canvas()
    screen[:, :] = LOADING_RGB
    assert loading(screen) and not loading(framed)
    moved = np.roll(framed, 2, axis=1)
    assert _same(framed, moved) and not _same(framed, speck)


# --------------------------------------------------------------------------------------------
# Xvfb, Xlib and the viewer
# --------------------------------------------------------------------------------------------

class _XWindowAttributes(ctypes.Structure):
    _fields_ = [("x", ctypes.c_int), ("y", ctypes.c_int), ("width", ctypes.c_int), ("height", ctypes.c_int),
                ("border_width", ctypes.c_int), ("depth", ctypes.c_int), ("visual", ctypes.c_void_p),
                ("root", ctypes.c_ulong), ("class_", ctypes.c_int), ("bit_gravity", ctypes.c_int),
                ("win_gravity", ctypes.c_int), ("backing_store", ctypes.c_int),
                ("backing_planes", ctypes.c_ulong), ("backing_pixel", ctypes.c_ulong),
                ("save_under", ctypes.c_int), ("colormap", ctypes.c_ulong), ("map_installed", ctypes.c_int),
                ("map_state", ctypes.c_int), ("all_event_masks", ctypes.c_long),
                ("your_event_mask", ctypes.c_long), ("do_not_propagate_mask", ctypes.c_long),
                ("override_redirect", ctypes.c_int), ("screen", ctypes.c_void_p)]


def mapped_windows(display: str) -> list[tuple[int, int, int, int]]:
    """(x, y, width, height) of the viewable top-level windows of an X display."""
    x11 = ctypes.CDLL(ctypes.util.find_library("X11") or "libX11.so.6")
    x11.XOpenDisplay.restype = ctypes.c_void_p
    x11.XOpenDisplay.argtypes = [ctypes.c_char_p]
    x11.XDefaultRootWindow.restype = ctypes.c_ulong
    x11.XDefaultRootWindow.argtypes = [ctypes.c_void_p]
    x11.XQueryTree.argtypes = [ctypes.c_void_p, ctypes.c_ulong, ctypes.POINTER(ctypes.c_ulong),
                               ctypes.POINTER(ctypes.c_ulong), ctypes.POINTER(ctypes.POINTER(ctypes.c_ulong)),
                               ctypes.POINTER(ctypes.c_uint)]
    x11.XGetWindowAttributes.argtypes = [ctypes.c_void_p, ctypes.c_ulong, ctypes.POINTER(_XWindowAttributes)]
    x11.XFree.argtypes = [ctypes.c_void_p]
    x11.XCloseDisplay.argtypes = [ctypes.c_void_p]
    dpy = x11.XOpenDisplay(display.encode())
    if not dpy:
        return []
    try:
        root, parent = ctypes.c_ulong(), ctypes.c_ulong()
        children, n = ctypes.POINTER(ctypes.c_ulong)(), ctypes.c_uint()
        x11.XQueryTree(dpy, x11.XDefaultRootWindow(dpy), ctypes.byref(root), ctypes.byref(parent),
                       ctypes.byref(children), ctypes.byref(n))
        out = []
        for i in range(n.value):
            a = _XWindowAttributes()
            if x11.XGetWindowAttributes(dpy, children[i], ctypes.byref(a)) and a.map_state == 2:  # IsViewable
                out.append((a.x, a.y, a.width, a.height))
        if children:
            x11.XFree(children)
        return out
    finally:
        x11.XCloseDisplay(dpy)


@pytest.fixture(scope="module")
def xdisplay():
    xvfb = shutil.which("Xvfb")
    if xvfb is None:
        pytest.skip("Xvfb is not installed (Debian: apt-get install xvfb): the viewer screenshot is not taken")
    number = next(n for n in range(90, 200) if not Path(f"/tmp/.X11-unix/X{n}").exists()
                  and not Path(f"/tmp/.X{n}-lock").exists())
    display = f":{number}"
    proc = subprocess.Popen([xvfb, display, "-screen", "0", "1280x800x24", "-nolisten", "tcp"],
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    while not Path(f"/tmp/.X11-unix/X{number}").exists():
        if proc.poll() is not None:
            pytest.skip(f"Xvfb {display} did not start (exit {proc.returncode})")
        time.sleep(0.1)
    yield display
    proc.terminate()
    proc.wait()


# the viewer as `pammorph view` opens it (the same loader: the file's path, the home keyframe),
# without its side panels and with the floor planes transparent
_CHILD = """
import sys, mujoco, mujoco.viewer
from pammorph_mj import viewer
model, data, path = viewer.load(sys.argv[1])
model.geom_rgba[model.geom_type == mujoco.mjtGeom.mjGEOM_PLANE, 3] = 0.0
mujoco.viewer.launch(loader=lambda: (model, data, path), show_left_ui=False, show_right_ui=False)
"""


def _same(a: np.ndarray, b: np.ndarray) -> bool:
    fa, fb = framing_of(a), framing_of(b)
    return (fa.drawn_share > 0 and abs(fa.drawn_share - fb.drawn_share) <= 0.005
            and max(abs(x - y) for x, y in zip(fa.span, fb.span)) <= 0.01)


def _screenshot(display: str, name: str, out: Path, argv=None, crop=(0.0, 1.0)) -> np.ndarray | None:
    """The viewer's window (its columns ``crop``, as fractions of the width) once drawn and
    settled; None if it died first. ``argv`` replaces the child's command line."""
    from PIL import ImageGrab
    env = {**os.environ, "DISPLAY": display, "LIBGL_ALWAYS_SOFTWARE": "1"}
    env.pop("MUJOCO_GL", None)
    child = subprocess.Popen(argv or [sys.executable, "-c", _CHILD, name], env=env,
                             stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        last = None
        while child.poll() is None:
            time.sleep(1.0)
            wins = [w for w in mapped_windows(display) if w[2] > 100 and w[3] > 100]
            if not wins:
                continue
            x, y, w, h = max(wins, key=lambda b: b[2] * b[3])
            img = np.asarray(ImageGrab.grab(bbox=(x, y, x + w, y + h), xdisplay=display).convert("RGB"))
            img = img[:, int(crop[0] * w):int(crop[1] * w)]
            # settled: out of the loading screen, and what is drawn the same as one grab before
            # (the model may still move a little, and the real-time overlay changes)
            if last is not None and last.shape == img.shape and not loading(img) and _same(last, img):
                from PIL import Image
                Image.fromarray(img).save(out)
                return img
            last = img
        return None
    finally:
        if child.poll() is None:
            child.kill()
        child.wait()


@pytest.mark.parametrize("name", viewer.MODELS)
def test_view_opens_framed_on_the_model(xdisplay, name, tmp_path):
    out = tmp_path / f"view_{name}.png"
    img = None
    for _ in range(3):   # Mesa on Xvfb occasionally loses the GLX context at start-up
        img = _screenshot(xdisplay, name, out)
        if img is not None:
            break
    assert img is not None, f"the viewer on {name} exited before drawing"
    f = framing_of(img)
    print(f"{name}: window {img.shape[1]}x{img.shape[0]}, model covers {f.drawn_share:.1%}, "
          f"ink spans {f.span[0]:.0%} x {f.span[1]:.0%}, borders touched {f.edges_touched} ({out})")
    assert not check(f), f"{name}: " + "; ".join(check(f))


def test_stock_mujoco_viewer_opens_the_model_file(xdisplay, tmp_path):
    """``python -m mujoco.viewer --mjcf=mjcf/cell/scene.xml``, no pammorph code in the command:
    mujoco's plugin entry point loads the library, and the model is drawn framed in the 3-D
    view between the viewer's two side panels (the middle third of its window)."""
    scene = str(viewer.scene_path("cell"))
    img = None
    for _ in range(3):
        img = _screenshot(xdisplay, "cell", tmp_path / "mujoco_viewer_cell.png",
                          argv=[sys.executable, "-m", "mujoco.viewer", f"--mjcf={scene}"], crop=(0.34, 0.66))
        if img is not None:
            break
    assert img is not None, "python -m mujoco.viewer exited before drawing"
    f = framing_of(img)
    print(f"python -m mujoco.viewer, cell: the 3-D view's middle covered {f.drawn_share:.1%}, ink spans "
          f"{f.span[0]:.0%} x {f.span[1]:.0%}")
    assert f.drawn_share > 0.2 and f.span[1] > 0.3, f


def test_view_cell_steps_the_converged_skin_cell_framed_with_its_skin_drawn(xdisplay, tmp_path):
    """``pammorph view cell`` as it runs (the passive viewer stepping the cell, the slider's
    9.58 kPa into the skin plugin; side panels hidden): framed, and the ``pammorph.skinrom``
    plugin's drawing, the FMC's node grid in pale yellow lines, covers a share of the view (the
    finite-difference cell's flex skin, a solid surface, has none of that colour)."""
    argv = [sys.executable, "-c", "from pammorph_mj import viewer; viewer.view('cell', 9.58, ui=False)"]
    shares = {}
    for skin in ("fe", "fd"):
        img = None
        for _ in range(3):
            img = _screenshot(xdisplay, "cell", tmp_path / f"view_cell_{skin}.png",
                              argv=argv[:2] + [argv[2].replace("ui=False", f"ui=False, skin={skin!r}")])
            if img is not None:
                break
        assert img is not None, f"pammorph view cell (skin {skin}) exited before drawing"
        f = framing_of(img)
        assert not check(f), f"{skin}: " + "; ".join(check(f))
        r, g, b = (img[..., k].astype(int) for k in range(3))
        shares[skin] = float(np.mean((r > 200) & (np.abs(r - g) < 12) & (b > 140) & (b < 200)))
    print(f"pammorph view cell: the skin grid's colour covers {shares['fe']:.1%} of the view ({shares['fd']:.2%} fd)")
    assert shares["fe"] > 0.02 > shares["fd"]
