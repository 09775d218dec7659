"""One parameter style: every runner receives a :class:`~pammorph_mj.core.inputs.Parameters`
built from the schema and the experiment's TOML alone.

* the object holds exactly the definition's ``[params]`` names with the TOML's values (the
  ``[quick]`` ones for a quick run), is frozen, and refuses an unknown name by name;
* changing a default in the TOML (a copy of the definitions) changes what the runner sees, for
  every parameter of every experiment that can take another value;
* ``--set`` on the command line reaches the runner the same way;
* no experiment module restates a default (a class field named after a parameter) or a range
  (``check_range``/``check_choice`` on a parameter's name).
"""

from __future__ import annotations

import ast
import math
import pickle
import shutil
import tomllib
from pathlib import Path

import pytest

import pammorph_mj
from pammorph_mj import cli, experiments
from pammorph_mj.core import resources
from pammorph_mj.core.errors import ParameterError
from pammorph_mj.core.inputs import Num, Parameters, UnknownParameter
from pammorph_mj.experiments import schemas

CATALOGUE = experiments.catalogue()
IDS = sorted(CATALOGUE)


class _Seen(Exception):
    """Raised by the capturing runner: the run stops before any computation."""


def _seen_by_runner(exp, monkeypatch, quick=True, user_overrides=None) -> Parameters:
    """The object ``exp``'s runner receives from ``Experiment.run``."""
    got = []

    def runner(params, quick_flag):
        got.append(params)
        raise _Seen
    monkeypatch.setattr(type(exp), "load_runner", lambda self: runner)
    with pytest.raises(_Seen):
        exp.run(quick=quick, overrides=user_overrides)
    return got[0]


def _toml(exp) -> dict:
    with open(exp.path, "rb") as fh:
        return tomllib.load(fh)


@pytest.mark.parametrize("quick", [False, True], ids=["full", "quick"])
@pytest.mark.parametrize("eid", IDS)
def test_the_runner_receives_the_toml_values_as_a_frozen_typed_object(eid, quick, monkeypatch):
    exp = CATALOGUE[eid]
    p = _seen_by_runner(exp, monkeypatch, quick)
    raw = _toml(exp)
    expected = {k: v for k, v in raw["params"].items() if k != "model"}
    if quick:
        expected.update({k: v for k, v in raw.get("quick", {}).items() if k != "model"})
    assert isinstance(p, Parameters) and p.owner == eid
    assert set(p.names()) == set(expected)
    for name, value in expected.items():
        assert p.as_dict()[name] == value, name
        spec = schemas.schema(eid).fields.get(name)
        if isinstance(spec, Num) and not spec.integer:
            assert isinstance(getattr(p, name), float), name     # the schema's type, not the TOML's spelling
    with pytest.raises(AttributeError, match="frozen"):
        setattr(p, next(iter(expected)), 0)
    with pytest.raises(UnknownParameter, match=f"{eid}: no parameter 'not_a_parameter'"):
        p.not_a_parameter
    assert pickle.loads(pickle.dumps(p)) == p


def _other_value(value, spec):
    """Another value of a parameter that its spec may allow (None if none is tried)."""
    if isinstance(value, bool):
        return not value
    if isinstance(value, (int, float)) and isinstance(spec, Num):
        for cand in ((value + 1, value - 1) if spec.integer else (value * 1.01 + 1e-3, value * 0.99 - 1e-3,
                                                                  0.5 * (value + spec.lo) if math.isfinite(spec.lo)
                                                                  else value - 1.0)):
            try:
                return spec.check(cand, "x", "")
            except ParameterError:
                continue
        return None
    if isinstance(value, list) and value and all(isinstance(v, (int, float)) and not isinstance(v, bool)
                                                 for v in value):
        return value[:-1] if len(value) > 1 else None
    return None


def _changed_definition(folder: Path, exp, key: str, value) -> Path:
    """A copy of ``exp``'s definition with its [params] ``key`` set to ``value``."""
    out, table, done = [], None, False
    for line in exp.path.read_text().splitlines():
        s = line.strip()
        if s.startswith("[") and s.endswith("]"):
            table = s
        if table == "[params]" and not done and "=" in s and s.split("=")[0].strip() == key:
            line = f"{key} = {_toml_value(value)}"
            done = True
        out.append(line)
    assert done, (exp.id, key)
    folder.mkdir(parents=True, exist_ok=True)
    path = folder / exp.path.name
    path.write_text("\n".join(out) + "\n")
    return path


def _toml_value(v) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, list):
        return "[" + ", ".join(_toml_value(x) for x in v) + "]"
    return repr(v)


def _single_line(exp, key) -> bool:
    """Whether ``key = ...`` of [params] is written on one line (a multi-line array is not edited)."""
    text = exp.path.read_text()
    for line in text.splitlines():
        s = line.split("#")[0].strip()
        if s.startswith(f"{key} ") or s.startswith(f"{key}="):
            value = s.partition("=")[2].strip()
            return not (value.startswith("[") and not value.endswith("]"))
    return False


@pytest.mark.parametrize("eid", IDS)
def test_changing_a_toml_default_changes_what_the_runner_sees(eid, tmp_path, monkeypatch):
    """Every parameter written on one line that can take another value: the edited definition's
    runner sees the new value (a value a cross-field rule refuses is refused at loading)."""
    exp = CATALOGUE[eid]
    schema = schemas.schema(eid)
    changed = []
    for key, value in exp.params.items():
        if key == "model" or not _single_line(exp, key):
            continue
        new = _other_value(value, schema.fields.get(key))
        if new is None:
            continue
        try:
            redefined = experiments._read(_changed_definition(tmp_path / key, exp, key, new))
        except ParameterError:
            continue
        p = _seen_by_runner(redefined, monkeypatch, quick=False)
        monkeypatch.undo()
        assert p.as_dict()[key] == new, (key, p.as_dict()[key], new)
        changed.append(key)
    assert changed, f"{eid}: no parameter could be changed"


def test_the_catalogue_reads_the_changed_definition(tmp_path, monkeypatch):
    """The same through ``pammorph run``'s path: the catalogue of an edited definitions folder."""
    root = tmp_path / "experiments"
    shutil.copytree(resources.data_root("experiments"), root)
    _changed_definition(root, CATALOGUE["fmc-design"], "n_angles", 13)
    real = resources.data_root
    monkeypatch.setattr(resources, "data_root", lambda folder: root if folder == "experiments" else real(folder))
    p = _seen_by_runner(experiments.get("fmc-design"), monkeypatch, quick=False)
    assert p.n_angles == 13


def test_set_on_the_command_line_reaches_the_runner(tmp_path, monkeypatch, capsys):
    from pammorph_mj.experiments import fmc_design
    seen = []
    real = fmc_design.run

    def spy(params, quick):
        seen.append(params)
        return real(params, quick)
    monkeypatch.setattr(fmc_design, "run", spy)
    code = cli.main(["run", "fmc-design", "--quick", "--quiet", "--out", str(tmp_path / "o"),
                     "--set", "n_angles=7", "--set", "angle_max_deg=20"])
    assert code == 0
    p = seen[0]
    assert isinstance(p, Parameters) and p.n_angles == 7 and p.angle_max_deg == 20.0
    assert isinstance(p.angle_max_deg, float) and p.fmcs == tuple(CATALOGUE["fmc-design"].params["fmcs"])


def test_a_table_and_a_list_are_frozen_and_serialise_as_json():
    import json
    p = CATALOGUE["fixed-volume"].parameter_set(True)
    with pytest.raises(TypeError, match="frozen"):
        p.flow_amplitudes_v["low"] = 1.0
    assert isinstance(p.freqs_hz, tuple)
    assert json.loads(json.dumps(p.flow_amplitudes_v)) == dict(p.flow_amplitudes_v)
    assert p.as_dict()["freqs_hz"] == list(p.freqs_hz)


def test_a_parameter_set_refuses_a_missing_or_extra_name():
    schema = schemas.schema("fmc-design")
    with pytest.raises(UnknownParameter, match="'n_angles' is missing"):
        schema.parameters("fmc-design", {"laminate": "coupon_00"}, ["laminate", "n_angles"])
    with pytest.raises(UnknownParameter, match="'extra' is not a parameter"):
        schema.parameters("fmc-design", {"laminate": "coupon_00", "extra": 1}, ["laminate"])


# ---------------------------------------------------------------------------------------------
# No experiment module restates a default or a range

EXPERIMENTS_DIR = Path(pammorph_mj.__file__).resolve().parent / "experiments"


def _parameter_names_by_module() -> dict[str, set[str]]:
    out: dict[str, set[str]] = {}
    for exp in CATALOGUE.values():
        module = exp.runner.partition(":")[0].rpartition(".")[2]
        out.setdefault(module, set()).update(k for k in exp.params if k != "model")
    return out


def restatements(path: Path, names: set[str]) -> list[str]:
    """Class fields with a default named after a parameter, and check_range/check_choice calls
    on a parameter's name, in the file."""
    bad = []
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.ClassDef):
            for item in node.body:
                if isinstance(item, ast.AnnAssign) and isinstance(item.target, ast.Name) \
                        and item.target.id in names and item.value is not None:
                    bad.append(f"{path.name}:{item.lineno} class {node.name} restates the default of {item.target.id}")
        elif isinstance(node, ast.Call) and getattr(node.func, "id", getattr(node.func, "attr", "")) in \
                ("check_range", "check_choice") and node.args:
            first = node.args[0]
            text = first.value if isinstance(first, ast.Constant) else (
                first.values[0].value if isinstance(first, ast.JoinedStr) and first.values
                and isinstance(first.values[0], ast.Constant) else "")
            if isinstance(text, str) and text.split(".")[0].split("[")[0] in names:
                bad.append(f"{path.name}:{node.lineno} restates the range of {text}")
    return bad


@pytest.mark.parametrize("module", sorted(_parameter_names_by_module()))
def test_no_experiment_restates_a_default_or_a_range(module):
    names = _parameter_names_by_module()[module]
    bad = restatements(EXPERIMENTS_DIR / f"{module}.py", names)
    assert not bad, "\n".join(bad)


def test_the_restatement_check_sees_a_dataclass_and_a_range(tmp_path):
    f = tmp_path / "x.py"
    f.write_text("import dataclasses\n@dataclasses.dataclass\nclass Params:\n    n_angles: int = 61\n"
                 "def run(p):\n    check_range('n_angles', p.n_angles, 2, 10)\n"
                 "    check_range(f'flow.{k}', 1, 0, 2)\n")
    assert len(restatements(f, {"n_angles", "flow"})) == 3
