"""Runs an experiment from Python, reads its outputs with pandas, sweeps one model parameter.

The x-frame experiment (thesis Fig. 5-7) at three PAM braid angles (``model.xframe.pam.geometry.
braid_angle_deg``, the rest fibre angle of the x-frame's PAMs, 25 deg in ``pammorph_mj/data/xframe.toml``):
each run's CSV tables and ``summary.json`` are loaded into pandas, and the force-vs-displacement
curves and the headline figures are plotted against the angle.

    .venv/bin/python examples/braid_angle_sweep.py [--full] [--out runs/example-braid]

``--quick`` sizes by default (a few seconds a run); ``--full`` runs the full definition.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import matplotlib
import pandas as pd

from pammorph_mj import experiments
from pammorph_mj.output import recording

PARAMETER = "model.xframe.pam.geometry.braid_angle_deg"
ANGLES_DEG = (23.0, 25.0, 27.0)


def run_experiment(exp_id: str, out: Path, quick: bool = True, overrides: dict | None = None) -> Path:
    """Runs ``exp_id`` (as ``pammorph run ID [--quick] --set KEY=VALUE ...`` does) into ``out``."""
    result = experiments.get(exp_id).run(quick=quick, overrides=overrides or {})
    recording.write_all(result, out)
    return out


def load_run(out: Path) -> tuple[dict, dict[str, pd.DataFrame]]:
    """A run folder's summary.json and its CSV tables as DataFrames (by table name)."""
    summary = json.loads((out / "summary.json").read_text())
    tables = {p.stem: pd.read_csv(p) for p in sorted(out.glob("*.csv"))}
    return summary, tables


def sweep(base: Path, quick: bool = True, angles=ANGLES_DEG) -> tuple[pd.DataFrame, pd.DataFrame]:
    """One x-frame run per braid angle: (figures per angle, force curves of every angle)."""
    rows, curves = [], []
    for angle in angles:
        out = run_experiment("xframe", base / f"braid_{angle:g}deg", quick, {PARAMETER: angle})
        summary, tables = load_run(out)
        rows.append({"braid_angle_deg": angle, "blocked_force_n": summary["blocked_force_n"],
                     "max_extension_90psig": summary["max_extension_90psig"],
                     "pam_ideal_free_contraction": summary["pam_ideal_free_contraction"]})
        curve = tables["force_curve"][["displacement_in", "output_force_n"]].copy()
        curve["braid_angle_deg"] = angle
        curves.append(curve)
    return pd.DataFrame(rows), pd.concat(curves, ignore_index=True)


def plot(figures: pd.DataFrame, curves: pd.DataFrame, path: Path) -> Path:
    """Force curves per angle, and the headline figures against the angle."""
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (a, b) = plt.subplots(1, 2, figsize=(11, 4))
    for angle, c in curves.groupby("braid_angle_deg"):
        a.plot(c["displacement_in"], c["output_force_n"], label=f"{angle:g} deg")
    a.set(xlabel="displacement (in)", ylabel="output force at 90 psig (N)", title="x-frame force vs displacement")
    a.legend(title="braid angle", loc="upper right")
    b.plot(figures["braid_angle_deg"], figures["max_extension_90psig"], "o-")
    b.set(xlabel="braid angle (deg)", ylabel="free extension at 90 psig (-)", title="free extension vs braid angle")
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)
    return path


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--full", action="store_true", help="the full definition instead of --quick sizes")
    p.add_argument("--out", type=Path, default=Path("runs/example-braid"))
    args = p.parse_args(argv)
    args.out.mkdir(parents=True, exist_ok=True)
    figures, curves = sweep(args.out, quick=not args.full)
    print(figures.to_string(index=False))
    print(f"plot: {plot(figures, curves, args.out / 'braid_angle_sweep.png')}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
