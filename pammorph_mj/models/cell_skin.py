"""The cell's finite-difference skin (``skin="fd"``): the skin sample's model on the cell's ribs, driven by the x-frame (thesis §3.4.3).

Added to the cell's ``MjSpec`` (after the x-frame is attached) by :func:`add_full_skin`; the
same pieces as :mod:`pammorph_mj.models.skin_sample` (one model, reused, not a copy):

* ribs ``rib_0`` .. ``rib_n`` (n = 11 cells of ``skins.toml [skin.cell_skin]``): ``rib_0`` a
  static body on the root fixture at the root bond edge, ``rib_n`` a body on the x-frame cap
  (``xf_cap``) at the cap bond edge, the interior ribs free: a spanwise slide ``rib_k_y``, an
  out-of-plane slide ``rib_k_z`` and the stringer slope ``rib_k_rx`` (hinge about the chord).
* in-plane law: one spatial tendon ``skin_cell_k`` per cell between rib sites, a linear spring
  giving the cell law of :func:`pammorph_mj.models.cell.skin_law` (FMC + adhesive +
  pre-compressed honeycomb, the budget) for n cells in series (stiffness n k, damping n c). The
  tendons are spatial: a deflected rib chain lengthens them, so the sag of the loaded skin
  shortens the projected span and loads the PAMs through the model.
* FMC: the 2-D flex ``fmc`` (34.3 cm chord x the active region), rib rows bonded to the ribs,
  rows between ribs on row bodies ``row_j`` that slide spanwise and stay at their fraction of
  the cell (a tendon equality ``row_j_track``: y_row = (1 - s) y_k + s y_k+1), each vertex a
  body ``v_i_j`` with an out-of-plane slide.
* out-of-plane forces: the ``pammorph.skin`` plugin with the sample's operator
  (:func:`pammorph_mj.models.skin_operator.operator_terms`) scaled by the current rib pitch,
  and the follower pressure (the plugin's per-triangle input).

Stiff modes (``cell.toml [skin_full] stiff_modes``): the plugin's forces are explicit, so the
skin's out-of-plane dofs are made stable at the physics step (the diagonal implicit on the FMC
vertices, armature on the ribs where their Gershgorin frequency exceeds ``courant x 2 /
timestep``; :class:`FullSkinInfo`), and with ``"quasi_static"`` (the default) the plugin sets
them to their static equilibrium after every physics step (its ``advance``: Newton on MuJoCo's
own residual, ``native/src/skin_qs.c``; :class:`pammorph_mj.models.skin_operator.QuasiStatic`):
the real skin's lowest out-of-plane mode (135 Hz) is far above the 1 Hz driving, and the
mass-scaled ribs alone lag it (mjcf/cell/README.md). No Python runs per step, so the cell runs
in ``mujoco.rollout`` and ``mujoco.batch`` as in the serial loop. The tendon springs and the
row equalities are implicit under the cell's ``discrete`` integrator.
"""

from __future__ import annotations

import dataclasses
import math

import mujoco
import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spl

from pammorph_mj.core.errors import ParameterError
from pammorph_mj.models import skin_operator as so
from pammorph_mj.models import skin_sample as ss
from pammorph_mj.physics import plate as skin_plate
from pammorph_mj.physics.skin import budget, load_skin

FLEX = "fmc"


@dataclasses.dataclass(frozen=True)
class FullSkinInfo:
    """What :func:`add_full_skin` built and the mass-scaling figures.

    Attributes:
      layout: the skin at strain 0 (vertex grid, pitch, ribs).
      joints: the plugin's unknowns (u order).
      omega_cap_rad_s: courant x 2 / timestep, the cap of every skin dof's Gershgorin frequency.
      omega_lowest_rad_s, omega_lowest_physical_rad_s: lowest out-of-plane skin mode at strain 0
        with and without the armature (rib chain tension included).
      added_armature_kg: total armature added over the skin's out-of-plane dofs.
      physical_mass_kg: their physical mass (diagonal of M).
      implicit_stiffness: D, the joint stiffness (N/m or N m/rad) MuJoCo applies implicitly.
    """

    layout: ss.SkinLayout
    joints: tuple
    omega_cap_rad_s: float
    omega_lowest_rad_s: float
    omega_lowest_physical_rad_s: float
    added_armature_kg: float
    physical_mass_kg: float
    implicit_stiffness: tuple = ()

    def quasi_static_error_bound(self, freq_hz: float) -> float:
        """(f / f_lowest)^2: the relative dynamic amplification of the slowest skin mode driven at f."""
        return (2.0 * math.pi * freq_hz / self.omega_lowest_rad_s) ** 2


def cell_skin(params):
    """The cell skin (``skins.toml``) with the full model's stringers (``cell.toml [skin_full]``)."""
    fs = params.skin_full
    skin = load_skin(params.skin.name)
    return dataclasses.replace(skin, stringer_diameter_m=fs.stringer_diameter_mm * 1e-3, stringer_count=fs.stringer_count)


def cell_layout(params, strain: float = 0.0) -> ss.SkinLayout:
    fs = params.skin_full
    return ss.layout(cell_skin(params), strain, ss.MeshParams(fs.chord_vertices, fs.rows_between_ribs),
                     calibrated_stringers=False)


def _chain_stiffness(lay: ss.SkinLayout, ops: ss.OutOfPlaneOperators, tension_n: float) -> sp.csr_matrix:
    """String stiffness of the rib chain under the tendons' total tension ``tension_n`` [N]."""
    n = ops.n
    nf = len(ops.free_vertices)
    nrib = lay.n_ribs
    kc = np.zeros((nrib, nrib))
    for k in range(nrib - 1):
        kc[np.ix_([k, k + 1], [k, k + 1])] += tension_n / lay.pitch * np.array([[1, -1], [-1, 1]])
    out = sp.lil_matrix((n, n))
    ir = ops.interior_ribs
    out[nf:nf + len(ir), nf:nf + len(ir)] = kc[np.ix_(ir, ir)]
    return sp.csr_matrix(out)


def add_full_skin(spec: mujoco.MjSpec, params, law, *, root_y_m: float, cap_body: str, cap_joint: str,
                  timestep_s: float, pressure_pa: float = 0.0) -> FullSkinInfo:
    """Adds the fd skin to the cell spec (x-frame attached, skin tendon not added).

    Args:
      law: the cell's in-plane law (:func:`pammorph_mj.models.cell.skin_law`).
      root_y_m: spanwise position of the root bond edge (world).
      cap_body, cap_joint: the x-frame's cap body (the tip rib is its child, at the cap's bond
        edge = its origin) and its spanwise slide.
      timestep_s: the physics step (mass scaling: the cap of the skin's frequencies).
      pressure_pa: the pressure at reset (uniform over the flex).
    """
    lay = cell_layout(params, 0.0)
    if abs(lay.skin.active_length_m - law.active_length_m) > 1e-12:
        raise ParameterError("the cell skin's active length differs from the cell law's")
    _add_ribs(spec, params, lay, root_y_m, cap_body)
    _add_cell_tendons(spec, params, lay, law)
    ntri = _add_fmc(spec, params, lay, root_y_m, cap_joint)
    ops = ss.out_of_plane_operators(lay)
    joints = so.unknown_joint_names(lay, ops)
    terms = so.operator_terms(lay)
    tension = so.tension_law(lay.skin)
    k_plugin, k_all = _stiffness_over_strain(params, lay, law, ops, terms, tension)
    diag = _implicit_diagonal(params, k_plugin, len(ops.free_vertices), len(joints))
    if diag.any():
        terms = list(terms) + [so.OperatorTerm(0.0, False, sp.csr_matrix(-sp.diags(diag)))]
    n = lay.n_ribs - 1
    so.add_skin_forces(spec, terms=terms, joints=joints, pitch_ref_m=lay.pitch, pitch_rest_m=lay.skin.rest_pitch_m,
                       n_cells=n, pitch_bodies=("rib_0", f"rib_{n}"), tension=tension, flex=FLEX,
                       ntriangle=ntri, pressure_pa=pressure_pa, pitch_reaction=params.skin_full.pitch_reaction,
                       fmc_width_m=lay.skin.width_m,
                       quasi_static=_quasi_static(params, law, ops))
    return _scale_masses(spec, params, lay, ops, joints, k_all, diag, timestep_s)


def _quasi_static(params, law, ops) -> so.QuasiStatic | None:
    """The plugin's projection after every step (``stiff_modes = "quasi_static"``): Newton to
    ``quasi_static_tol_m``, the tangent's rib chain under the in-plane law's tension."""
    fs = params.skin_full
    if fs.stiff_modes != "quasi_static":
        return None
    return so.QuasiStatic(float(fs.quasi_static_tol_m), int(fs.quasi_static_max_iterations),
                          float(fs.tangent_pitch_step), float(law.preload_n), float(law.stiffness_n_m),
                          len(ops.free_vertices), len(ops.interior_ribs))


def _add_ribs(spec, params, lay, root_y_m: float, cap_body: str) -> None:
    """rib_0 on the fixture, rib_n on the cap, the interior ribs with spanwise, out-of-plane and
    slope joints; a site on each rib's top (the tendons' and the stringers' line)."""
    skin, hc = lay.skin, lay.skin.honeycomb
    rib_mass = ss._rib_mass(skin, ss.load_model_data().mass, lay.hy)
    depth = hc.depth_m + hc.rib_raise_m
    n = lay.n_ribs - 1
    for k in range(n + 1):
        if k == n:
            b = spec.body(cap_body).add_body(name=f"rib_{k}", pos=[0.0, 0.0, params.skin_full.z_m])
        else:
            b = spec.worldbody.add_body(name=f"rib_{k}", pos=[0.0, root_y_m + k * lay.pitch, params.skin_full.z_m])
        if 0 < k < n:
            b.add_joint(name=f"rib_{k}_y", type=mujoco.mjtJoint.mjJNT_SLIDE, axis=[0, 1, 0])
            b.add_joint(name=f"rib_{k}_z", type=mujoco.mjtJoint.mjJNT_SLIDE, axis=[0, 0, 1])
            b.add_joint(name=f"rib_{k}_rx", type=mujoco.mjtJoint.mjJNT_HINGE, axis=[1, 0, 0])
        b.add_geom(name=f"rib_{k}_geom", type=mujoco.mjtGeom.mjGEOM_BOX,
                   size=[skin.width_m / 2, hc.rib_thickness_m / 2, depth / 2], pos=[0, 0, -depth / 2],
                   rgba=ss.RIB_RGBA, contype=0, conaffinity=0, mass=rib_mass, group=2)
        b.add_site(name=f"rib_{k}_site", pos=[0, 0, 0], group=3)


def _add_cell_tendons(spec, params, lay, law) -> None:
    """The in-plane law: n cells in series reproduce F(x) = preload + k x of the whole active
    region (stiffness n k, damping n c, rest length from the preload), one spatial tendon a cell."""
    n = lay.n_ribs - 1
    k_t = n * law.stiffness_n_m
    l0 = lay.pitch - law.preload_n / k_t
    c_t = n * params.skin.damping_ns_m
    for k in range(n):
        t = spec.add_tendon(name=f"skin_cell_{k}", stiffness=[k_t, 0.0, 0.0], springlength=[l0, l0],
                            damping=[c_t, 0.0, 0.0], rgba=[0.2, 0.8, 0.3, 1], width=0.001)
        t.wrap_site(f"rib_{k}_site")
        t.wrap_site(f"rib_{k + 1}_site")


def _add_fmc(spec, params, lay, root_y_m: float, cap_joint: str) -> int:
    """The FMC flex: rib rows bonded to the ribs, the rows between on row bodies kept at their
    fraction of the cell (tendon equalities), each vertex an out-of-plane slide. Returns the
    number of triangles."""
    nx, ny, m, n = lay.nx, lay.ny, lay.m, lay.n_ribs - 1
    v_mass = ss.fmc_areal_mass(lay.skin, ss.load_model_data().mass) * lay.hx * lay.hy
    xs = lay.xs
    vertbody, vert = [], []
    for j in range(ny):
        k, r = divmod(j, m + 1)
        if r == 0:
            for i in range(nx):
                vertbody.append(f"rib_{k}")
                vert += [xs[i], 0.0, 0.0]
            continue
        row = spec.worldbody.add_body(name=f"row_{j}", pos=[0.0, root_y_m + j * lay.hy, params.skin_full.z_m])
        row.add_joint(name=f"row_{j}_y", type=mujoco.mjtJoint.mjJNT_SLIDE, axis=[0, 1, 0])
        # MuJoCo needs mass on every moving body; the row's inertia is its vertices' (children):
        # a nominal 1e-3 of it here
        row.add_geom(name=f"row_{j}_geom", type=mujoco.mjtGeom.mjGEOM_SPHERE, size=[1e-4], mass=1e-3 * nx * v_mass,
                     contype=0, conaffinity=0, group=3)
        for i in range(nx):
            vb = row.add_body(name=f"v_{i}_{j}", pos=[xs[i], 0.0, 0.0])
            vb.add_joint(name=f"v_{i}_{j}_z", type=mujoco.mjtJoint.mjJNT_SLIDE, axis=[0, 0, 1])
            vb.add_geom(name=f"v_{i}_{j}_geom", type=mujoco.mjtGeom.mjGEOM_SPHERE, size=[1e-4], mass=v_mass,
                        contype=0, conaffinity=0, group=3)
            vertbody.append(f"v_{i}_{j}")
            vert += [0.0, 0.0, 0.0]
        # the row stays at its fraction s of the cell: y_row - (1 - s) y_k - s y_k+1 = 0
        s = r / (m + 1)
        track = spec.add_tendon(name=f"row_{j}_track")
        track.wrap_joint(f"row_{j}_y", 1.0)
        if k > 0:
            track.wrap_joint(f"rib_{k}_y", -(1.0 - s))
        track.wrap_joint(f"rib_{k + 1}_y" if k + 1 < n else cap_joint, -s)
        spec.add_equality(name=f"row_{j}_track", type=mujoco.mjtEq.mjEQ_TENDON, name1=f"row_{j}_track")
    flex = spec.add_flex()
    flex.name = FLEX
    flex.dim = 2
    flex.vertbody = vertbody
    flex.vert = vert
    tris = skin_plate.grid_triangles(nx, ny)
    flex.elem = tris.ravel().tolist()
    flex.young = 0.0       # no MuJoCo elasticity: in-plane by the tendons, out of plane by the plugin
    flex.contype = 0
    flex.conaffinity = 0
    flex.radius = 1e-4
    flex.rgba = ss.FMC_RGBA
    # MuJoCo warns about a flex with no passive forces of its own (ours come from the plugin);
    # the sample's negligible edge damping is refused by the discrete integrator, a negligible
    # elasticity damping is not. The compiled model's is zeroed (:func:`compiled`): with it mj_flex
    # skips the edge Jacobians (~65 us a step)
    flex.damping = 1e-12
    return len(tris)


def compiled(model: mujoco.MjModel) -> mujoco.MjModel:
    """The compiled cell with the FMC flex's token damping (set only to keep the compiler quiet)
    zeroed: MuJoCo then computes no edge Jacobians for it. Returns ``model``."""
    f = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_FLEX, FLEX)
    if f >= 0:
        model.flex_damping[f] = 0.0
    return model


def _stiffness_over_strain(params, lay, law, ops, terms, tension):
    """The skin's stiffness at strains 0 and 1: the plugin operator, and with the rib chain's
    string stiffness of the tendons' tension (which MuJoCo applies explicitly too)."""
    k_plugin, k_all = [], []
    for strain in (0.0, 1.0):
        lay_e = cell_layout(params, strain)
        k_e = so.evaluate_terms(terms, lay_e.pitch / lay.pitch, tension.at(strain))
        f_chain = float(law.force_n(strain * law.active_length_m))
        k_plugin.append(k_e)
        k_all.append((k_e + _chain_stiffness(lay_e, ops, f_chain)).tocsc())
    return k_plugin, k_all


def _implicit_diagonal(params, k_plugin, n_free: int, n_joints: int) -> np.ndarray:
    """D = max over strains of diag K on the FMC vertices (joint stiffness, implicit under
    MuJoCo's discrete integrator; the plugin applies K(p) - D), zero elsewhere."""
    if params.skin_full.stiff_modes not in ("implicit_diagonal", "quasi_static"):
        return np.zeros(n_joints)     # "mass_scaling": everything explicit, armature only
    # on the FMC vertices only: the implicit/explicit split damps a dof by h D, which the light
    # FMC vertices (local modes, ~1e4 rad/s) take as fast quasi-static relaxation but which made
    # the rib chain's slow sag mode creep (tau ~ 1 s): the ribs stay explicit
    diag = np.max([k.diagonal() for k in k_plugin], axis=0)
    diag[n_free:] = 0.0
    return diag


def _scale_masses(spec, params, lay, ops, joints, k_all, diag, timestep_s: float) -> FullSkinInfo:
    """Armature, damping and joint stiffness of the skin's out-of-plane dofs.

    M (v+ - v) / h = -D u+ - (K - D) u is stable for K <= 4 M / h^2 + 2 D; mass scaling adds
    armature where the Gershgorin bound g of K needs it, with margin courant^2:
    m + a >= h^2 (g - 2 D) / (4 courant^2).
    """
    fs = params.skin_full
    mass = ss.out_of_plane_joint_masses(lay, ops)   # the bodies add_full_skin built: no compile
    gersh = np.max([abs(k).sum(axis=1).A1 for k in k_all], axis=0)
    h = timestep_s
    arm = np.maximum(0.0, h * h * (gersh - 2.0 * diag) / (4.0 * fs.courant ** 2) - mass)
    if diag.any():
        # Gershgorin is loose for the FD stencils (biharmonic: g = 16/6 of the diagonal, the
        # exact bound 2 D): try the FMC vertices without armature, keep it if eigsh agrees
        trial = arm.copy()
        trial[:len(ops.free_vertices)] = 0.0
        if all(h * h * _lambda_max(k - 2.0 * sp.diags(diag), mass + trial) / 4.0 <= fs.courant ** 2 for k in k_all):
            arm = trial
    k0 = k_all[0]
    omega_phys = ss._lowest_omega(k0, sp.diags(mass))
    omega_low = ss._lowest_omega(k0, sp.diags(mass + arm))
    damping = 2.0 * fs.damping_ratio_lowest_mode * omega_low * (mass + arm)
    for name, a, c, kd in zip(joints, arm, damping, diag):
        j = spec.joint(name)
        j.armature = float(a)
        j.damping = [float(c), 0.0, 0.0]
        j.stiffness = [float(kd), 0.0, 0.0]
    return FullSkinInfo(lay, tuple(joints), fs.courant * 2.0 / h, omega_low, omega_phys, float(arm.sum()),
                        float(mass.sum()), tuple(diag))


def _lambda_max(k, mass_diag) -> float:
    return float(spl.eigsh(sp.csc_matrix(k), k=1, M=sp.diags(mass_diag).tocsc(), which="LA",
                           return_eigenvectors=False, tol=1e-6, v0=np.ones(k.shape[0]))[0])


def stability_ratio(model: mujoco.MjModel, info: FullSkinInfo, params, strain: float) -> float:
    """h^2 lambda_max(K - 2 D, M) / 4 at ``strain`` (stable below 1; built for <= courant^2)."""
    ops = ss.out_of_plane_operators(info.layout)
    terms = so.operator_terms(info.layout)
    lay_e = cell_layout(params, strain)
    tension = so.tension_law(info.layout.skin)
    law_f = None
    k = so.evaluate_terms(terms, lay_e.pitch / info.layout.pitch, tension.at(strain))
    law = budget.linear_law(load_skin(params.skin.name), params.skin.transverse)
    law_f = float(law.force_n(strain * info.layout.skin.active_length_m))
    k = (k + _chain_stiffness(lay_e, ops, law_f) - 2.0 * sp.diags(np.array(info.implicit_stiffness))).tocsc()
    mfull = sp.csc_matrix(ss._joint_mass_matrix(model, info.joints))
    lam = spl.eigsh(k, k=1, M=mfull, which="LA", return_eigenvectors=False, tol=1e-6, v0=np.ones(k.shape[0]))
    h = float(model.opt.timestep)
    return h * h * float(lam[0]) / 4.0
