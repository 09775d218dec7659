"""Parameter sweeps: executors agree, resume recomputes nothing finished, bad input is named."""

from __future__ import annotations

import argparse
import json

import pyarrow.parquet as pq
import pytest

from pammorph_mj import experiments, sweep
from pammorph_mj.core.errors import ParameterError
from pammorph_mj.experiments import fmc_design

EXP = "fmc-design"
# Two real [params] keys of experiments/fmc-design.toml; the laminate changes every E2/Em figure.
GRID = {"laminate": ["coupon_00", "fmc1"], "angle_max_deg": [20.0, 30.0]}
METRICS = ["e2_over_em.eq27", "nu21.eq27", "matrix_modulus_kpa"]


def _run(tmp_path, name, **kw):
    kw.setdefault("executor", "serial")
    return sweep.run_sweep(EXP, GRID, quick=True, out_dir=tmp_path / name, metrics=METRICS, **kw)


@pytest.fixture(scope="module")
def serial(tmp_path_factory):
    return _run(tmp_path_factory.mktemp("serial"), "s")


def test_table_follows_the_grid_and_reflects_the_overrides(serial):
    cols = serial.columns
    assert list(cols)[:2] == ["laminate", "angle_max_deg"]  # grid columns first
    assert cols["laminate"] == ["coupon_00", "coupon_00", "fmc1", "fmc1"]  # last key fastest
    assert cols["angle_max_deg"] == [20.0, 30.0, 20.0, 30.0]
    assert list(cols)[-1] == sweep.POINT_ID and len(set(cols[sweep.POINT_ID])) == 4
    # Each row is the summary of a direct run with the same overrides.
    direct = experiments.get(EXP).run(quick=True, overrides={"laminate": "fmc1", "angle_max_deg": 30.0})
    assert cols["e2_over_em.eq27.10"][3] == direct.summary["e2_over_em"]["eq27"]["10"]
    assert cols["e2_over_em.eq27.10"][0] != cols["e2_over_em.eq27.10"][3]
    assert cols["matrix_modulus_kpa"] == [330.0] * 4
    # CSV and Parquet hold the same table.
    assert pq.read_table(serial.parquet_path).equals(serial.table())
    header = serial.csv_path.read_text().splitlines()[0].split(",")
    assert header == list(cols)


def test_process_pool_and_dask_give_the_identical_table(serial, tmp_path):
    distributed = pytest.importorskip("distributed")
    proc = _run(tmp_path, "p", executor="process", workers=2)
    with distributed.LocalCluster(n_workers=1, threads_per_worker=1, processes=False,
                                  dashboard_address=None) as cluster:
        dask = _run(tmp_path, "d", executor="dask", scheduler=cluster.scheduler_address)
    for other in (proc, dask):
        assert other.n_computed == 4
        assert other.table().equals(serial.table())
        assert other.csv_path.read_bytes() == serial.csv_path.read_bytes()


def test_resume_after_a_failed_point_runs_only_that_point(tmp_path, monkeypatch):
    real = fmc_design.run
    calls, crashed = [], []

    def flaky(params, quick):  # the ("fmc1", 20.0) point crashes on its first attempt only
        calls.append((params.laminate, params.angle_max_deg))
        if calls[-1] == ("fmc1", 20.0) and not crashed:
            crashed.append(True)
            raise RuntimeError("simulated crash")
        return real(params, quick)

    monkeypatch.setattr(fmc_design, "run", flaky)
    with pytest.raises(sweep.SweepIncomplete, match="1 of 4 points failed") as info:
        _run(tmp_path, "r")
    assert len(calls) == 4 and len(info.value.failures) == 1
    points = tmp_path / "r" / sweep.POINTS
    kept = {p.name: p.stat().st_mtime_ns for p in points.glob("*.json")}
    assert len(kept) == 3

    calls.clear()
    res = _run(tmp_path, "r")
    assert calls == [("fmc1", 20.0)]
    assert (res.n_computed, res.n_reused) == (1, 3)
    assert {p.name: p.stat().st_mtime_ns for p in points.glob("*.json") if p.name in kept} == kept

    calls.clear()
    again = _run(tmp_path, "r")  # everything finished: nothing runs, the table is unchanged
    assert calls == [] and again.n_reused == 4
    assert again.table().equals(res.table())


def test_deleted_point_file_is_the_only_one_recomputed(serial, tmp_path):
    first = _run(tmp_path, "x", executor="process", workers=1)
    victim = first.columns[sweep.POINT_ID][2]
    (first.out_dir / sweep.POINTS / f"{victim}.json").unlink()
    second = _run(tmp_path, "x", executor="process", workers=1)
    assert (second.n_computed, second.n_reused) == (1, 3)
    assert second.table().equals(serial.table())


def test_bad_grid_key_is_named():
    with pytest.raises(ParameterError, match="'supply_psig'.*fmc-design"):
        sweep.run_sweep(EXP, {"supply_psig": [30, 60]}, quick=True, executor="serial")


def test_bad_grid_values_executor_workers_metric_are_named(tmp_path):
    with pytest.raises(ParameterError, match="'n_angles'"):
        sweep.run_sweep(EXP, {"n_angles": []}, quick=True, out_dir=tmp_path, executor="serial")
    with pytest.raises(ParameterError, match="executor 'threads'"):
        sweep.run_sweep(EXP, GRID, quick=True, out_dir=tmp_path, executor="threads")
    with pytest.raises(ParameterError, match="workers=0"):
        sweep.run_sweep(EXP, GRID, quick=True, out_dir=tmp_path, workers=0)
    with pytest.raises(ParameterError, match="metric 'no.such'"):
        sweep.run_sweep(EXP, {"n_angles": [5]}, quick=True, out_dir=tmp_path, executor="serial",
                        metrics=["no.such"])


def test_flatten_and_metric_paths():
    summary = {"a": 1.5, "b": {"c": 2, "d": {"e": True}, "s": "text"}, "cases": [{"x": 1.0}, {"x": 2.0}],
               "notes": ["skip"], "n": None}
    assert sweep.flatten_summary(summary) == {"a": 1.5, "b.c": 2, "b.d.e": True, "n": None}
    assert sweep.select_metrics(summary, ["b.d", "cases.1.x"]) == {"b.d.e": True, "cases.1.x": 2.0}
    with pytest.raises(ParameterError, match="metric 'cases'"):
        sweep.select_metrics(summary, ["cases"])


def test_grid_option_parses_toml_values():
    assert sweep.parse_grid_option("n_angles=5,7") == ("n_angles", [5, 7])
    assert sweep.parse_grid_option('fmcs=["fmc1"],["fmc1","fmc2"]') == ("fmcs", [["fmc1"], ["fmc1", "fmc2"]])
    assert sweep.parse_grid_option("laminate=coupon_00,fmc1") == ("laminate", ["coupon_00", "fmc1"])
    with pytest.raises(ParameterError, match="--grid"):
        sweep.parse_grid_option("n_angles")


def test_cli_entry_with_a_sweep_file(tmp_path, capsys):
    spec = tmp_path / "s.toml"
    spec.write_text('experiment = "fmc-design"\nquick = true\nmetrics = ["e2_over_em.eq27"]\n'
                    '[grid]\nlaminate = ["coupon_00", "fmc1"]\n')
    parser = argparse.ArgumentParser()
    sweep.add_sweep_parser(parser.add_subparsers(dest="command"))
    args = parser.parse_args(["sweep", "--file", str(spec), "--grid", "angle_max_deg=20.0,30.0",
                              "--serial", "--no-progress", "--out", str(tmp_path / "o")])
    assert sweep.main_sweep(args) == 0
    assert "4 points (4 run, 0 reused)" in capsys.readouterr().out
    meta = json.loads((tmp_path / "o" / "sweep.json").read_text())
    assert meta["grid"] == GRID and meta["quick"] is True
    lines = (tmp_path / "o" / "sweep.csv").read_text().splitlines()
    assert lines[0].startswith("laminate,angle_max_deg,e2_over_em.eq27.0") and len(lines) == 5
    args = parser.parse_args(["sweep", "xframe", "--file", str(spec)])
    with pytest.raises(ParameterError, match="differs"):
        sweep.main_sweep(args)
