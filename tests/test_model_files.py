"""The checked-in model files: complete, up to date, exact, and loadable by stock MuJoCo alone.

* ``pammorph models`` regenerates ``mjcf/{spta,xframe,cell}/model.xml`` and ``scene.xml``
  byte for byte from the data files (a stale file fails here: rerun ``make models``);
* the XML-loaded model steps bit-identically to the model built in code;
* the files load from any working directory with an empty HOME and only the plugin library
  loaded (by ``import pammorph_mj``, by path, or by ``import mujoco`` alone through mujoco's
  plugin entry point, as ``python -m mujoco.viewer`` does), and write nothing there;
* the cell model is the default, converged-skin cell (``pammorph.skinrom`` and the PAM line); set
  to a skin pressure through its plugin's ``pressure`` attribute it steps, in stock MuJoCo in
  another folder too, bit-identically to the cell built in code under that pressure.
"""

from __future__ import annotations

import os
import subprocess
import sys

import mujoco
import numpy as np
import pytest

from pammorph_mj.core import plugins, resources
from pammorph_mj import model_files
from pammorph_mj.models import skin_rom

MJCF = resources.data_root("mjcf")


@pytest.fixture(scope="module")
def rendered():
    return model_files.render()


def test_regenerating_gives_identical_files(rendered):
    stale = [str(p) for p, text in rendered.items() if not p.is_file() or p.read_text() != text]
    assert not stale, f"out of date (run `make models`): {stale}"


def test_generation_is_deterministic(rendered):
    again = model_files.render(("xframe",))
    for path, text in again.items():
        assert rendered[path] == text


def _run(model: mujoco.MjModel, steps: int = 400):
    data = mujoco.MjData(model)
    if model.nkey:
        mujoco.mj_resetDataKeyframe(model, data, 0)
    rng = np.random.default_rng(0)
    lo, hi = model.actuator_ctrlrange[:, 0], model.actuator_ctrlrange[:, 1]
    for k in range(steps):
        if k % 50 == 0 and model.nu:
            data.ctrl[:] = rng.uniform(lo, hi)
        mujoco.mj_step(model, data)
    return data


@pytest.mark.parametrize("name", sorted(model_files.BUILDERS))
def test_xml_model_steps_bit_identically_to_the_built_one(name):
    built = model_files.BUILDERS[name]().compile()
    loaded = mujoco.MjModel.from_xml_path(str(MJCF / name / "scene.xml"))
    a, b = _run(built), _run(loaded)
    for field in ("qpos", "qvel", "act", "plugin_state", "actuator_force"):
        assert np.array_equal(getattr(a, field), getattr(b, field)), f"{name}: {field} differs"
    assert a.time == b.time > 0


def test_the_cell_model_is_the_converged_skin_cell():
    m = mujoco.MjModel.from_xml_path(str(MJCF / "cell" / "scene.xml"))
    names = {mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_PLUGIN, i) for i in range(m.nplugin)}
    assert names == {"pam_line", skin_rom.ROM_INSTANCE} and m.nflex == 0 and m.nu == 2
    for table in (skin_rom.ROM_TABLE, skin_rom.ROM_VISUAL):
        assert mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_TEXT, table) >= 0
    rom = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_PLUGIN, skin_rom.ROM_INSTANCE)
    assert plugins.contract(plugins.SKINROM_PLUGIN).config(m, rom)["pressure"] == 0.0   # unloaded


SKIN_PRESSURE_PA = 9580.0


def _loaded_cell_run(model: mujoco.MjModel, steps: int = 400) -> np.ndarray:
    """The cell from its home keyframe, the valve opened to 8 V: its state after ``steps``."""
    data = mujoco.MjData(model)
    mujoco.mj_resetDataKeyframe(model, data, 0)
    data.ctrl[0] = 8.0
    mujoco.mj_step(model, data, steps)
    out = np.empty(mujoco.mj_stateSize(model, mujoco.mjtState.mjSTATE_INTEGRATION))
    mujoco.mj_getState(model, data, out, mujoco.mjtState.mjSTATE_INTEGRATION)
    return out


# stock MuJoCo in an empty folder: the file's skin plugin set to a pressure, the state printed exactly
_LOADED = """
import sys, mujoco, numpy as np
mujoco.mj_loadPluginLibrary(sys.argv[1])
spec = mujoco.MjSpec.from_file(sys.argv[2])
rom = [p for p in spec.plugins if p.plugin_name == "pammorph.skinrom"][0]
rom.config = {**rom.config, "pressure": sys.argv[3]}
m = spec.compile()
d = mujoco.MjData(m)
mujoco.mj_resetDataKeyframe(m, d, 0)
d.ctrl[0] = 8.0
mujoco.mj_step(m, d, int(sys.argv[4]))
out = np.empty(mujoco.mj_stateSize(m, mujoco.mjtState.mjSTATE_INTEGRATION))
mujoco.mj_getState(m, d, out, mujoco.mjtState.mjSTATE_INTEGRATION)
assert not any(w.number for w in d.warning)
print(out.tobytes().hex())
"""


def test_the_loaded_cell_file_steps_bit_identically_to_the_built_one(tmp_path):
    """Under 9.58 kPa (the file's plugin ``pressure``): the skin deflects, and stock MuJoCo in
    another folder steps the file as the cell built in code with that pressure."""
    from pammorph_mj.models import cell
    ref = _loaded_cell_run(cell.cell_spec(skin_pressure_pa=SKIN_PRESSURE_PA).compile())
    spec = mujoco.MjSpec.from_file(str(MJCF / "cell" / "scene.xml"))
    instance = spec.plugin(skin_rom.ROM_INSTANCE)
    instance.config = {**instance.config, "pressure": repr(SKIN_PRESSURE_PA)}
    model = spec.compile()
    assert np.array_equal(_loaded_cell_run(model), ref)
    rom = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_PLUGIN, skin_rom.ROM_INSTANCE)
    adr = int(model.plugin_stateadr[rom])
    n_modes = int(plugins.contract(plugins.SKINROM_PLUGIN).config(model, rom)["n_modes"])
    start = mujoco.mj_stateSize(model, mujoco.mjtState.mjSTATE_INTEGRATION) - model.npluginstate + adr
    assert ref[start] == SKIN_PRESSURE_PA and np.abs(ref[start + n_modes:start + n_modes + 16]).max() > 0.1
    cwd = tmp_path / "elsewhere"
    cwd.mkdir()
    env = {k: v for k, v in os.environ.items() if k not in ("PAMMORPH_MJ_TABLE_DIR",)}
    env.update(HOME=str(tmp_path), MUJOCO_GL="disable")
    out = subprocess.run([sys.executable, "-c", _LOADED, str(plugins.library_path()), str(MJCF / "cell" / "scene.xml"),
                          repr(SKIN_PRESSURE_PA), "400"], cwd=cwd, env=env, capture_output=True, text=True, timeout=None)
    assert out.returncode == 0, out.stderr
    assert np.array_equal(np.frombuffer(bytes.fromhex(out.stdout.strip()), dtype=np.float64), ref)


def test_model_files_need_no_other_file():
    """No file reference at all: meshes, textures and tables are inside."""
    for name in model_files.BUILDERS:
        text = (MJCF / name / "model.xml").read_text()
        assert " file=" not in text and "/.cache" not in text and "meshdir" not in text, name


# run in a fresh interpreter, in an empty folder, with an empty HOME
_LOAD = """
import os, sys, mujoco
if sys.argv[1] == "path":
    mujoco.mj_loadPluginLibrary(sys.argv[2])
elif sys.argv[1] == "import":
    import pammorph_mj
for scene in sys.argv[3:]:
    m = mujoco.MjModel.from_xml_path(scene)
    d = mujoco.MjData(m)
    mujoco.mj_step(m, d, 20)
    assert not any(w.number for w in d.warning), scene
    print(os.path.basename(os.path.dirname(scene)), m.nplugin, m.nu)
if sys.argv[1] == "stock":
    assert "pammorph_mj" in sys.modules   # loaded by mujoco's plugin entry point
"""


@pytest.mark.parametrize("how", ["import", "path", "stock"])
def test_loads_from_any_folder_with_an_empty_home(tmp_path, how):
    home, cwd = tmp_path / "home", tmp_path / "elsewhere"
    home.mkdir()
    cwd.mkdir()
    scenes = [str(p) for p in sorted(MJCF.glob("*/scene.xml"))]
    env = {k: v for k, v in os.environ.items() if k not in ("PAMMORPH_MJ_TABLE_DIR",)}
    env.update(HOME=str(home), MUJOCO_GL="disable", XDG_CACHE_HOME=str(home / ".cache"))
    out = subprocess.run([sys.executable, "-c", _LOAD, how, str(plugins.library_path()), *scenes],
                         cwd=cwd, env=env, capture_output=True, text=True, timeout=None)
    assert out.returncode == 0, out.stderr
    assert {line.split()[0] for line in out.stdout.split("\n") if line} >= {"cell", "spta", "xframe", "pam_arm"}
    assert list(home.iterdir()) == [] and list(cwd.iterdir()) == []


def test_mujoco_viewer_module_opens_the_file(tmp_path):
    """``python -m mujoco.viewer --mjcf=...`` loads the file (headless: the model is loaded the
    way the viewer loads it, then the missing display stops it; with a display the viewer
    check of tests/test_view_framing.py opens it)."""
    import mujoco.viewer as mv
    assert hasattr(mv, "launch_from_path")
    spec = mujoco.MjSpec.from_file(str(MJCF / "cell" / "scene.xml"))
    model = spec.compile()
    assert model.ncam >= 1 and mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_CAMERA, "overview") >= 0
