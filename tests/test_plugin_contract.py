"""Each plugin's contract is declared once, in C, and everything else follows it.

The library exports every plugin's attribute table (name, kind, default, range, unit, meaning)
and state layout; the names MuJoCo stores values under, the Python builders and readers, and
the attribute tables of native/README.md and mjcf/pam_arm/README.md come from it.
"""

from __future__ import annotations

import re

import mujoco
import pytest

from pammorph_mj.core import plugins, resources
from pammorph_mj.models import pam_actuator as pa, spta
from pammorph_mj.models import skin_operator

NATIVE = resources.data_root("mjcf").parent / "native"
ALL = (plugins.PAM_PLUGIN, plugins.SPRING_PLUGIN, plugins.SKIN_PLUGIN, plugins.SKINROM_PLUGIN)


@pytest.mark.parametrize("plugin", ALL)
def test_every_attribute_is_declared_completely(plugin):
    c = plugins.contract(plugin)
    assert c.attributes and len(set(c.names)) == len(c.names)
    for a in c.attributes:
        assert a.kind in {"number", "choice", "table", "text"}, a
        assert a.doc, f"{plugin} {a.name}: no meaning"
        if a.kind == "number":
            assert a.lo is not None and a.hi is not None and a.bounds in {"[]", "(]", "[)", "()"}, a
            for end in (a.lo, a.hi) + ((a.default,) if a.default else ()):
                try:
                    float(end)
                except ValueError:
                    assert end in c.names, f"{plugin} {a.name}: {end!r} is neither a number nor an attribute"
        if a.kind == "choice":
            assert a.default is None or a.default in a.choice_list, a


@pytest.mark.parametrize("plugin", ALL)
def test_mujoco_stores_the_values_under_the_declared_names(plugin):
    """model.plugin_attr holds an instance's values in the declared order: a built model reads
    back by name to exactly what the builder wrote."""
    from pammorph_mj import model_files
    # the SPTA carries pam and spring, the skin sample skin, the cell (its default fe skin) skinrom
    spec = {plugins.SKIN_PLUGIN: model_files.BUILDERS["skin"],
            plugins.SKINROM_PLUGIN: model_files.BUILDERS["cell"]}.get(plugin, spta.spta_spec)()
    inst = [p for p in spec.plugins if p.plugin_name == plugin][0]
    model = spec.compile()
    got = plugins.contract(plugin).raw_config(model, mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_PLUGIN, inst.name))
    assert {k: v for k, v in got.items() if v} == dict(inst.config)


def test_the_builders_write_only_declared_attributes():
    with pytest.raises(Exception, match="declares no attribute bogus"):
        pa._check_names(plugins.PAM_PLUGIN, {"bogus": "1", "gamma": "1.4"})


def test_config_resolves_defaults_and_references():
    spec = spta.spta_spec()
    inst = [p for p in spec.plugins if p.name == "pam_line"][0]
    inst.config = {k: v for k, v in inst.config.items() if k not in ("p0", "tube_bore", "port")}
    model = spec.compile()
    cfg = plugins.contract(plugins.PAM_PLUGIN).config(model, 0)
    assert cfg["p0"] == cfg["p_atm"]                 # the default names another attribute
    assert cfg["tube_bore"] == float(plugins.contract(plugins.PAM_PLUGIN).attribute("tube_bore").default)
    assert cfg["port"] == "2" and cfg["pam_dvolume"] == "pam_line.pam_dvolume"


def test_the_act_layout_is_the_plugins():
    """Python's ActLayout is the plugin's own function; a model built with it compiles."""
    assert plugins.pam_act_layout(0.0, 0, False) == (2, -1, -1, -1)
    assert plugins.pam_act_layout(0.005, 3, True) == (7, 2, 3, 5)
    assert plugins.pam_act_layout(0.0, 2, True) == (6, -1, 2, 4)


@pytest.mark.parametrize("readme", [NATIVE / "README.md", resources.data_root("mjcf") / "pam_arm" / "README.md"])
def test_readme_tables_are_rendered_from_the_contract(readme):
    text = readme.read_text()
    assert plugins.render_readme(text) == text, f"{readme} is out of date: run `make models`"
    assert "| `tube_length` | number | required | [0, 20] m |" in text


def test_a_changed_row_changes_the_readme():
    """The check itself: a README whose table differs from the contract is rewritten."""
    text = (NATIVE / "README.md").read_text()
    edited = text.replace("| `tube_bore` | number | 0.00635 |", "| `tube_bore` | number | 0.005 |")
    assert edited != text and plugins.render_readme(edited) == text


def test_no_attribute_list_is_restated_in_python():
    """No Python module spells out a plugin's attribute list (they read the contract)."""
    pkg = resources.data_root("mjcf").parent / "pammorph_mj"
    restated = []
    for path in pkg.rglob("*.py"):
        src = path.read_text()
        if re.search(r'"gas_constant",\s*"temperature",\s*"gamma"', src) or \
                re.search(r'"k_initial",\s*"knee_start",\s*"knee_end",\s*"k_final",\s*"slack_length"\)', src) or \
                re.search(r'"operator",\s*"joints",\s*"exponents"', src):
            restated.append(path.name)
    assert not restated, f"attribute lists restated in {restated}"
    assert not hasattr(skin_operator, "ATTRIBUTES") and not hasattr(pa, "PAM_ATTRIBUTES")


def test_native_comments_name_existing_modules():
    """Comments in native/ that name a Python module name one that exists."""
    pkg_root = resources.data_root("mjcf").parent
    missing = []
    for path in (NATIVE / "src").glob("*.[ch]"):
        for mod in re.findall(r"pammorph_mj(?:\.[a-z_]+)+", path.read_text()):
            parts = mod.split(".")
            # the longest prefix that is a module or package; the rest may be a name inside it
            found = any((pkg_root.joinpath(*parts[:n]).with_suffix(".py")).is_file()
                        or (pkg_root.joinpath(*parts[:n]) / "__init__.py").is_file()
                        for n in range(2, len(parts) + 1))
            if not found:
                missing.append(f"{path.name}: {mod}")
        for rel in re.findall(r"pammorph_mj/[a-z_/]+\.py", path.read_text()):
            if not (pkg_root / rel).is_file():
                missing.append(f"{path.name}: {rel}")
    assert not missing, missing
