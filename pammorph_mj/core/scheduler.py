"""A Dask scheduler address, checked, and a client connected within a deadline.

``check_address`` refuses what is not ``tcp://HOST:PORT`` (``tls://``, or ``HOST:PORT`` for
tcp; ``inproc://`` for a scheduler inside this process) with one line. ``connect`` returns a ``distributed.Client`` or raises
:class:`~pammorph_mj.core.errors.ParameterError` within ``timeout_s`` (plus a second of grace),
whatever answers at the address: nothing (a closed port, an unroutable host), a server that
accepts and never speaks, or one that speaks another protocol (an HTTP server, whose reply Dask
would read as a frame length of exabytes).
"""

from __future__ import annotations

import re
import socket
import threading
import time

from pammorph_mj.core.errors import ParameterError

SCHEMES = ("tcp", "tls")
_ADDRESS = re.compile(r"^(?:(?P<scheme>[a-z0-9+.-]+)://)?(?P<host>\[[0-9a-fA-F:.]+\]|[^:/\s\[\]]+):(?P<port>[0-9]{1,5})$")
GRACE_S = 1.0


def check_address(value, option: str = "--scheduler") -> str:
    """``value`` as a scheduler address ``scheme://host:port``; ParameterError naming ``option``."""
    text = str(value).strip()
    if text.startswith("inproc://") and len(text) > len("inproc://"):   # a scheduler in this process
        return text
    m = _ADDRESS.match(text)
    allowed = "allowed: tcp://HOST:PORT (or tls://HOST:PORT, HOST:PORT), PORT 1-65535"
    if m is None:
        raise ParameterError(f"{option} {text[:80]!r} is not a scheduler address; {allowed}")
    scheme = m.group("scheme") or "tcp"
    if scheme not in SCHEMES:
        raise ParameterError(f"{option} {text[:80]!r}: scheme {scheme!r} is not supported; {allowed}")
    port = int(m.group("port"))
    if not 1 <= port <= 65535:
        raise ParameterError(f"{option} {text[:80]!r}: port {port} is outside 1-65535")
    return f"{scheme}://{m.group('host')}:{port}"


def _probe(addr: str, timeout_s: float, option: str) -> None:
    """A plain TCP connection to the address within ``timeout_s`` (nothing listening: refused)."""
    host, _, port = addr.split("://", 1)[1].rpartition(":")
    try:
        with socket.create_connection((host.strip("[]"), int(port)), timeout=timeout_s):
            pass
    except socket.timeout:
        raise ParameterError(f"{option} {addr}: no answer within {timeout_s:g} s (unroutable or filtered); "
                             "nothing was run") from None
    except OSError as exc:
        raise ParameterError(f"{option} {addr}: cannot connect ({exc.strerror or type(exc).__name__}); "
                             "nothing was run") from None


def connect(addr: str, timeout_s: float, option: str = "--scheduler"):
    """A ``distributed.Client`` of the scheduler at ``addr``, or ParameterError within
    ``timeout_s`` + :data:`GRACE_S` seconds."""
    import distributed
    addr = check_address(addr, option)
    t0 = time.monotonic()
    if not addr.startswith("inproc://"):
        _probe(addr, timeout_s, option)
    left = max(0.1, timeout_s - (time.monotonic() - t0))
    box: dict = {}

    def handshake():
        try:
            box["client"] = distributed.Client(addr, timeout=left)
        except BaseException as exc:  # noqa: BLE001 - reported by the caller's thread
            box["error"] = exc

    worker = threading.Thread(target=handshake, name="pammorph-dask-connect", daemon=True)
    worker.start()
    worker.join(left + GRACE_S)
    if "client" in box:
        return box["client"]
    if worker.is_alive():
        raise ParameterError(f"{option} {addr}: a server answers there but no Dask scheduler handshake "
                             f"came within {timeout_s:g} s; nothing was run")
    exc = box.get("error")
    if isinstance(exc, (OSError, TimeoutError)):
        raise ParameterError(f"{option} {addr}: no Dask scheduler answered within {timeout_s:g} s "
                             f"({type(exc).__name__}); nothing was run")
    raise ParameterError(f"{option} {addr}: the server there is not a Dask scheduler "
                         f"({type(exc).__name__}: {' '.join(str(exc).split())[:100]}); nothing was run")
