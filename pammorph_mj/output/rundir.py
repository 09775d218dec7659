"""Atomic output folders: a run's files appear in ``--out`` all at once, or not at all.

:class:`OutputFolder` is taken before any computation:

* ``--out`` is checked first: it must be a folder (or not exist), its parent creatable and
  writable, and an existing non-empty folder must hold a previous run (a ``summary.json``),
  so that ``--out .`` or ``--out ~`` can never be replaced by a run;
* a lock (``fcntl.flock`` on ``.<name>.lock`` beside the folder) refuses a second run into the
  same folder with one line; the kernel drops the lock when its process dies, even by SIGKILL;
* the outputs are written into a temporary sibling ``.<name>.tmp-*`` and :meth:`commit`
  swaps it with ``--out`` in one ``renameat2(RENAME_EXCHANGE)`` (two renames where the file
  system lacks it), so the folder holds either the previous complete result or the new one,
  never a mix; the previous contents are then deleted whole;
* a temporary folder left by a killed run is deleted by the next run that takes the lock.

``summary.json`` says ``"complete": true`` only for a run that finished; a failed or
interrupted run that kept its work says ``"complete": false``.
"""

from __future__ import annotations

import contextlib
import ctypes
import errno
import fcntl
import os
import shutil
import signal
import tempfile
from pathlib import Path

from pammorph_mj.core.errors import ParameterError

_RENAME_EXCHANGE = 2
_AT_FDCWD = -100


def _exchange(a: Path, b: Path) -> bool:
    """Atomically swaps two paths (Linux renameat2); False where unsupported."""
    try:
        libc = ctypes.CDLL(None, use_errno=True)
        fn = libc.renameat2
    except (OSError, AttributeError):
        return False
    fn.argtypes = [ctypes.c_int, ctypes.c_char_p, ctypes.c_int, ctypes.c_char_p, ctypes.c_uint]
    if fn(_AT_FDCWD, os.fsencode(a), _AT_FDCWD, os.fsencode(b), _RENAME_EXCHANGE) == 0:
        return True
    err = ctypes.get_errno()
    if err in (errno.EINVAL, errno.ENOSYS, errno.ENOTSUP, errno.EOPNOTSUPP):
        return False
    raise OSError(err, os.strerror(err), str(b))


@contextlib.contextmanager
def signals_deferred():
    """Holds SIGINT and SIGTERM for the duration of the block (the folder swap)."""
    try:
        old = signal.pthread_sigmask(signal.SIG_BLOCK, {signal.SIGINT, signal.SIGTERM})
    except (AttributeError, ValueError, OSError):
        yield
        return
    try:
        yield
    finally:
        signal.pthread_sigmask(signal.SIG_SETMASK, old)


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


# the longest suffix this module adds to a folder's name: ".<name>.tmp-XXXXXXXX" (mkdtemp's 8
# characters), ".<name>.old-<pid>" (pid up to 2**22, 7 digits) and ".<name>.lock"
_NAME_EXTRA = len("." + ".tmp-") + 8


def _name_max(folder: Path) -> int:
    """The longest file name the file system of ``folder`` (or its nearest existing ancestor) allows."""
    for parent in (folder, *folder.parents):
        try:
            return int(os.pathconf(parent, "PC_NAME_MAX"))
        except (OSError, ValueError):
            continue
    return 255


def _check_name(given, out: Path, option: str) -> None:
    """``out``'s name fits the file system with this module's temporary names; ``out`` is not the
    working folder nor one of its parents (the swap would move the shell's folder away)."""
    if str(given).strip() == "":
        raise ParameterError(f"{option} '': an empty folder name; give a folder, e.g. {option} runs/ID")
    limit = _name_max(out.parent) - _NAME_EXTRA
    for part in out.parts[1:]:
        if len(os.fsencode(part)) > limit:
            raise ParameterError(f"{option} {str(given)[:60]}...: the name {part[:20]!r}... is "
                                 f"{len(os.fsencode(part))} bytes long; at most {limit} fit this file system "
                                 f"(with the run's temporary names)")
    try:
        cwd = Path(os.getcwd()).resolve()
    except OSError:
        return
    if out == cwd or out in cwd.parents:
        what = "the working folder" if out == cwd else "a parent of the working folder"
        raise ParameterError(f"{option} {given}: {what} ({out}) cannot be replaced by a run; "
                             "give a subfolder, e.g. runs/ID")


def _target(out: Path, option: str) -> Path:
    """``out`` with a symbolic link in its place followed (the run goes where the link points,
    the link stays); a link to a non-folder or a loop is refused."""
    if not out.is_symlink():
        return out
    try:
        target = Path(os.path.realpath(out, strict=False))
    except OSError as exc:
        raise ParameterError(f"{option} {out}: a symbolic link that cannot be followed ({exc.strerror or exc})") from None
    if target.is_symlink() or (target.exists() and not target.is_dir()):
        raise ParameterError(f"{option} {out}: a symbolic link to {target}, which is not a folder")
    return target


def check_out(out: Path, option: str = "--out") -> Path:
    """Checks that ``out`` can become an output folder; returns it absolute (a symbolic link
    followed to its target). No side effect besides creating its parent folders."""
    given = out
    out = Path(os.path.abspath(out)) if str(out).strip() else Path(os.getcwd())
    _check_name(given, out, option)
    out = _target(out, option)
    if out != Path(os.path.abspath(given)):
        _check_name(given, out, option)
    if out.exists() and not out.is_dir():
        raise ParameterError(f"{option} {out}: exists and is not a folder")
    if out.is_dir() and any(out.iterdir()) and not (out / "summary.json").is_file():
        raise ParameterError(f"{option} {out}: a non-empty folder that holds no previous run (no summary.json); "
                             "give a new or empty folder")
    parent = out.parent
    try:
        parent.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise ParameterError(f"{option} {out}: cannot create {parent} ({exc.strerror or exc})") from None
    if not parent.is_dir() or not os.access(parent, os.W_OK | os.X_OK):
        raise ParameterError(f"{option} {out}: the folder {parent} is not writable")
    _check_space(out, option)
    return out


MIN_FREE_BYTES = 64 * 1024   # the smallest result (a summary and an empty recording) with room to spare


def _tree_bytes(folder: Path) -> int:
    total = 0
    for root, _, files in os.walk(folder):
        for name in files:
            with contextlib.suppress(OSError):
                total += os.lstat(os.path.join(root, name)).st_size
    return total


def _check_space(out: Path, option: str) -> None:
    """Room for the new result beside the previous one (both exist until the swap): at least
    the previous result's size, and at least :data:`MIN_FREE_BYTES`."""
    try:
        st = os.statvfs(out.parent)
    except OSError:
        return
    free = st.f_bavail * st.f_frsize
    need = max(MIN_FREE_BYTES, _tree_bytes(out) if out.is_dir() else 0)
    if free < need:
        raise ParameterError(f"{option} {out}: its file system has {free / 1024:.0f} kB free; a run needs at "
                             f"least {need / 1024:.0f} kB (the previous result's size, and at least "
                             f"{MIN_FREE_BYTES // 1024} kB)")


class FolderLock:
    """An exclusive, non-blocking lock named after ``folder`` (``.<name>.lock`` beside it)."""

    def __init__(self, folder: Path, option: str = "--out"):
        folder = Path(os.path.abspath(folder))
        self.path = folder.parent / f".{folder.name}.lock"
        try:
            self._fd = os.open(self.path, os.O_RDWR | os.O_CREAT, 0o644)
        except OSError as exc:
            raise ParameterError(f"{option} {folder}: cannot create the lock {self.path} "
                                 f"({exc.strerror or exc})") from None
        try:
            fcntl.flock(self._fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            try:
                holder = os.pread(self._fd, 32, 0).decode(errors="replace").strip()
            except OSError:
                holder = ""
            os.close(self._fd)
            self._fd = None
            who = f" (pid {holder})" if holder else ""
            raise ParameterError(f"{option} {folder}: another pammorph run is writing into it{who}; "
                                 "wait for it or choose another folder") from None
        os.ftruncate(self._fd, 0)
        os.pwrite(self._fd, f"{os.getpid()}\n".encode(), 0)

    def release(self):
        if self._fd is not None:
            try:
                fcntl.flock(self._fd, fcntl.LOCK_UN)
            finally:
                os.close(self._fd)
                self._fd = None

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.release()


class OutputFolder:
    """``--out`` for one run: checked, locked, written into a temporary sibling, swapped in whole.

    Use::

        with OutputFolder(out) as folder:       # checks and locks; nothing computed yet
            result = compute()
            recording.write_all(result, folder.tmp)
            folder.commit()                     # the new result replaces the old one whole

    Leaving the block without :meth:`commit` deletes the temporary folder and leaves ``out``
    as it was.
    """

    def __init__(self, out: Path | str, option: str = "--out"):
        self.out = check_out(Path(out), option)
        self.option = option
        self.lock = FolderLock(self.out, option)
        try:
            self._clean_stale()
            self.tmp = Path(tempfile.mkdtemp(prefix=f".{self.out.name}.tmp-", dir=self.out.parent))
            self._mode = 0o777 & ~_umask()
            os.chmod(self.tmp, self._mode)   # mkdtemp makes it 0700; a run folder is an ordinary one
        except OSError as exc:
            self.lock.release()
            raise ParameterError(f"{option} {self.out}: cannot write beside it ({exc.strerror or exc})") from None
        self.committed = False

    def _clean_stale(self):
        # holding the lock: no live run owns these. A run killed between the two renames of
        # the fallback swap left the previous result as .old-*: put it back first.
        olds = sorted(self.out.parent.glob(f".{self.out.name}.old-*"), key=lambda q: q.stat().st_mtime)
        if olds and not (self.out.exists() or self.out.is_symlink()):
            os.rename(olds.pop(), self.out)
        for stale in olds + list(self.out.parent.glob(f".{self.out.name}.tmp-*")):
            shutil.rmtree(stale, ignore_errors=True)

    def fresh(self) -> Path:
        """Empties the temporary folder (e.g. after an interrupted write) and returns it."""
        shutil.rmtree(self.tmp, ignore_errors=True)
        self.tmp.mkdir(mode=self._mode)
        return self.tmp

    def commit(self) -> Path:
        """Puts the temporary folder in place of ``out``; the previous contents are deleted.

        The new files and folders reach the disk (fsync) before the swap, and the swap itself
        after it (fsync of the parent folder): after a power cut ``out`` holds the previous or
        the new result, whole."""
        sync_tree(self.tmp)
        with signals_deferred():
            if self.out.exists() or self.out.is_symlink():
                if not _exchange(self.tmp, self.out):
                    old = self.out.parent / f".{self.out.name}.old-{os.getpid()}"
                    os.rename(self.out, old)
                    os.rename(self.tmp, self.out)
                    self.tmp = old
            else:
                os.rename(self.tmp, self.out)
                self.tmp = None
            self.committed = True
            sync_dir(self.out.parent)
        if self.tmp is not None:
            shutil.rmtree(self.tmp, ignore_errors=True)   # the previous result, now out of sight
            self.tmp = None
        return self.out

    def close(self):
        if self.tmp is not None:
            shutil.rmtree(self.tmp, ignore_errors=True)
            self.tmp = None
        self.lock.release()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()


def sync_dir(folder: Path) -> None:
    """fsync of a folder (its entries: a rename into it reaches the disk)."""
    try:
        fd = os.open(folder, os.O_RDONLY | os.O_DIRECTORY)
    except OSError:
        return
    try:
        os.fsync(fd)
    except OSError as exc:
        if exc.errno not in (errno.EINVAL, errno.ENOTSUP, errno.EOPNOTSUPP):   # a file system without it
            raise
    finally:
        os.close(fd)


def sync_tree(folder: Path) -> None:
    """fsync of every file and folder under ``folder`` (itself included), deepest first."""
    for root, dirs, files in os.walk(folder, topdown=False):
        for name in files:
            path = os.path.join(root, name)
            if os.path.islink(path):
                continue
            fd = os.open(path, os.O_RDONLY)
            try:
                os.fsync(fd)
            finally:
                os.close(fd)
        sync_dir(Path(root))


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def write_atomic(path: Path, data: bytes) -> Path:
    """Writes one file through a temporary sibling and ``os.replace``: complete or absent, and
    on the disk (file and folder fsync'ed) when it returns. A failed write (a full disk)
    removes its temporary file."""
    path = Path(path)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    try:
        os.fchmod(fd, 0o666 & ~_umask())        # the mode open() would give (mkstemp's is 0600)
        with os.fdopen(fd, "wb") as fh:
            fh.write(data)
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, path)
    except BaseException:
        with contextlib.suppress(OSError):
            os.unlink(tmp)
        raise
    sync_dir(path.parent)
    return path
