"""The allowed values of every experiment parameter, and the rules that relate them.

Read by :mod:`pammorph_mj.experiments` before a runner is called (and when the catalogue loads a
definition), so a bad ``--set``/``--grid`` value or a bad TOML value is refused in one line before
any computation. A parameter without an entry here is still checked against the type of its
value in the definition (:func:`pammorph_mj.core.inputs.infer`).

Ranges are the physically meaningful or numerically safe ones, not the thesis values: e.g. a
supply pressure may not exceed the top of the PAM table the simulation interpolates in
(``p_gauge_psi_max`` of ``pam_spta.toml`` / ``xframe.toml [pam.grid]``), because the run would
leave the table and diverge.

Choice lists are spelt out, each beside the constant of the module that owns it;
``tests/test_faults.py`` checks them against the modules' own constants.
"""

from __future__ import annotations

import functools

from pammorph_mj.core import units
from pammorph_mj.core.errors import ParameterError
from pammorph_mj.core.inputs import Bool, ListOf, Num, Schema, Str, TableOf, less_than, rule
from pammorph_mj.physics.pam import pam_table_max_psig
from pammorph_mj.models import spta
from pammorph_mj.physics.pneumatics import load_valve_spec

SHAPES = ("sine", "triangle", "square")          # control/signals.py SHAPES
LOSS_MODELS = ("none", "fv7", "fv13", "isothermal")   # pneumatics/tubing.py LOSS_MODELS
ORIFICE_LAWS = ("continuous", "thesis", "iso6358")   # pneumatics/orifice.py LAWS
TRANSVERSE = ("eq19", "eq27")                    # skin/laminate.py TRANSVERSE_LAWS
SKIN_MODELS = ("fe", "fd", "reduced")          # models/cell.py SKIN_MODELS (tested equal)


@functools.lru_cache(maxsize=None)
def _record_rate(rate_key: str, dt_key: str):
    @rule(rate_key, dt_key)
    def check(p):
        if rate_key in p and dt_key in p and p[rate_key] * p[dt_key] > 1.0 + 1e-9:
            raise ParameterError(f"{rate_key}={p[rate_key]!r} exceeds the physics rate 1/{dt_key} = "
                                 f"{1.0 / p[dt_key]:g} Hz")
    return check


def _spta_record_rate(p: dict, origin) -> None:
    """record_hz at most the SPTA model's physics rate (1 / spta.toml [mechanics] timestep_s, as
    overridden for this run); called with the run's model parameters applied."""
    dt = float(spta.load_params().mechanics.timestep_s)
    if p["record_hz"] * dt > 1.0 + 1e-9:
        raise ParameterError(f"{origin('record_hz')}: record_hz={p['record_hz']!r} exceeds the physics rate "
                             f"1/timestep_s of spta.toml [mechanics] = {1.0 / dt:g} Hz")


def _valve_char_voltages(p: dict, origin) -> None:
    """Fill voltages below the valve's lower deadband edge less its closing margin, exhaust
    voltages above the upper edge plus the margin (pneumatics.toml [valve], as overridden for
    this run): each opens the one port fully to one side."""
    v = load_valve_spec()
    for key, lo, hi in (("fill_voltages_port2_v", 0.0, v.deadband_low_v - v.closing_margin_v),
                        ("exhaust_voltages_port2_v", v.deadband_high_v + v.closing_margin_v, 10.0)):
        bad = [u for u in p[key] if not lo <= u <= hi]
        if bad:
            raise ParameterError(f"{origin(key)}: {key}={p[key]!r} has {bad[0]!r} outside [{lo:g}, {hi:g}] V "
                                 "(the valve's deadband edge and closing margin, pneumatics.toml [valve])")


#: rules that need the model's data files (with the run's model parameters applied)
MODEL_RULES = {"spta-open-loop": (_spta_record_rate,), "spta-closed-loop": (_spta_record_rate,),
               "valve-char": (_valve_char_voltages,)}


@rule("cycles", "freqs_hz")
def _cycles_cover_freqs(p):
    if "cycles" in p and "freqs_hz" in p:
        for f in p["freqs_hz"]:
            if str(float(f)) not in p["cycles"]:
                raise ParameterError(f"freqs_hz has {float(f)!r} but cycles={p['cycles']!r} has no entry for it "
                                     f"(cycles keys are frequencies as written by str(float(f)))")


@rule("skin", "load_kpa")
def _reduced_skin_unloaded(p):
    loads = p.get("load_kpa")
    if p.get("skin") == "reduced" and loads is not None and any(float(q) != 0.0 for q in
                                                                 (loads if isinstance(loads, list) else [loads])):
        raise ParameterError(f"load_kpa={loads!r}: skin='reduced' carries no out-of-plane load "
                             "(use skin='fe', or load_kpa=0)")


@rule("load_kpa")
def _loads_include_unloaded(p):
    if "load_kpa" in p and 0.0 not in [float(q) for q in p["load_kpa"]]:
        raise ParameterError(f"load_kpa={p['load_kpa']!r} must include 0.0 (the unloaded curve: the closed form's "
                             "and the thesis points')")


@functools.lru_cache(maxsize=None)
def schemas() -> dict[str, Schema]:
    """Every experiment's schema, by id (read once: the PAM table tops come from the data files)."""
    top_s = pam_table_max_psig("spta")      # psig
    top_x = pam_table_max_psig("xframe")    # psig
    top_x_kpa = round(float(units.pa_to_kpa_gauge(units.psig_to_pa(top_x))), 1)
    spta_supply = Num(1.0, top_s, unit="psig (top of the SPTA PAM table, pam_spta.toml)")
    cell_supply = dict(lo=0.0, hi=top_x_kpa, unit="kPa gauge (top of the x-frame PAM table, xframe.toml)")
    return _schemas(spta_supply, cell_supply, top_x)


def _schemas(spta_supply, cell_supply, top_x) -> dict[str, Schema]:
    """Every experiment's schema, by family (one table, in the definitions' order)."""
    out: dict[str, Schema] = {}
    for family in (_cell_schemas, _fixed_volume_schemas, _skin_schemas, _spta_schemas, _aero_and_xframe_schemas):
        out.update(family(spta_supply, cell_supply, top_x))
    return out


def _cell_schemas(spta_supply, cell_supply, top_x) -> dict[str, Schema]:
    return {
    "cell-static": Schema({
        "p_min_kpa": Num(**cell_supply),
        "p_max_kpa": Num(**cell_supply, lo_open=True),
        "n_points": Num(2, 200, integer=True),
        "prediction_points": Num(2, 10000, integer=True),
        "scene_frame_s": Num(0.0, 1.0, unit="s (0: no scene)"),
        "skin": Str(SKIN_MODELS),
        "load_kpa": ListOf(Num(0.0, 100.0, unit="kPa (out-of-plane, on the FMC)"), unique=True),
        "case_strains": ListOf(Num(0.0, 1.5), unique=True),
        "case_p_min_kpa": Num(**cell_supply),
        "case_p_max_kpa": Num(**cell_supply, lo_open=True),
        "case_strain_tol": Num(0.0, 0.1, lo_open=True),
        "case_max_holds": Num(1, 20, integer=True),
    }, (less_than("p_min_kpa", "p_max_kpa"), less_than("case_p_min_kpa", "case_p_max_kpa"),
        _reduced_skin_unloaded, _loads_include_unloaded)),
    "cell-design": Schema({
        "pop_size": Num(2, 10000, integer=True),
        "n_gen": Num(1, 10000, integer=True),
        "seed": Num(0, 2**31 - 1, integer=True),
        "sensitivity": Bool(),
        "workers": Num(0, 1024, integer=True),
        "scheduler": Str(),
        "cache_dir": Str(),
        "max_evaluations": Num(0, 10**9, integer=True),
    }),
    "cell-dynamic": Schema({
        "supply_kpa": Num(**cell_supply, lo_open=True),
        "freq_hz": Num(0.0, 20.0, lo_open=True, unit="Hz"),
        "cycles": Num(1, 100, integer=True),
        "sample_hz": Num(1.0, 1e5, unit="Hz"),
        "ref_min_strain": Num(0.0, 1.5),
        "ref_max_strain": Num(0.0, 1.5),
        "zn_rtol": Num(0.0, 0.5, lo_open=True),
        "tuning_cycles": Num(1, 100, integer=True),
        "gain_scales": ListOf(Num(0.0, 10.0, lo_open=True)),
        "scene_frame_s": Num(0.0, 1.0, lo_open=True, unit="s"),
        "tuning_reference_candidates": Bool(),
        "skin": Str(SKIN_MODELS),
        "load_kpa": Num(0.0, 100.0, unit="kPa (out-of-plane, on the FMC; 0: no loaded runs)"),
    }, (less_than("ref_min_strain", "ref_max_strain"), _reduced_skin_unloaded)),
    }


def _fixed_volume_schemas(spta_supply, cell_supply, top_x) -> dict[str, Schema]:
    return {
    "fixed-volume": Schema({
        "vessel_volume_in3": Num(0.1, 1000.0, unit="in^3"),
        "supply_psig": Num(1.0, 145.0, unit="psig"),
        "tube_lengths_in": ListOf(Num(0.0, 500.0, unit="in")),
        "loss_models": ListOf(Str(LOSS_MODELS)),
        "signals": ListOf(Str(SHAPES)),
        "freqs_hz": ListOf(Num(0.01, 200.0, unit="Hz")),
        "flow_amplitudes_v": TableOf(Num(0.0, 4.8, lo_open=True, unit="V")),
        "cycles": TableOf(Num(1, 1000, integer=True)),
        "dt_s": Num(1e-7, 1e-3, unit="s"),
        "record_hz": Num(1.0, 1e7, unit="Hz"),
        "orifice_law": Str(ORIFICE_LAWS),
    }, (_cycles_cover_freqs, _record_rate("record_hz", "dt_s"))),
    }


def _skin_schemas(spta_supply, cell_supply, top_x) -> dict[str, Schema]:
    return {
    "fmc-design": Schema({
        "laminate": Str(),
        "angle_max_deg": Num(1.0, 90.0, unit="deg"),
        "n_angles": Num(2, 10001, integer=True),
        "fmcs": ListOf(Str()),
    }),
    "honeycomb-design": Schema({
        "cell": Str(),
        "n_angles": Num(2, 10001, integer=True),
        "global_strain_max": Num(0.01, 1.0),
        "n_strains": Num(3, 10001, integer=True),
    }),
    "skin-in-plane": Schema({
        "skins": ListOf(Str()),
        "cell_skin": Str(),
        "fmcs": ListOf(Str()),
        "strip_width_mm": Num(1.0, 1000.0, unit="mm"),
        "strain_max": Num(0.01, 2.0),
        "n_strains": Num(2, 100001, integer=True),
        "transverse": Str(TRANSVERSE),
        "design_margin": Num(0.0, 1.0),
        "simulated_samples": Num(2, 1001, integer=True),
    }),
    "skin-out-of-plane": Schema({
        "skins": ListOf(Str()),
        "strains": ListOf(Num(0.0, 1.5)),
        "loads_kpa": ListOf(Num(0.0, 100.0, unit="kPa")),
        "limit_mm": Num(0.0, 100.0, lo_open=True, unit="mm"),
        "dynamic_skins": ListOf(Str()),
        "dynamic_strain": Num(0.0, 1.5),
        "dynamic_load_kpa": Num(0.0, 100.0, unit="kPa"),
        "dynamic_chord_vertices": Num(3, 65, integer=True),
        "dynamic_rows_between_ribs": Num(1, 17, integer=True),
        "step_cost_meshes": ListOf(ListOf(Num(1, 65, integer=True), min_len=2, max_len=2)),
        "step_cost_steps": Num(1, 100000, integer=True),
        "convergence_strain": Num(0.0, 1.5),
        "convergence_load_kpa": Num(0.0, 100.0, lo_open=True, unit="kPa"),
        "cell_pressure_kpa": Num(0.0, 700.0, lo_open=True, unit="kPa gauge"),
        "crossing_strains": ListOf(Num(0.0, 1.5), min_len=2),
        "mesh_error_goal": Num(0.0, 1.0, lo_open=True),
    }),
    }


def _spta_schemas(spta_supply, cell_supply, top_x) -> dict[str, Schema]:
    return {
    "spta-open-loop": Schema({
        "signals": ListOf(Str(SHAPES)),
        "freqs_hz": ListOf(Num(0.01, 100.0, unit="Hz")),
        "supplies_psig": ListOf(spta_supply),
        "flow_amplitudes_v": TableOf(Num(0.0, 4.8, lo_open=True, unit="V")),
        "cycles": Num(1, 1000, integer=True),
        "min_duration_s": Num(0.0, 60.0, unit="s"),
        "record_hz": Num(10.0, 1e6, unit="Hz"),     # <= the model's physics rate (checked by the runner)
        "steady_hold_s": Num(0.01, 10.0, unit="s"),
    }),
    "spta-closed-loop": Schema({
        "supply_psig": spta_supply,
        "steady_hold_s": Num(0.01, 10.0, unit="s"),
        "operating_fraction": Num(0.05, 0.95),
        "peak_to_peak_in": Num(0.0, 0.3, lo_open=True, unit="in"),
        "zn_step_in": Num(0.0, 0.2, lo_open=True, unit="in"),
        "zn_duration_s": Num(0.0, 10.0, lo_open=True, unit="s"),
        "zn_discard_s": Num(0.0, 10.0, unit="s"),
        "zn_kp_lo": Num(0.0, 1e6, lo_open=True, unit="V/m"),
        "zn_kp_hi": Num(0.0, 1e6, lo_open=True, unit="V/m"),
        "zn_rtol": Num(0.0, 0.5, lo_open=True),
        "integral_factor": Num(0.0, 10.0),
        "filter_cutoff_hz": Num(0.0, 1e4, lo_open=True, unit="Hz"),
        "filter_order": Num(1, 8, integer=True),
        "derivative_tau_s": Num(0.0, 1.0, unit="s"),
        "sweep_freqs_hz": ListOf(Num(0.01, 200.0, unit="Hz")),
        "settle_s": Num(0.0, 10.0, unit="s"),
        "fit_periods": Num(1, 100, integer=True),
        "waveform_freqs_hz": ListOf(Num(0.01, 200.0, unit="Hz")),
        "rotor_fundamental_hz": Num(0.01, 200.0, unit="Hz"),
        "rotor_periods": Num(1, 1000, integer=True),
        "butterworth_cutoffs_hz": ListOf(Num(0.0, 1e4, lo_open=True, unit="Hz")),
        "butterworth_freq_hz": Num(0.01, 200.0, unit="Hz"),
        "scene_freq_hz": Num(0.01, 200.0, unit="Hz"),
        "scene_frame_hz": Num(1.0, 1e5, unit="Hz"),
        "record_hz": Num(10.0, 1e6, unit="Hz"),
    }, (less_than("zn_kp_lo", "zn_kp_hi"), less_than("zn_discard_s", "zn_duration_s"))),
    "valve-char": Schema({
        "vessel_volume_in3": Num(0.1, 1000.0, unit="in^3"),
        "supply_psig": Num(1.0, 145.0, unit="psig"),
        "fill_voltages_port2_v": ListOf(Num(0.0, 10.0, unit="V")),
        "exhaust_voltages_port2_v": ListOf(Num(0.0, 10.0, unit="V")),
        "duration_s": Num(0.0, 60.0, lo_open=True, unit="s"),
        "dt_s": Num(1e-7, 1e-3, unit="s"),
        "noise_pa": Num(0.0, 1e4, unit="Pa"),
        "seed": Num(0, 2**32 - 1, integer=True),
    }),
    }


def _aero_and_xframe_schemas(spta_supply, cell_supply, top_x) -> dict[str, Schema]:
    return {
    "aero-loads": Schema({
        "supply_kpa": Num(0.0, 700.0, lo_open=True, unit="kPa gauge"),
        "uniform_kpa": Num(0.0, 50.0, unit="kPa"),
        "deflection_limit_mm": Num(0.0, 100.0, lo_open=True, unit="mm"),
        "climb_airspeed_m_s": Num(5.0, 60.0, unit="m/s"),
        "climb_angle_deg": Num(0.0, 30.0, unit="deg"),
        "pullup_airspeed_m_s": Num(5.0, 60.0, unit="m/s"),
        "pullup_load_factor": Num(1.0, 6.0),
        "gust_velocity_m_s": Num(0.0, 20.0, unit="m/s"),
        "field_update_s": Num(0.001, 0.1, unit="s (a whole number of 1 ms control periods)"),
        "scene_exaggeration": Num(1.0, 1000.0),
    }),
    "roll-control": Schema({
        "cell_ku_v_m": Num(0.0, 1e5, lo_open=True, unit="V/m"),
        "cell_tu_s": Num(0.0, 10.0, lo_open=True, unit="s"),
        "mean_strain": Num(0.1, 0.9),
        "pre_hold_s": Num(0.0, 10.0, unit="s"),
        "step_differential": Num(0.0, 1.6, lo_open=True),
        "step_hold_s": Num(0.01, 10.0, unit="s"),
        "sine_differential": Num(0.0, 1.6, lo_open=True),
        "sine_freqs_hz": ListOf(Num(0.1, 200.0, unit="Hz"), unique=True),
        "sine_cycles": Num(3, 100, integer=True),
        "table_grid": Num(2, 201, integer=True),
        "airspeed_m_s": Num(0.0, 60.0, unit="m/s (0: the cruise of data/aero.toml)"),
        "deflection_limit_mm": Num(0.0, 100.0, lo_open=True, unit="mm"),
        "skin": Str(SKIN_MODELS),
    }),
    "span-morphing": Schema({
        "n_strains": Num(2, 1001, integer=True),
        "cells_per_tip": ListOf(Num(1, 5, integer=True)),
        "n_differential": Num(3, 1001, integer=True),
        "n_aileron": Num(3, 1001, integer=True),
        "mesh_chord_vertices": Num(3, 401, integer=True),
        "mesh_span_vertices": Num(2, 401, integer=True),
    }),
    "xframe": Schema({
        "kinematics_points": Num(2, 1001, integer=True),
        "kinematics_pull_n": Num(0.0, 1e4, lo_open=True, unit="N"),
        "settle_s": Num(0.0, 10.0, lo_open=True, unit="s"),
        "sweep_duration_s": Num(0.0, 600.0, lo_open=True, unit="s"),
        "sweep_sample_hz": Num(1.0, 1e5, unit="Hz"),
        "scene_frame_hz": Num(0.1, 1e4, unit="Hz"),
        "pressure_psig": Num(0.0, top_x, lo_open=True, unit="psig (top of the x-frame PAM table, xframe.toml)"),
        "force_curve_points": Num(2, 1001, integer=True),
        "mts_cycles": Num(1, 100, integer=True),
        "skin_force_full_n": Num(0.0, 1e5, lo_open=True, unit="N"),
        "ramp_s": Num(0.0, 600.0, lo_open=True, unit="s"),
        "hold_s": Num(0.0, 600.0, unit="s"),
    }),
    }


def schema(experiment_id: str) -> Schema:
    """The schema of one experiment (an empty one, type checks only, for an unknown id)."""
    return schemas().get(experiment_id, Schema())
