"""The skin's out-of-plane static model on a converging finite-element plate (thesis §3.4.2).

The FMC is a Bogner-Fox-Schmit plate (:mod:`pammorph_mj.physics.plate_fe`) on a graded
tensor-product mesh; the ribs are rigid bodies (centre-line deflection W_k, slope theta_k), and
the FMC is **bonded over the rib tops**: on the strip |y - y_k| <= b / 2 (b the rib-top width,
the honeycomb's ``rib_thickness``, as the in-plane budget's bonded width) the plate follows the
rib, w = W_k + theta_k (y - y_k), w_x = w_xy = 0, w_y = theta_k. The grips (first and last
rib) are held. Between the rib tops the mesh is graded towards the bonded edges, where the FMC's
bending edge zone sqrt(D22 / N) (~0.7 mm) sits. What carries what, as the uniform-grid model
(:mod:`pammorph_mj.models.skin_sample`):

* FMC bending: the CLPT D matrix (Eq. 22, all six terms) on every element;
* FMC membrane: the FMC + adhesive spanwise tension N(eps) of the budget on the whole FMC
  (geometric stiffness), geometrically nonlinear as in the MuJoCo skin
  (:func:`pammorph_mj.models.skin_operator.nonlinear_membrane`): the tension is
  N + c Q with Q = 1/2 u^T G u (the width times the FMC's arc-length excess) and
  c = k_n / (w n p_rest); the honeycomb's share of the in-plane force (total - FMC) acts as a
  string on the rib chain;
* stringers: Euler beams (Hermite) on the ribs' (W, theta), clamped at the grips;
* Skin #2's rods: a chordwise Euler beam on the mid-cell node row of each cell;
* the pressure: the consistent load of a uniform pressure on the FMC (the rib tops' share
  reaches the ribs through the bonding).

Interface (for a native solve, :class:`SkinFEOperator`): every matrix is scipy CSR on the
*master* unknowns u = [free plate dofs, interior ribs' W, interior ribs' theta] (downward
positive; MuJoCo's z is up: u_up = -u, f_up = -f, K unchanged):
``k_linear`` (plate bending + rods + stringers), ``g_fmc`` (FMC membrane per 1 N/m of
tension), ``k_chain_unit`` (rib-chain string per 1 N/m), ``f_unit`` (load per 1 Pa),
``expand`` (CSR, all plate dofs = expand @ u, dof 4 n + k of node n = j nx + i, k = w, w_x,
w_y, w_xy), ``rib_w`` / ``rib_theta`` (the master index of each interior rib's W and theta).
The potential is Pi(u) = 1/2 u^T (k_linear + N_hc k_chain_unit) u + N Q + c Q^2 / 2 - q f_unit u.

The end pull: :func:`end_pull_change` is the change of the skin's in-plane force (at the cap)
that the load causes, dPi*/dL at the loaded equilibrium (envelope theorem: the assembled
potential differentiated in the pitch at fixed u). For a prestretched membrane strip it is
(8/3) (delta / L)^2 (L N' - 3 N) per width (tests/test_skin_fe.py).
"""

from __future__ import annotations

import dataclasses
import math
from typing import Callable

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spl

from pammorph_mj.core import overrides, resources
from pammorph_mj.core.errors import ParameterError
from pammorph_mj.core.validation import build, check_range, load_toml
from pammorph_mj.models import skin_sample as ss
from pammorph_mj.physics import plate_fe
from pammorph_mj.physics.skin import load_materials

W, WX, WY, WXY = plate_fe.W, plate_fe.WX, plate_fe.WY, plate_fe.WXY


@dataclasses.dataclass(frozen=True)
class FEMeshParams:
    """The base graded mesh and its refinements (``skin/mujoco.toml [fe_mesh]``)."""

    chord_elements: int
    half_span_elements: int
    rib_top_elements: int
    grading_ratio: float
    default_subdivision: int
    study_subdivisions: tuple

    def __post_init__(self):
        check_range("chord_elements", self.chord_elements, 2, 200)
        if self.chord_elements % 2:
            raise ParameterError(f"chord_elements={self.chord_elements} must be even (a node on the chord centre)")
        check_range("half_span_elements", self.half_span_elements, 1, 200)
        check_range("rib_top_elements", self.rib_top_elements, 2, 20)
        if self.rib_top_elements % 2:
            raise ParameterError(f"rib_top_elements={self.rib_top_elements} must be even (a node on the rib centre)")
        check_range("grading_ratio", self.grading_ratio, 1.0, 100.0)
        check_range("default_subdivision", self.default_subdivision, 1, 64)
        if len(self.study_subdivisions) < 4 or list(self.study_subdivisions) != sorted(set(self.study_subdivisions)):
            raise ParameterError("study_subdivisions must be >= 4 increasing subdivision factors")


@overrides.cached
def load_fe_mesh() -> FEMeshParams:
    raw = dict(load_toml(resources.data_path("skin", "mujoco.toml"))["fe_mesh"])
    raw["study_subdivisions"] = tuple(int(s) for s in raw["study_subdivisions"])
    return build(FEMeshParams, raw, "mujoco.toml [fe_mesh]")


def graded_segment(length_m: float, n: int, ratio: float) -> np.ndarray:
    """``[n]`` element lengths over ``length_m``, growing geometrically by ``ratio`` overall
    (last / first), the first at the start."""
    if n == 1:
        return np.array([length_m])
    q = ratio ** (1.0 / (n - 1))
    h = q ** np.arange(n)
    return length_m * h / h.sum()


def _subdivide(lengths, s: int) -> np.ndarray:
    return np.repeat(np.asarray(lengths, float) / s, s)


def span_axis(n_ribs: int, pitch_m: float, rib_top_m: float, mesh: FEMeshParams, subdivision: int = 1):
    """Span node coordinates and, per node, the rib it is bonded to (-1: free FMC).

    Returns (ys ``[ny]``, bonded ``[ny]``, mid-cell node rows ``[n_ribs - 1]``)."""
    half_free = 0.5 * (pitch_m - rib_top_m)
    if not half_free > 0:
        raise ParameterError(f"rib top {rib_top_m} m leaves no free span at pitch {pitch_m} m")
    grow = graded_segment(half_free, mesh.half_span_elements, mesh.grading_ratio)
    cell = np.concatenate([grow, grow[::-1]])
    top = np.full(mesh.rib_top_elements, rib_top_m / mesh.rib_top_elements) if rib_top_m > 0 else np.zeros(0)
    half_top = top[: len(top) // 2]
    pieces = [half_top]
    for k in range(n_ribs - 1):
        pieces += [cell, top if k < n_ribs - 2 else half_top]
    h = _subdivide(np.concatenate(pieces), subdivision)
    ys = np.concatenate([[0.0], np.cumsum(h)])
    ys[-1] = (n_ribs - 1) * pitch_m
    rib = np.rint(ys / pitch_m).astype(int)
    bonded = np.where(np.abs(ys - rib * pitch_m) <= 0.5 * rib_top_m + 1e-12 * pitch_m, rib, -1)
    mid = np.array([int(np.argmin(np.abs(ys - (k + 0.5) * pitch_m))) for k in range(n_ribs - 1)])
    return ys, bonded, mid


@dataclasses.dataclass(frozen=True)
class SkinFEOperator:
    """The assembled static model of one skin at one pitch (see the module docstring)."""

    xs: np.ndarray
    ys: np.ndarray
    pitch_m: float
    k_linear: sp.csr_matrix
    g_fmc: sp.csr_matrix
    k_chain_unit: sp.csr_matrix
    f_unit: np.ndarray
    expand: sp.csr_matrix
    rib_w: np.ndarray
    rib_theta: np.ndarray
    mid_rows: np.ndarray
    n_ribs: int

    @property
    def n(self) -> int:
        return self.k_linear.shape[0]

    @property
    def vertices(self) -> int:
        return len(self.xs) * len(self.ys)

    def export(self) -> dict:
        """Plain arrays for a native solve: each matrix as CSR (``indptr``, ``indices``,
        ``data``) on the masters, the load per Pa, the rib map (interior rib k = 1..n_ribs-2,
        body ``rib_k``: master index of its W and theta), the node axes and the expansion to
        the plate dofs (CSR) from which the flex vertices' z (dof 4 n) is read."""
        def csr(m):
            m = sp.csr_matrix(m)
            m.sort_indices()
            return {"indptr": m.indptr.astype(np.int64), "indices": m.indices.astype(np.int64),
                    "data": m.data.astype(float), "shape": m.shape}
        return {"k_linear": csr(self.k_linear), "g_fmc": csr(self.g_fmc), "k_chain_unit": csr(self.k_chain_unit),
                "f_unit": np.asarray(self.f_unit, float), "expand": csr(self.expand),
                "rib_index": np.arange(1, self.n_ribs - 1), "rib_w": np.asarray(self.rib_w, np.int64),
                "rib_theta": np.asarray(self.rib_theta, np.int64), "xs": self.xs, "ys": self.ys,
                "pitch_m": self.pitch_m}


def _constraint_map(xs, ys, bonded, pitch_m, n_ribs):
    """expand ``[4 nx ny, n]``: plate dofs from the masters; the master indices of the ribs."""
    nx, ny = len(xs), len(ys)
    nd = 4 * nx * ny
    node_rib = np.repeat(bonded, nx)                       # node j nx + i -> its rib (or -1)
    free_dofs = np.flatnonzero(np.repeat(node_rib < 0, 4))
    interior = np.arange(1, n_ribs - 1)
    nf = len(free_dofs)
    rib_w = nf + np.arange(len(interior))
    rib_theta = nf + len(interior) + np.arange(len(interior))
    rows, cols, vals = list(free_dofs), list(range(nf)), [1.0] * nf
    for node in np.flatnonzero((node_rib > 0) & (node_rib < n_ribs - 1)):
        r = node_rib[node] - 1
        dy = ys[node // nx] - node_rib[node] * pitch_m
        rows += [4 * node + W, 4 * node + W, 4 * node + WY]
        cols += [rib_w[r], rib_theta[r], rib_theta[r]]
        vals += [1.0, dy, 1.0]
    expand = sp.csr_matrix((vals, (rows, cols)), shape=(nd, nf + 2 * len(interior)))
    return expand, rib_w, rib_theta


def _rib_matrix(n, rib_w, rib_theta, kb_full: np.ndarray) -> sp.csr_matrix:
    """A matrix on (W_k, theta_k) of all ribs ``[2 n_ribs]^2`` (grips held) on the masters."""
    nrib = kb_full.shape[0] // 2
    idx = np.full(2 * nrib, -1)
    idx[2 * np.arange(1, nrib - 1)] = rib_w
    idx[2 * np.arange(1, nrib - 1) + 1] = rib_theta
    keep = np.flatnonzero(idx >= 0)
    coo = sp.coo_matrix(kb_full[np.ix_(keep, keep)])
    return sp.csr_matrix((coo.data, (idx[keep][coo.row], idx[keep][coo.col])), shape=(n, n))


def _rib_chain(n_ribs, width_m, n, rib_w, rib_theta, pitch_m, stringer_ei):
    """(stringers' Hermite beams, rib chain string per 1 N/m) on the masters."""
    kb, kc = np.zeros((2 * n_ribs, 2 * n_ribs)), np.zeros((2 * n_ribs, 2 * n_ribs))
    ke = ss.hermite_beam_stiffness(stringer_ei, pitch_m)
    for k in range(n_ribs - 1):
        idx = [2 * k, 2 * k + 1, 2 * k + 2, 2 * k + 3]
        kb[np.ix_(idx, idx)] += ke
        kc[np.ix_([2 * k, 2 * k + 2], [2 * k, 2 * k + 2])] += width_m / pitch_m * np.array([[1, -1], [-1, 1]])
    return _rib_matrix(n, rib_w, rib_theta, kb), _rib_matrix(n, rib_w, rib_theta, kc)


def rib_top_width_m(skin) -> float:
    """The bonded rib-top width: the honeycomb's rib thickness (skins.toml, as the budget)."""
    return float(skin.honeycomb.rib_thickness_m)


def assemble_plate(width_m: float, n_ribs: int, pitch_m: float, rib_top_m: float, d_matrix, rod_ei_nm2: float,
                   stringer_ei_nm2: float, mesh: FEMeshParams, subdivision: int) -> SkinFEOperator:
    """The static model of a skin given by its numbers (:func:`assemble` reads them from a layout).

    Args:
      width_m: chord width; n_ribs: ribs including the two grips; pitch_m: rib pitch;
      rib_top_m: bonded rib-top width (0: the FMC is held on the rib's centre line only);
      d_matrix: FMC bending stiffness [3, 3]; rod_ei_nm2: chordwise rod on each mid-cell row
      (0: none); stringer_ei_nm2: the stringers' summed EI (0: none).
    """
    xs = np.linspace(-0.5 * width_m, 0.5 * width_m, mesh.chord_elements * subdivision + 1)
    ys, bonded, mid = span_axis(n_ribs, pitch_m, rib_top_m, mesh, subdivision)
    expand, rib_w, rib_theta = _constraint_map(xs, ys, bonded, pitch_m, n_ribs)
    et = expand.T.tocsr()
    k_plate = plate_fe.bending_stiffness(xs, ys, d_matrix)
    if rod_ei_nm2 > 0:
        for j in mid:
            k_plate = k_plate + plate_fe.row_rod_stiffness(xs, ys, int(j), rod_ei_nm2)
    n = expand.shape[1]
    k_str, k_chain = _rib_chain(n_ribs, width_m, n, rib_w, rib_theta, pitch_m, stringer_ei_nm2)
    k_lin = sp.csr_matrix(et @ k_plate @ expand) + k_str
    g = sp.csr_matrix(et @ plate_fe.geometric_stiffness(xs, ys, 1.0) @ expand)
    f = et @ plate_fe.pressure_load(xs, ys, 1.0)
    return SkinFEOperator(xs, ys, pitch_m, sp.csr_matrix(k_lin), g, k_chain, np.asarray(f), expand, rib_w,
                          rib_theta, mid, n_ribs)


def assemble(lay: ss.SkinLayout, mesh: FEMeshParams | None = None, subdivision: int | None = None,
             pitch_m: float | None = None, rib_top_m: float | None = None) -> SkinFEOperator:
    """The static model of ``lay``'s skin at ``pitch_m`` (default the layout's) on the FE mesh."""
    mesh = mesh or load_fe_mesh()
    skin = lay.skin
    e_rod = load_materials().solid("carbon_rod").modulus_pa
    rod_ei = float(ss.rod_bending_stiffness(e_rod, skin.rod_diameter_m)) if skin.rod_diameter_m > 0 else 0.0
    str_ei = float(skin.stringer_count * ss.rod_bending_stiffness(e_rod, skin.stringer_diameter_m))
    return assemble_plate(skin.width_m, lay.n_ribs, lay.pitch if pitch_m is None else float(pitch_m),
                          rib_top_width_m(skin) if rib_top_m is None else float(rib_top_m),
                          skin.fmc.response("eq27").d, rod_ei, str_ei, mesh,
                          mesh.default_subdivision if subdivision is None else int(subdivision))


@dataclasses.dataclass(frozen=True)
class Tensions:
    """Spanwise tensions at a pitch [N/m]: FMC + adhesive, the honeycomb's share, and c."""

    fmc: float
    honeycomb: float
    stretch_c: float


def tensions(skin, pitch_m: float, nonlinear: bool = True) -> Tensions:
    """The budget's tensions at the strain of ``pitch_m`` and the stretch constant c (0: linear)."""
    strain = pitch_m / skin.rest_pitch_m - 1.0
    fmc = ss.fmc_tension_n_per_m(skin, strain)
    total = ss.total_tension_n_per_m(skin, strain)
    k_n = ss.fmc_tension_n_per_m(skin, 1.0) - ss.fmc_tension_n_per_m(skin, 0.0)
    c = k_n / (skin.width_m * skin.n_cells * skin.rest_pitch_m) if nonlinear else 0.0
    return Tensions(float(fmc), float(total - fmc), float(c))


@dataclasses.dataclass(frozen=True)
class StaticSolution:
    u: np.ndarray
    q_membrane: float            # Q = 1/2 u^T G u [J per N/m]
    tension_n_per_m: float       # the FMC tension N + c Q
    iterations: int


def solve(op: SkinFEOperator, t: Tensions, pressure_pa: float, tol: float = 1e-10, max_iter: int = 50) -> StaticSolution:
    """The static equilibrium: (K + N_eff G) u = q f with N_eff = N + c Q(u) (secant on N_eff)."""
    base = op.k_linear + t.honeycomb * op.k_chain_unit
    rhs = pressure_pa * op.f_unit

    def at(neff):
        # natural order: the node numbering (j nx + i, chord fastest) is already banded
        u = spl.splu((base + neff * op.g_fmc).tocsc(), permc_spec="NATURAL").solve(rhs)
        return u, 0.5 * float(u @ (op.g_fmc @ u))

    n0 = t.fmc
    u, q = at(n0)
    if t.stretch_c == 0.0:
        return StaticSolution(u, q, n0, 1)
    x0, g0 = n0, -t.stretch_c * q                 # residual r(N) = N - n0 - c Q(u(N))
    x1 = n0 + t.stretch_c * q
    for it in range(2, max_iter + 1):
        u, q = at(x1)
        g1 = x1 - n0 - t.stretch_c * q
        if abs(g1) <= tol * max(abs(x1), 1.0) or g1 == g0:
            return StaticSolution(u, q, x1, it)
        x0, x1, g0 = x1, x1 - g1 * (x1 - x0) / (g1 - g0), g1
    raise ParameterError(f"skin FE membrane iteration did not converge ({max_iter} solves, residual {g1:.3e} N/m)")


def potential(op: SkinFEOperator, t: Tensions, pressure_pa: float, u) -> float:
    """Pi(u) [J] of the module docstring."""
    q = 0.5 * float(u @ (op.g_fmc @ u))
    lin = 0.5 * float(u @ ((op.k_linear + t.honeycomb * op.k_chain_unit) @ u))
    return lin + t.fmc * q + 0.5 * t.stretch_c * q * q - pressure_pa * float(op.f_unit @ u)


def measures(op: SkinFEOperator, u) -> tuple[float, float]:
    """(centre rib W, FMC mid-cell deflection minus the mean of its two ribs) [m], downward:
    Fig. 76c's measures at the chord centre of the cell after the centre rib."""
    w = (op.expand @ u)[W::4].reshape(len(op.ys), len(op.xs))
    ribs = np.zeros(op.n_ribs)
    ribs[1:-1] = u[op.rib_w]
    kc = (op.n_ribs - 1) // 2
    ic = len(op.xs) // 2
    return float(ribs[kc]), float(w[op.mid_rows[kc], ic] - 0.5 * (ribs[kc] + ribs[kc + 1]))


def static_deflection(lay: ss.SkinLayout, pressure_pa: float, subdivision: int | None = None,
                      nonlinear: bool = True, rib_top_m: float | None = None, mesh: FEMeshParams | None = None):
    """(centre rib, FMC relative) deflection [m] and the solution, at the layout's strain."""
    op = assemble(lay, mesh, subdivision, rib_top_m=rib_top_m)
    sol = solve(op, tensions(lay.skin, op.pitch_m, nonlinear), pressure_pa)
    rib, rel = measures(op, sol.u)
    return rib, rel, op, sol


def end_pull(assemble_at: Callable[[float], SkinFEOperator], tensions_at: Callable[[float], Tensions],
             pitch_m: float, n_cells: int, pressure_pa: float, rel_step: float = 1e-5) -> tuple[float, StaticSolution]:
    """Loaded minus unloaded in-plane force at the cap [N]: (1 / n_cells) dPi/dp at the loaded
    equilibrium u (fixed; the envelope theorem), by a central difference of the potential of the
    operator assembled at p -+ dp. Returns (the change, the solution at ``pitch_m``)."""
    sol = solve(assemble_at(pitch_m), tensions_at(pitch_m), pressure_pa)
    dp = rel_step * pitch_m
    vals = [potential(assemble_at(p), tensions_at(p), pressure_pa, sol.u) for p in (pitch_m - dp, pitch_m + dp)]
    return (vals[1] - vals[0]) / (2 * dp) / n_cells, sol


def end_pull_change(lay: ss.SkinLayout, pressure_pa: float, subdivision: int | None = None,
                    nonlinear: bool = True, rib_top_m: float | None = None, mesh: FEMeshParams | None = None) -> float:
    """:func:`end_pull` of the layout's skin at its strain (the rib tops keep their width, the
    free spans stretch). Positive: the load pulls the cap in (the loaded cell extends less)."""
    return end_pull(lambda p: assemble(lay, mesh, subdivision, pitch_m=p, rib_top_m=rib_top_m),
                    lambda p: tensions(lay.skin, p, nonlinear), lay.pitch, lay.n_ribs - 1, pressure_pa)[0]


def richardson(values, ratio: float = 2.0) -> dict:
    """Observed order and extrapolated value from the three finest of a nested refinement
    (``values`` coarse to fine, spacing ratio ``ratio`` between successive entries)."""
    f1, f2, f3 = (float(v) for v in values[-3:])
    d12, d23 = f1 - f2, f2 - f3
    if d23 == 0.0 or d12 == 0.0 or d12 / d23 <= 0.0:
        return {"observed_order": None, "extrapolated": f3, "monotone": False}
    order = math.log(abs(d12 / d23)) / math.log(ratio)
    return {"observed_order": order, "extrapolated": f3 - d23 / (ratio ** order - 1.0), "monotone": True}


def crossing_strain(layout_at: Callable[[float], ss.SkinLayout], pressure_pa: float, strains,
                    xtol: float = 1e-5, **kw) -> tuple[float | None, np.ndarray]:
    """The strain where the load's end-pull change changes sign (the loaded and unloaded
    strain-pressure curves cross): the first sign change on ``strains``, refined by Brent's
    method (``xtol`` in strain); None when it keeps its sign over them. Returns (crossing or
    None, the end-pull changes on ``strains`` [N])."""
    from scipy.optimize import brentq

    strains = np.asarray(strains, float)
    df = np.array([end_pull_change(layout_at(float(e)), pressure_pa, **kw) for e in strains])
    change = np.flatnonzero(np.sign(df[:-1]) != np.sign(df[1:]))
    if not len(change):
        return None, df
    k = int(change[0])
    root = brentq(lambda e: end_pull_change(layout_at(e), pressure_pa, **kw), strains[k], strains[k + 1], xtol=xtol)
    return float(root), df
