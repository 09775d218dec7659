"""The package's layers run one way: nothing imports what stands above it.

Ranks (lower may not import higher): core < physics, scene < control < models < sim < output
< experiments < the top-level tools (cli, sweep, golden, viewer, look, model_files, compare, describe). Every import statement of every module
is checked, including imports inside functions, so a lazy import cannot hide an upward edge.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

import pammorph_mj

PACKAGE = Path(pammorph_mj.__file__).resolve().parent

RANK = {
    "core": 0,
    "physics": 1,
    "scene": 1,
    "control": 2,
    "models": 3,
    "sim": 4,
    "output": 5,
    "experiments": 6,
    "cli": 7, "sweep": 7, "golden": 7, "viewer": 7, "look": 7, "model_files": 7, "compare": 7, "describe": 7, "__init__": 7,
}


def _layer(module: str) -> str:
    """'pammorph_mj.models.cell' -> 'models'; 'pammorph_mj' -> '__init__'."""
    parts = module.split(".")
    return parts[1] if len(parts) > 1 else "__init__"


def _modules():
    for path in sorted(PACKAGE.rglob("*.py")):
        rel = path.relative_to(PACKAGE.parent).with_suffix("")
        name = ".".join(rel.parts)
        if name.endswith(".__init__"):
            name = name[: -len(".__init__")]
        yield name, path


def _imports(name: str, path: Path):
    """Absolute pammorph_mj modules imported by the file (resolving relative imports)."""
    tree = ast.parse(path.read_text())
    pkg = name if path.name == "__init__.py" else name.rpartition(".")[0]
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            for alias in node.names:
                yield node.lineno, alias.name
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = pkg.split(".")
                base = base[: len(base) - node.level + 1]
                mod = ".".join(base + ([node.module] if node.module else []))
            else:
                mod = node.module or ""
            if mod == "pammorph_mj":  # from pammorph_mj import x: x is the module
                for alias in node.names:
                    yield node.lineno, f"pammorph_mj.{alias.name}"
            else:
                yield node.lineno, mod


MODULES = list(_modules())


def test_every_module_has_a_layer():
    unknown = sorted({_layer(n) for n, _ in MODULES} - set(RANK))
    assert not unknown, f"modules outside every layer: {unknown}; give them a rank in RANK"


@pytest.mark.parametrize("name,path", MODULES, ids=[n for n, _ in MODULES])
def test_no_import_runs_up_the_layers(name, path):
    own = RANK[_layer(name)]
    bad = []
    for lineno, mod in _imports(name, path):
        if not mod.startswith("pammorph_mj"):
            continue
        layer = _layer(mod)
        if layer not in RANK:
            bad.append(f"{path.name}:{lineno} imports {mod} (no layer)")
        elif RANK[layer] > own:
            bad.append(f"{path.name}:{lineno} imports {mod} ({layer}, rank {RANK[layer]}) from "
                       f"{_layer(name)} (rank {own})")
    assert not bad, "\n".join(bad)


def test_the_checker_sees_an_upward_import(tmp_path):
    """The check itself: a physics module importing the output layer is caught."""
    f = tmp_path / "bad.py"
    f.write_text("def f():\n    from pammorph_mj.output import recording\n")
    found = [m for _, m in _imports("pammorph_mj.physics.bad", f)]
    assert found == ["pammorph_mj.output"]
    assert RANK[_layer(found[0])] > RANK["physics"]


def test_only_output_imports_rerun_and_matplotlib():
    bad = []
    for name, path in MODULES:
        if _layer(name) == "output":
            continue
        for lineno, mod in _imports(name, path):
            if mod.split(".")[0] in ("rerun", "matplotlib"):
                bad.append(f"{name}:{lineno} imports {mod}")
    assert not bad, "\n".join(bad)
