"""Experiment ``fmc-design``: FMC spanwise modulus and minor Poisson's ratio vs fibre angle.

Thesis §3.2.2, Fig. 54 and Table 2: the validation coupon (two 0.5 mm V-330 CA-35 face sheets
around two 0.25 mm carbon laminae, V_f = 0.7) with both fibre layers at the angle theta, by the
perfect-bond micromechanics (Eq. 19) and the debonded one (Eq. 27). E2 and nu21 follow the
definitions of Eq. 25-26 (a free strip under N2 alone); the printed shortcuts A22 / t_s and
A22 / A12 are reported beside them.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from pammorph_mj.output.results import ExperimentResult, Figure, Line, Panel, Table
from pammorph_mj.physics.skin import load_laminate
from pammorph_mj.physics.skin import laminate as clpt
from pammorph_mj.core.inputs import Parameters

LAWS = clpt.TRANSVERSE_LAWS
COUPON_ANGLES_DEG = (0.0, 10.0, 20.0)  # §3.2.2: the three coupons


def _balanced(lam, angle_deg):
    """The coupon with its two fibre plies at +theta and -theta (balanced, not symmetric)."""
    plies, sign = [], 1.0
    for p in lam.plies:
        if p.kind == "fibre":
            plies.append(dataclasses.replace(p, angle_deg=sign * angle_deg))
            sign = -sign
        else:
            plies.append(p)
    return dataclasses.replace(lam, plies=tuple(plies))


def run(params: Parameters, quick: bool) -> ExperimentResult:
    p = params
    base = load_laminate(p.laminate)
    angles = np.linspace(0.0, p.angle_max_deg, p.n_angles)
    cols = {"angle_deg": angles}
    for law in LAWS:
        same = [base.with_fibre_angle(a).response(law) for a in angles]
        bal = [_balanced(base, a).response(law) for a in angles]
        cols[f"e2_over_em_{law}"] = np.array([r.e2_over_em for r in same])
        cols[f"nu21_{law}"] = np.array([r.nu21 for r in same])
        cols[f"e2_over_em_balanced_{law}"] = np.array([r.e2_over_em for r in bal])
        cols[f"nu21_balanced_{law}"] = np.array([r.nu21 for r in bal])
        cols[f"e2_a22_over_em_{law}"] = np.array([r.e2_a22_over_em for r in same])
    cols["lower_bound_eq19"] = np.ones_like(angles)
    fig54 = Table("fig54", cols)

    summary = {"e2_over_em": {}, "nu21": {}, "e2_a22_over_em_as_printed": {}, "nu21_as_printed": {}}
    for law in LAWS:
        e2, nu, e2p, nup = {}, {}, {}, {}
        for a in COUPON_ANGLES_DEG:
            lam = base.with_fibre_angle(a)
            r = lam.response(law)
            key = f"{a:g}"
            e2[key], nu[key], e2p[key] = r.e2_over_em, r.nu21, r.e2_a22_over_em
            nup[key] = float(clpt.minor_poisson_as_printed(r.a))
        summary["e2_over_em"][law] = e2
        summary["nu21"][law] = nu
        summary["e2_a22_over_em_as_printed"][law] = e2p
        summary["nu21_as_printed"][law] = nup

    fmc_rows = {}
    for name in p.fmcs:
        lam = load_laminate(name)
        fmc_rows[name] = {
            "thickness_mm": lam.thickness_m * 1e3,
            "fibre_volume_fraction": [round(pl.fibre_volume_fraction, 4) for pl in lam.plies if pl.kind == "fibre"],
            **{f"e2_kpa_{law}": lam.response(law).e2_pa / 1e3 for law in LAWS},
            **{f"e2_over_em_{law}": lam.response(law).e2_over_em for law in LAWS},
            **{f"nu21_{law}": lam.response(law).nu21 for law in LAWS},
            "d22_n_m_eq27": float(lam.response("eq27").d[1, 1]),
        }
    summary["fmc"] = fmc_rows
    summary["matrix_modulus_kpa"] = base.matrix.modulus_pa / 1e3

    fig = Figure("fig54", "Fig. 54: coupon E2/Em and nu21 vs fibre angle (CLPT, Eq. 19 vs Eq. 27)", (
        Panel("(a) spanwise modulus", "fibre angle [deg]", "E2 / Em", (
            Line("fig54", "angle_deg", "e2_over_em_eq19", "Eq. 19 (perfect bond)"),
            Line("fig54", "angle_deg", "e2_over_em_eq27", "Eq. 27 (debonded)", "--"),
            Line("fig54", "angle_deg", "e2_over_em_balanced_eq27", "Eq. 27, +/-theta plies", ":"),
            Line("fig54", "angle_deg", "lower_bound_eq19", "Eq. 19 lower bound", "k-"),
        )),
        Panel("(b) minor Poisson's ratio", "fibre angle [deg]", "nu21", (
            Line("fig54", "angle_deg", "nu21_eq19", "Eq. 19 (perfect bond)"),
            Line("fig54", "angle_deg", "nu21_eq27", "Eq. 27 (debonded)", "--"),
            Line("fig54", "angle_deg", "nu21_balanced_eq27", "Eq. 27, +/-theta plies", ":"),
        )),
    ), ncols=2)

    notes = [
        "E2 and nu21 are Eq. 25-26's definitions (free strip, N2 alone, full A^-1); the printed "
        "shortcut E2 = A22/t_s holds eps1 = gamma12 = 0 and reaches "
        f"{summary['e2_a22_over_em_as_printed']['eq27']['10']:.0f} Em at 10 deg (fibre term Q11 sin^4): "
        "it cannot be what Fig. 54 plots; Eq. 26 as printed (A22/A12) is not the strain ratio it defines.",
        "Both coupon fibre plies share one angle (mirror-symmetric, B = 0); the +/-theta lines show "
        "the balanced alternative, whose nu21 tends to tan^2(theta) (inextensible fibres).",
        "The coupon points of Fig. 54 are given only in the figure, not in the text: the text says "
        "the 0 deg coupon lies below E2/Em = 1 and the 10 and 20 deg coupons close to it.",
        "Poisson's ratio of the elastomer (0.49) and the fibre modulus (230 GPa) are not in the thesis.",
    ]
    return ExperimentResult("fmc-design", [fig54], [fig], summary, notes=notes)
