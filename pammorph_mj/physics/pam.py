"""Pneumatic artificial muscle (McKibben actuator): force and volume tables (thesis §2.3.1, §2.3.3).

The thesis drives its model with two quasi-static 2-D lookup tables measured on the SPTA PAM,
force F(P, eps) (Fig. 13) and internal volume V(P, eps) (Fig. 16), interpolated linearly. Its
measured tables are not given, so the default tables are generated here from a physical model
of the actuator's geometry; measured tables can be loaded from CSV instead.

Physical model (used only to *generate* tables):

* Braid kinematics. A fibre of length ``b`` winds ``n`` turns around the actuator; with the
  braid angle ``theta`` measured from the actuator axis, the active length is
  ``L = b cos(theta)`` and the braid diameter ``D = b sin(theta) / (n pi)``. The contraction
  ratio ``eps = (L0 - L) / L0`` (positive = contraction, thesis §1.3.1) fixes
  ``cos(theta) = cos(theta0) (1 - eps)``.
* Volume. The braid encloses ``V_braid = b^3 sin^2(theta) cos(theta) / (4 pi n^2)``. The latex
  bladder is incompressible and lines the braid, so the gas volume is ``V_braid - V_rubber`` with
  ``V_rubber`` the constant volume of bladder material.
* Force by virtual work. Quasi-static and lossless: ``P_g dV = F (-dL) + dU``, with ``P_g`` the
  gauge pressure (atmosphere acts outside) and ``U`` the strain energy of the bladder, so
  ``F = (P_g dV/deps - dU/deps) / L0``. With ``U = 0`` this is Chou & Hannaford's ideal
  ``F = (pi D_max^2 / 4) P_g (3 cos^2(theta) - 1)``, ``D_max = b / (n pi)``, zero at
  ``theta = 54.7 deg``. Because the bladder is incompressible, its wall thickness does not enter
  the pressure term (it does in Chou & Hannaford's constant-thickness form,
  :func:`chou_hannaford_thick_wall_force`, kept for comparison); it enters through ``V_rubber``
  and the strain energy.
* Bladder strain energy: incompressible neo-Hookean, ``W = mu/2 (lz^2 + lt^2 + lr^2 - 3)``,
  ``mu = E/3``, with the axial stretch ``lz = 1 - eps``, the hoop stretch ``lt`` of the
  area-mean radius of the wall annulus and ``lr = 1/(lz lt)``. It lowers the force under
  contraction (free contraction falls below the ideal 1 - 1/(sqrt(3) cos(theta0)) and becomes
  pressure dependent) and gives the passive stretch force of an unpressurised PAM at eps < 0.
* A PAM never pushes: where the virtual-work force is negative (beyond free contraction, or
  below atmospheric pressure) the force is zero; the volume keeps its braid-geometry value.

Tables: a rectilinear grid of absolute pressures ``p_pa`` (rows) x contraction ratios ``eps``
(columns), bilinear interpolation, no extrapolation: a query outside the grid raises
:class:`ParameterError` naming the argument and the table range. ``dV/deps`` (for the chamber
ODE, Eq. 4, ``dV/dt = dV/deps * deps/dt``) is a third table on the same grid: analytic for a
generated table, second-order finite differences of V for a loaded one.

CSV format (one file per quantity, SI): the first row is ``<pressure label>,eps_1,eps_2,...``
and each following row ``p,value_1,value_2,...``; the pressure label is ``p_abs_pa`` (absolute
pascals) or ``p_gauge_psi`` (gauge psi, the thesis' unit, converted on reading). Values are
newtons for force, cubic metres for volume. Rows and columns strictly increasing.
"""

from __future__ import annotations

import csv
import io
import dataclasses
import math
from pathlib import Path
from typing import Mapping

import numpy as np
from scipy.optimize import brentq

from pammorph_mj.core import resources, units
from pammorph_mj.core.errors import ParameterError
from pammorph_mj.core.validation import build, check_choice, check_range, load_toml

MAGIC_ANGLE_DEG = math.degrees(math.acos(1.0 / math.sqrt(3.0)))  # 54.7356 deg


# --------------------------------------------------------------------------------------------
# Physical McKibben model
# --------------------------------------------------------------------------------------------

@dataclasses.dataclass(frozen=True)
class McKibbenGeometry:
    """Geometry and bladder material of one McKibben actuator (SI).

    Attributes:
      active_length_m: unpressurised, unloaded active (braided) length L0.
      braid_angle_deg: rest braid angle theta0, measured from the actuator axis. Must be below
        54.7 deg, otherwise pressure lengthens the actuator instead of contracting it.
      braid_diameter_m: rest diameter of the braid's inner surface (= the bladder's outer
        diameter when the bladder lines the braid).
      bladder_od_m: rest outer diameter of the bladder tube.
      bladder_wall_m: rest wall thickness of the bladder tube.
      bladder_modulus_pa: small-strain Young's modulus E of the bladder (neo-Hookean, mu = E/3);
        zero gives the ideal (Chou-Hannaford thin-wall) actuator.
      p_atm_pa: ambient pressure acting on the outside.
    """

    active_length_m: float
    braid_angle_deg: float
    braid_diameter_m: float
    bladder_od_m: float
    bladder_wall_m: float
    bladder_modulus_pa: float
    p_atm_pa: float = units.P_ATM_PA

    def __post_init__(self):
        check_range("active_length_m", self.active_length_m, 0.0, 2.0, lo_open=True)
        check_range("braid_angle_deg", self.braid_angle_deg, 0.0, MAGIC_ANGLE_DEG,
                    lo_open=True, hi_open=True)
        check_range("braid_diameter_m", self.braid_diameter_m, 0.0, 0.5, lo_open=True)
        check_range("bladder_od_m", self.bladder_od_m, 0.0, self.braid_diameter_m, lo_open=True)
        check_range("bladder_wall_m", self.bladder_wall_m, 0.0, 0.5 * self.bladder_od_m,
                    lo_open=True, hi_open=True)
        check_range("bladder_modulus_pa", self.bladder_modulus_pa, 0.0, 1e8)
        check_range("p_atm_pa", self.p_atm_pa, 1e3, 2e5)

    # derived quantities ----------------------------------------------------------------------
    @property
    def cos_theta0(self) -> float:
        return math.cos(math.radians(self.braid_angle_deg))

    @property
    def fibre_length_m(self) -> float:
        """Length b of one braid fibre over the active length."""
        return self.active_length_m / self.cos_theta0

    @property
    def turns(self) -> float:
        """Number of turns n a fibre makes about the axis over the active length."""
        theta0 = math.radians(self.braid_angle_deg)
        return self.fibre_length_m * math.sin(theta0) / (math.pi * self.braid_diameter_m)

    @property
    def max_diameter_m(self) -> float:
        """Braid diameter b/(n pi) at theta = 90 deg (the D0 of Chou & Hannaford)."""
        return self.fibre_length_m / (self.turns * math.pi)

    @property
    def rubber_volume_m3(self) -> float:
        """Volume of bladder material (incompressible)."""
        inner = self.bladder_od_m - 2.0 * self.bladder_wall_m
        return 0.25 * math.pi * (self.bladder_od_m**2 - inner**2) * self.active_length_m

    @property
    def ideal_free_contraction(self) -> float:
        """Free contraction of the ideal actuator (:func:`ideal_free_contraction`)."""
        return float(ideal_free_contraction(math.acos(self.cos_theta0)))


#: braid angle at which the ideal McKibben pull (pi D_max^2 P / 4)(3 cos^2 theta - 1) vanishes
NEUTRAL_BRAID_ANGLE_RAD = math.acos(1.0 / math.sqrt(3.0))  # 54.7356 deg


def ideal_free_contraction(braid_angle_rad):
    """Free contraction of an ideal McKibben PAM, 1 - cos(54.74 deg) / cos(theta0).

    An inextensible braid of fibre length b has L = b cos(theta); the ideal pull vanishes at
    cos^2 theta = 1/3, so the stroke ends at L_min / L0 = cos(54.74 deg) / cos(theta0).

    Args:
      braid_angle_rad: rest braid angle theta0 from the PAM axis, any shape.
    """
    return 1.0 - 1.0 / (math.sqrt(3.0) * np.cos(braid_angle_rad))


def braid_cos_angle(eps, cos_theta0):
    """cos(theta) of the braid at contraction ratio eps: L = b cos(theta), eps = 1 - L/L0."""
    return cos_theta0 * (1.0 - np.asarray(eps, dtype=float))


def braid_volume(eps, geom: McKibbenGeometry):
    """Volume enclosed by the braid, b^3 sin^2(theta) cos(theta) / (4 pi n^2) (thesis §2.3.3).

    Args:
      eps: contraction ratio, any shape.
    Returns:
      volume in m^3, shape of ``eps``.
    """
    c = braid_cos_angle(eps, geom.cos_theta0)
    b, n = geom.fibre_length_m, geom.turns
    return b**3 * (1.0 - c**2) * c / (4.0 * math.pi * n**2)


def braid_diameter(eps, geom: McKibbenGeometry):
    """Braid diameter b sin(theta) / (n pi) at contraction ratio eps (m, shape of eps)."""
    c = braid_cos_angle(eps, geom.cos_theta0)
    return geom.max_diameter_m * np.sqrt(1.0 - c**2)


def gas_volume(eps, geom: McKibbenGeometry):
    """Internal (gas) volume: braid volume minus the incompressible bladder material (m^3)."""
    return braid_volume(eps, geom) - geom.rubber_volume_m3


def gas_volume_deps(eps, geom: McKibbenGeometry):
    """dV/deps of the gas volume = L0 (pi D_max^2 / 4) (3 cos^2(theta) - 1)  (m^3)."""
    c = braid_cos_angle(eps, geom.cos_theta0)
    return geom.active_length_m * 0.25 * math.pi * geom.max_diameter_m**2 * (3.0 * c**2 - 1.0)


def _bladder_stretches(eps, geom: McKibbenGeometry):
    """Axial stretch lz, squared hoop stretch lt2 and d(lt2)/d(lz) of the bladder wall."""
    lz = 1.0 - np.asarray(eps, dtype=float)
    c0 = geom.cos_theta0
    rmax2 = 0.25 * geom.max_diameter_m**2
    r_out0, r_in0 = 0.5 * geom.bladder_od_m, 0.5 * geom.bladder_od_m - geom.bladder_wall_m
    area = r_out0**2 - r_in0**2  # V_rubber / (pi L0): annulus area / pi at rest length
    rm02 = 0.5 * (r_out0**2 + r_in0**2)
    ro2 = rmax2 * (1.0 - (c0 * lz) ** 2)  # outer radius^2 of the wall = braid radius^2
    # inner radius^2 from incompressibility: pi (ro^2 - ri^2) L0 lz = V_rubber
    rm2 = ro2 - 0.5 * area / lz  # area-mean radius^2 (ro^2 + ri^2) / 2
    lt2 = rm2 / rm02
    dlt2 = (-2.0 * rmax2 * c0**2 * lz + 0.5 * area / lz**2) / rm02
    return lz, lt2, dlt2


def bladder_energy(eps, geom: McKibbenGeometry):
    """Neo-Hookean strain energy U of the bladder (J) at contraction ratio eps, relative to rest.

    Incompressible: W = mu/2 (lz^2 + lt^2 + 1/(lz^2 lt^2) - 3), mu = E/3, U = W V_rubber.
    """
    lz, lt2, _ = _bladder_stretches(eps, geom)
    mu = geom.bladder_modulus_pa / 3.0
    w = 0.5 * mu * (lz**2 + lt2 + 1.0 / (lz**2 * lt2) - 3.0)
    return w * geom.rubber_volume_m3


def bladder_energy_deps(eps, geom: McKibbenGeometry):
    """dU/deps of :func:`bladder_energy` (J), analytic."""
    lz, lt2, dlt2 = _bladder_stretches(eps, geom)
    mu = geom.bladder_modulus_pa / 3.0
    dlr2 = -2.0 / (lz**3 * lt2) - dlt2 / (lz**2 * lt2**2)
    dw_dlz = 0.5 * mu * (2.0 * lz + dlt2 + dlr2)
    return -dw_dlz * geom.rubber_volume_m3  # d/deps = -d/dlz


def virtual_work_force(p_pa, eps, geom: McKibbenGeometry):
    """Signed axial force (P_g dV/deps - dU/deps) / L0 in N, before the pull-only limit.

    Args:
      p_pa: absolute pressure, broadcastable with ``eps``.
      eps: contraction ratio.
    """
    p_gauge = np.asarray(p_pa, dtype=float) - geom.p_atm_pa
    return (p_gauge * gas_volume_deps(eps, geom) - bladder_energy_deps(eps, geom)) / geom.active_length_m


def mckibben_force(p_pa, eps, geom: McKibbenGeometry):
    """Pull of the actuator (N, >= 0): the virtual-work force, zero where it would push."""
    return np.maximum(virtual_work_force(p_pa, eps, geom), 0.0)


def chou_hannaford_thick_wall_force(p_pa, eps, geom: McKibbenGeometry):
    """Chou & Hannaford (1996) thick-wall force, for comparison only (N, signed).

    F = (pi D0^2 P_g / 4)(3 cos^2 theta - 1) + pi P_g [D0 t (2 sin theta - 1/sin theta) - t^2],
    with D0 = b/(n pi) and t the (constant) bladder wall thickness.
    """
    p_gauge = np.asarray(p_pa, dtype=float) - geom.p_atm_pa
    c = braid_cos_angle(eps, geom.cos_theta0)
    s = np.sqrt(1.0 - c**2)
    d0, t = geom.max_diameter_m, geom.bladder_wall_m
    return (0.25 * math.pi * d0**2 * p_gauge * (3.0 * c**2 - 1.0)
            + math.pi * p_gauge * (d0 * t * (2.0 * s - 1.0 / s) - t**2))


def free_contraction(p_pa: float, geom: McKibbenGeometry, eps_hi: float = 0.6) -> float:
    """Contraction ratio at which the pull vanishes at pressure p_pa (scalar root, brentq).

    Raises ParameterError if the actuator does not pull at eps = 0 (p_pa too low).
    """
    f0 = float(virtual_work_force(p_pa, 0.0, geom))
    if f0 <= 0.0:
        raise ParameterError(f"p_pa={p_pa!r}: no pull at eps = 0, free contraction undefined")
    return brentq(lambda e: float(virtual_work_force(p_pa, e, geom)), 0.0, eps_hi, xtol=1e-12)


# --------------------------------------------------------------------------------------------
# Tables
# --------------------------------------------------------------------------------------------

def _check_grid(name: str, values: np.ndarray) -> None:
    if values.ndim != 1 or values.size < 2:
        raise ParameterError(f"{name} must be a 1-D grid of at least 2 values, got shape {values.shape}")
    if not np.all(np.isfinite(values)) or np.any(np.diff(values) <= 0.0):
        raise ParameterError(f"{name} must be finite and strictly increasing")


def _check_inside(name: str, value, lo: float, hi: float) -> None:
    """Raises ParameterError naming the first value of ``value`` outside [lo, hi] (or NaN)."""
    arr = np.asarray(value, dtype=float)
    bad = ~((arr >= lo) & (arr <= hi))
    if np.any(bad):
        first = arr[bad].flat[0]
        raise ParameterError(f"{name}={first!r} is outside the table range [{lo:g}, {hi:g}]")


def _locate(grid: np.ndarray, x: np.ndarray):
    """Cell index i (grid[i] <= x <= grid[i+1]) and weight in [0, 1], vectorised."""
    i = np.clip(np.searchsorted(grid, x, side="right") - 1, 0, grid.size - 2)
    w = (x - grid[i]) / (grid[i + 1] - grid[i])
    return i, w


@dataclasses.dataclass(frozen=True, eq=False)
class PamTable:
    """Quasi-static force, volume and dV/deps tables on a pressure x contraction-ratio grid.

    Attributes:
      p_pa: (np_,) absolute pressures, strictly increasing.
      eps: (ne,) contraction ratios, strictly increasing.
      force_n: (np_, ne) pull, >= 0.
      volume_m3: (np_, ne) internal volume, > 0.
      dvolume_deps_m3: (np_, ne) dV/deps; None -> second-order finite differences of volume_m3.
      source: where the table came from (a file, or "mckibben model").
    """

    p_pa: np.ndarray
    eps: np.ndarray
    force_n: np.ndarray
    volume_m3: np.ndarray
    dvolume_deps_m3: np.ndarray | None = None
    source: str = ""

    def __post_init__(self):
        p = np.array(self.p_pa, dtype=float)
        e = np.array(self.eps, dtype=float)
        _check_grid("p_pa", p)
        _check_grid("eps", e)
        shape = (p.size, e.size)
        f = np.array(self.force_n, dtype=float)
        v = np.array(self.volume_m3, dtype=float)
        for name, arr in (("force_n", f), ("volume_m3", v)):
            if arr.shape != shape:
                raise ParameterError(f"{name} must have shape {shape} (pressures x strains), got {arr.shape}")
            if not np.all(np.isfinite(arr)):
                raise ParameterError(f"{name} must be finite")
        if np.any(f < 0.0):
            raise ParameterError(f"force_n must be >= 0 (a PAM only pulls), min is {f.min():g}")
        if np.any(v <= 0.0):
            raise ParameterError(f"volume_m3 must be > 0, min is {v.min():g}")
        if self.dvolume_deps_m3 is None:
            dv = np.gradient(v, e, axis=1, edge_order=2)
        else:
            dv = np.array(self.dvolume_deps_m3, dtype=float)
            if dv.shape != shape or not np.all(np.isfinite(dv)):
                raise ParameterError(f"dvolume_deps_m3 must be finite with shape {shape}")
        for arr in (p, e, f, v, dv):
            arr.setflags(write=False)
        set_ = object.__setattr__
        set_(self, "p_pa", p)
        set_(self, "eps", e)
        set_(self, "force_n", f)
        set_(self, "volume_m3", v)
        set_(self, "dvolume_deps_m3", dv)
        # hot-path data: plain Python floats in flat lists (faster than numpy scalar indexing)
        set_(self, "_p_list", p.tolist())
        set_(self, "_e_list", e.tolist())
        set_(self, "_ne", e.size)
        # interleave F, V, dV so one cell fetch serves all three
        set_(self, "_fvd", np.stack([f, v, dv], axis=-1).ravel().tolist())
        uniform_p = np.allclose(np.diff(p), p[1] - p[0], rtol=1e-9, atol=0.0)
        uniform_e = np.allclose(np.diff(e), e[1] - e[0], rtol=1e-9, atol=0.0)
        set_(self, "_uniform", bool(uniform_p and uniform_e))
        set_(self, "_p0", float(p[0]))
        set_(self, "_e0", float(e[0]))
        set_(self, "_p1", float(p[-1]))
        set_(self, "_e1", float(e[-1]))
        set_(self, "_inv_dp", float((p.size - 1) / (p[-1] - p[0])))
        set_(self, "_inv_de", float((e.size - 1) / (e[-1] - e[0])))

    # ranges ----------------------------------------------------------------------------------
    @property
    def p_range_pa(self) -> tuple[float, float]:
        return self._p0, self._p1

    @property
    def eps_range(self) -> tuple[float, float]:
        return self._e0, self._e1

    @property
    def max_force_n(self) -> float:
        return float(self.force_n.max())

    # vectorised evaluation -------------------------------------------------------------------
    def _interp(self, table: np.ndarray, p_pa, eps):
        p = np.asarray(p_pa, dtype=float)
        e = np.asarray(eps, dtype=float)
        _check_inside("p_pa", p, self._p0, self._p1)
        _check_inside("eps", e, self._e0, self._e1)
        p, e = np.broadcast_arrays(p, e)
        i, wp = _locate(self.p_pa, p)
        j, we = _locate(self.eps, e)
        return ((1.0 - wp) * ((1.0 - we) * table[i, j] + we * table[i, j + 1])
                + wp * ((1.0 - we) * table[i + 1, j] + we * table[i + 1, j + 1]))

    def force(self, p_pa, eps):
        """Pull F(P, eps) in N; arrays of any (broadcastable) shape, bilinear."""
        return self._interp(self.force_n, p_pa, eps)

    def volume(self, p_pa, eps):
        """Internal volume V(P, eps) in m^3; arrays of any shape, bilinear."""
        return self._interp(self.volume_m3, p_pa, eps)

    def volume_or_nan(self, p_pa, eps):
        """V(P, eps) as :meth:`volume`, but nan where (P, eps) lies outside the table instead of
        an error: for recording the last states of a run that the table's range then ends."""
        p, e = np.broadcast_arrays(np.asarray(p_pa, dtype=float), np.asarray(eps, dtype=float))
        inside = (p >= self._p0) & (p <= self._p1) & (e >= self._e0) & (e <= self._e1)
        out = np.full(p.shape, np.nan)
        if inside.any():
            out[inside] = self.volume(p[inside], e[inside])
        return out

    def dvolume_deps(self, p_pa, eps):
        """dV/deps in m^3 (interpolated dV/deps table); arrays of any shape."""
        return self._interp(self.dvolume_deps_m3, p_pa, eps)

    # scalar hot path -------------------------------------------------------------------------
    def lookup(self, p_pa: float, eps: float) -> tuple[float, float, float]:
        """(force N, volume m^3, dV/deps m^3) for one scalar state, pure-Python bilinear.

        Same numbers as :meth:`force`, :meth:`volume`, :meth:`dvolume_deps`; about 1 us a call.
        """
        if not (self._p0 <= p_pa <= self._p1):
            raise ParameterError(f"p_pa={p_pa!r} is outside the table range [{self._p0:g}, {self._p1:g}]")
        if not (self._e0 <= eps <= self._e1):
            raise ParameterError(f"eps={eps!r} is outside the table range [{self._e0:g}, {self._e1:g}]")
        ne = self._ne
        if self._uniform:
            fp = (p_pa - self._p0) * self._inv_dp
            fe = (eps - self._e0) * self._inv_de
            i = int(fp)
            j = int(fe)
            np_ = len(self._p_list)
            if i > np_ - 2:
                i = np_ - 2
            if j > ne - 2:
                j = ne - 2
            wp = fp - i
            we = fe - j
        else:
            from bisect import bisect_right
            pl, el = self._p_list, self._e_list
            i = min(max(bisect_right(pl, p_pa) - 1, 0), len(pl) - 2)
            j = min(max(bisect_right(el, eps) - 1, 0), ne - 2)
            wp = (p_pa - pl[i]) / (pl[i + 1] - pl[i])
            we = (eps - el[j]) / (el[j + 1] - el[j])
        t = self._fvd
        k00 = 3 * (i * ne + j)
        k10 = k00 + 3 * ne
        a00 = (1.0 - wp) * (1.0 - we)
        a01 = (1.0 - wp) * we
        a10 = wp * (1.0 - we)
        a11 = wp * we
        return (a00 * t[k00] + a01 * t[k00 + 3] + a10 * t[k10] + a11 * t[k10 + 3],
                a00 * t[k00 + 1] + a01 * t[k00 + 4] + a10 * t[k10 + 1] + a11 * t[k10 + 4],
                a00 * t[k00 + 2] + a01 * t[k00 + 5] + a10 * t[k10 + 2] + a11 * t[k10 + 5])

    # construction and files ------------------------------------------------------------------
    @classmethod
    def from_model(cls, geom: McKibbenGeometry, p_pa, eps) -> "PamTable":
        """Samples the physical model on the grid p_pa x eps (force, volume, analytic dV/deps)."""
        p = np.asarray(p_pa, dtype=float)[:, None]
        e = np.asarray(eps, dtype=float)[None, :]
        force = mckibben_force(p, e, geom)
        volume = np.broadcast_to(gas_volume(e, geom), force.shape)
        dvol = np.broadcast_to(gas_volume_deps(e, geom), force.shape)
        return cls(p[:, 0], e[0], force, volume, dvol, source="mckibben model")

    @classmethod
    def from_csv(cls, force_csv: Path | str, volume_csv: Path | str) -> "PamTable":
        """Loads measured tables (format in the module docstring); dV/deps by finite differences."""
        pf, ef, f = read_grid_csv(force_csv)
        pv, ev, v = read_grid_csv(volume_csv)
        if not (np.array_equal(pf, pv) and np.array_equal(ef, ev)):
            raise ParameterError(f"{force_csv} and {volume_csv} must share one pressure x eps grid")
        try:
            return cls(pf, ef, f, v, None, source=f"{force_csv}; {volume_csv}")
        except ParameterError as exc:   # name the files the bad values came from
            raise ParameterError(f"{force_csv}, {volume_csv}: {exc}") from None

    def to_csv(self, force_csv: Path | str, volume_csv: Path | str) -> None:
        """Writes the force and volume tables (absolute pascals, N, m^3)."""
        write_grid_csv(force_csv, self.p_pa, self.eps, self.force_n)
        write_grid_csv(volume_csv, self.p_pa, self.eps, self.volume_m3)


_PRESSURE_LABELS = ("p_abs_pa", "p_gauge_psi")


def write_grid_csv(path: Path | str, p_pa, eps, values) -> None:
    """Writes one grid table with absolute pascals in the first column (repr precision)."""
    with open(path, "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(["p_abs_pa"] + [repr(float(x)) for x in eps])
        for p, row in zip(p_pa, values):
            w.writerow([repr(float(p))] + [repr(float(x)) for x in row])


def read_grid_csv(path: Path | str) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Reads one grid table: (absolute pressures Pa, eps, values[np_, ne])."""
    path = Path(path)
    try:
        text = path.read_text()
    except FileNotFoundError:
        raise ParameterError(f"file not found: {path}") from None
    return read_grid_text(text, str(path))


def read_grid_text(text: str, path: str = "<text>") -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """:func:`read_grid_csv` of the table's text (``path`` names it in messages)."""
    # blank lines, indentation and '#' comments are skipped, as the plugin's reader does
    rows = [[c.strip() for c in r] for r in csv.reader(io.StringIO(text))]
    rows = [r for r in rows if any(r) and not r[0].startswith("#")]
    if len(rows) < 3:
        raise ParameterError(f"{path}: need a header row and at least two pressure rows")
    label = rows[0][0].strip()
    check_choice(f"{path}: pressure label", label, _PRESSURE_LABELS)
    try:
        eps = np.array([float(x) for x in rows[0][1:]])
        body = np.array([[float(x) for x in r] for r in rows[1:]])
    except ValueError as exc:
        raise ParameterError(f"{path}: {exc}") from None
    if body.ndim != 2 or body.shape[1] != eps.size + 1:
        raise ParameterError(f"{path}: every row must have {eps.size + 1} cells")
    p = body[:, 0]
    if label == "p_gauge_psi":
        p = units.psig_to_pa(p)
    return p, eps, body[:, 1:]


# --------------------------------------------------------------------------------------------
# Data files
# --------------------------------------------------------------------------------------------

MAX_GRID_STEPS = 10_000


@dataclasses.dataclass(frozen=True)
class TableGrid:
    """Grid on which the physical model is sampled (gauge psi at this edge, converted on use)."""

    p_gauge_psi_min: float
    p_gauge_psi_max: float
    p_gauge_psi_step: float
    eps_min: float
    eps_max: float
    eps_step: float

    def __post_init__(self):
        check_range("p_gauge_psi_min", self.p_gauge_psi_min, -14.0, 200.0)
        check_range("p_gauge_psi_max", self.p_gauge_psi_max, self.p_gauge_psi_min, 200.0, lo_open=True)
        span_p = self.p_gauge_psi_max - self.p_gauge_psi_min
        # at most MAX_GRID_STEPS intervals per axis: a finer grid is a typo, not a table
        check_range("p_gauge_psi_step", self.p_gauge_psi_step, span_p / MAX_GRID_STEPS, span_p)
        check_range("eps_min", self.eps_min, -0.5, 0.0)
        check_range("eps_max", self.eps_max, self.eps_min, 0.6, lo_open=True)
        span_e = self.eps_max - self.eps_min
        check_range("eps_step", self.eps_step, span_e / MAX_GRID_STEPS, span_e)

    @staticmethod
    def _axis(lo, hi, step, name):
        n = (hi - lo) / step
        if abs(n - round(n)) > 1e-9:
            raise ParameterError(f"{name}: ({hi:g} - {lo:g}) must be a whole number of steps {step:g}")
        return np.linspace(lo, hi, int(round(n)) + 1)

    def p_pa(self) -> np.ndarray:
        return units.psig_to_pa(self._axis(self.p_gauge_psi_min, self.p_gauge_psi_max,
                                           self.p_gauge_psi_step, "p_gauge_psi_step"))

    def eps(self) -> np.ndarray:
        return self._axis(self.eps_min, self.eps_max, self.eps_step, "eps_step")


_ANGLE_REFERENCES = ("axis", "radial")


def geometry_from_mapping(m: Mapping, context: str = "") -> McKibbenGeometry:
    """Builds a :class:`McKibbenGeometry` from a data-file table in the thesis' inches.

    Keys: ``active_length_in``, ``braid_angle_deg``, ``braid_angle_from`` ("axis" or "radial":
    the direction the quoted angle is measured from), ``braid_diameter_in``, ``bladder_od_in``,
    ``bladder_wall_in``, ``bladder_modulus_mpa``.
    """
    m = dict(m)
    keys = {"active_length_in", "braid_angle_deg", "braid_angle_from", "braid_diameter_in",
            "bladder_od_in", "bladder_wall_in", "bladder_modulus_mpa"}
    where = f" in {context}" if context else ""
    unknown = sorted(set(m) - keys)
    if unknown:
        raise ParameterError(f"unknown key {unknown[0]!r}{where}; allowed keys: {sorted(keys)}")
    missing = sorted(keys - set(m))
    if missing:
        raise ParameterError(f"missing key {missing[0]!r}{where}")
    ref = check_choice("braid_angle_from", m["braid_angle_from"], _ANGLE_REFERENCES)
    check_range("braid_angle_deg", m["braid_angle_deg"], 0.0, 90.0, lo_open=True, hi_open=True)
    theta0 = m["braid_angle_deg"] if ref == "axis" else 90.0 - m["braid_angle_deg"]
    if theta0 >= MAGIC_ANGLE_DEG:
        raise ParameterError(
            f"braid_angle_deg={m['braid_angle_deg']!r} from the {ref} gives {theta0:g} deg from the axis,"
            f" not below {MAGIC_ANGLE_DEG:.2f} deg: such an actuator lengthens when pressurised{where}")
    return McKibbenGeometry(
        active_length_m=units.in_to_m(m["active_length_in"]),
        braid_angle_deg=theta0,
        braid_diameter_m=units.in_to_m(m["braid_diameter_in"]),
        bladder_od_m=units.in_to_m(m["bladder_od_in"]),
        bladder_wall_m=units.in_to_m(m["bladder_wall_in"]),
        bladder_modulus_pa=m["bladder_modulus_mpa"] * 1e6,
    )


@dataclasses.dataclass(frozen=True, eq=False)
class PamData:
    """What a PAM data file defines: the geometry and the table used by the simulation."""

    geometry: McKibbenGeometry
    grid: TableGrid
    table: PamTable


def load_pam(name: str = "pam_spta.toml", path: Path | str | None = None) -> PamData:
    """Loads a PAM data file from ``pammorph_mj/data`` (or ``path``) and builds its table.

    If the file's ``[table]`` has ``force_csv`` and ``volume_csv`` (relative to the file),
    those measured tables are used; otherwise the grid ``[grid]`` samples the physical model.
    """
    path = Path(path) if path is not None else resources.package_data(name)
    doc = load_toml(path)
    unknown = sorted(set(doc) - {"geometry", "grid", "table"})
    if unknown:
        raise ParameterError(f"unknown table [{unknown[0]}] in {path}; allowed: geometry, grid, table")
    geom = geometry_from_mapping(doc.get("geometry", {}), f"{path} [geometry]")
    grid = build(TableGrid, doc.get("grid", {}), f"{path} [grid]")
    tab = dict(doc.get("table", {}))
    unknown = sorted(set(tab) - {"force_csv", "volume_csv"})
    if unknown:
        raise ParameterError(f"unknown key {unknown[0]!r} in {path} [table]; allowed: force_csv, volume_csv")
    if tab:
        if set(tab) != {"force_csv", "volume_csv"}:
            raise ParameterError(f"{path} [table] needs both force_csv and volume_csv")
        table = PamTable.from_csv(path.parent / tab["force_csv"], path.parent / tab["volume_csv"])
    else:
        try:
            table = PamTable.from_model(geom, grid.p_pa(), grid.eps())
        except ParameterError as exc:
            raise ParameterError(f"{path} [grid]: {exc}") from None
    return PamData(geom, grid, table)


def pam_table_max_psig(which: str) -> float:
    """Top of the pressure grid (gauge psi) of the SPTA PAM table ("spta") or the x-frame's ("xframe")."""
    if which == "spta":
        path = resources.package_data("pam_spta.toml")
        grid = load_toml(path).get("grid", {})
    else:
        path = resources.package_data("xframe.toml")
        grid = load_toml(path).get("pam", {}).get("grid", {})
    value = grid.get("p_gauge_psi_max")
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ParameterError(f"{path}: p_gauge_psi_max={value!r} is not a number")
    return float(value)
