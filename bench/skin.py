"""Benchmarks of the native skin (``pammorph.skin``): the skin sample's step cost against its
vertex count, and the full-skin cell's real-time factor. Section functions for bench/run.py."""

from __future__ import annotations

import time

import numpy as np

#: skin sample meshes (chord vertices, rows between ribs): ~100 to ~2000 flex vertices
SKIN_MESHES = ((3, 1), (5, 3), (9, 3), (17, 3), (13, 7))
TARGET_SKIN_EXPONENT = 1.1
TARGET_CELL_SKIN_RTF = 1.0


def _best_step_us(sim, n: int = 1000, repeats: int = 3) -> float:
    sim.step(20)
    best = np.inf
    for _ in range(repeats):
        t0 = time.perf_counter()
        sim.step(n)
        best = min(best, (time.perf_counter() - t0) / n)
    return best * 1e6


def skin_step_costs():
    """Skin sample step (MuJoCo + plugin, 9.58 kPa, Skin #1 at 50 %) vs flex vertices; the fitted
    exponent (np.polyfit on logs) and the cost at the experiment mesh (657 vertices)."""
    from pammorph_mj.models import skin_sample as sm
    from pammorph_mj.physics.skin import load_skin
    from pammorph_mj.sim import skin_sample as skin_sim
    pts = []
    for nx, m in SKIN_MESHES:
        s = skin_sim.SkinSim.create(sm.layout(load_skin("skin1"), 0.5, sm.MeshParams(nx, m)))
        s.pressure_pa = 9580.0
        pts.append((int(s.model.nflexvert), _best_step_us(s)))
    nv, us = (np.array(x, float) for x in zip(*pts))
    expo = float(np.polyfit(np.log(nv), np.log(us), 1)[0])
    at_657 = float(us[list(nv).index(657)]) if 657 in nv else None
    return [{"section": "skin", "what": "skin sample step, native pammorph.skin (skin1 50 %, 9.58 kPa)",
             "vertices": nv.tolist(), "per_step_us": us.tolist(), "scaling_exponent": expo,
             "target": TARGET_SKIN_EXPONENT, "met": expo <= TARGET_SKIN_EXPONENT,
             "key": "skin_step_exponent", "ratio": expo, "goal_op": "<=",
             "figures": {"skin_step_exponent": expo, "skin_step_us_657": at_657}}]


def cell_skin_rtf(duration_s: float = 2.0):
    """Full-skin cell under 9.58 kPa, 1 Hz open-loop valve cycling, one core: simulated / wall time.

    ``cell_skin_rtf`` is the product's default (``stiff_modes = "quasi_static"``: the skin's
    out-of-plane dofs projected to equilibrium every control period); the same run with the
    dynamic, mass-scaled skin (``"implicit_diagonal"``, whose rib sag lags the static solution in
    this case, mjcf/cell/README.md) is reported beside it as ``cell_skin_rtf_dynamic_skin``.
    """
    from pammorph_mj.models import cell
    from pammorph_mj.sim import cell as cell_sim
    prm = cell.load_params()
    out = {}
    for mode in ("quasi_static", "implicit_diagonal"):
        sim = cell_sim.CellSimulation(prm.replace(skin_full={"stiff_modes": mode}), skin="full", skin_pressure_pa=9580.0)
        sim.reset()
        t0 = time.perf_counter()
        sim.run(duration_s, lambda t: 4.8 - 4.8 * np.sign(np.sin(2 * np.pi * t)), record_every=100)
        out[mode] = (duration_s / (time.perf_counter() - t0), sim)
    rtf, sim = out["quasi_static"]
    qs = sim.quasi_static
    return [{"section": "skin", "what": "full-skin cell, 9.58 kPa, 1 Hz open-loop cycling (quasi-static skin)",
             "sim_s": duration_s, "wall_s": duration_s / rtf, "rtf": rtf, "target": TARGET_CELL_SKIN_RTF,
             "met": rtf >= TARGET_CELL_SKIN_RTF, "key": "cell_skin_rtf", "ratio": rtf, "goal_op": ">=",
             "physics_dt_s": float(sim.model.opt.timestep), "flex_vertices": int(sim.model.nflexvert),
             "newton_iterations_per_projection": qs.iterations / qs.projections,
             "factorizations_per_projection": qs.factorizations / qs.projections,
             "figures": {"cell_skin_rtf": rtf, "cell_skin_rtf_dynamic_skin": out["implicit_diagonal"][0]}}]
