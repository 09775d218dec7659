"""What a run says about itself: where its numbers came from, and how far it has got.

* :func:`provenance`: the ``provenance`` record of ``summary.json``: the parameters used, quick or
  full, the command line, the package version, the git commit of the checkout (when the package
  runs from one), the mujoco, rerun, numpy and Python versions, and the start time (UTC).
* :class:`Progress`: one line per stage of a run on stderr (``cell-static: computing ... 12 s``),
  refreshed in place on a terminal; silent when stderr is not a terminal or when asked to be quiet.
  :func:`process_wall_s` is the wall time since the process started (interpreter start-up and
  imports included), what the closing line of a run reports.
"""

from __future__ import annotations

import datetime
import os
import platform
import subprocess
import sys
import threading
import time
from pathlib import Path
from typing import Any, Mapping

_T_IMPORT = time.time()


def process_wall_s() -> float:
    """Seconds since this process started (from /proc; since this module's import elsewhere)."""
    try:
        import psutil
        return max(0.0, time.time() - psutil.Process().create_time())
    except Exception:  # noqa: BLE001 - psutil missing or /proc unreadable: the import time
        return time.time() - _T_IMPORT


def git_commit(where: Path | None = None) -> str | None:
    """The commit of the git checkout holding the package (``+dirty`` with local changes), else None."""
    where = Path(where or Path(__file__).resolve().parents[2])
    if not (where / ".git").exists():
        return None
    try:
        head = subprocess.run(["git", "-C", str(where), "rev-parse", "HEAD"], capture_output=True, text=True,
                              timeout=10)
        if head.returncode != 0:
            return None
        dirty = subprocess.run(["git", "-C", str(where), "status", "--porcelain", "--untracked-files=no"],
                               capture_output=True, text=True, timeout=10)
    except (OSError, subprocess.SubprocessError):
        return None
    return head.stdout.strip() + ("+dirty" if dirty.returncode == 0 and dirty.stdout.strip() else "")


def _version(module: str) -> str | None:
    try:
        from importlib.metadata import version
        return version(module)
    except Exception:  # noqa: BLE001 - not installed
        return None


def provenance(params: Mapping[str, Any], quick: bool, argv: list[str] | None = None) -> dict[str, Any]:
    """The ``provenance`` record of a run of ``params`` (``quick``: the reduced sizes)."""
    return {
        "parameters": dict(params),
        "quick": bool(quick),
        "command_line": list(sys.argv if argv is None else argv),
        "package_version": _version("pammorph_mj"),
        "git_commit": git_commit(),
        "mujoco_version": _version("mujoco"),
        "rerun_version": _version("rerun-sdk"),
        "numpy_version": _version("numpy"),
        "python_version": platform.python_version(),
        "platform": platform.platform(),
        "started_utc": datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds"),
    }


class Progress:
    """Stage lines of one run on stderr: ``stage(name)`` ends the previous stage and starts the next.

    On a terminal the current line counts its seconds in place (a ticker thread, once a second);
    elsewhere nothing is printed (``enabled`` False), as under ``--quiet``.
    """

    def __init__(self, name: str, quiet: bool = False, stream=None, enabled: bool | None = None):
        self.name = name
        self.stream = stream or sys.stderr
        if enabled is None:
            enabled = not quiet and hasattr(self.stream, "isatty") and self.stream.isatty() \
                and os.environ.get("TERM") != "dumb"
        self.enabled = bool(enabled)
        self._stage = None
        self._t0 = time.perf_counter()
        self._t_stage = self._t0
        self._lock = threading.Lock()
        self._stop = threading.Event()
        self._thread = None

    def _line(self, final: bool) -> None:
        dt = time.perf_counter() - self._t_stage
        end = "\n" if final else ""
        self.stream.write(f"\r{self.name}: {self._stage} ... {dt:5.1f} s\x1b[K{end}")
        self.stream.flush()

    def _tick(self) -> None:
        while not self._stop.wait(1.0):
            with self._lock:
                if self._stage is not None:
                    self._line(False)

    def stage(self, stage: str) -> None:
        if not self.enabled:
            return
        with self._lock:
            if self._stage is not None:
                self._line(True)
            self._stage, self._t_stage = stage, time.perf_counter()
            self._line(False)
        if self._thread is None:
            self._thread = threading.Thread(target=self._tick, daemon=True)
            self._thread.start()

    def close(self) -> None:
        self._stop.set()
        if self._thread is not None:
            self._thread.join(2.0)
        if self.enabled and self._stage is not None:
            with self._lock:
                self._line(True)
                self._stage = None

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()
