"""``valve-char``: the valve area tables recovered from simulated fixed-vessel histories.

Fills and exhausts of the 15 in^3 vessel are simulated through both ports at each voltage
(with sensor noise), the orifice area is fitted on the choked part of each history (Eq. 9 and
Eq. 12, with C_d(r) of Eq. 7 kept in the regressor) and compared with the table that produced
the data: the identification round trip of thesis §2.3.5.
"""

from __future__ import annotations

import numpy as np

from pammorph_mj.physics import pneumatics as pn
from pammorph_mj.physics.pneumatics.characterisation import characterise, synthetic_histories
from pammorph_mj.output.results import ExperimentResult, Figure, Line, Panel, Table
from pammorph_mj.core.units import in3_to_m3, pa_to_kpa_gauge, psig_to_pa
from pammorph_mj.core.inputs import Parameters


def run(params: Parameters, quick: bool = False) -> ExperimentResult:
    prm = pn.load_params()
    p_s = psig_to_pa(params.supply_psig)
    vol = in3_to_m3(params.vessel_volume_in3)
    fill_v = np.array(params.fill_voltages_port2_v, float)
    ex_v = np.array(params.exhaust_voltages_port2_v, float)
    # port 4 is the mirror image: it fills where port 2 exhausts and vice versa
    runs = [(2, "in", fill_v), (2, "ex", ex_v), (4, "in", ex_v), (4, "ex", fill_v)]
    tables, rows, errors = [], [], {}
    for k, (port, direction, volts) in enumerate(runs):
        t, p = synthetic_histories(prm, port, direction, volts, p_s, vol, params.duration_s, params.dt_s,
                                   noise_pa=params.noise_pa, seed=params.seed + k)
        fits = characterise(prm, port, direction, volts, t, p, p_s, vol)
        truth = prm.areas.area(f"{direction}{port}", volts)
        got = np.array([f.area_m2 for f in fits])
        rel = (got - truth) / truth
        errors[f"{direction}{port}"] = float(np.max(np.abs(rel)))
        tables.append(Table(f"area_{direction}{port}", {"voltage_v": volts, "area_true_mm2": truth * 1e6,
                                                         "area_fit_mm2": got * 1e6, "rel_error": rel}))
        if port == 2:
            cols = {"time_s": t}
            for j, v in enumerate(volts):
                cols[f"p_gauge_kpa_{v:g}v".replace(".", "p")] = pa_to_kpa_gauge(p[:, j])
            tables.append(Table(f"history_{direction}{port}", cols))
        rows += [{"port": port, "direction": direction, "voltage_v": float(v), "area_true_m2": float(a),
                  "area_fit_m2": float(b), "rel_error": float(r)} for v, a, b, r in zip(volts, truth, got, rel)]
    grid = np.linspace(0, 10, 201)
    tables.append(Table("area_tables", {"voltage_v": grid, **{f"{n}_mm2": prm.areas.area(n, grid) * 1e6
                                                               for n in ("in2", "ex2", "in4", "ex4")}}))
    panels = []
    for port in (2, 4):
        lines = [Line("area_tables", "voltage_v", f"in{port}_mm2", "inflow table"),
                 Line("area_tables", "voltage_v", f"ex{port}_mm2", "exhaust table")]
        lines += [Line(f"area_{d}{port}", "voltage_v", "area_fit_mm2", f"{'inflow' if d == 'in' else 'exhaust'} fit", "o")
                  for d in ("in", "ex")]
        panels.append(Panel(f"port {port}", "signal (V)", "orifice area (mm^2)", tuple(lines)))
    hist_panels = []
    for d in ("in", "ex"):
        tbl = next(t for t in tables if t.name == f"history_{d}2")
        hist_panels.append(Panel(f"port 2 {'fill' if d == 'in' else 'exhaust'} histories", "time (s)",
                                 "vessel pressure (kPa gauge)",
                                 tuple(Line(tbl.name, "time_s", c, c.split("_")[-1]) for c in tbl.columns if c != "time_s")))
    figures = [Figure("valve_areas", "MPYE orifice area vs signal: tables and fits (thesis Fig. 20)", tuple(panels), 2),
               Figure("histories", "Synthetic fixed-vessel histories used for the fit (thesis Fig. 19)",
                      tuple(hist_panels), 2)]
    summary = {"max_rel_error": errors, "round_trip_max_rel_error": max(errors.values()), "fits": rows,
               "noise_pa": params.noise_pa, "quick": quick}
    return ExperimentResult("valve-char", tables, figures, summary)
