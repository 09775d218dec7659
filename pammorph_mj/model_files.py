"""The model files ``mjcf/<apparatus>/model.xml`` and ``scene.xml``, generated from the data files.

``pammorph models`` (``make models``) builds each apparatus as the package runs it (the SPTA and
the cell with their ``pammorph.pam`` line, the cell with the full skin on ``pammorph.skin``, the
x-frame on its test machine, the skin sample at 50 % strain on ``pammorph.skin``) and writes:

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
from pammorph_mj.models import pam_actuator, skin_sample, xframe
from pammorph_mj.physics.skin import load_skin
from pammorph_mj.sim.skin_sample import SkinSim

# the viewer's default free camera looks from this azimuth/elevation (deg); the overview camera too
VIEW_AZIMUTH_DEG = {"spta": 120.0, "xframe": -90.0, "cell": -90.0, "skin": -60.0}
VIEW_ELEVATION_DEG = {"spta": -20.0, "xframe": -60.0, "cell": -60.0, "skin": -45.0}
FOVY_DEG = 45.0           # MuJoCo's default camera field of view
FILL = 0.8                # the framed geometry spans this fraction of the view's height


def _spta() -> mujoco.MjSpec:
    return pam_actuator.spta_spec()


def _xframe() -> mujoco.MjSpec:
    return xframe.build_spec(xframe.load_params())


def _cell() -> mujoco.MjSpec:
    return pam_actuator.cell_spec()


def _skin() -> mujoco.MjSpec:
    """The skin sample (skin #1) at 50 % strain on ``pammorph.skin``, with its stable step."""
    lay = skin_sample.layout(load_skin("skin1"), 0.5, skin_sample.MeshParams())
    return SkinSim.create(lay).spec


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

def geometry_box(model: mujoco.MjModel) -> tuple[np.ndarray, np.ndarray]:
    """(low, high) corners of the visible geometry in the ``home`` keyframe (or qpos0): geoms
    by their bounding spheres (planes left out) and flex vertices."""
    data = mujoco.MjData(model)
    if model.nkey:
        mujoco.mj_resetDataKeyframe(model, data, 0)
    mujoco.mj_forward(model, data)
    solid = model.geom_type != mujoco.mjtGeom.mjGEOM_PLANE
    r = model.geom_rbound[solid][:, None]
    pts_lo = [data.geom_xpos[solid] - r]
    pts_hi = [data.geom_xpos[solid] + r]
    if model.nflexvert:
        pts_lo.append(data.flexvert_xpos)
        pts_hi.append(data.flexvert_xpos)
    return np.min(np.vstack(pts_lo), axis=0), np.max(np.vstack(pts_hi), axis=0)


def framing(model: mujoco.MjModel, azimuth_deg: float, elevation_deg: float) -> dict:
    """``<statistic>`` centre and extent and the overview camera's pose that frame the model.

    MuJoCo's free camera looks at ``center`` from 1.5 ``extent`` away (mjv_defaultFreeCamera):
    extent is set so that the geometry's bounding sphere spans :data:`FILL` of the view.
    """
    lo, hi = geometry_box(model)
    center = 0.5 * (lo + hi)
    radius = 0.5 * float(np.linalg.norm(hi - lo))
    distance = radius / (FILL * math.tan(math.radians(FOVY_DEG) / 2.0))
    extent = distance / 1.5
    az, el = math.radians(azimuth_deg), math.radians(elevation_deg)
    forward = np.array([math.cos(el) * math.cos(az), math.cos(el) * math.sin(az), math.sin(el)])
    right = np.cross(forward, [0.0, 0.0, 1.0])
    right /= np.linalg.norm(right)
    up = np.cross(right, forward)
    return {"center": center, "extent": extent, "pos": center - distance * forward,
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
              f"     The complete {name} model: load it with the plugin library registered\n"
              f"     (import pammorph_mj, or mujoco.mj_loadPluginLibrary). Do not edit; rerun `make models`. -->\n")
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
