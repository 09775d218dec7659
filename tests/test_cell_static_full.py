"""cell-static on the converged fe skin (the default): loaded curves, deflections, the Fig. 77 cases
out of the cell against the converged static model, and the reduced skin beside (one quick run)."""

import json

import numpy as np
import pytest

from pammorph_mj.experiments import cell_static


@pytest.fixture(scope="module")
def summary(tmp_path_factory):
    from pammorph_mj.cli import main
    out = tmp_path_factory.mktemp("cell_static_full")
    assert main(["run", "cell-static", "--quick", "--out", str(out)]) == 0
    return json.loads((out / "summary.json").read_text())


def test_unloaded_curve_physics(summary):
    s = summary
    assert s["monotone"] is True
    # the same 2e-3 strain bound as tests/test_cell.py test_static_curve_monotone_and_matches_closed_form
    assert s["max_closed_form_error"] < 2e-3
    # the braid friction's hysteresis: up - down at 345 kPa as the closed form's band
    assert s["strain_hysteresis_at_345kpa"] == pytest.approx(s["closed_form_hysteresis_at_345kpa"], abs=2e-3)
    assert s["strain_hysteresis_at_345kpa"] < -0.1
    (p_lo, e_lo), _ = cell_static.THESIS_POINTS
    assert p_lo == 585.0   # the summary key strain_at_585kpa is the first thesis point
    assert abs(s["strain_at_585kpa"] - e_lo) < 0.06
    dec = s["shortfall_decomposition"]
    assert dec["sum_fraction"] == pytest.approx(sum(t["fraction"] for t in dec["terms"]))
    assert s["mujoco_warnings"] == {}


def test_loaded_curves_monotone_and_the_load_deflects_the_skin(summary):
    s = summary
    assert s["skin_model"] == "fe"
    curves = s["loaded_curves"]
    assert set(curves) == {f"{q:g}" for q in s["load_kpa"]} and "0" in curves
    for pts in curves.values():
        for branch in (True, False):
            b = sorted((p for p in pts if p["up"] is branch), key=lambda p: p["p_gauge_kpa"])
            assert np.all(np.diff([p["strain"] for p in b]) > 0)      # strain rises with pressure
            assert np.all(np.diff([p["pam_force_n"] for p in b]) > 0)
    loads = sorted(q for q in s["load_kpa"])
    for i in range(len(curves["0"])):
        ribs = [curves[f"{q:g}"][i]["rib_deflection_mm"] for q in loads]
        fmc = [curves[f"{q:g}"][i]["fmc_rel_deflection_mm"] for q in loads]
        assert abs(ribs[0]) < 5e-3 and abs(fmc[0]) < 5e-3              # unloaded: gravity only (~1e-3 mm)
        assert np.all(np.diff(ribs) > 0) and np.all(np.diff(fmc) > 0)  # more load, more sag
    top = curves[f"{loads[-1]:g}"]
    up = sorted((p for p in top if p["up"]), key=lambda p: p["strain"])
    # the stretched skin's pitch grows faster than its tension: the rib sag grows with strain
    assert np.all(np.diff([p["rib_deflection_mm"] for p in up]) > 0)


def test_fe_and_reduced_skins_agree_unloaded(summary):
    # the fe cell is the reduced cell's skin tendon plus the skin's end pull under pressure: with
    # no pressure the Ritz coordinates stay zero and so does the pull (quadratic in them), so the
    # unloaded sweeps are the same bit for bit
    assert summary["reduced_vs_full_max_strain_difference"] == 0.0
    assert summary["reduced_vs_full_max_strain_difference_at_equal_pressure"] == 0.0


def test_loaded_curve_sign_is_the_models_physics(summary):
    # mjcf/cell/README.md "Converged skin": with the FMC bonded over the rib tops the load lowers
    # the skin's end pull above strain ~0.019 (tests/test_skin_rom.py: the membrane formula), so
    # the loaded cell extends more; the figure is recorded so the sign is visible
    d = summary["loaded_minus_unloaded_strain_at_620kpa"]
    assert d["9.58"] > 0
    assert summary["strain_at_620kpa_loaded_958"] == pytest.approx(summary["strain_at_620kpa"] + d["9.58"], abs=1e-12)


def test_fig77_cases_out_of_the_cell_match_the_sample_solve(summary):
    cases = summary["fig77_cases"]
    assert {c["strain_target"] for c in cases} == {0.0, 0.25, 0.66, 1.0}
    for c in cases:
        if c["strain_target"] in (0.0, 1.0):
            # the honeycomb preload holds the cell above strain 0 even at 0 kPa gauge, and with the
            # PAMs' braid friction the rising branch stays below 100 % up to 700 kPa (0.98): not
            # reached, not extrapolated
            assert c["reached"] is False and c["cell_rib_deflection_mm"] is None and "not reached" in c["note"]
            continue
        assert c["reached"] is True and abs(c["cell_strain"] - c["strain_target"]) < 0.002
        assert c["solve_strain"] == c["cell_strain"]
        # the converged static model at the cell's held strain: the cell's skin is its Ritz
        # reduction (tests/test_skin_rom.py: <= 1e-3 off the snapshots; measured 4e-4 rib, 1.3e-4 FMC)
        assert c["cell_rib_deflection_mm"] == pytest.approx(c["rib_deflection_mm"], rel=2e-3)
        assert c["cell_fmc_rel_deflection_mm"] == pytest.approx(c["fmc_relative_deflection_mm"], rel=2e-3)
    top = [c for c in cases if c["load_kpa"] == 9.58 and c["strain_target"] == 0.66][0]
    assert summary["rib_deflection_mm_at_100pct_958"] is None
    assert 0.1 < top["cell_rib_deflection_mm"] < 2.5     # sags, within the §3.4.2 2.5 mm limit


def test_converged_fig77_table_and_crossing(summary):
    # the converged static model (FE plate, FMC bonded over the rib tops) beside every case:
    # same rib deflection as the grid operator (the stringers carry the ribs), a smaller FMC sag
    for row, c in zip(summary["fig77"], summary["fig77_cases"]):
        assert row["fmc_relative_deflection_mm"] == c["fmc_relative_deflection_mm"] > 0
        assert row["rib_deflection_mm"] == pytest.approx(c["solve_rib_deflection_mm"], rel=2e-3)
        assert row["fmc_relative_deflection_mm"] < c["solve_fmc_rel_deflection_mm"]
    # tests/test_skin_fe.py: the bonded rib tops move the crossing to strain ~0.019, below the
    # cell's rest strain (0.056 at atmosphere): the MuJoCo cell's sweep (its lowest held point
    # ~0.10) cannot see it
    assert summary["loaded_crossing_strain"] == pytest.approx(0.0192, abs=5e-4)
    assert summary["loaded_crossing_strain"] == summary["loaded_crossing_strain_by_load"]["9.58"]
    cell_cross = summary["loaded_crossing_strain_cell"]["9.58"]
    assert cell_cross is None


def test_an_unloaded_only_run_draws_no_empty_panel():
    """cell-static with the unloaded cell alone (cell-design's best designs run it so) has no
    loaded-minus-unloaded panel: every panel it draws has a curve."""
    import numpy as np
    from pammorph_mj.experiments import cell_static
    n = 5
    w = {"up": np.ones(n, bool), "p_gauge_kpa": np.linspace(0, 600, n), "strain": np.linspace(0, 1, n),
         "pam_force_n": np.zeros(n), "rib_deflection_m": np.zeros(n), "fmc_rel_deflection_m": np.zeros(n)}
    for loads, titles in (([0.0], 3), ([0.0, 9.58], 4)):
        _, fig = cell_static._loaded_outputs({q: w for q in loads}, None, loads, "fe")
        assert len(fig.panels) == titles and all(p.lines for p in fig.panels), [p.title for p in fig.panels]
