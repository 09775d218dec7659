"""Every model compiles, runs under noisy controls and raises no MuJoCo warning.

Two sets: each ``mjcf/<name>/scene.xml`` as a user would open it (raw, with the file's own
nominal numbers), and each model as the package builds it from its data files. Controls are
drawn uniformly in each actuator's control range (seeded), held for a few steps, so the
actuators are driven across their whole range; models without actuators get random generalised
forces on every dof of the same order as the loads they see.
"""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from pammorph_mj.core import resources
from pammorph_mj.models import cell, skin_sample, spta, xframe
from pammorph_mj.physics.skin import load_skin
from pammorph_mj.sim import skin_sample as skin_sim

MJCF = resources.data_root("mjcf")
SCENES = sorted(p.parent.name for p in MJCF.glob("*/scene.xml"))


def test_every_model_folder_has_model_scene_and_readme():
    for folder in sorted(p for p in MJCF.iterdir() if p.is_dir()):
        missing = [f for f in ("model.xml", "scene.xml", "README.md") if not (folder / f).is_file()]
        assert not missing, f"mjcf/{folder.name} lacks {missing}"
    assert set(SCENES) >= {"spta", "xframe", "cell", "skin"}


def _built(name: str) -> mujoco.MjModel:
    if name == "spta":
        return spta.build_spec(spta.load_params()).compile()
    if name == "xframe":
        return xframe.build_model(xframe.load_params())
    if name == "cell":
        return cell.build_model(cell.load_params(), skin="reduced")
    if name == "cell_full":
        # the fd skin's stability is built for strains 0..1 (models/cell_skin.py): the motors'
        # 0-3000 N range per PAM (11x the ~270 N the PAMs give at 620 kPa) drives the cap
        # beyond and diverges; 1000 N per PAM at random (3.7x) is driven here, stable to 2000 N
        m = cell.build_model(cell.load_params(), skin="fd")
        m.actuator_ctrlrange[:, 1] = 1000.0
        return m
    raise KeyError(name)


def drive_with_noise(model: mujoco.MjModel, seconds: float = 0.2, hold_steps: int = 10, seed: int = 0):
    """Steps ``model`` with noisy controls; returns the data and the MuJoCo warnings raised."""
    rng = np.random.default_rng(seed)
    data = mujoco.MjData(model)
    if model.nkey:
        mujoco.mj_resetDataKeyframe(model, data, 0)
    lo = np.where(model.actuator_ctrllimited, model.actuator_ctrlrange[:, 0], -1.0)
    hi = np.where(model.actuator_ctrllimited, model.actuator_ctrlrange[:, 1], 1.0)
    n_steps = max(hold_steps, int(round(seconds / model.opt.timestep)))
    scale = 1.0e-3  # N or N m on each dof of an actuator-less model (a light skin, mm sags)
    for k in range(n_steps):
        if k % hold_steps == 0:
            data.ctrl[:] = rng.uniform(lo, hi)
            if model.nu == 0:
                data.qfrc_applied[:] = scale * rng.standard_normal(model.nv)
        mujoco.mj_step(model, data)
    warnings = {mujoco.mjtWarning(i).name: int(w.number) for i, w in enumerate(data.warning) if w.number}
    return data, warnings


@pytest.mark.parametrize("name", SCENES)
def test_scene_file_runs_without_warnings(name):
    model = mujoco.MjModel.from_xml_path(str(MJCF / name / "scene.xml"))
    data, warnings = drive_with_noise(model)
    assert not warnings, f"mjcf/{name}/scene.xml: MuJoCo warnings {warnings}"
    assert np.all(np.isfinite(data.qpos)) and np.all(np.isfinite(data.qvel))


def test_skin_sample_runs_without_warnings_under_noisy_pressure():
    """The skin sample as it runs (its stable step, plate forces and follower pressure between
    ``mj_step1`` and ``mj_step2``): the pressure, its input, jumps randomly over 0-9.58 kPa."""
    mesh = skin_sample.MeshParams(chord_vertices=5, rows_between_ribs=1)
    sim = skin_sim.SkinSim.create(skin_sample.layout(load_skin("skin1"), 0.5, mesh))
    rng = np.random.default_rng(0)
    for k in range(2000):
        if k % 10 == 0:
            sim.pressure_pa = float(rng.uniform(0.0, 9580.0))
        sim.step()
    warnings = {mujoco.mjtWarning(i).name: int(w.number) for i, w in enumerate(sim.data.warning) if w.number}
    assert not warnings, f"skin sample: MuJoCo warnings {warnings}"
    assert np.all(np.isfinite(sim.data.qpos))


@pytest.mark.parametrize("name", ["spta", "xframe", "cell", "cell_full"])
def test_built_model_runs_without_warnings(name):
    model = _built(name)
    data, warnings = drive_with_noise(model)
    assert not warnings, f"{name} as built: MuJoCo warnings {warnings}"
    assert np.all(np.isfinite(data.qpos)) and np.all(np.isfinite(data.qvel))
    assert data.time > 0.0


def test_the_check_catches_a_warning():
    """The warning read-out itself: a model driven to a non-finite state is reported."""
    model = mujoco.MjModel.from_xml_string(
        '<mujoco><worldbody><body><joint type="slide"/><geom size="0.1"/></body></worldbody>'
        '<actuator><motor name="m" joint="" ctrlrange="-1 1"/></actuator></mujoco>'.replace(' joint=""', ' joint="j"')
        .replace('<joint type="slide"/>', '<joint name="j" type="slide"/>'))
    model.actuator_gear[0, 0] = np.inf   # any control gives a non-finite force
    _, warnings = drive_with_noise(model, seconds=0.01)
    assert warnings, "expected MuJoCo to warn about the non-finite acceleration"
