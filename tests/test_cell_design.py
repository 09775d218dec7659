"""cell-design: NSGA-II over the reduced cell's design variables (issue 14).

The optimiser runs on a small budget over a design space narrowed through model parameters
(``model.design.variables.*``), so that a few evaluations hold feasible designs; the checks are
properties of the result: non-dominated, feasible, reproducible across executors and resumable.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from pammorph_mj import experiments
from pammorph_mj.experiments import cell_design as cd

NARROW = {   # Skin #1 (adhesive SF > 2), stringers thick enough for 2.5 mm, PAMs that fit the span
    "model.design.variables.skin.choices": ["skin1"],
    "model.design.variables.stringer_diameter_mm.lo": 4.7,
    "model.design.variables.pam_active_length_in.hi": 8.0,
    "model.design.variables.bay_length_in.lo": 3.5,
    "pop_size": 4, "n_gen": 2, "sensitivity": False,
}


def test_non_dominated_against_brute_force():
    rng = np.random.default_rng(3)
    F = rng.random((40, 3))
    F[5] = F[7]                                   # a duplicate is kept once
    mask = cd.non_dominated(F)
    for i in range(len(F)):
        dominated = any(np.all(F[j] <= F[i]) and np.any(F[j] < F[i]) for j in range(len(F)) if j != i)
        if dominated:
            assert not mask[i]
    assert mask[5] != mask[7] or not mask[5]
    assert cd.non_dominated(np.array([[1.0, 2.0], [2.0, 1.0], [2.0, 2.0]])).tolist() == [True, True, False]


def test_thesis_design_is_the_data_files_and_its_overrides_are_identity():
    space = cd.load_design()
    base = cd.thesis_design(space)
    assert base["start_angle_deg"] == 18.0 and base["pam_active_length_in"] == 9.0 and base["skin"] == "skin2"
    ov = cd.design_overrides(space, base)
    assert ov["model.xframe.geometry.active_length_full_in"] == 7.0      # bay length + the 3.5 in stroke
    assert ov["model.skins.skin.cell_skin.fmc"] == "fmc2"                 # Skin #2 as the cell skin


def _study(tmp_path, name, **extra):
    params = {**NARROW, "cache_dir": str(tmp_path / name), **extra}
    return experiments.get("cell-design").run(quick=True, overrides=params)


@pytest.fixture(scope="module")
def studies(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("design")
    serial = _study(tmp, "serial")
    distributed = pytest.importorskip("distributed")
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None) as lc:
        dask = _study(tmp, "dask", scheduler=lc.scheduler_address)
    resumed = _study(tmp, "serial")
    return serial, dask, resumed


def test_small_budget_returns_a_feasible_non_dominated_set(studies):
    serial, _, _ = studies
    s = serial.summary
    assert s["n_evaluations"] >= 1 + NARROW["pop_size"] * NARROW["n_gen"] - 1
    assert s["pareto"], "no feasible design in the narrowed space"
    evals = serial.table("evaluations").columns
    feasible = evals["feasible"] == 1.0
    F_all = np.column_stack([evals[o] for o in cd.OBJECTIVES])[feasible]
    for member in s["pareto"]:
        f = np.array([member["objectives"][o] for o in cd.OBJECTIVES])
        assert all(member["constraints"][c] <= 0.0 for c in cd.CONSTRAINTS)          # constraints honoured
        assert member["design"]["skin"] == "skin1" and member["design"]["stringer_diameter_mm"] >= 4.7
        dominated = np.all(F_all <= f, axis=1) & np.any(F_all < f, axis=1)
        assert not dominated.any()                                                   # non-dominated
    assert s["best_supply_kpa_for_100pct"] == min(m["objectives"]["supply_kpa_for_100pct"] for m in s["pareto"])
    th = s["thesis_design"]
    assert not th["feasible"] and th["extra"]["centre_deflection_mm"] > 2.5   # the model: Skin #2 sags 3.6 mm
    assert math.isfinite(th["objectives"]["tracking_rms_strain"]) and th["extra"]["tuning"] == "zn"
    # each best design also ran through cell-static as its own result, with its model parameters
    for name, child in serial.children.items():
        assert child.experiment_id == "cell-static" and name.startswith("best_")
        design = s["best_per_objective"][name[len("best_"):]]["design"]
        assert child.summary["model_parameters"]["xframe"]["geometry"]["start_angle_deg"] == design["start_angle_deg"]


def test_serial_and_dask_give_identical_tables_and_a_rerun_resumes(studies):
    serial, dask, resumed = studies
    for name in ("evaluations", "pareto", "thesis_design"):
        a, b, c = (r.table(name).columns for r in (serial, dask, resumed))
        assert list(a) == list(b) == list(c)
        for col in a:
            np.testing.assert_array_equal(a[col], b[col], err_msg=f"{name}.{col}")
            np.testing.assert_array_equal(a[col], c[col], err_msg=f"{name}.{col}")
    assert dask.summary["n_computed"] == serial.summary["n_computed"] > 0
    assert resumed.summary["n_computed"] == 0 and resumed.summary["n_reused_from_cache"] > 0
