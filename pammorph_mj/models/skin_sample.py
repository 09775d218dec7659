"""The morphing skin sample in MuJoCo: FMC flex on rib bodies, stringers, tendons (thesis §3.4).

Built through :class:`mujoco.MjSpec` from the design data in ``skin/`` (``skins.toml`` for the
geometry, ``laminates.toml`` for the FMC, ``honeycomb.toml`` for the ribs, ``mujoco.toml`` for
the mesh and the fixture). Axes: x chordwise (along the ribs and the 0 deg fibres), y spanwise
(the stretch direction), z out of plane, up; pressure acts downwards on the top (FMC) surface.

What carries what:
  * ribs: rigid bodies ``rib_k`` at the rib pitch of the set strain. Out-of-plane model: a z slide
    and a hinge about x (the stringer slope) for every rib but the two grips, which the fixture
    holds (§3.4.2, Fig. 75). In-plane model: a y slide, the last rib driven by a grip servo.
  * in-plane law: one spatial tendon per cell between rib sites, a linear spring whose stiffness
    and spring length reproduce the budget's affine law exactly (FMC + adhesive + pre-compressed
    honeycomb, :mod:`pammorph_mj.physics.skin.budget`). The FMC flex has no MuJoCo elasticity at all
    (its StVK stretching would give 3x the force at 100 %), so the tendons are the whole law.
    Out of plane the tendons' tension gives the rib chain its geometric (string) stiffness.
  * FMC: a 2-D flex (``fmc``) whose rib rows are vertices of the rib bodies (bonded) and whose
    rows between ribs are vertex bodies ``v_i_j`` with a z slide. Its bending is the orthotropic
    plate operator of :mod:`pammorph_mj.physics.plate` with the CLPT D matrix (Eq. 22); its spanwise
    tension (FMC + adhesive share of the budget) stiffens the relative deflection between ribs.
  * stringers: spanwise carbon rods through all ribs, sliding (no axial coupling), as Hermite
    beam elements on the ribs' (z, slope) between neighbouring ribs; clamped or pinned at the grips.
  * Skin #2's rods: a chordwise rod on the FMC row nearest the middle of each cell, as added
    chordwise bending stiffness EI / hy on that row.
  * honeycomb: its in-plane force is in the tendons; its bending about the chord is neglected
    (§3.3.3: the zero-Poisson cells have next to none, which is why the stringers exist).

The plate, membrane and stringer forces and the follower pressure are applied between
``mj_step1`` and ``mj_step2`` (:meth:`SkinSim.step`), from the current vertex positions.
"""

from __future__ import annotations

import dataclasses
import math

import mujoco
import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spl

from pammorph_mj.core import overrides, resources
from pammorph_mj.core.errors import ParameterError
from pammorph_mj.physics.skin import budget, load_materials
from pammorph_mj.physics.skin.materials import Skin
from pammorph_mj.physics import plate as skin_plate
from pammorph_mj.core.validation import build, check_choice, check_range, load_toml

MM = 1e-3
KPA = 1e3


# --- data --------------------------------------------------------------------------------------

@dataclasses.dataclass(frozen=True)
class MeshParams:
    chord_vertices: int = 9
    rows_between_ribs: int = 3

    def __post_init__(self):
        check_range("chord_vertices", self.chord_vertices, 3, 201)
        if self.chord_vertices % 2 == 0:
            raise ParameterError(f"chord_vertices={self.chord_vertices} must be odd (a column on the chord centre)")
        check_range("rows_between_ribs", self.rows_between_ribs, 1, 41)


@dataclasses.dataclass(frozen=True)
class FixtureParams:
    stringer_ends: str = "clamped"

    def __post_init__(self):
        check_choice("stringer_ends", self.stringer_ends, {"clamped", "pinned"})


@dataclasses.dataclass(frozen=True)
class StringerParams:
    """The model's spanwise stringers (replace the skins.toml values, which are uncalibrated)."""

    diameter_mm: float
    count: int

    def __post_init__(self):
        check_range("diameter_mm", self.diameter_mm, 0.0, 20.0, lo_open=True)
        check_range("count", self.count, 1, 1000)


@dataclasses.dataclass(frozen=True)
class MassParams:
    fmc_matrix_density_kg_m3: float
    veroblue_density_kg_m3: float
    stringer_density_kg_m3: float


@dataclasses.dataclass(frozen=True)
class DynamicParams:
    courant: float
    damping_ratio_lowest_mode: float
    ramp_periods: float
    settle_periods: float
    relaxation_frequency_ratio: float = 0.0

    def __post_init__(self):
        check_range("courant", self.courant, 0.0, 1.0, lo_open=True)


@dataclasses.dataclass(frozen=True)
class InPlaneParams:
    strain_max: float
    hold_periods: float
    damping_ratio_lowest_mode: float
    actuator_kp_over_chain: float


@dataclasses.dataclass(frozen=True)
class PlateValidationParams:
    side_mm: float
    thickness_mm: float
    modulus_kpa: float
    poisson: float
    pressure_pa: float
    vertices: int
    refine: tuple

    def __post_init__(self):
        check_range("vertices", self.vertices, 5, 201)


@dataclasses.dataclass(frozen=True)
class ModelData:
    mesh: MeshParams
    fixture: FixtureParams
    stringers: StringerParams
    mass: MassParams
    dynamic: DynamicParams
    in_plane: InPlaneParams
    plate_validation: PlateValidationParams


@overrides.cached
def load_model_data() -> ModelData:
    """``skin/mujoco.toml``, validated."""
    path = resources.data_path("skin", "mujoco.toml")
    raw = load_toml(path)
    pv = dict(raw["plate_validation"])
    pv["refine"] = tuple(pv.get("refine", ()))
    return ModelData(
        mesh=build(MeshParams, raw["mesh"], "mujoco.toml [mesh]"),
        fixture=build(FixtureParams, raw["fixture"], "mujoco.toml [fixture]"),
        stringers=build(StringerParams, raw["stringers"], "mujoco.toml [stringers]"),
        mass=build(MassParams, raw["mass"], "mujoco.toml [mass]"),
        dynamic=build(DynamicParams, raw["dynamic"], "mujoco.toml [dynamic]"),
        in_plane=build(InPlaneParams, raw["in_plane"], "mujoco.toml [in_plane]"),
        plate_validation=build(PlateValidationParams, pv, "mujoco.toml [plate_validation]"),
    )


# --- closed forms used by the model -------------------------------------------------------------

def rod_bending_stiffness(modulus_pa, diameter_m):
    """EI of a solid round rod, E pi d^4 / 64 [N m^2]."""
    return modulus_pa * math.pi * np.asarray(diameter_m, dtype=float) ** 4 / 64.0


def hermite_beam_stiffness(ei, length_m):
    """Euler-Bernoulli beam element ``[4, 4]`` on (w1, theta1, w2, theta2), theta = dw/dy."""
    L = length_m
    return ei / L ** 3 * np.array([[12, 6 * L, -12, 6 * L], [6 * L, 4 * L * L, -6 * L, 2 * L * L],
                                   [-12, -6 * L, 12, -6 * L], [6 * L, 2 * L * L, -6 * L, 4 * L * L]])


def tendon_spring(force_per_width_at_rest_n_per_m, stiffness_n_per_m, width_m, pitch_m):
    """Stiffness [N/m] and spring length [m] of the cell tendon giving n(eps) = n0 + k eps.

    A MuJoCo tendon spring pulls with k_t (L - L0); with L = p (1 + eps) that is the affine law
    when k_t = k w / p and L0 = p (1 - n0 / k).
    """
    k_t = stiffness_n_per_m * width_m / pitch_m
    l0 = pitch_m * (1.0 - force_per_width_at_rest_n_per_m / stiffness_n_per_m)
    return k_t, l0


# --- the skin sample ----------------------------------------------------------------------------

@dataclasses.dataclass(frozen=True)
class SkinLayout:
    """Geometry of one skin at one strain on the vertex grid (SI).

    Attributes:
      nx, ny: vertices along chord and span; rows ``rib_rows`` are bonded to ribs.
      hx, hy: spacing; pitch: rib pitch at this strain.
      xs, ys: ``[nx]``, ``[ny]`` vertex coordinates.
    """

    skin: Skin
    strain: float
    nx: int
    m: int
    n_ribs: int
    pitch: float
    hx: float
    hy: float

    @property
    def ny(self) -> int:
        return (self.n_ribs - 1) * (self.m + 1) + 1

    @property
    def xs(self) -> np.ndarray:
        return (np.arange(self.nx) - (self.nx - 1) / 2) * self.hx

    @property
    def ys(self) -> np.ndarray:
        return np.arange(self.ny) * self.hy

    @property
    def rib_rows(self) -> np.ndarray:
        return np.arange(self.n_ribs) * (self.m + 1)

    def vertex_positions(self) -> np.ndarray:
        X, Y = np.meshgrid(self.xs, self.ys, indexing="xy")
        return np.stack([X.ravel(), Y.ravel(), np.zeros(X.size)], axis=1)


def with_model_stringers(skin: Skin, stringers: StringerParams | None = None) -> Skin:
    """The skin with the model's (calibrated) stringers of ``mujoco.toml [stringers]``."""
    st = stringers or load_model_data().stringers
    return dataclasses.replace(skin, stringer_diameter_m=st.diameter_mm * MM, stringer_count=st.count)


def layout(skin: Skin, strain: float, mesh: MeshParams, calibrated_stringers: bool = True) -> SkinLayout:
    """Vertex grid of ``skin`` at ``strain``.

    Args:
      calibrated_stringers: replace the skin's stringers by ``mujoco.toml [stringers]`` (the
        calibrated model); False keeps the skins.toml values (the uncalibrated model).
    """
    check_range("strain", strain, 0.0, 2.0)
    if calibrated_stringers:
        skin = with_model_stringers(skin)
    pitch = skin.rest_pitch_m * (1.0 + strain)
    return SkinLayout(skin, float(strain), mesh.chord_vertices, mesh.rows_between_ribs, skin.n_ribs, pitch,
                      skin.width_m / (mesh.chord_vertices - 1), pitch / (mesh.rows_between_ribs + 1))


def fmc_tension_n_per_m(skin: Skin, strain: float) -> float:
    """Spanwise tension the FMC (with its adhesive film) carries at the set strain (budget)."""
    b = budget.force_per_width(skin, [strain])
    return float(b.force_per_width_n_per_m["fmc"][0] + b.force_per_width_n_per_m["adhesive"][0])


def total_tension_n_per_m(skin: Skin, strain: float) -> float:
    """Spanwise force per width of the whole skin at the set strain (budget, honeycomb preload)."""
    return float(budget.force_per_width(skin, [strain]).force_per_width_n_per_m["total"][0])


@dataclasses.dataclass
class OutOfPlaneOperators:
    """Linear out-of-plane stiffness of the skin on its generalised coordinates.

    Unknowns ``u``: the free FMC vertices' z, then the interior ribs' z, then their slopes.
    Attributes:
      k_passive: ``[n, n]`` FMC bending + relative membrane + stringers (applied by us each step).
      k_chain: ``[n, n]`` the rib chain's string stiffness from the tendon tension (MuJoCo's
        tendons produce it in the dynamic model; the static solve adds it).
      p_grid: ``[n_grid, n]`` grid vertex z = p_grid @ u.
    """

    k_passive: sp.csr_matrix
    k_chain: sp.csr_matrix
    p_grid: sp.csr_matrix
    free_vertices: np.ndarray
    interior_ribs: np.ndarray

    @property
    def n(self) -> int:
        return self.k_passive.shape[0]


def out_of_plane_operators(lay: SkinLayout, stringer_ends: str = "clamped") -> OutOfPlaneOperators:
    skin = lay.skin
    nx, ny, m = lay.nx, lay.ny, lay.m
    rib_rows = lay.rib_rows
    is_rib_row = np.zeros(ny, bool)
    is_rib_row[rib_rows] = True
    free_vertices = np.array([j * nx + i for j in range(ny) if not is_rib_row[j] for i in range(nx)], dtype=int)
    interior = np.arange(1, lay.n_ribs - 1)
    nf, nr = len(free_vertices), len(interior)
    n = nf + 2 * nr
    # grid -> unknowns
    rows, cols = list(free_vertices), list(range(nf))
    for r_i, k in enumerate(interior):
        for i in range(nx):
            rows.append(rib_rows[k] * nx + i)
            cols.append(nf + r_i)
    p_grid = sp.csr_matrix((np.ones(len(rows)), (rows, cols)), shape=(nx * ny, n))

    mats = load_materials()
    d = skin.fmc.response("eq27").d
    extra = np.zeros(ny)
    if skin.rod_diameter_m > 0:
        ei_rod = rod_bending_stiffness(mats.solid("carbon_rod").modulus_pa, skin.rod_diameter_m)
        extra[rib_rows[:-1] + (m + 1) // 2] = ei_rod / lay.hy
    bcs = dict(x_lo="free", x_hi="free", y_lo="clamped", y_hi="clamped")
    k_plate = skin_plate.plate_stiffness(nx, ny, lay.hx, lay.hy, d, bcs, extra)
    t_fmc = fmc_tension_n_per_m(skin, lay.strain)
    k_mem = skin_plate.membrane_stiffness_y(nx, ny, lay.hx, lay.hy, t_fmc)
    # the part of the membrane energy carried by the rib chain (tendons): remove it, keep the
    # deflection relative to the straight line between ribs (the cross term vanishes exactly)
    k_chain_fmc_grid = _rib_row_chain(lay, t_fmc)
    k_grid = k_plate + k_mem - k_chain_fmc_grid
    k_passive = p_grid.T @ k_grid @ p_grid

    # stringers on (W_k, theta_k) of all ribs, then drop the grips
    ei = skin.stringer_count * rod_bending_stiffness(mats.solid("carbon_rod").modulus_pa, skin.stringer_diameter_m)
    nrib = lay.n_ribs
    kb = np.zeros((2 * nrib, 2 * nrib))
    ke = hermite_beam_stiffness(ei, lay.pitch)
    for k in range(nrib - 1):
        idx = [2 * k, 2 * k + 1, 2 * k + 2, 2 * k + 3]
        kb[np.ix_(idx, idx)] += ke
    keep = [2 * k for k in interior] + [2 * k + 1 for k in interior]
    if stringer_ends == "pinned":
        keep += [1, 2 * nrib - 1]  # the grips' slopes are free
    kb_in = kb[np.ix_(keep, keep)]
    # unknown order: W interior, theta interior (+ grip slopes if pinned)
    n_extra = 2 if stringer_ends == "pinned" else 0
    n_tot = n + n_extra
    k_full = sp.lil_matrix((n_tot, n_tot))
    k_full[:n, :n] = k_passive
    k_full[nf:, nf:] = k_full[nf:, nf:] + kb_in
    p_full = sp.hstack([p_grid, sp.csr_matrix((nx * ny, n_extra))]).tocsr()
    # rib chain string stiffness of the total tension (tendons)
    n_tot_force = total_tension_n_per_m(skin, lay.strain) * skin.width_m
    kc = np.zeros((nrib, nrib))
    for k in range(nrib - 1):
        kc[np.ix_([k, k + 1], [k, k + 1])] += n_tot_force / lay.pitch * np.array([[1, -1], [-1, 1]])
    k_chain = sp.lil_matrix((n_tot, n_tot))
    k_chain[nf:nf + nr, nf:nf + nr] = kc[np.ix_(interior, interior)]
    return OutOfPlaneOperators(sp.csr_matrix(k_full), sp.csr_matrix(k_chain), p_full, free_vertices, interior)


def _rib_row_chain(lay: SkinLayout, tension_n_per_m: float) -> sp.csr_matrix:
    """String stiffness of the tension between consecutive rib rows, on the grid vertices."""
    nx = lay.nx
    tx = np.full(nx, lay.hx)
    tx[[0, -1]] *= 0.5
    rows, cols, vals = [], [], []
    for r, (a, b) in enumerate(zip(lay.rib_rows[:-1], lay.rib_rows[1:])):
        for i in range(nx):
            rr = r * nx + i
            rows += [rr, rr]
            cols += [a * nx + i, b * nx + i]
            vals += [-1.0 / lay.pitch, 1.0 / lay.pitch]
    g = sp.csr_matrix((vals, (rows, cols)), shape=((lay.n_ribs - 1) * nx, nx * lay.ny))
    wts = np.tile(tx * lay.pitch, lay.n_ribs - 1)
    return sp.csr_matrix(tension_n_per_m * (g.T @ sp.diags(wts) @ g))


def static_deflection(lay: SkinLayout, pressure_pa: float, stringer_ends: str = "clamped"):
    """Linear static solution under a uniform pressure on the flat skin.

    Returns:
      (w_grid [nx ny] downward-positive deflection [m], rib W [n_ribs] downward [m], operators).
    """
    ops = out_of_plane_operators(lay, stringer_ends)
    pos = lay.vertex_positions()
    f = skin_plate.pressure_vertex_forces(pos, skin_plate.grid_triangles(lay.nx, lay.ny), pressure_pa)[:, 2]
    rhs = ops.p_grid.T @ f
    u = spl.spsolve((ops.k_passive + ops.k_chain).tocsc(), rhs)
    w = -(ops.p_grid @ u)
    ribs = np.zeros(lay.n_ribs)
    nf = len(ops.free_vertices)
    ribs[ops.interior_ribs] = -u[nf:nf + len(ops.interior_ribs)]
    return w, ribs, ops


def measures(lay: SkinLayout, w_grid, ribs):
    """(centre rib deflection, FMC deflection mid-cell relative to the mean of its two ribs) [m].

    Fig. 76c: the laser sat under the centre of a cell at the middle of the skin and was zeroed on
    the FMC and on the adjacent rib; the cell after the centre rib is taken.
    """
    kc = (lay.n_ribs - 1) // 2
    ic = lay.nx // 2
    j_mid = lay.rib_rows[kc] + (lay.m + 1) // 2
    if (lay.m + 1) % 2 == 0:
        w_mid = w_grid[j_mid * lay.nx + ic]
    else:  # no row at mid-cell: average the two rows around it
        w_mid = 0.5 * (w_grid[j_mid * lay.nx + ic] + w_grid[(j_mid + 1) * lay.nx + ic])
    return ribs[kc], w_mid - 0.5 * (ribs[kc] + ribs[kc + 1])


# --- MuJoCo model ------------------------------------------------------------------------------

RIB_RGBA = [0.2, 0.4, 0.9, 1.0]
STRINGER_RGBA = [0.1, 0.1, 0.1, 1.0]
FMC_RGBA = [0.9, 0.6, 0.2, 0.8]


def _rib_mass(skin: Skin, mass: MassParams, lay_hy_rows: float) -> float:
    """Rib + its share of the honeycomb legs and stringers + the FMC strip it carries [kg]."""
    hc = skin.honeycomb
    rib = hc.rib_thickness_m * (hc.depth_m + hc.rib_raise_m) * skin.width_m * mass.veroblue_density_kg_m3
    legs_per_cell = 2 * skin.width_m / hc.cell_width_m
    legs = legs_per_cell * hc.leg_length_m * hc.member_thickness_m * hc.depth_m * mass.veroblue_density_kg_m3
    stringers = (skin.stringer_count * math.pi * skin.stringer_diameter_m ** 2 / 4 * skin.rest_pitch_m
                 * mass.stringer_density_kg_m3)
    return rib + legs + stringers + fmc_areal_mass(skin, mass) * skin.width_m * lay_hy_rows


def fmc_areal_mass(skin: Skin, mass: MassParams) -> float:
    """FMC mass per area [kg/m^2]: elastomer plus the carbon sheets."""
    fibre = load_materials().fibre("carbon")  # laminates.toml: every FMC lay-up uses it
    n_fibre = sum(1 for p in skin.fmc.plies if p.kind == "fibre")
    return skin.fmc.thickness_m * mass.fmc_matrix_density_kg_m3 + n_fibre * fibre.areal_mass_kg_m2


def _add_ribs(spec: mujoco.MjSpec, lay: SkinLayout, mode: str, data: ModelData, rib_mass: float,
              omega_axial: float) -> None:
    """The rib bodies ``rib_k`` with their joints (see :func:`build_spec`), bar, site and stringer pieces."""
    skin = lay.skin
    hc = skin.honeycomb
    for k in range(lay.n_ribs):
        y = k * lay.pitch
        b = spec.worldbody.add_body(name=f"rib_{k}", pos=[0.0, y, 0.0])
        grip = k in (0, lay.n_ribs - 1)
        if mode == "out_of_plane" and not grip:
            b.add_joint(name=f"rib_{k}_z", type=mujoco.mjtJoint.mjJNT_SLIDE, axis=[0, 0, 1])
            b.add_joint(name=f"rib_{k}_rx", type=mujoco.mjtJoint.mjJNT_HINGE, axis=[1, 0, 0])
        if mode == "in_plane" and k > 0:
            b.add_joint(name=f"rib_{k}_y", type=mujoco.mjtJoint.mjJNT_SLIDE, axis=[0, 1, 0],
                        damping=2 * data.in_plane.damping_ratio_lowest_mode * omega_axial * rib_mass)
        # the rib: a chordwise bar below the FMC plane, raised edge to the FMC (Fig. 71a)
        depth = hc.depth_m + hc.rib_raise_m
        b.add_geom(name=f"rib_{k}_geom", type=mujoco.mjtGeom.mjGEOM_BOX,
                   size=[skin.width_m / 2, hc.rib_thickness_m / 2, depth / 2], pos=[0, 0, -depth / 2],
                   rgba=RIB_RGBA, contype=0, conaffinity=0, mass=rib_mass)
        b.add_site(name=f"rib_{k}_site", pos=[0, 0, 0])
        for s_i, xs in enumerate(skin.stringer_positions_m() - skin.width_m / 2):
            b.add_geom(name=f"rib_{k}_stringer_{s_i}", type=mujoco.mjtGeom.mjGEOM_CYLINDER,
                       size=[skin.stringer_diameter_m / 2, lay.pitch / 2 if k < lay.n_ribs - 1 else 1e-4],
                       pos=[xs, lay.pitch / 2 if k < lay.n_ribs - 1 else 0.0, -hc.depth_m / 2],
                       quat=[math.cos(math.pi / 4), math.sin(math.pi / 4) * -1, 0, 0],
                       rgba=STRINGER_RGBA, contype=0, conaffinity=0, mass=0.0)


def _add_grip_servo(spec: mujoco.MjSpec, lay: SkinLayout, data: ModelData, kt: float, chain_k: float,
                    rib_mass: float) -> None:
    """In-plane model: the last rib on a position servo, and the time step it allows."""
    kp = data.in_plane.actuator_kp_over_chain * chain_k
    # explicit tendon springs: half the stability limit of the stiffest rib
    spec.option.timestep = 0.5 * 2.0 / (2.0 * math.sqrt((kt + kp) / rib_mass))
    spec.add_actuator(name="grip", target=f"rib_{lay.n_ribs - 1}_y", trntype=mujoco.mjtTrn.mjTRN_JOINT,
                      gainprm=[kp] + [0] * 9, biasprm=[0, -kp, 0] + [0] * 7,
                      biastype=mujoco.mjtBias.mjBIAS_AFFINE, ctrlrange=[-1, 1], ctrllimited=False)


def _add_fmc_flex(spec: mujoco.MjSpec, lay: SkinLayout, data: ModelData, m_rows: int, hy_rows: float) -> None:
    """The FMC flex: rib rows are vertices of the rib bodies, the ``m_rows`` rows between are
    vertex bodies ``v_i_j`` on a z slide; no MuJoCo elasticity."""
    skin, nx = lay.skin, lay.nx
    ny = (lay.n_ribs - 1) * (m_rows + 1) + 1
    vert_area = lay.hx * hy_rows
    v_mass = fmc_areal_mass(skin, data.mass) * vert_area
    vertbody, vert = [], []
    xs = lay.xs
    for j in range(ny):
        k, r = divmod(j, m_rows + 1)
        for i in range(nx):
            if r == 0:
                vertbody.append(f"rib_{k}")
                vert += [xs[i], 0.0, 0.0]
            else:
                name = f"v_{i}_{j}"
                vb = spec.worldbody.add_body(name=name, pos=[xs[i], j * hy_rows, 0.0])
                vb.add_joint(name=f"{name}_z", type=mujoco.mjtJoint.mjJNT_SLIDE, axis=[0, 0, 1])
                vb.add_geom(name=f"{name}_geom", type=mujoco.mjtGeom.mjGEOM_SPHERE, size=[1e-4],
                            contype=0, conaffinity=0, mass=v_mass, group=3)
                vertbody.append(name)
                vert += [0.0, 0.0, 0.0]
    flex = spec.add_flex()
    flex.name = "fmc"
    flex.dim = 2
    flex.vertbody = vertbody
    flex.vert = vert
    flex.elem = skin_plate.grid_triangles(nx, ny).ravel().tolist()
    flex.young = 0.0  # no MuJoCo elasticity: in-plane by tendons, bending by skin_plate
    flex.contype = 0
    flex.conaffinity = 0
    flex.radius = 1e-4
    # a negligible edge damping marks the flex as carrying passive forces (ours come from
    # skin_plate, outside MuJoCo's flex); without any MuJoCo compiles with a warning
    flex.edgedamping = 1e-9
    flex.rgba = FMC_RGBA


def build_spec(lay: SkinLayout, mode: str = "out_of_plane", data: ModelData | None = None) -> mujoco.MjSpec:
    """MjSpec of the skin sample at the layout's strain.

    Args:
      mode: "out_of_plane" (ribs z + slope, FMC vertices z, grips fixed) or "in_plane" (ribs y,
        last rib on a grip servo; the flex has only the rib rows).
    """
    check_choice("mode", mode, {"out_of_plane", "in_plane"})
    data = data or load_model_data()
    skin = lay.skin
    # shared settings (Euler, no gravity: the load is the applied pressure, radians)
    spec = mujoco.MjSpec.from_file(str(resources.data_path("mjcf", "skin", "parts", "model.xml")))
    spec.modelname = f"skin_{skin.name}_{mode}"
    m_rows = lay.m if mode == "out_of_plane" else 0
    hy_rows = lay.pitch / (m_rows + 1)
    rib_mass = _rib_mass(skin, data.mass, hy_rows)
    k_total = budget.force_per_width(skin, [0.0]).stiffness_n_per_m["total"]
    n0 = total_tension_n_per_m(skin, 0.0)
    kt, l0 = tendon_spring(n0, k_total, skin.width_m, skin.rest_pitch_m)
    chain_mass = rib_mass * lay.n_ribs
    chain_k = kt / (lay.n_ribs - 1)
    omega_axial = math.pi / 2 * math.sqrt(chain_k / chain_mass) if mode == "in_plane" else 0.0
    _add_ribs(spec, lay, mode, data, rib_mass, omega_axial)
    for k in range(lay.n_ribs - 1):
        t = spec.add_tendon(name=f"cell_{k}", stiffness=[kt], springlength=[l0, l0], rgba=[0.3, 0.8, 0.3, 1])
        t.wrap_site(f"rib_{k}_site")
        t.wrap_site(f"rib_{k + 1}_site")
    if mode == "in_plane":
        _add_grip_servo(spec, lay, data, kt, chain_k, rib_mass)
    _add_fmc_flex(spec, lay, data, m_rows, hy_rows)
    return spec


def vertex_forces_to_xfrc(model, data, forces, vert_body, vert_xpos):
    """Write vertex forces into ``data.xfrc_applied`` (force at each body's COM plus the torque).

    Args:
      forces: ``[nv, 3]`` world-frame forces on the flex vertices [N].
      vert_body: ``[nv]`` body id of each vertex; vert_xpos: ``[nv, 3]`` vertex positions.
    Bodies that carry no vertex get zero.
    """
    torque = np.cross(vert_xpos - data.xipos[vert_body], forces)
    xfrc = np.zeros((model.nbody, 6))
    np.add.at(xfrc, (vert_body, slice(0, 3)), forces)
    np.add.at(xfrc, (vert_body, slice(3, 6)), torque)
    data.xfrc_applied[:] = xfrc


def out_of_plane_joint_masses(lay: SkinLayout, ops: OutOfPlaneOperators, data: ModelData | None = None) -> np.ndarray:
    """The diagonal of MuJoCo's joint-space inertia on the out-of-plane unknowns (u order: the free
    FMC vertices' z, the interior ribs' z, then their slope) from the bodies the builders make,
    without a compile: a vertex body is a leaf point mass on its z slide (FMC areal mass x hx x
    hy); a rib is a leaf box (thickness t x depth d, hanging below its site; the stringer pieces
    massless) on z (its mass) and on the slope hinge about its site's chord line
    (m (t^2 + d^2) / 12 + m (d / 2)^2, the parallel axis). The rib z and slope dofs do not couple
    (the rib's centre of mass is below the hinge line), so this diagonal is the whole matrix;
    ``tests/test_cell_skin.py`` and ``tests/test_skin_mujoco.py`` check it against ``mj_fullM``."""
    data = data or load_model_data()
    skin, hc = lay.skin, lay.skin.honeycomb
    v_mass = fmc_areal_mass(skin, data.mass) * lay.hx * lay.hy
    rib_mass = _rib_mass(skin, data.mass, lay.hy)
    depth, t = hc.depth_m + hc.rib_raise_m, hc.rib_thickness_m
    n_ribs = len(ops.interior_ribs)
    rx = rib_mass * (t * t + depth * depth) / 12.0 + rib_mass * (0.5 * depth) ** 2
    return np.concatenate([np.full(len(ops.free_vertices), v_mass), np.full(n_ribs, rib_mass), np.full(n_ribs, rx)])


def _joint_mass_matrix(model: mujoco.MjModel, joint_names) -> np.ndarray:
    """MuJoCo's joint-space inertia (``mj_fullM`` at qpos0) restricted to the named 1-dof joints."""
    d = mujoco.MjData(model)
    mujoco.mj_forward(model, d)
    full = np.zeros((model.nv, model.nv))
    mujoco.mj_fullM(model, d, full)
    dofs = np.array([model.jnt_dofadr[model.joint(n).id] for n in joint_names])
    return full[np.ix_(dofs, dofs)]


def _lowest_omega(k, m) -> float:
    """Lowest circular frequency of K u = omega^2 M u [rad/s] (shift-invert about 0)."""
    # a fixed start vector: ARPACK's default is random, which made reruns differ at 1e-13
    lam = spl.eigsh(k, k=1, M=sp.csc_matrix(m), sigma=0, which="LM", return_eigenvectors=False,
                    v0=np.ones(k.shape[0]))
    return math.sqrt(float(lam[0]))
