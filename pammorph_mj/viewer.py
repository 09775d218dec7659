"""``pammorph view MODEL``: MuJoCo's interactive viewer on one of the package's models.

The model is built as the experiments build it (parameters from the data files), with the
``pammorph.pam`` plugin registered, so the control sliders of the viewer are the valve
voltages and the PAMs fill and pull as you drag them; the skin sample is shown at a strain.

Needs a display. Headless (no ``DISPLAY``/``WAYLAND_DISPLAY`` on Linux) it prints one line and
returns 2 without importing the viewer.
"""

from __future__ import annotations

import os
import sys

import mujoco

from pammorph_mj.core.errors import ParameterError

MODELS = ("spta", "xframe", "cell", "skin")


def build(name: str) -> mujoco.MjModel:
    """The model ``name`` (one of :data:`MODELS`) as the package runs it: the SPTA and the cell
    with their ``pammorph.pam`` line (ctrl = valve voltage), the x-frame on its test machine, the
    skin sample on the ``pammorph.skin`` plugin at 50 % strain."""
    from pammorph_mj.models import pam_actuator
    if name == "spta":
        return pam_actuator.spta_spec().compile()
    if name == "xframe":
        from pammorph_mj.models import xframe
        return xframe.build_model(xframe.load_params())
    if name == "cell":
        return pam_actuator.cell_spec().compile()
    if name == "skin":
        from pammorph_mj.models import skin_sample
        from pammorph_mj.physics.skin import load_skin
        from pammorph_mj.sim.skin_sample import SkinSim
        lay = skin_sample.layout(load_skin("skin1"), 0.5, skin_sample.MeshParams())
        return SkinSim.create(lay).model
    raise ParameterError(f"unknown model {name!r}; allowed: {', '.join(MODELS)}")


def has_display() -> bool:
    if sys.platform.startswith("linux"):
        return bool(os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY"))
    return True


def view(name: str) -> int:
    """Opens the interactive viewer (blocking) and returns 0; headless: one line, returns 2."""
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
    mujoco.viewer.launch(model)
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
