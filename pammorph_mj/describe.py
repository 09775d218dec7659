"""``pammorph show ID`` (and ``pammorph run ID --help``): what an experiment takes.

Every parameter of the definition ``experiments/ID.toml`` with its default, its ``--quick``
value, its unit and its allowed range (from :mod:`pammorph_mj.experiments.schemas`), and the
definition's own comment on it; then the model data files the experiment reads
(:data:`MODEL_FILES`) and the ``model.FILE.SECTION.KEY`` names that override them.
"""

from __future__ import annotations

import json
import re
import textwrap
from pathlib import Path

from pammorph_mj.core import overrides
from pammorph_mj.core.inputs import infer
from pammorph_mj.experiments import schemas

#: The model data files each experiment reads (file stems of pammorph_mj/data/ and skin/), as a
#: run records them in summary.json ``model_parameters`` (tests/test_cli_and_outputs.py checks
#: this table against the quick runs' records).
MODEL_FILES = {
    "aero-loads": ("aero", "cell", "honeycomb", "laminates", "materials", "mujoco", "pneumatics", "skins", "xframe"),
    "cell-design": ("cell", "design", "honeycomb", "laminates", "materials", "mujoco", "pam_spta", "pneumatics",
                    "skins", "spta", "xframe"),
    "cell-dynamic": ("cell", "honeycomb", "laminates", "materials", "mujoco", "pneumatics", "skins", "xframe"),
    "cell-static": ("cell", "honeycomb", "laminates", "materials", "mujoco", "pneumatics", "skins", "xframe"),
    "fixed-volume": ("pneumatics",),
    "fmc-design": ("laminates", "materials"),
    "honeycomb-design": ("honeycomb", "materials"),
    "roll-control": ("aero", "cell", "honeycomb", "laminates", "materials", "mujoco", "pneumatics", "skins", "xframe"),
    "skin-in-plane": ("honeycomb", "laminates", "materials", "mujoco", "skins"),
    "skin-out-of-plane": ("cell", "honeycomb", "laminates", "materials", "mujoco", "skins", "xframe"),
    "span-morphing": ("aero",),
    "spta-closed-loop": ("pam_spta", "pneumatics", "spta", "spta_pneumatics"),
    "spta-open-loop": ("pam_spta", "pneumatics", "spta", "spta_pneumatics"),
    "valve-char": ("pneumatics",),
    "xframe": ("honeycomb", "laminates", "materials", "skins", "xframe"),
}

_SUFFIX_UNITS = (("_v_m_s", "V/(m s)"), ("_v_s_m", "V s/m"), ("_v_m", "V/m"), ("_kpa", "kPa gauge"), ("_psig", "psig"), ("_psi", "psi"), ("_pa", "Pa"), ("_hz", "Hz"),
                 ("_ms", "ms"), ("_s", "s"), ("_mm", "mm"), ("_cm", "cm"), ("_m", "m"), ("_in", "in"),
                 ("_deg", "deg"), ("_n", "N"), ("_v", "V"), ("_pct", "%"), ("_m_s", "m/s"), ("_kg", "kg"))


def unit_of(name: str, spec) -> str:
    """The unit of parameter ``name``: its schema's, else its name's unit suffix, else '-'."""
    unit = getattr(spec, "unit", "") or getattr(getattr(spec, "item", None), "unit", "")
    if unit:
        return unit.split("(")[0].strip() or unit
    for suffix, text in sorted(_SUFFIX_UNITS, key=lambda s: -len(s[0])):
        if name.endswith(suffix):
            return text
    return "-"


def _range(spec) -> str:
    """The allowed values without the unit (the unit's remark in brackets kept)."""
    text = spec.describe()
    unit = getattr(spec, "unit", "")
    if unit and text.endswith(" " + unit):
        text = text[: -len(unit) - 1].rstrip()
        if "(" in unit:
            text += " " + unit[unit.index("("):]
    return text


def toml_comments(path: Path) -> dict[str, str]:
    """``key -> trailing comment`` of the ``[params]`` table of a definition."""
    out, table = {}, None
    for raw in Path(path).read_text().splitlines():
        line = raw.strip()
        m = re.match(r"^\[([^\]]+)\]", line)
        if m:
            table = m.group(1).strip()
            continue
        if table != "params":
            continue
        m = re.match(r"^([A-Za-z0-9_.\"]+)\s*=.*?#\s*(.*)$", line)
        if m and m.group(1).strip('"') not in out:
            out[m.group(1).strip('"')] = m.group(2).strip()
    return out


def _value(v) -> str:
    return json.dumps(v) if not isinstance(v, str) else repr(v)


def parameter_rows(exp) -> list[dict]:
    """One row per parameter: name, default, quick, unit, range, comment."""
    full = exp.parameters(False)
    quick = exp.parameters(True) if exp.quick else dict(full)
    fields = schemas.schema(exp.id).fields
    comments = toml_comments(exp.path)
    rows = []
    for key in list(full) + [k for k in quick if k not in full]:
        default = full[key] if key in full else _model_value(key)
        spec = fields.get(key) or infer(default if default is not None else quick.get(key))
        comment = comments.get(key, "") or ("model parameter; default from its data file" if key not in full else "")
        rows.append({"name": key, "default": default, "quick": quick.get(key, default), "unit": unit_of(key, spec),
                     "range": _range(spec), "comment": comment})
    return rows


def _model_value(key: str):
    """The data file's value of a ``model.FILE.SECTION.KEY`` name (None if it has none)."""
    import tomllib
    parts = key.split(".")[1:]
    path = overrides.model_files().get(parts[0]) if parts else None
    if path is None:
        return None
    with open(path, "rb") as fh:
        node = tomllib.load(fh)
    for part in parts[1:]:
        if not isinstance(node, dict) or part not in node:
            return None
        node = node[part]
    return node


def model_keys(stem: str) -> dict[str, list[str]]:
    """``section -> [key, ...]`` of one model data file (the names after ``model.STEM.``)."""
    import tomllib
    path = overrides.model_files()[stem]
    with open(path, "rb") as fh:
        doc = tomllib.load(fh)
    out: dict[str, list[str]] = {}
    for name in overrides.flatten(doc, ""):
        parts = name.strip(".").split(".")
        out.setdefault(".".join(parts[:-1]) or "(top)", []).append(parts[-1])
    return out


def show(exp, width: int = 100) -> str:
    """The text of ``pammorph show ID``."""
    rows = parameter_rows(exp)
    lines = [f"{exp.id}: {exp.title}", f"thesis: {exp.thesis}", f"definition: {exp.path}", "",
             "parameters (--set NAME=VALUE; --quick uses the quick column):"]
    w_name = max([len(r["name"]) for r in rows] + [4])
    w_def = min(28, max([len(_value(r["default"])) for r in rows] + [7]))
    w_q = min(20, max([len(_value(r["quick"])) for r in rows] + [5]))
    w_unit = min(24, max([len(r["unit"]) for r in rows] + [4]))
    lines.append(f"  {'name':{w_name}s}  {'default':{w_def}s}  {'quick':{w_q}s}  {'unit':{w_unit}s}  range")
    for r in rows:
        q = "=" if r["quick"] == r["default"] else _value(r["quick"])
        lines.append(f"  {r['name']:{w_name}s}  {_value(r['default']):{w_def}s}  {q:{w_q}s}  "
                     f"{r['unit']:{w_unit}s}  {r['range']}")
        if r["comment"]:
            lines += ["      " + t for t in textwrap.wrap(r["comment"], width - 6)]
    lines += ["", "model files it reads (--set model.FILE.SECTION.KEY=VALUE):"]
    files = overrides.model_files()
    for stem in MODEL_FILES.get(exp.id, ()):
        lines.append(f"  {stem} ({files[stem]}):")
        for section, keys in model_keys(stem).items():
            lines += textwrap.wrap(", ".join(keys), width - 8, initial_indent=f"    [{section}] ",
                                   subsequent_indent=" " * 8)
    return "\n".join(lines)
