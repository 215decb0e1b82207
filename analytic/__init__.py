"""Independent analytic model of the tensegrity flight simulator (paper coordinates).

Shares only the :class:`~tensegrity_mj.model.design.Design` and its prestress (rest lengths, q0)
with the MuJoCo side; node positions, tendon lengths, Jacobians and dynamics are computed
here from the paper's definitions (docs/conventions.md). Two variants:

* ``'rigid'``: rigid cabin (what MuJoCo simulates);
* ``'paper'``: Appendix A exactly (cabin-bar offsets fixed in the inertial frame).

Main entry points::

    AnalyticModel(design, variant='rigid', rest_lengths=None)
        .tendon_lengths(q) .jacobian(q) .tensions(q, rest_lengths=None) .mass_matrix(q)
        .coriolis(q, qd) .qdd(q, qd, rest_lengths=None, stiffness=None, extra_force=None)
        .energy(q, qd) .stiffness_matrix(q)
    simulate(design, variant, q0, qdot0, t_span, rest_lengths=None, ...)
    equilibrium(design, mass=None, variant='rigid')  continuation(design, mass_max, variant, n_steps)
    statics_report(design, mass=None, variant='rigid')  plot_continuation(result, path)
    segment_distance_sq(...)  bar_distances(kin, q)  min_bar_distance(kin, q)  clearance_map(alpha, delta)
    active_tendon_selection(A)  stiffness_analysis(model, q)  k0_closed_form(design)
"""

from .dynamics import AnalyticModel, omega_matrix
from .integrate import Trajectory, simulate
from .kinematics import (
    BAR_LABELS,
    BARS,
    DIAGONALS,
    NODE_NAMES,
    SADDLES,
    TENDON_LABELS,
    TENDONS,
    VARIANTS,
    Kinematics,
    rotation,
)
from .statics import (
    BAR_PAIRS,
    ActiveSetResult,
    ContinuationResult,
    Equilibrium,
    StiffnessResult,
    active_tendon_selection,
    bar_distances,
    clearance_map,
    continuation,
    equilibrium,
    k0_closed_form,
    min_bar_distance,
    overlap_h0,
    plot_continuation,
    segment_distance_sq,
    statics_report,
    stiffness_analysis,
)

__all__ = [
    "AnalyticModel", "omega_matrix", "Trajectory", "simulate", "Kinematics", "rotation", "VARIANTS",
    "NODE_NAMES", "TENDONS", "TENDON_LABELS", "SADDLES", "DIAGONALS", "BARS", "BAR_LABELS", "BAR_PAIRS",
    "ActiveSetResult", "ContinuationResult", "Equilibrium", "StiffnessResult", "active_tendon_selection",
    "bar_distances", "clearance_map", "continuation", "equilibrium", "k0_closed_form", "min_bar_distance",
    "overlap_h0", "plot_continuation", "segment_distance_sq", "statics_report", "stiffness_analysis",
]
