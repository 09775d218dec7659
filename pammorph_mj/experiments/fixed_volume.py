"""``fixed-volume``: the 15 in^3 vessel of thesis §2.3.7 (Fig. 21–27) through 4 in and 24 in tubes.

Every (tube length, loss model, signal shape, frequency, flow level) case is one element of a
numpy batch per frequency. Per case the summary gives the pressure range over the last cycle,
the 10–90 % rise time of square signals and the air-mass balance.
"""

from __future__ import annotations

import itertools

import numpy as np

from pammorph_mj.control.signals import SHAPES, waveform
from pammorph_mj.physics import pneumatics as pn
from pammorph_mj.physics.pneumatics.vessel import simulate_vessel
from pammorph_mj.output.results import ExperimentResult, Figure, Line, Panel, Table
from pammorph_mj.core.units import in3_to_m3, in_to_m, pa_to_kpa_gauge, psig_to_pa
from pammorph_mj.core.inputs import Parameters


def rise_time_10_90(t, p, t0, t1):
    """10-90 % rise time of the pressure between its min and max within [t0, t1)."""
    sel = (t >= t0) & (t < t1)
    tt, pp = t[sel], p[sel]
    lo, hi = pp.min(), pp.max()
    i_min = int(np.argmin(pp))
    after = slice(i_min, None)
    ta, pa = tt[after], pp[after]
    p10, p90 = lo + 0.1 * (hi - lo), lo + 0.9 * (hi - lo)
    i10 = int(np.argmax(pa >= p10))
    i90 = int(np.argmax(pa >= p90))
    def cross(i, level):
        if i == 0:
            return ta[0]
        return np.interp(level, [pa[i - 1], pa[i]], [ta[i - 1], ta[i]])
    return float(cross(i90, p90) - cross(i10, p10))


def _batch_signal(prm, combos, flows, freq):
    """The valve signals of one frequency's batch: each case's shape and flow amplitude."""
    shapes = [s for (_, _, s, _) in combos]
    amps = np.array([flows[f] for (_, _, _, f) in combos])
    shape_ids = {s: np.array([sh == s for sh in shapes]) for s in set(shapes)}

    def sig(t):
        phase = 2 * np.pi * freq * t
        w = np.zeros(len(combos))
        for s, mask in shape_ids.items():
            w = np.where(mask, waveform(s, phase), w)
        return prm.valve.neutral_v - amps * w   # amplitudes checked against the 0-10 V range above

    return sig


def _simulate(params, prm, supply, volume, dt, record_every):
    """Every case, one numpy batch per frequency: (per-case figures, time series by case)."""
    flows = params.flow_amplitudes_v
    cases, series = [], {}
    for freq in params.freqs_hz:
        combos = list(itertools.product(params.tube_lengths_in, params.loss_models, params.signals, flows))
        tubes = [pn.default_tube(in_to_m(L), model) for (L, model, _, _) in combos]
        sig = _batch_signal(prm, combos, flows, freq)
        n_cycles = int(params.cycles[str(float(freq))])
        duration = n_cycles / freq
        hist = simulate_vessel(prm, tubes, supply, volume, sig, duration, dt, len(combos), record_every)
        mb = hist.mass_balance_rel_error()
        t = hist.time_s
        t0 = (n_cycles - 1) / freq
        last = t >= t0 - 1e-12
        for j, (L, model, shape, flow) in enumerate(combos):
            p = hist.p_pa[:, j]
            case = {
                "tube_length_in": L, "loss_model": model, "signal": shape, "freq_hz": freq, "flow": flow,
                "p_min_pa": float(p[last].min()), "p_max_pa": float(p[last].max()),
                "rise_time_10_90_s": rise_time_10_90(t, p, t0, t0 + 1.0 / freq) if shape == "square" else None,
                "mass_balance_rel_error": float(mb[j]),
                # Eq. 4 with alpha_in != alpha_out does not keep P V = m R T: the drift of P V / (R T)
                # from the air mass actually delivered, relative to the mass, at the end of the run
                "eq4_pv_mass_drift_rel": float(hist.pv_mass_drift_rel()[j]),
            }
            cases.append(case)
            series[(L, model, shape, freq, flow)] = (t, hist.voltage_v[:, j], p, hist.mdot_valve_kg_s[:, j])
    return cases, series


def _series_tables(params, series) -> list[Table]:
    """One time-series table per (tube, signal, frequency, flow), both loss models side by side."""
    tables = []
    keys = sorted({(L, s, f, fl) for (L, _, s, f, fl) in series}, key=lambda k: (k[1], k[0], k[2], k[3]))
    for (L, shape, freq, flow) in keys:
        name = f"{shape}_{freq:g}hz_{flow}_tube{L:g}in"
        cols = {}
        for model in params.loss_models:
            t, u, p, q = series[(L, model, shape, freq, flow)]
            cols.setdefault("time_s", t)
            cols.setdefault("voltage_v", u)
            cols[f"p_gauge_kpa_{model}"] = pa_to_kpa_gauge(p)
            cols[f"mdot_valve_g_s_{model}"] = q * 1e3
        tables.append(Table(name, cols))
    return tables


def _pressure_figures(params) -> list[Figure]:
    """One figure per signal shape: the vessel pressure of every tube, frequency and flow, fv7 vs fv13."""
    flows = params.flow_amplitudes_v
    figures = []
    for shape in params.signals:
        panels = []
        for L in params.tube_lengths_in:
            for freq in params.freqs_hz:
                for flow in flows:
                    name = f"{shape}_{freq:g}hz_{flow}_tube{L:g}in"
                    lines = tuple(Line(name, "time_s", f"p_gauge_kpa_{m}", label=m, style=_STYLES.get(m, "-."))
                                  for m in params.loss_models)
                    panels.append(Panel(f"{L:g} in tube, {freq:g} Hz, {flow} flow", "time (s)",
                                        "vessel pressure (kPa gauge)", lines))
        figures.append(Figure(f"pressure_{shape}", f"Fixed 15 in^3 vessel, {shape} valve signal, "
                              f"{params.supply_psig:g} psig supply: {' vs '.join(params.loss_models)} "
                              "(thesis Fig. 22-27: fv7 and fv13)",
                              tuple(panels), ncols=len(params.freqs_hz) * len(flows)))
    return figures


_STYLES = {"fv13": "-", "fv7": "--", "isothermal": ":"}


def _isothermal_vs_fv13(params, series) -> dict | None:
    """max |P_isothermal - P_fv13| (kPa) over each series with both models, and the largest; None
    when the run has not both models."""
    if not {"fv13", "isothermal"} <= set(params.loss_models):
        return None
    per = {}
    for (L, model, shape, freq, flow), (t, _, p, _) in series.items():
        if model == "fv13":
            p_iso = series[(L, "isothermal", shape, freq, flow)][2]
            per[f"{shape}_{freq:g}hz_{flow}_tube{L:g}in"] = float(np.max(np.abs(p_iso - p)) / 1e3)
    return {"max": max(per.values()), "per_series": per}


def _cases_table(cases) -> Table:
    """The per-case figures as numbers (a missing rise time is nan; loss model, flow, signal coded)."""
    case_cols = {k: np.array([c[k] if c[k] is not None else np.nan for c in cases], dtype=float)
                 for k in ("tube_length_in", "freq_hz", "p_min_pa", "p_max_pa", "rise_time_10_90_s",
                           "mass_balance_rel_error", "eq4_pv_mass_drift_rel")}
    case_cols["loss_model_fv13"] = np.array([c["loss_model"] == "fv13" for c in cases], dtype=float)
    case_cols["loss_model_isothermal"] = np.array([c["loss_model"] == "isothermal" for c in cases], dtype=float)
    case_cols["flow_high"] = np.array([c["flow"] == "high" for c in cases], dtype=float)
    case_cols["signal_index"] = np.array([SHAPES.index(c["signal"]) for c in cases], dtype=float)
    return Table("cases", case_cols)


def _fv7_factors(params, prm, supply) -> dict:
    """fv7 attenuation of Eq. 14 in SI units across the range of end pressures seen, per tube."""
    air = prm.air
    return {f"{L:g}in": {"p_d_200kpa_abs": float(pn.fv7_factor(2e5, in_to_m(L), pn.default_tube(0.0).bore_m, air)),
                         "p_d_supply": float(pn.fv7_factor(supply.pressure_pa, in_to_m(L),
                                                           pn.default_tube(0.0).bore_m, air))}
            for L in params.tube_lengths_in}


_NOTES = (
    "fv7 (Eq. 14) evaluated in SI units attenuates the flow by the factor in 'fv7_factor' (>= 0.99 "
    "for 24 in of 1/4 in bore tube), so fv7 behaves almost like a lossless tube; it does not reproduce "
    "the thesis's 'fills far too slowly' with 24 in of tubing. See docs/pneumatics.md.",
    "Eq. 4 with alpha_in = 1.4 and alpha_out = 1.0 has no temperature state: each fill/exhaust cycle "
    "leaves P V / (R T) above the air mass actually delivered (eq4_pv_mass_drift_rel). The air mass is "
    "integrated separately and conserved to rounding (mass_balance_rel_error).",
)


def run(params: Parameters, quick: bool = False) -> ExperimentResult:
    """Every case in batches per frequency, then the time series, pressure figures and case table."""
    prm = pn.load_params(law=params.orifice_law)
    supply = pn.Supply(psig_to_pa(params.supply_psig))
    volume = in3_to_m3(params.vessel_volume_in3)
    dt = float(params.dt_s)
    record_every = max(1, int(round(1.0 / (params.record_hz * dt))))
    cases, series = _simulate(params, prm, supply, volume, dt, record_every)
    tables = _series_tables(params, series) + [_cases_table(cases)]
    iso = _isothermal_vs_fv13(params, series)
    summary = {
        "cases": cases,
        # the compressible isothermal tube (choking, Churchill friction factor) against the
        # thesis's fv13 (mean-density Darcy drop), same valve signal: largest pressure difference
        **({} if iso is None else {"isothermal_vs_fv13_max_dp_kpa": iso["max"],
                                   "isothermal_vs_fv13_dp_kpa": iso["per_series"]}),
        "fv7_factor": _fv7_factors(params, prm, supply),
        "max_mass_balance_rel_error": float(max(c["mass_balance_rel_error"] for c in cases)),
        "max_eq4_pv_mass_drift_rel": float(max(abs(c["eq4_pv_mass_drift_rel"]) for c in cases)),
        "valve_full_area_m2": float(prm.areas.in2[0]),
        "dt_s": dt,
        "quick": quick,
    }
    return ExperimentResult("fixed-volume", tables, _pressure_figures(params), summary, notes=list(_NOTES))
