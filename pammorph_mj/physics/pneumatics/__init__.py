"""The pneumatic stack: air, orifice flow, the MPYE valve, tubing, chamber and supply.

Every function is vectorised over a batch axis; :class:`PneumaticLine` advances N lines at
once. :func:`load_params` reads ``pammorph_mj/data/pneumatics.toml``.
"""

from __future__ import annotations

from pathlib import Path

from pammorph_mj.core import overrides, resources
from pammorph_mj.physics.pneumatics.air import Air
from pammorph_mj.physics.pneumatics.chamber import ChamberLaw, fill_rate_choked, gas_temperature, pressure_rate
from pammorph_mj.physics.pneumatics.line import PneumaticLine, PneumaticParams, StepFlows
from pammorph_mj.physics.pneumatics.orifice import (LAWS, OrificeLaw, choked_flow, discharge_coefficient, mass_flow,
                                            signed_mass_flow, sonic_term, subsonic_term)
from pammorph_mj.physics.pneumatics.supply import Supply
from pammorph_mj.physics.pneumatics.tubing import (LOSS_MODELS, DelayLine, Tube, darcy_pressure_drop, friction_factor,
                                           fv7_factor, fv13_flow, split_delay)
from pammorph_mj.physics.pneumatics.valve import ValveAreas, ValveSpec, areas_from_nominal_flow, nominal_max_area
from pammorph_mj.core.validation import build, load_toml
from pammorph_mj.core.errors import ParameterError

_SECTIONS = {"air", "orifice", "chamber", "valve", "tube"}


def load_config(path: Path | str | None = None) -> dict:
    """The raw tables of a pneumatics TOML file (default: the package's data file)."""
    path = Path(path) if path is not None else resources.package_data("pneumatics.toml")
    raw = load_toml(path)
    unknown = sorted(set(raw) - _SECTIONS)
    if unknown:
        raise ParameterError(f"{path.name}: unknown section [{unknown[0]}]; allowed: {sorted(_SECTIONS)}")
    return raw


def load_params(path: Path | str | None = None, law: str | None = None, areas_csv: Path | str | None = None,
                **valve_overrides) -> PneumaticParams:
    """Builds the shared pneumatic parameters.

    Args:
      path: a pneumatics TOML file; default the package's.
      law: overrides ``[orifice] law``.
      areas_csv: a measured valve area table; default the tables derived from the nominal flow.
      valve_overrides: overrides of ``[valve]`` keys (e.g. ``spool_time_constant_s=0.005``).
    """
    raw = load_config(path)
    name = str(path or "pneumatics.toml")
    air = build(Air, raw.get("air", {}), f"{name} [air]")
    orifice_tbl = dict(raw.get("orifice", {}))
    if law is not None:
        orifice_tbl["law"] = law
    orifice = build(OrificeLaw, orifice_tbl, f"{name} [orifice]")
    chamber = build(ChamberLaw, raw.get("chamber", {}), f"{name} [chamber]")
    valve = build(ValveSpec, {**raw.get("valve", {}), **valve_overrides}, f"{name} [valve]")
    if areas_csv is not None:
        areas = ValveAreas.from_csv(areas_csv, (valve.deadband_low_v, valve.deadband_high_v),
                                    (valve.signal_min_v, valve.signal_max_v))
    else:
        areas = areas_from_nominal_flow(valve, air, orifice)
    return PneumaticParams(air, orifice, chamber, valve, areas)


@overrides.cached
def load_valve_spec(path: Path | str | None = None) -> ValveSpec:
    """The valve's constants alone (``[valve]``): signal range, neutral, deadband, ... (cached:
    controllers and signal generators ask for them often)."""
    return build(ValveSpec, load_config(path).get("valve", {}), f"{path or 'pneumatics.toml'} [valve]")


def default_tube(length_m: float, loss_model: str = "fv13", path: Path | str | None = None, **kw) -> Tube:
    """A tube of the given length with the data file's bore."""
    raw = load_config(path)
    tbl = {**raw.get("tube", {}), "length_m": length_m, "loss_model": loss_model, **kw}
    return build(Tube, tbl, "tube")


__all__ = [
    "Air", "ChamberLaw", "DelayLine", "LAWS", "LOSS_MODELS", "OrificeLaw", "PneumaticLine", "PneumaticParams", "split_delay",
    "StepFlows", "Supply", "Tube", "ValveAreas", "ValveSpec", "areas_from_nominal_flow", "choked_flow",
    "darcy_pressure_drop", "default_tube", "discharge_coefficient", "fill_rate_choked", "friction_factor",
    "fv7_factor", "fv13_flow", "gas_temperature", "load_config", "load_params", "load_valve_spec", "mass_flow", "nominal_max_area",
    "pressure_rate", "signed_mass_flow", "sonic_term", "subsonic_term",
]
