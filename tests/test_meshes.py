"""Scene meshes: closed, outward-facing, right volume (divergence theorem)."""

import math

import numpy as np
import pytest

from pammorph_mj.scene.meshes import box_mesh, cylinder_mesh


def _signed_volume(v, t):
    a, b, c = v[t[:, 0]], v[t[:, 1]], v[t[:, 2]]
    return float(np.einsum("ij,ij->i", a, np.cross(b, c)).sum() / 6.0)


def _edges_shared_twice(t):
    edges = {}
    for tri in t:
        for k in range(3):
            e = tuple(sorted((tri[k], tri[(k + 1) % 3])))
            edges[e] = edges.get(e, 0) + 1
    return all(n == 2 for n in edges.values())


def test_box_is_closed_outward_with_its_volume():
    v, t = box_mesh((0.1, 0.2, 0.3))
    assert _edges_shared_twice(t)
    assert _signed_volume(v, t) == pytest.approx(8 * 0.1 * 0.2 * 0.3, rel=1e-12)   # > 0: outward


def test_cylinder_is_closed_outward_and_converges_to_pi_r2_h():
    v, t = cylinder_mesh(0.01, 0.05, n=256)
    assert _edges_shared_twice(t)
    assert _signed_volume(v, t) == pytest.approx(math.pi * 0.01**2 * 0.1, rel=1e-3)
