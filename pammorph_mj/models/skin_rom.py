"""The cell skin's converged out-of-plane model reduced to a few Ritz coordinates (thesis §3.4.2-3).

:mod:`pammorph_mj.models.skin_fe` solves the cell skin's static out-of-plane equilibrium on a
converged Bogner-Fox-Schmit mesh (~6000 unknowns at the default subdivision). A direct sparse
or banded solve of it costs milliseconds (mjcf/cell/README.md), against the 25 us a 0.5 ms
physics step may spend at 20x real time. The cell therefore carries a Galerkin reduction of the
same potential:

* the unknowns u = Phi a, Phi ``[n, r]`` a Ritz basis of static FE solutions (snapshots) over the
  pitch range (strain ``strain_min`` .. ``strain_max``), the membrane's effective tension range
  (N .. N + c Q at ``pressure_max``) and each chordwise pressure mode (Legendre P_0 ..
  P_{m-1} of the chord coordinate, spanwise uniform), orthonormal in the stiffness at mid range
  (Phi^T K Phi = 1) and truncated at the rank ``max_rank`` (its error table: mjcf/cell/README.md);
* the potential Pi(a; p) = 1/2 a^T A(p) a + N(p) Q + c Q^2 / 2 - P . B(p)^T a, Q = 1/2 a^T G(p) a,
  with A = Phi^T (k_linear + N_hc k_chain_unit) Phi, G = Phi^T g_fmc Phi, B = Phi^T f_mode
  (the load of each mode at 1 Pa amplitude), tabulated on a pitch grid with their pitch
  derivatives (from the operator assembled at p -+ dp) and interpolated by cubic Hermite
  polynomials: value and derivative from one polynomial, so the cap force below is the exact
  derivative of the interpolated potential;
* the equilibrium dPi/da = 0 by Newton on a (r x r Cholesky), and the end pull
  dPi*/d(span) = (1 / n) dPi/dp at fixed a (the envelope theorem of
  :func:`pammorph_mj.models.skin_fe.end_pull`) acting on the cap through the cell's skin
  tendon.

Assumptions: the cells are identical and in series, so every cell has the pitch span / n (the
bonded grips and the symmetric load make the pitches equal to first order); the out-of-plane
response is quasi-static (the skin's lowest out-of-plane mode, 135 Hz, against 1 Hz driving);
the pressure is uniform along the span of a cell and smooth along the chord (three modes).
The in-plane law stays the cell's skin tendon (:func:`pammorph_mj.models.cell.skin_law`).

:func:`solve` is the numpy reference of the native solve (``native/src/skinrom.c``, the
``pammorph.skinrom`` plugin); :func:`build` computes the tables from ``skin_fe``.
"""

from __future__ import annotations

import dataclasses
import json

import mujoco
import numpy as np
import scipy.linalg as sla
import scipy.sparse as sp
import scipy.sparse.linalg as spl

from pammorph_mj.core import overrides, plugins, resources
from pammorph_mj.core.errors import ParameterError
from pammorph_mj.core.validation import build as build_params, check_range, load_toml
from pammorph_mj.models import cell_skin, pam_actuator, skin_fe
from pammorph_mj.models import skin_sample as ss
from pammorph_mj.physics import plate_fe

W = skin_fe.W


@dataclasses.dataclass(frozen=True)
class RomParams:
    """The reduction's choices (``skin/mujoco.toml [fe_rom]``)."""

    subdivision: int
    strain_min: float
    strain_max: float
    pitch_nodes: int
    snapshot_strains: int
    pressure_max_pa: float
    tension_levels: int
    pressure_modes: int
    energy_tol: float
    max_rank: int
    newton_tol: float
    max_iterations: int
    derivative_step: float
    visual_exaggeration: float
    visual_stride: int

    def __post_init__(self):
        check_range("subdivision", self.subdivision, 1, 16)
        check_range("strain_min", self.strain_min, -0.5, 0.0)
        check_range("strain_max", self.strain_max, 1.0, 2.0)
        check_range("pitch_nodes", self.pitch_nodes, 4, 200)
        check_range("snapshot_strains", self.snapshot_strains, 2, 200)
        check_range("pressure_max_pa", self.pressure_max_pa, 0.0, 1e5, lo_open=True)
        check_range("tension_levels", self.tension_levels, 1, 20)
        check_range("pressure_modes", self.pressure_modes, 1, 8)
        check_range("energy_tol", self.energy_tol, 0.0, 1e-2, lo_open=True)
        check_range("max_rank", self.max_rank, 1, 200)
        check_range("newton_tol", self.newton_tol, 0.0, 1e-3, lo_open=True)
        check_range("max_iterations", self.max_iterations, 1, 100)
        check_range("derivative_step", self.derivative_step, 0.0, 1e-2, lo_open=True)
        check_range("visual_exaggeration", self.visual_exaggeration, 0.0, 1e4, lo_open=True)
        check_range("visual_stride", self.visual_stride, 1, 64)


@overrides.cached
def load_rom_params() -> RomParams:
    raw = dict(load_toml(resources.data_path("skin", "mujoco.toml"))["fe_rom"])
    return build_params(RomParams, raw, "mujoco.toml [fe_rom]")


@dataclasses.dataclass(frozen=True)
class SkinRom:
    """The reduced skin of one cell (module docstring).

    Attributes:
      pitch_m: ``[K]`` the table's pitch nodes; values, slopes: ``[K, ncol]`` the tabulated
        columns and their pitch derivatives (:meth:`split`: A, G upper triangles, B, N).
      rank: r; n_modes: chordwise pressure modes (the input); n_cells: cells in series.
      stretch_c: c of the membrane [N/m per J/(N/m)] (skin_fe.tensions).
      rib_w, rib_theta: ``[n_ribs - 2, r]`` the interior ribs' W and slope per unit a.
      node_w: ``[ny, nx, r]`` the FE nodes' deflection per unit a; xs ``[nx]``;
        ys_ref ``[ny]`` at ``pitch_ref_m``, ys_slope ``[ny]`` (y = ys_ref + ys_slope (p - p_ref)).
      column_edges: the FE mesh's chord node coordinates [m] (the columns the modes are
        averaged over).
      mid_row: ``[n_ribs - 1]`` the mid-cell node rows; n_ribs; rest_pitch_m.
    """

    pitch_m: np.ndarray
    values: np.ndarray
    slopes: np.ndarray
    rank: int
    n_modes: int
    n_cells: int
    stretch_c: float
    rib_w: np.ndarray
    rib_theta: np.ndarray
    node_w: np.ndarray
    xs: np.ndarray
    ys_ref: np.ndarray
    ys_slope: np.ndarray
    pitch_ref_m: float
    column_edges: np.ndarray
    mid_row: np.ndarray
    n_ribs: int
    rest_pitch_m: float
    newton_tol: float
    max_iterations: int

    @property
    def n_tri(self) -> int:
        return self.rank * (self.rank + 1) // 2

    def split(self, row: np.ndarray):
        """(A, G, B, N) of one table row ``[ncol]``: A, G ``[r, r]``, B ``[r, n_modes]``, N."""
        r, nt = self.rank, self.n_tri
        iu = np.triu_indices(r)
        out = []
        for k in range(2):
            m = np.zeros((r, r))
            m[iu] = row[k * nt:(k + 1) * nt]
            out.append(m + np.triu(m, 1).T)
        b = row[2 * nt:2 * nt + r * self.n_modes].reshape(r, self.n_modes)
        return out[0], out[1], b, float(row[-1])

    def at(self, pitch_m: float):
        """Hermite interpolation: (value row, derivative row) at ``pitch_m`` (outside the nodes
        the end's tangent line)."""
        return hermite(self.pitch_m, self.values, self.slopes, float(pitch_m))

    def strain(self, pitch_m):
        return np.asarray(pitch_m) / self.rest_pitch_m - 1.0


def hermite(xp: np.ndarray, v: np.ndarray, s: np.ndarray, x: float):
    """Cubic Hermite interpolant of nodes ``xp`` (values ``v``, slopes ``s``, rows) at ``x``:
    (value, derivative); outside the nodes the end's tangent line. The operations match
    ``native/src/skinrom.c``."""
    if x < xp[0] or x > xp[-1]:
        e = 0 if x < xp[0] else len(xp) - 1
        return v[e] + s[e] * (x - xp[e]), s[e].copy()
    k = int(np.clip(np.searchsorted(xp, x, side="right") - 1, 0, len(xp) - 2))
    h = xp[k + 1] - xp[k]
    t = (x - xp[k]) / h
    t2 = t * t
    t3 = t2 * t
    h00, h10, h01, h11 = 2.0 * t3 - 3.0 * t2 + 1.0, t3 - 2.0 * t2 + t, -2.0 * t3 + 3.0 * t2, t3 - t2
    d00, d10, d01, d11 = (6.0 * t2 - 6.0 * t) / h, 3.0 * t2 - 4.0 * t + 1.0, (-6.0 * t2 + 6.0 * t) / h, 3.0 * t2 - 2.0 * t
    val = h00 * v[k] + (h10 * h) * s[k] + h01 * v[k + 1] + (h11 * h) * s[k + 1]
    der = d00 * v[k] + d10 * s[k] + d01 * v[k + 1] + d11 * s[k + 1]
    return val, der


# --------------------------------------------------------------------------------------------
# the reduced solve (numpy reference of the native plugin)
# --------------------------------------------------------------------------------------------

@dataclasses.dataclass(frozen=True)
class RomState:
    a: np.ndarray            # the Ritz coordinates
    end_pull_n: float        # dPi/d(span) at the equilibrium [N] (+: pulls the cap in)
    iterations: int
    update: float            # the last Newton update's largest |da|
    converged: bool


def solve(rom: SkinRom, pitch_m: float, mode_pa, a0=None) -> RomState:
    """The reduced equilibrium at ``pitch_m`` under the pressure ``mode_pa`` (a scalar: uniform,
    or ``[n_modes]`` amplitudes, Pa; :func:`column_pressures`) from ``a0`` (default 0), and its
    end pull."""
    pcol = column_pressures(rom, mode_pa)
    val, der = rom.at(pitch_m)
    a_m, g_m, b_m, n_t = rom.split(val)
    da_m, dg_m, db_m, dn_t = rom.split(der)
    c = rom.stretch_c
    b = b_m @ pcol
    a = np.zeros(rom.rank) if a0 is None else np.array(a0, float)
    it, upd, ok = 0, 0.0, False
    for it in range(1, rom.max_iterations + 1):
        ga = g_m @ a
        q = 0.5 * float(a @ ga)
        neff = n_t + c * q
        grad = a_m @ a + neff * ga - b
        hess = a_m + neff * g_m + c * np.outer(ga, ga)
        step = sla.cho_solve(sla.cho_factor(hess, lower=True), grad)
        a = a - step
        upd = float(np.max(np.abs(step)))
        if upd <= rom.newton_tol * max(float(np.max(np.abs(a))), 1e-300):
            ok = True
            break
    ga = g_m @ a
    q = 0.5 * float(a @ ga)
    dpi = (0.5 * float(a @ (da_m @ a)) + dn_t * q + (n_t + c * q) * 0.5 * float(a @ (dg_m @ a))
           - float(pcol @ (db_m.T @ a)))
    return RomState(a, dpi / rom.n_cells, it, upd, ok)


def measures(rom: SkinRom, a) -> tuple[float, float]:
    """(centre rib W, FMC mid-cell deflection minus the mean of its two ribs) [m], downward, as
    :func:`pammorph_mj.models.skin_fe.measures`."""
    ribs = np.zeros(rom.n_ribs)
    ribs[1:-1] = rom.rib_w @ a
    kc = (rom.n_ribs - 1) // 2
    ic = len(rom.xs) // 2
    w = float(rom.node_w[rom.mid_row[kc], ic] @ a)
    return float(ribs[kc]), w - 0.5 * float(ribs[kc] + ribs[kc + 1])


def rib_deflections(rom: SkinRom, a) -> np.ndarray:
    """``[n_ribs]`` every rib's W [m] (grips 0), downward."""
    out = np.zeros(rom.n_ribs)
    out[1:-1] = rom.rib_w @ np.asarray(a)
    return out


def field(rom: SkinRom, a, pitch_m: float):
    """The FMC's deflection on the FE nodes: (xs ``[nx]``, ys ``[ny]`` from the root rib's
    centre line, w ``[ny, nx]`` downward) [m]."""
    return rom.xs, rom.ys_ref + rom.ys_slope * (pitch_m - rom.pitch_ref_m), rom.node_w @ np.asarray(a)


def column_pressures(rom: SkinRom, pressure_pa) -> np.ndarray:
    """The chordwise pressure modes' amplitudes (Pa; Legendre P_m of xi = 2 x / chord) from a
    scalar (uniform), ``[n_modes]`` amplitudes, or a callable ``f(x_m) -> Pa`` of the chord
    coordinate (its Legendre projection, 16-point Gauss over the chord)."""
    if callable(pressure_pa):
        g, w = np.polynomial.legendre.leggauss(16)
        half = 0.5 * (rom.xs[-1] - rom.xs[0])
        f = np.asarray([float(pressure_pa(float(x))) for x in 0.5 * (rom.xs[-1] + rom.xs[0]) + half * g])
        return np.array([(2 * k + 1) / 2.0 * float(np.sum(w * f * np.polynomial.legendre.legval(g, np.eye(rom.n_modes)[k])))
                         for k in range(rom.n_modes)])
    p = np.asarray(pressure_pa, float)
    if p.ndim == 0:
        out = np.zeros(rom.n_modes)
        out[0] = float(p)
        return out
    if p.shape != (rom.n_modes,):
        raise ParameterError(f"skin pressure: {p.shape} values given, the cell skin takes 1 (uniform) or "
                             f"{rom.n_modes} (chordwise mode amplitudes)")
    return p.copy()


# --------------------------------------------------------------------------------------------
# building the reduction from skin_fe
# --------------------------------------------------------------------------------------------

def column_loads(op: skin_fe.SkinFEOperator) -> np.ndarray:
    """``[n, nx - 1]`` the consistent load of 1 Pa on each chord column (one FE element wide,
    the whole span) on the masters."""
    nx, ny = len(op.xs), len(op.ys)
    out = np.zeros((op.expand.shape[0], nx - 1))
    for i in range(nx - 1):
        sub = np.asarray(plate_fe.pressure_load(op.xs[i:i + 2], op.ys, 1.0))
        nodes = (np.arange(ny)[:, None] * nx + i + np.arange(2)[None, :]).ravel()
        dofs = (4 * nodes[:, None] + np.arange(4)[None, :]).ravel()
        out[dofs, i] += sub
    return np.asarray(op.expand.T @ out)


def mode_matrix(xs, n_modes: int) -> np.ndarray:
    """``[nx - 1, n_modes]`` each chord column's mean of the Legendre polynomials
    P_0 .. P_{n_modes - 1} of xi = 2 x / chord (exact: 4-point Gauss on a degree <= 7 mode)."""
    half = 0.5 * (xs[-1] - xs[0])
    g, w = np.polynomial.legendre.leggauss(4)
    lo, hi = xs[:-1], xs[1:]
    xi = (0.5 * (lo + hi)[:, None] + 0.5 * (hi - lo)[:, None] * g[None, :]) / half
    return np.stack([0.5 * (np.polynomial.legendre.legval(xi, np.eye(n_modes)[m]) @ w)
                     for m in range(n_modes)], axis=1)


def mode_loads(op: skin_fe.SkinFEOperator, n_modes: int) -> np.ndarray:
    """``[n, n_modes]`` the load of each chordwise pressure mode (1 Pa amplitude; the mode's
    mean over each chord column on that column)."""
    return column_loads(op) @ mode_matrix(op.xs, n_modes)


def _operator_at(lay: ss.SkinLayout, sub: int, pitch_m: float):
    op = skin_fe.assemble(lay, subdivision=sub, pitch_m=pitch_m)
    return op, skin_fe.tensions(lay.skin, pitch_m)


def _snapshots(operator_at, rest: float, rp: RomParams) -> tuple[np.ndarray, sp.csr_matrix]:
    """Static FE solutions over pitch x effective tension x pressure mode (unit energy each) and
    the mid-range stiffness the basis is orthonormal in."""
    snaps = []
    for e in np.linspace(rp.strain_min, rp.strain_max, rp.snapshot_strains):
        op, t = operator_at(rest * (1.0 + e))
        sol = skin_fe.solve(op, t, rp.pressure_max_pa)
        base = op.k_linear + t.honeycomb * op.k_chain_unit
        loads = mode_loads(op, rp.pressure_modes)
        for neff in t.fmc + (sol.tension_n_per_m - t.fmc) * np.linspace(0.0, 1.0, rp.tension_levels):
            lu = spl.splu((base + neff * op.g_fmc).tocsc(), permc_spec="NATURAL")
            snaps.append(lu.solve(loads))
    mid = 0.5 * (rp.strain_min + rp.strain_max)
    op, t = operator_at(rest * (1.0 + mid))
    k_ref = sp.csr_matrix(op.k_linear + t.honeycomb * op.k_chain_unit + t.fmc * op.g_fmc)
    s = np.hstack(snaps)
    s /= np.sqrt(np.einsum("ij,ij->j", s, k_ref @ s))
    return s, k_ref


def basis(snapshots: np.ndarray, k_ref, energy_tol: float, max_rank: int) -> tuple[np.ndarray, np.ndarray]:
    """The Ritz basis ``[n, r]`` (Phi^T K_ref Phi = 1): the snapshots' principal directions in the
    K_ref energy, keeping r where the discarded share of their energy is <= ``energy_tol``.
    Returns (Phi, the eigenvalues in decreasing order)."""
    gram = snapshots.T @ (k_ref @ snapshots)
    lam, vec = np.linalg.eigh(0.5 * (gram + gram.T))
    lam, vec = lam[::-1], vec[:, ::-1]
    lam = np.maximum(lam, 0.0)
    tail = 1.0 - np.cumsum(lam) / lam.sum()
    r = min(max_rank, int(np.argmax(tail <= energy_tol)) + 1)
    phi = snapshots @ (vec[:, :r] / np.sqrt(lam[:r]))
    # one Gram-Schmidt pass in K_ref against round-off
    m = phi.T @ (k_ref @ phi)
    phi = phi @ np.linalg.inv(np.linalg.cholesky(0.5 * (m + m.T))).T
    return phi, lam


def _row(op, t, phi, n_modes: int) -> np.ndarray:
    iu = np.triu_indices(phi.shape[1])
    a = phi.T @ ((op.k_linear + t.honeycomb * op.k_chain_unit) @ phi)
    g = phi.T @ (op.g_fmc @ phi)
    b = phi.T @ mode_loads(op, n_modes)
    return np.concatenate([a[iu], g[iu], b.ravel(), [t.fmc]])


def tables(operator_at, rest: float, rp: RomParams, phi: np.ndarray):
    """(pitch nodes, values, slopes): the reduced matrices at each node and their pitch
    derivatives (central difference of the assembled operator, relative step derivative_step)."""
    nodes = rest * (1.0 + np.linspace(rp.strain_min, rp.strain_max, rp.pitch_nodes))
    vals, slopes = [], []
    for p in nodes:
        dp = rp.derivative_step * p
        lo, hi = (_row(*operator_at(x), phi, rp.pressure_modes) for x in (p - dp, p + dp))
        vals.append(_row(*operator_at(p), phi, rp.pressure_modes))
        slopes.append((hi - lo) / (2.0 * dp))
    return nodes, np.array(vals), np.array(slopes)


def build_rom(lay: ss.SkinLayout, rp: RomParams | None = None) -> SkinRom:
    """The reduction of ``lay``'s skin (its rest pitch and cells; ``lay.pitch`` unused)."""
    rp = rp or load_rom_params()
    return build_from(lambda p: _operator_at(lay, rp.subdivision, p), lay.skin.rest_pitch_m, rp)


def build_from(operator_at, rest_pitch_m: float, rp: RomParams) -> SkinRom:
    """The reduction of the FE model ``operator_at(pitch) -> (SkinFEOperator, Tensions)`` (the
    pitches of ``rp``'s strains from ``rest_pitch_m``)."""
    rest = rest_pitch_m
    snaps, k_ref = _snapshots(operator_at, rest, rp)
    phi, _ = basis(snaps, k_ref, rp.energy_tol, rp.max_rank)
    nodes, vals, slopes = tables(operator_at, rest, rp, phi)
    op0, t0 = operator_at(rest)
    op1, _ = operator_at(2.0 * rest)
    w_nodes = np.asarray(op0.expand[W::4] @ phi).reshape(len(op0.ys), len(op0.xs), phi.shape[1])
    return SkinRom(pitch_m=nodes, values=vals, slopes=slopes, rank=phi.shape[1], n_modes=rp.pressure_modes,
                   n_cells=op0.n_ribs - 1, stretch_c=float(t0.stretch_c), rib_w=phi[op0.rib_w],
                   rib_theta=phi[op0.rib_theta], node_w=w_nodes, xs=op0.xs, ys_ref=op0.ys,
                   ys_slope=(op1.ys - op0.ys) / rest, pitch_ref_m=rest, column_edges=op0.xs.copy(),
                   mid_row=op0.mid_rows, n_ribs=op0.n_ribs, rest_pitch_m=rest, newton_tol=rp.newton_tol,
                   max_iterations=rp.max_iterations)


# --------------------------------------------------------------------------------------------
# the cell's reduction, computed once per input set in the process
# --------------------------------------------------------------------------------------------

_memo: dict[str, SkinRom] = {}


def cached_rom(lay: ss.SkinLayout, rp: RomParams | None = None) -> SkinRom:
    """:func:`build_rom`, computed once per distinct input (skin, mesh, reduction choices) and
    kept in the process (~9 s on one core). Nothing is written to disk: a saved model carries its
    tables (``<custom><text>``), and a stale or edited file can never stand in for the reduction."""
    rp = rp or load_rom_params()
    key = json.dumps([repr(lay.skin), lay.n_ribs, repr(rp), repr(skin_fe.load_fe_mesh())], sort_keys=True)
    if key not in _memo:
        _memo[key] = build_rom(lay, rp)
    return _memo[key]


# --------------------------------------------------------------------------------------------
# the native plugin: model text and runtime access
# --------------------------------------------------------------------------------------------

ROM_INSTANCE = "skin_rom"
ROM_TABLE = "skin_rom_table"
#: the diagnostics after the Ritz coordinates in plugin_state (native/src/skinrom.c kState)
DIAGNOSTICS = ("iterations", "update", "failed", "end_pull_n")


def table_text(rom: SkinRom) -> str:
    """The plugin's ``table``: CSV pitch,slope,c0.. (a value and a derivative row per node)."""
    head = "pitch,slope," + ",".join(f"c{j}" for j in range(rom.values.shape[1]))
    lines = [head]
    for p, v, s in zip(rom.pitch_m, rom.values, rom.slopes):
        for flag, row in ((0, v), (1, s)):
            lines.append(",".join([repr(float(p)), str(flag)] + [repr(float(x)) for x in row]))
    return "\n".join(lines) + "\n"


ROM_VISUAL = "skin_rom_visual"


def visual_rows(rom: SkinRom, stride: int) -> tuple[np.ndarray, np.ndarray]:
    """(the FE node rows drawn: every ``stride``-th and every rib centre line, the rib centre
    lines' positions among them)."""
    ribs = [int(np.argmin(np.abs(rom.ys_ref - k * rom.pitch_ref_m))) for k in range(rom.n_ribs)]
    rows = np.union1d(np.arange(0, len(rom.ys_ref), stride), ribs)
    return rows, np.searchsorted(rows, ribs)


def visual_text(rom: SkinRom, rows: np.ndarray) -> str:
    """The plugin's ``visual`` table: x, y_ref, y_slope and w per unit a of the drawn nodes."""
    lines = ["x,y_ref,y_slope," + ",".join(f"phi{k}" for k in range(rom.rank))]
    for j in rows:
        for i, x in enumerate(rom.xs):
            vals = [x, rom.ys_ref[j], rom.ys_slope[j], *rom.node_w[j, i]]
            lines.append(",".join(repr(float(v)) for v in vals))
    return "\n".join(lines) + "\n"


@dataclasses.dataclass(frozen=True)
class Drawing:
    """How the plugin draws the skin: from ``site`` (the root rib's centre line), the FMC
    ``z_m`` above it, deflections x ``scale``, every ``stride``-th node row, rib boxes of half
    sizes ``rib_half_m``."""

    site: str
    z_m: float
    scale: float
    stride: int
    rib_half_m: tuple


def add_plugin(spec: mujoco.MjSpec, rom: SkinRom, tendon: str, pressure_pa: float = 0.0,
               drawing: Drawing | None = None):
    """Adds the ``pammorph.skinrom`` instance (and its tables as model text) to ``spec``."""
    plugins.register()
    spec.activate_plugin(plugins.SKINROM_PLUGIN)
    pam_actuator.add_table(spec, ROM_TABLE, table_text(rom))
    instance = spec.add_plugin(name=ROM_INSTANCE, plugin_name=plugins.SKINROM_PLUGIN, active=True)
    cfg = {"table": ROM_TABLE, "rank": str(rom.rank), "n_modes": str(rom.n_modes),
                       "n_cells": str(rom.n_cells), "tendon": tendon, "stretch_c": repr(float(rom.stretch_c)),
                       "pressure": repr(float(pressure_pa)), "newton_tol": repr(float(rom.newton_tol)),
                       "max_iter": str(int(rom.max_iterations))}
    if drawing is not None:
        rows, ribs = visual_rows(rom, drawing.stride)
        pam_actuator.add_table(spec, ROM_VISUAL, visual_text(rom, rows))
        cfg.update({
            "visual": ROM_VISUAL, "visual_nx": str(len(rom.xs)), "visual_pitch_ref": repr(float(rom.pitch_ref_m)),
            "visual_site": drawing.site, "visual_z": repr(float(drawing.z_m)), "visual_scale": repr(float(drawing.scale)),
            "visual_ribs": " ".join([str(int(k)) for k in ribs] + [repr(float(h)) for h in drawing.rib_half_m])})
    instance.config = cfg
    return instance


def put_uniform_pressure(plugin_state, adr: int, n_modes: int, pressure_pa) -> None:
    """A uniform FMC pressure (Pa; a scalar, or one per simulation of a batched ``plugin_state``)
    into a ``pammorph.skinrom`` instance's pressure input at ``adr``: the uniform chordwise mode,
    the other ``n_modes - 1`` modes zero (what :func:`column_pressures` gives for a scalar)."""
    plugin_state[..., adr:adr + n_modes] = 0.0
    plugin_state[..., adr] = np.asarray(pressure_pa, dtype=float)


class RomForces:
    """Runtime access to a ``pammorph.skinrom`` instance: the pressure input, the Ritz
    coordinates and the diagnostics in ``plugin_state`` (a ``MjData`` or a batched view)."""

    def __init__(self, model: mujoco.MjModel, rom: SkinRom, name: str = ROM_INSTANCE):
        self.instance = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_PLUGIN, name)
        if self.instance < 0:
            raise ParameterError(f"no pammorph.skinrom instance named {name!r}")
        self.rom = rom
        adr = int(model.plugin_stateadr[self.instance])
        m, r = rom.n_modes, rom.rank
        #: the pressure modes' amplitudes, the Ritz coordinates, the diagnostics
        self.slice = slice(adr, adr + m)
        self.a_slice = slice(adr + m, adr + m + r)
        self.diag_adr = adr + m + r

    def pressure(self, data) -> np.ndarray:
        return np.array(data.plugin_state[..., self.slice])

    def set_pressure(self, data, pressure_pa) -> None:
        """Uniform (scalar), per mode (``[n_modes]``) or a callable of the chord coordinate."""
        data.plugin_state[..., self.slice] = column_pressures(self.rom, pressure_pa)

    def a(self, data) -> np.ndarray:
        return np.array(data.plugin_state[..., self.a_slice])

    def set_a(self, data, a) -> None:
        data.plugin_state[..., self.a_slice] = a

    def diagnostics(self, data) -> dict:
        return {k: np.array(data.plugin_state[..., self.diag_adr + i]) for i, k in enumerate(DIAGNOSTICS)}


def add_to_cell(spec: mujoco.MjSpec, params, tendon: str, pressure_pa: float = 0.0):
    """The cell's reduced converged skin on its skin tendon (:func:`add_plugin`), drawn from the
    root bond edge at the rib tops' height (``cell.toml [skin_full] z_m``)."""
    lay = cell_skin.cell_layout(params, 0.0)
    rp = load_rom_params()
    hc = lay.skin.honeycomb
    depth = hc.depth_m + hc.rib_raise_m
    drawing = Drawing("skin_root_edge", float(params.skin_full.z_m), rp.visual_exaggeration, rp.visual_stride,
                      (0.5 * lay.skin.width_m, 0.5 * hc.rib_thickness_m, 0.5 * depth))
    return add_plugin(spec, cached_rom(lay, rp), tendon, pressure_pa, drawing)
