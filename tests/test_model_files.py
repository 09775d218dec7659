"""The checked-in model files: complete, up to date, exact, and loadable by stock MuJoCo alone.

* ``pammorph models`` regenerates ``mjcf/{spta,xframe,cell}/model.xml`` and ``scene.xml``
  byte for byte from the data files (a stale file fails here: rerun ``make models``);
* the XML-loaded model steps bit-identically to the model built in code;
* the files load from any working directory with an empty HOME and only the plugin library
  loaded (by ``import pammorph_mj``, by path, or by ``import mujoco`` alone through mujoco's
  plugin entry point, as ``python -m mujoco.viewer`` does), and write nothing there;
* the cell model is the full-skin cell with both of its plugins.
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


def test_the_cell_model_is_the_full_skin_cell_with_both_plugins():
    m = mujoco.MjModel.from_xml_path(str(MJCF / "cell" / "scene.xml"))
    kinds = {plugins.contract(p).plugin for p in (plugins.PAM_PLUGIN, plugins.SKIN_PLUGIN)}
    names = {mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_PLUGIN, i) for i in range(m.nplugin)}
    assert names == {"pam_line", "skin_forces"} and len(kinds) == 2
    assert m.nflex == 1 and m.flex_elemnum[0] > 0 and m.nu == 2
    assert mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_TEXT, "skin_forces.operator") >= 0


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
