"""The model files ``mjcf/<apparatus>/model.xml`` and ``scene.xml``, generated from the data files.

``pammorph models`` (``make models``) builds each apparatus as the package runs it (the SPTA and
the cell with their ``pammorph.pam`` line, the cell with its default skin, the converged
finite-element skin reduced to its Ritz coordinates on ``pammorph.skinrom``, the x-frame on its
test machine, the skin sample at 50 % strain on ``pammorph.skin``) and writes:

* ``model.xml``: the complete model, every number exact (the shortest decimal that reads back
  to the same double), the plugin tables inside as ``<custom><text>`` elements. Stock MuJoCo
  loads it from any directory once the plugin library is loaded; it steps bit-identically to the
  model built in code.
* ``scene.xml``: includes ``model.xml`` and frames it: a ``<statistic>`` (centre and extent of
  the model's geometry in its ``home`` keyframe) and a camera ``overview`` looking at it, so
  that MuJoCo's viewer opens on the whole apparatus.

The hand-written parts the builders compose are in ``mjcf/<apparatus>/parts/``; the generated
files are checked in, and ``tests/test_model_files.py`` fails when they are out of date.
"""

from __future__ import annotations

import contextlib
import ctypes
import glob
import math
import os
import threading
from pathlib import Path
from typing import Callable, Iterator

import mujoco
import numpy as np

from pammorph_mj.core import plugins, resources
from pammorph_mj.core.errors import PammorphError
from pammorph_mj.models import cell, skin_sample, spta, xframe
from pammorph_mj.physics.skin import load_skin
from pammorph_mj.sim.skin_sample import sample_spec

# the viewer's default free camera looks from this azimuth/elevation (deg); the overview camera too
VIEW_AZIMUTH_DEG = {"spta": 120.0, "xframe": -90.0, "cell": -90.0, "skin": -60.0}
VIEW_ELEVATION_DEG = {"spta": -20.0, "xframe": -60.0, "cell": -60.0, "skin": -45.0}
FOVY_DEG = 45.0           # MuJoCo's default camera field of view
FILL = 0.8                # the framed geometry spans this fraction of the view's height or width
ASPECT = 1.5              # the view's width / height assumed (the viewer opens 2/3 of a 16:10 screen)


def _spta() -> mujoco.MjSpec:
    return spta.spta_spec()


def _xframe() -> mujoco.MjSpec:
    return xframe.build_spec(xframe.load_params())


def _cell() -> mujoco.MjSpec:
    """The cell as the experiments run it: the default skin (``cell.DEFAULT_SKIN``), unloaded
    (the plugin's ``pressure`` at reset is 0; a caller sets the skin pressure)."""
    return cell.cell_spec()


def _skin() -> mujoco.MjSpec:
    """The skin sample (skin #1) at 50 % strain on ``pammorph.skin``, with its stable step."""
    lay = skin_sample.layout(load_skin("skin1"), 0.5, skin_sample.MeshParams())
    return sample_spec(lay)[0]


BUILDERS: dict[str, Callable[[], mujoco.MjSpec]] = {"spta": _spta, "xframe": _xframe, "cell": _cell,
                                                   "skin": _skin}
SOURCES = {
    "spta": "mjcf/spta/parts, pammorph_mj/data/spta.toml, pam_spta.toml, spta_pneumatics.toml, pneumatics.toml",
    "xframe": "mjcf/xframe/parts, pammorph_mj/data/xframe.toml",
    "cell": "mjcf/cell/parts, mjcf/xframe/parts/model.xml, pammorph_mj/data/cell.toml, xframe.toml, "
            "pneumatics.toml, skin/*.toml",
    "skin": "mjcf/skin/parts, skin/*.toml (skin1 at strain 0.5)",
}

# --------------------------------------------------------------------------------------------
# Exact XML
# --------------------------------------------------------------------------------------------

_xml_lock = threading.Lock()


def _precision_hook():
    """MuJoCo's exported (internal) switch of the digits its XML writer prints, thread-local.

    ``MjSpec.to_xml`` prints 6 significant digits by default, which does not give the model
    back (an inertia on its triangle inequality then fails to load); precision 0 prints each
    number as the shortest text that reads back to the same double.
    """
    lib_dir = os.path.dirname(mujoco.__file__)
    names = sorted(glob.glob(os.path.join(lib_dir, "libmujoco.so*")) + glob.glob(os.path.join(lib_dir, "libmujoco*.dylib"))
                   + glob.glob(os.path.join(lib_dir, "mujoco.dll")))
    for name in names:
        lib = ctypes.CDLL(name)
        try:
            get, put = lib._mjPRIVATE__get_xml_precision, lib._mjPRIVATE__set_xml_precision
        except AttributeError:
            continue
        get.restype, put.argtypes = ctypes.c_int, [ctypes.c_int]
        return get, put
    raise PammorphError(f"MuJoCo {mujoco.__version__} has no XML precision switch: the model files "
                        "cannot be written exactly (use the pinned mujoco of constraints.txt)")


@contextlib.contextmanager
def exact_numbers() -> Iterator[None]:
    """Within the block, ``MjSpec.to_xml`` writes every number exactly (this thread only)."""
    get, put = _precision_hook()
    with _xml_lock:
        old = get()
        put(0)
        try:
            yield
        finally:
            put(old)


def exact_xml(spec: mujoco.MjSpec) -> str:
    """``spec.to_xml()`` with every number exact (it compiles back to the same model)."""
    with exact_numbers():
        return spec.to_xml()


# --------------------------------------------------------------------------------------------
# Framing
# --------------------------------------------------------------------------------------------

def visible_points(model: mujoco.MjModel) -> np.ndarray:
    """World points of what the viewer shows in the ``home`` keyframe (or qpos0): the corners of
    each visible geom's bounding box (groups 0-2, not transparent, planes left out) and the
    flex vertices."""
    data = mujoco.MjData(model)
    if model.nkey:
        mujoco.mj_resetDataKeyframe(model, data, 0)
    mujoco.mj_forward(model, data)
    shown = ((model.geom_type != mujoco.mjtGeom.mjGEOM_PLANE) & (model.geom_group <= 2)
             & (model.geom_rgba[:, 3] > 0))
    signs = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)], float)
    pts = []
    for g in np.flatnonzero(shown):
        centre, half = model.geom_aabb[g, :3], model.geom_aabb[g, 3:]
        local = centre + signs * half
        pts.append(data.geom_xpos[g] + local @ data.geom_xmat[g].reshape(3, 3).T)
    if model.nflexvert:
        pts.append(np.asarray(data.flexvert_xpos))
    return np.vstack(pts)


def framing(model: mujoco.MjModel, azimuth_deg: float, elevation_deg: float) -> dict:
    """``<statistic>`` centre and extent and the overview camera's pose that frame the model.

    The camera looks at the centre of the visible geometry from ``azimuth_deg`` /
    ``elevation_deg`` (MuJoCo's convention) at the distance where the geometry's projection
    spans :data:`FILL` of the view's height or width (aspect :data:`ASPECT`), whichever binds.
    MuJoCo's viewer places its free camera 1.5 ``extent`` from ``center``
    (``mjv_defaultFreeCamera``), so ``extent`` is that distance / 1.5.
    """
    pts = visible_points(model)
    center = 0.5 * (pts.min(axis=0) + pts.max(axis=0))
    az, el = math.radians(azimuth_deg), math.radians(elevation_deg)
    forward = np.array([math.cos(el) * math.cos(az), math.cos(el) * math.sin(az), math.sin(el)])
    right = np.cross(forward, [0.0, 0.0, 1.0])
    right /= np.linalg.norm(right)
    up = np.cross(right, forward)
    rel = pts - center
    tan_half = math.tan(math.radians(FOVY_DEG) / 2.0)
    half_h = float(np.abs(rel @ up).max())
    half_w = float(np.abs(rel @ right).max())
    nearest = float(np.max(-(rel @ forward)))      # how far the geometry reaches towards the camera
    distance = max(half_h / (FILL * tan_half), half_w / (FILL * tan_half * ASPECT)) + nearest
    return {"center": center, "extent": distance / 1.5, "pos": center - distance * forward,
            "xyaxes": np.concatenate([right, up])}


def _num(x) -> str:
    return " ".join(f"{float(v) if abs(v) > 1e-12 else 0.0:.6g}" for v in np.atleast_1d(x))


def scene_xml(name: str, model: mujoco.MjModel) -> str:
    """The scene of ``name``: ``model.xml`` framed by a statistic and an overview camera."""
    f = framing(model, VIEW_AZIMUTH_DEG[name], VIEW_ELEVATION_DEG[name])
    return (f"<!-- Generated by `pammorph models` (pammorph_mj/model_files.py): the {name} model\n"
            f"     framed for MuJoCo's viewer. Do not edit; rerun `make models`. -->\n"
            f'<mujoco model="{name} scene">\n'
            f'  <include file="model.xml"/>\n\n'
            f'  <statistic center="{_num(f["center"])}" extent="{_num(f["extent"])}"/>\n'
            f'  <visual>\n'
            f'    <global azimuth="{VIEW_AZIMUTH_DEG[name]:g}" elevation="{VIEW_ELEVATION_DEG[name]:g}"/>\n'
            f'  </visual>\n\n'
            f'  <worldbody>\n'
            f'    <camera name="overview" pos="{_num(f["pos"])}" xyaxes="{_num(f["xyaxes"])}"/>\n'
            f'  </worldbody>\n'
            f'</mujoco>\n')


# --------------------------------------------------------------------------------------------
# The files
# --------------------------------------------------------------------------------------------

def model_xml(name: str, spec: mujoco.MjSpec) -> str:
    """The complete model ``name`` as exact MJCF, with a header naming its sources."""
    spec.stat.center = [math.nan] * 3     # the framing is the scene's (scene_xml)
    spec.stat.extent = math.nan
    body = exact_xml(spec)
    header = (f"<!-- Generated by `pammorph models` (pammorph_mj/model_files.py) from {SOURCES[name]}.\n"
              f"     The complete {name} model: load it with the plugin library registered (import mujoco\n"
              f"     where pammorph_mj is installed, or mujoco.mj_loadPluginLibrary). Do not edit; rerun `make models`. -->\n")
    return header + body


def render(names=tuple(BUILDERS)) -> dict[Path, str]:
    """Every generated file's path and text: the model files, and the attribute tables of
    native/README.md and mjcf/pam_arm/README.md."""
    plugins.register()
    out: dict[Path, str] = {}
    root = resources.data_root("mjcf")
    for name in names:
        spec = BUILDERS[name]()
        model = spec.compile()
        out[root / name / "model.xml"] = model_xml(name, spec)
        out[root / name / "scene.xml"] = scene_xml(name, model)
    for readme in (root.parent / "native" / "README.md", root / "pam_arm" / "README.md"):
        if readme.is_file():
            out[readme] = plugins.render_readme(readme.read_text())
    return out


def write(names=tuple(BUILDERS)) -> list[Path]:
    """Writes the generated files that changed (each atomically); returns their paths."""
    changed = []
    for path, text in render(names).items():
        if path.is_file() and path.read_text() == text:
            continue
        tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
        tmp.write_text(text)
        os.replace(tmp, path)
        changed.append(path)
    return changed


def main(check: bool = False) -> int:
    """``pammorph models [--check]``: writes (or, with ``check``, lists) the out-of-date files."""
    if check:
        stale = [p for p, text in render().items() if not p.is_file() or p.read_text() != text]
        for p in stale:
            print(f"out of date: {p}")
        return 1 if stale else 0
    for p in write():
        print(f"wrote {p}")
    return 0
