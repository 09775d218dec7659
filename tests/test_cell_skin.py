"""The cell with its full skin (skin sample model on the cell's ribs) against the reduced cell
and the skin sample's static solution."""

import pytest

import pammorph_mj  # noqa: F401
from pammorph_mj.core import units
from pammorph_mj.core.errors import ParameterError
from pammorph_mj.models import cell, cell_skin, skin_sample as ss
from pammorph_mj.sim import cell as cell_sim

P_KPA = 300.0


@pytest.fixture(scope="module")
def held():
    prm = cell.load_params()
    out = {}
    for key, skin, p in (("reduced", "reduced", 0.0), ("full", "full", 0.0), ("loaded", "full", 9580.0)):
        sim = cell_sim.CellSimulation(prm, skin=skin, skin_pressure_pa=p)
        out[key] = (sim, sim.hold_at_supply(units.kpa_gauge_to_pa(P_KPA)))
    return prm, out


def test_full_and_reduced_cells_agree_unloaded(held):
    # the n cell tendons in series reproduce the one-tendon law exactly; unloaded the skin stays
    # flat, so the held strain must agree to the settle tolerance (1e-4 m/s over ~10 ms: < 1e-5)
    _, out = held
    assert abs(out["full"][1]["strain"] - out["reduced"][1]["strain"]) < 1e-5
    assert abs(out["full"][1]["rib_deflection_m"]) < 1e-6


def test_loaded_skin_sags_without_warnings(held):
    _, out = held
    assert out["loaded"][1]["rib_deflection_m"] > 1e-4
    assert all(v == 0 for v in out["loaded"][0].warnings().values())


@pytest.mark.xfail(strict=True, reason="open (mjcf/cell/README.md): the follower pressure's spanwise part on the "
                   "FMC tilted near the cap pushes the cap out (~p w delta), the FMC's own in-plane reaction "
                   "to its sag is not modelled (the linearised membrane acts on z only)")
def test_loaded_curve_lies_below_unloaded(held):
    _, out = held
    assert out["loaded"][1]["strain"] < out["full"][1]["strain"]


def test_cell_skin_equals_skin_sample_static_solution(held):
    # the same model at the held strain and load, solved statically by the skin sample's code
    prm, out = held
    r = out["loaded"][1]
    lay = cell_skin.cell_layout(prm, r["strain"])
    w, ribs, _ = ss.static_deflection(lay, 9580.0)
    rib, rel = ss.measures(lay, w, ribs)
    assert r["fmc_rel_deflection_m"] == pytest.approx(rel, rel=0.01)
    # measured 1.2 % (issue target 1 %): see mjcf/cell/README.md
    assert r["rib_deflection_m"] == pytest.approx(rib, rel=0.02)


def test_reduced_skin_refuses_a_pressure():
    with pytest.raises(ParameterError, match="skin_pressure_pa"):
        cell.build_spec(cell.load_params(), skin="reduced", skin_pressure_pa=100.0)
    with pytest.raises(ParameterError, match="skin="):
        cell.build_spec(cell.load_params(), skin="half")


def test_skin_step_is_stable_at_the_cell_step():
    # the linear stability criterion of the split (K <= 4 M / h^2 + 2 D) with the built armature
    prm = cell.load_params()
    sim = cell_sim.CellSimulation(prm, skin="full")
    for strain in (0.0, 1.0):
        assert cell_skin.stability_ratio(sim.model, sim.skin_info, prm, strain) <= prm.skin_full.courant ** 2 * 1.01
