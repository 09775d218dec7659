"""The model parameters as one namespace: every data file's loaders, for ``model.*`` overrides.

:func:`check` validates ``model.FILE.SECTION.KEY`` overrides before anything runs: by name and
type against the files (:func:`pammorph_mj.core.overrides.check`), then by building every
dataclass of the files they touch with the overrides applied, so a value out of range fails with
the loader's own message (file, section, key, allowed range), prefixed by the option.
"""

from __future__ import annotations

import re
from typing import Any, Callable, Mapping

from pammorph_mj.core import overrides
from pammorph_mj.core.errors import ParameterError
from pammorph_mj.models import cell, skin_sample, spta, xframe
from pammorph_mj.physics import pam, pneumatics
from pammorph_mj.physics.aero import section, wing
from pammorph_mj.physics.skin import materials


def _loaders() -> dict[str, tuple[Callable[[], Any], ...]]:
    skins = (materials.load_skins, materials.load_honeycomb_sweep)

    def airfoil():   # the section's airfoil exists (AeroSandbox), not only its name's type
        section._airfoil(wing.load_params().section.airfoil)
    return {
        "cell": (cell.load_params,),
        "xframe": (xframe.load_params, cell.load_params, xframe.pam_table),
        "pneumatics": (pneumatics.load_params,),
        "spta": (spta.load_params,),
        "spta_pneumatics": (spta.load_spta_pneumatics,),
        "pam_spta": (pam.load_pam,),
        "aero": (wing.load_params, airfoil),
        "materials": skins, "laminates": skins, "honeycomb": skins, "skins": skins + (cell.load_params,),
        "mujoco": (skin_sample.load_model_data,),
    }


def _short(message: str) -> str:
    """One line, the data folders' absolute paths shortened to ``data/`` and ``skin/``."""
    for path in overrides.model_files().values():
        message = message.replace(str(path), f"{path.parent.name}/{path.name}")
    return " ".join(message.split())


def _refusal(given: Mapping[str, Any], loaders) -> tuple[str, str] | None:
    """(key, the loader's message) of the first override whose values the loaders refuse."""
    touched = dict.fromkeys(k[len(overrides.PREFIX):].split(".")[0] for k in given)
    with overrides.applied(given):
        for stem in touched:
            for load in loaders.get(stem, ()):
                try:
                    load()
                except ParameterError as exc:
                    return stem, _short(str(exc))
    return None


# a unit suffix of a data-file key -> its SI factor (the loaders check SI values)
_UNITS = {"_kpa": (1e3, "kPa"), "_mpa": (1e6, "MPa"), "_gpa": (1e9, "GPa"), "_psig": (None, "psig"),
          "_mm": (1e-3, "mm"), "_cm": (1e-2, "cm"), "_in": (0.0254, "in"), "_g": (1e-3, "g")}
_RANGE = re.compile(r"(?P<name>[\w.\[\]]+)=(?P<value>\S+) is outside the allowed range "
                    r"(?P<lb>[\[(])(?P<lo>[^,]+), (?P<hi>[^\])]+)(?P<hb>[\])])")


def _in_user_unit(key: str, value, message: str) -> str:
    """The loader's range refusal restated for the user's key in its unit (``modulus_kpa=-5 is
    outside [1, 1e+09] kPa``), or the message as it is."""
    m = _RANGE.search(message)
    leaf = key.rsplit(".", 1)[-1]
    unit = next((u for suffix, u in _UNITS.items() if leaf.endswith(suffix)), None)
    if m is None or unit is None or unit[0] is None:
        return message
    try:
        lo, hi = (float(m.group(g)) / unit[0] for g in ("lo", "hi"))
    except ValueError:
        return message
    return f"{leaf}={value!r} is outside the allowed range {m.group('lb')}{lo:g}, {hi:g}{m.group('hb')} {unit[1]}"


def _where(key: str) -> str:
    stem, *path = key[len(overrides.PREFIX):].split(".")
    path_of = overrides.model_files().get(stem)
    name = f"{path_of.parent.name}/{path_of.name}" if path_of else stem
    return f"{name} [{'.'.join(path[:-1])}] {path[-1]}" if len(path) > 1 else name


def _culprit(out: Mapping[str, Any], loaders) -> str | None:
    """The override that the loaders refuse: among those that change the file's value, the
    first one refused alone (a recorded run's overrides mostly restate the files)."""
    files = overrides.model_files()
    changed = []
    for key, value in out.items():
        stem, *path = key[len(overrides.PREFIX):].split(".")
        node: Any = overrides._raw(files[stem])
        for part in path:
            node = node[part]
        if node != value:
            changed.append(key)
    for key in changed:
        if _refusal({key: out[key]}, loaders) is not None:
            return key
    return changed[0] if len(changed) == 1 else None


def check(model_overrides: Mapping[str, Any], option: str = "--set") -> dict[str, Any]:
    """The checked, normalised ``model.*`` overrides; raises ParameterError (one line naming the
    option, the key, its file and section and the allowed range in the key's unit) otherwise."""
    out = overrides.check(model_overrides, option)
    if not out:
        return out
    loaders = _loaders()
    refused = _refusal(out, loaders)
    if refused is None:
        return out
    stem, message = refused
    key = _culprit(out, loaders)
    if key is None:
        raise ParameterError(f"{option}: {len(out)} model parameters together: {message}")
    raise ParameterError(f"{option} {key}={out[key]!r} ({_where(key)}): {_in_user_unit(key, out[key], message)}")
