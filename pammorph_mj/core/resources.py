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


_CODE_VERSION = None


def code_version() -> str:
    """A 16-hex-digit hash of the package's Python sources and data files (and the definitions):
    results cached under it (sweep points, design evaluations) are recomputed by other code."""
    global _CODE_VERSION
    if _CODE_VERSION is None:
        import hashlib
        pkg = _PACKAGE
        files = [f for f in pkg.rglob("*") if f.is_file() and f.suffix in (".py", ".toml", ".csv", ".xml", ".json")
                 and "__pycache__" not in f.parts and "_data" not in f.relative_to(pkg).parts]
        roots = [(pkg, files)]
        for folder in FOLDERS:
            try:
                root = data_root(folder)
            except ParameterError:
                continue
            roots.append((root, [f for f in root.rglob("*") if f.is_file()]))
        h = hashlib.sha256()
        for root, fs in roots:
            for f in sorted(fs):
                h.update(f"{root.name}/{f.relative_to(root).as_posix()}\0".encode())
                h.update(f.read_bytes())
                h.update(b"\0")
        _CODE_VERSION = h.hexdigest()[:16]
    return _CODE_VERSION
