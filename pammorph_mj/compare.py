"""``pammorph compare RUN_A RUN_B``: what two runs of an experiment differ in.

* The figures: every numeric leaf of the two ``summary.json`` (nested keys joined by ``.``; the
  run's ``provenance``, ``model_parameters``, notes and wall times left out) that differs by more
  than ``--rtol``, with both values and the relative change (B - A) / |A|; figures present in one
  run only; then what the runs' provenance says differs (parameters, quick or full, versions).
* The curves: for every CSV table the two runs share, the columns that differ are drawn over each
  other (A solid, B dashed) against the table's first column (``time_s`` for a time series), one
  figure per table: ``<out>/<table>.png``, and all of them in ``<out>/recording.rrd``, with the
  two runs' tables as CSV and a ``summary.json`` of the differences.
"""

from __future__ import annotations

import json
import math
import sys
from pathlib import Path

import numpy as np

from pammorph_mj.core.errors import ParameterError
from pammorph_mj.output import recording, rundir
from pammorph_mj.output.recording import read_csv
from pammorph_mj.output.results import ExperimentResult, Figure, Line, Panel, Table

SKIP = {"provenance", "model_parameters", "notes", "internal_notes", "wall_time_s", "tuning_wall_s"}
MAX_PANELS = 6          # differing columns drawn per table
MAX_TABLES = 12         # tables overlaid


def _summary_path(run: Path) -> Path:
    run = Path(run)
    path = run if run.suffix == ".json" else run / "summary.json"
    if not path.is_file():
        raise ParameterError(f"compare {run}: no summary.json there (give a run folder such as runs/cell-static)")
    return path


def flatten(doc, prefix: str = "") -> dict:
    """Leaves of a summary: ``a.b.c`` -> value; lists of numbers stay lists."""
    out = {}
    if isinstance(doc, dict):
        for k, v in doc.items():
            if not prefix and k in SKIP:
                continue
            out.update(flatten(v, f"{prefix}.{k}" if prefix else str(k)))
    elif isinstance(doc, list) and doc and all(isinstance(v, dict) for v in doc):
        for i, v in enumerate(doc):
            out.update(flatten(v, f"{prefix}[{i}]"))
    else:
        out[prefix] = doc
    return out


def _num(v):
    return isinstance(v, (int, float)) and not isinstance(v, bool)


def rel_change(a: float, b: float) -> float:
    """(b - a) / |a|; inf when a is 0 and b is not."""
    if a == b:
        return 0.0
    return (b - a) / abs(a) if a != 0 else math.copysign(math.inf, b - a)


def figure_differences(a: dict, b: dict, rtol: float) -> tuple[list, list, list]:
    """(changed [(key, a, b, rel)], only in A [keys], only in B [keys]) of two summaries."""
    fa, fb = flatten(a), flatten(b)
    changed = []
    for key in fa.keys() & fb.keys():
        va, vb = fa[key], fb[key]
        if _num(va) and _num(vb):
            r = rel_change(float(va), float(vb))
            if abs(r) > rtol:
                changed.append((key, va, vb, r))
        elif isinstance(va, list) and isinstance(vb, list) and all(map(_num, va + vb)) and len(va) == len(vb) and va:
            rs = [rel_change(float(x), float(y)) for x, y in zip(va, vb)]
            worst = max(rs, key=abs)
            if abs(worst) > rtol:
                changed.append((key, va, vb, worst))
        elif va != vb:
            changed.append((key, va, vb, None))
    order = list(fa) + [k for k in fb if k not in fa]
    changed.sort(key=lambda c: order.index(c[0]))
    return changed, [k for k in fa if k not in fb], [k for k in fb if k not in fa]


def _short(v, n: int = 40) -> str:
    text = f"{v:.6g}" if _num(v) else json.dumps(v)
    return text if len(text) <= n else text[: n - 1] + "\u2026"


def _provenance_lines(a: dict, b: dict) -> list[str]:
    pa, pb = a.get("provenance") or {}, b.get("provenance") or {}
    lines = []
    for key in ("quick", "package_version", "git_commit", "mujoco_version", "python_version"):
        if pa.get(key) != pb.get(key):
            lines.append(f"  {key}: {pa.get(key)} -> {pb.get(key)}")
    ka, kb = pa.get("parameters") or {}, pb.get("parameters") or {}
    for key in list(ka) + [k for k in kb if k not in ka]:
        if ka.get(key) != kb.get(key):
            lines.append(f"  parameter {key}: {_short(ka.get(key))} -> {_short(kb.get(key))}")
    return lines


def _read(path: Path) -> dict[str, np.ndarray]:
    return read_csv(path)


def overlay_result(run_a: Path, run_b: Path, label_a: str, label_b: str, rtol: float, summary: dict):
    """An ExperimentResult drawing the differing columns of the CSV tables both runs have."""
    tables, figures = [], []
    common = sorted({p.name for p in Path(run_a).glob("*.csv")} & {p.name for p in Path(run_b).glob("*.csv")})
    for name in common[:MAX_TABLES]:
        try:
            ca, cb = _read(Path(run_a) / name), _read(Path(run_b) / name)
        except (OSError, ValueError):
            continue
        if not ca or not cb:
            continue
        x = "time_s" if "time_s" in ca and "time_s" in cb else next(iter(ca))
        if x not in cb:
            continue
        cols = [c for c in ca if c != x and c in cb and not (len(ca[c]) == len(cb[c]) and np.allclose(
            ca[c], cb[c], rtol=rtol, atol=0.0, equal_nan=True))][:MAX_PANELS]
        if not cols:
            continue
        stem = "".join(ch if ch.isalnum() or ch in "_-" else "_" for ch in Path(name).stem)
        ta, tb = f"a_{stem}", f"b_{stem}"
        tables += [Table(ta, {k: v for k, v in ca.items() if k in [x, *cols]}),
                   Table(tb, {k: v for k, v in cb.items() if k in [x, *cols]})]
        panels = tuple(Panel(c, x, c, (Line(ta, x, c, label_a, "-"), Line(tb, x, c, label_b, "--")))
                       for c in cols)
        figures.append(Figure(stem, f"{stem}: {label_a} (solid) vs {label_b} (dashed)", panels,
                              ncols=1 if len(panels) == 1 else 2))
    return ExperimentResult(f"compare-{summary.get('experiment', 'runs')}", tables, figures, summary)


def main_compare(args) -> int:
    pa, pb = _summary_path(args.run_a), _summary_path(args.run_b)
    try:
        a, b = json.loads(pa.read_text()), json.loads(pb.read_text())
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise ParameterError(f"compare: cannot read a summary.json ({exc})") from None
    if not (0.0 <= args.rtol < 1.0):
        raise ParameterError(f"compare --rtol {args.rtol!r}: allowed: a number in [0, 1)")
    if a.get("experiment") != b.get("experiment"):
        print(f"compare: note: different experiments ({a.get('experiment')} vs {b.get('experiment')})")
    la, lb = pa.parent.name or "A", pb.parent.name or "B"
    if la == lb:
        la, lb = f"A ({la})", f"B ({lb})"
    changed, only_a, only_b = figure_differences(a, b, args.rtol)
    print(f"compare {pa.parent} (A) with {pb.parent} (B): {len(changed)} figures differ, "
          f"{len(only_a)} only in A, {len(only_b)} only in B")
    w = max([len(c[0]) for c in changed] + [6])
    for key, va, vb, r in changed:
        rel = "" if r is None else (f"{100 * r:+.3g} %" if math.isfinite(r) else "from 0")
        print(f"  {key:{w}s}  {_short(va, 24):>24s} -> {_short(vb, 24):<24s} {rel}")
    for key in only_a:
        print(f"  only in A: {key}")
    for key in only_b:
        print(f"  only in B: {key}")
    prov = _provenance_lines(a, b)
    if prov:
        print("what the runs were given differs in:")
        print("\n".join(prov))
    out = args.out or Path("runs") / f"compare-{pa.parent.name}-vs-{pb.parent.name}"
    summary = {"experiment": a.get("experiment"), "run_a": str(pa.parent), "run_b": str(pb.parent),
               "rtol": args.rtol, "complete": True,
               "changed": [{"figure": k, "a": va, "b": vb, "relative_change": r} for k, va, vb, r in changed],
               "only_in_a": only_a, "only_in_b": only_b}
    result = overlay_result(pa.parent, pb.parent, la, lb, args.rtol, summary)
    with rundir.OutputFolder(out) as folder:
        recording.write_all(result, folder.tmp)
        folder.commit()
    print(f"compare: {len(result.figures)} overlay figures, recording.rrd in {folder.out}")
    sys.stdout.flush()
    return 0
