"""``make bench``: step costs of the pneumatic stack and the MuJoCo models, written to
``bench/results.json`` and printed as a table. Benchmarks measure; they assert nothing.

Run: ``python -m bench.run``.
"""

from __future__ import annotations

import json
import platform
import time
from pathlib import Path

import numpy as np


def _per_call(fn, n_calls: int, repeats: int = 3) -> float:
    best = np.inf
    for _ in range(repeats):
        t0 = time.perf_counter()
        for _ in range(n_calls):
            fn()
        best = min(best, (time.perf_counter() - t0) / n_calls)
    return best


def pneumatic_line(n_batch: int, loss_model: str, steps: int = 400) -> float:
    from pammorph_mj import pneumatics as pn
    from pammorph_mj.units import in3_to_m3, in_to_m, psig_to_pa
    prm = pn.load_params()
    line = pn.PneumaticLine(prm, pn.default_tube(in_to_m(24), loss_model), pn.Supply(psig_to_pa(90)), 5e-5, n=n_batch)
    vol = in3_to_m3(15.0)
    line.reset(volume0_m3=vol)
    u = np.full(n_batch, 2.0)
    return _per_call(lambda: line.step(u, vol), steps)


def mujoco_step(model_name: str, steps: int = 2000) -> float:
    import mujoco
    from pammorph_mj import resources
    model = mujoco.MjModel.from_xml_path(str(resources.data_path("mjcf", model_name, "scene.xml")))
    data = mujoco.MjData(model)
    return _per_call(lambda: mujoco.mj_step(model, data), steps)


def main() -> int:
    rows = []
    for loss in ("none", "fv7", "fv13"):
        for n in (1, 16, 64):
            cost = pneumatic_line(n, loss)
            rows.append({"what": f"pneumatic line step, 24 in tube, {loss}", "n": n,
                         "per_step_us": cost * 1e6, "per_sim_step_us": cost / n * 1e6})
    for name in ("spta", "xframe"):
        try:
            cost = mujoco_step(name)
        except Exception as exc:  # a model that is not there yet is reported, not fatal
            rows.append({"what": f"mj_step {name}", "error": str(exc)})
            continue
        rows.append({"what": f"bare mj_step {name}", "n": 1, "per_step_us": cost * 1e6, "per_sim_step_us": cost * 1e6})
    out = {"machine": platform.platform(), "python": platform.python_version(), "rows": rows}
    path = Path(__file__).resolve().parent / "results.json"
    path.write_text(json.dumps(out, indent=2) + "\n")
    print(f"{'benchmark':52s} {'N':>4s} {'us/step':>10s} {'us/sim-step':>12s}")
    for r in rows:
        if "error" in r:
            print(f"{r['what']:52s} error: {r['error']}")
        else:
            print(f"{r['what']:52s} {r['n']:4d} {r['per_step_us']:10.1f} {r['per_sim_step_us']:12.2f}")
    print(f"written to {path}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
