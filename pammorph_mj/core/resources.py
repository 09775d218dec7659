"""The one loader for the project's data folders: ``mjcf/``, ``skin/`` and ``experiments/``.

In a checkout (or an editable install) the folders sit at the repository root, next to the
package. A built wheel carries copies under ``pammorph_mj/_data/`` (see ``pyproject.toml``).
Nothing else in the package builds paths to these folders.
"""

from __future__ import annotations

from pathlib import Path

from pammorph_mj.core.errors import ParameterError

_PACKAGE = Path(__file__).resolve().parent.parent  # the pammorph_mj package
FOLDERS = ("mjcf", "skin", "experiments")


def data_root(folder: str) -> Path:
    """Returns the directory holding one of the project's data folders."""
    if folder not in FOLDERS:
        raise ParameterError(f"unknown data folder {folder!r}; allowed: {list(FOLDERS)}")
    for candidate in (_PACKAGE / "_data" / folder, _PACKAGE.parent / folder):
        if candidate.is_dir():
            return candidate
    raise ParameterError(f"data folder {folder!r} not found next to {_PACKAGE}")


def data_path(folder: str, *parts: str) -> Path:
    """Returns the path of a file inside one of the data folders, checking it exists."""
    path = data_root(folder).joinpath(*parts)
    if not path.exists():
        raise ParameterError(f"{folder}/{'/'.join(parts)} does not exist")
    return path


def package_data(name: str) -> Path:
    """Returns the path of a parameter file in ``pammorph_mj/data/``."""
    path = _PACKAGE / "data" / name
    if not path.exists():
        raise ParameterError(f"parameter file {name!r} does not exist in {path.parent}")
    return path
