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


def test_list_is_aligned(capsys):
    assert cli.main(["list"]) == 0
    lines = [ln for ln in capsys.readouterr().out.splitlines() if ln.strip()]
    header = lines[0]
    col_thesis, col_what = header.index("thesis"), header.index("what")
    for line, exp in zip(lines[1:], experiments.catalogue().values()):
        assert line.startswith(exp.id) and line[col_thesis:].startswith(exp.thesis)
        assert line[col_what:] == exp.title


def test_show_gives_every_parameter_with_default_quick_unit_and_range(capsys):
    assert cli.main(["show", "cell-dynamic"]) == 0
    out = capsys.readouterr().out
    rows = {ln.split()[0]: ln for ln in out.splitlines() if ln.startswith("  ") and not ln.startswith("   ")}
    exp = experiments.get("cell-dynamic")
    for key in exp.parameters(True):
        assert key in rows, key
    assert rows["cycles"].split()[1:3] == ["4", "2"]                      # default, quick
    assert " Hz " in rows["freq_hz"] and "(0, 20]" in rows["freq_hz"]   # unit, range
    assert rows["supply_kpa"].split()[2] == "="                           # quick = default
    assert "kPa gauge" in rows["supply_kpa"] and "(0, " in rows["supply_kpa"]
    assert "cycles simulated" in out                                      # the definition's comment
    assert "model.cell.control.kp_lo_v_m" in rows and "V/m" in rows["model.cell.control.kp_lo_v_m"]
    assert "cell (" in out and "[control]" in out and "kp_lo_v_m" in out  # model files and their keys
    # run ID --help: the options, then the same table
    assert cli.main(["run", "cell-dynamic", "--help"]) == 0
    helped = capsys.readouterr().out
    assert "--quick" in helped and "--format" in helped and rows["cycles"] in helped


def test_show_names_the_model_files_each_experiment_reads(quick_recordings):
    from pammorph_mj import describe
    for exp_id, (_, out) in quick_recordings.items():
        read = set(json.loads((out / "summary.json").read_text())["model_parameters"])
        assert read == set(describe.MODEL_FILES[exp_id]), exp_id


PROCESS_WORDS = ("issue ", "parent of", "tests/", "xfail", "helper", "the lead", "commit ")


def test_summaries_have_no_process_words(quick_recordings):
    import re
    for exp_id, (result, _) in quick_recordings.items():
        texts = [t for t in result.notes + result.internal_notes] + [
            str(v) for v in recording_leaves(result.summary)]
        for text in texts:
            low = text.lower()
            assert not any(w in low for w in PROCESS_WORDS), (exp_id, text[:200])
            assert not re.search(r"\b[0-9a-f]{7,40}\b", low) or "uuid" in low, (exp_id, text[:200])


def recording_leaves(doc):
    """Every string leaf of a summary (the model parameters and the run's record left out)."""
    if isinstance(doc, dict):
        for k, v in doc.items():
            if k not in ("model_parameters", "provenance"):
                yield from recording_leaves(v)
    elif isinstance(doc, (list, tuple)):
        for v in doc:
            yield from recording_leaves(v)
    elif isinstance(doc, str):
        yield doc


def test_provenance_formats_progress_and_compare(tmp_path, capsys):
    a, b, cmp_dir = tmp_path / "a", tmp_path / "b", tmp_path / "cmp"
    assert cli.main(["run", "xframe", "--quick", "--quiet", "--out", str(a), "--format", "png,svg,pdf"]) == 0
    closing = capsys.readouterr().out
    assert closing.startswith("xframe: ") and " s wall, " in closing   # the whole wall time
    assert cli.main(["run", "xframe", "--quick", "--out", str(b), "--set",
                     "model.xframe.pam.geometry.braid_angle_deg=27"]) == 0
    capsys.readouterr()
    prov = json.loads((a / "summary.json").read_text())["provenance"]
    import mujoco
    import platform
    import pammorph_mj
    assert prov["quick"] is True and prov["package_version"] == pammorph_mj.__version__
    assert prov["mujoco_version"] == mujoco.__version__ and prov["python_version"] == platform.python_version()
    assert prov["parameters"] == experiments.get("xframe").resolve(True)
    assert "--format" in prov["command_line"] or prov["command_line"]
    assert prov["git_commit"] is None or len(prov["git_commit"].split("+")[0]) == 40
    for suffix in ("png", "svg", "pdf"):
        assert (a / f"force_curve.{suffix}").stat().st_size > 1000
    # compare: the braid angle changes the blocked force; same run: nothing differs
    assert cli.main(["compare", str(a), str(b), "--out", str(cmp_dir)]) == 0
    out = capsys.readouterr().out
    sa, sb = (json.loads((d / "summary.json").read_text()) for d in (a, b))
    rel = (sb["blocked_force_n"] - sa["blocked_force_n"]) / sa["blocked_force_n"]
    line = next(ln for ln in out.splitlines() if ln.strip().startswith("blocked_force_n "))
    assert f"{100 * rel:+.3g} %" in line
    assert "parameter model.xframe.pam.geometry.braid_angle_deg" not in out or "27" in out
    assert (cmp_dir / "force_curve.png").is_file() and (cmp_dir / "recording.rrd").stat().st_size > 1000
    assert cli.main(["compare", str(a), str(a), "--out", str(tmp_path / "same")]) == 0
    assert "0 figures differ" in capsys.readouterr().out


def test_progress_lines_only_on_a_terminal():
    import io
    from pammorph_mj.output import provenance

    class Tty(io.StringIO):
        def isatty(self):
            return True
    tty, pipe = Tty(), io.StringIO()
    for stream, quiet in ((tty, False), (pipe, False), (Tty(), True)):
        with provenance.Progress("x", quiet=quiet, stream=stream) as p:
            p.stage("computing")
            p.stage("writing")
    assert "x: computing ..." in tty.getvalue() and "x: writing ..." in tty.getvalue()
    assert pipe.getvalue() == ""
    assert provenance.process_wall_s() > 0


def test_bad_format_is_one_line(capsys, tmp_path):
    assert cli.main(["run", "xframe", "--quick", "--format", "png,gif", "--out", str(tmp_path / "x")]) == 2
    err = capsys.readouterr().err
    assert "--format" in err and "png, svg, pdf" in err and len(err.strip().splitlines()) == 1


def test_the_license_matches_pyproject():
    import tomllib
    from pathlib import Path
    root = Path(__file__).resolve().parents[1]
    assert tomllib.loads((root / "pyproject.toml").read_text())["project"]["license"]["text"] == "Apache-2.0"
    text = (root / "LICENSE").read_text()
    assert "Apache License" in text and "Version 2.0, January 2004" in text and "END OF TERMS AND CONDITIONS" in text


def test_the_examples_run(tmp_path, monkeypatch):
    """The notebook (executed by nbclient, as a user's Jupyter would) and the script's sweep."""
    import importlib.util
    from pathlib import Path
    nbformat = pytest.importorskip("nbformat")
    nbclient = pytest.importorskip("nbclient")
    examples = Path(__file__).resolve().parents[1] / "examples"
    monkeypatch.setenv("PAMMORPH_EXAMPLE_OUT", str(tmp_path / "nb"))
    monkeypatch.setenv("MUJOCO_GL", "disable")
    nb = nbformat.read(examples / "braid_angle_sweep.ipynb", as_version=4)
    nbclient.NotebookClient(nb, timeout=-1, kernel_name="python3",
                            resources={"metadata": {"path": str(tmp_path)}}).execute()
    assert (tmp_path / "nb" / "braid_angle_sweep.png").stat().st_size > 1000
    spec = importlib.util.spec_from_file_location("braid_angle_sweep", examples / "braid_angle_sweep.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    figures, curves = mod.sweep(tmp_path / "script", angles=(24.0, 26.0))
    assert list(figures["braid_angle_deg"]) == [24.0, 26.0] and len(curves) > 10
    assert figures["blocked_force_n"].iloc[0] > figures["blocked_force_n"].iloc[1]
    assert mod.plot(figures, curves, tmp_path / "p.png").stat().st_size > 1000
