"""The three skin design experiments run in quick mode and report what the catalogue promises."""

import json
import math

import pytest

from pammorph_mj import cli
from pammorph_mj.experiments import get
from pammorph_mj.output.results import ExperimentResult

ANGLES = ("0", "10", "20")


@pytest.fixture(scope="module")
def results():
    return {eid: get(eid).run(quick=True) for eid in ("fmc-design", "honeycomb-design", "skin-in-plane")}


def test_each_returns_a_result_with_tables_and_figures(results):
    for eid, res in results.items():
        assert isinstance(res, ExperimentResult) and res.experiment_id == eid
        assert res.tables and res.figures


def test_fmc_design_summary(results):
    s = results["fmc-design"].summary
    for key in ("e2_over_em", "nu21"):
        for law in ("eq19", "eq27"):
            assert set(s[key][law]) == set(ANGLES)
            assert all(math.isfinite(v) for v in s[key][law].values())
    # Fig. 54a: Eq. 27 below the matrix at 0 deg, Eq. 19 at or above its lower bound
    assert s["e2_over_em"]["eq27"]["0"] < 1.0 <= s["e2_over_em"]["eq19"]["0"]
    # the quick grid's table holds both laws at every angle
    t = results["fmc-design"].table("fig54")
    assert len(t) == 7 and t.columns["angle_deg"][0] == 0.0


def test_honeycomb_design_summary(results):
    s = results["honeycomb-design"].summary
    rows = s["e1_over_e0"]
    assert [r["angle_deg"] for r in rows] == sorted(r["angle_deg"] for r in rows)
    values = [r["e1_over_e0"] for r in rows]
    assert all(b > a > 0 for a, b in zip(values, values[1:]))  # Fig. 62/65: stiffer at larger angles
    assert s["min_valid_angle_deg"] < 14.0


def test_skin_in_plane_summary(results):
    s = results["skin-in-plane"].summary
    # §3.3.4: 10.5 N/cm over a 2.54 cm bond is 41.3 kPa against DC-700's 83 kPa first tear
    assert s["adhesive_safety_factor"] == pytest.approx(83 / 41.34, rel=1e-3)
    # the model's own bond force at 100 %: shear = force / depth, factor = tear / shear
    chk = s["adhesive_check"]
    for name, m in chk["model_at_100pct"].items():
        assert m["shear_kpa"] == pytest.approx(m["bond_force_n_per_cm"] / chk["bond_depth_cm"] * 10.0, rel=1e-9)
        assert m["safety_factor"] == pytest.approx(chk["first_tear_kpa"] / m["shear_kpa"], rel=1e-9)
        assert m["safety_factor"] > 1.0, name
    f = s["force_per_width_n_per_cm_at_100pct"]
    assert {"skin1", "skin2", "cell_skin"} <= set(f)
    assert f["skin2"] > f["skin1"] > 0


def test_cli_writes_summary(tmp_path):
    assert cli.main(["run", "fmc-design", "--quick", "--out", str(tmp_path)]) == 0
    data = json.loads((tmp_path / "summary.json").read_text())
    assert set(data["e2_over_em"]) == {"eq19", "eq27"} and set(data["nu21"]["eq27"]) == set(ANGLES)
    assert (tmp_path / "fig54.png").stat().st_size > 0


def test_unknown_parameter_is_refused_by_name():
    from pammorph_mj.core.errors import ParameterError

    with pytest.raises(ParameterError, match="unknown parameter 'angle_mx_deg'"):
        get("fmc-design").parameter_set(True, {"angle_mx_deg": 30.0})
    params = get("fmc-design").parameter_set(True)
    with pytest.raises(ParameterError, match="fmc-design: no parameter 'angle_mx_deg'; parameters: .*'angle_max_deg'"):
        params.angle_mx_deg
