"""UDP endpoints: ``HOST:PORT`` parsing, the listening policy, binding with typed errors.

Listening policy: the default interface is the loopback (127.0.0.1), reachable only from this
host. Any other interface must be named (an address such as ``192.168.1.5``, a host name, or
``0.0.0.0`` for all IPv4 interfaces) and is logged as a warning, since a motion base then accepts
motion from anything that can reach it. An empty host (which the socket API would read as "all
interfaces") is refused: all interfaces are only ever listened on when asked for by name.
"""

from __future__ import annotations

import errno
import ipaddress
import logging
import socket

from ..errors import NetworkError, PortInUseError

DEFAULT_HOST = "127.0.0.1"
log = logging.getLogger(__name__)


def parse_endpoint(text: str, *, default_host: str | None = DEFAULT_HOST) -> tuple[str, int]:
    """(host, port) from ``HOST:PORT``, ``[IPv6]:PORT`` or ``PORT`` (then on ``default_host``;
    None refuses a bare port)."""
    if not isinstance(text, str) or not text.strip():
        raise NetworkError(f"expected HOST:PORT, got {text!r}")
    s = text.strip()
    if s.startswith("["):
        host, sep, port = s[1:].partition("]:")
        if not sep:
            raise NetworkError(f"expected [IPv6]:PORT, got {text!r}")
    elif ":" in s:
        host, _, port = s.rpartition(":")
        if ":" in host:
            raise NetworkError(f"write an IPv6 address in brackets, [ADDRESS]:PORT, got {text!r}")
    elif default_host is not None:
        host, port = default_host, s
    else:
        raise NetworkError(f"expected HOST:PORT, got {text!r}")
    if not host:
        raise NetworkError(
            f"the host is empty in {text!r}: name the interface (127.0.0.1 is local only)"
        )
    return host, check_port(port, text)


def check_port(port, text=None) -> int:
    """A port number in [0, 65535] (0: the system picks a free one)."""
    try:
        p = int(port) if not isinstance(port, bool) else None
    except (TypeError, ValueError):
        p = None
    if p is None or not 0 <= p <= 65535 or (isinstance(port, float) and port != p):
        raise NetworkError(
            f"port must be an integer in [0, 65535], got {text if text is not None else port!r}"
        )
    return p


def resolve(host: str, port: int) -> tuple[int, tuple]:
    """(address family, socket address) of ``host`` (an IPv4/IPv6 literal or a name), UDP."""
    if not isinstance(host, str) or not host:
        raise NetworkError(f"name the interface to use (127.0.0.1 is local only), got {host!r}")
    port = check_port(port)
    try:
        infos = socket.getaddrinfo(host, port, type=socket.SOCK_DGRAM, proto=socket.IPPROTO_UDP)
    except (socket.gaierror, UnicodeError) as exc:
        raise NetworkError(f"cannot resolve host {host!r}: {exc}") from None
    family, _, _, _, address = infos[0]
    return family, address


def is_loopback(address: tuple) -> bool:
    return ipaddress.ip_address(address[0].split("%")[0]).is_loopback


def listen_address(host: str, port: int, *, purpose: str = "listen") -> tuple[int, tuple]:
    """(family, address) to bind for ``host``:``port``; a warning when it is not loopback."""
    family, address = resolve(host, port)
    if not is_loopback(address):
        log.warning(
            "%s on %s, a non-loopback interface: any host that can reach it can send to "
            "it (127.0.0.1 keeps it local)",
            purpose,
            endpoint_text(address),
        )
    return family, address


def bind_udp(
    host: str, port: int, *, purpose: str = "listen", receive_buffer: int | None = None
) -> socket.socket:
    """A non-blocking UDP socket bound to host:port (no SO_REUSEADDR: a second binder fails).

    Raises :class:`PortInUseError` when the port is taken and :class:`NetworkError` for any other
    failure (an address not on this host, a privileged port). A non-loopback interface is logged
    as a warning (see the module's policy). ``receive_buffer`` (bytes) sets SO_RCVBUF (the kernel
    doubles it and applies its limits).
    """
    family, address = listen_address(host, port, purpose=purpose)
    where = endpoint_text(address)
    sock = socket.socket(family, socket.SOCK_DGRAM)
    try:
        if receive_buffer is not None:
            sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, int(receive_buffer))
        sock.bind(address)
    except OSError as exc:
        sock.close()
        if exc.errno == errno.EADDRINUSE:
            raise PortInUseError(
                f"cannot {purpose} on {where}: the port is already in use "
                "(is another server running?)"
            ) from None
        raise NetworkError(f"cannot {purpose} on {where}: {exc.strerror or exc}") from None
    sock.setblocking(False)
    return sock


def sender_socket(family: int, destination: tuple) -> socket.socket:
    """A non-blocking UDP socket for sending to ``destination``: bound to the loopback when the
    destination is on it (so nothing beyond this host can reach its reply port)."""
    sock = socket.socket(family, socket.SOCK_DGRAM)
    if is_loopback(destination):
        sock.bind(("::1" if family == socket.AF_INET6 else "127.0.0.1", 0))
    sock.setblocking(False)
    return sock


def endpoint_text(address: tuple) -> str:
    """``udp://HOST:PORT`` (IPv6 in brackets)."""
    host, port = address[0], address[1]
    return f"udp://[{host}]:{port}" if ":" in host else f"udp://{host}:{port}"
