"""The UAV wing with span-morphing tips (thesis Fig. 1, §1.1) and its aileron reference.

A rectangular, untwisted wing of chord c and rest span b0 (``data/aero.toml``). Each tip ends in
``cells_per_tip`` morphing cells in series and a rigid tip cap; a cell at strain eps adds
eps x (its 9.1 cm active length) of span at the same chord, so the semispan of a tip is
s(eps) = b0/2 + n_cells l_active eps. Left and right strains are independent: differential
strain moves the lift outboard on one side and gives a rolling moment.

Aerodynamics: the lifting line (:mod:`.lifting_line`) over the full span with the section
linearised from NeuralFoil at the chord Reynolds number (:func:`.section.linearise`); profile
drag from NeuralFoil at each station's effective angle (strip theory). The aileron reference is
the same wing with its cells at rest and plain flaps deflected antisymmetrically: their
zero-lift shift is -tau delta (Glauert's tau, or the XFoil fit as an option).

Coefficients are referred to the REST wing: S0 = c b0, b0 (so that a longer wing shows its gain
in the coefficient, and roll and yaw coefficients of all configurations compare directly).
Body axes: x forward, y right, z down; roll positive right wing down, yaw positive nose right.
"""

from __future__ import annotations

import dataclasses
import functools
import math
from pathlib import Path

import numpy as np

from pammorph_mj.core.errors import ParameterError
from pammorph_mj.core.resources import package_data
from pammorph_mj.core.validation import build, check_choice, check_range, load_toml
from pammorph_mj.physics.aero import lifting_line
from pammorph_mj.physics.aero.atmosphere import G_M_S2, FlightCondition
from pammorph_mj.physics.aero.section import (
    FLAP_LAWS,
    MODEL_SIZES,
    LinearSection,
    SectionModel,
    flap_effectiveness,
    linearise,
)


@dataclasses.dataclass(frozen=True)
class SectionParams:
    airfoil: str = "naca2412"
    model_size: str = "large"
    n_crit: float = 9.0
    fit_alpha_lo_deg: float = -2.0
    fit_alpha_hi_deg: float = 6.0
    fit_n_alpha: int = 9

    def __post_init__(self):
        check_choice("model_size", self.model_size, MODEL_SIZES)
        check_range("fit_alpha_hi_deg - fit_alpha_lo_deg", self.fit_alpha_hi_deg - self.fit_alpha_lo_deg, 0.5, 30.0)

    @property
    def model(self) -> SectionModel:
        return SectionModel(self.airfoil, self.model_size, self.n_crit)


@dataclasses.dataclass(frozen=True)
class WingParams:
    chord_m: float = 0.343
    span_m: float = 2.4
    twist_deg: float = 0.0
    cells_per_tip: int = 1
    tip_cap_span_m: float = 0.02

    def __post_init__(self):
        check_range("chord_m", self.chord_m, 0.01, 10.0)
        check_range("span_m", self.span_m, 0.1, 100.0)
        check_range("twist_deg", self.twist_deg, -10.0, 10.0)
        check_range("cells_per_tip", self.cells_per_tip, 0, 20)
        check_range("tip_cap_span_m", self.tip_cap_span_m, 0.0, 1.0)


@dataclasses.dataclass(frozen=True)
class CellParams:
    span_rest_m: float = 0.14
    active_rest_m: float = 0.091
    max_strain: float = 1.0

    def __post_init__(self):
        check_range("active_rest_m", self.active_rest_m, 0.0, self.span_rest_m, lo_open=True)
        check_range("max_strain", self.max_strain, 0.0, 2.0, lo_open=True)


@dataclasses.dataclass(frozen=True)
class AircraftParams:
    mass_kg: float = 8.0
    roll_inertia_kg_m2: float = 0.72
    max_lift_coefficient: float = 1.2

    def __post_init__(self):
        check_range("mass_kg", self.mass_kg, 0.0, 1.0e4, lo_open=True)
        check_range("roll_inertia_kg_m2", self.roll_inertia_kg_m2, 0.0, 1.0e5, lo_open=True)
        check_range("max_lift_coefficient", self.max_lift_coefficient, 0.1, 3.0)


@dataclasses.dataclass(frozen=True)
class CruiseParams:
    altitude_m: float = 300.0
    airspeed_m_s: float = 18.0
    load_factor: float = 1.0

    def __post_init__(self):
        FlightCondition(self.altitude_m, self.airspeed_m_s, self.load_factor)   # the ranges of a flight condition

    @property
    def flight(self) -> FlightCondition:
        return FlightCondition(self.altitude_m, self.airspeed_m_s, self.load_factor)


@dataclasses.dataclass(frozen=True)
class AileronParams:
    chord_fraction: float = 0.25
    inner_eta: float = 0.6
    outer_eta: float = 0.9
    max_deflection_deg: float = 20.0
    flap_law: str = "glauert"

    def __post_init__(self):
        check_range("chord_fraction", self.chord_fraction, 0.0, 0.6, lo_open=True)
        check_range("inner_eta", self.inner_eta, 0.0, 1.0)
        check_range("outer_eta", self.outer_eta, self.inner_eta, 1.0, lo_open=True)
        check_range("max_deflection_deg", self.max_deflection_deg, 0.0, 30.0, lo_open=True)
        check_choice("flap_law", self.flap_law, FLAP_LAWS)


@dataclasses.dataclass(frozen=True)
class NumericsParams:
    n_modes: int = 48

    def __post_init__(self):
        check_range("n_modes", self.n_modes, 4, 400)


@dataclasses.dataclass(frozen=True)
class AeroParams:
    section: SectionParams
    wing: WingParams
    cell: CellParams
    aircraft: AircraftParams
    cruise: CruiseParams
    aileron: AileronParams
    numerics: NumericsParams

    def __post_init__(self):
        fixed = self.wing.span_m / 2 - self.wing.tip_cap_span_m - self.wing.cells_per_tip * self.cell.span_rest_m
        if fixed <= 0.0:
            raise ParameterError(f"cells_per_tip={self.wing.cells_per_tip} cells of {self.cell.span_rest_m} m and the "
                                 f"tip cap do not fit in the semispan {self.wing.span_m / 2} m")
        self.check_flyable(self.cruise.flight, "[cruise]")

    def check_flyable(self, flight: FlightCondition, name: str) -> None:
        """ParameterError unless the wing can carry n W at this condition below its stall:
        CL = n W / (q S0) <= [aircraft] max_lift_coefficient (the trim would otherwise ask for an
        angle of attack far past stall, where the linear lifting line means nothing)."""
        q = flight.dynamic_pressure_pa
        area = self.wing.span_m * self.wing.chord_m
        cl = abs(flight.load_factor) * self.aircraft.mass_kg * 9.80665 / (q * area)
        if cl > self.aircraft.max_lift_coefficient:
            raise ParameterError(
                f"{name}: the wing cannot fly {flight.airspeed_m_s:g} m/s at {flight.altitude_m:g} m with load factor "
                f"{flight.load_factor:g}: it needs CL = {cl:.2f} (air density {flight.atmosphere.density_kg_m3:.3g} kg/m^3), "
                f"above [aircraft] max_lift_coefficient = {self.aircraft.max_lift_coefficient:g} (stall); lower "
                f"the altitude or raise the airspeed (it needs >= "
                f"{flight.airspeed_m_s * (cl / self.aircraft.max_lift_coefficient) ** 0.5:.1f} m/s)")

    def replace(self, **sections) -> "AeroParams":
        """A copy with some fields of some sections replaced: ``replace(wing={"cells_per_tip": 2})``."""
        kw = {}
        for name, fields in sections.items():
            if name not in {f.name for f in dataclasses.fields(self)}:
                raise ParameterError(f"unknown section {name!r} of aero parameters")
            kw[name] = dataclasses.replace(getattr(self, name), **fields)
        return dataclasses.replace(self, **kw)


_SECTIONS = {"section": SectionParams, "wing": WingParams, "cell": CellParams, "aircraft": AircraftParams,
             "cruise": CruiseParams, "aileron": AileronParams, "numerics": NumericsParams}


def load_params(path: Path | str | None = None) -> AeroParams:
    """Reads ``data/aero.toml`` (or ``path``)."""
    path = Path(path) if path else package_data("aero.toml")
    raw = load_toml(path)
    unknown = sorted(set(raw) - set(_SECTIONS))
    if unknown:
        raise ParameterError(f"unknown section [{unknown[0]}] in {path}; allowed: {sorted(_SECTIONS)}")
    return AeroParams(**{k: build(cls, raw.get(k, {}), f"{path.name} [{k}]") for k, cls in _SECTIONS.items()})


@functools.lru_cache(maxsize=32)
def _linear_section(sp: SectionParams, re: float) -> LinearSection:
    return linearise(sp.model, re, sp.fit_alpha_lo_deg, sp.fit_alpha_hi_deg, sp.fit_n_alpha)


@dataclasses.dataclass(frozen=True)
class WingState:
    """The wing at one flight condition, angle of attack, pair of tip strains and aileron angle.

    Forces in N, moments in N m; coefficients on the rest wing (S0, b0).
    """

    alpha_deg: float
    strain_left: float
    strain_right: float
    aileron_deg: float
    dynamic_pressure_pa: float
    reference_area_m2: float
    reference_span_m: float
    solution: lifting_line.LiftingLineSolution
    profile_drag_n: float  # nan when not computed
    yaw_moment_n_m: float  # nan when not computed

    @property
    def lift_n(self) -> float:
        return self.dynamic_pressure_pa * self.solution.lift_over_q_m2

    @property
    def induced_drag_n(self) -> float:
        return self.dynamic_pressure_pa * self.solution.induced_drag_over_q_m2

    @property
    def drag_n(self) -> float:
        return self.induced_drag_n + self.profile_drag_n

    @property
    def lift_to_drag(self) -> float:
        return self.lift_n / self.drag_n

    @property
    def roll_moment_n_m(self) -> float:
        return self.dynamic_pressure_pa * self.solution.roll_moment_over_q_m3

    @property
    def lift_coefficient(self) -> float:
        return self.solution.lift_over_q_m2 / self.reference_area_m2

    @property
    def induced_drag_coefficient(self) -> float:
        return self.solution.induced_drag_over_q_m2 / self.reference_area_m2

    @property
    def roll_moment_coefficient(self) -> float:
        return self.solution.roll_moment_over_q_m3 / (self.reference_area_m2 * self.reference_span_m)

    @property
    def yaw_moment_coefficient(self) -> float:
        return self.yaw_moment_n_m / (self.dynamic_pressure_pa * self.reference_area_m2 * self.reference_span_m)


@dataclasses.dataclass(frozen=True)
class UavWing:
    """The span-morphing wing of ``params`` (see the module docstring)."""

    params: AeroParams

    @property
    def chord_m(self) -> float:
        return self.params.wing.chord_m

    @property
    def rest_semispan_m(self) -> float:
        return self.params.wing.span_m / 2

    @property
    def reference_area_m2(self) -> float:
        return self.params.wing.chord_m * self.params.wing.span_m

    @property
    def reference_span_m(self) -> float:
        return self.params.wing.span_m

    @property
    def weight_n(self) -> float:
        return self.params.aircraft.mass_kg * G_M_S2

    def semispan_m(self, strain) -> float:
        """Semispan of one tip at cell strain ``strain`` (every cell of the tip at that strain)."""
        check_range("strain", strain, 0.0, self.params.cell.max_strain)
        return self.rest_semispan_m + self.params.wing.cells_per_tip * self.params.cell.active_rest_m * float(strain)

    def cell_inboard_station_m(self, cell_index: int, strain) -> float:
        """|y| of the inboard edge of cell ``cell_index`` (0 = inboard-most) of a tip at ``strain``."""
        n = self.params.wing.cells_per_tip
        check_range("cell_index", cell_index, 0, n - 1)
        c = self.params.cell
        fixed = self.rest_semispan_m - self.params.wing.tip_cap_span_m - n * c.span_rest_m
        return fixed + cell_index * (c.span_rest_m + c.active_rest_m * float(strain))

    def linear_section(self, flight: FlightCondition) -> LinearSection:
        return _linear_section(self.params.section, float(flight.reynolds(self.chord_m)))

    def _aileron_shift(self, aileron_deg: float, flap_law: str | None):
        """Zero-lift shift function of y for antisymmetric ailerons: right down for aileron_deg > 0."""
        a = self.params.aileron
        tau = float(flap_effectiveness(a.chord_fraction, flap_law or a.flap_law))
        s0 = self.rest_semispan_m
        d = math.radians(aileron_deg)

        def shift(y):
            ay = np.abs(y)
            on = (ay >= a.inner_eta * s0) & (ay <= a.outer_eta * s0)
            return np.where(on, -tau * d * np.sign(y), 0.0)

        def deflection_deg(y):
            ay = np.abs(y)
            on = (ay >= a.inner_eta * s0) & (ay <= a.outer_eta * s0)
            return np.where(on, aileron_deg * np.sign(y), 0.0)

        return shift, deflection_deg

    def solve(self, flight: FlightCondition, alpha_deg: float, strain_left: float = 0.0, strain_right: float = 0.0,
              aileron_deg: float = 0.0, *, flap_law: str | None = None, drag: bool = True,
              roll_rate_hat: float = 0.0) -> WingState:
        """The wing at a fixed angle of attack.

        Args:
          alpha_deg: geometric angle of attack of the root section [deg].
          strain_left, strain_right: cell strain of each tip, 0 to ``max_strain``.
          aileron_deg: antisymmetric aileron deflection, right aileron trailing edge down (and
            left up) for > 0: it lifts the right wing, a negative (left-wing-down) Cl.
          flap_law: "glauert" or "xfoil_fit"; default the data file's.
          drag: also evaluate NeuralFoil's profile drag and the yaw moment (one NeuralFoil call).
          roll_rate_hat: steady roll rate p b0 / (2 V) (right wing down > 0): the right wing meets
            the air at alpha + p y / V (the quasi-steady roll-damping case).
        """
        check_range("alpha_deg", alpha_deg, -15.0, 20.0)
        if aileron_deg != 0.0 and (strain_left != 0.0 or strain_right != 0.0):
            raise ParameterError("the aileron reference is the wing with its cells at rest")
        check_range("aileron_deg", aileron_deg, -self.params.aileron.max_deflection_deg,
                    self.params.aileron.max_deflection_deg)
        sec = self.linear_section(flight)
        shift, deflection = self._aileron_shift(aileron_deg, flap_law)
        twist = math.radians(self.params.wing.twist_deg)
        a_root = math.radians(alpha_deg)
        c = self.chord_m
        sol = lifting_line.solve(
            self.semispan_m(strain_left), self.semispan_m(strain_right),
            chord_m=lambda y: np.full_like(y, c),
            alpha_rad=lambda y: a_root + twist + roll_rate_hat * 2.0 * y / self.reference_span_m,
            alpha_zero_lift_rad=lambda y: sec.zero_lift_alpha_rad + shift(y),
            lift_slope_per_rad=sec.lift_slope_per_rad, n_modes=self.params.numerics.n_modes)
        q = flight.dynamic_pressure_pa
        profile, yaw = math.nan, math.nan
        if drag:
            eff_deg = np.degrees(sol.alpha_rad - sol.induced_angle_rad())
            flap = deflection(sol.y_m)
            coef = self.params.section.model.coefficients(eff_deg, sec.re, flap_deg=flap,
                                                          hinge_x_over_c=1.0 - self.params.aileron.chord_fraction)
            w, wg = sol.span_weights_m, sol.circulation_weights_m
            d_profile = c * coef.cd  # per span / q [m]
            d_induced = sol.lift_per_span_over_q_m() * sol.induced_angle_rad()
            profile = q * float(np.sum(w * d_profile))
            yaw = q * float(np.sum(w * sol.y_m * d_profile) + np.sum(wg * sol.y_m * d_induced))
        return WingState(float(alpha_deg), float(strain_left), float(strain_right), float(aileron_deg), q,
                         self.reference_area_m2, self.reference_span_m, sol, profile, yaw)

    def trim_alpha_deg(self, flight: FlightCondition, strain_left: float = 0.0, strain_right: float = 0.0,
                       aileron_deg: float = 0.0, *, flap_law: str | None = None) -> float:
        """Angle of attack at which the wing's lift equals load factor x weight.

        The lifting line is linear in alpha, so two solves give the exact answer.
        """
        kw = dict(strain_left=strain_left, strain_right=strain_right, aileron_deg=aileron_deg,
                  flap_law=flap_law, drag=False)
        l0 = self.solve(flight, 0.0, **kw).lift_n
        l5 = self.solve(flight, 5.0, **kw).lift_n
        target = flight.load_factor * self.weight_n
        return 5.0 * (target - l0) / (l5 - l0)

    def trimmed(self, flight: FlightCondition, strain_left: float = 0.0, strain_right: float = 0.0,
                *, drag: bool = True) -> WingState:
        """The wing trimmed to lift = n W at these tip strains."""
        a = self.trim_alpha_deg(flight, strain_left, strain_right)
        return self.solve(flight, a, strain_left, strain_right, drag=drag)

    def roll_moment_coefficient(self, flight: FlightCondition, strain_left: float, strain_right: float,
                                alpha_deg: float | None = None) -> float:
        """Rolling-moment coefficient Cl (on S0 b0, positive right wing down) of a strain pair.

        Args:
          alpha_deg: the wing's angle of attack; default the trim angle of the symmetric wing at
            the mean strain (the angle the aircraft flies at when the differential is applied).
        """
        if alpha_deg is None:
            m = 0.5 * (strain_left + strain_right)
            alpha_deg = self.trim_alpha_deg(flight, m, m)
        return self.solve(flight, alpha_deg, strain_left, strain_right, drag=False).roll_moment_coefficient

    def roll_damping_coefficient(self, flight: FlightCondition, strain: float = 0.0) -> float:
        """Cl_p = dCl / d(p b0 / 2V) of the symmetric wing at ``strain`` (negative: roll damping)."""
        a = self.trim_alpha_deg(flight, strain, strain)
        return self.solve(flight, a, strain, strain, drag=False, roll_rate_hat=0.01).roll_moment_coefficient / 0.01

    def aileron_roll_moment_coefficient(self, flight: FlightCondition, aileron_deg: float,
                                        alpha_deg: float | None = None, flap_law: str | None = None) -> float:
        """Cl of the rest wing with antisymmetric ailerons at ``aileron_deg`` (right down > 0)."""
        if alpha_deg is None:
            alpha_deg = self.trim_alpha_deg(flight)
        return self.solve(flight, alpha_deg, aileron_deg=aileron_deg, flap_law=flap_law,
                          drag=False).roll_moment_coefficient
