"""Aerodynamics of the span-morphing wing: atmosphere, section, lifting line, wing, loads.

What each library gives: AeroSandbox the ISA atmosphere and the airfoil geometry, NeuralFoil the
section's viscous coefficients and boundary-layer edge velocities (hence the chordwise
pressure); the lifting line over the full asymmetric span is ours (Glauert's series), as is the
mapping of the pressure field onto a skin mesh. See ``docs/aero.md``.

Modules: :mod:`.atmosphere` (ISA, flight condition), :mod:`.section` (NeuralFoil, chordwise
pressure, flap effectiveness), :mod:`.lifting_line` (Prandtl / Glauert), :mod:`.wing` (the UAV of
``data/aero.toml`` with morphing tips and the aileron reference), :mod:`.loads` (pressure per
triangle of a skin mesh), :mod:`.roll` (roll-moment table of the two tip strains, 1-DOF roll).
"""

from pammorph_mj.physics.aero.atmosphere import Atmosphere, FlightCondition, isa
from pammorph_mj.physics.aero.lifting_line import LiftingLineSolution, solve
from pammorph_mj.physics.aero.loads import (
    CellPressureField,
    SkinPlacement,
    UniformPressure,
    triangle_chord_averages,
)
from pammorph_mj.physics.aero.section import (
    ChordwiseField,
    LinearSection,
    SectionModel,
    flap_effectiveness,
    flap_effectiveness_glauert,
    flap_effectiveness_xfoil_fit,
    linearise,
)
from pammorph_mj.physics.aero.wing import AeroParams, UavWing, WingState, load_params

__all__ = [
    "AeroParams",
    "Atmosphere",
    "CellPressureField",
    "ChordwiseField",
    "FlightCondition",
    "LiftingLineSolution",
    "LinearSection",
    "SectionModel",
    "SkinPlacement",
    "UavWing",
    "UniformPressure",
    "WingState",
    "flap_effectiveness",
    "flap_effectiveness_glauert",
    "flap_effectiveness_xfoil_fit",
    "isa",
    "linearise",
    "load_params",
    "solve",
    "triangle_chord_averages",
]
