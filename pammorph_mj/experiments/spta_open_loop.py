"""``spta-open-loop``: the SPTA driven by open-loop valve signals (thesis §2.3.8, Fig. 11, 31-33).

Each (signal, frequency, supply, flow) case is one run of the SPTA plugin model through the one
loop (:class:`pammorph_mj.sim.coupling.SptaSimulation`, or a batch of them) from rest at
atmospheric PAM pressure. Per case
the summary gives the peak-to-peak plate displacement and the PAM pressure range over the last
cycle; ``steady_strain_90psig`` is the PAM strain after holding the valve fully open at 90 psig,
next to the static equilibrium of :func:`pammorph_mj.models.spta.static_strain`
(:func:`pammorph_mj.sim.coupling.steady_strain`).
"""

from __future__ import annotations

import itertools

import numpy as np

from pammorph_mj.sim import batch as batch_mod, coupling

from pammorph_mj.models import spta as spta_mod
from pammorph_mj.control.signals import SHAPES, valve_signal
from pammorph_mj.output.results import ExperimentResult, Figure, Line, Panel, Table
from pammorph_mj.core.units import m_to_in, pa_to_kpa_gauge, psig_to_pa
from pammorph_mj.core.inputs import Parameters


def physics_dt_s() -> float:
    """The physics step: the SPTA model's own (spta.toml [mechanics] timestep_s, or its override)."""
    return float(spta_mod.load_params().mechanics.timestep_s)


def _name(shape, freq, psig, flow):
    return f"{shape}_{freq:g}hz_{psig:g}psig_{flow}"


def _cases(params):
    """Every (signal, frequency, supply, flow) case: (combos, durations in whole cycles, valve signals)."""
    flows = params.flow_amplitudes_v
    combos = list(itertools.product(params.signals, params.freqs_hz, params.supplies_psig, flows))
    durations = []
    for shape, freq, psig, flow in combos:
        duration = max(params.cycles / freq, params.min_duration_s)
        durations.append(float(np.ceil(duration * freq) / freq))   # whole cycles
    signals = [lambda t, shape=shape, freq=freq, amp=float(flows[flow]):
               float(valve_signal(shape, freq, amp, np.asarray(t))) for shape, freq, _, flow in combos]
    return combos, durations, signals


def _simulate(combos, durations, signals, model, dt, rec_every) -> list:
    """The histories of the cases, in the batches that batch.plan_batches finds fastest (a batch
    gives the numbers of its single runs bit for bit, tests/test_batch.py; each supply is its
    simulation's dynprm); a group of one runs through loop.run."""
    histories = [None] * len(combos)
    sims = {}
    for group in batch_mod.plan_batches(durations):
        if len(group) == 1:
            k = group[0]
            psig = combos[k][2]
            sim = sims.get(psig)
            if sim is None:
                sim = sims[psig] = coupling.SptaSimulation(psig_to_pa(psig), spta=model, physics_dt_s=dt)
            sim.reset()
            histories[k] = sim.run(durations[k], signals[k], record_every=rec_every)
        else:
            b = batch_mod.SptaBatch(len(group), np.array([psig_to_pa(combos[k][2]) for k in group]),
                                    spta=model, physics_dt_s=dt)
            b.reset()
            for k, h in zip(group, b.run(np.array([durations[k] for k in group]), [signals[k] for k in group],
                                         record_every=rec_every)):
                histories[k] = h
    return histories


def _case_outputs(combos, histories, flows):
    """One time-series table per case, and its figures over the last cycle: (tables, cases)."""
    cases, tables = [], []
    for (shape, freq, psig, flow), h in zip(combos, histories):
        amp = float(flows[flow])
        last = h.last(1.0 / freq)
        name = _name(shape, freq, psig, flow)
        tables.append(Table(name, {
            "time_s": h.time_s, "voltage_v": h.voltage_v,
            "p_gauge_kpa": pa_to_kpa_gauge(h.p_pa),
            "displacement_in": m_to_in(h.displacement_m),
            "pam_force_n": h.pam_force_n, "spring_force_n": h.spring_force_n,
            "mdot_valve_g_s": h.mdot_valve_kg_s * 1e3, "mdot_pam_g_s": h.mdot_pam_kg_s * 1e3,
        }))
        cases.append({
            "signal": shape, "freq_hz": freq, "supply_psig": psig, "flow": flow, "amplitude_v": amp,
            "displacement_pp_in": float(m_to_in(np.ptp(h.displacement_m[last]))),
            "displacement_mean_in": float(m_to_in(np.mean(h.displacement_m[last]))),
            "p_min_gauge_kpa": float(pa_to_kpa_gauge(h.p_pa[last].min())),
            "p_max_gauge_kpa": float(pa_to_kpa_gauge(h.p_pa[last].max())),
            "force_pp_n": float(np.ptp(h.pam_force_n[last])),
            "eps_max": float(h.eps.max()),
        })
    return tables, cases


def _figures(params) -> list[Figure]:
    """One figure per (signal, supply): PAM force, displacement and pressure at each frequency."""
    flows = params.flow_amplitudes_v
    figures = []
    for shape in params.signals:
        for psig in params.supplies_psig:
            panels = []
            for freq in params.freqs_hz:
                for col, label in (("pam_force_n", "PAM force (N)"), ("displacement_in", "displacement (in)"),
                                   ("p_gauge_kpa", "PAM pressure (kPa gauge)")):
                    lines = tuple(Line(_name(shape, freq, psig, fl), "time_s", col, label=f"{fl} flow")
                                  for fl in flows)
                    panels.append(Panel(f"{freq:g} Hz", "time (s)", label, lines))
            figures.append(Figure(f"open_loop_{shape}_{psig:g}psig",
                                  f"SPTA open loop, {shape} valve signal, {psig:g} psig (thesis Fig. 31-33)",
                                  tuple(panels), ncols=3))
    return figures


def _cases_table(cases) -> Table:
    """The per-case figures as numbers (the signal as its index in SHAPES)."""
    case_cols = {k: np.array([c[k] for c in cases], dtype=float)
                 for k in ("freq_hz", "supply_psig", "amplitude_v", "displacement_pp_in", "p_min_gauge_kpa",
                           "p_max_gauge_kpa", "force_pp_n")}
    case_cols["signal_index"] = np.array([SHAPES.index(c["signal"]) for c in cases], dtype=float)
    return Table("cases", case_cols)


def run(params: Parameters, quick: bool = False) -> ExperimentResult:
    """Every case from rest, then the steady strain at 90 psig."""
    dt = physics_dt_s()
    rec_every = max(1, int(round(1.0 / (params.record_hz * dt))))
    model = spta_mod.Spta()
    combos, durations, signals = _cases(params)
    histories = _simulate(combos, durations, signals, model, dt, rec_every)
    tables, cases = _case_outputs(combos, histories, params.flow_amplitudes_v)
    tables.append(_cases_table(cases))

    steady = coupling.steady_strain(90.0, dt, float(params.steady_hold_s), spta=model)
    tube = spta_mod.load_spta_pneumatics().tube()   # the plumbing every case (single or batched) uses
    summary = {
        "cases": cases,
        "steady_strain_90psig": steady["simulated"],
        "steady_strain_90psig_static": steady["static"],
        "steady_90psig": steady,
        "physics_dt_s": dt,
        "tube": {"length_in": m_to_in(tube.length_m), "loss_model": tube.loss_model},
        "quick": quick,
    }
    notes = [
        "Displacement is the plate position from rest (PAM at atmospheric pressure), positive = contraction.",
        "Each case starts from rest with the PAM at atmospheric pressure; peak-to-peak figures use the last cycle.",
    ]
    return ExperimentResult("spta-open-loop", tables, _figures(params), summary, notes=notes)
