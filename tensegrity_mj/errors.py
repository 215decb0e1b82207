"""Typed exceptions, each with a one-line message.

Two families, because a caller handles them differently:

* :class:`TensegrityError` (a ``ValueError``): bad input or an infeasible request, found before
  or instead of doing the work — a parameter out of its range (the message names it and the
  range), a design that cannot carry its mass, a request a back-end cannot serve. The analytic
  model raises its own (``analytic.errors.AnalyticError``: ``analytic`` imports nothing of this
  package); :data:`INPUT_ERRORS` holds both;
* :class:`SimulationError` (a ``RuntimeError``, not a ``ValueError``): a run that started on
  valid input cannot continue — an engine diverged, the state is no longer finite, an
  integrator failed. The closed loop records such an error as a fault and stops that cabin.
  The analytic model's is ``analytic.errors.IntegrationError``, a ``RuntimeError`` too.

The CLI prints any of :data:`REPORTED_ERRORS` as ``error: <message>`` on stderr and exits with
code 2.
"""

from analytic.errors import AnalyticError, IntegrationError


class TensegrityError(ValueError):
    """Base of the errors for bad input or an infeasible request."""


#: what a caller catches for bad input or an infeasible request, this package's or the analytic
#: model's
INPUT_ERRORS = (TensegrityError, AnalyticError)


def about(error: Exception, *parameters: str) -> Exception:
    """``error``, whose message names the ``parameters`` it is about (each as a whole word), marked
    so: the library names its parameters, the CLI says the flags that set them instead
    (``--bar-length`` for ``bar_length``: ``tensegrity_mj.cli.main.as_flags``)."""
    error.parameters = parameters  # type: ignore[attr-defined]  # any exception can carry it
    return error


class DesignError(TensegrityError):
    """A design parameter is out of its valid domain, or the design cannot be built."""


class InfeasibleError(TensegrityError):
    """The requested configuration does not exist: a tendon goes slack, bars touch, no
    convergence."""


class ControllerError(TensegrityError):
    """Controller parameters violate eq 42, or the active set is not usable."""


class SimulationError(RuntimeError):
    """A run cannot continue: engine divergence, a non-finite state, a failed integration."""


#: every error raised on purpose, bad input or a run that cannot go on (the CLI's one-line errors)
REPORTED_ERRORS = (*INPUT_ERRORS, SimulationError, IntegrationError)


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
