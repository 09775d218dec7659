"""The package's layers run one way: nothing imports what stands above it.

Ranks (lower may not import higher): core < physics, scene < control < models < sim < output
< experiments < the top-level tools (cli, sweep, golden, viewer, look, model_files, compare, describe). Every import statement of every module
is checked, including imports inside functions, so a lazy import cannot hide an upward edge.

Inside a layer the imports form no circle either: the module graph (every import statement,
function-local ones included) has no strongly connected component of more than one module. A
package's ``__init__`` is a module like the others: importing a name it re-exports is an edge
to it, and its own imports are edges to its submodules, so a submodule that imports from its
own package's ``__init__`` closes a circle (as it does at run time). The import of the parent
package that Python performs before every submodule is not an edge (else every re-exporting
``__init__`` would be one).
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


def _modules(package: Path = PACKAGE):
    for path in sorted(package.rglob("*.py")):
        rel = path.relative_to(package.parent).with_suffix("")
        name = ".".join(rel.parts)
        if name.endswith(".__init__"):
            name = name[: -len(".__init__")]
        yield name, path



def _module_of(node: ast.ImportFrom, pkg: str) -> str:
    """The absolute module a ``from ... import`` names (a relative one resolved against ``pkg``)."""
    if node.level:
        base = pkg.split(".")
        base = base[: len(base) - node.level + 1]
        return ".".join(base + ([node.module] if node.module else []))
    return node.module or ""

def _imports(name: str, path: Path):
    """Absolute pammorph_mj modules imported by the file (resolving relative imports)."""
    tree = ast.parse(path.read_text())
    pkg = name if path.name == "__init__.py" else name.rpartition(".")[0]
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            for alias in node.names:
                yield node.lineno, alias.name
        elif isinstance(node, ast.ImportFrom):
            mod = _module_of(node, pkg)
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


# ---------------------------------------------------------------------------------------------
# No circle inside a layer
# ---------------------------------------------------------------------------------------------

def _targets(name: str, path: Path, known: set[str]):
    """(line, module) of every module of ``known`` the file imports: ``from X import a`` is
    ``X.a`` when that is a module, else ``X``; ``import X.Y`` is the deepest known of them."""
    tree = ast.parse(path.read_text())
    pkg = name if path.name == "__init__.py" else name.rpartition(".")[0]
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            mods = [alias.name for alias in node.names]
        elif isinstance(node, ast.ImportFrom):
            mod = _module_of(node, pkg)
            mods = [f"{mod}.{a.name}" if f"{mod}.{a.name}" in known else mod for a in node.names]
        else:
            continue
        for mod in mods:
            while mod not in known and "." in mod:
                mod = mod.rpartition(".")[0]
            if mod in known and mod != name:
                yield node.lineno, mod


def import_graph(modules) -> dict[str, dict[str, int]]:
    """module -> {imported module: line of the first such import}."""
    known = {n for n, _ in modules}
    graph: dict[str, dict[str, int]] = {}
    for name, path in modules:
        edges = graph.setdefault(name, {})
        for lineno, mod in _targets(name, path, known):
            edges.setdefault(mod, lineno)
    return graph


def circles(graph: dict[str, dict[str, int]]) -> list[list[str]]:
    """The strongly connected components of more than one module (Tarjan, iterative)."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    out = []
    for root in sorted(graph):
        if root in index:
            continue
        work = [(root, iter(sorted(graph[root])))]
        index[root] = low[root] = len(index)
        stack.append(root)
        on_stack.add(root)
        while work:
            node, children = work[-1]
            child = next(children, None)
            if child is not None:
                if child not in index:
                    index[child] = low[child] = len(index)
                    stack.append(child)
                    on_stack.add(child)
                    work.append((child, iter(sorted(graph.get(child, {})))))
                elif child in on_stack:
                    low[node] = min(low[node], index[child])
                continue
            work.pop()
            if work:
                low[work[-1][0]] = min(low[work[-1][0]], low[node])
            if low[node] == index[node]:
                comp = []
                while True:
                    top = stack.pop()
                    on_stack.discard(top)
                    comp.append(top)
                    if top == node:
                        break
                if len(comp) > 1:
                    out.append(sorted(comp))
    return out


def _describe(comp: list[str], graph) -> str:
    inside = set(comp)
    edges = [f"  {a} -> {b} (line {graph[a][b]})" for a in comp for b in sorted(graph[a]) if b in inside]
    return "circle " + " <-> ".join(comp) + ":\n" + "\n".join(edges)


def test_no_circle_inside_a_layer():
    graph = import_graph(MODULES)
    found = circles(graph)
    assert not found, "\n".join(_describe(c, graph) for c in found)


def test_the_checker_sees_a_circle(tmp_path):
    """The check itself: a circle held together by a function-local import is caught, and so is
    a submodule importing from its own package's __init__; importing a re-exported name from
    outside the package is no circle."""
    pkg = tmp_path / "fakepkg"
    (pkg / "models").mkdir(parents=True)
    (pkg / "__init__.py").write_text("")
    (pkg / "models" / "__init__.py").write_text("from fakepkg.models.part import f\n")
    (pkg / "models" / "part.py").write_text("def f():\n    from fakepkg.models import apparatus\n")
    (pkg / "models" / "apparatus.py").write_text("from fakepkg.models import part\n")
    (pkg / "models" / "law.py").write_text("from fakepkg.models import f\n")
    (pkg / "user.py").write_text("from fakepkg.models import f\n")
    graph = import_graph(list(_modules(pkg)))
    assert circles(graph) == [["fakepkg.models.apparatus", "fakepkg.models.part"]]
    (pkg / "models" / "part.py").write_text("from fakepkg.models import law\n")
    graph = import_graph(list(_modules(pkg)))
    assert circles(graph) == [["fakepkg.models", "fakepkg.models.law", "fakepkg.models.part"]]
    (pkg / "models" / "law.py").write_text("import numpy\n")
    assert circles(import_graph(list(_modules(pkg)))) == []


#: the models that build an apparatus (they may import the parts, and the cell the x-frame)
APPARATUS = {"pammorph_mj.models.cell", "pammorph_mj.models.spta", "pammorph_mj.models.xframe"}


def test_parts_import_no_apparatus():
    """The actuator line, the skin's pieces and the skin sample are parts: none imports an apparatus."""
    graph = import_graph(MODULES)
    parts = [n for n in graph if n.startswith("pammorph_mj.models.") and n not in APPARATUS
             and n != "pammorph_mj.models.parameters"]   # the namespace of every data file's loaders
    assert "pammorph_mj.models.pam_actuator" in parts
    bad = [f"{n} -> {m} (line {graph[n][m]})" for n in parts for m in graph[n] if m in APPARATUS]
    assert not bad, "\n".join(bad)
