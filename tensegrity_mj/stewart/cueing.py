"""The legs' limits as the motion cueing sees them: linear constraints about home.

The tensegrity's cueing keeps every tendon above a floor with its tensions linearized about the
rest at q_g, T ≈ T_g + K_c c + K_a c̈ ≥ T_floor (``tensegrity_mj.flight.cueing.Workspace``, c the
cueing coordinates [x, y, z, roll, pitch, yaw]). The Stewart platform's counterpart has 24 rows,
each a margin that must stay ≥ 0 (floor 0):

    L − L_min,  L_max − L  (6 + 6, m):    L ≈ L_g + Aᵀ M c          (no dependence on c̈)
    F − f,  F + f          (6 + 6, N):    f ≈ f_g + (∂f/∂c) c + (∂f/∂c̈) c̈

with A = ∂L/∂q and f the leg forces at rest (:func:`.statics.inverse_dynamics`), M the map from
cueing to paper coordinates at ψ_g. ∂f/∂c̈ is exact (the forces are linear in q̈ at rest);
∂f/∂c is a central difference of step h (truncation O(h²)).
"""

from __future__ import annotations

import dataclasses

import numpy as np

from ..flight.cueing import paper_map
from .geometry import StewartGeometry
from .statics import LegLimits, inverse_dynamics

ROWS = ("stroke min", "stroke max", "force max", "force min")  #: six rows each, legs 1..6


@dataclasses.dataclass(frozen=True)
class LegConstraints:
    """Margins g ≈ value + pose c + accel c̈ ≥ floor (24 rows, :data:`ROWS` × legs)."""

    value: np.ndarray  #: (24,) at rest at q_g
    pose: np.ndarray  #: (24, 6) per unit of c
    accel: np.ndarray  #: (24, 6) per unit of c̈
    floor: np.ndarray  #: (24,) zeros


def leg_constraints(
    geometry: StewartGeometry, limits: LegLimits, q_g=None, step: float = 1e-5
) -> LegConstraints:
    """The linearized leg margins about the rest at ``q_g`` (home by default): module docstring."""
    q_g = geometry.home if q_g is None else np.asarray(q_g, dtype=float)
    m = paper_map(q_g[0])
    zero = np.zeros(6)

    def forces(q, qdd=zero):
        return inverse_dynamics(geometry, q, zero, qdd)

    lengths = geometry.leg_lengths(q_g)
    f_g = forces(q_g)
    dl = geometry.leg_jacobian(q_g).T @ m  # (6 legs, 6 axes)
    df = np.column_stack(
        [
            (forces(q_g + step * m[:, j]) - forces(q_g - step * m[:, j])) / (2 * step)
            for j in range(6)
        ]
    )
    da = np.column_stack([forces(q_g, m[:, j]) - f_g for j in range(6)])
    value = np.concatenate(
        [
            lengths - limits.length_min,
            limits.length_max - lengths,
            limits.force - f_g,
            limits.force + f_g,
        ]
    )
    pose = np.vstack([dl, -dl, -df, df])
    accel = np.vstack([np.zeros((6, 6)), np.zeros((6, 6)), -da, da])
    return LegConstraints(value, pose, accel, np.zeros(24))
