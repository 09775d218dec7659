"""Loads the project's native MuJoCo plugin library once per process.

The library (``native/``, built by ``pip install``: ``pammorph_mj/_native/``) registers the
plugins with MuJoCo:

* ``pammorph.pam``: a pneumatic line (valve port, tube, chamber) feeding one or more PAMs;
  :mod:`pammorph_mj.models.pam_actuator` adds it to an ``MjSpec``.
* ``pammorph.spring``: the SPTA's three-piece spring curve.
* ``pammorph.skin``: the skin's out-of-plane forces (plate operator, membrane, stringers,
  follower pressure), a passive-force plugin; :mod:`pammorph_mj.models.skin_operator` adds it.
* ``pammorph.skinrom``: the cell skin's converged out-of-plane model reduced to a few Ritz
  coordinates (quasi-static Newton, end pull on the skin tendon), a passive-force plugin;
  :mod:`pammorph_mj.models.skin_rom` adds it.

``import pammorph_mj`` calls :func:`register`. Registering is idempotent and serialised by a
lock: a second call returns the path loaded first. A model using the plugins must also declare
them (``<extension><plugin plugin="pammorph.pam"/></extension>``, or ``spec.activate_plugin``).

Each plugin declares its contract once, in C (the ``kAttrs`` and ``kState`` tables of
``native/src/<plugin>.c``): every ``<config>`` attribute with its kind, default, range, unit and a
one-line description, and the blocks of MuJoCo state it keeps. :func:`contract` reads that table
from the loaded library; the model builders, the runtime accessors and ``native/README.md`` use
it, so no attribute name, default or range is restated in Python.

The environment variable ``PAMMORPH_MJ_PLUGIN_LIBRARY`` names another build of the library.
"""

from __future__ import annotations

import ctypes
import dataclasses
import functools
import json
import os
import sys
import threading
from pathlib import Path
from typing import Sequence

import mujoco

from pammorph_mj.core.errors import PammorphError

PAM_PLUGIN = "pammorph.pam"
SPRING_PLUGIN = "pammorph.spring"
SKIN_PLUGIN = "pammorph.skin"
SKINROM_PLUGIN = "pammorph.skinrom"
LIBRARY_ENV = "PAMMORPH_MJ_PLUGIN_LIBRARY"
_NAMES = {"linux": "libpammorph_mj_plugins.so", "darwin": "libpammorph_mj_plugins.dylib",
          "win32": "pammorph_mj_plugins.dll"}

_lock = threading.Lock()
_loaded: Path | None = None


class PluginUnavailable(PammorphError, RuntimeError):
    """The native plugin library is not built or cannot be loaded."""


def library_name() -> str:
    return _NAMES.get(sys.platform, _NAMES["linux"])


def library_path() -> Path:
    """The library file: ``$PAMMORPH_MJ_PLUGIN_LIBRARY``, else ``_native/`` in the package.

    The package directories are those of ``pammorph_mj.__path__`` (an editable install
    serves the Python files from the checkout and the built library from site-packages).
    """
    env = os.environ.get(LIBRARY_ENV)
    if env:
        path = Path(env)
        if not path.is_file():
            raise PluginUnavailable(f"{LIBRARY_ENV}={env!r} is not a file")
        return path
    # the top package is always loaded before its submodules: reading its search path is not an
    # upward import
    package = sys.modules[__name__.partition(".")[0]]
    searched = []
    for entry in list(getattr(package, "__path__", [])):
        path = Path(entry) / "_native" / library_name()
        searched.append(str(path.parent))
        if path.is_file():
            return path
    raise PluginUnavailable(
        f"the native plugin library {library_name()} is not built (looked in {', '.join(searched)}); "
        "reinstall the package (make, or pip install -e .) with a C compiler present")


def register() -> Path:
    """Loads and registers the plugin library (once; later calls return the same path)."""
    global _loaded
    with _lock:
        if _loaded is not None:
            return _loaded
        path = library_path()
        _check_version(path)
        mujoco.mj_loadPluginLibrary(str(path))
        _check_registered(path)
        _loaded = path
        return path


def _check_version(path: Path) -> None:
    """Refuses a library compiled against another MuJoCo than the one running."""
    try:
        built = int(ctypes.CDLL(str(path)).pammorph_mj_mujoco_version())
    except (OSError, AttributeError) as exc:
        raise PluginUnavailable(f"{path} cannot be loaded ({exc})") from None
    running = int(mujoco.mj_version())
    if built != running:
        raise PluginUnavailable(f"{path} was compiled against MuJoCo {built} but MuJoCo {running} is running:"
                                " reinstall pammorph_mj (pip install -e . or make) to rebuild it")


def register_quietly() -> None:
    """:func:`register`, keeping a failure for the next explicit call (the package import)."""
    try:
        register()
    except PluginUnavailable:
        pass


def registered() -> bool:
    """True once :func:`register` has succeeded in this process."""
    return _loaded is not None


_PROBE = """<mujoco><extension><plugin plugin="pammorph.spring"/></extension>
<worldbody><body><joint name="j" type="slide"/><geom size="0.01" mass="1"/></body></worldbody>
<actuator><plugin plugin="pammorph.spring" joint="j" gear="-1">
<config key="k_initial" value="1"/><config key="knee_start" value="0.001"/>
<config key="knee_end" value="0.002"/><config key="k_final" value="1"/><config key="slack_length" value="0"/>
</plugin></actuator></mujoco>"""


def _check_registered(path: Path) -> None:
    try:
        mujoco.MjModel.from_xml_string(_PROBE)
    except ValueError as exc:
        raise PluginUnavailable(f"{path} was loaded but its plugins are not registered ({exc})") from None


# --------------------------------------------------------------------------------------------
# The declared contracts
# --------------------------------------------------------------------------------------------

@dataclasses.dataclass(frozen=True)
class Attribute:
    """One ``<config>`` attribute as the plugin declares it (``pmAttr`` in native/src/common.h).

    ``default`` is None for a required attribute, '' when absence switches a feature off, else
    the value or the name of the attribute whose value is the default; ``lo``/``hi`` are numbers
    or attribute names, ``bounds`` one of "[]", "(]", "[)", "()".
    """

    name: str
    kind: str
    default: str | None
    lo: str | None
    hi: str | None
    bounds: str | None
    choices: str | None
    unit: str
    doc: str

    @property
    def required(self) -> bool:
        return self.default is None

    @property
    def choice_list(self) -> tuple[str, ...]:
        return tuple(self.choices.split("|")) if self.choices else ()

    def range_text(self) -> str:
        """"[0, 20] m", "continuous, thesis, iso6358" or ''."""
        if self.kind == "choice":
            return ", ".join(self.choice_list)
        if self.lo is None:
            return ""
        text = f"{self.bounds[0]}{self.lo}, {self.hi}{self.bounds[1]}"
        return f"{text} {self.unit}" if self.unit else text


@dataclasses.dataclass(frozen=True)
class StateRow:
    """One block of a plugin's MuJoCo state (``pmStateRow``)."""

    where: str
    size: str
    when: str
    what: str
    reset: str


@dataclasses.dataclass(frozen=True)
class Contract:
    """A plugin's declared attributes (in registration order) and state blocks."""

    plugin: str
    summary: str
    attributes: tuple[Attribute, ...]
    state: tuple[StateRow, ...]

    @property
    def names(self) -> tuple[str, ...]:
        """The attribute names in the order MuJoCo stores their values (``plugin_attr``)."""
        return tuple(a.name for a in self.attributes)

    def attribute(self, name: str) -> Attribute:
        for a in self.attributes:
            if a.name == name:
                return a
        raise KeyError(f"{self.plugin} declares no attribute {name!r}")

    def raw_config(self, model: mujoco.MjModel, instance: int) -> dict[str, str]:
        """The instance's ``<config>`` values as written ('' where absent), by name."""
        start = int(model.plugin_attradr[instance])
        end = int(model.plugin_attradr[instance + 1]) if instance + 1 < model.nplugin else model.npluginattr
        values = bytes(model.plugin_attr[start:end]).decode().split("\0")
        return {name: values[i] if i < len(values) else "" for i, name in enumerate(self.names)}

    def config(self, model: mujoco.MjModel, instance: int) -> dict[str, float | str | None]:
        """The instance's attributes as the plugin reads them: numbers as floats with the
        declared defaults (references to other attributes resolved), choices and texts as
        strings, None where absent and without a default."""
        raw = self.raw_config(model, instance)
        out: dict[str, float | str | None] = {}

        def value(name: str):
            if name in out:
                return out[name]
            a = self.attribute(name)
            text = raw.get(name, "").strip() or a.default
            if text is None or text == "":
                out[name] = None if a.kind != "number" or text is None else 0.0
            elif a.kind == "number":
                try:
                    out[name] = float(text)
                except ValueError:
                    out[name] = value(text)
            else:
                out[name] = text
            return out[name]

        for name in self.names:
            value(name)
        return out


def _library() -> ctypes.CDLL:
    return ctypes.CDLL(str(register()))


@functools.lru_cache(maxsize=None)
def contract(plugin: str) -> Contract:
    """The contract that ``plugin`` (e.g. :data:`PAM_PLUGIN`) declares in the library."""
    fn = _library().pammorph_mj_plugin_contract
    fn.restype = ctypes.c_char_p
    fn.argtypes = [ctypes.c_char_p]
    text = fn(plugin.encode())
    if text is None:
        raise PluginUnavailable(f"the plugin library declares no plugin {plugin!r} "
                                f"(it declares: {fn(None).decode()})")
    doc = json.loads(text.decode())
    return Contract(doc["plugin"], doc["summary"], tuple(Attribute(**a) for a in doc["attributes"]),
                    tuple(StateRow(**r) for r in doc["state"]))


def pam_act_layout(spool_tau_s: float, delay_steps: int, fv13: bool) -> tuple[int, int, int, int]:
    """``pammorph.pam``'s act layout as the plugin computes it: (K, spool offset, delayed-flow
    offset, fv13 warm-start offset), -1 where a block is absent."""
    fn = _library().pammorph_mj_pam_act_layout
    fn.restype = ctypes.c_int
    fn.argtypes = [ctypes.c_double, ctypes.c_int, ctypes.c_int, ctypes.POINTER(ctypes.c_int)]
    offsets = (ctypes.c_int * 3)()
    na = fn(float(spool_tau_s), int(delay_steps), int(bool(fv13)), offsets)
    return int(na), int(offsets[0]), int(offsets[1]), int(offsets[2])


# --------------------------------------------------------------------------------------------
# The contract as documentation (native/README.md's tables)
# --------------------------------------------------------------------------------------------

def _cell(text: str) -> str:
    return text.replace("|", "\\|")


def attribute_table(c: Contract) -> str:
    """The Markdown table of a plugin's attributes, one row per declared attribute."""
    rows = ["| key | kind | default | range | meaning |", "|---|---|---|---|---|"]
    for a in c.attributes:
        default = "required" if a.required else ("none" if a.default == "" else f"`{a.default}`"
                                                  if a.default in c.names else a.default)
        rng = a.range_text() or (a.unit if a.kind == "number" else "")
        rows.append(f"| `{a.name}` | {a.kind} | {_cell(default)} | {_cell(rng)} | {_cell(a.doc)} |")
    return "\n".join(rows) + "\n"


def state_table(c: Contract) -> str:
    """The Markdown table of a plugin's MuJoCo state blocks, in layout order."""
    rows = ["| where | size | present when | quantity | at reset (state 0) |", "|---|---|---|---|---|"]
    for r in c.state:
        rows.append(f"| `{r.where}` | {r.size} | {_cell(r.when) or 'always'} | {_cell(r.what)} | {_cell(r.reset)} |")
    return "\n".join(rows) + "\n"


def _marker(plugin: str, what: str) -> tuple[str, str]:
    return (f"<!-- generated from the {plugin} contract: {what} -->\n",
            f"<!-- end of the {plugin} {what} -->\n")


def render_readme(text: str, plugin_names: Sequence[str] = (PAM_PLUGIN, SPRING_PLUGIN, SKIN_PLUGIN, SKINROM_PLUGIN)) -> str:
    """``text`` (native/README.md) with every generated block replaced from the contracts.

    A block is delimited by ``<!-- generated from the <plugin> contract: attributes|state -->``
    and ``<!-- end of the <plugin> attributes|state -->``.
    """
    for plugin in plugin_names:
        c = contract(plugin)
        for what, body in (("attributes", attribute_table(c)), ("state", state_table(c))):
            start, end = _marker(plugin, what)
            i = text.find(start)
            if i < 0:
                continue
            j = text.index(end, i)
            text = text[:i + len(start)] + body + text[j:]
    return text
