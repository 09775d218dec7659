"""Benchmarks of the native skin (``pammorph.skin``, ``pammorph.skinrom``): the skin sample's step
cost against its vertex count, and the real-time factor of the cell on the converged skin. Section functions for bench/run.py."""

from __future__ import annotations

import time

import numpy as np

#: skin sample meshes (chord vertices, rows between ribs): 111 to 4785 flex vertices
SKIN_MESHES = ((3, 1), (5, 3), (9, 3), (17, 3), (13, 7), (25, 7), (33, 7))
TARGET_SKIN_EXPONENT = 1.1
TARGET_CELL_SKIN_RTF = 20.0
TARGET_CELL_SKIN_BATCH16 = 0.7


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
        nv = int(s.model.nflexvert)
        pts.append((nv, _best_step_us(s, n=1000 if nv < 2000 else 200)))
    nv, us = (np.array(x, float) for x in zip(*pts))
    expo = float(np.polyfit(np.log(nv), np.log(us), 1)[0])
    at_657 = float(us[list(nv).index(657)]) if 657 in nv else None
    return [{"section": "skin", "what": "skin sample step, native pammorph.skin (skin1 50 %, 9.58 kPa)",
             "vertices": nv.tolist(), "per_step_us": us.tolist(), "scaling_exponent": expo,
             "target": TARGET_SKIN_EXPONENT, "met": expo <= TARGET_SKIN_EXPONENT,
             "key": "skin_step_exponent", "ratio": expo, "goal_op": "<=",
             "figures": {"skin_step_exponent": expo, "skin_step_us_657": at_657}}]


def _cycle_volts(t):
    return 4.8 - 4.8 * np.sign(np.sin(2 * np.pi * t))


def _rtf(sim, duration_s: float, repeats: int) -> float:
    best = np.inf
    for _ in range(repeats):
        sim.reset()
        t0 = time.perf_counter()
        sim.run(duration_s, _cycle_volts, record_every=max(1, int(round(0.05 / sim.dt))),
                control_dt_s=max(sim.dt, sim.default_control_dt_s))
        best = min(best, time.perf_counter() - t0)
    return duration_s / best


def cell_skin_rtf(duration_s: float = 2.0, repeats: int = 5):
    """The cell on the converged skin under 9.58 kPa, 1 Hz open-loop valve cycling, one core:
    simulated / wall time (best of ``repeats`` runs from reset, at the cell's physics step: the
    best of five, as a shared 2-core machine gives single runs 1.6x apart).

    ``cell_skin_rtf`` is the cell as built by default (``cell.DEFAULT_SKIN``, the converged FE
    skin reduced to its Ritz coordinates, ``skin="fe"``: the ``pammorph.skinrom`` plugin's Newton
    every step); beside it the finite-difference skin with its native quasi-static projection (``skin="fd"``) as
    ``cell_skin_rtf_fd_mesh``, and the reduced cell (one skin tendon, no out-of-plane skin) in the
    same loop as ``cell_skin_rtf_reduced_cell`` (what the converged skin costs on top of it).
    """
    from pammorph_mj.sim import cell as cell_sim
    fe = cell_sim.CellSimulation(skin_pressure_pa=9580.0)      # the default skin
    assert fe.skin == "fe", fe.skin
    rtf = _rtf(fe, duration_s, repeats)
    fd = _rtf(cell_sim.CellSimulation(skin="fd", skin_pressure_pa=9580.0), 0.5, 1)
    red = _rtf(cell_sim.CellSimulation(skin="reduced"), duration_s, repeats)
    diag = fe.skin_rom.diagnostics(fe.data)
    return [{"section": "skin", "what": "cell on the converged FE skin (reduced), 9.58 kPa, 1 Hz open-loop cycling",
             "sim_s": duration_s, "wall_s": duration_s / rtf, "rtf": rtf, "target": TARGET_CELL_SKIN_RTF,
             "met": rtf >= TARGET_CELL_SKIN_RTF, "key": "cell_skin_rtf", "ratio": rtf, "goal_op": ">=",
             "physics_dt_s": float(fe.model.opt.timestep), "rank": fe.skin_rom.rom.rank,
             "newton_iterations_last_step": float(diag["iterations"]),
             "figures": {"cell_skin_rtf": rtf, "cell_skin_rtf_fd_mesh": fd, "cell_skin_rtf_reduced_cell": red}}]


def cell_skin_batch16(nsim: int = 16, nthread: int = 2, nstep: int = 400):
    """Per-simulation cost of the cell on its default converged skin (``skin="fe"``) in a
    ``mujoco.batch.Batch`` of ``nsim`` (``nthread`` threads) over one serial simulation, the same
    ``nstep`` steps of a filling valve at 9.58 kPa (best of two): ``cell_skin_batch16_over_serial``
    (1/nthread is perfect scaling); the reduced cell's ratio beside it."""
    from pammorph_mj.sim import cell as cell_sim
    ratio, serial, batched = _batch_ratio(cell_sim.CellSimulation(skin_pressure_pa=9580.0), nsim, nthread, nstep)
    reduced = _batch_ratio(cell_sim.CellSimulation(skin="reduced"), nsim, nthread, nstep)[0]
    return [{"section": "skin", "what": f"cell on the converged FE skin (reduced), Batch of {nsim} ({nthread} threads) per sim / serial",
             "n": nsim, "serial_us_per_step": serial / nstep * 1e6, "batch_us_per_sim_step": batched / nstep * 1e6,
             "target": TARGET_CELL_SKIN_BATCH16, "met": ratio <= TARGET_CELL_SKIN_BATCH16,
             "key": "cell_skin_batch16_over_serial", "ratio": ratio, "goal_op": "<=",
             "figures": {"cell_skin_batch16_over_serial": ratio, "cell_batch16_over_serial_reduced_cell": reduced}}]


def _batch_ratio(sim, nsim: int, nthread: int, nstep: int):
    """(Batch per-simulation time / serial time, serial s, batch s per simulation), best of two."""
    import mujoco
    import mujoco.batch
    valve = sim.line.supply_actuator
    serial = batched = np.inf
    for _ in range(2):
        sim.reset()
        sim.data.ctrl[valve] = 9.6
        t0 = time.perf_counter()
        mujoco.mj_step(sim.model, sim.data, nstep=nstep)
        serial = min(serial, time.perf_counter() - t0)
        b = mujoco.batch.Batch(sim.model, nsim, nthread=nthread)
        b.reset(keyframe=sim.home_key)
        b.bind("ctrl")[:, valve] = 9.6
        t0 = time.perf_counter()
        b.step(nstep=nstep)
        batched = min(batched, (time.perf_counter() - t0) / nsim)
    return batched / serial, serial, batched
