"""The model parameters as one namespace: every data file's loaders, for ``model.*`` overrides.

:func:`check` validates ``model.FILE.SECTION.KEY`` overrides before anything runs: by name and
type against the files (:func:`pammorph_mj.core.overrides.check`), then by building every
dataclass of the files they touch with the overrides applied, so a value out of range fails with
the loader's own message (file, section, key, allowed range), prefixed by the option.
"""

from __future__ import annotations

from typing import Any, Callable, Mapping

from pammorph_mj.core import overrides
from pammorph_mj.core.errors import ParameterError


def _loaders() -> dict[str, tuple[Callable[[], Any], ...]]:
    from pammorph_mj.models import cell, skin_sample, spta, xframe
    from pammorph_mj.physics import pam, pneumatics
    from pammorph_mj.physics.aero import wing
    from pammorph_mj.physics.skin import materials
    skins = (materials.load_skins, materials.load_honeycomb_sweep)
    return {
        "cell": (cell.load_params,),
        "xframe": (xframe.load_params, cell.load_params, cell.pam_table),
        "pneumatics": (pneumatics.load_params,),
        "spta": (spta.load_params,),
        "spta_pneumatics": (spta.load_spta_pneumatics,),
        "pam_spta": (pam.load_pam,),
        "aero": (wing.load_params,),
        "materials": skins, "laminates": skins, "honeycomb": skins, "skins": skins + (cell.load_params,),
        "mujoco": (skin_sample.load_model_data,),
    }


def _short(message: str) -> str:
    """One line, the data folders' absolute paths shortened to ``data/`` and ``skin/``."""
    for path in overrides.model_files().values():
        message = message.replace(str(path), f"{path.parent.name}/{path.name}")
    return " ".join(message.split())


def check(model_overrides: Mapping[str, Any], option: str = "--set") -> dict[str, Any]:
    """The checked, normalised ``model.*`` overrides; raises ParameterError (one line) otherwise."""
    out = overrides.check(model_overrides, option)
    if not out:
        return out
    loaders = _loaders()
    touched = dict.fromkeys(k[len(overrides.PREFIX):].split(".")[0] for k in out)
    keys = ", ".join(f"{k}={v!r}" for k, v in out.items())
    with overrides.applied(out):
        for stem in touched:
            for load in loaders.get(stem, ()):
                try:
                    load()
                except ParameterError as exc:
                    raise ParameterError(f"{option} {keys}: {_short(str(exc))}") from None
    return out
