"""Typed exceptions. Every one carries a one-line message naming the parameter and its valid range.

The CLI turns any :class:`TensegrityError` into ``error: <message>`` on stderr and exit code 2.
"""


class TensegrityError(ValueError):
    """Base of every error this package raises on purpose (bad input, infeasible request)."""


class DesignError(TensegrityError):
    """A design parameter is out of its valid domain, or the design cannot be built."""


class InfeasibleError(TensegrityError):
    """The requested configuration does not exist: a tendon goes slack, bars touch, no convergence."""


class ControllerError(TensegrityError):
    """Controller parameters violate eq 42, or the active set is not usable."""


class SimulationError(TensegrityError):
    """A run cannot continue: engine divergence or a non-finite state."""


class NetworkError(TensegrityError):
    """A socket cannot be opened as asked: a bad HOST:PORT, an address not on this host, no
    permission."""


class PortInUseError(NetworkError):
    """The UDP port is already bound by another socket (e.g. a second server on the same port)."""


class PacketError(TensegrityError):
    """A datagram that is not flown; ``reason`` is its short code (``wrong_size``, …)."""

    def __init__(self, reason: str, message: str):
        super().__init__(message)
        self.reason = reason
