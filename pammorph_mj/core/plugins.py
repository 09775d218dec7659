"""Loads the project's native MuJoCo plugin library once per process.

The library (``native/``, built by ``pip install``: ``pammorph_mj/_native/``) registers the
plugins with MuJoCo:

* ``pammorph.pam``: a pneumatic line (valve port, tube, chamber) feeding one or more PAMs;
  :mod:`pammorph_mj.models.pam_actuator` adds it to an ``MjSpec``.
* ``pammorph.spring``: the SPTA's three-piece spring curve.
* ``pammorph.skin``: the skin's out-of-plane forces (plate operator, membrane, stringers,
  follower pressure), a passive-force plugin; :mod:`pammorph_mj.models.skin_operator` adds it.

``import pammorph_mj`` calls :func:`register`. Registering is idempotent and serialised by a
lock: a second call returns the path loaded first. A model using the plugins must also declare
them (``<extension><plugin plugin="pammorph.pam"/></extension>``, or ``spec.activate_plugin``).

The environment variable ``PAMMORPH_MJ_PLUGIN_LIBRARY`` names another build of the library.
"""

from __future__ import annotations

import os
import sys
import threading
from pathlib import Path

import mujoco

from pammorph_mj.core.errors import PammorphError

PAM_PLUGIN = "pammorph.pam"
SPRING_PLUGIN = "pammorph.spring"
SKIN_PLUGIN = "pammorph.skin"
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
    import ctypes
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
