"""Experiment ``honeycomb-design``: zero-Poisson honeycomb stiffness vs bending-member angle.

Thesis §3.3.1-3.3.2, Eq. 28-32, Fig. 62, 65, 67. E1/E0 of the modified Gibson-Ashby model at the
fixed t, h, c, b of the chosen 14 deg cell over the valid angles (Fig. 62), at the tested angles
(Fig. 65), and the peak local strain of a bending member against the global strain, beside the
FEM's 1.5 % at 30 % compression (Fig. 67).
"""

from __future__ import annotations

import math

import numpy as np

from pammorph_mj.core.errors import ParameterError
from pammorph_mj.output.results import ExperimentResult, Figure, Line, Panel, Table
from pammorph_mj.physics.skin import honeycomb as hcm
from pammorph_mj.physics.skin import load_honeycomb
from pammorph_mj.physics.skin.materials import load_honeycomb_sweep
from pammorph_mj.core.inputs import Parameters


def _fig62(cell, sweep, p: Parameters) -> tuple[Table, float]:
    """Fig. 62: E1/E0 over the geometrically valid angles at the cell's t, h, c: (table, smallest
    non-intersecting angle in deg)."""
    t, h, c = cell.member_thickness_m, cell.cell_height_m, cell.cell_width_m
    theta_min = math.degrees(hcm.min_valid_angle(t, h, c))
    # only geometrically valid cells; start just inside the non-intersection limit
    start = math.ceil(theta_min * 100.0) / 100.0
    angles = np.linspace(start, sweep.angle_max_deg, p.n_angles)
    valid = []
    for a in angles:
        try:
            valid.append(cell.with_angle(a))
        except ParameterError:  # a cell refused by its checks (legs too short) ends the sweep
            break
    angles = angles[:len(valid)]
    rad = np.radians(angles)
    e1 = hcm.e1_over_e0_fixed_height(t, h, c, rad)
    corr = hcm.axial_correction(t, hcm.leg_length(h, rad), rad)
    return Table("fig62", {"angle_deg": angles, "e1_over_e0": e1, "e1_over_e0_axial": e1 * corr,
                           "leg_length_mm": hcm.leg_length(h, rad) * 1e3}), theta_min


def _figures(cell) -> list[Figure]:
    """Fig. 62, Fig. 65 and Fig. 67 (local strain against the thesis FEM)."""
    return [
        Figure("fig62", "Fig. 62: E1/E0 vs bending-member angle at fixed t, h, c, b (Eq. 32)", (
            Panel("modified Gibson-Ashby", "angle theta [deg]", "E1 / E0", (
                Line("fig62", "angle_deg", "e1_over_e0", "Eq. 32"),
                Line("fig62", "angle_deg", "e1_over_e0_axial", "Eq. 32 with leg stretching", "--"),
            )),
        )),
        Figure("fig65", "Fig. 65: E1 at the tested angles (Eq. 32; measured values are not in the text)", (
            Panel("in-plane substructure stiffness", "angle theta [deg]", "E1 [kPa]", (
                Line("fig65", "angle_deg", "e1_kpa", "Eq. 32", "s-"),
            )),
        )),
        Figure("local_strain", "Fig. 67: peak local strain of a bending member vs global strain", (
            Panel(f"{cell.name}", "global strain", "max |local strain|", (
                Line("local_strain", "global_strain", "max_abs_local_strain", "beam model (bending + axial)"),
                Line("fem_point", "global_strain", "max_abs_local_strain", "thesis FEM (Fig. 67)", "o"),
            )),
        )),
    ]


def run(params: Parameters, quick: bool) -> ExperimentResult:
    """E1/E0 over the valid and the tested angles, and the local strain of a bending member."""
    p = params
    cell = load_honeycomb(p.cell)
    sweep = load_honeycomb_sweep()
    t, h, c = cell.member_thickness_m, cell.cell_height_m, cell.cell_width_m
    fig62, theta_min = _fig62(cell, sweep, p)

    tested = np.array(sweep.tested_angles_deg)
    tested_cells = [cell.with_angle(a) for a in tested]
    e1_t = np.array([tc.e1_over_e0() for tc in tested_cells])
    fig65 = Table("fig65", {"angle_deg": tested, "e1_over_e0": e1_t,
                            "e1_kpa": e1_t * cell.modulus_pa / 1e3})

    eps = np.linspace(-p.global_strain_max, p.global_strain_max, p.n_strains)
    local = cell.local_strain(eps)
    bend = hcm.local_bending_strain(eps, t, cell.leg_length_m, h, cell.angle_rad)
    strain_table = Table("local_strain", {"global_strain": eps, "max_abs_local_strain": np.abs(local),
                                          "bending_strain": bend, "local_strain": local})
    fem = Table("fem_point", {"global_strain": np.array([sweep.fem_global_strain]),
                              "max_abs_local_strain": np.array([sweep.fem_max_local_strain])})
    at_fem = float(abs(cell.local_strain(sweep.fem_global_strain)))

    summary = {
        "e1_over_e0": [{"angle_deg": float(a), "e1_over_e0": float(v)} for a, v in zip(tested, e1_t)],
        "cell": {
            "name": cell.name, "angle_deg": cell.angle_deg, "member_thickness_mm": t * 1e3,
            "cell_height_mm": h * 1e3, "cell_width_mm": c * 1e3, "depth_mm": cell.depth_m * 1e3,
            "leg_length_mm": cell.leg_length_m * 1e3, "e1_over_e0": cell.e1_over_e0(),
            "e1_kpa": cell.modulus_e1_pa() / 1e3,
            "axial_correction": float(hcm.axial_correction(t, cell.leg_length_m, cell.angle_rad)),
        },
        "min_valid_angle_deg": theta_min,
        "local_strain_at_fem_point": {
            "global_strain": sweep.fem_global_strain, "model": at_fem,
            "thesis_fem": sweep.fem_max_local_strain, "model_over_fem": at_fem / sweep.fem_max_local_strain,
        },
        "local_over_global_strain": at_fem / abs(sweep.fem_global_strain),
    }
    notes = [
        "Eq. 32 follows from Eq. 28-31 only with h = 2 l sin(theta); l is derived from h and theta.",
        f"Cell t, h, c, b are not in the thesis (skin/honeycomb.toml gives the reasons); with them the "
        f"smallest non-intersecting angle is {theta_min:.2f} deg.",
        "The tested angles other than 14 deg and the measured moduli of Fig. 65 are not in the text.",
        f"Local strain at {sweep.fem_global_strain:.0%} global: beam model {at_fem:.2%} vs thesis FEM "
        f"{sweep.fem_max_local_strain:.1%} (the FEM's fillets, clamped roots and geometric "
        "nonlinearity are not in the beam model).",
    ]
    return ExperimentResult("honeycomb-design", [fig62, fig65, strain_table, fem], _figures(cell), summary,
                            notes=notes)
