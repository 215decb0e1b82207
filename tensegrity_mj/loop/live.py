"""Flying one control period at a time (the live viewer, the gym env): the pieces the closed loop uses per step.

:func:`paper_controller` is the paper's controller of a flight setup, exactly what
:func:`~tensegrity_mj.loop.closed_loop.run_closed_loop_reference` flies: eq 41's u from the
reading and the desired motion, T^a = A^a(q)⁻¹(u0 − u), eq 38's rest lengths for the active
tendons (the passive ones keep their prestress rest lengths), spring rates k/l_r for all 12.
"""

from __future__ import annotations

import numpy as np

from ..control import DesiredState, TendonCommand, TrackingController


def paper_controller(setup):
    """The paper's controller of a :class:`~tensegrity_mj.loop.experiments.FlightSetup` as a Controller
    (:class:`~tensegrity_mj.control.TrackingController` of its tracker, prestress passive rest lengths and k)."""
    return TrackingController(setup.tracker, setup.passive_rest_lengths, setup.stiffness)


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
