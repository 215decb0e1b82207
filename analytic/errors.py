"""The analytic model's own errors (it imports nothing of the package that uses it).

Each carries a one-line message. Two families, as the simulator package's: :class:`AnalyticError`
(a ``ValueError``) for bad input or an infeasible request, :class:`IntegrationError` (a
``RuntimeError``) for an integration that started on valid input and could not go on. The
simulator package (``tensegrity_mj``) reports both as it reports its own
(``tensegrity_mj.errors.INPUT_ERRORS``, ``REPORTED_ERRORS``).
"""


class AnalyticError(ValueError):
    """Base of the analytic model's errors for bad input or an infeasible request."""


class InfeasibleError(AnalyticError):
    """The requested configuration does not exist: a tendon slackens, bars touch, no convergence."""


class IntegrationError(RuntimeError):
    """Integrating the equations of motion failed (the integrator gave up, a non-finite state)."""
