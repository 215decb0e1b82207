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
    equilibrium(design, mass=None, variant='rigid')
    continuation(design, mass_max, variant, n_steps)
    statics_report(design, mass=None, variant='rigid')
    segment_distance_sq(...)  bar_distances(kin, q)  min_bar_distance(kin, q)
    clearance_map(alpha, delta)
    active_tendon_selection(A)  stiffness_analysis(model, q)  k0_closed_form(design)
"""

import importlib

#: the names this package exports, by the module that defines them; each module loads on first use
#: (so ``import analytic.errors`` or ``analytic.compiled`` does not load scipy and the statics)
_EXPORTS = {
    "dynamics": ("AnalyticModel", "omega_matrix"),
    "integrate": ("Trajectory", "simulate"),
    "kinematics": (
        "BAR_LABELS",
        "BARS",
        "DIAGONALS",
        "NODE_NAMES",
        "SADDLES",
        "TENDON_LABELS",
        "TENDONS",
        "VARIANTS",
        "Kinematics",
        "rotation",
    ),
    "statics": (
        "BAR_PAIRS",
        "ActiveSetResult",
        "ContinuationResult",
        "Equilibrium",
        "StiffnessResult",
        "active_tendon_selection",
        "bar_distances",
        "clearance_map",
        "continuation",
        "equilibrium",
        "k0_closed_form",
        "min_bar_distance",
        "overlap_h0",
        "segment_distance_sq",
        "statics_report",
        "stiffness_analysis",
    ),
}
_HOME = {name: module for module, names in _EXPORTS.items() for name in names}
__all__ = [name for names in _EXPORTS.values() for name in names]


def __getattr__(name: str):
    if name not in _HOME:
        raise AttributeError(f"module 'analytic' has no attribute {name!r}")
    value = getattr(importlib.import_module(f".{_HOME[name]}", __name__), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(__all__))
