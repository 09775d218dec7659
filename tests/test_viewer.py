"""``pammorph view cell`` without a display: the cell it shows is the experiments' default cell.

* the model is the checked-in file's converged-skin cell (``pammorph.skinrom``) with the
  skin-pressure slider; ``--skin-pressure-kpa`` is the plugin's pressure at every reset;
* the viewer's step (:class:`pammorph_mj.viewer.CellStepper`: the slider into the plugin's
  input, then ``mj_step``) evolves the cell bit for bit as ``CellSimulation(skin="fe")`` under
  the same pressure and valve signal, and so gives its rib deflection;
* the plugin's drawing, as the viewer's ``mjv_updateScene`` collects it, is the deflected FMC
  grid (x ``[fe_rom] visual_exaggeration``) and the ribs.
"""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from pammorph_mj import cli, viewer
from pammorph_mj.core import plugins
from pammorph_mj.core.errors import ParameterError
from pammorph_mj.models import skin_rom
from pammorph_mj.sim import cell as cell_sim

KPA = 9.58


@pytest.fixture(scope="module")
def sim():
    return cell_sim.CellSimulation(skin="fe", skin_pressure_pa=KPA * 1e3)


def _home(model):
    data = mujoco.MjData(model)
    mujoco.mj_resetDataKeyframe(model, data, mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_KEY, "home"))
    mujoco.mj_forward(model, data)
    return data


def test_the_viewer_cell_is_the_model_files_converged_skin_cell():
    m = viewer.build("cell", KPA)
    names = {mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_PLUGIN, i) for i in range(m.nplugin)}
    assert names == {"pam_line", skin_rom.ROM_INSTANCE} and m.nflex == 0
    rom = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_PLUGIN, skin_rom.ROM_INSTANCE)
    assert plugins.contract(plugins.SKINROM_PLUGIN).config(m, rom)["pressure"] == KPA * 1e3
    act = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_ACTUATOR, viewer.PRESSURE_CONTROL)
    assert m.actuator_ctrlrange[act].tolist() == list(viewer.PRESSURE_RANGE_KPA)
    assert not m.actuator_gainprm[act].any() and not m.actuator_biasprm[act].any()   # no force of its own
    d = _home(m)
    assert d.ctrl[act] == KPA
    with pytest.raises(ParameterError, match="skin_pressure_kpa"):
        viewer.build("cell", 50.0)
    with pytest.raises(ParameterError, match="skin='shell'"):
        viewer.build("cell", skin="shell")
    with pytest.raises(ParameterError, match="only the cell"):
        viewer.build("spta", skin="fd")


def test_the_viewer_steps_the_cell_as_the_experiments_do(sim):
    """Home, 200 steps filling, the slider to 4 kPa, 200 steps, the viewer's reset: plugin state
    and positions bit-identical to CellSimulation(skin="fe") driven alike."""
    m = viewer.build("cell", KPA)
    d, s = _home(m), sim.data
    sim.reset()
    slider = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_ACTUATOR, viewer.PRESSURE_CONTROL)
    sr = sim.skin_rom
    stepper = viewer.CellStepper(m)
    assert np.array_equal(d.qpos, s.qpos) and np.array_equal(d.plugin_state, s.plugin_state)
    assert sr.pressure(d).tolist() == [KPA * 1e3, 0.0, 0.0]

    def run(n):
        for _ in range(n):
            stepper.step(d)
            mujoco.mj_step(sim.model, s)
        for field in ("qpos", "qvel", "act", "plugin_state"):
            assert np.array_equal(getattr(d, field), getattr(s, field)), field

    d.ctrl[0] = s.ctrl[0] = 8.0          # valve open: the PAMs fill, the cell extends
    run(200)
    loaded = sim.skin_deflections()      # the experiments' channels, and read off the viewer's state:
    rib, fmc = (float(sim.channels[k](d)) for k in ("rib_deflection_m", "fmc_rel_deflection_m"))
    assert (rib, fmc) == (loaded["rib_deflection_m"], loaded["fmc_rel_deflection_m"])
    np.testing.assert_allclose(skin_rom.measures(sr.rom, sr.a(d)), (rib, fmc), rtol=1e-12)
    assert rib > 1e-5 and fmc > 1e-4     # loaded: the ribs and the FMC between them sag
    d.ctrl[slider] = 4.0                 # the slider moved
    sim.set_skin_pressure(4000.0)
    run(200)
    assert sr.pressure(d).tolist() == [4000.0, 0.0, 0.0]
    assert 0 < sim.skin_deflections()["fmc_rel_deflection_m"] < fmc
    mujoco.mj_resetData(m, d)            # the viewer's reset: the slider back to 0, time to 0
    stepper.step(d)
    assert sr.pressure(d).tolist() == [0.0, 0.0, 0.0] and skin_rom.measures(sr.rom, sr.a(d)) == (0.0, 0.0)
    assert all(w.number == 0 for w in d.warning)


def _fmc_lines(model, data) -> np.ndarray:
    """The plugin's FMC grid lines in the scene the viewer draws: ``[n, 3]`` line midpoints."""
    opt, cam, pert = mujoco.MjvOption(), mujoco.MjvCamera(), mujoco.MjvPerturb()
    scn = mujoco.MjvScene(model, maxgeom=10000)
    mujoco.mjv_updateScene(model, data, opt, pert, cam, mujoco.mjtCatBit.mjCAT_ALL, scn)
    geoms = [scn.geoms[i] for i in range(scn.ngeom)]
    return np.array([g.pos for g in geoms if g.type == mujoco.mjtGeom.mjGEOM_LINE])


def test_the_plugin_draws_the_deflected_skin(sim):
    """The grid lines' heights move by the FMC's deflection x the drawing's exaggeration."""
    m = viewer.build("cell", KPA)
    flat = _fmc_lines(m, _home(m))       # Ritz coordinates 0 until the first step
    d = _home(m)
    stepper = viewer.CellStepper(m)
    for _ in range(5):
        stepper.step(d)
    mujoco.mj_forward(m, d)
    drawn = _fmc_lines(m, d)
    rom = sim.skin_rom.rom
    nx, ny = len(rom.xs), len(skin_rom.visual_rows(rom, skin_rom.load_rom_params().visual_stride)[0])
    assert len(flat) == len(drawn) == ny * (nx - 1) + (ny - 1) * nx
    assert np.ptp(flat[:, 2]) < 1e-12     # flat: one height
    _, _, w = skin_rom.field(rom, sim.skin_rom.a(d), 0.0)
    sag = float(flat[0, 2] - drawn[:, 2].min())
    scale = skin_rom.load_rom_params().visual_exaggeration
    # a line's midpoint is the mean of two nodes: its sag at most the deepest node's (to the
    # scene's float32), and the chordwise lines on the mid-cell rows reach most of it
    assert 0.9 * scale * w.max() < sag <= scale * w.max() + 1e-7


def test_headless_view_reports_the_compiled_cell(capsys, monkeypatch):
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    assert viewer.view("cell", KPA, ui=False) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "needs a display" in err and "3 controls" in err
    assert cli.main(["view", "cell", "--skin", "fd", "--skin-pressure-kpa", "9.58"]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "needs a display" in err and "3 controls" in err
    assert cli.main(["view", "cell", "--skin", "shell"]) == 2
    assert "--skin" in capsys.readouterr().err
