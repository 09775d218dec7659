"""No experiment imports another: what two experiments share lives in a lower layer.

The modules of ``pammorph_mj/experiments`` may import the package itself (the catalogue, which
runs an experiment by its id) and :mod:`pammorph_mj.experiments.schemas` (the parameter
schemas), and nothing else of the experiments package. Every import statement is checked,
including imports inside functions.
"""

from __future__ import annotations

from pathlib import Path

import pytest

import pammorph_mj
from test_layers import _modules, _targets   # the layers check's import resolution, reused

EXPERIMENTS = Path(pammorph_mj.__file__).resolve().parent / "experiments"
PACKAGE = "pammorph_mj.experiments"
SHARED = {PACKAGE, f"{PACKAGE}.schemas"}     # the catalogue and the schemas
KNOWN = {name for name, _ in _modules()}


def experiment_imports(path: Path):
    """(line, module) of every package module the file imports, as the layers check resolves
    them (``from X import a`` is ``X.a`` when that is a module; relative imports against the
    experiments package)."""
    return _targets(f"{PACKAGE}.{path.stem}", path, KNOWN | {f"{PACKAGE}.{path.stem}"})


def forbidden(path: Path) -> list[str]:
    out = []
    own = f"{PACKAGE}.{path.stem}"
    for lineno, mod in experiment_imports(path):
        if mod.startswith(PACKAGE + ".") and mod not in SHARED and mod != own:
            out.append(f"{path.name}:{lineno} imports {mod}")
    return out


MODULES = sorted(p for p in EXPERIMENTS.glob("*.py") if p.name != "__init__.py")


@pytest.mark.parametrize("path", MODULES, ids=[p.stem for p in MODULES])
def test_no_experiment_imports_another(path):
    bad = forbidden(path)
    assert not bad, "an experiment imports another (move the shared helper to a lower layer):\n" + "\n".join(bad)


@pytest.mark.parametrize("source,caught", [
    ("from pammorph_mj.experiments.fixed_volume import valve_signal\n", True),
    ("def f():\n    from pammorph_mj.experiments import spta_open_loop\n", True),
    ("import pammorph_mj.experiments.cell_static as cs\n", True),
    ("from .fixed_volume import SHAPES\n", True),
    ("from . import cell_static\n", True),
    ("from pammorph_mj import experiments\n", False),
    ("from pammorph_mj.experiments import schemas\n", False),
    ("from pammorph_mj.experiments.schemas import SHAPES\n", False),
    ("from pammorph_mj.control.signals import valve_signal\n", False),
])
def test_the_checker_sees_an_experiment_import(tmp_path, source, caught):
    f = tmp_path / "some_experiment.py"
    f.write_text(source)
    assert bool(forbidden(f)) == caught
