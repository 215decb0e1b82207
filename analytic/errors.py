"""The analytic model's own errors (it imports nothing of the package that uses it).

Each carries a one-line message naming the parameter and its valid range. The simulator
package (``tensegrity_mj``) catches :class:`AnalyticError` beside its own ``TensegrityError``
wherever it turns bad input into one line (``tensegrity_mj.errors.INPUT_ERRORS``).
"""


class AnalyticError(ValueError):
    """Base of the errors the analytic model raises on purpose: bad input, an infeasible request."""


class InfeasibleError(AnalyticError):
    """The requested configuration does not exist: a tendon slackens, bars touch, no convergence."""


class IntegrationError(AnalyticError):
    """Integrating the equations of motion failed (the integrator gave up, a non-finite state)."""
