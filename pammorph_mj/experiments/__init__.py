"""The experiment catalogue: one TOML definition per thesis test in ``experiments/``.

A definition names its runner and its parameters::

    id = "fixed-volume"
    title = "Fixed 15 in^3 vessel filled and exhausted through the valve"
    thesis = "§2.3.7, Fig. 21-27"
    runner = "pammorph_mj.experiments.fixed_volume:run"

    [params]          # the full experiment
    ...
    [quick]           # overrides of [params] for --quick (tests)
    ...

The runner is called as ``run(params: Parameters, quick: bool) -> ExperimentResult``:
``params`` is a :class:`~pammorph_mj.core.inputs.Parameters` (attribute access, frozen, an
unknown name refused by name) holding exactly the definition's ``[params]`` names, their values
checked against :mod:`pammorph_mj.experiments.schemas` (types, ranges, cross-field rules). A
default is stated once, in the TOML, and a range once, in the schema.

A definition that cannot be read or whose values fail those checks does not break the
catalogue: it is kept as a :class:`BrokenExperiment` that ``pammorph list`` names with its error,
and that refuses to run with the same one-line error.
"""

from __future__ import annotations

import dataclasses
import importlib
import importlib.util
from pathlib import Path
from typing import Any, Callable

from pammorph_mj.core import overrides, resources
from pammorph_mj.core.errors import ParameterError
from pammorph_mj.core.inputs import Parameters
from pammorph_mj.core.validation import load_toml
from pammorph_mj.experiments import schemas
from pammorph_mj.models import parameters as model_parameters

_RUNNER_FORMAT = "package.module:function"

_KEYS = {"id", "title", "thesis", "runner", "params", "quick"}


@dataclasses.dataclass(frozen=True)
class Experiment:
    id: str
    title: str
    thesis: str
    runner: str
    params: dict[str, Any]
    quick: dict[str, Any]
    path: Path

    def parameters(self, quick: bool = False) -> dict[str, Any]:
        """The parameters of the full run, with the quick overrides applied if asked.

        A ``model`` table in ``[params]`` or ``[quick]`` (``model.cell.control.kp_lo_v_m = 150.0``)
        holds model-parameter overrides: they come back as dotted ``model.*`` keys."""
        merged = _flat_model(self.params)
        if quick:
            q = _flat_model(self.quick)
            unknown = sorted(k for k in set(q) - set(merged) if not overrides.is_model_key(k))
            if unknown:
                raise ParameterError(f"{self.path.name}: [quick] key {unknown[0]!r} is not in [params]")
            merged.update(q)
        return merged

    broken = None   # a BrokenExperiment's error message

    def load_runner(self) -> Callable[..., Any]:
        module_name, _, func = self.runner.partition(":")
        try:
            module = importlib.import_module(module_name)
        except ImportError as exc:
            raise ParameterError(f"{self.path.name}: runner {self.runner!r} cannot be imported ({exc})") from None
        fn = getattr(module, func, None)
        if not callable(fn):
            raise ParameterError(f"{self.path.name}: runner {self.runner!r}: {module_name} has no function {func!r}")
        return fn

    def resolve(self, quick: bool = False, user_overrides: dict[str, Any] | None = None,
                option: str = "--set") -> dict[str, Any]:
        """The parameters of a run: definition, [quick], then ``user_overrides``, all checked.

        Raises:
          ParameterError: an unknown key, or a value refused by the schema; the message names
            ``option`` for an overridden key and the definition file for the others.

        Model parameters (``model.FILE.SECTION.KEY``, :mod:`pammorph_mj.core.overrides`) are
        accepted beside the definition's own and checked against the data files; they come
        back in the returned dict, after the experiment's parameters, sorted.
        """
        params, model = overrides.split(self.parameters(quick))
        given = dict(user_overrides or {})
        for key, value in given.items():
            if overrides.is_model_key(key):
                model[key] = value
            elif key not in params:
                raise ParameterError(f"{self.id}: unknown parameter {key!r} ({option}); allowed: {sorted(params)} "
                                     f"or a model parameter model.FILE.SECTION.KEY")
            else:
                params[key] = value

        def origin(key):
            if key in given:
                return f"{self.id} {option}"
            table = "[quick]" if quick and key in self.quick else "[params]"
            return f"{self.path.name} {table}"
        out = schemas.schema(self.id).validate(params, self.params, origin, overridden=set(given))
        where = option if any(overrides.is_model_key(k) for k in given) else f"{self.path.name} [model]"
        out.update(model_parameters.check(model, where))
        with overrides.applied(model):
            for check in schemas.MODEL_RULES.get(self.id, ()):
                check(out, origin)
        return out

    def typed(self, params: dict[str, Any]) -> Parameters:
        """The runner's parameter object of resolved ``params`` (their ``model.*`` keys aside):
        the definition's own names, each value as the schema checked it."""
        exp_params, _ = overrides.split(params)
        names = [k for k in self.params if k != "model"]
        return schemas.schema(self.id).parameters(self.id, exp_params, names)

    def parameter_set(self, quick: bool = False, user_overrides: dict[str, Any] | None = None) -> Parameters:
        """What the runner of ``pammorph run ID [--quick] [--set ...]`` receives (no model keys)."""
        return self.typed(self.resolve(quick, user_overrides))

    def call(self, params: dict[str, Any], quick: bool = False, refuse_unused: bool = True):
        """Runs the runner on resolved ``params``: the ``model.*`` keys applied to the data files
        while it runs; the result's summary gets ``model_parameters`` (every model file read,
        after overrides: file stem -> document). A ``model.*`` key the run did not use is
        refused (ParameterError) unless ``refuse_unused`` is False (a caller applying a whole
        design, some of whose keys act elsewhere)."""
        typed = self.typed(params)
        _, model = overrides.split(params)
        runner = self.load_runner()
        with overrides.applied(model) as read:
            result = runner(typed, quick)
        refusal = overrides.unread(self.id, model, read) if refuse_unused else None
        if refusal:
            raise ParameterError(refusal)
        result.summary["model_parameters"] = {stem: read[stem] for stem in sorted(read)}
        if model:
            result.summary["model_overrides"] = dict(model)
        return result

    def run(self, quick: bool = False, overrides: dict[str, Any] | None = None, option: str = "--set"):
        params = self.resolve(quick, overrides, option)
        return self.call(params, quick)


@dataclasses.dataclass(frozen=True)
class BrokenExperiment:
    """A definition that failed to load; listed with its error, refuses to run."""

    id: str
    path: Path
    broken: str
    title: str = "BROKEN"
    thesis: str = ""
    params: dict = dataclasses.field(default_factory=dict)
    quick: dict = dataclasses.field(default_factory=dict)

    def _refuse(self, *args, **kwargs):
        raise ParameterError(f"experiment {self.id!r} is broken: {self.broken}")

    parameters = resolve = typed = parameter_set = call = run = load_runner = _refuse


def _flat_model(table: dict[str, Any]) -> dict[str, Any]:
    """A definition table with its ``model`` sub-table as dotted ``model.*`` keys."""
    out = {k: v for k, v in table.items() if k != "model"}
    if isinstance(table.get("model"), dict):
        out.update(overrides.flatten(table["model"], "model"))
    return out


def _read(path: Path) -> Experiment:
    raw = load_toml(path)
    unknown = sorted(set(raw) - _KEYS)
    if unknown:
        raise ParameterError(f"{path.name}: unknown key {unknown[0]!r}; allowed: {sorted(_KEYS)}")
    missing = sorted({"id", "title", "thesis", "runner"} - set(raw))
    if missing:
        raise ParameterError(f"{path.name}: missing key {missing[0]!r}")
    for key in ("id", "title", "thesis", "runner"):
        if not isinstance(raw[key], str) or not raw[key].strip():
            raise ParameterError(f"{path.name}: {key}={raw[key]!r} must be a non-empty string")
    if raw["id"] != path.stem:
        raise ParameterError(f"{path.name}: id {raw['id']!r} must equal the file name {path.stem!r}")
    module, sep, func = raw["runner"].partition(":")
    if not sep or not module or not func.isidentifier():
        raise ParameterError(f"{path.name}: runner={raw['runner']!r} must look like {_RUNNER_FORMAT!r}")
    try:
        found = importlib.util.find_spec(module) is not None
    except (ImportError, ValueError):
        found = False
    if not found:
        raise ParameterError(f"{path.name}: runner={raw['runner']!r}: no module {module!r}")
    for table in ("params", "quick"):
        if not isinstance(raw.get(table, {}), dict):
            raise ParameterError(f"{path.name}: {table} must be a table [{table}]")
    exp = Experiment(raw["id"], raw["title"], raw["thesis"], raw["runner"],
                     dict(raw.get("params", {})), dict(raw.get("quick", {})), path)
    exp.resolve(False)   # the definition's own values pass the schema (full and quick)
    if exp.quick:
        exp.resolve(True)
    return exp


def _read_or_broken(path: Path):
    try:
        return _read(path)
    except ParameterError as exc:
        return BrokenExperiment(path.stem, path, str(exc))
    except Exception as exc:  # noqa: BLE001 - one bad file must not hide the others
        return BrokenExperiment(path.stem, path, f"{path.name}: {type(exc).__name__}: {exc}")


def catalogue(include_broken: bool = False) -> dict[str, Experiment]:
    """Experiment definitions, by id, in file-name order (broken ones only if asked)."""
    root = resources.data_root("experiments")
    cat = {p.stem: _read_or_broken(p) for p in sorted(root.glob("*.toml"))}
    return cat if include_broken else {k: v for k, v in cat.items() if v.broken is None}


def get(experiment_id: str) -> Experiment:
    """The definition ``experiment_id``; a broken one raises its error."""
    cat = catalogue(include_broken=True)
    if experiment_id not in cat:
        ok = [k for k, v in cat.items() if v.broken is None]
        raise ParameterError(f"unknown experiment {experiment_id!r}; known: {', '.join(ok) or 'none'}")
    exp = cat[experiment_id]
    if exp.broken is not None:
        exp._refuse()
    return exp
