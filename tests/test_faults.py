"""Fault injection: bad inputs and failures end in one line, a distinct exit status and a known
state of the output folder (issue 13).

Kinds: bad ``--set``/option values (exit 2, nothing computed, ``--out`` untouched), failed and
interrupted simulations (exit 3/130/143, partial work kept with ``"complete": false``), output
folder mechanics (atomic replacement, lock, unusable ``--out``, kills while writing), sweeps
(picklable failures, a diverging point under the process pool and Dask, a dead worker, stale or
tampered point files, resume, signals), broken definitions, environment arguments and data files.
In-process through ``cli.main`` where possible; subprocesses only for signals and exit codes.
"""

from __future__ import annotations

import json
import os
import pickle
import random
import shutil
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from pammorph_mj import cli, experiments, sweep

from pammorph_mj.core import inputs, resources

from pammorph_mj.output import rundir
from pammorph_mj.core.errors import ParameterError, RunInterrupted, SimulationDiverged, Terminated
from pammorph_mj.experiments import schemas

REPO = Path(__file__).resolve().parents[1]
PAMMORPH = [sys.executable, "-m", "pammorph_mj.cli"]
ENV = {**os.environ, "MUJOCO_GL": "disable"}


def _cli(argv, capsys):
    code = cli.main(argv)
    cap = capsys.readouterr()
    return code, cap.out, cap.err


def _one_line(err: str):
    assert "Traceback" not in err
    lines = [ln for ln in err.strip().splitlines() if ln.strip()]
    assert len(lines) == 1, err
    return lines[0]


def _snapshot(folder: Path) -> dict:
    return {p.relative_to(folder).as_posix(): p.read_bytes() for p in sorted(folder.rglob("*")) if p.is_file()}


def _summary(folder: Path) -> dict:
    return json.loads((folder / "summary.json").read_text())


def _no_leftovers(folder: Path):
    assert not list(folder.parent.glob(f".{folder.name}.tmp-*"))
    assert not list(folder.parent.glob(f".{folder.name}.old-*"))


@pytest.fixture(scope="module")
def previous(tmp_path_factory):
    """A complete fmc-design run to refuse over: its bytes must survive every refusal."""
    out = tmp_path_factory.mktemp("prev") / "out"
    assert cli.main(["run", "fmc-design", "--quick", "--out", str(out)]) == 0
    return out


# ---------------------------------------------------------------------------------------------
# 1. Bad --set values: one line naming option, field, value and range; exit 2; --out untouched

BAD_SETS = [
    ("cell-static", ["supply_psig=abc"], "unknown parameter 'supply_psig'"),
    ("cell-static", ["p_max_kpa=900"], "p_max_kpa=900"),
    ("cell-static", ["p_max_kpa=abc"], "p_max_kpa='abc' is not a number"),
    ("cell-static", ["p_max_kpa="], "empty value"),
    ("cell-static", ["p_max_kpa=true"], "p_max_kpa=True is not a number"),
    ("cell-static", ["p_max_kpa=nan"], "is not finite"),
    ("cell-static", ["p_max_kpa=inf"], "is not finite"),
    ("cell-static", ["p_min_kpa=-inf"], "is not finite"),
    ("cell-static", ["p_min_kpa=700"], "p_min_kpa=700.0 must be less than p_max_kpa=620.0"),
    ("cell-static", ["p_min_kpa=620"], "must be less than"),
    ("cell-static", ["p_min_kpa=500", "p_max_kpa=400"], "must be less than"),
    ("cell-static", ["n_points=7.9"], "n_points=7.9 is not an integer"),
    ("cell-static", ["n_points=8.0"], "is not an integer"),
    ("cell-static", ["n_points=1"], "outside the allowed range"),
    ("cell-static", ["n_points=[5]"], "is not a number"),
    ("cell-static", ['p_max_kpa="620"'], "is not a number"),
    ("cell-static", ["scene_frame_s=-0.01"], "outside the allowed range"),
    ("cell-static", ["skin=half"], "skin='half' is not a known choice"),
    ("cell-static", ["skin=reduced"], "load_kpa=[0.0, 9.58]: skin='reduced' carries no out-of-plane load"),
    ("cell-static", ["skin=reduced", "load_kpa=[0.0]", "p_max_kpa=abc"], "p_max_kpa='abc' is not a number"),
    ("cell-static", ["load_kpa=[9.58]"], "load_kpa=[9.58] must include 0.0"),
    ("cell-static", ["load_kpa=[0.0, -1.0]"], "outside the allowed range"),
    ("cell-dynamic", ["skin=reduced"], "skin='reduced' carries no out-of-plane load"),
    ("fmc-design", ["n_angles=7.9"], "n_angles=7.9"),
    ("fmc-design", ["n_angles="], "empty value"),
    ("fmc-design", ["n_angles=true"], "not a number"),
    ("fmc-design", ["angle_max_deg=0.5"], "[1, 90]"),
    ("fmc-design", ["fmcs=[]"], "fmcs=[] is empty"),
    ("fmc-design", ["fmcs=[1, 2]"], "not a string"),
    ("fmc-design", ["fmcs=fmc1"], "not a list"),
    ("fmc-design", ["laminate=42"], "not a string"),
    ("fmc-design", ['laminate=""'], "is empty"),
    ("spta-open-loop", ["supplies_psig=[120.0]"], "[1, 110] psig"),
    ("spta-open-loop", ["record_hz=0"], "record_hz=0"),
    ("spta-open-loop", ["min_duration_s=nan"], "min_duration_s=nan is not finite"),
    ("spta-open-loop", ["cycles=0"], "cycles=0"),
    ("spta-open-loop", ['signals=["sawtooth"]'], "not a known choice"),
    ("spta-open-loop", ["freqs_hz=[]"], "is empty"),
    ("spta-open-loop", ["flow_amplitudes_v={}"], "is empty"),
    ("spta-open-loop", ['flow_amplitudes_v={high="x"}'], "not a number"),
    ("spta-open-loop", ["record_hz=100000.0"], "exceeds the physics rate"),
    ("spta-closed-loop", ["supply_psig=true"], "supply_psig=True is not a number"),
    ("spta-closed-loop", ["zn_kp_lo=900.0"], "must be less than zn_kp_hi"),
    ("cell-dynamic", ["cycles=0"], "cycles=0"),
    ("cell-dynamic", ["ref_min_strain=0.9", "ref_max_strain=0.5"], "must be less than"),
    ("cell-dynamic", ["tuning_reference_candidates=1"], "not a boolean"),
    ("cell-dynamic", ["supply_kpa=900"], "top of the x-frame PAM table"),
    ("fixed-volume", ["supply_psig=900"], "supply_psig=900"),
    ("fixed-volume", ["freqs_hz=[3.0]"], "freqs_hz has 3.0 but cycles="),
    ("fixed-volume", ['loss_models=["fv9"]'], "not a known choice"),
    ("honeycomb-design", ["n_strains=2"], "[3, 10001]"),
    ("valve-char", ["seed=-1"], "seed=-1"),
    ("xframe", ["mts_cycles=0"], "mts_cycles=0"),
    ("xframe", ["pressure_psig=120.0"], "top of the x-frame PAM table"),
    ("skin-out-of-plane", ["step_cost_meshes=[[3]]"], "too few items"),
    ("skin-in-plane", ["transverse=eq99"], "not a known choice"),
    ("fmc-design", ["n_angles"], "--set expects KEY=VALUE"),
    ("fmc-design", ["n_angles=[1,"], "not a TOML value"),
]


@pytest.mark.parametrize("exp_id,sets,fragment", BAD_SETS, ids=[f"{e}:{' '.join(s)}" for e, s, _ in BAD_SETS])
def test_bad_set_value_is_refused_before_computing(exp_id, sets, fragment, capsys, tmp_path):
    out = tmp_path / "new"
    argv = ["run", exp_id, "--quick", "--out", str(out)]
    for item in sets:
        argv += ["--set", item]
    code, _, err = _cli(argv, capsys)
    line = _one_line(err)
    assert code == 2 and fragment in line, line
    if "=" in sets[0] and "expects" not in fragment and "TOML" not in fragment and "empty value" not in fragment:
        assert "--set" in line            # the option is named
    assert not out.exists() and not list(tmp_path.glob(".new.*"))   # nothing computed, nothing written


def test_refusal_leaves_previous_result_untouched(previous, capsys):
    before = _snapshot(previous)
    code, _, err = _cli(["run", "fmc-design", "--quick", "--out", str(previous), "--set", "n_angles=7.9"], capsys)
    assert code == 2 and "n_angles=7.9" in _one_line(err)
    assert _snapshot(previous) == before


_VALUES = st.one_of(
    st.booleans(), st.integers(-10**6, 10**6), st.floats(allow_nan=True, allow_infinity=True),
    st.text(max_size=8), st.lists(st.floats(allow_nan=True), max_size=3),
    st.dictionaries(st.text(max_size=4), st.integers(), max_size=2))


@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(exp_id=st.sampled_from(sorted(schemas.schemas())), data=st.data(), value=_VALUES)
def test_any_value_is_checked_or_refused_in_one_line(exp_id, data, value):
    """Any value for any parameter: resolve() returns it checked, or one ParameterError line."""
    exp = experiments.get(exp_id)
    key = data.draw(st.sampled_from(sorted(exp.params)))
    try:
        params = exp.resolve(True, {key: value})
    except ParameterError as exc:
        msg = str(exc)
        assert "\n" not in msg and key in msg and "--set" in msg
        return
    got = params[key]
    default = exp.params[key]
    # what passes has the type of the definition's value: no bool for a number, no 7.9 for an int
    if isinstance(default, bool):
        assert isinstance(got, bool)
    elif isinstance(default, int):
        assert isinstance(got, int) and not isinstance(got, bool)
    elif isinstance(default, float):
        assert isinstance(got, float) and np.isfinite(got)
    elif isinstance(default, str):
        assert isinstance(got, str) and got.strip()
    elif isinstance(default, list):
        assert isinstance(got, list) and got


@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(text=st.text(alphabet="0123456789.eE+-[]{}\"',=truefalsnix ", max_size=12))
def test_any_set_text_gives_a_result_or_one_line(text, tmp_path_factory, capsys):
    """Through the CLI: arbitrary --set text for an integer field never reaches a traceback."""
    out = tmp_path_factory.mktemp("h") / "o"
    code = cli.main(["run", "honeycomb-design", "--quick", "--out", str(out), "--set", f"n_strains={text}"])
    err = capsys.readouterr().err
    if code == 0:
        assert _summary(out)["complete"] is True
    else:
        assert code == 2 and "n_strains" in _one_line(err) and not out.exists()


# ---------------------------------------------------------------------------------------------
# 2. Options and --out


def test_unknown_experiment_and_option(capsys, tmp_path):
    code, _, err = _cli(["run", "no-such", "--out", str(tmp_path / "o")], capsys)
    assert code == 2 and "unknown experiment" in _one_line(err)
    code, _, err = _cli(["run", "fmc-design", "--frobnicate"], capsys)
    assert code == 2 and "unrecognized" in _one_line(err)


@pytest.mark.parametrize("kind", ["file", "proc", "foreign", "under-file"])
def test_unusable_out_is_found_before_computing(kind, capsys, tmp_path, monkeypatch):
    calls = []
    monkeypatch.setattr(experiments.Experiment, "load_runner",
                        lambda self: (lambda p, q: calls.append(1)))
    if kind == "file":
        out = tmp_path / "f.txt"
        out.write_text("x")
        fragment = "not a folder"
    elif kind == "proc":
        out = Path("/proc/x")
        fragment = "/proc/x"
    elif kind == "foreign":   # --out . or ~ must never be replaced by a run
        out = tmp_path / "home"
        out.mkdir()
        (out / "thesis.txt").write_text("mine")
        fragment = "holds no previous run"
    else:
        (tmp_path / "f.txt").write_text("x")
        out = tmp_path / "f.txt" / "o"
        fragment = "cannot create"
    before = _snapshot(tmp_path)
    code, _, err = _cli(["run", "fmc-design", "--quick", "--out", str(out)], capsys)
    assert code == 2 and fragment in _one_line(err)
    assert calls == [] and _snapshot(tmp_path) == before


def test_second_run_into_a_locked_folder_is_refused(previous, capsys):
    before = _snapshot(previous)
    with rundir.FolderLock(previous):
        code, _, err = _cli(["run", "fmc-design", "--quick", "--out", str(previous)], capsys)
    line = _one_line(err)
    assert code == 2 and "another pammorph run is writing into it" in line and f"pid {os.getpid()}" in line
    assert _snapshot(previous) == before


def test_rerun_replaces_the_folder_whole(tmp_path, capsys):
    out = tmp_path / "o"
    assert _cli(["run", "fmc-design", "--quick", "--out", str(out)], capsys)[0] == 0
    assert (out / "fig54.csv").exists()
    assert _cli(["run", "honeycomb-design", "--quick", "--out", str(out)], capsys)[0] == 0
    names = sorted(p.name for p in out.iterdir())
    assert "fig54.csv" not in names and "fig62.csv" in names     # no file of the previous run left
    assert _summary(out)["complete"] is True and _summary(out)["experiment"] == "honeycomb-design"
    assert oct(out.stat().st_mode & 0o777) != oct(0o700)           # an ordinary folder, not mkdtemp's
    _no_leftovers(out)


def test_stale_temporary_folders_are_cleaned_and_an_old_result_restored(tmp_path, capsys):
    out = tmp_path / "o"
    (tmp_path / ".o.tmp-dead").mkdir()
    (tmp_path / ".o.tmp-dead" / "recording.rrd").write_bytes(b"truncated")
    old = tmp_path / ".o.old-123"          # a run killed between the fallback's two renames
    old.mkdir()
    (old / "summary.json").write_text('{"complete": true}')
    with rundir.OutputFolder(out) as folder:
        assert out.is_dir() and _summary(out) == {"complete": True}   # put back first
        assert not (tmp_path / ".o.tmp-dead").exists() and not old.exists()
        (folder.tmp / "summary.json").write_text('{"complete": true, "new": 1}')
        folder.commit()
    assert _summary(out)["new"] == 1
    _no_leftovers(out)


def test_fallback_swap_without_renameat2(tmp_path, monkeypatch):
    monkeypatch.setattr(rundir, "_exchange", lambda a, b: False)
    out = tmp_path / "o"
    for i in range(2):
        with rundir.OutputFolder(out) as folder:
            (folder.tmp / "summary.json").write_text(json.dumps({"i": i}))
            folder.commit()
    assert _summary(out) == {"i": 1}
    _no_leftovers(out)


def test_interrupt_while_writing_leaves_the_previous_result(previous, capsys, monkeypatch):
    from pammorph_mj.output import recording
    before = _snapshot(previous)
    real = recording.write_csv

    def boom(table, path):
        real(table, path)
        raise KeyboardInterrupt
    monkeypatch.setattr(recording, "write_csv", boom)
    code, _, err = _cli(["run", "fmc-design", "--quick", "--out", str(previous)], capsys)
    assert code == 130 and "unchanged" in _one_line(err)
    assert _snapshot(previous) == before
    _no_leftovers(previous)


# ---------------------------------------------------------------------------------------------
# 3. Failed and interrupted simulations keep their work


def _assert_partial(out: Path, kind: str, expect_table=True):
    s = _summary(out)
    assert s["complete"] is False and s["failure"]["kind"] == kind
    assert "strain_at_585kpa" not in s and "cases" not in s        # no figure it did not compute
    if expect_table:
        assert s["failure"]["time_s"] > 0 and s["failure"]["state"]
        # one partial table per history: partial.csv, or partial_<i>.csv for a batch's simulations
        first = out / f"{s['partial_tables'][0]}.csv"
        assert first.is_file() and (out / "recording.rrd").stat().st_size > 0
        assert {f"{n}.csv" for n in s["partial_tables"]} == {c.name for c in out.glob("partial*.csv")}
        rows = first.read_text().splitlines()
        assert rows[0].startswith("time_s,") and len(rows) - 1 == s["partial_samples"][0] > 1
    _no_leftovers(out)


# (the 1 ms step diverges on the smooth SPTA; the braid friction's dissipation would hold it, so off)
@pytest.mark.parametrize("sets", [["model.spta.mechanics.timestep_s=1e-3", "model.spta.mechanics.pam_frictionloss_n=0.0"],
                                  ["model.spta.mechanics.timestep_s=5e-4", "supplies_psig=[110.0]"]])
def test_diverging_spta_run_keeps_its_history_and_exits_3(sets, tmp_path, capsys):
    out = tmp_path / "o"
    argv = ["run", "spta-open-loop", "--quick", "--out", str(out)]
    for item in sets:
        argv += ["--set", item]
    code, _, err = _cli(argv, capsys)
    line = _one_line(err)
    assert code == 3 and "simulation failed" in line and "complete: false" in line
    _assert_partial(out, "diverged")


def test_cell_that_does_not_settle_keeps_its_history(tmp_path, capsys, monkeypatch):
    from pammorph_mj.models import cell
    real = cell.load_params
    monkeypatch.setattr(cell, "load_params", lambda *a, **k: real(*a, **k).replace(numerics={"max_settle_s": 0.01}))
    out = tmp_path / "o"
    code, _, err = _cli(["run", "cell-static", "--quick", "--out", str(out)], capsys)
    assert code == 3 and "no equilibrium" in _one_line(err)
    _assert_partial(out, "diverged")


@pytest.mark.parametrize("exc,code", [(KeyboardInterrupt(), 130), (Terminated(), 143),
                                      (RunInterrupted(0.5, {"p_pa": 1e5}, None, "SIGTERM"), 143)])
def test_interrupted_run_keeps_a_summary_and_exits_130_or_143(exc, code, previous, tmp_path, capsys, monkeypatch):
    out = tmp_path / "o"
    shutil.copytree(previous, out)

    def runner(params, quick):
        raise exc
    monkeypatch.setattr(experiments.Experiment, "load_runner", lambda self: runner)
    got, _, err = _cli(["run", "fmc-design", "--quick", "--out", str(out)], capsys)
    assert got == code and "interrupted" in _one_line(err)
    _assert_partial(out, "interrupted", expect_table=False)
    assert not (out / "fig54.csv").exists()       # replaced whole: nothing of the previous run


def test_interrupt_inside_a_run_loop_carries_the_history():
    from pammorph_mj.sim import coupling
    sim = coupling.SptaSimulation(physics_dt_s=2e-4)
    calls = []

    def valve(t):
        calls.append(t)
        if len(calls) > 50:
            raise KeyboardInterrupt
        return 3.0
    with pytest.raises(RunInterrupted) as info:
        sim.run(0.1, valve)
    assert info.value.partial is not None and len(info.value.partial.time_s) > 10
    assert info.value.time_s > 0


def test_internal_error_is_one_line_exit_1_with_a_summary(tmp_path, capsys, monkeypatch):
    def runner(params, quick):
        raise ZeroDivisionError("a bug")
    monkeypatch.setattr(experiments.Experiment, "load_runner", lambda self: runner)
    out = tmp_path / "o"
    code, _, err = _cli(["run", "fmc-design", "--quick", "--out", str(out)], capsys)
    assert code == 1 and "ZeroDivisionError" in _one_line(err)
    _assert_partial(out, "error", expect_table=False)


def test_summary_reports_null_for_thesis_points_outside_the_simulated_range(tmp_path, capsys):
    out = tmp_path / "o"
    assert _cli(["run", "cell-static", "--quick", "--out", str(out), "--set", "p_max_kpa=400",
                 "--set", "n_points=3", "--set", "scene_frame_s=0"], capsys)[0] == 0
    s = _summary(out)
    assert s["complete"] is True
    assert s["strain_at_585kpa"] is None and s["strain_at_620kpa"] is None
    assert s["loss_below_lossless_strain_at_620kpa"] is None
    assert any("strain_at_620kpa is null" in n for n in s["notes"])


def test_exceptions_survive_pickling():
    e = SimulationDiverged("blew up", 0.25, {"p_pa": 1e6}, partial={"time_s": np.arange(3.0)})
    back = pickle.loads(pickle.dumps(e))
    assert str(back) == str(e) and back.time_s == 0.25 and back.state == e.state
    assert np.array_equal(back.partial["time_s"], e.partial["time_s"])
    r = pickle.loads(pickle.dumps(RunInterrupted(1.0, {"x": 1}, None, "SIGTERM")))
    assert r.signal_name == "SIGTERM" and r.time_s == 1.0
    f = pickle.loads(pickle.dumps(sweep.SweepIncomplete("msg", {"a": "b"})))
    assert f.failures == {"a": "b"} and str(f) == "msg"


# ---------------------------------------------------------------------------------------------
# 4. Signals and kills (subprocesses)


def _sigint_default():
    # a suite started as a background job (`cmd &` without job control) inherits SIGINT ignored,
    # and Python then installs no KeyboardInterrupt handler: the child gets the default back, as
    # a command run from a terminal has it
    signal.signal(signal.SIGINT, signal.SIG_DFL)


def _spawn(args, **kw):
    return subprocess.Popen(PAMMORPH + args, cwd=REPO, env=ENV, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True, preexec_fn=_sigint_default, **kw)


def _reference(tmp_path, n_angles):
    out = tmp_path / f"ref{n_angles}"
    assert cli.main(["run", "fmc-design", "--quick", "--out", str(out), "--set", f"n_angles={n_angles}"]) == 0
    return {k: v for k, v in _snapshot(out).items() if k.endswith((".csv", ".png"))}


def test_sigkill_while_writing_leaves_the_previous_or_the_new_result(tmp_path):
    refs = {5: _reference(tmp_path, 5), 9: _reference(tmp_path, 9)}
    out = tmp_path / "o"
    assert cli.main(["run", "fmc-design", "--quick", "--out", str(out), "--set", "n_angles=5"]) == 0
    t0 = time.perf_counter()
    p = _spawn(["run", "fmc-design", "--quick", "--out", str(out), "--set", "n_angles=9"])
    p.communicate(timeout=120)
    full = time.perf_counter() - t0
    rng = random.Random(13)
    seen = set()
    for i in range(6):
        n = 5 if i % 2 else 9
        p = _spawn(["run", "fmc-design", "--quick", "--out", str(out), "--set", f"n_angles={n}"])
        time.sleep(rng.uniform(0.55, 1.0) * full)    # most of the time goes into imports: aim late
        p.send_signal(signal.SIGKILL)
        p.communicate(timeout=60)
        s = _summary(out)
        assert s["complete"] is True
        got = {k: v for k, v in _snapshot(out).items() if k.endswith((".csv", ".png"))}
        match = [k for k, ref in refs.items() if got == ref]
        assert match, f"kill {i}: the folder mixes runs or holds a truncated one"
        seen.add(match[0])
        assert (out / "recording.rrd").stat().st_size > 0
    # the next run cleans what the kills left
    assert cli.main(["run", "fmc-design", "--quick", "--out", str(out)]) == 0
    _no_leftovers(out)


@pytest.mark.parametrize("sig,code", [(signal.SIGINT, 130), (signal.SIGTERM, 143)])
def test_signal_during_a_simulation_keeps_the_partial_run(sig, code, tmp_path):
    out = tmp_path / "o"
    p = _spawn(["run", "spta-open-loop", "--out", str(out)])     # the full run takes minutes
    deadline = time.time() + 60
    while time.time() < deadline and not list(tmp_path.glob(".o.tmp-*")):
        time.sleep(0.1)       # the output folder is taken just before the computation starts
    time.sleep(1.0)
    p.send_signal(sig)
    _, err = p.communicate(timeout=60)
    assert p.returncode == code, err
    assert "interrupted" in _one_line(err)
    s = _summary(out)
    assert s["complete"] is False and s["failure"]["kind"] == "interrupted"
    _no_leftovers(out)


# ---------------------------------------------------------------------------------------------
# 5. Sweeps

# (the 1 ms step diverges on the smooth SPTA; the braid friction's dissipation would hold it, so off)
DIVERGING_GRID = {"model.spta.mechanics.timestep_s": [1e-3, 2e-4], "model.spta.mechanics.pam_frictionloss_n": [0.0],
                  "freqs_hz": [[35.0]], "signals": [["sine"]]}


def _assert_one_diverged(exc_info, out):
    fails = exc_info.value.failures
    assert len(fails) == 1 and "SimulationDiverged" in next(iter(fails.values()))
    assert len(list((out / sweep.POINTS).glob("*.json"))) == 1    # the healthy point is kept


def test_process_pool_sweep_with_one_diverging_point(tmp_path):
    out = tmp_path / "p"
    with pytest.raises(sweep.SweepIncomplete) as info:
        sweep.run_sweep("spta-open-loop", DIVERGING_GRID, quick=True, out_dir=out, executor="process", workers=2)
    _assert_one_diverged(info, out)


def test_dask_sweep_with_one_diverging_point(tmp_path):
    distributed = pytest.importorskip("distributed")
    out = tmp_path / "d"
    with distributed.LocalCluster(n_workers=1, threads_per_worker=1, processes=False,
                                  dashboard_address=None) as cluster:
        with pytest.raises(sweep.SweepIncomplete) as info:
            sweep.run_sweep("spta-open-loop", DIVERGING_GRID, quick=True, out_dir=out, executor="dask",
                            scheduler=cluster.scheduler_address)
    _assert_one_diverged(info, out)


def test_sweep_cli_with_a_failed_point_exits_3_in_one_line(tmp_path, capsys):
    code, _, err = _cli(["sweep", "spta-open-loop", "--quick", "--serial", "--no-progress", "--out", str(tmp_path),
                         "--grid", "model.spta.mechanics.timestep_s=1e-3", "--grid", "model.spta.mechanics.pam_frictionloss_n=0.0",
                         "--grid", "freqs_hz=[35.0]", "--grid", 'signals=["sine"]'],
                        capsys)
    assert code == 3 and "1 of 1 points failed" in _one_line(err)


FMC_GRID = {"n_angles": [3, 5, 7], "angle_max_deg": [20.0, 30.0]}


def test_tampered_and_foreign_point_files_are_recomputed(tmp_path, monkeypatch):
    out = tmp_path / "s"
    first = sweep.run_sweep("fmc-design", FMC_GRID, quick=True, out_dir=out, executor="serial")
    pts = sorted((out / sweep.POINTS).glob("*.json"))
    rec = json.loads(pts[0].read_text())
    rec["summary"]["matrix_modulus_kpa"] = 1.0      # edited by hand: the digest no longer matches
    pts[0].write_text(json.dumps(rec))
    pts[1].write_text("{not json")                    # truncated / garbage
    again = sweep.run_sweep("fmc-design", FMC_GRID, quick=True, out_dir=out, executor="serial")
    assert (again.n_computed, again.n_reused) == (2, 4)
    assert again.csv_path.read_bytes() == first.csv_path.read_bytes()
    from pammorph_mj.core import resources
    monkeypatch.setattr(resources, "_CODE_VERSION", "0000000000000000")   # other code: everything again
    other = sweep.run_sweep("fmc-design", FMC_GRID, quick=True, out_dir=out, executor="serial")
    assert (other.n_computed, other.n_reused) == (6, 0)


def test_resume_gives_a_byte_identical_table(tmp_path):
    a = sweep.run_sweep("fmc-design", FMC_GRID, quick=True, out_dir=tmp_path / "a", executor="serial")
    for p in sorted((tmp_path / "a" / sweep.POINTS).glob("*.json"))[:3]:
        p.unlink()      # as if interrupted
    csv, parquet = a.csv_path.read_bytes(), a.parquet_path.read_bytes()
    b = sweep.run_sweep("fmc-design", FMC_GRID, quick=True, out_dir=tmp_path / "a", executor="process", workers=2)
    assert (b.n_computed, b.n_reused) == (3, 3)
    assert b.csv_path.read_bytes() == csv and b.parquet_path.read_bytes() == parquet


def test_bad_grid_value_is_refused_before_any_point(tmp_path, capsys):
    code, _, err = _cli(["sweep", "fmc-design", "--quick", "--serial", "--no-progress", "--out", str(tmp_path / "s"),
                         "--grid", "n_angles=5,7.9"], capsys)
    assert code == 2 and "--grid" in _one_line(err) and "n_angles=7.9" in err
    assert not (tmp_path / "s" / sweep.POINTS).exists() or not list((tmp_path / "s" / sweep.POINTS).iterdir())


def test_large_grid_needs_yes(tmp_path, capsys):
    values = ",".join(str(n) for n in range(2, 2 + sweep.CONFIRM_POINTS + 1))
    code, _, err = _cli(["sweep", "fmc-design", "--quick", "--serial", "--no-progress", "--out", str(tmp_path / "s"),
                         "--grid", f"n_angles={values}"], capsys)
    line = _one_line(err)
    assert code == 2 and f"{sweep.CONFIRM_POINTS + 1} points to run" in line and "--yes" in line and "roughly" in line


@pytest.mark.parametrize("argv,fragment", [
    (["--workers", "0"], "workers=0"),
    (["--grid", "n_angles="], "--grid expects"),
    (["--grid", "supply_psig=1,2"], "not a parameter of fmc-design"),
    (["--grid", "n_angles=5", "--connect-timeout", "-1"], "--connect-timeout"),
    (["--grid", "n_angles=5", "--serial", "--scheduler", "tcp://x:1"], "exclude each other"),
])
def test_bad_sweep_options(argv, fragment, tmp_path, capsys):
    code, _, err = _cli(["sweep", "fmc-design", "--quick", "--no-progress", "--out", str(tmp_path / "s")] + argv, capsys)
    assert code == 2 and fragment in _one_line(err)


def test_unreachable_scheduler_is_one_line_within_the_timeout(tmp_path, capsys):
    t0 = time.perf_counter()
    code, _, err = _cli(["sweep", "fmc-design", "--quick", "--no-progress", "--out", str(tmp_path / "s"),
                         "--grid", "n_angles=5", "--scheduler", "tcp://127.0.0.1:9", "--connect-timeout", "1"], capsys)
    assert code == 2 and "no Dask scheduler answered within 1 s" in _one_line(err)
    assert time.perf_counter() - t0 < 10


def test_scheduler_without_workers_ends_the_sweep(tmp_path):
    distributed = pytest.importorskip("distributed")
    with distributed.LocalCluster(n_workers=0, processes=False, dashboard_address=None) as cluster:
        t0 = time.perf_counter()
        with pytest.raises(sweep.SweepAborted, match="no worker for 1.5 s"):
            sweep.run_sweep("fmc-design", {"n_angles": [5]}, quick=True, out_dir=tmp_path / "s", executor="dask",
                            scheduler=cluster.scheduler_address, worker_timeout_s=1.5)
        assert time.perf_counter() - t0 < 15


def test_a_dead_worker_does_not_lose_the_other_points(tmp_path):
    psutil = pytest.importorskip("psutil")
    me = psutil.Process()
    killed = []

    def killer():
        deadline = time.time() + 60
        while time.time() < deadline and not killed:
            try:
                servers = [c for c in me.children() if "forkserver" in " ".join(c.cmdline())]
                workers = [w for srv in servers for w in srv.children()]   # forked from the forkserver
                busy = [w for w in workers if w.cpu_percent(interval=0.2) > 20]
            except psutil.Error:
                continue
            if busy:
                busy[0].kill()
                killed.append(busy[0].pid)
    grid = {"model.spta.mechanics.timestep_s": [2e-4, 1.25e-4, 1e-4], "freqs_hz": [[35.0]], "signals": [["sine"]]}
    t = threading.Thread(target=killer, daemon=True)
    t.start()
    res = sweep.run_sweep("spta-open-loop", grid, quick=True, out_dir=tmp_path / "s", executor="process", workers=2)
    t.join(5)
    assert killed, "no worker was caught running"
    assert res.n_points == 3 and res.n_computed == 3


def _sweep_children_gone(sig, tmp_path):
    psutil = pytest.importorskip("psutil")
    p = _spawn(["sweep", "spta-open-loop", "--workers", "2", "--no-progress", "--out", str(tmp_path / "s"),
                "--grid", "model.spta.mechanics.timestep_s=1e-4,0.5e-4", "--grid", "supplies_psig=[30.0]"])
    proc = psutil.Process(p.pid)
    deadline = time.time() + 60
    kids = []
    while time.time() < deadline and len(kids) < 3 and p.poll() is None:   # the forkserver and two workers
        time.sleep(0.2)
        kids = proc.children(recursive=True)
    assert len(kids) >= 3, p.communicate()[1]
    time.sleep(0.5)
    p.send_signal(sig)
    _, err = p.communicate(timeout=30)
    gone, alive = psutil.wait_procs(kids, timeout=10)
    assert not alive, f"workers still running after {sig!r}: {[k.pid for k in alive]}"
    return p.returncode, err


@pytest.mark.parametrize("sig,code", [(signal.SIGTERM, 143), (signal.SIGKILL, -9)])
def test_killing_the_sweep_stops_its_workers(sig, code, tmp_path):
    rc, err = _sweep_children_gone(sig, tmp_path)
    assert rc == code
    if sig != signal.SIGKILL:
        assert "interrupted" in _one_line(err)


# ---------------------------------------------------------------------------------------------
# 6. Broken definitions


@pytest.fixture
def defs(tmp_path, monkeypatch):
    root = tmp_path / "experiments"
    shutil.copytree(resources.data_root("experiments"), root)
    real = resources.data_root
    monkeypatch.setattr(resources, "data_root", lambda folder: root if folder == "experiments" else real(folder))
    return root


BROKEN = [
    ("syntax", 'id = "fmc-design\n', "fmc-design.toml"),
    ("missing runner", 'id = "fmc-design"\ntitle = "t"\nthesis = "x"\n', "missing key 'runner'"),
    ("bad runner", 'id = "fmc-design"\ntitle = "t"\nthesis = "x"\nrunner = "no.such.module:run"\n[params]\nn = 1\n',
     None),
    ("bad value", None, "n_angles=7.5"),
    ("quick key", None, "[quick] key 'nope'"),
]


@pytest.mark.parametrize("kind,text,fragment", BROKEN, ids=[b[0] for b in BROKEN])
def test_a_broken_definition_is_listed_and_the_others_run(kind, text, fragment, defs, tmp_path, capsys):
    path = defs / "fmc-design.toml"
    if text is None:
        src = path.read_text()
        text = src.replace("n_angles = 61", "n_angles = 7.5") if kind == "bad value" else src + "nope = 1\n"
    path.write_text(text)
    code, out, err = _cli(["list"], capsys)
    assert code == 0 and not err
    lines = {ln.split()[0]: ln for ln in out.splitlines()}
    assert "BROKEN" in lines["fmc-design"] and len(lines) == len(list(defs.glob("*.toml")))
    if fragment:
        assert fragment in lines["fmc-design"]
    assert "BROKEN" not in lines["honeycomb-design"]
    code, _, err = _cli(["run", "fmc-design", "--quick", "--out", str(tmp_path / "b")], capsys)
    assert code == 2 and "is broken" in _one_line(err) and not (tmp_path / "b").exists()
    code, _, _ = _cli(["run", "honeycomb-design", "--quick", "--out", str(tmp_path / "h")], capsys)
    assert code == 0


def test_schema_choices_match_the_modules():
    from pammorph_mj.experiments.fixed_volume import SHAPES
    from pammorph_mj.physics.pneumatics import LAWS, LOSS_MODELS
    from pammorph_mj.physics.skin.laminate import TRANSVERSE_LAWS
    assert schemas.SHAPES == SHAPES and schemas.LOSS_MODELS == LOSS_MODELS
    assert schemas.ORIFICE_LAWS == LAWS and schemas.TRANSVERSE == TRANSVERSE_LAWS
    from pammorph_mj.models.cell import SKIN_MODELS
    assert schemas.SKIN_MODELS == SKIN_MODELS
    assert set(schemas.schemas()) == set(experiments.catalogue())
    for exp in experiments.catalogue().values():   # every parameter has an explicit spec
        assert set(exp.params) <= set(schemas.schema(exp.id).fields), exp.id


# ---------------------------------------------------------------------------------------------
# 7. Environment arguments


@pytest.fixture(scope="module")
def env():
    from pammorph_mj.sim.env import SpanTrackingEnv
    e = SpanTrackingEnv(episode_steps=3, control_dt_s=0.005)
    e.reset()
    return e


@pytest.mark.parametrize("action,fragment", [
    (np.array([1.0, 2.0]), "shape (2,)"), (np.zeros((1, 1)), "shape (1, 1)"), (np.zeros(0), "shape (0,)"),
    ("abc", "not a number"), (True, "not a voltage"), (np.array([np.nan]), "outside"), ([11.0], "outside"),
])
def test_env_refuses_a_bad_action(env, action, fragment):
    with pytest.raises(ParameterError, match=None) as info:
        env.step(action)
    assert fragment in str(info.value)


@pytest.mark.parametrize("kwargs,fragment", [
    ({"episode_steps": 0}, "episode_steps=0"), ({"episode_steps": 2.5}, "not an integer"),
    ({"episode_steps": True}, "not a number"), ({"control_dt_s": 0.0}, "control_dt_s=0.0"),
    ({"supply_kpa": 900.0}, "supply_kpa=900.0"), ({"target_min_strain": 0.9, "target_max_strain": 0.2}, "less than"),
    ({"seed": -1}, "seed=-1"), ({"target_max_strain": float("nan")}, "not finite"),
])
def test_env_refuses_bad_arguments(kwargs, fragment):
    from pammorph_mj.sim.env import SpanTrackingEnv
    with pytest.raises(ParameterError) as info:
        SpanTrackingEnv(**kwargs)
    assert fragment in str(info.value) and "SpanTrackingEnv" in str(info.value)


# ---------------------------------------------------------------------------------------------
# 8. Data files and CSV tables


def _grid_file(tmp_path, field, value):
    import tomllib
    src = resources.package_data("pam_spta.toml")
    doc = tomllib.loads(src.read_text())
    doc["grid"][field] = value
    lines = []
    for table, body in doc.items():
        lines.append(f"[{table}]")
        for k, v in body.items():
            lines.append(f"{k} = {json.dumps(v) if not isinstance(v, float) or np.isfinite(v) else repr(v)}")
    path = tmp_path / "pam.toml"
    path.write_text("\n".join(lines).replace("= true", "= true").replace("NaN", "nan"))
    return path


@settings(max_examples=30, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(field=st.sampled_from(["p_gauge_psi_min", "p_gauge_psi_max", "p_gauge_psi_step", "eps_min", "eps_max"]),
       value=st.one_of(st.booleans(), st.text(max_size=5), st.floats(-1e3, 1e3), st.integers(-100, 300)))
def test_pam_data_file_field_is_loaded_or_refused_naming_the_file(field, value, tmp_path_factory):
    from pammorph_mj.physics import pam
    path = _grid_file(tmp_path_factory.mktemp("pam"), field, value)
    try:
        data = pam.load_pam(path=path)
    except ParameterError as exc:
        assert "\n" not in str(exc) and str(path) in str(exc)
        return
    assert not isinstance(value, (bool, str))
    assert np.all(np.isfinite(data.table.force_n))


@pytest.mark.parametrize("cell,fragment", [("nan", "finite"), ("abc", "could not convert"), ("", "could not convert"),
                                           ("-5", ">= 0")])
def test_bad_cell_in_a_pam_csv_table_names_the_file(cell, fragment, tmp_path):
    from pammorph_mj.physics import pam
    table = pam.load_pam().table
    f, v = tmp_path / "force.csv", tmp_path / "volume.csv"
    table.to_csv(f, v)
    rows = f.read_text().splitlines()
    cells = rows[3].split(",")
    cells[4] = cell
    rows[3] = ",".join(cells)
    f.write_text("\n".join(rows) + "\n")
    with pytest.raises(ParameterError) as info:
        pam.PamTable.from_csv(f, v)
    assert str(f) in str(info.value) and fragment in str(info.value)


@pytest.mark.parametrize("field,value,fragment", [
    ("timestep_s", "true", "timestep_s=True is not a number"), ("timestep_s", '"abc"', "not a number"),
    ("max_settle_s", "nan", "not finite"), ("equilibrium_speed_m_s", "-1.0", "equilibrium_speed_m_s"),
])
def test_bad_field_in_cell_toml_names_the_file(field, value, fragment, tmp_path):
    import re
    from pammorph_mj.models import cell
    text = resources.package_data("cell.toml").read_text()
    text, n = re.subn(rf"^{field} = [^#\n]*", f"{field} = {value} ", text, count=1, flags=re.M)
    assert n == 1
    path = tmp_path / "cell.toml"
    path.write_text(text)
    with pytest.raises(ParameterError) as info:
        cell.load_params(path)
    assert fragment in str(info.value) and str(path) in str(info.value)


def test_parse_value_and_specs():
    assert inputs.parse_value("1e-3") == 1e-3 and inputs.parse_value("fmc1") == "fmc1"
    assert inputs.parse_value("[1, 2]") == [1, 2] and inputs.parse_value("true") is True
    with pytest.raises(ParameterError, match="empty value"):
        inputs.parse_value("  ")
    assert inputs.Num(0, 10).check(3, "x", "") == 3.0 and isinstance(inputs.Num(0, 10).check(3, "x", ""), float)
    with pytest.raises(ParameterError, match=r"x=11 is outside the allowed range; allowed: a finite number in \[0, 10\]"):
        inputs.Num(0, 10).check(11, "x", "")
