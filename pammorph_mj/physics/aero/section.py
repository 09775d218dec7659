"""The wing section: NeuralFoil's viscous airfoil aerodynamics and the chordwise pressure.

NeuralFoil (Sharpe, arXiv:2503.16323; networks trained on XFoil runs) is called through
AeroSandbox's ``Airfoil.get_aero_from_neuralfoil``, which builds the airfoil geometry (NACA
4-digit here), fits NeuralFoil's 8-weight Kulfan parameters and returns CL, CD, CM, an
``analysis_confidence`` and the boundary-layer edge velocity ratio ``ue/V`` at 32 stations per
surface (x/c = (2i + 1)/64, the midpoints of 32 equal panels).

Chordwise pressure. Outside the boundary layer the flow is inviscid and steady, so Bernoulli
gives the pressure coefficient at the edge, which the thin layer transmits to the wall:
``Cp = 1 - (ue/V)^2`` (sign of ue aside: it is negative upstream of the stagnation point). The
load across the section is ``dCp(x) = Cp_lower - Cp_upper`` and its chordwise integral is the
normal-force coefficient ``c_n = cl cos(alpha) + cd sin(alpha)``. We represent dCp as the
piecewise-linear interpolant of the 32 stations, held constant over the first and last half
panel (x/c < 1/64 and > 63/64): a finite-radius leading edge has a finite pressure peak, not
thin-airfoil theory's 1/sqrt(x) singularity, and this is the midpoint rule of NeuralFoil's own
panels. The integral matches c_n to about 1.5 % in attached flow (tests).

Basic and additional loading (Abbott & von Doenhoff, *Theory of Wing Sections*, §4.3, §8.1): in
the linear range dCp(x; alpha) = dCp_basic(x) + cl * g(x), with g the additional loading per
unit section lift (unit integral) and dCp_basic the camber loading at zero lift (zero integral).
Both come from a least-squares fit of NeuralFoil's dCp over an angle range; the lifting line
then sets cl at each span station and the field follows.

Flap (the aileron reference). Thin-airfoil theory (Glauert 1927, ARC R&M 1095; Abbott & von
Doenhoff §4.3): a plain trailing-edge flap of chord fraction E = cf/c deflected by delta shifts
the zero-lift angle by -tau delta with tau = 1 - (theta_h - sin theta_h)/pi,
cos(theta_h) = 2E - 1. AeroSandbox's NeuralFoil path has no deflected geometry: it shifts alpha
by an XFoil-fitted effectiveness 1 - (1 - E)^2.751 and scales CD by a Hoerner fit; we offer that
effectiveness as the alternative and use its drag factor for the flap's profile drag.
"""

from __future__ import annotations

import dataclasses
import functools
import math

import numpy as np

from pammorph_mj.core.errors import ParameterError
from pammorph_mj.core.validation import check_choice, check_range

MODEL_SIZES = ("xxsmall", "xsmall", "small", "medium", "large", "xlarge", "xxlarge", "xxxlarge")
N_STATIONS = 32  # NeuralFoil's boundary-layer stations per surface
STATION_X = (2.0 * np.arange(N_STATIONS) + 1.0) / (2.0 * N_STATIONS)  # nf.bl_x_points
FLAP_LAWS = ("glauert", "xfoil_fit")


# --- flap effectiveness ---------------------------------------------------------------------

def flap_effectiveness_glauert(chord_fraction):
    """Thin-airfoil flap effectiveness tau = -d(alpha_L0)/d(delta) (Glauert).

    Args:
      chord_fraction: flap chord / section chord, E in (0, 1].
    Returns:
      tau = 1 - (theta_h - sin theta_h) / pi with cos(theta_h) = 2E - 1 (tau(0.25) = 0.609).
    """
    e = np.asarray(chord_fraction, dtype=float)
    check_range("chord_fraction", e, 0.0, 1.0, lo_open=True)
    th = np.arccos(2.0 * e - 1.0)
    return 1.0 - (th - np.sin(th)) / math.pi


def flap_effectiveness_xfoil_fit(chord_fraction):
    """AeroSandbox's XFoil-fitted flap effectiveness 1 - (1 - E)^2.751 (viscous; tau(0.25) = 0.547)."""
    e = np.asarray(chord_fraction, dtype=float)
    check_range("chord_fraction", e, 0.0, 1.0, lo_open=True)
    return 1.0 - (1.0 - e) ** 2.751428551177291


def flap_effectiveness(chord_fraction, law: str = "glauert"):
    check_choice("flap law", law, FLAP_LAWS)
    return flap_effectiveness_glauert(chord_fraction) if law == "glauert" else flap_effectiveness_xfoil_fit(chord_fraction)


# --- the chordwise field ---------------------------------------------------------------------

def _knots():
    """Knots of the chordwise interpolant: 0, the 32 stations, 1."""
    return np.concatenate([[0.0], STATION_X, [1.0]])


def _extend(values):
    """Station values [..., 32] -> knot values [..., 34] (held constant over the end half panels)."""
    v = np.asarray(values, dtype=float)
    return np.concatenate([v[..., :1], v, v[..., -1:]], axis=-1)


@dataclasses.dataclass(frozen=True)
class ChordwiseField:
    """A piecewise-linear function of x/c on [0, 1] (zero outside), with exact antiderivatives.

    Attributes:
      values: ``[..., 32]`` values at NeuralFoil's stations; the field is held constant from
        x/c = 0 to the first station and from the last station to x/c = 1.
    """

    values: np.ndarray

    def __post_init__(self):
        v = np.asarray(self.values, dtype=float)
        if v.shape[-1] != N_STATIONS:
            raise ParameterError(f"a chordwise field has {N_STATIONS} station values, got shape {v.shape}")
        object.__setattr__(self, "values", v)

    def __call__(self, x_over_c):
        """Field at ``x_over_c`` (scalar field only)."""
        x = np.asarray(x_over_c, dtype=float)
        out = np.interp(x, _knots(), _extend(self.values))
        return np.where((x < 0.0) | (x > 1.0), 0.0, out)

    def integral(self):
        """Integral over the chord, int_0^1 f d(x/c) (``[...]``)."""
        return np.trapezoid(_extend(self.values), _knots(), axis=-1)

    def _cumulative(self):
        t = _knots()
        v = _extend(self.values)
        h = np.diff(t)
        s = np.diff(v, axis=-1) / h
        # F1, F2 at the knots
        f1_seg = v[..., :-1] * h + s * h**2 / 2.0
        f1 = np.concatenate([np.zeros(v.shape[:-1] + (1,)), np.cumsum(f1_seg, axis=-1)], axis=-1)
        f2_seg = f1[..., :-1] * h + v[..., :-1] * h**2 / 2.0 + s * h**3 / 6.0
        f2 = np.concatenate([np.zeros(v.shape[:-1] + (1,)), np.cumsum(f2_seg, axis=-1)], axis=-1)
        return t, v, s, f1, f2

    def second_antiderivative(self, x_over_c):
        """F2(x) = int_0^x int_0^u f dv du, for a scalar field (``values`` of shape [32]).

        Beyond the chord the field is zero, so F2 continues linearly past x/c = 1 and is 0 below 0.
        """
        if self.values.ndim != 1:
            raise ParameterError("second_antiderivative needs a single field (values of shape [32])")
        t, v, s, f1, f2 = self._cumulative()
        x = np.asarray(x_over_c, dtype=float)
        xc = np.clip(x, 0.0, 1.0)
        k = np.clip(np.searchsorted(t, xc, side="right") - 1, 0, len(t) - 2)
        d = xc - t[k]
        out = f2[k] + f1[k] * d + v[k] * d**2 / 2.0 + s[k] * d**3 / 6.0
        out = out + f1[-1] * np.maximum(x - 1.0, 0.0)
        return np.where(x < 0.0, 0.0, out)


@dataclasses.dataclass(frozen=True)
class SurfacePressure:
    """Pressure coefficients on the two surfaces at NeuralFoil's stations.

    Attributes:
      alpha_deg: ``[...]`` angles of attack.
      cp_upper, cp_lower: ``[..., 32]`` Cp = 1 - (ue/V)^2 at x/c = ``STATION_X``.
      cl, cd: ``[...]`` NeuralFoil's section coefficients at the same condition.
    """

    alpha_deg: np.ndarray
    cp_upper: np.ndarray
    cp_lower: np.ndarray
    cl: np.ndarray
    cd: np.ndarray

    @property
    def delta_cp(self) -> ChordwiseField:
        """Cp_lower - Cp_upper: the net upward load across the section, over q."""
        return ChordwiseField(self.cp_lower - self.cp_upper)

    @property
    def normal_force_coefficient(self):
        """c_n from the section's lift and drag: cl cos(alpha) + cd sin(alpha)."""
        a = np.radians(self.alpha_deg)
        return self.cl * np.cos(a) + self.cd * np.sin(a)


@dataclasses.dataclass(frozen=True)
class SectionCoefficients:
    cl: np.ndarray
    cd: np.ndarray
    cm: np.ndarray
    confidence: np.ndarray


@functools.lru_cache(maxsize=16)
def _airfoil(name: str):
    import warnings

    import aerosandbox as asb

    with warnings.catch_warnings():   # AeroSandbox warns of an unknown name; the refusal below says it once
        warnings.simplefilter("ignore", UserWarning)
        af = asb.Airfoil(name)
    if af.coordinates is None or len(af.coordinates) < 10:
        raise ParameterError(f"airfoil {name!r} has no coordinates in AeroSandbox (a NACA 4-digit name such as "
                             "naca2412, or a name of its UIUC database)")
    return af


@dataclasses.dataclass(frozen=True)
class SectionModel:
    """NeuralFoil on one airfoil.

    Attributes:
      airfoil: an AeroSandbox airfoil name ("naca2412", "naca0012", or a UIUC database name).
      model_size: NeuralFoil network size (``MODEL_SIZES``).
      n_crit: e^N transition criterion (9: an average wind tunnel / calm air).
    """

    airfoil: str = "naca2412"
    model_size: str = "large"
    n_crit: float = 9.0

    def __post_init__(self):
        check_choice("model_size", self.model_size, MODEL_SIZES)
        check_range("n_crit", self.n_crit, 1.0, 18.0)
        _airfoil(self.airfoil)

    def _run(self, alpha_deg, re, flap_deg=0.0, hinge_x_over_c=0.75):
        import aerosandbox as asb

        a = np.atleast_1d(np.asarray(alpha_deg, dtype=float))
        check_range("alpha_deg", a, -25.0, 25.0)
        check_range("reynolds", re, 1.0e3, 1.0e9)
        flap = np.asarray(flap_deg, dtype=float)
        surfaces = None
        if np.any(flap != 0.0):
            check_range("hinge_x_over_c", hinge_x_over_c, 0.0, 1.0, lo_open=True, hi_open=True)
            surfaces = [asb.ControlSurface(deflection=flap, hinge_point=float(hinge_x_over_c))]
        return a, _airfoil(self.airfoil).get_aero_from_neuralfoil(
            alpha=a, Re=re, n_crit=self.n_crit, model_size=self.model_size,
            control_surfaces=surfaces, include_360_deg_effects=False)

    def coefficients(self, alpha_deg, re, flap_deg=0.0, hinge_x_over_c=0.75) -> SectionCoefficients:
        """CL, CD, CM (quarter chord) and NeuralFoil's confidence, ``[n]`` for n angles.

        Args:
          alpha_deg: angles of attack [deg], scalar or ``[n]``.
          re: chord Reynolds number, scalar or ``[n]``.
          flap_deg: trailing-edge flap deflection, down positive (AeroSandbox's model).
        """
        _, r = self._run(alpha_deg, re, flap_deg, hinge_x_over_c)
        return SectionCoefficients(*(np.atleast_1d(np.asarray(r[k], dtype=float))
                                     for k in ("CL", "CD", "CM", "analysis_confidence")))

    def surface_pressure(self, alpha_deg, re) -> SurfacePressure:
        """Cp on both surfaces from NeuralFoil's edge velocities, ``[n, 32]``."""
        a, r = self._run(alpha_deg, re)
        ue_u = np.stack([np.atleast_1d(r[f"upper_bl_ue/vinf_{i}"]) for i in range(N_STATIONS)], axis=-1)
        ue_l = np.stack([np.atleast_1d(r[f"lower_bl_ue/vinf_{i}"]) for i in range(N_STATIONS)], axis=-1)
        return SurfacePressure(a, 1.0 - ue_u**2, 1.0 - ue_l**2,
                               np.atleast_1d(np.asarray(r["CL"], dtype=float)),
                               np.atleast_1d(np.asarray(r["CD"], dtype=float)))


@dataclasses.dataclass(frozen=True)
class LinearSection:
    """The section linearised at one Reynolds number (what the lifting line needs).

    Attributes:
      re: chord Reynolds number of the fit.
      lift_slope_per_rad: a0 = dcl/dalpha (least squares of NeuralFoil's CL over the range).
      zero_lift_alpha_rad: alpha_L0.
      basic: dCp at zero lift, zero chordwise integral (camber loading).
      additional: dCp per unit cl, unit chordwise integral.
      pressure_lift_slope_per_rad: d(int dCp)/dalpha of the pressure fit (check: close to a0).
      alpha_range_deg: the fitted range (the linear model's validity).
      min_confidence: NeuralFoil's lowest analysis_confidence over the fit.
      upper, lower: Cp on each surface at zero lift; upper_per_cl, lower_per_cl: their change
        per unit cl (from the same fit, with alpha = alpha_L0 + cl / pressure_lift_slope).
    """

    re: float
    lift_slope_per_rad: float
    zero_lift_alpha_rad: float
    basic: ChordwiseField
    additional: ChordwiseField
    pressure_lift_slope_per_rad: float
    alpha_range_deg: tuple[float, float]
    min_confidence: float
    upper: ChordwiseField
    upper_per_cl: ChordwiseField
    lower: ChordwiseField
    lower_per_cl: ChordwiseField

    def cl(self, alpha_rad):
        return self.lift_slope_per_rad * (np.asarray(alpha_rad) - self.zero_lift_alpha_rad)

    def delta_cp(self, cl) -> ChordwiseField:
        """dCp station values ``[..., 32]`` for section lift ``cl`` (``[...]``)."""
        c = np.asarray(cl, dtype=float)[..., None]
        return ChordwiseField(self.basic.values + c * self.additional.values)

    def surface_cp(self, surface: str, cl) -> ChordwiseField:
        """Cp of one surface ("upper" or "lower") for section lift ``cl``."""
        check_choice("surface", surface, ("upper", "lower"))
        c = np.asarray(cl, dtype=float)[..., None]
        at0, per = (self.upper, self.upper_per_cl) if surface == "upper" else (self.lower, self.lower_per_cl)
        return ChordwiseField(at0.values + c * per.values)


def linearise(section: SectionModel, re: float, alpha_lo_deg: float = -2.0, alpha_hi_deg: float = 6.0,
              n_alpha: int = 9) -> LinearSection:
    """Fits cl = a0 (alpha - alpha_L0) and dCp = basic + cl g to NeuralFoil over an angle range."""
    check_range("alpha_hi_deg - alpha_lo_deg", alpha_hi_deg - alpha_lo_deg, 0.5, 30.0)
    check_range("n_alpha", n_alpha, 2, 200)
    a_deg = np.linspace(alpha_lo_deg, alpha_hi_deg, n_alpha)
    sp = section.surface_pressure(a_deg, re)
    conf = section.coefficients(a_deg, re).confidence
    a = np.radians(a_deg)
    slope, icept = np.polyfit(a, sp.cl, 1)
    alpha_l0 = -icept / slope
    dcp = sp.delta_cp.values  # [n, 32]
    b1, b0 = np.polyfit(a, dcp, 1)  # per station: dCp = b0 + b1 alpha
    f1 = ChordwiseField(b1)
    p_slope = float(f1.integral())
    unit = ChordwiseField(b1 / p_slope)
    at_l0 = ChordwiseField(b0 + b1 * alpha_l0)
    basic = ChordwiseField(at_l0.values - float(at_l0.integral()) * unit.values)
    surf = {}
    for name, cp in (("upper", sp.cp_upper), ("lower", sp.cp_lower)):
        s1, s0 = np.polyfit(a, cp, 1)
        surf[name] = ChordwiseField(s0 + s1 * alpha_l0)
        surf[name + "_per_cl"] = ChordwiseField(s1 / p_slope)
    return LinearSection(float(re), float(slope), float(alpha_l0), basic, unit, p_slope,
                         (float(alpha_lo_deg), float(alpha_hi_deg)), float(np.min(conf)), **surf)
