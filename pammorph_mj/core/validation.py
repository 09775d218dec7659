"""Small helpers that validate parameters and name the offending field.

Every data file of the project is read through :func:`build`, so a misspelt key, a missing key
or a value outside its range fails with a message that names the field and the allowed range.
"""

from __future__ import annotations

import dataclasses
import math
import tomllib
from pathlib import Path
from typing import Any, Mapping

import numpy as np

from pammorph_mj.core.errors import ParameterError
from pammorph_mj.core import overrides
from pammorph_mj.core.inputs import Bool, Num, Str


def check_range(name: str, value, lo=-math.inf, hi=math.inf, *, lo_open=False, hi_open=False):
    """Raises ParameterError unless every element of ``value`` lies in [lo, hi].

    Args:
      name: the field name, as the user would write it (``supply_psig``).
      value: scalar or array.
      lo, hi: bounds; ``lo_open``/``hi_open`` exclude the bound itself.
    Returns:
      ``value`` unchanged, so the call can be used inline.
    """
    try:
        raw = np.asarray(value)
    except (TypeError, ValueError):   # ragged lists
        raise ParameterError(f"{name}={value!r} is not a number or an array of numbers") from None
    if raw.dtype.kind not in "iuf":   # a bool, a string or anything else is not a number
        raise ParameterError(f"{name}={value!r} is not a number")
    arr = raw.astype(float)
    if not np.all(np.isfinite(arr)):
        raise ParameterError(f"{name} must be finite, got {value!r}")
    bad_lo = np.any(arr <= lo) if lo_open else np.any(arr < lo)
    bad_hi = np.any(arr >= hi) if hi_open else np.any(arr > hi)
    if bad_lo or bad_hi:
        lb = "(" if lo_open else "["
        hb = ")" if hi_open else "]"
        raise ParameterError(f"{name}={value!r} is outside the allowed range {lb}{lo:g}, {hi:g}{hb}")
    return value


def check_choice(name: str, value, choices):
    """Raises ParameterError unless ``value`` is one of ``choices``."""
    if value not in choices:
        raise ParameterError(f"{name}={value!r} is not one of {sorted(choices)}")
    return value


def build(cls, mapping: Mapping[str, Any], context: str = ""):
    """Constructs the dataclass ``cls`` from ``mapping``, rejecting unknown keys by name.

    Args:
      cls: a dataclass type whose ``__post_init__`` checks ranges.
      mapping: keys and values, e.g. a TOML table.
      context: where the mapping came from (a file and table), used in messages.
    """
    fields = {f.name for f in dataclasses.fields(cls) if f.init}
    where = f" in {context}" if context else ""
    unknown = sorted(set(mapping) - fields)
    if unknown:
        raise ParameterError(f"unknown key {unknown[0]!r}{where}; allowed keys: {sorted(fields)}")
    if not isinstance(mapping, Mapping):
        raise ParameterError(f"{cls.__name__}{where}: expected a table of keys, got {mapping!r}")
    mapping = _typed(cls, mapping, context)
    try:
        return cls(**mapping)
    except ParameterError as exc:  # a range check: name the file and table too
        msg = str(exc)
        if context and context not in msg:
            raise ParameterError(f"{context}: {msg}") from None
        raise
    except (TypeError, ValueError) as exc:  # a required field is missing, or a value of the wrong kind
        raise ParameterError(f"{cls.__name__}{where}: {exc}") from None


_SCALAR_SPECS = {"float": "real", "int": "integer", "bool": "bool", "str": "str"}


def _typed(cls, mapping: Mapping[str, Any], context: str) -> dict:
    """Checks the values of fields annotated ``float``, ``int``, ``bool`` or ``str`` by type
    (a bool is not a number, an int field refuses 7.9, a float must be finite); an int given
    for a float field becomes a float."""
    specs = {"real": Num(), "integer": Num(integer=True), "bool": Bool(), "str": Str()}
    out = dict(mapping)
    for f in dataclasses.fields(cls):
        if f.name not in out:
            continue
        ann = f.type if isinstance(f.type, str) else getattr(f.type, "__name__", "")
        kind = _SCALAR_SPECS.get(ann.strip())
        if kind is not None:
            out[f.name] = specs[kind].check(out[f.name], f.name, context)
    return out


def load_toml(path: Path | str) -> dict:
    """Reads a TOML file, turning a syntax error into a ParameterError naming the file.

    A model data file (``pammorph_mj/data``, ``skin/``) comes back with the active
    ``model.*`` overrides applied and is recorded (:mod:`pammorph_mj.core.overrides`)."""
    path = Path(path)
    try:
        with open(path, "rb") as fh:
            return overrides.apply_to(path, tomllib.load(fh))
    except tomllib.TOMLDecodeError as exc:
        raise ParameterError(f"{path}: {exc}") from None
    except FileNotFoundError:
        raise ParameterError(f"file not found: {path}") from None
