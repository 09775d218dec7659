"""Model parameters from the command line: ``--set model.FILE.SECTION.KEY=VALUE`` and the same
names in ``sweep --grid``, validated by the data files' dataclasses, recorded in summary.json."""

from __future__ import annotations

import json

import pytest

from pammorph_mj import cli, experiments
from pammorph_mj.core import overrides
from pammorph_mj.core.errors import ParameterError

# a run's own record: its wall time, and the command line and start time of its provenance
VOLATILE = {"wall_time_s", "real_time_factor", "model_overrides", "provenance"}
STABLE_PROVENANCE = ("quick", "package_version", "mujoco_version", "numpy_version", "python_version")


def _run(tmp_path, name, *argv):
    out = tmp_path / name
    code = cli.main(["run", "cell-static", "--quick", "--out", str(out), *argv])
    summary = json.loads((out / "summary.json").read_text()) if code == 0 else None
    return code, summary


def test_strain_at_585kpa_moves_with_mechanism_efficiency(tmp_path):
    code, base = _run(tmp_path, "base")
    assert code == 0
    code, lossy = _run(tmp_path, "lossy", "--set", "model.cell.mechanism.efficiency=0.85")
    assert code == 0
    assert base["model_parameters"]["cell"]["mechanism"]["efficiency"] == pytest.approx(1.0)
    assert lossy["model_parameters"]["cell"]["mechanism"]["efficiency"] == 0.85
    assert lossy["model_overrides"] == {"model.cell.mechanism.efficiency": 0.85}
    # less force on the cap -> less strain; the closed form agrees with the simulation's direction
    assert lossy["strain_at_585kpa"] < base["strain_at_585kpa"] - 0.01


def test_unknown_model_key_exits_2_naming_file_section_and_key(tmp_path, capsys):
    code, _ = _run(tmp_path, "bad", "--set", "model.cell.mechanism.efficency=0.9")
    err = capsys.readouterr().err
    assert code == 2
    assert len(err.strip().splitlines()) == 1
    assert "cell.toml" in err and "[mechanism]" in err and "'efficency'" in err
    assert "efficiency" in err.split("allowed:")[1]          # the allowed keys are listed
    assert not (tmp_path / "bad").exists()
    code, _ = _run(tmp_path, "bad", "--set", "model.cells.mechanism.efficiency=0.9")
    err = capsys.readouterr().err
    assert code == 2 and "unknown model file 'cells'" in err and "xframe" in err
    code, _ = _run(tmp_path, "bad", "--set", "model.xframe.pam.geometri.braid_angle_deg=30")
    err = capsys.readouterr().err
    assert code == 2 and "[pam]" in err and "'geometri'" in err and "geometry" in err


def test_model_value_refused_by_the_dataclass_names_file_section_key(tmp_path, capsys):
    code, _ = _run(tmp_path, "bad", "--set", "model.cell.mechanism.efficiency=1.5")
    err = capsys.readouterr().err
    assert code == 2 and "cell.toml [mechanism]" in err and "efficiency=1.5" in err and "(0, 1]" in err
    code, _ = _run(tmp_path, "bad", "--set", "model.xframe.pam.geometry.active_length_in=\"long\"")
    err = capsys.readouterr().err
    assert code == 2 and "active_length_in" in err and "not a number" in err
    code, _ = _run(tmp_path, "bad", "--set", "model.xframe.pam.count=2.5")   # an integer key
    err = capsys.readouterr().err
    assert code == 2 and "count" in err and "integer" in err


def test_model_parameters_round_trip_reproduces_the_run_bit_for_bit(tmp_path):
    code, first = _run(tmp_path, "first", "--set", "model.cell.mechanism.efficiency=0.9",
                       "--set", "model.pneumatics.valve.neutral_v=4.9")
    assert code == 0
    assert {"cell", "xframe", "pneumatics", "skins"} <= set(first["model_parameters"])
    code, again = _run(tmp_path, "again", "--model-parameters", str(tmp_path / "first" / "summary.json"))
    assert code == 0
    assert again["model_parameters"] == first["model_parameters"]
    for key in set(first) - VOLATILE:
        assert again[key] == first[key], key
    for key in STABLE_PROVENANCE:
        assert again["provenance"][key] == first["provenance"][key], key
    # and the recorded values are what the run used, not the data files'
    assert again["strain_at_585kpa"] == first["strain_at_585kpa"]


def test_sweep_grid_reaches_model_parameters(tmp_path):
    from pammorph_mj import sweep
    res = sweep.run_sweep("cell-static", {"model.cell.mechanism.efficiency": [0.85, 1.0]}, quick=True,
                          out_dir=tmp_path / "sw", executor="serial", metrics=["strain_at_585kpa"])
    col = res.columns["strain_at_585kpa"]
    assert res.columns["model.cell.mechanism.efficiency"] == [0.85, 1.0]
    assert col[0] < col[1] - 0.01
    point = json.loads((tmp_path / "sw" / "points" / f"{res.columns['point_id'][0]}.json").read_text())
    assert point["summary"]["model_parameters"]["cell"]["mechanism"]["efficiency"] == 0.85
    with pytest.raises(ParameterError, match=r"cell.toml \[mechanism\] has no key 'eta'"):
        sweep.run_sweep("cell-static", {"model.cell.mechanism.eta": [0.9]}, quick=True,
                        out_dir=tmp_path / "sw2", executor="serial")


def test_cached_loaders_follow_the_overrides():
    from pammorph_mj.physics.skin import load_skin
    from pammorph_mj.control import PIDParams
    width = load_skin("skin1").width_m
    with overrides.applied({"model.skins.skin.skin1.width_mm": 1000.0 * width + 10.0}) as read:
        assert load_skin("skin1").width_m == pytest.approx(width + 0.01)
        assert "skins" in read
    assert load_skin("skin1").width_m == width                  # the cache keyed on the overrides
    with overrides.applied({"model.pneumatics.valve.neutral_v": 5.0}):
        assert PIDParams(1.0, 0.0, 0.0, dt_s=1e-3).bias_v == 5.0
    assert PIDParams(1.0, 0.0, 0.0, dt_s=1e-3).bias_v == 4.8


def test_quick_definition_carries_model_parameters():
    exp = experiments.get("cell-dynamic")
    quick = exp.resolve(True)
    full = exp.resolve(False)
    assert quick["model.cell.control.kp_lo_v_m"] == 150.0 and quick["model.cell.control.kp_hi_v_m"] == 600.0
    assert not any(k.startswith("model.") for k in full)         # the full run uses cell.toml's bracket
    assert "kp_lo_v_m" not in full                               # one source: cell.toml [control]
