"""Triangle meshes of simple solids for the rerun scenes (outward-facing triangles)."""

from __future__ import annotations

import math

import numpy as np

# vertex k of a box is (sx, sy, sz) with sx = -1 for k < 4, sy = -1 for k % 4 < 2, sz = -1 for even k
_BOX_TRIANGLES = np.array([[0, 1, 3], [0, 3, 2], [4, 6, 7], [4, 7, 5], [0, 4, 5], [0, 5, 1],
                           [2, 3, 7], [2, 7, 6], [0, 2, 6], [0, 6, 4], [1, 5, 7], [1, 7, 3]])


def box_mesh(half) -> tuple[np.ndarray, np.ndarray]:
    """Box of half-sizes ``half`` about the origin: (vertices[8, 3], triangles[12, 3])."""
    hx, hy, hz = half
    v = np.array([[sx * hx, sy * hy, sz * hz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)])
    return v, _BOX_TRIANGLES.copy()


def cylinder_mesh(radius: float, half_length: float, n: int = 24) -> tuple[np.ndarray, np.ndarray]:
    """Closed cylinder along z centred on the origin: (vertices[2n+2, 3], triangles[4n, 3])."""
    a = np.linspace(0.0, 2 * math.pi, n, endpoint=False)
    ring = np.column_stack([radius * np.cos(a), radius * np.sin(a)])
    bottom = np.column_stack([ring, np.full(n, -half_length)])
    top = np.column_stack([ring, np.full(n, half_length)])
    v = np.vstack([bottom, top, [[0, 0, -half_length], [0, 0, half_length]]])
    i = np.arange(n)
    j = (i + 1) % n
    side = np.vstack([np.column_stack([i, j, n + j]), np.column_stack([i, n + j, n + i])])
    caps = np.vstack([np.column_stack([np.full(n, 2 * n), j, i]),
                      np.column_stack([np.full(n, 2 * n + 1), n + i, n + j])])
    return v, np.vstack([side, caps])
