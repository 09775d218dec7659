"""Kirchhoff plate by Bogner-Fox-Schmit finite elements on a graded rectangular mesh.

The conforming bicubic Hermite rectangle (Bogner, Fox & Schmit 1965): four nodes, four dofs a
node (w, w_x, w_y, w_xy), C1 across element edges, so the orthotropic Kirchhoff energy

    U = 1/2 int( D11 w_xx^2 + 2 D12 w_xx w_yy + D22 w_yy^2 + 4 D66 w_xy^2
                 + 4 D16 w_xx w_xy + 4 D26 w_yy w_xy ) dA

is integrated exactly on every element (4 x 4 Gauss points, the integrand is a polynomial of
degree <= 6 in each direction). The mesh is a tensor product of two node axes ``xs``, ``ys``
of any spacing: a graded mesh resolves a boundary layer (the FMC's bending edge zone at a
bonded rib, sqrt(D22 / N)) without refining the whole plate. Centre deflection converges as
h^4 (bicubic, conforming); the FD operator of :mod:`pammorph_mj.physics.plate` needs a uniform
grid.

Also here, on the same mesh and dofs: the geometric (membrane) stiffness of an in-plane tension
(U = 1/2 int N_y w_y^2 + N_x w_x^2 dA), the consistent load of a uniform pressure, the
chordwise rod on a node row (an Euler beam on the row's w, w_x: the BFS trace is the Hermite
cubic), the Navier and Levy closed forms the element is checked against.

Dofs: node (i, j) (i along x, j along y) has index n = j nx + i; its dofs are 4 n + k with
k = 0 (w), 1 (w_x), 2 (w_y), 3 (w_xy). Matrices are scipy CSR, symmetric.
"""

from __future__ import annotations

import math

import numpy as np
import scipy.sparse as sp

from pammorph_mj.core.errors import ParameterError

DOFS_PER_NODE = 4
W, WX, WY, WXY = range(4)
# 4-point Gauss-Legendre on [0, 1]
_GX, _GW = np.polynomial.legendre.leggauss(4)
GAUSS_T, GAUSS_W = 0.5 * (_GX + 1.0), 0.5 * _GW


def hermite(t, h):
    """Cubic Hermite functions on an element of length h at local t in [0, 1].

    Returns ``[3, 4, nt]``: value, d/dx, d2/dx2 of (N_w0, N_s0, N_w1, N_s1) for the end values
    and slopes.
    """
    t, h = np.broadcast_arrays(np.asarray(t, dtype=float), np.asarray(h, dtype=float))
    v = np.array([1 - 3 * t ** 2 + 2 * t ** 3, h * (t - 2 * t ** 2 + t ** 3), 3 * t ** 2 - 2 * t ** 3,
                  h * (-t ** 2 + t ** 3)])
    d1 = np.array([-6 * t + 6 * t ** 2, h * (1 - 4 * t + 3 * t ** 2), 6 * t - 6 * t ** 2,
                   h * (-2 * t + 3 * t ** 2)]) / h
    d2 = np.array([-6 + 12 * t, h * (-4 + 6 * t), 6 - 12 * t, h * (-2 + 6 * t)]) / h ** 2
    return np.stack([v, d1, d2])


# element dof k -> (corner (a, b) in {0,1}^2, x-Hermite index, y-Hermite index)
_CORNERS = ((0, 0), (1, 0), (1, 1), (0, 1))


def _element_table():
    """For the 16 element dofs: (corner, hx index, hy index) and the node offsets (di, dj)."""
    hx_idx, hy_idx, off = [], [], []
    for a, b in _CORNERS:
        for k in range(DOFS_PER_NODE):
            dx = 1 if k in (WX, WXY) else 0
            dy = 1 if k in (WY, WXY) else 0
            hx_idx.append(2 * a + dx)
            hy_idx.append(2 * b + dy)
            off.append((a, b))
    return np.array(hx_idx), np.array(hy_idx), np.array(off)


_HX_IDX, _HY_IDX, _NODE_OFF = _element_table()


def _check_axis(name, axis):
    a = np.asarray(axis, dtype=float)
    if a.ndim != 1 or a.size < 2 or np.any(np.diff(a) <= 0.0):
        raise ParameterError(f"{name} must be >= 2 strictly increasing node coordinates")
    return a


def element_dofs(nx: int, ny: int) -> np.ndarray:
    """``[(nx-1)(ny-1), 16]`` global dofs of each element (element e = j (nx-1) + i)."""
    i, j = np.meshgrid(np.arange(nx - 1), np.arange(ny - 1), indexing="xy")
    i, j = i.ravel(), j.ravel()
    node = (j[:, None] + _NODE_OFF[None, :, 1]) * nx + i[:, None] + _NODE_OFF[None, :, 0]
    return DOFS_PER_NODE * node + np.tile(np.arange(DOFS_PER_NODE), 4)[None, :]


def _shape_derivatives(xs, ys):
    """Per element and Gauss point the shape functions' derivatives ``{(p, q): [ne, ng, 16]}``
    (p-th in x, q-th in y) and the weights ``[ne, ng]`` (dA included)."""
    hx, hy = np.diff(xs), np.diff(ys)
    hxs = hermite(GAUSS_T[None, :], hx[:, None])     # [3, 4, nex, ng]
    hys = hermite(GAUSS_T[None, :], hy[:, None])
    nex, ney = len(hx), len(hy)
    out = {}
    for p, q in ((0, 0), (1, 0), (0, 1), (2, 0), (0, 2), (1, 1)):
        fx = hxs[p][_HX_IDX]                                   # [16, nex, ngx]
        fy = hys[q][_HY_IDX]                                   # [16, ney, ngy]
        val = fx[:, None, :, :, None] * fy[:, :, None, None, :]  # [16, ney, nex, ngx, ngy]
        out[(p, q)] = val.reshape(16, ney * nex, -1).transpose(1, 2, 0)
    wts = (hx[None, :, None, None] * hy[:, None, None, None] * GAUSS_W[None, None, :, None]
           * GAUSS_W[None, None, None, :]).reshape(ney * nex, -1)
    return out, wts


def _per_size(xs, ys, kernel) -> np.ndarray:
    """``kernel(derivatives, weights)`` evaluated once per distinct element size (hx, hy) and
    spread over the elements ``[ne, ...]`` (a tensor mesh has few distinct sizes)."""
    hx, hy = np.diff(xs), np.diff(ys)
    ux, ix = np.unique(np.round(hx / hx.max(), 12), return_inverse=True)
    uy, iy = np.unique(np.round(hy / hy.max(), 12), return_inverse=True)
    # representative sizes of each class, the first element of each
    rx = hx[np.array([np.flatnonzero(ix == k)[0] for k in range(len(ux))])]
    ry = hy[np.array([np.flatnonzero(iy == k)[0] for k in range(len(uy))])]
    der, wts = _shape_derivatives(np.concatenate([[0.0], np.cumsum(rx)]), np.concatenate([[0.0], np.cumsum(ry)]))
    k_unique = kernel(der, wts)                         # element e = jy * len(rx) + ix
    return k_unique[(iy.ravel()[:, None] * len(rx) + ix.ravel()[None, :]).ravel()]


def _assemble(nx, ny, ke) -> sp.csr_matrix:
    dofs = element_dofs(nx, ny)
    rows = np.repeat(dofs, 16, axis=1).ravel()
    cols = np.tile(dofs, (1, 16)).ravel()
    n = DOFS_PER_NODE * nx * ny
    return sp.csr_matrix((ke.ravel(), (rows, cols)), shape=(n, n))


def bending_stiffness(xs, ys, d_matrix, element_scale=None) -> sp.csr_matrix:
    """BFS bending stiffness ``[4 nx ny]^2`` of an orthotropic plate (CLPT D, Eq. 22, in x, y, xy).

    Args:
      xs, ys: node coordinates along x and y [m] (any spacing).
      d_matrix: ``[3, 3]`` bending stiffness [N m].
      element_scale: optional ``[ne]`` factor on each element's stiffness (0 drops an element,
        e.g. a region bonded to a rigid body whose dofs are constrained anyway).
    Returns:
      K with U = 1/2 a^T K a over all dofs (no boundary condition applied).
    """
    xs, ys = _check_axis("xs", xs), _check_axis("ys", ys)
    d = np.asarray(d_matrix, dtype=float)

    def kernel(der, wts):
        # curvatures (w_xx, w_yy, 2 w_xy) : [ne, ng, 3, 16]
        b = np.stack([der[(2, 0)], der[(0, 2)], 2.0 * der[(1, 1)]], axis=2)
        db = np.einsum("ab,egbj->egaj", d, b)
        return np.einsum("egai,egaj->eij", b * wts[:, :, None, None], db)
    ke = _per_size(xs, ys, kernel)
    if element_scale is not None:
        ke = ke * np.asarray(element_scale, float)[:, None, None]
    return _assemble(len(xs), len(ys), ke)


def geometric_stiffness(xs, ys, tension_y_n_per_m=1.0, tension_x_n_per_m=0.0, element_scale=None) -> sp.csr_matrix:
    """Membrane (geometric) stiffness of an in-plane tension: U = 1/2 int(N_x w_x^2 + N_y w_y^2) dA."""
    xs, ys = _check_axis("xs", xs), _check_axis("ys", ys)

    def kernel(der, wts):
        return (tension_y_n_per_m * np.einsum("egi,egj->eij", der[(0, 1)] * wts[:, :, None], der[(0, 1)])
                + tension_x_n_per_m * np.einsum("egi,egj->eij", der[(1, 0)] * wts[:, :, None], der[(1, 0)]))
    ke = _per_size(xs, ys, kernel)
    if element_scale is not None:
        ke = ke * np.asarray(element_scale, float)[:, None, None]
    return _assemble(len(xs), len(ys), ke)


def pressure_load(xs, ys, pressure_pa=1.0) -> np.ndarray:
    """Consistent nodal load ``[4 nx ny]`` of a uniform pressure (positive along +w)."""
    xs, ys = _check_axis("xs", xs), _check_axis("ys", ys)
    fe = pressure_pa * _per_size(xs, ys, lambda der, wts: np.einsum("egi,eg->ei", der[(0, 0)], wts))
    out = np.zeros(DOFS_PER_NODE * len(xs) * len(ys))
    np.add.at(out, element_dofs(len(xs), len(ys)), fe)
    return out


def row_rod_stiffness(xs, ys, row: int, ei_nm2: float) -> sp.csr_matrix:
    """A chordwise rod on node row ``row``: U = 1/2 EI int w_xx^2 dx on the row's (w, w_x)."""
    xs = _check_axis("xs", xs)
    nx, ny = len(xs), len(ys)
    if not 0 <= row < ny:
        raise ParameterError(f"row={row} must lie in [0, {ny})")
    rows, cols, vals = [], [], []
    for i, h in enumerate(np.diff(xs)):
        ke = ei_nm2 / h ** 3 * np.array([[12, 6 * h, -12, 6 * h], [6 * h, 4 * h * h, -6 * h, 2 * h * h],
                                         [-12, -6 * h, 12, -6 * h], [6 * h, 2 * h * h, -6 * h, 4 * h * h]])
        n0, n1 = row * nx + i, row * nx + i + 1
        idx = [4 * n0 + W, 4 * n0 + WX, 4 * n1 + W, 4 * n1 + WX]
        for a in range(4):
            for c in range(4):
                rows.append(idx[a]), cols.append(idx[c]), vals.append(ke[a, c])
    n = DOFS_PER_NODE * nx * ny
    return sp.csr_matrix((vals, (rows, cols)), shape=(n, n))


def edge_dofs(nx: int, ny: int, edge: str, condition: str) -> np.ndarray:
    """Dofs held at zero on an edge: "simply_supported" (w and its slope along the edge; at a
    corner the other edge adds its own) or "clamped" (w, w_x, w_y, w_xy)."""
    if edge in ("x_lo", "x_hi"):
        nodes = np.arange(ny) * nx + (0 if edge == "x_lo" else nx - 1)
        tangential = (W, WY)
    elif edge in ("y_lo", "y_hi"):
        nodes = np.arange(nx) + (0 if edge == "y_lo" else (ny - 1) * nx)
        tangential = (W, WX)
    else:
        raise ParameterError(f"edge={edge!r} must be one of x_lo, x_hi, y_lo, y_hi")
    if condition == "simply_supported":
        ks = tangential
    elif condition == "clamped":
        ks = (W, WX, WY, WXY)
    else:
        raise ParameterError(f"condition={condition!r} must be 'simply_supported' or 'clamped'")
    return np.unique((DOFS_PER_NODE * nodes[:, None] + np.array(ks)[None, :]).ravel())


def solve_plate(xs, ys, d_matrix, pressure_pa, bcs: dict) -> np.ndarray:
    """Static deflection ``[ny, nx]`` (node w) of a plate under uniform pressure.

    bcs: edge -> "simply_supported", "clamped" or "free" for x_lo, x_hi, y_lo, y_hi.
    """
    import scipy.sparse.linalg as spl

    nx, ny = len(xs), len(ys)
    k = bending_stiffness(xs, ys, d_matrix)
    f = pressure_load(xs, ys, pressure_pa)
    fixed = [edge_dofs(nx, ny, e, c) for e, c in bcs.items() if c != "free"]
    held = np.unique(np.concatenate(fixed)) if fixed else np.zeros(0, int)
    free = np.setdiff1d(np.arange(k.shape[0]), held)
    a = np.zeros(k.shape[0])
    a[free] = spl.spsolve(k[free][:, free].tocsc(), f[free])
    return a[W::DOFS_PER_NODE].reshape(ny, nx)


# --- closed forms ---------------------------------------------------------------------------

def navier_deflection(x, y, a_m, b_m, d_matrix, pressure_pa, terms: int = 101):
    """Navier series: simply supported a x b orthotropic plate (D16 = D26 = 0), uniform load.

    w = 16 q / pi^6 sum_{m,n odd} sin(m pi x / a) sin(n pi y / b) / (m n Dmn),
    Dmn = D11 (m/a)^4 + 2 (D12 + 2 D66) (m/a)^2 (n/b)^2 + D22 (n/b)^4
    (Timoshenko & Woinowsky-Krieger, Theory of Plates and Shells, §30 and §86).
    """
    d = np.asarray(d_matrix, dtype=float)
    m = np.arange(1, terms + 1, 2)[:, None]
    n = np.arange(1, terms + 1, 2)[None, :]
    dmn = (d[0, 0] * (m / a_m) ** 4 + 2 * (d[0, 1] + 2 * d[2, 2]) * (m / a_m) ** 2 * (n / b_m) ** 2
           + d[1, 1] * (n / b_m) ** 4)
    coef = 16.0 * pressure_pa / math.pi ** 6 / (m * n * dmn)
    sx = np.sin(m * math.pi * np.asarray(x, float)[..., None, None] / a_m)
    sy = np.sin(n * math.pi * np.asarray(y, float)[..., None, None] / b_m)
    return np.sum(coef * sx * sy, axis=(-2, -1))


def levy_ss_clamped_deflection(x, y, a_m, b_m, d_nm, pressure_pa, terms: int = 61):
    """Levy series: isotropic plate simply supported at x = 0, a and clamped at y = +-b/2.

    w = 4 q a^4 / (pi^5 D) sum_{m odd} [1 + A_m cosh(al y) + B_m al y sinh(al y)] sin(al x) / m^5,
    al = m pi / a, beta = al b / 2, A_m = -(sinh b + b cosh b) / (sinh b cosh b + b),
    B_m = sinh b / (sinh b cosh b + b) (w = w_y = 0 at y = +-b/2; Timoshenko §29: the square's
    centre 0.00192 q a^4 / D).
    """
    out = 0.0
    for m in range(1, terms + 1, 2):
        al = m * math.pi / a_m
        be = al * b_m / 2
        den = math.sinh(be) * math.cosh(be) + be
        am = -(math.sinh(be) + be * math.cosh(be)) / den
        bm = math.sinh(be) / den
        ay = al * np.asarray(y, float)
        out = out + (1 + am * np.cosh(ay) + bm * ay * np.sinh(ay)) * np.sin(al * np.asarray(x, float)) / m ** 5
    return 4 * pressure_pa * a_m ** 4 / (math.pi ** 5 * d_nm) * out
