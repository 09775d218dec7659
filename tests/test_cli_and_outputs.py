"""The command line and the output layer: one-line errors, every output written, summary keys."""

import json

import numpy as np
import pytest

from pammorph_mj import cli, experiments
from pammorph_mj.output.recording import read_csv


def test_list_names_every_experiment(capsys):
    assert cli.main(["list"]) == 0
    out = capsys.readouterr().out
    for exp_id in experiments.catalogue():
        assert exp_id in out


@pytest.mark.parametrize("argv,fragment", [
    (["run", "no-such-experiment"], "unknown experiment 'no-such-experiment'"),
    (["run", "fixed-volume", "--bogus"], "unrecognized arguments: --bogus"),
    (["frobnicate"], "invalid choice"),
    (["run", "fixed-volume", "--set", "supply_psig=900"], "supply_psig=900"),
    (["run", "fixed-volume", "--set", "supply_psi=90"], "unknown parameter 'supply_psi'"),
])
def test_bad_input_is_one_line_and_exit_2(argv, fragment, capsys, tmp_path):
    code = cli.main(argv + (["--out", str(tmp_path)] if argv[0] == "run" and len(argv) > 1 and "--bogus" not in argv else []))
    err = capsys.readouterr().err
    assert code == 2
    assert fragment in err
    assert len(err.strip().splitlines()) == 1
    assert "Traceback" not in err


def test_every_definition_loads_and_has_a_runner():
    for exp in experiments.catalogue().values():
        assert callable(exp.load_runner())
        assert set(exp.quick) - {"model"} <= set(exp.params)   # [quick] model.*: model parameters


def test_quick_fixed_volume_writes_every_output(tmp_path):
    out = tmp_path / "fv"
    assert cli.main(["run", "fixed-volume", "--quick", "--out", str(out)]) == 0
    summary = json.loads((out / "summary.json").read_text())
    keys = {"tube_length_in", "loss_model", "signal", "freq_hz", "flow", "p_min_pa", "p_max_pa",
            "rise_time_10_90_s", "mass_balance_rel_error"}
    assert summary["cases"] and all(keys <= set(c) for c in summary["cases"])
    for c in summary["cases"]:
        assert c["flow"] in ("low", "high") and c["loss_model"] in ("fv7", "fv13")
        assert 101325 * 0.99 <= c["p_min_pa"] <= c["p_max_pa"] <= 90 * 6894.757 + 101325 + 1
        assert (c["rise_time_10_90_s"] is not None) == (c["signal"] == "square")
        assert c["mass_balance_rel_error"] < 1e-6
    assert (out / "recording.rrd").stat().st_size > 10_000
    assert list(out.glob("pressure_*.png")) and list(out.glob("*.csv"))
    cols = read_csv(out / "sine_1hz_high_tube24in.csv")
    assert {"time_s", "voltage_v", "p_gauge_kpa_fv7", "p_gauge_kpa_fv13"} <= set(cols)
    # 24 in of tube: the fv13 loss slows the fill of a square signal against fv7
    sq = {(c["tube_length_in"], c["loss_model"]): c["rise_time_10_90_s"] for c in summary["cases"]
          if c["signal"] == "square" and c["freq_hz"] == 1.0 and c["flow"] == "high"}
    assert sq[(24.0, "fv13")] > 1.1 * sq[(24.0, "fv7")]


def test_runs_are_deterministic(tmp_path):
    a, b = tmp_path / "a", tmp_path / "b"
    args = ["--quick", "--set", 'signals=["square"]', "--set", "freqs_hz=[7.0]", "--set", "tube_lengths_in=[24.0]"]
    assert cli.main(["run", "fixed-volume", "--out", str(a)] + args) == 0
    assert cli.main(["run", "fixed-volume", "--out", str(b)] + args) == 0
    ca = read_csv(a / "square_7hz_high_tube24in.csv")
    cb = read_csv(b / "square_7hz_high_tube24in.csv")
    for k in ca:
        np.testing.assert_array_equal(ca[k], cb[k])


def test_quick_valve_char_recovers_areas(tmp_path):
    assert cli.main(["run", "valve-char", "--quick", "--out", str(tmp_path)]) == 0
    summary = json.loads((tmp_path / "summary.json").read_text())
    # noisy synthetic histories (500 Pa): areas within 2 % on both ports, both directions
    assert set(summary["max_rel_error"]) == {"in2", "ex2", "in4", "ex4"}
    assert summary["round_trip_max_rel_error"] < 0.02


@pytest.mark.parametrize("name", ["spta", "xframe", "cell", "skin", "pam_arm"])
def test_view_headless_is_one_line_and_exit_2(name, monkeypatch, capsys):
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    assert cli.main(["view", name]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "needs a display" in err and "compiled" in err


@pytest.mark.parametrize("name", ["spta", "cell", "pam_arm"])
def test_viewer_models_carry_the_valve_plugin(name):
    """The viewer's sliders are valve voltages: the pneumatic apparatus carry pammorph.pam lines."""
    from pammorph_mj import viewer
    model = viewer.build(name)
    valves = [a for a in range(model.nu) if model.actuator_plugin[a] >= 0 and model.actuator_ctrllimited[a]]
    assert valves, "no plugin actuator with a control range"
    assert model.actuator_ctrlrange[valves[0]].tolist() == [0.0, 10.0]


def test_view_unknown_model_is_refused(capsys):
    assert cli.main(["view", "wing"]) == 2
    assert "unknown model 'wing'" in capsys.readouterr().err


def test_a_parquet_table_round_trips(tmp_path):
    """Tables marked parquet (cell-design's Pareto set) are written as CSV and Parquet, equal."""
    import pyarrow.parquet as pq
    from pammorph_mj.output import recording
    from pammorph_mj.output.results import ExperimentResult, Table
    cols = {"supply_kpa": np.array([171.25, 194.4]), "air_g": np.array([2.54, 3.21])}
    res = ExperimentResult("x", [Table("pareto", dict(cols), parquet=True), Table("other", dict(cols))], [], {})
    recording.write_all(res, tmp_path)
    assert (tmp_path / "pareto.parquet").is_file() and not (tmp_path / "other.parquet").exists()
    back = pq.read_table(tmp_path / "pareto.parquet").to_pydict()
    for k, v in cols.items():
        np.testing.assert_array_equal(back[k], v)
        np.testing.assert_array_equal(recording.read_csv(tmp_path / "pareto.csv")[k], v)
