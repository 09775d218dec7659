"""``pammorph view MODEL``: MuJoCo's interactive viewer on one of the package's model files.

The model is ``mjcf/MODEL/scene.xml``, the checked-in complete model (``pammorph models``
generates it from the data files; ``pam_arm`` is written by hand), with the plugins registered:
the control sliders of the SPTA, the cell and the PAM arm are the valve voltages, and the PAMs
fill and pull as you drag them; the skin sample is shown at 50 % strain. The viewer opens framed
on the model (the scene's ``<statistic>``; its camera ``overview`` is one ``]`` away), in the
``home`` keyframe.

Needs a display. Headless (no ``DISPLAY``/``WAYLAND_DISPLAY`` on Linux) it prints one line and
returns 2 without importing the viewer.
"""

from __future__ import annotations

import os
import sys
from pathlib import Path

import mujoco

from pammorph_mj.core import plugins, resources
from pammorph_mj.core.errors import ParameterError

MODELS = ("spta", "xframe", "cell", "skin", "pam_arm")


def scene_path(name: str) -> Path:
    """``mjcf/<name>/scene.xml`` of one of :data:`MODELS`."""
    if name not in MODELS:
        raise ParameterError(f"unknown model {name!r}; allowed: {', '.join(MODELS)}")
    return resources.data_path("mjcf", name, "scene.xml")


def load(name: str) -> tuple[mujoco.MjModel, mujoco.MjData, str]:
    """(model, data in its ``home`` keyframe, path): the viewer's loader for ``name``."""
    plugins.register()
    path = scene_path(name)
    model = mujoco.MjModel.from_xml_path(str(path))
    data = mujoco.MjData(model)
    if model.nkey:
        mujoco.mj_resetDataKeyframe(model, data, 0)
    mujoco.mj_forward(model, data)
    return model, data, str(path)


def build(name: str) -> mujoco.MjModel:
    """The model ``name`` (one of :data:`MODELS`) as the viewer shows it."""
    return load(name)[0]


def has_display() -> bool:
    if sys.platform.startswith("linux"):
        return bool(os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY"))
    return True


def view(name: str, ui: bool = True) -> int:
    """Opens the interactive viewer (blocking) and returns 0; headless: one line, returns 2.
    ``ui=False`` hides the viewer's side panels (the 3-D view is then the whole window)."""
    model = build(name)  # bad names and model errors are reported before any display check
    if not has_display():
        print(f"pammorph: view needs a display (DISPLAY is not set); model {name!r} compiled "
              f"({model.nq} qpos, {model.nu} controls)", file=sys.stderr)
        return 2
    why = _display_unusable()
    if why:
        print(f"pammorph: view cannot open a window on {_display_name()} ({why}); model {name!r} compiled "
              f"({model.nq} qpos, {model.nu} controls)", file=sys.stderr)
        return 2
    import mujoco.viewer
    # a loader that names the file: the viewer then frames the model by its <statistic>
    # (given a bare MjModel it keeps its default camera, 2 m from the origin)
    mujoco.viewer.launch(loader=lambda: load(name), show_left_ui=ui, show_right_ui=ui)
    return 0


def _display_name() -> str:
    return os.environ.get("WAYLAND_DISPLAY") or f"DISPLAY={os.environ.get('DISPLAY', '')}"


def _display_unusable() -> str | None:
    """Why GLFW cannot open the display (its first error, e.g. no X server answers), or None."""
    import warnings
    try:
        import glfw
    except Exception as exc:  # noqa: BLE001 - no GLFW library: say so in the one line
        return f"GLFW unavailable: {type(exc).__name__}"
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        ok = glfw.init()
    if ok:
        return None
    return " ".join(str(caught[0].message).split()) if caught else "GLFW could not initialise"
