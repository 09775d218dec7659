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

The runner is called as ``run(params: dict, quick: bool) -> ExperimentResult``.
"""

from __future__ import annotations

import dataclasses
import importlib
from pathlib import Path
from typing import Any, Callable

from pammorph_mj.core import resources
from pammorph_mj.core.errors import ParameterError
from pammorph_mj.core.validation import load_toml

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
        """The parameters of the full run, with the quick overrides applied if asked."""
        merged = dict(self.params)
        if quick:
            unknown = sorted(set(self.quick) - set(self.params))
            if unknown:
                raise ParameterError(f"{self.path.name}: [quick] key {unknown[0]!r} is not in [params]")
            merged.update(self.quick)
        return merged

    def load_runner(self) -> Callable[..., Any]:
        module_name, _, func = self.runner.partition(":")
        module = importlib.import_module(module_name)
        return getattr(module, func)

    def run(self, quick: bool = False, overrides: dict[str, Any] | None = None):
        params = self.parameters(quick)
        for key, value in (overrides or {}).items():
            if key not in params:
                raise ParameterError(f"{self.id}: unknown parameter {key!r}; allowed: {sorted(params)}")
            params[key] = value
        return self.load_runner()(params, quick)


def _read(path: Path) -> Experiment:
    raw = load_toml(path)
    unknown = sorted(set(raw) - _KEYS)
    if unknown:
        raise ParameterError(f"{path.name}: unknown key {unknown[0]!r}; allowed: {sorted(_KEYS)}")
    missing = sorted({"id", "title", "thesis", "runner"} - set(raw))
    if missing:
        raise ParameterError(f"{path.name}: missing key {missing[0]!r}")
    if raw["id"] != path.stem:
        raise ParameterError(f"{path.name}: id {raw['id']!r} must equal the file name {path.stem!r}")
    return Experiment(raw["id"], raw["title"], raw["thesis"], raw["runner"],
                      dict(raw.get("params", {})), dict(raw.get("quick", {})), path)


def catalogue() -> dict[str, Experiment]:
    """All experiment definitions, by id, in file-name order."""
    root = resources.data_root("experiments")
    return {p.stem: _read(p) for p in sorted(root.glob("*.toml"))}


def get(experiment_id: str) -> Experiment:
    cat = catalogue()
    if experiment_id not in cat:
        raise ParameterError(f"unknown experiment {experiment_id!r}; known: {', '.join(cat) or 'none'}")
    return cat[experiment_id]
