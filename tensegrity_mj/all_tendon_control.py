"""The robust tracker with all twelve tendons active: eq 41, a tension distribution, the tendon law.

The paper pulls six tendons and leaves six at their prestress rest lengths; their tensions
then follow the pose, the passive term A^p T^p of F (eq 36), and go slack away from q_g. Here
every tendon is commanded. With A(q) = ∂l/∂q (6×12) the plant is

    M q̈ + C q̇ + A(q) T + Ĝ(μ) = 0,   A(q) T = u0 − u,   u0 = A(q_g) T(q_g),

so M q̈ + C q̇ + F = u with F = u0 + Ĝ(μ): the passive term is gone (for the nominal cabin
u0 = −Ĝ and F = 0 exactly), and the bound β3 ≥ ‖F‖ of eq 40 shrinks to the mass uncertainty,
max_μ ‖u0 + Ĝ(μ)‖ (``tensegrity-mj bounds --active all``). The robust law (eq 41) is the
paper's, its guarantee (eq 39) holds with the same proof whenever the tensions deliver u.

Each control period: u from eq 41 (:class:`~tensegrity_mj.control.RobustLaw`); T from
:func:`~tensegrity_mj.tension_distribution.distribute`, the tensions within
[T_min, T_max] nearest the equilibrium's tensions T(q_g) with A(q) T = u0 − u; then the
tendon law T = (k/l_r)(l − l_r) inverted, l_r = k l/(k + T), with spring rate k/l_r. Where no
T exists within the bounds the command says so (``infeasible``: the loop's
``tension_infeasible`` fault) and carries the closest tensions within the bounds instead
(the wrench missed, never the bounds: nothing is clipped silently).
"""

from __future__ import annotations

import numpy as np

from .control import (
    ControllerParams,
    ControllerSetup,
    DesiredState,
    RobustLaw,
    TendonCommand,
    spring_tensions,
)
from .errors import ControllerError
from .tension_distribution import TensionLimits, distribute

ALL_TENDONS = tuple(range(1, 13))  #: every tendon active, paper numbering


class AllTendonController:
    """A :class:`~tensegrity_mj.control.Controller` that commands all twelve tendons.

    Parameters
    ----------
    params : the robust law's gains and bounds (eq 52 by default)
    u0 : (6,) A(q_g) T(q_g), the generalized force of all the tendons at the equilibrium
    reference_tensions : (12,) T(q_g): the distribution's reference (it returns them at q_g at rest)
    stiffness : k (N), scalar or (12,)
    limits : T_min ≤ T ≤ T_max for every tendon
    """

    active = ALL_TENDONS

    def __init__(
        self,
        params: ControllerParams,
        u0,
        reference_tensions,
        stiffness,
        limits: TensionLimits | None = None,
    ):
        self.law = RobustLaw(params)
        self.params = params
        self.limits = limits or TensionLimits()
        self.u0 = _vector("u0", u0, 6)
        self.reference = _vector("reference_tensions", reference_tensions, 12)
        self.stiffness = np.broadcast_to(np.asarray(stiffness, dtype=float), (12,)).copy()
        if not (np.isfinite(self.stiffness).all() and (self.stiffness > 0).all()):
            raise ControllerError("stiffness must be positive and finite (N)")

    @classmethod
    def designed(
        cls, setup: ControllerSetup, limits: TensionLimits | None = None
    ) -> AllTendonController:
        """The controller designed on the nominal plant at rest at its equilibrium (``setup``)."""
        eq = setup.equilibrium
        k = np.full(12, float(setup.design.stiffness))
        tension_g = spring_tensions(eq.lengths, setup.design.prestress.rest_lengths, k)
        return cls(setup.params, eq.jacobian @ tension_g, tension_g, k, limits)

    def commands(self, q, qd, lengths, jacobian, q_des, qd_des, qdd_des) -> TendonCommand:
        """Tendon commands for stacks of readings (rows are cabins): (N, 12), (N, 6), (N,)."""
        u = self.law.control(q, qd, q_des, qd_des, qdd_des)
        lim = self.limits
        dist = distribute(jacobian, self.u0 - u, lim.t_min, lim.t_max, self.reference, closest=True)
        tensions = dist.tensions
        slack = tensions <= 0.0  # only with T_min = 0: the tendon law cannot make a slack one pull
        k = self.stiffness
        rest = k * lengths / (k + np.where(slack, 0.0, tensions))
        return TendonCommand(rest, k / rest, slack, tensions, u, dist.condition, ~dist.feasible)

    def __call__(self, reading, desired: DesiredState) -> TendonCommand:
        r = reading
        c = self.commands(
            r.q[None],
            r.qd[None],
            r.lengths[None],
            r.jacobian[None],
            desired.q[None],
            desired.qd[None],
            desired.qdd[None],
        )
        return TendonCommand(
            c.rest_lengths[0],
            c.spring_rates[0],
            c.slack[0],
            c.requested_tensions[0],
            c.control[0],
            float(c.condition[0]),
            bool(c.infeasible[0]),
        )


def _vector(name: str, value, size: int) -> np.ndarray:
    v = np.asarray(value, dtype=float)
    if v.shape != (size,) or not np.isfinite(v).all():
        raise ControllerError(f"{name} must be {size} finite numbers, got shape {v.shape}")
    return v.copy()
