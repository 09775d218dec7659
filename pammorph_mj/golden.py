"""Golden regression curves: ``python -m pammorph_mj.golden`` rewrites ``tests/golden/*.csv``.

* ``cell_static.csv``: the cell's strain vs PAM pressure (cell-static's rising branch, quick sizes,
  its default converged fe skin, unloaded);
* ``cell_static_loaded.csv``: the same under 9.58 kPa on the fe skin's FMC (strain and
  centre-rib deflection, mm);
* ``xframe_free_extension.csv``: the x-frame's free extension against the linear design skin
  (``experiments.xframe.free_extension``) vs supply pressure, no mechanism loss.

Each file opens with ``#`` comment lines naming the mujoco and numpy versions.
"""

from __future__ import annotations

import sys
from pathlib import Path

import mujoco
import numpy as np

from pammorph_mj import experiments
from pammorph_mj.core import units
from pammorph_mj.experiments import cell_static
from pammorph_mj.experiments import xframe as xf_exp
from pammorph_mj.models import cell, xframe

CELL_PRESSURES_KPA = (70.0, 207.5, 345.0, 482.5, 585.0, 620.0)
XFRAME_PRESSURES_PSIG = (30.0, 60.0, 90.0)
LOAD_KPA = 9.58   # §3.4.2, 200 psf


def cell_static_curve(load_kpa: float = 0.0) -> dict[str, np.ndarray]:
    s = cell_static.sweep(cell.load_params(), np.array(CELL_PRESSURES_KPA), skin_pressure_pa=1e3 * load_kpa)
    up = s["up"] == 1
    out = {"p_gauge_kpa": np.array(CELL_PRESSURES_KPA), "strain": s["strain"][up]}
    if load_kpa > 0.0:
        out["rib_deflection_mm"] = 1e3 * s["rib_deflection_m"][up]
    return out


def cell_static_loaded_curve() -> dict[str, np.ndarray]:
    return cell_static_curve(LOAD_KPA)


def xframe_free_extension_curve() -> dict[str, np.ndarray]:
    p = xframe.load_params()
    # the linear design skin of the xframe experiment: skin_force_full_n (experiments/xframe.toml) at 100 %
    k_skin = experiments.get("xframe").parameter_set().skin_force_full_n / p.geometry.travel_m
    ext = []
    for psig in XFRAME_PRESSURES_PSIG:
        pull, _ = xf_exp.pam_pull_at(units.psig_to_pa(psig))
        fe = xf_exp.free_extension(p, pull, k_skin, 0.5, 0.3, 50.0)
        ext.append(fe["extension_m"] / p.geometry.active_length_start_m)
    return {"p_gauge_psi": np.array(XFRAME_PRESSURES_PSIG), "extension": np.array(ext)}


CURVES = {"cell_static": cell_static_curve, "cell_static_loaded": cell_static_loaded_curve,
          "xframe_free_extension": xframe_free_extension_curve}


def golden_dir() -> Path:
    return Path(__file__).resolve().parent.parent / "tests" / "golden"


def write(name: str, cols: dict[str, np.ndarray], folder: Path) -> Path:
    folder.mkdir(parents=True, exist_ok=True)
    path = folder / f"{name}.csv"
    keys = list(cols)
    lines = [f"# golden curve {name}: regenerate with python -m pammorph_mj.golden",
             f"# mujoco {mujoco.__version__}, numpy {np.__version__}", ",".join(keys)]
    lines += [",".join(f"{cols[k][i]:.9g}" for k in keys) for i in range(len(cols[keys[0]]))]
    path.write_text("\n".join(lines) + "\n")
    return path


def read(name: str, folder: Path | None = None) -> dict[str, np.ndarray]:
    path = (folder or golden_dir()) / f"{name}.csv"
    rows = [l for l in path.read_text().splitlines() if l and not l.startswith("#")]
    keys = rows[0].split(",")
    data = np.array([[float(v) for v in r.split(",")] for r in rows[1:]])
    return {k: data[:, i] for i, k in enumerate(keys)}


def main(argv=None) -> int:
    for name, fn in CURVES.items():
        print(write(name, fn(), golden_dir()))
    return 0


if __name__ == "__main__":
    sys.exit(main())
