"""``pammorph view MODEL``: MuJoCo's interactive viewer on one of the package's model files.

The model is ``mjcf/MODEL/scene.xml``, the checked-in complete model (``pammorph models``
generates it from the data files; ``pam_arm`` is written by hand), with the plugins registered:
the control sliders of the SPTA, the cell and the PAM arm are the valve voltages, and the PAMs
fill and pull as you drag them; the skin sample is shown at 50 % strain. The viewer opens framed
on the model (the scene's ``<statistic>``; its camera ``overview`` is one ``]`` away), in the
``home`` keyframe.

The cell is the experiments' default cell: the converged finite-element skin, solved to its
quasi-static equilibrium by the ``pammorph.skinrom`` plugin every step and drawn by the plugin
(the FE node grid and the ribs, deflections x ``[fe_rom] visual_exaggeration``), under the
skin pressure of ``--skin-pressure-kpa`` and of the ``skin_pressure_kpa`` slider (a control with
no force of its own: the viewer loop writes it into the plugin's uniform pressure mode before
each step). The ``home`` keyframe starts at that pressure (the plugin's ``pressure`` at reset);
its Ritz coordinates are 0 until the first step solves them, as after any reset of the cell.
``skin="fd"`` (``--skin fd``) shows the finite-difference flex skin instead (built from the data
files, projected to its static equilibrium by the ``pammorph.skin`` plugin after every step).

Needs a display. Headless (no ``DISPLAY``/``WAYLAND_DISPLAY`` on Linux) it prints one line and
returns 2 without importing the viewer.
"""

from __future__ import annotations

import os
import sys
from pathlib import Path
from typing import Callable

import mujoco

from pammorph_mj import model_files
from pammorph_mj.core import plugins, resources
from pammorph_mj.core.errors import ParameterError
from pammorph_mj.core.validation import check_range
from pammorph_mj.models import cell, skin_operator, skin_rom

MODELS = ("spta", "xframe", "cell", "skin", "pam_arm")
#: the cell's skins the viewer shows: the converged FE skin of the model file (the default), the
#: finite-difference flex skin built from the data files
SKINS = ("fe", "fd")
#: the cell's skin-pressure slider (kPa) and its range (the thesis's loads are 0-9.58 kPa)
PRESSURE_CONTROL = "skin_pressure_kpa"
PRESSURE_RANGE_KPA = (0.0, 20.0)


def scene_path(name: str) -> Path:
    """``mjcf/<name>/scene.xml`` of one of :data:`MODELS`."""
    if name not in MODELS:
        raise ParameterError(f"unknown model {name!r}; allowed: {', '.join(MODELS)}")
    return resources.data_path("mjcf", name, "scene.xml")


def load(name: str, skin_pressure_kpa: float = 0.0, skin: str = "fe") -> tuple[mujoco.MjModel, mujoco.MjData, str]:
    """(model, data in its ``home`` keyframe, path): the viewer's loader for ``name``. The cell
    gets the skin-pressure slider, and its home keyframe is the skin (``skin``, one of
    :data:`SKINS`) under ``skin_pressure_kpa``."""
    plugins.register()
    path = scene_path(name)
    if name != "cell" and skin != "fe":
        raise ParameterError(f"skin={skin!r}: only the cell has a choice of skin")
    model = _cell(path, skin_pressure_kpa, skin) if name == "cell" else mujoco.MjModel.from_xml_path(str(path))
    data = mujoco.MjData(model)
    if model.nkey:
        mujoco.mj_resetDataKeyframe(model, data, 0)
    mujoco.mj_forward(model, data)
    return model, data, str(path)


def build(name: str, skin_pressure_kpa: float = 0.0, skin: str = "fe") -> mujoco.MjModel:
    """The model ``name`` (one of :data:`MODELS`) as the viewer shows it."""
    return load(name, skin_pressure_kpa, skin)[0]


def _add_slider(spec: mujoco.MjSpec, skin_pressure_kpa: float) -> None:
    """The skin-pressure slider (no gain, no bias: no force), its home value ``skin_pressure_kpa``."""
    key = spec.key("home")
    qpos, ctrl = list(key.qpos), list(key.ctrl)
    spec.add_actuator(name=PRESSURE_CONTROL, target=cell.PREFIX + "cap_slide", trntype=mujoco.mjtTrn.mjTRN_JOINT,
                      gainprm=[0.0] * 10, biasprm=[0.0] * 10, ctrlrange=list(PRESSURE_RANGE_KPA),
                      ctrllimited=mujoco.mjtLimited.mjLIMITED_TRUE)
    key.qpos, key.ctrl = qpos, ctrl + [float(skin_pressure_kpa)]


def _cell(path: Path, skin_pressure_kpa: float, skin: str) -> mujoco.MjModel:
    check_range("skin_pressure_kpa", skin_pressure_kpa, *PRESSURE_RANGE_KPA)
    if skin not in SKINS:
        raise ParameterError(f"skin={skin!r}: the viewer shows the cell with skin {' or '.join(SKINS)}")
    if skin == "fd":
        return _fd_cell(skin_pressure_kpa)
    spec = mujoco.MjSpec.from_file(str(path))
    instance = spec.plugin(skin_rom.ROM_INSTANCE)
    if instance is None:
        raise ParameterError(f"{path}: no {plugins.SKINROM_PLUGIN} instance {skin_rom.ROM_INSTANCE!r} "
                             "(rerun `pammorph models`)")
    # the plugin's pressure at every reset
    instance.config = {**instance.config, "pressure": repr(float(skin_pressure_kpa) * 1e3)}
    _add_slider(spec, skin_pressure_kpa)
    return spec.compile()


def _fd_cell(skin_pressure_kpa: float) -> mujoco.MjModel:
    """The finite-difference skin's cell, framed as the scene frames the model file, its home
    keyframe at the static skin under ``skin_pressure_kpa``."""
    spec = cell.cell_spec(skin="fd", skin_pressure_pa=float(skin_pressure_kpa) * 1e3)
    _add_slider(spec, skin_pressure_kpa)
    model = spec.compile()
    skin = skin_operator.SkinForces(model)
    if skin.quasi_static:       # the home keyframe at the static skin under this pressure
        home = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_KEY, "home")
        data = mujoco.MjData(model)
        mujoco.mj_resetDataKeyframe(model, data, home)
        skin.set_pressure(data, skin_pressure_kpa * 1e3)
        mujoco.mj_forward(model, data)
        message = skin.project(model, data)
        if message:
            raise ParameterError(f"skin_pressure_kpa={skin_pressure_kpa:g}: {message}")
        model.key_qpos[home] = data.qpos
    az, el = model_files.VIEW_AZIMUTH_DEG["cell"], model_files.VIEW_ELEVATION_DEG["cell"]
    f = model_files.framing(model, az, el)
    model.stat.center[:], model.stat.extent = f["center"], f["extent"]
    model.vis.global_.azimuth, model.vis.global_.elevation = az, el
    return model


def pressure_input(model: mujoco.MjModel) -> Callable[[mujoco.MjData, float], None]:
    """``write(data, pressure_pa)``: the cell's uniform skin pressure into its skin plugin's
    input (``pammorph.skinrom``: :func:`pammorph_mj.models.skin_rom.put_uniform_pressure`;
    ``pammorph.skin``: every triangle)."""
    rom = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_PLUGIN, skin_rom.ROM_INSTANCE)
    if rom < 0:
        return skin_operator.SkinForces(model).set_pressure
    n_modes = int(plugins.contract(plugins.SKINROM_PLUGIN).config(model, rom)["n_modes"])
    adr = int(model.plugin_stateadr[rom])

    return lambda data, pressure_pa: skin_rom.put_uniform_pressure(data.plugin_state, adr, n_modes, pressure_pa)


class CellStepper:
    """One step of the viewer's cell: the slider's pressure into the skin plugin (when the slider
    moved or the state went back in time, e.g. the viewer's reset), then ``mj_step``."""

    def __init__(self, model: mujoco.MjModel):
        self.model = model
        self.write = pressure_input(model)
        self.slider = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_ACTUATOR, PRESSURE_CONTROL)
        self._last: tuple[float, float] | None = None     # (kPa written, time then)

    def step(self, data: mujoco.MjData) -> None:
        kpa = float(data.ctrl[self.slider])
        if self._last is None or kpa != self._last[0] or data.time < self._last[1]:
            self.write(data, kpa * 1e3)
        mujoco.mj_step(self.model, data)
        self._last = (kpa, float(data.time))


#: the viewer loop's frame: physics steps to the wall clock, then one redraw (60 Hz)
FRAME_S = 1.0 / 60.0


def _run_cell(model: mujoco.MjModel, ui: bool = True) -> None:
    """The passive viewer stepping the cell in real time, the slider's pressure into the skin,
    framed by the scene's ``<statistic>``: each frame steps the cell up to the wall clock (for at
    most one frame's time: slower than real time it runs as fast as it can without catching up
    later), then redraws once. A reset from the viewer restarts the clock."""
    import time
    import mujoco.viewer
    stepper = CellStepper(model)
    data = mujoco.MjData(model)
    mujoco.mj_resetDataKeyframe(model, data, mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_KEY, "home"))
    mujoco.mj_forward(model, data)
    with mujoco.viewer.launch_passive(model, data, show_left_ui=ui, show_right_ui=ui) as v:
        with v.lock():
            mujoco.mjv_defaultFreeCamera(model, v.cam)
        wall0, sim0 = time.perf_counter(), float(data.time)
        while v.is_running():
            t0 = time.perf_counter()
            with v.lock():
                if data.time < sim0:                       # reset from the viewer
                    wall0, sim0 = t0, float(data.time)
                target = sim0 + (t0 - wall0)
                while data.time < target and time.perf_counter() - t0 < FRAME_S:
                    stepper.step(data)
                if data.time < target:                     # behind the clock: do not catch up later
                    wall0, sim0 = time.perf_counter(), float(data.time)
            v.sync()
            time.sleep(max(0.0, FRAME_S - (time.perf_counter() - t0)))


def has_display() -> bool:
    if sys.platform.startswith("linux"):
        return bool(os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY"))
    return True


def view(name: str, skin_pressure_kpa: float = 0.0, ui: bool = True, skin: str = "fe") -> int:
    """Opens the interactive viewer (blocking) and returns 0; headless: one line, returns 2.
    ``ui=False`` hides the viewer's side panels (the 3-D view is then the whole window);
    ``skin`` is the cell's (one of :data:`SKINS`)."""
    model = build(name, skin_pressure_kpa, skin)  # bad names and model errors are reported before any display check
    if not has_display():
        print(f"pammorph: view needs a display (DISPLAY is not set); model {name!r} compiled "
              f"({model.nq} qpos, {model.nu} controls)", file=sys.stderr)
        return 2
    why = _display_unusable()
    if why:
        print(f"pammorph: view cannot open a window on {_display_name()} ({why}); model {name!r} compiled "
              f"({model.nq} qpos, {model.nu} controls)", file=sys.stderr)
        return 2
    if name == "cell":
        _run_cell(model, ui)
        return 0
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
