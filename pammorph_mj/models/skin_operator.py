"""The skin's out-of-plane forces as the native ``pammorph.skin`` passive plugin (builder).

The plugin (``native/src/skin.c``, ``native/README.md``) applies, inside MuJoCo's
``mj_passive``, the two forces :class:`pammorph_mj.models.skin_sample.OutOfPlaneOperators`
and :func:`pammorph_mj.physics.plate.pressure_vertex_forces` define:

* ``-K(p) u`` on the skin's generalised coordinates u (FMC vertex z, rib z, rib slope), with
  the stiffness written as pitch-scaled terms so one file serves every strain of a cell whose
  ribs slide spanwise: ``K(p) = sum_e (p / p_ref)^x_e [N(p) / N_ref]^t_e K_e``. The FD plate
  operator (``physics.plate.plate_stiffness``) splits exactly by its power of the spanwise
  spacing hy = p / (m + 1): D11 w_xx^2 ~ hy, the Skin #2 rods ~ hy^0 (EI / hy on a row of
  width hy), D12 and D66 ~ hy^-1, D22 w_yy^2 ~ hy^-3; the FMC membrane stiffening (minus its
  rib-chain part) ~ N hy^-1 with N the FMC + adhesive tension of the budget (affine in the
  strain); the stringers' Hermite beams ~ L^-3 (w w), L^-2 (w theta), L^-1 (theta theta).
  :func:`operator_terms` builds them at ``p_ref``; the test checks their sum against
  ``out_of_plane_operators`` at other strains, the numpy operator staying the reference.
* the follower pressure on the flex's current triangles, one value per triangle (Pa) in the
  instance's ``plugin_state`` (:func:`set_pressure`): an input that changes during a run,
  carried by ``mj_getState``/``mj_setState`` (``mjSTATE_PLUGIN``), ``mujoco.rollout``'s initial
  state and each simulation of a ``mujoco.batch.Batch``.
"""

from __future__ import annotations

import dataclasses
import io
from pathlib import Path
from typing import Sequence

import mujoco
import numpy as np
import scipy.sparse as sp

from pammorph_mj.core import plugins
from pammorph_mj.core.errors import ParameterError
from pammorph_mj.models import pam_actuator
from pammorph_mj.models import skin_sample as ss
from pammorph_mj.physics import plate as skin_plate
from pammorph_mj.physics.skin import load_materials

SKIN_INSTANCE = "skin_forces"
@dataclasses.dataclass(frozen=True)
class QuasiStatic:
    """The plugin's quasi-static projection of its unknowns after every step (``native/src/skin_qs.c``).

    Attributes:
      tol_m: Newton stops when the largest update is below it (m, rad).
      max_iterations: more is a failure (diagnostic ``failed`` in the plugin state).
      tangent_pitch_step: relative pitch bucket of the cached tangent.
      chain_preload_n, chain_stiffness_n_m: the rib chain's tension F = preload + k n (p - p_ref)
        (the tendons'; the tangent's string stiffness F / p on the chain unknowns).
      chain_first, chain_count: the chain's unknowns (the interior ribs' z, consecutive in u).
    """

    tol_m: float
    max_iterations: int
    tangent_pitch_step: float
    chain_preload_n: float
    chain_stiffness_n_m: float
    chain_first: int
    chain_count: int

    def config(self) -> dict[str, str]:
        cfg = {"quasi_static_tol": repr(float(self.tol_m)), "quasi_static_max_iter": str(int(self.max_iterations)),
               "tangent_pitch_step": repr(float(self.tangent_pitch_step))}
        if self.chain_count:
            cfg["chain"] = (f"{float(self.chain_preload_n)!r} {float(self.chain_stiffness_n_m)!r} "
                            f"{int(self.chain_first)} {int(self.chain_count)}")
        return cfg


#: the diagnostics the quasi-static projection writes after the pressures in ``plugin_state``
QUASI_STATIC_DIAGNOSTICS = ("iterations", "update", "failed", "factorizations")


@dataclasses.dataclass(frozen=True)
class OperatorTerm:
    """One term ``(p / p_ref)^exponent [N / N_ref]^tension K`` of the skin stiffness."""

    exponent: float
    tension: bool
    matrix: sp.csr_matrix


@dataclasses.dataclass(frozen=True)
class TensionLaw:
    """FMC + adhesive spanwise tension N(eps) = n0 + k eps [N/m] (budget, affine in the strain)."""

    n0_n_per_m: float
    k_n_per_m: float

    def at(self, strain: float) -> float:
        return self.n0_n_per_m + self.k_n_per_m * strain


def tension_law(skin) -> TensionLaw:
    """Fits the FMC + adhesive tension of the budget and checks it is affine (1e-9 relative)."""
    strains = np.array([0.0, 0.5, 1.0])
    n = np.array([ss.fmc_tension_n_per_m(skin, e) for e in strains])
    k = n[2] - n[0]
    if abs(n[0] + 0.5 * k - n[1]) > 1e-9 * max(abs(n).max(), 1e-12):
        raise ParameterError(f"skin {skin.name}: the FMC tension of the budget is not affine in strain")
    return TensionLaw(float(n[0]), float(k))


def unknown_joint_names(lay: ss.SkinLayout, ops: ss.OutOfPlaneOperators, prefix: str = "") -> list[str]:
    """The joints of u in the operator's order: free FMC vertices' z, interior ribs' z, their slopes."""
    names = [f"{prefix}v_{v % lay.nx}_{v // lay.nx}_z" for v in ops.free_vertices]
    names += [f"{prefix}rib_{k}_z" for k in ops.interior_ribs] + [f"{prefix}rib_{k}_rx" for k in ops.interior_ribs]
    return names


def operator_terms(lay: ss.SkinLayout, stringer_ends: str = "clamped") -> list[OperatorTerm]:
    """The terms of ``out_of_plane_operators(lay).k_passive`` at the layout's pitch (p_ref = lay.pitch).

    Tension terms are per unit tension (N_ref = 1 N/m). Only ``stringer_ends="clamped"`` (the
    rib unknowns of the cell and the sample) is supported.
    """
    if stringer_ends != "clamped":
        raise ParameterError(f"stringer_ends={stringer_ends!r}: the plugin operator supports 'clamped' only")
    skin = lay.skin
    nx, ny, m = lay.nx, lay.ny, lay.m
    ops = ss.out_of_plane_operators(lay, stringer_ends)
    p_grid = ops.p_grid
    nf, nr = len(ops.free_vertices), len(ops.interior_ribs)
    n = nf + 2 * nr
    p_grid = p_grid[:, :n]
    mats = load_materials()
    d = skin.fmc.response("eq27").d
    bcs = dict(x_lo="free", x_hi="free", y_lo="clamped", y_hi="clamped")

    def grid_term(k_grid):
        return sp.csr_matrix(p_grid.T @ k_grid @ p_grid)

    def d_only(*entries):
        out = np.zeros((3, 3))
        for i, j in entries:
            out[i, j] = d[i, j]
        return out

    zero = np.zeros((3, 3))
    terms = [OperatorTerm(1.0, False, grid_term(skin_plate.plate_stiffness(nx, ny, lay.hx, lay.hy, d_only((0, 0)), bcs))),
             OperatorTerm(-1.0, False, grid_term(skin_plate.plate_stiffness(
                 nx, ny, lay.hx, lay.hy, d_only((0, 1), (1, 0), (2, 2)), bcs))),
             OperatorTerm(-3.0, False, grid_term(skin_plate.plate_stiffness(nx, ny, lay.hx, lay.hy, d_only((1, 1)), bcs)))]
    if skin.rod_diameter_m > 0:
        extra = np.zeros(ny)
        ei_rod = ss.rod_bending_stiffness(mats.solid("carbon_rod").modulus_pa, skin.rod_diameter_m)
        extra[lay.rib_rows[:-1] + (m + 1) // 2] = ei_rod / lay.hy
        terms.append(OperatorTerm(0.0, False, grid_term(
            skin_plate.plate_stiffness(nx, ny, lay.hx, lay.hy, zero, bcs, extra))))
    k_mem = skin_plate.membrane_stiffness_y(nx, ny, lay.hx, lay.hy, 1.0) - ss._rib_row_chain(lay, 1.0)
    terms.append(OperatorTerm(-1.0, True, grid_term(k_mem)))
    # stringers: Hermite beams on (W_k, theta_k) of all ribs, split by their power of L
    ei = skin.stringer_count * ss.rod_bending_stiffness(mats.solid("carbon_rod").modulus_pa, skin.stringer_diameter_m)
    nrib = lay.n_ribs
    interior = ops.interior_ribs
    keep = [2 * k for k in interior] + [2 * k + 1 for k in interior]
    ke = ss.hermite_beam_stiffness(ei, lay.pitch)
    is_w = np.array([True, False, True, False])
    for power, mask in ((-3.0, np.outer(is_w, is_w)), (-2.0, np.outer(is_w, ~is_w) | np.outer(~is_w, is_w)),
                        (-1.0, np.outer(~is_w, ~is_w))):
        kb = np.zeros((2 * nrib, 2 * nrib))
        for k in range(nrib - 1):
            idx = [2 * k, 2 * k + 1, 2 * k + 2, 2 * k + 3]
            kb[np.ix_(idx, idx)] += np.where(mask, ke, 0.0)
        full = sp.lil_matrix((n, n))
        full[nf:, nf:] = kb[np.ix_(keep, keep)]
        terms.append(OperatorTerm(power, False, sp.csr_matrix(full)))
    return terms


def evaluate_terms(terms: Sequence[OperatorTerm], pitch_ratio: float, tension_n_per_m: float) -> sp.csr_matrix:
    """K = sum_e ratio^x_e [N]^t_e K_e (the plugin's sum, for tests and static solves)."""
    out = None
    for t in terms:
        s = pitch_ratio ** t.exponent * (tension_n_per_m if t.tension else 1.0)
        out = s * t.matrix if out is None else out + s * t.matrix
    return sp.csr_matrix(out)


def stretch_constant(tension: TensionLaw, width_m: float, n_cells: int, pitch_rest_m: float) -> float:
    """c = k_n / (w n p_rest) [1/m^2]: the FMC tension added per unit membrane energy Q (N/m per J)."""
    return tension.k_n_per_m / (width_m * n_cells * pitch_rest_m)


def nonlinear_membrane(terms: Sequence[OperatorTerm], u, pitch_m: float, pitch_ref_m: float, pitch_rest_m: float,
                       tension: TensionLaw, stretch_c: float) -> tuple[np.ndarray, float, float]:
    """The plugin's ``pitch_reaction`` operator (numpy mirror): force, energy and dE/dp at fixed u.

    E = sum_untensioned s_e u^T K_e u / 2 + N(p) Q + c Q^2 / 2 with Q = sum_tensioned g_e u^T K_e u / 2
    = w x (the FMC's arc length excess over the projected span): N(p) + c Q is the FMC tension
    of its length along the sagged surface (the tendons carry the projected part). The pitch
    bodies carry -dE/dp / n_cells: N'(p) Q (the FMC stretched by its sag, pulling the cap in)
    plus the hy^x scalings (fixed deflections over a longer pitch: lower slopes and curvatures).

    Returns:
      (-dE/du [n], E [J], dE/dp [N]).
    """
    u = np.asarray(u, dtype=float)
    ratio = pitch_m / pitch_ref_m
    n = tension.n0_n_per_m + tension.k_n_per_m * (pitch_m / pitch_rest_m - 1.0)
    dn = tension.k_n_per_m / pitch_rest_m
    f, ft = np.zeros_like(u), np.zeros_like(u)
    e_lin = de = q = dq = 0.0
    for t in terms:
        g = ratio ** t.exponent
        ku = t.matrix @ u
        uku = float(u @ ku)
        if t.tension:
            ft += g * ku
            q += 0.5 * g * uku
            dq += 0.5 * g * t.exponent / pitch_m * uku
        else:
            f += g * ku
            e_lin += 0.5 * g * uku
            de += 0.5 * g * t.exponent / pitch_m * uku
    neff = n + stretch_c * q
    return -(f + neff * ft), e_lin + n * q + 0.5 * stretch_c * q * q, de + dn * q + neff * dq


def operator_text(terms: Sequence[OperatorTerm]) -> str:
    """The terms as the plugin's CSV ``term,row,col,value`` (``repr`` precision)."""
    buf = io.StringIO()
    buf.write("term,row,col,value\n")
    for e, t in enumerate(terms):
        coo = t.matrix.tocoo()
        for i, j, v in zip(coo.row, coo.col, coo.data):
            if v != 0.0:
                buf.write(f"{e},{int(i)},{int(j)},{float(v)!r}\n")
    return buf.getvalue()


def add_skin_forces(spec: mujoco.MjSpec, *, terms: Sequence[OperatorTerm] | None = None,
                    joints: Sequence[str] = (), pitch_ref_m: float = 1.0, pitch_rest_m: float | None = None,
                    n_cells: int = 1, pitch_bodies: tuple[str, str] | None = None,
                    tension: TensionLaw | None = None, flex: str | None = None, ntriangle: int = 0,
                    pressure_pa: float = 0.0, pitch_reaction: bool = False, fmc_width_m: float = 0.0,
                    name: str = SKIN_INSTANCE, quasi_static: QuasiStatic | None = None):
    """Adds one ``pammorph.skin`` instance to ``spec`` (and activates the plugin).

    Args:
      terms, joints: the stiffness terms (:func:`operator_terms`) on the named joints (u order).
      pitch_ref_m: the pitch the terms were built at; pitch_rest_m: the rest pitch (strain 0).
      pitch_bodies: (first, last) rib bodies whose spanwise distance / n_cells is the pitch;
        None: the pitch stays ``pitch_ref_m``.
      tension: the FMC tension law of the tension terms.
      flex, ntriangle: the flex carrying the follower pressure and its element count.
      pressure_pa: the pressure at reset (every triangle).
      pitch_reaction: geometrically nonlinear membrane (the FMC tension of its arc length,
        ``fmc_width_m`` its width) and the pitch bodies carrying the in-plane reaction -dE/dp /
        n_cells (:func:`nonlinear_membrane`; needs ``pitch_bodies``).
      quasi_static: the unknowns projected to their static equilibrium after every step.
    """
    pam_actuator._activate(spec, plugins.SKIN_PLUGIN)
    cfg = {"pressure": repr(float(pressure_pa)), "ntriangle": str(int(ntriangle))}
    if terms:
        law = tension or TensionLaw(0.0, 0.0)
        cfg.update({
            "operator": pam_actuator.add_table(spec, f"{name}.operator", operator_text(terms)),
            "joints": pam_actuator.add_table(spec, f"{name}.joints", "".join(f"{n}\n" for n in joints)),
            "exponents": " ".join(repr(float(t.exponent)) for t in terms),
            "tension_terms": " ".join("1" if t.tension else "0" for t in terms),
            "pitch_ref": repr(float(pitch_ref_m)), "pitch_rest": repr(float(pitch_rest_m or pitch_ref_m)),
            "n_cells": str(int(n_cells)), "tension_n0": repr(law.n0_n_per_m), "tension_k": repr(law.k_n_per_m),
            "tension_ref": "1.0"})
        if pitch_bodies is not None:
            cfg["pitch_body_first"], cfg["pitch_body_last"] = pitch_bodies
        if pitch_reaction:
            if pitch_bodies is None:
                raise ParameterError("pitch_reaction needs pitch_bodies")
            if not fmc_width_m > 0:
                raise ParameterError("pitch_reaction needs fmc_width_m > 0")
            cfg["pitch_reaction"] = "1"
            cfg["fmc_width"] = repr(float(fmc_width_m))
        if quasi_static is not None:
            cfg.update(quasi_static.config())
    if flex is not None:
        cfg["flex"] = flex
    instance = spec.add_plugin(name=name, plugin_name=plugins.SKIN_PLUGIN, active=True)
    instance.config = cfg
    return instance


class SkinForces:
    """Runtime access to a ``pammorph.skin`` instance: the pressure input by name."""

    def __init__(self, model: mujoco.MjModel, name: str = SKIN_INSTANCE):
        self.instance = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_PLUGIN, name)
        if self.instance < 0:
            raise ParameterError(f"no pammorph.skin instance named {name!r}")
        self.state_adr = int(model.plugin_stateadr[self.instance])
        cfg = plugins.contract(plugins.SKIN_PLUGIN).raw_config(model, self.instance)
        self.ntriangle = int(cfg.get("ntriangle") or 0)
        #: the quasi-static projection's diagnostics (QUASI_STATIC_DIAGNOSTICS) follow the pressures
        self.quasi_static = float(cfg.get("quasi_static_tol") or 0.0) > 0.0
        self.flex = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_FLEX, cfg["flex"]) if cfg.get("flex") else -1
        self.triangles = (np.array(model.flex_elem[model.flex_elemdataadr[self.flex]:][:3 * self.ntriangle])
                          .reshape(-1, 3) if self.flex >= 0 else np.zeros((0, 3), int))

    @property
    def slice(self) -> slice:
        return slice(self.state_adr, self.state_adr + self.ntriangle)

    def set_pressure(self, data, pressure_pa) -> None:
        """Uniform (scalar), per-triangle ``[nt]`` or per-vertex ``[nv]`` (mean of each triangle's
        three vertices) pressure, Pa; ``data`` is an MjData or a batch state view ``[..., nstate]``."""
        p = np.asarray(pressure_pa, dtype=float)
        if p.ndim and p.shape[-1] != self.ntriangle:
            nv = int(self.triangles.max()) + 1 if self.ntriangle else 0
            if p.shape[-1] != nv:
                raise ParameterError(f"pressure_pa has {p.shape[-1]} values: expected 1, {self.ntriangle} "
                                     f"(triangles) or {nv} (vertices)")
            p = p[..., self.triangles].mean(axis=-1)
        data.plugin_state[..., self.slice] = p

    def pressure(self, data) -> np.ndarray:
        return np.array(data.plugin_state[..., self.slice])

    def diagnostics(self, data) -> dict[str, np.ndarray]:
        """The last projection's iterations, update (m) and failed flag (quasi-static only)."""
        if not self.quasi_static:
            return {}
        lo = self.state_adr + self.ntriangle
        return {k: np.array(data.plugin_state[..., lo + i]) for i, k in enumerate(QUASI_STATIC_DIAGNOSTICS)}

    def project(self, model, data) -> str | None:
        """The quasi-static unknowns of every ``pammorph.skin`` instance to equilibrium now (a state
        at rest: velocities kept; then ``mj_forward``), natively; a message if it did not converge."""
        failed = _project_native(model, data)
        if not failed:
            return None
        d = self.diagnostics(data)
        return (f"the skin's quasi-static solve did not converge: update {float(d['update']):.3g} m after "
                f"{int(d['iterations'])} iterations")


def _project_native(model, data) -> int:
    import ctypes
    lib = ctypes.CDLL(str(plugins.register()))
    fn = lib.pm_skin_project
    fn.restype = ctypes.c_int
    fn.argtypes = (ctypes.c_void_p, ctypes.c_void_p)
    return int(fn(model._address, data._address))


def rib_top_static_deflection(lay: ss.SkinLayout, pressure_pa: float, rib_top_m: float | None = None):
    """Linear static solution with the FMC bonded over the rib tops (free span p - b between them).

    The FMC's terms (plate, Skin #2 rods, membrane relative to the rib chain) are evaluated at
    the free span p - b instead of the pitch p (hy -> (p - b) / (m + 1), each term by its power
    x_e); the stringers and the rib chain keep the pitch. ``b`` defaults to the honeycomb's rib
    thickness (``skins.toml``: the bonded width, the FMC does not stretch there). The load is
    unchanged (the rib tops' share still reaches the ribs through the rib-row vertices). The
    D22 term's small part on the rib chain's kinks is scaled with it (an approximation).

    Returns:
      (w_grid [nx ny] downward [m], rib W [n_ribs] downward [m]), as
      :func:`pammorph_mj.models.skin_sample.static_deflection`.
    """
    import scipy.sparse.linalg as spl

    b = lay.skin.honeycomb.rib_thickness_m if rib_top_m is None else float(rib_top_m)
    if not 0.0 <= b < lay.pitch:
        raise ParameterError(f"rib_top_m={b} must lie in [0, pitch={lay.pitch})")
    ops = ss.out_of_plane_operators(lay)
    terms = operator_terms(lay)
    n_fmc = len(terms) - 3                 # the last three are the stringers' Hermite terms
    ratio = (lay.pitch - b) / lay.pitch
    tension = ss.fmc_tension_n_per_m(lay.skin, lay.strain)
    k = None
    for e, t in enumerate(terms):
        s = (ratio ** t.exponent if e < n_fmc else 1.0) * (tension if t.tension else 1.0)
        k = s * t.matrix if k is None else k + s * t.matrix
    pos = lay.vertex_positions()
    f = skin_plate.pressure_vertex_forces(pos, skin_plate.grid_triangles(lay.nx, lay.ny), pressure_pa)[:, 2]
    u = spl.spsolve((k + ops.k_chain).tocsc(), ops.p_grid.T @ f)
    w = -(ops.p_grid @ u)
    ribs = np.zeros(lay.n_ribs)
    nf = len(ops.free_vertices)
    ribs[ops.interior_ribs] = -u[nf:nf + len(ops.interior_ribs)]
    return w, ribs
