"""Recomputed regression curves against tests/golden/*.csv (python -m pammorph_mj.golden)."""

import numpy as np
import pytest

from pammorph_mj import golden

ATOL = 1e-3  # absolute strain / extension fraction


def _diff_table(name, x_key, y_key, gold, new):
    rows = [f"{name}: {x_key:>12} {'golden':>12} {'now':>12} {'diff':>12}"]
    for x, a, b in zip(gold[x_key], gold[y_key], new[y_key]):
        flag = "  <--" if abs(a - b) > ATOL else ""
        rows.append(f"{'':{len(name)}}  {x:12.4g} {a:12.6f} {b:12.6f} {b - a:12.2e}{flag}")
    return "\n".join(rows)


@pytest.mark.parametrize("name,x_key,y_key", [("cell_static", "p_gauge_kpa", "strain"),
                                              ("cell_static_loaded", "p_gauge_kpa", "strain"),
                                              ("cell_static_loaded", "p_gauge_kpa", "rib_deflection_mm"),
                                              ("xframe_free_extension", "p_gauge_psi", "extension")])
def test_curve_matches_golden(name, x_key, y_key):
    gold = golden.read(name)
    new = golden.CURVES[name]()
    np.testing.assert_array_equal(gold[x_key], new[x_key])
    err = np.max(np.abs(gold[y_key] - new[y_key]))
    assert err <= ATOL, "golden curve changed beyond %g:\n%s" % (ATOL, _diff_table(name, x_key, y_key, gold, new))
