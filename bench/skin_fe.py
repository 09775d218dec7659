"""Benchmark of the converged static skin model (pammorph_mj/models/skin_fe.py): the default
FE mesh's largest error against the Richardson-extrapolated value over the mesh study's
quantities (skin-out-of-plane's ``mesh_convergence``). A section function for bench/run.py."""

from __future__ import annotations

import time

TARGET_MESH_CONVERGENCE_ERROR = 0.02


def skin_mesh_convergence():
    """The mesh study of skin-out-of-plane (cell skin, 100 %, 9.58 kPa; skin/mujoco.toml [fe_mesh])."""
    from pammorph_mj import experiments
    from pammorph_mj.experiments import skin_out_of_plane as so

    t0 = time.perf_counter()
    conv = so.fe_mesh_convergence(experiments.get("skin-out-of-plane").parameter_set())
    err = conv["max_error"]
    return [{"section": "skin", "what": "converged skin: default FE mesh vs Richardson value, largest over quantities",
             "rows": conv["rows"], "observed_order": conv["observed_order"], "default_error": conv["default_error"],
             "wall_s": time.perf_counter() - t0, "target": TARGET_MESH_CONVERGENCE_ERROR,
             "met": err is not None and err <= TARGET_MESH_CONVERGENCE_ERROR,
             "key": "skin_mesh_convergence_error", "ratio": err, "goal_op": "<="}]
