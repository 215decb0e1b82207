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
