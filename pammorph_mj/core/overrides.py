"""Model-parameter overrides: ``model.FILE.SECTION.KEY = VALUE`` applied where data files are read.

The model data files (``pammorph_mj/data/*.toml`` and ``skin/*.toml``) are read only through
:func:`pammorph_mj.core.validation.load_toml`. Inside :func:`applied`, that function returns each
such file's document with the active overrides written into it, and records the document (after
overrides) of every model file read: that record is a run's ``model_parameters``. The
dataclass loaders that build on the documents validate the overridden values exactly as they
validate the files' own values, so a refused value names the file, section and key.

Names: ``model.<file stem>.<table>[.<subtable>...].<key>``, the file stem one of
:func:`model_files` (``cell``, ``xframe``, ``pneumatics``, ..., ``skins``, ``materials``); the
dotted path after it is the key's TOML path inside the file (``model.xframe.pam.geometry.braid_angle_deg``).
Only keys that the file defines can be overridden; a value must have the type of the file's
value (an integer key refuses 7.5, a real key takes 7).

Loaders cached across calls use :func:`cached`, which keys on the active overrides and replays
the record of the files the first call read.
"""

from __future__ import annotations

import contextlib
import contextvars
import copy
import functools
import json
import tomllib
from pathlib import Path
from typing import Any, Iterator, Mapping

from pammorph_mj.core import resources
from pammorph_mj.core.errors import ParameterError
from pammorph_mj.core import inputs

PREFIX = "model."
MODEL_FOLDERS = ("data", "skin")     # pammorph_mj/data and the skin/ data folder

# stem -> {path tuple: value}; and the canonical text of it (the cache key)
_ACTIVE: contextvars.ContextVar[tuple[str, dict]] = contextvars.ContextVar("pammorph_model_overrides",
                                                                            default=("{}", {}))
# stem -> document read (after overrides), or None outside a recording
_RECORD: contextvars.ContextVar[dict | None] = contextvars.ContextVar("pammorph_model_record", default=None)


class Record(dict):
    """``{stem: document read}`` of the model files read inside :func:`applied`, and in
    ``marks`` ``{stem: {table or table.key: used}}`` what a model read but declared unused
    (False) or used (True) (:func:`mark`): unused if no model used it."""

    def __init__(self):
        super().__init__()
        self.marks: dict[str, dict[str, bool]] = {}

    def merge(self, other: "Record") -> None:
        self.update(other)
        for stem, sections in other.marks.items():
            for section, used in sections.items():
                _merge_mark(self.marks, stem, section, used)


def _merge_mark(marks: dict, stem: str, section: str, used: bool) -> None:
    mine = marks.setdefault(stem, {})
    mine[section] = mine.get(section, False) or used


def _file_value(path: Path | None, keys: list[str]):
    """The value at ``keys`` in the model file ``path`` (as read, no overrides), or a sentinel."""
    missing = object()
    if path is None:
        return missing
    node: Any = _raw(path)
    for part in keys:
        if not isinstance(node, Mapping) or part not in node:
            return missing
        node = node[part]
    return node


def mark(stem: str, section: str, used: bool) -> None:
    """Declares, for the run being recorded, that a model read ``section`` (a table, or a dotted
    ``table.key``) of the model file ``stem`` without using it (``used=False``: the cell takes
    its own step, not xframe.toml's) or that a model uses it (``used=True``). An override of what
    no model used is refused after the run."""
    record = _RECORD.get()
    if record is not None:
        _merge_mark(record.marks, stem, section, used)


def unread(experiment_id: str, model_overrides: Mapping[str, Any], record: Record) -> str | None:
    """The refusal of the first override that the run did not use (a file it never read, or a
    section or key declared unused by every model that read it), or None. An override that
    restates the file's own value (a ``--model-parameters`` record holds every value of every
    file read) changes nothing and is not refused."""
    files = model_files()
    for key in sorted(model_overrides):
        stem, *path = key[len(PREFIX):].split(".")
        if _file_value(files.get(stem), path) == model_overrides[key]:
            continue
        if stem not in record:
            return f"{experiment_id} does not read model file {stem}: {key} would have no effect"
        marks = record.marks.get(stem, {})
        for depth in range(1, len(path) + 1):
            if marks.get(".".join(path[:depth])) is False:
                what = f"[{'.'.join(path[:depth - 1])}] {path[depth - 1]}" if depth > 1 else f"[{path[0]}]"
                return (f"{experiment_id} does not use {what} of model file {stem} (its model takes that "
                        f"value elsewhere): {key} would have no effect")
    return None


def _folders() -> list[Path]:
    return [resources.package_data("cell.toml").parent, resources.data_root("skin")]


def model_files() -> dict[str, Path]:
    """Every model data file by its stem (data/ first, then skin/); stems are unique."""
    out: dict[str, Path] = {}
    for folder in _folders():
        for path in sorted(folder.glob("*.toml")):
            if path.stem in out:   # pragma: no cover - a packaging mistake
                raise ParameterError(f"model file stem {path.stem!r} is defined twice: {out[path.stem]} and {path}")
            out[path.stem] = path
    return out


def _stem_of(path: Path) -> str | None:
    """The model-file stem of ``path``, or None when it is not one of the project's model files."""
    try:
        resolved = path.resolve()
    except OSError:
        return None
    for folder in _folders():
        if resolved.parent == folder.resolve() and resolved.suffix == ".toml":
            return resolved.stem
    return None


def is_model_key(key: str) -> bool:
    return isinstance(key, str) and key.startswith(PREFIX)


def split(params: Mapping[str, Any]) -> tuple[dict[str, Any], dict[str, Any]]:
    """(experiment parameters, model overrides) of one parameter dict."""
    exp = {k: v for k, v in params.items() if not is_model_key(k)}
    model = {k: v for k, v in params.items() if is_model_key(k)}
    return exp, model


def flatten(table: Mapping[str, Any], prefix: str) -> dict[str, Any]:
    """Leaves of a nested table as dotted keys under ``prefix`` (``prefix.a.b``)."""
    out = {}
    for key, value in table.items():
        name = f"{prefix}.{key}"
        if isinstance(value, Mapping):
            out.update(flatten(value, name))
        else:
            out[name] = value
    return out


def from_model_parameters(model_parameters: Mapping[str, Mapping[str, Any]]) -> dict[str, Any]:
    """The overrides that reproduce a recorded ``model_parameters`` (every leaf of every file)."""
    out = {}
    for stem, doc in model_parameters.items():
        out.update(flatten(doc, f"{PREFIX}{stem}"))
    return out


def _raw(path: Path) -> dict:
    with open(path, "rb") as fh:
        return tomllib.load(fh)


def check(overrides: Mapping[str, Any], option: str = "--set") -> dict[str, Any]:
    """Checks model overrides by name and type against the files; returns them normalised.

    Raises:
      ParameterError: one line naming the option, the file, the section and the key, with the
        allowed files, sections or keys.
    """
    files = model_files()
    out = {}
    for key, value in overrides.items():
        parts = key[len(PREFIX):].split(".") if is_model_key(key) else []
        if len(parts) < 2 or not all(parts):
            raise ParameterError(f"{option} {key}: a model parameter is model.FILE.SECTION.KEY; "
                                 f"files: {', '.join(files)}")
        stem, path = parts[0], parts[1:]
        if stem not in files:
            raise ParameterError(f"{option} {key}: unknown model file {stem!r}; allowed: {', '.join(files)}")
        node: Any = _raw(files[stem])
        where = f"{files[stem].parent.name}/{stem}.toml"
        for depth, part in enumerate(path):
            section = ".".join(path[:depth])
            if not isinstance(node, Mapping) or part not in node:
                inside = f"[{section}]" if section else "(top level)"
                keys = sorted(node) if isinstance(node, Mapping) else []
                what = "section or key" if depth < len(path) - 1 else "key"
                raise ParameterError(f"{option} {key}: {where} {inside} has no {what} {part!r}; "
                                     f"allowed: {', '.join(keys)}")
            node = node[part]
        if isinstance(node, Mapping):
            raise ParameterError(f"{option} {key}: {where} [{'.'.join(path)}] is a table, not a key; "
                                 f"its keys: {', '.join(sorted(node))}")
        section = ".".join(path[:-1])
        out[key] = _spec_like(node).check(value, path[-1], f"{option} {key} ({where} [{section}])")
    return dict(sorted(out.items()))


def _spec_like(existing):
    """The spec of a value that may replace ``existing``: its scalar type, a list of its items'
    scalar type; a list or table of tables only as a list or table (the loader checks inside)."""
    scalar = (bool, int, float, str)
    if isinstance(existing, list):
        kinds = {type(v) for v in existing}
        if existing and all(isinstance(v, scalar) for v in existing) and (len(kinds) == 1 or kinds <= {int, float}):
            first = 0.0 if kinds <= {int, float} and float in kinds else existing[0]
            return inputs.ListOf(inputs.infer(first))
        return inputs.ListOf(inputs.Any_(), min_len=0)
    return inputs.infer(existing)


def _by_file(overrides: Mapping[str, Any]) -> dict[str, dict[tuple[str, ...], Any]]:
    out: dict[str, dict] = {}
    for key, value in overrides.items():
        stem, *path = key[len(PREFIX):].split(".")
        out.setdefault(stem, {})[tuple(path)] = value
    return out


def _canonical(value) -> str:
    return json.dumps(value, sort_keys=True, separators=(",", ":"), default=repr)


@contextlib.contextmanager
def applied(overrides: Mapping[str, Any] | None = None) -> Iterator[dict[str, dict]]:
    """Applies ``overrides`` (checked by :func:`check`) to every model file read inside; yields the
    record ``{stem: document after overrides}`` of the model files read, filled as they are read.

    Nested uses combine (the inner one wins per key) and record into their own dict as well as
    the enclosing one.
    """
    outer_key, outer = _ACTIVE.get()
    merged = {stem: dict(paths) for stem, paths in outer.items()}
    for stem, paths in _by_file(overrides or {}).items():
        merged.setdefault(stem, {}).update(paths)
    key = _canonical({s: {".".join(p): v for p, v in sorted(ps.items())} for s, ps in sorted(merged.items())})
    record = Record()
    outer_record = _RECORD.get()
    t1 = _ACTIVE.set((key, merged))
    t2 = _RECORD.set(record)
    try:
        yield record
    finally:
        _RECORD.reset(t2)
        _ACTIVE.reset(t1)
        if outer_record is not None:
            outer_record.merge(record)


def active() -> dict[str, Any]:
    """The active overrides as ``model.*`` keys (empty outside :func:`applied`)."""
    _, merged = _ACTIVE.get()
    return {f"{PREFIX}{s}." + ".".join(p): v for s, ps in merged.items() for p, v in ps.items()}


def _note(stem: str, doc: dict) -> None:
    record = _RECORD.get()
    if record is not None:
        record[stem] = copy.deepcopy(doc)


def apply_to(path: Path, doc: dict) -> dict:
    """Called by ``load_toml``: ``doc`` with the active overrides of ``path``'s file, recorded."""
    stem = _stem_of(Path(path))
    if stem is None:
        return doc
    _, merged = _ACTIVE.get()
    changes = merged.get(stem)
    if changes:
        doc = copy.deepcopy(doc)
        for parts, value in changes.items():
            node = doc
            for part in parts[:-1]:
                node = node[part]
            node[parts[-1]] = copy.deepcopy(value)
    _note(stem, doc)
    return doc


def cached(fn):
    """``functools.cache`` for loaders of model files: keyed on the arguments and the active
    overrides; a cache hit records the files the first call read, as a fresh call would."""
    store: dict = {}

    @functools.wraps(fn)
    def wrapper(*args, **kwargs):
        key = (_ACTIVE.get()[0], args, tuple(sorted(kwargs.items())))
        hit = store.get(key)
        if hit is None:
            with applied() as reads:
                result = fn(*args, **kwargs)
            hit = store[key] = (result, reads)
        for stem, doc in hit[1].items():
            _note(stem, doc)
        for stem, sections in hit[1].marks.items():
            for section, used in sections.items():
                mark(stem, section, used)
        return hit[0]

    wrapper.cache_clear = store.clear
    return wrapper
