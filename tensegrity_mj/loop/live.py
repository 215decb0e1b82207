"""Flying one control period at a time: the paper's controller as a callable, for the viewer and the gym env.

:func:`paper_controller` wraps a :class:`~tensegrity_mj.control.RobustTracker` in the
:class:`~tensegrity_mj.control.Controller` protocol with exactly the per-step sequence of
:func:`~tensegrity_mj.loop.closed_loop.run_closed_loop_reference`: eq 41's u from the reading
and the desired motion, T^a = A^a(q)⁻¹(u0 − u), eq 38's rest lengths for the active tendons
(the passive ones keep their prestress rest lengths), spring rates k/l_r for all 12.
"""

from __future__ import annotations

import numpy as np

from ..control import DesiredState, TendonCommand


def paper_controller(setup):
    """The paper's controller of a :class:`~tensegrity_mj.loop.experiments.FlightSetup` as a Controller."""
    tracker, k = setup.tracker, np.asarray(setup.stiffness, dtype=float)
    active = tracker.active_index
    passive = np.asarray(setup.passive_rest_lengths, dtype=float)

    def controller(reading, desired: DesiredState) -> TendonCommand:
        u = tracker.control(reading.q, reading.qd, desired.q, desired.qd, desired.qdd)
        t_req, cond = tracker.active_tensions(u, reading.jacobian[:, active])
        rest_act, slack_act = tracker.rest_lengths(t_req, reading.lengths[active])
        rest = passive.copy()
        rest[active] = rest_act
        slack = np.zeros(12, dtype=bool)
        slack[active] = slack_act
        return TendonCommand(rest, k / rest, slack=slack, requested_tensions=t_req, control=u, condition=cond)

    return controller


def desired_state(setup, i: int) -> DesiredState:
    """The desired motion at step ``i`` of the setup's grid."""
    t, q, qd, qdd = setup.desired
    return DesiredState(float(t[i]), q[i], qd[i], qdd[i])


def as_command(out) -> TendonCommand:
    """A controller's return value (TendonCommand or (rest_lengths, spring_rates)) as a TendonCommand."""
    if isinstance(out, TendonCommand):
        return out
    rest, rates = out
    return TendonCommand(np.asarray(rest, dtype=float), np.asarray(rates, dtype=float))
