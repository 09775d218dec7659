"""``runs/index.md``: one markdown page over every experiment's outputs, for ``pammorph run all``.

For each experiment of the catalogue, in catalogue order, the page has a section with the thesis
figures it reproduces (the definition's ``thesis`` and ``title``), its PNG plots embedded by
relative link, its key figures from ``summary.json``, its ``notes`` (where the experiments say how
ours differs from the thesis), and links to its rerun recording and CSV tables. An experiment
without ``runs/<id>/summary.json`` is listed as not run. Sweep folders ``runs/sweep-<id>/`` with a
``sweep.csv`` are linked at the end. When ``runs/report.rrd`` (every experiment in one rerun
recording, :class:`pammorph_mj.output.blueprints.ReportRecording`) is there, the page links it.

Figures shown: numbers, booleans and short strings; dicts as nested lists when they hold at most
:data:`MAX_DICT_LEAVES` values; lists of numbers of at most :data:`MAX_LIST` items inline; lists
of dicts (and dicts of dicts) of at most :data:`MAX_TABLE_ROWS` rows as a markdown table; anything longer is named
with its size and left to ``summary.json``. The page carries no time stamp, so the same runs give
the same page.
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any, Mapping
from urllib.parse import quote

MAX_DICT_LEAVES = 40
MAX_LIST = 10
MAX_TABLE_ROWS = 12
MAX_TABLE_COLS = 8
INDEX = "index.md"
_SKIP = {"experiment", "notes"}


def _fmt(value) -> str:
    if value is None:
        return "n/a"
    if isinstance(value, bool):
        return "yes" if value else "no"
    if isinstance(value, int):
        return str(value)
    if isinstance(value, float):
        if not math.isfinite(value):
            return "n/a"
        if value == 0.0:
            return "0"
        if 1e-3 <= abs(value) < 1e5:
            return f"{value:.4g}"
        return f"{value:.3e}"
    return str(value)


def _cell(value) -> str:
    text = _fmt(value) if not isinstance(value, (list, dict)) else json.dumps(value)
    return text.replace("|", "\\|").replace("\n", " ")


def _is_scalar(value) -> bool:
    return value is None or isinstance(value, (bool, int, float, str))


def _leaves(value) -> int:
    if isinstance(value, Mapping):
        return sum(_leaves(v) for v in value.values())
    if isinstance(value, list):
        return sum(_leaves(v) for v in value) or 1
    return 1


def _link(target: str) -> str:
    return quote(target, safe="/-_.~")


def _short(value) -> bool:
    """A table cell: a scalar or a short list of numbers."""
    if isinstance(value, list):
        return len(value) <= 4 and all(_is_scalar(v) and not isinstance(v, str) for v in value)
    return _is_scalar(value)


def _cell_fmt(value) -> str:
    if isinstance(value, list):
        return ", ".join(_fmt(v) for v in value)
    return _cell(value)


def _dict_table(value: Mapping) -> list[str] | None:
    """A dict of dicts of short values as markdown table rows (outer keys as rows), else None."""
    rows = list(value.items())
    if not rows or len(rows) > MAX_TABLE_ROWS or not all(isinstance(v, Mapping) and v for _, v in rows):
        return None
    cols = list(dict.fromkeys(k for _, v in rows for k in v))
    if len(cols) > MAX_TABLE_COLS + 2 or not all(_short(v) for _, r in rows for v in r.values()):
        return None
    out = ["| | " + " | ".join(_cell(c) for c in cols) + " |", "|---|" + "---|" * len(cols)]
    out += ["| " + _cell(k) + " | " + " | ".join(_cell_fmt(r.get(c)) if c in r else "" for c in cols) + " |"
            for k, r in rows]
    return out


def _figure_lines(key: str, value, indent: int = 0) -> list[str]:
    pad = "  " * indent
    if _is_scalar(value):
        return [f"{pad}- **{key}**: {_fmt(value)}"]
    if isinstance(value, Mapping):
        if _leaves(value) > MAX_DICT_LEAVES:
            return [f"{pad}- **{key}**: {_leaves(value)} values, see summary.json"]
        table = _dict_table(value)
        if table is not None:
            return [f"{pad}- **{key}**:", ""] + [f"{pad}  {row}" for row in table] + [""]
        lines = [f"{pad}- **{key}**:"]
        for k, v in value.items():
            lines += _figure_lines(str(k), v, indent + 1)
        return lines
    if isinstance(value, list):
        if all(_is_scalar(v) and not isinstance(v, str) for v in value):
            if len(value) <= MAX_LIST:
                return [f"{pad}- **{key}**: [{', '.join(_fmt(v) for v in value)}]"]
            return [f"{pad}- **{key}**: list of {len(value)} values, see summary.json"]
        if value and all(isinstance(v, Mapping) for v in value):
            cols = list(dict.fromkeys(k for row in value for k in row))
            small = all(_is_scalar(row.get(c)) for row in value for c in cols)
            if len(value) <= MAX_TABLE_ROWS and len(cols) <= MAX_TABLE_COLS and small:
                lines = [f"{pad}- **{key}**:", "", "  | " + " | ".join(cols) + " |",
                         "  |" + "---|" * len(cols)]
                lines += ["  | " + " | ".join(_cell(row.get(c)) for c in cols) + " |" for row in value]
                return lines + [""]
            return [f"{pad}- **{key}**: {len(value)} entries, see summary.json"]
        if len(value) <= MAX_LIST and all(_is_scalar(v) for v in value):
            return [f"{pad}- **{key}**: {', '.join(_fmt(v) for v in value)}"]
        return [f"{pad}- **{key}**: {len(value)} entries, see summary.json"]
    return [f"{pad}- **{key}**: {_cell(value)}"]


def summary_markdown(summary: Mapping[str, Any]) -> list[str]:
    """The key-figure lines of one ``summary.json`` (``experiment`` and ``notes`` left out)."""
    lines: list[str] = []
    for key, value in summary.items():
        if key in _SKIP:
            continue
        lines += _figure_lines(str(key), value)
    return lines


def _section(exp, run_dir: Path, runs_dir: Path) -> tuple[list[str], bool]:
    lines = [f"## {exp.id}", "", f"**Thesis:** {exp.thesis}. {exp.title}", ""]
    summary_path = run_dir / "summary.json"
    if not summary_path.is_file():
        return lines + ["*Not run: no summary.json in* `" + run_dir.name + "/`.", ""], False
    rel = run_dir.relative_to(runs_dir).as_posix()
    try:
        summary = json.loads(summary_path.read_text())
    except json.JSONDecodeError as exc:
        return lines + [f"*summary.json is unreadable ({exc}).*", ""], False
    if not isinstance(summary, dict):
        summary = {"summary": summary}
    for png in sorted(run_dir.glob("*.png")):
        lines += [f"![{exp.id}: {png.stem}]({_link(f'{rel}/{png.name}')})", ""]
    figures = summary_markdown(summary)
    if figures:
        lines += ["### Key figures", ""] + figures + [""]
    notes = summary.get("notes") or []
    if isinstance(notes, str):
        notes = [notes]
    if notes:
        lines += ["### Notes: where this model differs from the thesis", ""]
        lines += [f"- {str(n).strip()}" for n in notes] + [""]
    outputs = []
    rrd = run_dir / "recording.rrd"
    if rrd.is_file():
        outputs.append(f"[recording.rrd]({_link(f'{rel}/recording.rrd')}) (open with `rerun {rel}/recording.rrd`)")
    outputs += [f"[{c.name}]({_link(f'{rel}/{c.name}')})" for c in sorted(run_dir.glob("*.csv"))]
    outputs.append(f"[summary.json]({_link(f'{rel}/summary.json')})")
    lines += ["**Outputs:** " + ", ".join(outputs), ""]
    return lines, True


def write_report(catalogue: dict, runs_dir: Path | str = "runs") -> Path:
    """Writes ``<runs_dir>/index.md`` over the experiments run into ``<runs_dir>/<id>/``.

    Args:
      catalogue: experiment id -> definition, as :func:`pammorph_mj.experiments.catalogue`
        returns it (passed in: the output layer does not import the experiments above it).
      runs_dir: the folder ``pammorph run all`` wrote into.
    Returns:
      The path of ``index.md``. Experiments not run are listed as such, never an error.
    """
    runs_dir = Path(runs_dir)
    runs_dir.mkdir(parents=True, exist_ok=True)
    cat = catalogue
    body: list[str] = []
    done, missing = [], []
    for exp in cat.values():
        lines, ok = _section(exp, runs_dir / exp.id, runs_dir)
        body += lines
        (done if ok else missing).append(exp.id)

    head = ["# pammorph_mj: experiment report", "",
            f"{len(done)} of {len(cat)} experiments have results in this folder.", ""]
    head += ["| experiment | thesis | results |", "|---|---|---|"]
    for exp in cat.values():
        state = f"[section](#{exp.id})" if exp.id in done else "**missing**"
        head.append(f"| {exp.id} | {_cell(exp.thesis)} | {state} |")
    head.append("")
    if missing:
        head += ["Missing (not run): " + ", ".join(missing), ""]
    if (runs_dir / "report.rrd").is_file():
        head += ["Browse every experiment in one recording, one tab each: "
                 f"[report.rrd](report.rrd) (open with `rerun {(runs_dir / 'report.rrd').as_posix()}`).", ""]

    tail: list[str] = []
    sweeps = sorted(p for p in runs_dir.glob("sweep-*/sweep.csv"))
    if sweeps:
        tail += ["## Parameter sweeps", ""]
        for csv_path in sweeps:
            rel = csv_path.parent.relative_to(runs_dir).as_posix()
            n_rows = max(0, len(csv_path.read_text().splitlines()) - 1)
            links = [f"[sweep.csv]({_link(f'{rel}/sweep.csv')})"]
            if (csv_path.parent / "sweep.parquet").is_file():
                links.append(f"[sweep.parquet]({_link(f'{rel}/sweep.parquet')})")
            tail.append(f"- {rel}: {n_rows} points, " + ", ".join(links))
        tail.append("")
    path = runs_dir / INDEX
    path.write_text("\n".join(head + body + tail).rstrip("\n") + "\n")
    return path
