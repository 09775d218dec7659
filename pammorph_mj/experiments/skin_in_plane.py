"""Experiment ``skin-in-plane``: force vs strain of FMC strips and skins, analytic and in MuJoCo.

Thesis §3.2.3, §3.3.4, §3.4.1, §3.4.3, Fig. 50, 58, 73-74:
  * Fig. 58: the 51 mm x 152 mm strips of FMC #1-#3 pulled to 100 % (CLPT, free strip);
  * Fig. 74: each part's force per width and stiffness share for Skin #1 and Skin #2;
  * §3.3.4: the adhesive shear check, the thesis's 10.5 N/cm and the budget's own bond force;
  * Fig. 50 (skin side): the force the 34.3 cm x 14 cm cell skin needs over its 9.1-18.3 cm stroke.
The budget is linear in engineering strain (see :mod:`pammorph_mj.physics.skin.budget`).

Beside the budget, each skin is stretched quasi-statically to ``strain_max`` in the MuJoCo rib
chain (:func:`pammorph_mj.sim.skin_sample.simulate_in_plane`). Its tendon springs are sized from the
budget, so the agreement is by construction (it checks the springs, the grip servo and the
quasi-static protocol, not the law). What a plain MuJoCo 2-D flex would give instead is the
closed form of its Saint Venant-Kirchhoff membrane at the budget's small-strain stiffness k:
n = n0 + k lambda (lambda^2 - 1) / 2 with lambda = 1 + strain (SPEC §3), 3x k at 100 %.
"""

from __future__ import annotations


import numpy as np


from pammorph_mj.sim import skin_sample as skin_sim
from pammorph_mj.output.results import ExperimentResult, Figure, Line, Panel, Table
from pammorph_mj.physics.skin import budget, load_laminate, load_skin
from pammorph_mj.physics.skin.budget import PARTS
from pammorph_mj.core.inputs import Parameters

N_PER_CM = 1e-2  # N/m -> N/cm

#: §3.3.4: the force per width the adhesive had to carry, from the measured FMC stiffness.
THESIS_BOND_FORCE_N_PER_M = 10.5e2


def _fmc_strips(p: Parameters, strain):
    """Fig. 58: the FMC strips pulled spanwise (CLPT, free strip): (table, figure, summary)."""
    cols = {"strain": strain}
    lines = []
    fmc_summary = {}
    for name in p.fmcs:
        r = load_laminate(name).response(p.transverse)
        cols[f"force_n_{name}"] = budget.fmc_strip_force_n(r, p.strip_width_mm * 1e-3, strain)
        cols[f"stress_kpa_{name}"] = r.e2_pa * strain / 1e3
        lines.append(Line("fig58_fmc", "strain", f"force_n_{name}", name))
        fmc_summary[name] = {
            "e2_kpa": r.e2_pa / 1e3,
            "strip_force_n_at_100pct": float(budget.fmc_strip_force_n(r, p.strip_width_mm * 1e-3, 1.0)),
            "force_per_width_n_per_cm_at_100pct": r.spanwise_stiffness_n_per_m * N_PER_CM,
        }
    fig = Figure("fig58", f"Fig. 58: FMC strips {p.strip_width_mm:g} mm wide, CLPT ({p.transverse})", (
        Panel("free strip pulled spanwise", "strain", "force [N]", tuple(lines)),))
    return Table("fig58_fmc", cols), fig, fmc_summary


def _skin_budgets(p: Parameters, strain):
    """Fig. 74: each part's force per width of every skin.

    Returns (tables, panels, force per width at 100 % [N/cm], shares [%], stiffnesses [N/cm])."""
    tables, panels = [], []
    per_skin, shares, stiff = {}, {}, {}
    for name in p.skins:
        skin = load_skin(name)
        b = budget.force_per_width(skin, strain, p.transverse)
        tname = f"fig74_{name}"
        tcols = {"strain": strain}
        for part in PARTS + ("total",):
            tcols[f"{part}_n_per_cm"] = b.force_per_width_n_per_m[part] * N_PER_CM
        tables.append(Table(tname, tcols))
        panels.append(Panel(f"{name}: force per width", "strain", "force per width [N/cm]", tuple(
            Line(tname, "strain", f"{part}_n_per_cm", part, "-" if part == "total" else "--")
            for part in ("total",) + PARTS)))
        at100 = budget.force_per_width(skin, [1.0], p.transverse).force_per_width_n_per_m["total"][0]
        per_skin[name] = float(at100 * N_PER_CM)
        shares[name] = {part: 100.0 * v for part, v in b.share().items()}
        stiff[name] = {part: v * N_PER_CM for part, v in b.stiffness_n_per_m.items()}
    return tables, panels, per_skin, shares, stiff


def _simulated_stretch(p: Parameters):
    """Fig. 73: the MuJoCo rib chain stretched quasi-statically, beside the budget and a StVK flex.

    Returns (tables, figure, max relative error against the budget per skin)."""
    sim_err, sim_panels, tables = {}, [], []
    for name in p.skins:
        skin = load_skin(name)
        e_sim, n_sim = skin_sim.simulate_in_plane(skin, n_samples=p.simulated_samples)
        n_bud = budget.force_per_width(skin, e_sim, p.transverse).force_per_width_n_per_m["total"]
        n0 = float(budget.force_per_width(skin, [0.0], p.transverse).force_per_width_n_per_m["total"][0])
        k = float(budget.force_per_width(skin, [0.0], p.transverse).stiffness_n_per_m["total"])
        lam = 1.0 + e_sim
        n_svk = n0 + k * lam * (lam ** 2 - 1.0) / 2.0
        sim_err[name] = float(np.max(np.abs(n_sim - n_bud)) / np.max(np.abs(n_bud)))
        tname = f"fig73_simulated_{name}"
        tables.append(Table(tname, {"strain": e_sim, "mujoco_n_per_cm": n_sim * N_PER_CM,
                                    "budget_n_per_cm": n_bud * N_PER_CM,
                                    "stvk_flex_closed_form_n_per_cm": n_svk * N_PER_CM}))
        sim_panels.append(Panel(f"{name}: MuJoCo rib chain vs budget", "strain", "force per width [N/cm]", (
            Line(tname, "strain", "budget_n_per_cm", "budget (analytic)", "-"),
            Line(tname, "strain", "mujoco_n_per_cm", "MuJoCo, tendon-spring law", "o"),
            Line(tname, "strain", "stvk_flex_closed_form_n_per_cm",
                 "plain StVK flex at the budget modulus (closed form)", "--"))))
    fig = Figure("fig73_simulated", "Fig. 73: skin force vs strain, MuJoCo quasi-static stretch",
                 tuple(sim_panels), ncols=len(sim_panels))
    return tables, fig, sim_err


def _share_table(p: Parameters, shares: dict) -> tuple[Table, Panel]:
    """Fig. 74: the stiffness shares of the parts, one column per skin."""
    idx = np.arange(len(PARTS), dtype=float)
    share_cols = {"part_index": idx}
    for name in p.skins:
        share_cols[f"{name}_pct"] = np.array([shares[name][part] for part in PARTS])
    panel = Panel("stiffness shares (0 fmc, 1 honeycomb, 2 adhesive)", "part", "share [%]", tuple(
        Line("fig74_shares", "part_index", f"{name}_pct", name, "s") for name in p.skins))
    return Table("fig74_shares", share_cols), panel


def _cell_skin(p: Parameters, strain):
    """Fig. 50, skin side: the force the cell skin requires over its stroke.

    Returns (table, figure, the cell skin, its summary)."""
    cell = load_skin(p.cell_skin)
    ext = strain * cell.active_length_m
    need = budget.required_force_n(cell, ext, p.transverse)
    need_margin = budget.required_force_n(cell, ext, p.transverse, margin=p.design_margin)
    table = Table("fig50_cell_skin", {"extension_cm": ext * 100.0, "strain": strain,
                                      "active_length_cm": (cell.active_length_m + ext) * 100.0,
                                      "required_force_n": need,
                                      "required_force_with_margin_n": need_margin})
    fig = Figure("fig50_skin", "Fig. 50 (skin side): force the cell skin requires", (
        Panel(f"{cell.name}: {cell.width_m * 100:.1f} cm wide, active {cell.active_length_m * 100:.1f} cm at rest",
              "extension [cm]", "force [N]", (
                  Line("fig50_cell_skin", "extension_cm", "required_force_n", "budget"),
                  Line("fig50_cell_skin", "extension_cm", "required_force_with_margin_n",
                       f"budget + {p.design_margin:.0%} margin", "--"),
              )),))
    summary = {
        "required_force_n_at_100pct": float(budget.required_force_n(cell, [cell.active_length_m], p.transverse)[0]),
        "required_force_with_margin_n_at_100pct": float(
            budget.required_force_n(cell, [cell.active_length_m], p.transverse, margin=p.design_margin)[0]),
        "required_force_n_at_rest": float(need[0]),
        "active_length_cm": [cell.active_length_m * 100.0, 2 * cell.active_length_m * 100.0],
    }
    return table, fig, cell, summary


def _adhesive_check(p: Parameters) -> tuple[float, dict]:
    """§3.3.4: the thesis's bond force on the first skin's adhesive, and each skin's own at 100 %.

    Returns (the thesis case's safety factor, the check's summary)."""
    dc700 = load_skin(p.skins[0]).adhesive
    depth = load_skin(p.skins[0]).bond_depth_m
    sf_thesis = float(budget.adhesive_safety_factor(THESIS_BOND_FORCE_N_PER_M, depth, dc700.first_tear_pa))
    model_bond = {}
    for name in p.skins + (p.cell_skin,):
        skin = load_skin(name)
        n_bond = budget.bond_force_per_width_n_per_m(skin, 1.0, p.transverse)
        model_bond[name] = {
            "bond_force_n_per_cm": n_bond * N_PER_CM,
            "shear_kpa": float(budget.adhesive_shear_stress_pa(n_bond, skin.bond_depth_m)) / 1e3,
            "safety_factor": float(budget.adhesive_safety_factor(n_bond, skin.bond_depth_m,
                                                                 skin.adhesive.first_tear_pa)),
        }
    return sf_thesis, {
        "thesis_bond_force_n_per_cm": THESIS_BOND_FORCE_N_PER_M * N_PER_CM,
        "bond_depth_cm": depth * 100.0,
        "shear_kpa": float(budget.adhesive_shear_stress_pa(THESIS_BOND_FORCE_N_PER_M, depth)) / 1e3,
        "first_tear_kpa": dc700.first_tear_pa / 1e3,
        "model_at_100pct": model_bond,
    }


def _notes(stiffness_ratio: float) -> list[str]:
    """The law, the honeycomb's preload, the FMC's free fraction, and what the figures compare."""
    return [
        "Budget law: force per width linear in engineering strain, secant moduli (Table 2, Fig. 65 "
        "fits); a StVK flex gives 3x the linear nominal stress at 100 % strain.",
        "The honeycomb works from 67 % to 133 % of its as-built length (§3.3.1), so it pushes below "
        "50 % skin strain and pulls above; the cell skin at rest needs a negative (holding) force.",
        "The FMC is bonded over the rib tops (and Skin #2's rods) and strains only between them: its "
        "stiffness is A22 / free_fraction.",
        f"Thesis: Skin #2 'nearly twice' Skin #1; budget: {stiffness_ratio:.2f}.",
        "MuJoCo stretch (fig73_simulated): tendon springs sized from the budget reproduce it by construction; "
        "a plain StVK flex at the same small-strain modulus would pull 3x the elastic part at 100 % (closed form).",
        "Measured curves of Fig. 58, 73 and the shares of Fig. 74 are only in the figures.",
        "Cell skin: §3.4.3 calls it 'nominally identical to Skin #2' but also says Skin #1 was chosen; "
        "the data follow the Skin #2 statement.",
    ]


def run(params: Parameters, quick: bool) -> ExperimentResult:
    """FMC strips, skin budgets, the MuJoCo stretch, the cell skin's required force, the bond check."""
    p = params
    strain = np.linspace(0.0, p.strain_max, p.n_strains)
    fmc_table, fmc_fig, fmc_summary = _fmc_strips(p, strain)
    budget_tables, panels, per_skin, shares, stiff = _skin_budgets(p, strain)
    sim_tables, sim_fig, sim_err = _simulated_stretch(p)
    share_table, share_panel = _share_table(p, shares)
    cell_table, cell_fig, cell, cell_summary = _cell_skin(p, strain)
    cell_at100 = budget.force_per_width(cell, [1.0], p.transverse).force_per_width_n_per_m["total"][0]
    per_skin[cell.name] = float(cell_at100 * N_PER_CM)
    sf_thesis, adhesive = _adhesive_check(p)

    s1, s2 = p.skins[0], p.skins[-1]
    ratio = stiff[s2]["total"] / stiff[s1]["total"]
    summary = {
        "force_per_width_n_per_cm_at_100pct": per_skin,
        "adhesive_safety_factor": sf_thesis,
        "adhesive_check": adhesive,
        "stiffness_n_per_cm": stiff,
        "stiffness_share_pct": shares,
        "stiffness_ratio_skin2_over_skin1": ratio,
        "fmc_strips": fmc_summary,
        "cell_skin": cell_summary,
        "free_fraction": {name: load_skin(name).free_fraction for name in p.skins + (p.cell_skin,)},
        "constitutive_law": "linear in engineering strain (secant moduli)",
        "simulated_vs_budget_max_rel_error": sim_err,
        "simulated_law": "MuJoCo tendon springs sized from the budget (agreement by construction); "
                         "StVK flex line is the closed form n0 + k lambda (lambda^2 - 1) / 2",
        "transverse": p.transverse,
    }
    tables = [fmc_table] + budget_tables + sim_tables + [share_table, cell_table]
    figures = [fmc_fig, sim_fig,
               Figure("fig74", f"Fig. 74: in-plane stiffness contributions ({p.transverse}, linear law)",
                      tuple(panels + [share_panel]), ncols=len(panels) + 1),
               cell_fig]
    return ExperimentResult("skin-in-plane", tables, figures, summary, notes=_notes(ratio))
