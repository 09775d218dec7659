"""No experiment imports another: what two experiments share lives in a lower layer.

The modules of ``pammorph_mj/experiments`` may import the package itself (the catalogue, which
runs an experiment by its id) and :mod:`pammorph_mj.experiments.schemas` (the parameter
schemas), and nothing else of the experiments package. Every import statement is checked,
including imports inside functions.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

import pammorph_mj

EXPERIMENTS = Path(pammorph_mj.__file__).resolve().parent / "experiments"
PACKAGE = "pammorph_mj.experiments"
SHARED = {PACKAGE, f"{PACKAGE}.schemas"}     # the catalogue and the schemas


def experiment_imports(path: Path):
    """(line, module) of every pammorph_mj.experiments module the file imports; relative
    imports resolved against the experiments package."""
    tree = ast.parse(path.read_text())
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            for alias in node.names:
                yield node.lineno, alias.name
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = PACKAGE.split(".")[: 2 - node.level + 1] if node.level <= 2 else []
                mod = ".".join(base + ([node.module] if node.module else []))
            else:
                mod = node.module or ""
            if mod in ("pammorph_mj", PACKAGE):   # from pammorph_mj(.experiments) import x: x may be a module
                for alias in node.names:
                    sub = f"{mod}.{alias.name}"
                    yield node.lineno, sub if (sub == PACKAGE or mod == PACKAGE) else mod
            else:
                yield node.lineno, mod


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
