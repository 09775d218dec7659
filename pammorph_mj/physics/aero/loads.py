"""The aerodynamic pressure over a morphing cell's skin, as values on the skin's own mesh.

What the skin model consumes is a pressure per triangle in the convention of
:func:`pammorph_mj.physics.plate.pressure_vertex_forces` (positive pushes against the triangle's
normal), so a field plugs into every existing load path: ``pressure_vertex_forces(pos, tri,
field.triangle_pressure_pa(pos, tri))``. A :class:`UniformPressure` is the thesis's lead-shot load
(1.92 / 4.79 / 9.58 kPa, §3.4.2) through the same door.

The aerodynamic field at a point of the cell at chord fraction u = x/c and wing station y is

    net:    p = -q [dCp_basic(u) + cl(y) g(u)]             (one sheet carrying the section's load)
    upper:  p =  q Cp_upper(u; cl(y))                        (the upper skin, normal out of the wing)
    lower:  p =  q Cp_lower(u; cl(y))                        (the lower skin, normal out of the wing)

with cl(y) the lifting line's section lift at the current tip strains and the chordwise shapes
from NeuralFoil (:class:`.section.LinearSection`). Pressures are gauge, against the free-stream
static pressure (the wing's interior vented to it). The net field's chordwise integral is cl
exactly, so the field integrated over the skin is the lifting line's lift on the cell.

Mapping onto a mesh: the mesh lives in the cell's frame, x along the chord (leading edge at
``leading_edge_x_m``, ``chord_sign`` +1 when x grows towards the trailing edge), y along the span
from the cell's inboard edge at ``inboard_edge_y_m`` outboard. The mesh's CURRENT positions are
used, so the field follows the skin as it stretches: a vertex's wing station is the cell's
inboard station plus its y. Each triangle gets the exact average of the chordwise shape over
its projected area (2 x the second divided difference of the shape's second antiderivative at
its three chord fractions) times the spanwise factor at its centroid: chordwise exact on any
mesh, spanwise second order.

A skin that takes its load as a few smooth modes instead of per-triangle values evaluates the
same law at points (:meth:`CellPressureField.point_pressure_pa`) and projects it by a
quadrature exact on the chordwise shapes (:func:`chord_quadrature`).
"""

from __future__ import annotations

import dataclasses

import numpy as np

from pammorph_mj.core.errors import ParameterError
from pammorph_mj.core.validation import check_choice, check_range
from pammorph_mj.physics.aero.atmosphere import FlightCondition
from pammorph_mj.physics.aero.lifting_line import LiftingLineSolution
from pammorph_mj.physics.aero.section import STATION_X, ChordwiseField
from pammorph_mj.physics.aero.wing import UavWing

SURFACES = ("net", "upper", "lower")
_TOL = 1e-9


def triangle_chord_averages(field: ChordwiseField, u_tri) -> np.ndarray:
    """Exact area averages of a chordwise field over triangles, from their chord fractions.

    For f(u) on a triangle with vertex chord fractions u0 <= u1 <= u2 and any spanwise extent,
    int f dA = 2 A F2[u0, u1, u2] (F2 the second antiderivative, [..] the divided difference):
    the triangle's width is a hat in u, and integrating by parts twice leaves F2 at its kinks.

    Args:
      field: a single chordwise field.
      u_tri: ``[nt, 3]`` chord fractions of the triangles' vertices.
    Returns:
      ``[nt]`` averages.
    """
    u = np.sort(np.asarray(u_tri, dtype=float), axis=1)
    f2 = field.second_antiderivative(u)
    u0, u1, u2 = u[:, 0], u[:, 1], u[:, 2]
    g01 = u1 - u0
    g12 = u2 - u1
    g02 = u2 - u0
    # first divided differences, with their confluent limit F2' = F1 at coincident points
    f1 = _first_antiderivative(field)
    d01 = np.where(g01 > _TOL, (f2[:, 1] - f2[:, 0]) / np.where(g01 > _TOL, g01, 1.0), f1(0.5 * (u0 + u1)))
    d12 = np.where(g12 > _TOL, (f2[:, 2] - f2[:, 1]) / np.where(g12 > _TOL, g12, 1.0), f1(0.5 * (u1 + u2)))
    dd = np.where(g02 > _TOL, (d12 - d01) / np.where(g02 > _TOL, g02, 1.0), 0.5 * field(u1))
    return 2.0 * dd


def _first_antiderivative(field: ChordwiseField):
    """F1(u) = int_0^u f (by the field's own piecewise-linear representation)."""
    t, v, s, f1, _ = field._cumulative()

    def f(u):
        x = np.asarray(u, dtype=float)
        xc = np.clip(x, 0.0, 1.0)
        k = np.clip(np.searchsorted(t, xc, side="right") - 1, 0, len(t) - 2)
        d = xc - t[k]
        return np.where(x < 0.0, 0.0, f1[k] + v[k] * d + s[k] * d**2 / 2.0)

    return f


def chord_quadrature(points_per_panel: int = 3, u_max: float = 1.0, breaks=()) -> tuple[np.ndarray, np.ndarray]:
    """Composite Gauss-Legendre nodes and weights over the chord fractions [0, ``u_max``], one
    panel between each pair of the chordwise fields' knots (0, NeuralFoil's stations, 1) and of
    the extra ``breaks`` (e.g. element edges, so that each element's share is exact too).

    Exact for a chordwise field (linear between the knots) times any polynomial of degree
    <= 2 ``points_per_panel`` - 2, so its Legendre moments of degree <= 2 need 2 points per panel
    and its square's 3.

    Returns:
      (u ``[n]``, weights ``[n]`` summing to ``u_max``).
    """
    check_range("points_per_panel", points_per_panel, 1, 16)
    check_range("u_max", u_max, 0.0, 1.0, lo_open=True)
    t = np.union1d(np.concatenate([[0.0], STATION_X, [1.0]]), np.asarray(breaks, float))
    t = np.concatenate([t[(t >= 0.0) & (t < u_max - _TOL)], [u_max]])
    g, w = np.polynomial.legendre.leggauss(points_per_panel)
    lo, h = t[:-1, None], np.diff(t)[:, None]
    return (lo + 0.5 * h * (g + 1.0)).ravel(), (0.5 * h * w).ravel()


@dataclasses.dataclass(frozen=True)
class UniformPressure:
    """A uniform pressure on every triangle (the thesis's lead-shot loads), plate convention."""

    pressure_pa: float

    def triangle_pressure_pa(self, positions, triangles, *args, **kwargs) -> np.ndarray:
        return np.full(np.asarray(triangles).shape[0], float(self.pressure_pa))

    def point_pressure_pa(self, positions, *args, **kwargs) -> np.ndarray:
        return np.full(np.asarray(positions).shape[0], float(self.pressure_pa))


@dataclasses.dataclass(frozen=True)
class SkinPlacement:
    """Where a skin mesh sits on the wing.

    Attributes:
      tip: "right" or "left".
      cell_index: which cell of the tip (0 = inboard-most).
      leading_edge_x_m: its leading edge's mesh x; chord_sign: +1 if mesh x grows towards the
        trailing edge, -1 otherwise.
      inboard_edge_y_m: mesh y of the cell's inboard edge; mesh y grows outboard.
      surface: "net", "upper" or "lower" (see the module docstring).
    """

    tip: str = "right"
    cell_index: int = 0
    leading_edge_x_m: float = -0.1715
    chord_sign: float = 1.0
    inboard_edge_y_m: float = 0.0
    surface: str = "net"

    def __post_init__(self):
        check_choice("tip", self.tip, ("right", "left"))
        check_choice("chord_sign", self.chord_sign, (1.0, -1.0))
        check_choice("surface", self.surface, SURFACES)
        check_range("cell_index", self.cell_index, 0, 100)


@dataclasses.dataclass(frozen=True)
class CellPressureField:
    """Aerodynamic pressure on a cell's skin for one wing and flight condition.

    Build it once per flight condition (it fits NeuralFoil there) and call
    :meth:`triangle_pressure_pa` each control period with the current mesh and tip strains: a
    lifting-line solve (~0.2 ms) and a vectorised pass over the triangles.

    Attributes:
      wing, flight: the wing and its flight condition.
      alpha_deg: the wing's angle of attack; None re-trims to lift = n W at every call (the
        aircraft holds its load factor while the tips move).
    """

    wing: UavWing
    flight: FlightCondition
    alpha_deg: float | None = None

    def span_loading(self, strain_left: float, strain_right: float) -> LiftingLineSolution:
        a = self.alpha_deg
        if a is None:
            a = self.wing.trim_alpha_deg(self.flight, strain_left, strain_right)
        return self.wing.solve(self.flight, a, strain_left, strain_right, drag=False).solution

    def _stations(self, positions, placement: SkinPlacement, strain_left, strain_right):
        x = np.asarray(positions, dtype=float)
        if x.ndim != 2 or x.shape[1] != 3:
            raise ParameterError(f"positions must be [nv, 3], got {x.shape}")
        c = self.wing.chord_m
        u = placement.chord_sign * (x[:, 0] - placement.leading_edge_x_m) / c
        if np.any(u < -1e-6) or np.any(u > 1.0 + 1e-6):
            raise ParameterError(f"skin mesh reaches chord fractions [{u.min():.4f}, {u.max():.4f}] outside the "
                                 f"{c} m chord: check leading_edge_x_m and chord_sign")
        strain = strain_right if placement.tip == "right" else strain_left
        y0 = self.wing.cell_inboard_station_m(placement.cell_index, strain)
        span = y0 + (x[:, 1] - placement.inboard_edge_y_m)
        wing_y = span if placement.tip == "right" else -span
        return np.clip(u, 0.0, 1.0), wing_y

    def triangle_pressure_pa(self, positions, triangles, strain_left: float, strain_right: float,
                             placement: SkinPlacement = SkinPlacement()) -> np.ndarray:
        """Pressure on each triangle of the skin mesh [Pa], plate convention.

        Args:
          positions: ``[nv, 3]`` current vertex positions in the cell frame [m].
          triangles: ``[nt, 3]`` vertex indices.
          strain_left, strain_right: the tips' cell strains now.
          placement: where the mesh sits (:class:`SkinPlacement`).
        Returns:
          ``[nt]`` pressures; feed them to ``plate.pressure_vertex_forces``.
        """
        t = np.asarray(triangles)
        u, wy = self._stations(positions, placement, strain_left, strain_right)
        sol = self.span_loading(strain_left, strain_right)
        ys, inverse = np.unique(wy[t].mean(axis=1), return_inverse=True)  # centroids (few distinct on a grid)
        cl = (sol.lift_per_span_over_q_m(ys) / self.wing.chord_m)[inverse]
        at0, per, scale = self._shapes(placement)
        ut = u[t]
        return scale * (triangle_chord_averages(at0, ut) + cl * triangle_chord_averages(per, ut))

    def point_pressure_pa(self, positions, strain_left: float, strain_right: float,
                          placement: SkinPlacement = SkinPlacement()) -> np.ndarray:
        """Pressure at points of the skin [Pa], plate convention: the same law as
        :meth:`triangle_pressure_pa`, evaluated at each point (its chord fraction and wing
        station) instead of averaged over triangles.

        Args:
          positions: ``[n, 3]`` points in the cell frame [m] (z unused).
          strain_left, strain_right: the tips' cell strains now.
          placement: where the skin sits (:class:`SkinPlacement`).
        Returns:
          ``[n]`` pressures.
        """
        u, wy = self._stations(positions, placement, strain_left, strain_right)
        cl = self.span_loading(strain_left, strain_right).lift_per_span_over_q_m(wy) / self.wing.chord_m
        at0, per, scale = self._shapes(placement)
        return scale * (at0(u) + cl * per(u))

    def _shapes(self, placement: SkinPlacement):
        """(zero-lift shape, shape per unit cl, q times the plate-convention sign) of the surface."""
        sec = self.wing.linear_section(self.flight)
        q = self.flight.dynamic_pressure_pa
        if placement.surface == "net":
            return sec.basic, sec.additional, -q
        if placement.surface == "upper":
            return sec.upper, sec.upper_per_cl, q
        return sec.lower, sec.lower_per_cl, q

    def cell_lift_n(self, strain_left: float, strain_right: float,
                    placement: SkinPlacement = SkinPlacement()) -> float:
        """The lifting line's lift on the cell's span [N] (the load the net field represents).

        Integrates q c cl(y) over the cell's current span [y0, y0 + length] by Gauss-Legendre.
        """
        strain = strain_right if placement.tip == "right" else strain_left
        cp = self.wing.params.cell
        y0 = self.wing.cell_inboard_station_m(placement.cell_index, strain)
        length = cp.span_rest_m + cp.active_rest_m * strain
        sol = self.span_loading(strain_left, strain_right)
        g, w = np.polynomial.legendre.leggauss(64)
        y = y0 + 0.5 * length * (g + 1.0)
        wy = y if placement.tip == "right" else -y
        return float(self.flight.dynamic_pressure_pa * 0.5 * length * np.sum(w * sol.lift_per_span_over_q_m(wy)))
