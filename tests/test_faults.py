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
import math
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
# A bound for what must end but may be slow on a loaded machine (writing a partial full run at
# load 15 takes ~80 s): generous, since the faults it guards against (hangs) are unbounded.
HANG_BOUND_S = 120.0
WRITE_BOUND_S = 600.0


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
    p.communicate(timeout=WRITE_BOUND_S)
    full = time.perf_counter() - t0
    rng = random.Random(13)
    seen = set()
    for i in range(6):
        n = 5 if i % 2 else 9
        p = _spawn(["run", "fmc-design", "--quick", "--out", str(out), "--set", f"n_angles={n}"])
        time.sleep(rng.uniform(0.55, 1.0) * full)    # most of the time goes into imports: aim late
        p.send_signal(signal.SIGKILL)
        p.communicate(timeout=HANG_BOUND_S)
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
    deadline = time.time() + WRITE_BOUND_S
    while time.time() < deadline and not list(tmp_path.glob(".o.tmp-*")):
        time.sleep(0.1)       # the output folder is taken just before the computation starts
    time.sleep(1.0)
    p.send_signal(sig)
    _, err = p.communicate(timeout=WRITE_BOUND_S)                # the partial results take a while to write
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
    line = _one_line(err)     # port 9 (discard) is closed here: refused at once; filtered: the timeout
    assert code == 2 and ("cannot connect" in line or "no answer within 1 s" in line)
    assert time.perf_counter() - t0 < HANG_BOUND_S


def test_scheduler_without_workers_ends_the_sweep(tmp_path):
    distributed = pytest.importorskip("distributed")
    with distributed.LocalCluster(n_workers=0, processes=False, dashboard_address=None) as cluster:
        t0 = time.perf_counter()
        with pytest.raises(sweep.SweepAborted, match="no worker for 1.5 s"):
            sweep.run_sweep("fmc-design", {"n_angles": [5]}, quick=True, out_dir=tmp_path / "s", executor="dask",
                            scheduler=cluster.scheduler_address, worker_timeout_s=1.5)
        assert time.perf_counter() - t0 < HANG_BOUND_S


def test_a_dead_worker_does_not_lose_the_other_points(tmp_path):
    psutil = pytest.importorskip("psutil")
    me = psutil.Process()
    killed = []

    def killer():
        deadline = time.time() + WRITE_BOUND_S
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
    deadline = time.time() + WRITE_BOUND_S
    kids = []
    while time.time() < deadline and len(kids) < 3 and p.poll() is None:   # the forkserver and two workers
        time.sleep(0.2)
        kids = proc.children(recursive=True)
    assert len(kids) >= 3, p.communicate()[1]
    time.sleep(0.5)
    p.send_signal(sig)
    _, err = p.communicate(timeout=HANG_BOUND_S)
    gone, alive = psutil.wait_procs(kids, timeout=HANG_BOUND_S)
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
    header, *rows = out.splitlines()          # the column heads, then one line an experiment
    assert header.split()[0] == "id"
    lines = {ln.split()[0]: ln for ln in rows}
    assert "BROKEN" in lines["fmc-design"] and len(lines) == len(list(defs.glob("*.toml")))
    if fragment:
        assert fragment in lines["fmc-design"]
    assert "BROKEN" not in lines["honeycomb-design"]
    code, _, err = _cli(["run", "fmc-design", "--quick", "--out", str(tmp_path / "b")], capsys)
    assert code == 2 and "is broken" in _one_line(err) and not (tmp_path / "b").exists()
    code, _, _ = _cli(["run", "honeycomb-design", "--quick", "--out", str(tmp_path / "h")], capsys)
    assert code == 0


def test_schema_choices_match_the_modules():
    from pammorph_mj.control.signals import SHAPES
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


# =============================================================================================
# Round two: no hang, no lost result, no override silently ignored (the classes below)
# =============================================================================================
# Timing: no assertion here depends on the machine's speed. Where a hang is the fault, the bound
# is a minute or more for a one-second timeout (a hang is unbounded), so a loaded machine passes.

def _fmc(out, *extra):
    return ["run", "fmc-design", "--quick", "--out", str(out), *extra]


def _lock_is_free(out: Path) -> bool:
    try:
        rundir.FolderLock(out).release()
        return True
    except ParameterError:
        return False


# ---------------------------------------------------------------------------------------------
# Writes that fail (a full disk) end cleanly

@pytest.mark.parametrize("writer", ["write_csv", "write_png", "write_summary", "write_rrd"])
def test_a_full_disk_while_writing_ends_in_one_line_and_keeps_the_previous_result(writer, tmp_path, capsys,
                                                                                   monkeypatch):
    import errno
    from pammorph_mj.output import recording
    out = tmp_path / "o"
    assert cli.main(_fmc(out)) == 0
    before = _snapshot(out)

    def full(*args, **kwargs):
        raise OSError(errno.ENOSPC, "No space left on device")
    monkeypatch.setattr(recording, writer, full)
    code, _, err = _cli(_fmc(out), capsys)
    line = _one_line(err)
    assert code == 1 and "No space left on device" in line and "unchanged" in line and "internal error" not in line
    assert _snapshot(out) == before
    _no_leftovers(out)
    assert _lock_is_free(out)


def test_an_enospc_in_the_recording_leaves_no_partial_file(tmp_path, monkeypatch):
    import errno
    from pammorph_mj.output import recording
    path = tmp_path / "r.rrd"
    real_open = open

    class Full:
        def __init__(self, *a, **k):
            self.fh = real_open(path, "wb")

        def __enter__(self):
            return self

        def __exit__(self, *exc):
            self.fh.close()

        def write(self, data):
            self.fh.write(data[:10])
            raise OSError(errno.ENOSPC, "No space left on device")
    monkeypatch.setattr("builtins.open", Full)
    with pytest.raises(OSError):
        recording._write_bytes(path, b"x" * 100)
    assert not path.exists()


def _tiny_fs_available() -> bool:
    if not shutil.which("unshare") or os.geteuid() != 0:
        return False
    probe = subprocess.run(["unshare", "-m", "sh", "-c", "mount -t tmpfs -o size=64k tmpfs /mnt"],
                           capture_output=True)
    return probe.returncode == 0


@pytest.mark.skipif(not _tiny_fs_available(), reason="needs root and unshare to mount a tmpfs privately")
@pytest.mark.parametrize("size_k", [100, 150, 200])
def test_a_tiny_file_system_ends_cleanly_no_hang_no_orphan_lock_released(size_k, tmp_path):
    """fmc-design's outputs are ~250 kB: a tmpfs of 100-200 kB (private mount namespace) fills
    while writing. One line, exit 1, nothing left but the (free) lock, no process left."""
    mnt = tmp_path / "tiny"
    mnt.mkdir()
    script = (f"mount -t tmpfs -o size={size_k}k tmpfs {mnt} && "
              f"{sys.executable} -m pammorph_mj.cli run fmc-design --quick --out {mnt}/out; rc=$?; "
              f"ls -A {mnt}; {sys.executable} -c \"import fcntl,os; fd=os.open('{mnt}/.out.lock', os.O_RDWR); "
              f"fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB); print('lock free')\"; exit $rc")
    p = subprocess.run(["unshare", "-m", "sh", "-c", script], cwd=REPO, env=ENV, capture_output=True, text=True,
                       timeout=HANG_BOUND_S * 3, preexec_fn=_sigint_default)
    line = _one_line(p.stderr)
    assert p.returncode == 1 and "No space left on device" in line
    assert p.stdout.split() == [".out.lock", "lock", "free"]
    assert "tiny" not in subprocess.run(["ps", "-eo", "args"], capture_output=True, text=True).stdout.replace(
        str(tmp_path), "")


def test_a_nearly_full_file_system_is_refused_before_computing(tmp_path, capsys, monkeypatch):
    real = os.statvfs

    def small(path):
        st = real(path)
        return os.statvfs_result((st.f_bsize, 1024, st.f_blocks, 10, 10, st.f_files, st.f_ffree, st.f_favail,
                                  st.f_flag, st.f_namemax))
    monkeypatch.setattr(os, "statvfs", small)
    monkeypatch.setattr(experiments.Experiment, "call", lambda *a, **k: pytest.fail("computed"))
    code, _, err = _cli(_fmc(tmp_path / "o"), capsys)
    assert code == 2 and "10 kB free" in _one_line(err) and "64 kB" in err
    assert not (tmp_path / "o").exists()


def test_the_space_check_counts_the_previous_result(tmp_path, monkeypatch):
    out = tmp_path / "o"
    out.mkdir()
    (out / "summary.json").write_text("{}")
    (out / "big.bin").write_bytes(b"0" * (300 * 1024))
    real = os.statvfs

    def free_200k(path):
        st = real(path)
        return os.statvfs_result((st.f_bsize, 1024, st.f_blocks, 200, 200, st.f_files, st.f_ffree, st.f_favail,
                                  st.f_flag, st.f_namemax))
    monkeypatch.setattr(os, "statvfs", free_200k)
    with pytest.raises(ParameterError, match="200 kB free; a run needs at least 300 kB"):
        rundir.check_out(out)


# ---------------------------------------------------------------------------------------------
# Durability: fsync of files and folders before the swap

def _fsynced(monkeypatch):
    synced = []
    real = os.fsync

    def spy(fd):
        synced.append(os.readlink(f"/proc/self/fd/{fd}"))
        return real(fd)
    monkeypatch.setattr(os, "fsync", spy)
    return synced


def test_commit_syncs_every_file_and_folder_before_the_swap_and_the_parent_after(tmp_path, monkeypatch):
    synced = _fsynced(monkeypatch)
    renames = []
    real_rename = os.rename
    monkeypatch.setattr(rundir, "_exchange", lambda a, b: False)
    monkeypatch.setattr(os, "rename", lambda a, b: (renames.append(len(synced)), real_rename(a, b))[1])
    with rundir.OutputFolder(tmp_path / "o") as folder:
        (folder.tmp / "sub").mkdir()
        (folder.tmp / "a.csv").write_text("1")
        (folder.tmp / "sub" / "b.png").write_bytes(b"2")
        tmp = str(folder.tmp)
        folder.commit()
    first = synced[:renames[0]]
    assert {f"{tmp}/a.csv", f"{tmp}/sub/b.png", f"{tmp}/sub", tmp} <= set(first)
    assert synced[-1] == str(tmp_path)          # the parent, after the rename


def test_write_atomic_syncs_the_file_and_its_folder(tmp_path, monkeypatch):
    synced = _fsynced(monkeypatch)
    rundir.write_atomic(tmp_path / "x.json", b"{}")
    assert any(p.startswith(str(tmp_path / ".x.json.")) for p in synced) and synced[-1] == str(tmp_path)


def test_write_atomic_leaves_no_tmp_on_a_failed_write(tmp_path, monkeypatch):
    import errno

    def full(fd):
        raise OSError(errno.ENOSPC, "No space left on device")
    monkeypatch.setattr(os, "fsync", full)
    with pytest.raises(OSError):
        rundir.write_atomic(tmp_path / "x.json", b"{}")
    assert list(tmp_path.iterdir()) == []


def test_the_run_all_report_on_a_full_disk_leaves_no_file(tmp_path, monkeypatch):
    # runs/report.rrd is encoded in memory and written in one piece: a full disk raises (the
    # run-all loop reports it) and leaves neither the report nor a temporary file
    import errno
    from pammorph_mj.output import blueprints

    report = blueprints.ReportRecording(tmp_path / blueprints.REPORT_RRD)

    def full(fd):
        raise OSError(errno.ENOSPC, "No space left on device")
    monkeypatch.setattr(os, "fsync", full)
    with pytest.raises(OSError):
        report.close()
    assert list(tmp_path.iterdir()) == []


def test_sweep_parquet_leaves_no_tmp_on_a_failed_write(tmp_path, monkeypatch):
    import errno
    import pyarrow.parquet as pq

    def full(table, where, **kw):
        Path(where).write_bytes(b"PAR")
        raise OSError(errno.ENOSPC, "No space left on device")
    monkeypatch.setattr(pq, "write_table", full)
    with pytest.raises(OSError):
        sweep._write_tables({"a": [1.0], "point_id": ["x"]}, tmp_path)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["sweep.csv"]


# ---------------------------------------------------------------------------------------------
# --out: the working folder, empty names, symbolic links, names too long

@pytest.mark.parametrize("given", [".", "", "..", "./"])
def test_out_that_is_the_working_folder_or_a_parent_is_refused(given, tmp_path, capsys, monkeypatch):
    work = tmp_path / "a" / "work"
    work.mkdir(parents=True)
    monkeypatch.chdir(work)
    monkeypatch.setattr(experiments.Experiment, "call", lambda *a, **k: pytest.fail("computed"))
    code, _, err = _cli(_fmc(given), capsys)
    assert code == 2 and "cannot be replaced by a run" in _one_line(err)
    assert work.is_dir() and list(work.iterdir()) == [] and Path(os.getcwd()) == work


def test_a_symlinked_out_stays_a_link_and_its_target_gets_the_result(tmp_path, capsys):
    target = tmp_path / "target"
    target.mkdir()
    link = tmp_path / "link"
    link.symlink_to(target)
    for _ in range(2):                       # a first run and a rerun over it
        code, _, _ = _cli(_fmc(link), capsys)
        assert code == 0
        assert link.is_symlink() and os.readlink(link) == str(target)
        assert (target / "summary.json").is_file()
    assert not [p for p in tmp_path.iterdir() if p.name.startswith(".link")]
    _no_leftovers(target)


def test_a_symlink_to_a_file_is_refused(tmp_path, capsys):
    (tmp_path / "f").write_text("x")
    (tmp_path / "link").symlink_to(tmp_path / "f")
    code, _, err = _cli(_fmc(tmp_path / "link"), capsys)
    assert code == 2 and "not a folder" in _one_line(err)
    assert (tmp_path / "f").read_text() == "x"


@pytest.mark.parametrize("n", [242, 300, 5000])
def test_an_out_name_too_long_for_the_file_system_is_exit_2(n, tmp_path, capsys):
    code, _, err = _cli(_fmc(tmp_path / ("a" * n)), capsys)
    line = _one_line(err)
    assert code == 2 and f"{n} bytes long" in line and "at most 241" in line and len(line) < 300


def test_an_out_name_that_fits_runs(tmp_path, capsys):
    code, _, _ = _cli(_fmc(tmp_path / ("a" * 241)), capsys)
    assert code == 0


# ---------------------------------------------------------------------------------------------
# --spawn: the viewer beside the interpreter, results on disk before it opens

def test_spawn_without_a_viewer_is_refused_before_computing(tmp_path, capsys, monkeypatch):
    from pammorph_mj.output import recording
    monkeypatch.setattr(recording, "find_viewer", lambda: None)
    monkeypatch.setattr(experiments.Experiment, "call", lambda *a, **k: pytest.fail("computed"))
    code, _, err = _cli(_fmc(tmp_path / "o", "--spawn"), capsys)
    assert code == 2 and "--spawn: no rerun viewer" in _one_line(err)
    assert not (tmp_path / "o").exists()


def test_spawn_opens_the_viewer_after_the_results_are_in_place(tmp_path, capsys, monkeypatch):
    from pammorph_mj.output import recording
    out = tmp_path / "o"
    seen = []

    def viewer(exe, rrd):
        seen.append((exe, rrd, rrd.is_file(), _summary(out)["complete"]))
    monkeypatch.setattr(recording, "find_viewer", lambda: Path("/opt/rerun"))
    monkeypatch.setattr(recording, "open_viewer", viewer)
    code, _, _ = _cli(_fmc(out, "--spawn"), capsys)
    assert code == 0 and seen == [(Path("/opt/rerun"), out / "recording.rrd", True, True)]


def test_the_viewer_is_found_beside_the_interpreter_without_path(tmp_path, monkeypatch):
    from pammorph_mj.output import recording
    exe = tmp_path / "venv" / "bin" / "rerun"
    exe.parent.mkdir(parents=True)
    exe.write_text("#!/bin/sh\n")
    exe.chmod(0o755)
    monkeypatch.setattr(sys, "executable", str(tmp_path / "venv" / "bin" / "python"))
    monkeypatch.setenv("PATH", "")
    assert recording.find_viewer() == exe


def test_the_viewer_falls_back_to_path_and_else_is_none(tmp_path, monkeypatch):
    from pammorph_mj.output import recording
    monkeypatch.setattr(sys, "executable", str(tmp_path / "nowhere" / "python"))
    monkeypatch.setenv("PATH", "")
    assert recording.find_viewer() is None
    (tmp_path / "bin").mkdir()
    exe = tmp_path / "bin" / "rerun"
    exe.write_text("#!/bin/sh\n")
    exe.chmod(0o755)
    monkeypatch.setenv("PATH", str(tmp_path / "bin"))
    assert recording.find_viewer() == exe


def test_the_viewer_process_is_started_on_the_written_file(tmp_path):
    from pammorph_mj.output import recording
    exe = tmp_path / "rerun"
    exe.write_text(f"#!/bin/sh\necho \"$@\" > {tmp_path}/args\n")
    exe.chmod(0o755)
    recording.open_viewer(exe, tmp_path / "recording.rrd").wait()
    assert (tmp_path / "args").read_text().strip() == str(tmp_path / "recording.rrd")


# ---------------------------------------------------------------------------------------------
# Dask schedulers: addresses, servers that are not Dask, closed ports, the timeout honoured

BAD_ADDRESSES = ["not-an-address", "tcp://host", "http://host:8786", "tcp://host:70000", "tcp://host:port",
                 "tcp://:8786"]


@pytest.mark.parametrize("addr", BAD_ADDRESSES)
def test_a_bad_scheduler_address_is_exit_2_for_sweep(addr, tmp_path, capsys):
    code, _, err = _cli(["sweep", "fmc-design", "--quick", "--no-progress", "--out", str(tmp_path / "s"),
                         "--grid", "n_angles=5", "--scheduler", addr], capsys)
    assert code == 2 and "--scheduler" in _one_line(err) and "internal error" not in err
    assert not (tmp_path / "s").exists()


def test_a_bad_scheduler_address_is_exit_2_for_cell_design(tmp_path, capsys, monkeypatch):
    monkeypatch.setattr(experiments.Experiment, "call", lambda *a, **k: pytest.fail("computed"))
    code, _, err = _cli(["run", "cell-design", "--quick", "--out", str(tmp_path / "o"),
                         "--scheduler", "not-an-address"], capsys)
    assert code == 2 and "is not a scheduler address" in _one_line(err)
    assert not (tmp_path / "o").exists()


@pytest.mark.parametrize("given,normal", [("tcp://127.0.0.1:8786", "tcp://127.0.0.1:8786"),
                                          ("localhost:8786", "tcp://localhost:8786"),
                                          ("tls://sched.example:443", "tls://sched.example:443"),
                                          ("tcp://[::1]:8786", "tcp://[::1]:8786"),
                                          ("inproc://192.0.2.2/2940/1", "inproc://192.0.2.2/2940/1")])
def test_good_scheduler_addresses_are_normalised(given, normal):
    from pammorph_mj.core import scheduler
    assert scheduler.check_address(given) == normal


class _FakeServer:
    """A TCP server on 127.0.0.1 that accepts and then never answers (``reply=None``) or
    answers with ``reply`` (another protocol, as an HTTP server would)."""

    def __init__(self, reply: bytes | None = None):
        import socket
        self.sock = socket.socket()
        self.sock.bind(("127.0.0.1", 0))
        self.sock.listen(8)
        self.port = self.sock.getsockname()[1]
        self.reply, self.conns = reply, []
        threading.Thread(target=self._serve, daemon=True).start()

    def _serve(self):
        while True:
            try:
                c, _ = self.sock.accept()
            except OSError:
                return
            self.conns.append(c)
            if self.reply is not None:
                try:
                    c.sendall(self.reply)
                except OSError:
                    pass

    def close(self):
        for c in self.conns:
            c.close()
        self.sock.close()


@pytest.mark.parametrize("reply", [None, b"HTTP/1.0 400 Bad Request\r\nServer: x\r\n\r\n<html>no</html>" * 4])
def test_a_server_that_is_not_dask_honours_the_connect_timeout(reply, tmp_path, capsys):
    pytest.importorskip("distributed")
    server = _FakeServer(reply)
    try:
        t0 = time.monotonic()
        code, _, err = _cli(["sweep", "fmc-design", "--quick", "--no-progress", "--out", str(tmp_path / "s"),
                             "--grid", "n_angles=5", "--scheduler", f"tcp://127.0.0.1:{server.port}",
                             "--connect-timeout", "1"], capsys)
        elapsed = time.monotonic() - t0
    finally:
        server.close()
    line = _one_line(err)
    assert code == 2 and f"127.0.0.1:{server.port}" in line and "nothing was run" in line
    assert "MemoryError" not in line or "not a Dask scheduler" in line
    assert elapsed < HANG_BOUND_S
    assert not (tmp_path / "s" / sweep.POINTS).exists()


def test_a_closed_port_is_exit_2_for_sweep_and_cell_design_alike(tmp_path, capsys):
    import socket
    s = socket.socket()
    s.bind(("127.0.0.1", 0))
    port = s.getsockname()[1]
    s.close()                                            # nothing listens there now
    addr = f"tcp://127.0.0.1:{port}"
    c1, _, e1 = _cli(["sweep", "fmc-design", "--quick", "--no-progress", "--out", str(tmp_path / "s"),
                      "--grid", "n_angles=5", "--scheduler", addr], capsys)
    c2, _, e2 = _cli(["run", "cell-design", "--quick", "--out", str(tmp_path / "o"), "--scheduler", addr], capsys)
    assert c1 == c2 == 2
    assert "cannot connect" in _one_line(e1) and "cannot connect" in _one_line(e2)
    assert not (tmp_path / "o").exists()


def test_connect_waits_at_most_its_timeout_plus_grace(monkeypatch):
    from pammorph_mj.core import scheduler
    server = _FakeServer(None)
    joined = []
    real_join = threading.Thread.join

    def join(self, timeout=None):
        joined.append(timeout)
        return real_join(self, timeout)
    monkeypatch.setattr(threading.Thread, "join", join)
    try:
        with pytest.raises(ParameterError, match="no Dask scheduler handshake came within 0.5 s"):
            scheduler.connect(f"tcp://127.0.0.1:{server.port}", 0.5)
    finally:
        server.close()
    assert joined and joined[0] <= 0.5 + scheduler.GRACE_S


# ---------------------------------------------------------------------------------------------
# Limits first: the sweep's and cell-design's size guards, in time independent of the grid

@pytest.mark.parametrize("axes", [[100, 100], [100, 100, 90]])        # 10k and 900k points
def test_the_size_guard_refuses_before_any_point_is_expanded(axes, tmp_path, capsys, monkeypatch):
    monkeypatch.setattr(sweep, "grid_points", lambda grid: pytest.fail("expanded"))
    monkeypatch.setattr(sweep, "_resolve_points", lambda *a, **k: pytest.fail("resolved"))
    keys = ["n_angles", "angle_max_deg", "model.materials.elastomer.v330_ca35.modulus_kpa"]
    argv = ["sweep", "fmc-design", "--quick", "--no-progress", "--serial", "--out", str(tmp_path / "s")]
    for key, n in zip(keys, axes):
        argv += ["--grid", f"{key}=" + ",".join(str(3 + i) for i in range(n))]
    code, _, err = _cli(argv, capsys)
    assert code == 2 and f"{math.prod(axes)} in the grid" in _one_line(err) and "--yes" in err
    assert not (tmp_path / "s").exists()


def test_the_first_size_check_counts_stored_point_files(tmp_path):
    pts = tmp_path / sweep.POINTS
    pts.mkdir()
    for i in range(10):
        (pts / f"{i:016x}.json").write_text("{}")
    grid = {"n_angles": list(range(3, 3 + 70))}
    sweep._check_size_first("fmc-design", True, grid, pts, 64, "serial", None)       # 70 - 10 <= 64: deferred
    with pytest.raises(ParameterError, match="points to run"):
        sweep._check_size_first("fmc-design", True, grid, tmp_path / "none", 64, "serial", None)


@pytest.mark.parametrize("sets", [["pop_size=1000", "n_gen=1000"], ["pop_size=100", "n_gen=10"]])
def test_cell_design_refuses_a_large_study_before_any_evaluation(sets, tmp_path, capsys, monkeypatch):
    from pammorph_mj.experiments import cell_design
    monkeypatch.setattr(cell_design, "thesis_design", lambda space: pytest.fail("evaluated"))
    argv = ["run", "cell-design", "--quick", "--out", str(tmp_path / "o")]
    for s in sets:
        argv += ["--set", s]
    code, _, err = _cli(argv, capsys)
    assert code == 2 and "more than max_evaluations=600: add --yes" in _one_line(err)
    assert not (tmp_path / "o").exists()


def test_cell_design_yes_lifts_the_limit_and_is_refused_elsewhere(tmp_path, capsys):
    from pammorph_mj.experiments import cell_design
    space = cell_design.load_design()
    params = experiments.get("cell-design").parameter_set(True, {"pop_size": 1000, "n_gen": 1000, "sensitivity": True,
                                                                 "workers": 2, "max_evaluations": 0})
    cell_design._check_size(space, params)                               # 0: no limit
    n = cell_design.n_evaluations(space, params)
    assert n == 1 + 1000 * 1000 + sum(len(v.choices) - 1 if v.categorical else 2 for v in space.variables)
    code, _, err = _cli(_fmc(tmp_path / "o", "--yes"), capsys)
    assert code == 2 and "--yes: fmc-design has no size limit" in _one_line(err)


# ---------------------------------------------------------------------------------------------
# Options that do nothing are refused

@pytest.mark.parametrize("argv,fragment", [
    (["--serial", "--workers", "2"], "--workers 2: sizes the local process pool; --serial uses none"),
    (["--scheduler", "tcp://127.0.0.1:1", "--workers", "2"], "--scheduler uses none"),
    (["--connect-timeout", "3"], "--connect-timeout: applies to a Dask scheduler only"),
    (["--worker-timeout", "3"], "--worker-timeout: applies to a Dask scheduler only"),
])
def test_a_sweep_option_that_would_do_nothing_is_refused(argv, fragment, tmp_path, capsys):
    code, _, err = _cli(["sweep", "fmc-design", "--quick", "--no-progress", "--out", str(tmp_path / "s"),
                         "--grid", "n_angles=5"] + argv, capsys)
    assert code == 2 and fragment in _one_line(err)


def test_run_workers_and_scheduler_together_are_refused(tmp_path, capsys):
    code, _, err = _cli(["run", "cell-design", "--quick", "--out", str(tmp_path / "o"), "--workers", "2",
                         "--scheduler", "tcp://127.0.0.1:1"], capsys)
    assert code == 2 and "give one of them" in _one_line(err)


@pytest.mark.parametrize("key", ["model.xframe.numerics.timestep_s=2e-4", "model.spta.mechanics.timestep_s=2e-4",
                                 "model.cell.mechanism.efficiency=0.9"])
def test_an_override_of_a_model_file_the_experiment_does_not_read_is_refused(key, tmp_path, capsys):
    stem = key.split(".")[1]
    code, _, err = _cli(_fmc(tmp_path / "o", "--set", key), capsys)
    assert code == 2 and f"fmc-design does not read model file {stem}" in _one_line(err)
    assert not (tmp_path / "o").exists()


def test_a_key_declared_unused_is_refused_and_a_model_that_uses_it_lifts_that():
    from pammorph_mj.core import overrides
    from pammorph_mj.models import cell, xframe
    key = {"model.xframe.numerics.timestep_s": 2e-4}
    with overrides.applied(key) as read:
        cell.build_spec(cell.load_params())                       # the cell takes its own step
    assert read.marks["xframe"]["numerics.timestep_s"] is False
    assert "cell-static does not use [numerics] timestep_s of model file xframe" in \
        overrides.unread("cell-static", key, read)
    for used in ("model.xframe.numerics.hinge_damping_nms_rad", "model.xframe.pam.geometry.braid_angle_deg"):
        assert overrides.unread("cell-static", {used: 1.0}, read) is None     # those the cell does use
    with overrides.applied(key) as read:
        cell.build_spec(cell.load_params())
        xframe.build_model(xframe.load_params())                  # the bench model uses it
    assert overrides.unread("x", key, read) is None


def test_a_sweep_over_an_unread_override_fails_its_points_naming_it(tmp_path):
    with pytest.raises(sweep.SweepIncomplete, match="fmc-design does not read model file xframe"):
        sweep.run_sweep("fmc-design", {"model.xframe.numerics.timestep_s": [1e-4, 2e-4]}, quick=True,
                        out_dir=tmp_path / "s", executor="serial")


# ---------------------------------------------------------------------------------------------
# cell-design: cache records prove their content; the evaluation settings are checked first

def _evaluator(tmp_path, monkeypatch):
    from pammorph_mj.experiments import cell_design
    calls = []

    def fake_map(self, designs):
        calls.extend(designs)
        return [{"design": d, "objectives": {"a": float(d["x"])}, "feasible": True} for d in designs]
    monkeypatch.setattr(cell_design.Evaluator, "_map", fake_map)
    return cell_design.Evaluator({"s": 1}, tmp_path / "cache"), calls


def test_an_intact_cache_record_is_reused(tmp_path, monkeypatch):
    ev, calls = _evaluator(tmp_path, monkeypatch)
    first = ev([{"x": 1.0}])
    again = ev([{"x": 1.0}])
    assert len(calls) == 1 and again == first and (ev.n_computed, ev.n_reused) == (1, 1)
    assert "digest" not in again[0]


@pytest.mark.parametrize("edit", ["objective", "digest", "no-digest", "truncate"])
def test_an_edited_cache_record_is_recomputed(edit, tmp_path, monkeypatch):
    ev, calls = _evaluator(tmp_path, monkeypatch)
    ev([{"x": 1.0}])
    (path,) = (tmp_path / "cache").glob("*.json")
    rec = json.loads(path.read_text())
    if edit == "objective":
        rec["objectives"]["a"] = -99.0
    elif edit == "digest":
        rec["digest"] = "0" * 64
    else:
        rec.pop("digest")
    path.write_text(path.read_text()[:20] if edit == "truncate" else json.dumps(rec))
    out = ev([{"x": 1.0}])
    assert len(calls) == 2 and out[0]["objectives"]["a"] == 1.0 and ev.n_reused == 0


def test_an_unwritable_cache_dir_is_exit_2_before_any_evaluation(tmp_path, capsys, monkeypatch):
    from pammorph_mj.experiments import cell_design
    (tmp_path / "afile").write_text("x")
    monkeypatch.setattr(cell_design, "thesis_design", lambda space: pytest.fail("evaluated"))
    code, _, err = _cli(["run", "cell-design", "--quick", "--out", str(tmp_path / "o"),
                         "--set", f"cache_dir={tmp_path / 'afile' / 'cache'}"], capsys)
    assert code == 2 and "cache_dir=" in _one_line(err) and "cannot write there" in err
    assert not (tmp_path / "o").exists()


@pytest.mark.parametrize("key,value,fragment", [
    ("n_gains", "1", "n_gains=1 is outside the allowed range; allowed: an integer in [2, 200]"),
    ("n_gains", "-3", "n_gains=-3"),
    ("relative_step", "0", "relative_step=0.0 is outside the allowed range; allowed: a finite number in (0, 0.5]"),
    ("cycles", "0", "cycles=0"),
    ("refine", "-1", "refine=-1"),
    ("sample_hz", "0", "sample_hz=0.0"),
])
def test_design_evaluation_settings_are_checked_before_computing(key, value, fragment, tmp_path, capsys,
                                                                  monkeypatch):
    from pammorph_mj.experiments import cell_design
    monkeypatch.setattr(cell_design, "thesis_design", lambda space: pytest.fail("evaluated"))
    code, _, err = _cli(["run", "cell-design", "--quick", "--out", str(tmp_path / "o"),
                         "--set", f"model.design.evaluation.{key}={value}"], capsys)
    line = _one_line(err)
    assert code == 2 and fragment in line
    assert f"--set model.design.evaluation.{key} (design.toml [evaluation])" in line
    assert not (tmp_path / "o").exists()


# ---------------------------------------------------------------------------------------------
# Bad input that was an internal error: integers past Python's digit limit

BIG = "9" * 5000


@pytest.mark.parametrize("argv,fragment", [
    (["run", "fmc-design", "--quick", "--set", f"n_angles={BIG}"], "--set n_angles: a number of 5000 digits"),
    (["run", "fmc-design", "--quick", "--set", f"model.materials.elastomer.v330_ca35.modulus_kpa={BIG}"],
     "a number of 5000 digits"),
    (["sweep", "fmc-design", "--quick", "--no-progress", "--grid", f"n_angles=5,{BIG}"], "more than 4300 digits"),
])
def test_a_5000_digit_integer_is_exit_2_in_one_line(argv, fragment, tmp_path, capsys):
    code, _, err = _cli(argv + ["--out", str(tmp_path / "o")], capsys)
    line = _one_line(err)
    assert code == 2 and fragment in line and len(line) < 300


def test_a_5000_digit_integer_in_a_model_parameters_file_is_exit_2(tmp_path, capsys):
    path = tmp_path / "s.json"
    path.write_text('{"model_parameters": {"materials": {"x": ' + BIG + "}}}")
    code, _, err = _cli(_fmc(tmp_path / "o", "--model-parameters", str(path)), capsys)
    line = _one_line(err)
    assert code == 2 and "--model-parameters" in line and "cannot read it as JSON" in line and len(line) < 400


def test_a_huge_integer_in_a_spec_refusal_prints_in_one_line():
    with pytest.raises(ParameterError, match="more than 4300 digits"):
        inputs.Num(0, 10, integer=True).check(int(BIG[:4000]) ** 2, "n", "")


# ---------------------------------------------------------------------------------------------
# Refusals that fit on one line: option, file, section, key, the user's unit

@pytest.fixture(scope="module")
def record(tmp_path_factory):
    out = tmp_path_factory.mktemp("rec") / "out"
    assert cli.main(["run", "fmc-design", "--quick", "--out", str(out)]) == 0
    return json.loads((out / "summary.json").read_text())


def _write_record(tmp_path, doc, edit):
    import copy
    doc = copy.deepcopy(doc)
    edit(doc["model_parameters"])
    path = tmp_path / "summary.json"
    path.write_text(json.dumps(doc))
    return path


def test_a_model_parameters_refusal_names_the_option_file_section_key_and_unit(record, tmp_path, capsys):
    def bad(mp):
        mp["materials"]["elastomer"]["v330_ca35"]["modulus_kpa"] = -5
    path = _write_record(tmp_path, record, bad)
    code, _, err = _cli(_fmc(tmp_path / "o", "--model-parameters", str(path)), capsys)
    line = _one_line(err)
    assert code == 2 and len(line) < 400
    assert line.startswith(f"pammorph: --model-parameters {path} model.materials.elastomer.v330_ca35.modulus_kpa=-5")
    assert "skin/materials.toml [elastomer.v330_ca35] modulus_kpa" in line
    assert "modulus_kpa=-5 is outside the allowed range [1, 1e+09] kPa" in line
    assert "--set" not in line


def test_a_set_refusal_is_in_the_users_unit(tmp_path, capsys):
    code, _, err = _cli(_fmc(tmp_path / "o", "--set", "model.materials.elastomer.v330_ca35.modulus_kpa=-5"), capsys)
    line = _one_line(err)
    assert code == 2 and line.startswith("pammorph: --set model.materials.elastomer.v330_ca35.modulus_kpa=-5 (")
    assert "kPa" in line and "5000" not in line


@pytest.mark.parametrize("what", ["table", "key"])
def test_a_record_with_a_deleted_table_or_key_is_refused(what, record, tmp_path, capsys):
    def delete(mp):
        if what == "table":
            del mp["materials"]["adhesive"]
        else:
            del mp["materials"]["elastomer"]["v330_ca35"]["modulus_kpa"]
    path = _write_record(tmp_path, record, delete)
    code, _, err = _cli(_fmc(tmp_path / "o", "--model-parameters", str(path)), capsys)
    line = _one_line(err)
    assert code == 2 and f"--model-parameters {path}: the record of skin/materials.toml" in line
    assert ("'adhesive'" if what == "table" else "'modulus_kpa'") in line


def test_an_intact_record_reruns(record, tmp_path, capsys):
    path = _write_record(tmp_path, record, lambda mp: None)
    code, _, _ = _cli(_fmc(tmp_path / "o", "--model-parameters", str(path)), capsys)
    assert code == 0


@pytest.mark.parametrize("value,fragment", [
    ("25000", "altitude_m=25000.0 is outside the allowed range [-500, 20000]"),
    ("20000", "the wing cannot fly 18 m/s at 20000 m"),
])
def test_an_altitude_refusal_names_the_option_and_the_file_before_computing(value, fragment):
    exp = experiments.get("aero-loads")
    with pytest.raises(ParameterError) as info:
        exp.resolve(True, {"model.aero.cruise.altitude_m": float(value)})
    msg = str(info.value)
    assert msg.startswith("--set model.aero.cruise.altitude_m=") and "data/aero.toml [cruise] altitude_m" in msg
    assert fragment in msg and "\n" not in msg


def test_an_unknown_airfoil_is_one_line_without_a_warning(capsys, recwarn):
    exp = experiments.get("span-morphing")
    with pytest.raises(ParameterError, match=r"--set model.aero.section.airfoil='naca9999x' .*no coordinates"):
        exp.resolve(True, {"model.aero.section.airfoil": "naca9999x"})
    assert not [w for w in recwarn if "aerosandbox" in str(w.filename).lower() or "Airfoil" in str(w.message)]
    assert capsys.readouterr().err == ""


# ---------------------------------------------------------------------------------------------
# Aero extremes

def test_a_flight_condition_past_stall_is_refused_naming_the_speed_it_needs():
    from pammorph_mj.physics.aero import wing
    from pammorph_mj.physics.aero.atmosphere import FlightCondition
    params = wing.load_params()
    params.check_flyable(FlightCondition(300.0, 18.0, 1.0), "cruise")           # the data's cruise flies
    with pytest.raises(ParameterError, match=r"pullup: the wing cannot fly 10 m/s .* CL = [0-9.]+ .* >= [0-9.]+ m/s"):
        params.check_flyable(FlightCondition(300.0, 10.0, 3.0), "pullup")


@pytest.mark.parametrize("speed,flagged", [(18.0, False), (100.0, False), (110.0, True), (150.0, True)])
def test_compressibility_is_flagged_past_mach_0_3(speed, flagged):
    from pammorph_mj.experiments import aero_loads
    from pammorph_mj.physics.aero.atmosphere import FlightCondition
    fl = FlightCondition(300.0, speed, 1.0)
    notes = aero_loads.compressibility_notes({"cruise": fl})
    assert bool(notes) == (fl.mach > 0.3) == flagged
    if flagged:
        assert f"Mach {fl.mach:.2f}" in notes[0] and "Prandtl-Glauert" in notes[0]


def test_span_morphing_notes_follow_the_data_not_a_fixed_text():
    from pammorph_mj.core import overrides
    from pammorph_mj.experiments import span_morphing
    with overrides.applied({"model.aero.cruise.airspeed_m_s": 150.0}):
        text = " ".join(span_morphing._notes("thin"))
    assert "150 m/s at 300 m (Mach 0.44" in text and "18 m/s" not in text and "indicative" in text


# ---------------------------------------------------------------------------------------------
# Failure state: a batch divergence reports the simulation that diverged

_TOY = """
<mujoco model="toy">
  <option timestep="0.001"/>
  <worldbody><body name="m"><joint name="x" type="slide" axis="1 0 0" stiffness="2000" damping="20"/>
    <geom type="box" size="0.02 0.02 0.02" mass="1"/></body></worldbody>
  <actuator><cylinder name="c" joint="x" timeconst="0.02" area="2" ctrlrange="0 10"/></actuator>
</mujoco>
"""


class _Toy:
    default_control_dt_s = 0.005
    valve_actuators = (0,)

    def __init__(self, model, limit):
        self.model, self.limit = model, limit
        self.channels = {"x_m": lambda v: v.qpos[..., 0]}

    def measurement(self, view):
        return view.qpos[..., 0]

    def check(self, view):
        return "x beyond the limit" if np.any(np.abs(view.qpos[..., 0]) > self.limit) else None

    def failure_state(self, view):
        return {"x_m": float(np.ravel(view.qpos[..., 0])[0])}


@pytest.mark.parametrize("bad", [0, 2, 3])
def test_a_batch_divergence_reports_the_simulation_that_diverged(bad):
    import mujoco
    from pammorph_mj.sim import loop
    model = mujoco.MjModel.from_xml_string(_TOY)
    volts = [1.0, 1.0, 1.0, 1.0]
    volts[bad] = 10.0                                    # only this one passes the limit
    batch = mujoco.batch.Batch(model, 4, nthread=1)
    with pytest.raises(SimulationDiverged) as info:
        loop.run_batch(_Toy(model, 0.003), batch, 1.0, [lambda t, v=v: v for v in volts])
    state = info.value.state
    assert state["simulation"] == bad and abs(state["x_m"]) > 0.003


# ---------------------------------------------------------------------------------------------
# view with a DISPLAY but no X server

def test_view_on_a_display_without_a_server_is_one_line_exit_2(capsys, monkeypatch):
    pytest.importorskip("glfw")
    monkeypatch.setenv("DISPLAY", ":99")
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    code, _, err = _cli(["view", "spta"], capsys)
    line = _one_line(err)
    assert code == 2 and "view cannot open a window on DISPLAY=:99" in line and "GLFWError" not in err


def test_a_simulation_past_its_own_end_cannot_fail_the_batch():
    """Simulation 0 ends (10 ms) before it would pass the limit; the batch steps it on to the
    longest duration, but its later state is no failure and its history equals a single run."""
    import mujoco
    from pammorph_mj.sim import loop
    model = mujoco.MjModel.from_xml_string(_TOY)
    plant = _Toy(model, 0.003)
    sigs = [lambda t: 10.0, lambda t: 1.0]
    hs = loop.run_batch(plant, mujoco.batch.Batch(model, 2, nthread=1), np.array([0.01, 0.2]), sigs)
    single = loop.run(plant, mujoco.MjData(model), 0.01, sigs[0])
    np.testing.assert_array_equal(hs[0].x_m, single.x_m)
    assert len(hs[1]) == 201 and np.all(np.abs(hs[0].x_m) <= 0.003)
    with pytest.raises(SimulationDiverged) as info:                # run longer, it does fail, as itself
        loop.run_batch(plant, mujoco.batch.Batch(model, 2, nthread=1), np.array([0.2, 0.2]), sigs)
    assert info.value.state["simulation"] == 0


# ---------------------------------------------------------------------------------------------
# The quick SPTA step (2e-4 s): spta-open-loop --quick --set cycles=1 diverged. Cause: its 35 Hz
# cases (4 cycles, 0.114 s) share a batch with the 7 Hz ones (0.143 s); the batch steps them on
# past their end, and the 35 Hz sine's compression peak there crossed the PAM table's top
# (859.7 kPa), failing every case. The chamber above the supply is the PAM's compression with
# the valve near its deadband (air leaving, volume falling), at both steps.

def _spta_quick_cases():
    from pammorph_mj.experiments import spta_open_loop as so
    return so._cases(experiments.get("spta-open-loop").parameter_set(True, {"cycles": 1}))


def test_the_quick_spta_batch_with_one_cycle_does_not_diverge_and_equals_single_runs():
    from pammorph_mj.core import overrides
    from pammorph_mj.core.units import psig_to_pa
    from pammorph_mj.sim import batch as batch_mod, coupling
    combos, durations, signals = _spta_quick_cases()
    assert len(set(durations)) == 2                      # a batch with two durations: the failing shape
    with overrides.applied({"model.spta.mechanics.timestep_s": 2e-4}):
        b = batch_mod.SptaBatch(len(combos), psig_to_pa(90.0), physics_dt_s=2e-4)
        b.reset()
        hs = b.run(np.array(durations), signals, record_every=2)
        for k in (0, len(combos) - 1):
            sim = coupling.SptaSimulation(psig_to_pa(90.0), physics_dt_s=2e-4)
            sim.reset()
            np.testing.assert_array_equal(hs[k].p_pa, sim.run(durations[k], signals[k], record_every=2).p_pa)
    assert all(h.complete for h in hs)


def test_the_chamber_above_the_supply_is_compression_not_the_valve():
    from pammorph_mj.core.units import psig_to_pa
    from pammorph_mj.control.signals import valve_signal
    from pammorph_mj.sim import coupling
    supply = psig_to_pa(90.0)
    peaks = {}
    for dt in (1e-4, 2e-4):
        sim = coupling.SptaSimulation(supply, physics_dt_s=dt)
        sim.reset()
        h = sim.run(4 / 35.0, lambda t: float(valve_signal("sine", 35.0, 4.8, np.asarray(t))))
        above = h.p_pa > supply
        first, i = int(np.flatnonzero(above)[0]), int(np.argmax(h.p_pa))
        assert i > first
        assert np.sum(h.mdot_pam_kg_s[first:i + 1]) < 0.0       # from the supply to the peak, air left
        assert h.volume_m3[i] < 0.95 * h.volume_m3[first]       # while the PAM was compressed > 5 %
        peaks[dt] = float(h.p_pa.max())
    assert peaks[2e-4] == pytest.approx(peaks[1e-4], rel=0.02)   # the quick step's peak: converged
