"""Skin data files and the in-plane stiffness budget (thesis §3.3.4, §3.4, Fig. 50, 74)."""

import copy
import dataclasses

import numpy as np
import pytest

from pammorph_mj.core import resources
from pammorph_mj.core.errors import ParameterError
from pammorph_mj.physics.skin import budget, load_laminate, load_materials, load_skin, load_skins
from pammorph_mj.physics.skin import materials as mat
from pammorph_mj.core.validation import load_toml


def _raw(name):
    return load_toml(resources.data_path("skin", name))


# --- data files ----------------------------------------------------------------------------

def test_every_data_file_loads():
    lib = load_materials()
    assert lib.elastomer("v330_ca35").modulus_pa == 330e3          # Table 2
    assert lib.solid("veroblue").modulus_pa == 2.7e9               # §3.3.2
    assert lib.adhesive("dc_700").first_tear_pa == 83e3            # §3.3.4
    assert {"skin1", "skin2", "cell_skin"} <= set(load_skins())
    assert load_laminate("fmc1").thickness_m == pytest.approx(1.4e-3)   # Table 3
    assert load_laminate("fmc2").thickness_m == pytest.approx(1.7e-3)   # Table 3


def test_table2_moduli_and_their_order():
    lib = load_materials()
    kpa = {n: m.modulus_pa / 1e3 for n, m in lib.elastomers.items()}
    assert kpa == {"dc_3_4207": 130, "sylgard_186": 410, "v330_ca45": 570, "v330_ca35": 330}


def test_misspelt_key_is_refused_by_name():
    raw = copy.deepcopy(_raw("materials.toml"))
    raw["elastomer"]["v330_ca35"]["modulus_kap"] = raw["elastomer"]["v330_ca35"].pop("modulus_kpa")
    with pytest.raises(ParameterError, match="'modulus_kap'"):
        mat.parse_materials(raw)
    raw = copy.deepcopy(_raw("skins.toml"))
    raw["skin"]["skin1"]["n_cels"] = raw["skin"]["skin1"].pop("n_cells")
    with pytest.raises(ParameterError, match="'n_cels'"):
        mat.parse_skins(raw, load_materials(), mat.load_laminates(), {"vb14": mat.load_honeycomb("vb14")})
    raw = copy.deepcopy(_raw("laminates.toml"))
    raw["laminate"]["fmc1"]["plies"][1]["angle"] = 5.0
    with pytest.raises(ParameterError, match="'angle'.*ply 1"):
        mat.parse_laminates(raw, load_materials())


def test_out_of_range_values_are_refused_with_the_range():
    raw = copy.deepcopy(_raw("materials.toml"))
    raw["elastomer"]["v330_ca35"]["poisson"] = 0.7
    with pytest.raises(ParameterError, match=r"v330_ca35.poisson=0.7 is outside the allowed range \[0, 0.5\]"):
        mat.parse_materials(raw)
    raw = copy.deepcopy(_raw("laminates.toml"))
    raw["laminate"]["coupon_00"]["plies"][1]["fibre_volume_fraction"] = 0.95
    with pytest.raises(ParameterError, match="fibre_volume_fraction"):
        mat.parse_laminates(raw, load_materials())
    raw = copy.deepcopy(_raw("skins.toml"))
    raw["skin"]["skin1"]["n_cells"] = 10  # as-built pitch far from the honeycomb's cell height
    with pytest.raises(ParameterError, match="n_cells=10"):
        mat.parse_skins(raw, load_materials(), mat.load_laminates(), {"vb14": mat.load_honeycomb("vb14")})


def test_derived_fibre_volume_fraction():
    # FMC #1 plies omit V_f: it comes from the 140 g/m^2 sheet of carbon at 1780 kg/m^3.
    ply = load_laminate("fmc1").plies[1]
    assert ply.fibre_volume_fraction == pytest.approx(0.140 / 1780 / 0.2e-3, rel=1e-12)
    assert load_laminate("coupon_00").plies[1].fibre_volume_fraction == 0.7  # stated in §3.2.2


def test_skin_geometry_for_the_model():
    s1, cell = load_skin("skin1"), load_skin("cell_skin")
    assert (s1.length_m, s1.width_m) == (0.152, 0.152)                  # §3.4
    assert load_skin("skin2").rod_diameter_m == pytest.approx(1.27e-3)  # §3.4
    assert cell.active_length_m == pytest.approx(0.091)                 # §3.4.3
    assert cell.active_length_m * 2 == pytest.approx(0.183, abs=1.5e-3)  # 18.3 cm at 100 %
    assert s1.n_ribs == s1.n_cells + 1
    ribs = s1.rib_positions_m(0.0)
    assert len(ribs) == s1.n_ribs and ribs[-1] == pytest.approx(s1.active_length_m)
    assert s1.rib_positions_m(1.0)[-1] == pytest.approx(2 * s1.active_length_m)
    st = s1.stringer_positions_m()
    assert len(st) == s1.stringer_count and 0 < st[0] and st[-1] < s1.width_m
    assert st.mean() == pytest.approx(s1.width_m / 2)
    assert s1.free_fraction == pytest.approx((0.152 / 18 - 1.5e-3) / (0.152 / 18))


# --- budget ---------------------------------------------------------------------------------

STRAIN = np.linspace(0.0, 1.0, 11)


@pytest.mark.parametrize("name", ["skin1", "skin2", "cell_skin"])
def test_budget_is_linear_and_additive(name):
    b = budget.force_per_width(load_skin(name), STRAIN)
    f = b.force_per_width_n_per_m
    np.testing.assert_allclose(f["total"], f["fmc"] + f["honeycomb"] + f["adhesive"], rtol=1e-12)
    for part in ("fmc", "honeycomb", "adhesive", "total"):
        np.testing.assert_allclose(np.diff(f[part]) / np.diff(STRAIN), b.stiffness_n_per_m[part], rtol=1e-9)
    assert f["fmc"][0] == 0.0 and f["adhesive"][0] == 0.0
    assert sum(b.share().values()) == pytest.approx(1.0)


def test_honeycomb_preload_crosses_zero_at_mid_stroke():
    skin = load_skin("skin1")
    r = skin.honeycomb.rest_fraction
    b = budget.force_per_width(skin, [0.0, 1 / r - 1, 1.0])
    hc = b.force_per_width_n_per_m["honeycomb"]
    assert hc[0] < 0 and hc[1] == pytest.approx(0.0, abs=1e-9) and hc[2] > 0
    assert hc[2] == pytest.approx(-hc[0], rel=1e-3)  # 67 % .. 133 %: symmetric about as-built
    free = budget.force_per_width(skin, [1.0], honeycomb_preload=False)
    assert free.stiffness_n_per_m == b.stiffness_n_per_m


def test_fmc_part_reduces_to_a22_without_ribs_rods_or_glue():
    skin = load_skin("skin1")
    hc = dataclasses.replace(skin.honeycomb, rib_thickness_m=0.0)
    bare = dataclasses.replace(skin, honeycomb=hc, rod_diameter_m=0.0, adhesive_film_m=0.0)
    b = budget.force_per_width(bare, [1.0])
    assert b.stiffness_n_per_m["fmc"] == pytest.approx(skin.fmc.response().a[1, 1], rel=1e-12)
    assert b.stiffness_n_per_m["adhesive"] == 0.0
    # bonded ribs shorten the free FMC: the FMC part stiffens by 1 / free_fraction
    assert budget.fmc_stiffness_n_per_m(skin) == pytest.approx(b.stiffness_n_per_m["fmc"] / skin.free_fraction)


def test_adhesive_check_of_the_thesis():
    # §3.3.4: 10.5 N/cm over a 2.54 cm strip is 41.4 kPa; DC-700 tears at 83 kPa, SF ~ 2.
    tau = budget.adhesive_shear_stress_pa(10.5e2, 0.0254)
    assert tau == pytest.approx(41.4e3, rel=2e-3)
    sf = budget.adhesive_safety_factor(10.5e2, 0.0254, load_materials().adhesive("dc_700").first_tear_pa)
    assert sf == pytest.approx(2.0, abs=0.02)


def test_required_force_is_force_per_width_times_width():
    cell = load_skin("cell_skin")
    ext = np.array([0.0, 0.046, 0.092])
    f = budget.required_force_n(cell, ext)
    per_width = budget.force_per_width(cell, ext / cell.active_length_m).force_per_width_n_per_m["total"]
    np.testing.assert_allclose(f, per_width * cell.width_m, rtol=1e-12)
    np.testing.assert_allclose(budget.required_force_n(cell, ext, margin=0.15), 1.15 * f, rtol=1e-12)


def test_skin2_is_stiffer_with_more_adhesive():
    # §3.4.1: Skin #2 is stiffer and its adhesive contribution more than doubled.
    k1 = budget.force_per_width(load_skin("skin1"), [1.0]).stiffness_n_per_m
    k2 = budget.force_per_width(load_skin("skin2"), [1.0]).stiffness_n_per_m
    assert k2["total"] > k1["total"]
    assert k2["adhesive"] > 2 * k1["adhesive"]


def test_eq19_budget_is_stiffer_than_eq27():
    skin = load_skin("skin1")
    assert budget.fmc_stiffness_n_per_m(skin, "eq19") > budget.fmc_stiffness_n_per_m(skin, "eq27")


def test_stvk_ratio():
    # SPEC: a StVK flex carries three times the linear nominal stress at 100 % strain.
    assert budget.stvk_over_linear(1.0) == pytest.approx(3.0)
    assert budget.stvk_over_linear(0.0) == pytest.approx(1.0)


def test_strain_range_is_checked():
    with pytest.raises(ParameterError, match="strain"):
        budget.force_per_width(load_skin("skin1"), [3.0])
