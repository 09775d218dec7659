"""Plate bending, membrane and follower-pressure operators on a rectangular vertex grid.

MuJoCo's own 2-D flex bending (a discrete hinge model) stiffens as the mesh is refined (SPEC §3:
0.98 of Kirchhoff at 13 x 13 vertices, 0.84 at 33 x 33). The skin therefore gets its bending from
this module: a finite-difference discretisation of the orthotropic Kirchhoff plate energy

    U = 1/2 int( D11 w_xx^2 + 2 D12 w_xx w_yy + D22 w_yy^2 + 4 D66 w_xy^2 ) dA,

with w_xx, w_yy by central differences at the vertices (trapezoidal weights), w_xy by the
four-vertex difference at the cell centres, and the clamped edge by a mirrored ghost vertex
(zero slope, curvature 2 (w_1 - w_0) / h^2 at the edge). A free edge simply drops the
curvature across it (a natural boundary condition of the discrete energy). The stiffness
K = d^2 U / dw^2 is assembled once as a sparse matrix; the force on the vertices is -K w.

Also here: the membrane (geometric) stiffness of an in-plane tension, and the follower pressure
load of a triangulated surface (:func:`pressure_vertex_forces`), which serves any distributed
surface load (aerodynamic pressure later).

Grids: vertex (i, j) has index j * nx + i, i along x (chord), j along y (span).
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp

from pammorph_mj.core.errors import ParameterError

EDGE_BCS = ("clamped", "free")

#: Kirchhoff clamped square plate under uniform pressure: w_max = C q a^4 / D (Timoshenko &
#: Woinowsky-Krieger, Theory of Plates and Shells, Table 35, nu = 0.3).
CLAMPED_SQUARE_COEFF = 0.00126


def clamped_square_plate_deflection(pressure_pa, side_m, d_nm):
    """Kirchhoff centre deflection of a clamped square plate, 0.00126 q a^4 / D [m]."""
    return CLAMPED_SQUARE_COEFF * np.asarray(pressure_pa, dtype=float) * side_m ** 4 / d_nm


def flexural_rigidity(modulus_pa, thickness_m, poisson):
    """D = E t^3 / (12 (1 - nu^2)) of an isotropic plate [N m]."""
    return modulus_pa * thickness_m ** 3 / (12.0 * (1.0 - poisson ** 2))


def isotropic_d_matrix(modulus_pa, thickness_m, poisson):
    """Bending stiffness matrix [[D, nu D, 0], [nu D, D, 0], [0, 0, (1 - nu) D / 2]]."""
    d = flexural_rigidity(modulus_pa, thickness_m, poisson)
    return np.array([[d, poisson * d, 0.0], [poisson * d, d, 0.0], [0.0, 0.0, 0.5 * (1.0 - poisson) * d]])


def grid_triangles(nx: int, ny: int) -> np.ndarray:
    """Triangles ``[2 (nx-1)(ny-1), 3]`` of the grid, counter-clockwise seen from +z."""
    i, j = np.meshgrid(np.arange(nx - 1), np.arange(ny - 1), indexing="xy")
    v00 = (j * nx + i).ravel()
    v10, v01, v11 = v00 + 1, v00 + nx, v00 + nx + 1
    return np.concatenate([np.stack([v00, v10, v11], 1), np.stack([v00, v11, v01], 1)]).astype(np.int64)


def _second_difference(n: int, h: float, bc_lo: str, bc_hi: str):
    """1-D curvature operator ``[m, n]`` and trapezoidal weights ``[m]`` of the rows it keeps."""
    rows, cols, vals, weights, where = [], [], [], [], []
    for k in range(n):
        w = h if 0 < k < n - 1 else 0.5 * h
        if 0 < k < n - 1:
            stencil = {k - 1: 1.0, k: -2.0, k + 1: 1.0}
        else:
            bc = bc_lo if k == 0 else bc_hi
            if bc == "free":
                continue
            nb = 1 if k == 0 else n - 2
            stencil = {k: -2.0, nb: 2.0}  # mirrored ghost vertex: zero slope
        r = len(weights)
        for c, v in stencil.items():
            rows.append(r), cols.append(c), vals.append(v / h ** 2)
        weights.append(w)
        where.append(k)
    op = sp.csr_matrix((vals, (rows, cols)), shape=(len(weights), n))
    return op, np.array(weights), np.array(where)


def _check_bcs(bcs):
    for key in ("x_lo", "x_hi", "y_lo", "y_hi"):
        if bcs.get(key) not in EDGE_BCS:
            raise ParameterError(f"edge {key}={bcs.get(key)!r} must be one of {EDGE_BCS}")


def plate_stiffness(nx: int, ny: int, hx: float, hy: float, d_matrix, bcs: dict,
                    extra_d11_per_row=None) -> sp.csr_matrix:
    """Sparse bending stiffness ``[nx ny, nx ny]`` of an orthotropic Kirchhoff plate.

    Args:
      nx, ny: vertices along x and y (>= 3).
      hx, hy: vertex spacing [m].
      d_matrix: ``[3, 3]`` bending stiffness (CLPT D, Eq. 22) in (x, y, xy) axes [N m].
      bcs: {"x_lo", "x_hi", "y_lo", "y_hi"} -> "clamped" or "free". Clamped edges must also be
        held (w = 0) by the caller; this operator supplies their zero slope.
      extra_d11_per_row: ``[ny]`` added D11 on each row (a chordwise rod of bending stiffness
        EI along row j adds EI / hy there).
    Returns:
      K with U = 1/2 w^T K w.
    """
    if nx < 3 or ny < 3:
        raise ParameterError(f"plate grid needs at least 3 x 3 vertices, got {nx} x {ny}")
    _check_bcs(bcs)
    d = np.asarray(d_matrix, dtype=float)
    cx, wx, ix = _second_difference(nx, hx, bcs["x_lo"], bcs["x_hi"])
    cy, wy, iy = _second_difference(ny, hy, bcs["y_lo"], bcs["y_hi"])
    eye_x, eye_y = sp.identity(nx, format="csr"), sp.identity(ny, format="csr")
    tx_full = np.full(nx, hx)
    tx_full[[0, -1]] *= 0.5
    ty_full = np.full(ny, hy)
    ty_full[[0, -1]] *= 0.5
    # w_xx at every kept x-vertex, every row; w_yy at every kept y-row, every column.
    kxx = sp.kron(eye_y, cx, format="csr")
    d11 = np.full(ny, d[0, 0]) + (0.0 if extra_d11_per_row is None else np.asarray(extra_d11_per_row, float))
    wxx = np.kron(ty_full * d11, wx)
    kyy = sp.kron(cy, eye_x, format="csr")
    wyy = np.kron(wy, tx_full)
    k = kxx.T @ sp.diags(wxx) @ kxx + d[1, 1] * (kyy.T @ sp.diags(wyy) @ kyy)
    if d[0, 1] != 0.0:
        # coupling where both curvatures exist: restrict both operators to common vertices
        px = sp.kron(sp.identity(ny, format="csr")[iy], sp.identity(len(ix), format="csr"), format="csr")
        py = sp.kron(sp.identity(len(iy), format="csr"), sp.identity(nx, format="csr")[ix], format="csr")
        a, b = px @ kxx, py @ kyy
        wc = np.kron(wy, wx)
        c = a.T @ sp.diags(wc) @ b
        k = k + d[0, 1] * (c + c.T)
    if d[2, 2] != 0.0:
        gx = sp.diags([-np.ones(nx - 1), np.ones(nx - 1)], [0, 1], shape=(nx - 1, nx)) / hx
        gy = sp.diags([-np.ones(ny - 1), np.ones(ny - 1)], [0, 1], shape=(ny - 1, ny)) / hy
        kxy = sp.kron(gy, gx, format="csr")
        k = k + 4.0 * d[2, 2] * hx * hy * (kxy.T @ kxy)
    return sp.csr_matrix(k)


def membrane_stiffness_y(nx: int, ny: int, hx: float, hy: float, tension_n_per_m: float) -> sp.csr_matrix:
    """Geometric stiffness of a spanwise tension N: U = 1/2 N int w_y^2 dA, by segment differences."""
    gy = sp.diags([-np.ones(ny - 1), np.ones(ny - 1)], [0, 1], shape=(ny - 1, ny)) / hy
    tx = np.full(nx, hx)
    tx[[0, -1]] *= 0.5
    g = sp.kron(gy, sp.identity(nx, format="csr"), format="csr")
    wts = np.kron(np.full(ny - 1, hy), tx)
    return sp.csr_matrix(tension_n_per_m * (g.T @ sp.diags(wts) @ g))


def pressure_vertex_forces(positions, triangles, pressure_pa):
    """Follower pressure load: per-triangle -p * area * normal, a third to each vertex.

    Positive pressure pushes against the triangles' normals (counter-clockwise winding), i.e. on
    the side the normal points to, as a load on the top surface pushes down.

    Args:
      positions: ``[..., nv, 3]`` current vertex positions [m].
      triangles: ``[nt, 3]`` vertex indices.
      pressure_pa: scalar or ``[..., nt]`` pressure on each triangle [Pa].
    Returns:
      ``[..., nv, 3]`` vertex forces [N]; their sum is -p times the vector area of the surface.
    """
    x = np.asarray(positions, dtype=float)
    t = np.asarray(triangles)
    a, b, c = x[..., t[:, 0], :], x[..., t[:, 1], :], x[..., t[:, 2], :]
    area_vec = 0.5 * np.cross(b - a, c - a)  # area * unit normal
    f_tri = -np.asarray(pressure_pa, dtype=float)[..., None] * area_vec / 3.0
    out = np.zeros_like(x)
    lead = (slice(None),) * (x.ndim - 2)
    for k in range(3):
        np.add.at(out, lead + (t[:, k],), f_tri)
    return out


def triangle_areas(positions, triangles):
    """Areas ``[..., nt]`` of the triangles [m^2]."""
    x = np.asarray(positions, dtype=float)
    t = np.asarray(triangles)
    a, b, c = x[..., t[:, 0], :], x[..., t[:, 1], :], x[..., t[:, 2], :]
    return 0.5 * np.linalg.norm(np.cross(b - a, c - a), axis=-1)
