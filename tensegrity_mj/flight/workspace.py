"""The cueing's workspace: the domain D less a margin, and the tendons' tensions linearized about
q_g.

Cueing coordinates c = [x, y, z, roll, pitch, yaw] (displacements along the cabin's forward, left
and up axes at q_g, and rotation angles about them) map linearly onto the paper's q (see
:mod:`.cueing` and :func:`paper_map`). Shared by every cueing algorithm (:mod:`.cueing`,
:mod:`.cueing_mpc`).
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from ..errors import TensegrityError


@dataclasses.dataclass(frozen=True)
class Workspace:
    """What the cabin may do: the domain D less a margin, and poses and accelerations that keep the
    tendons taut.

    ``lower``/``upper``: D in the paper's coordinates. The tendon tensions are linearized
    about the rest at q_g in cueing coordinates: T ≈ T_g + K_c c + K_a c̈ with
    ``tension`` T_g (12,), ``tension_pose`` K_c (12, 6) (static tensions at nearby poses) and
    ``tension_accel`` K_a (12, 6) (what accelerating the cabin asks of the active tendons);
    every tendon must stay above ``tension_floor`` (12,). Built by
    :func:`tensegrity_mj.studies.cued_flight.workspace`. ``margin`` is the fraction of D's
    half-width (measured from q_g) kept free for the controller's tracking error; ``head`` the
    pilot's head in the cabin frame s (m).
    """

    q_g: np.ndarray
    lower: np.ndarray
    upper: np.ndarray
    tension: np.ndarray
    tension_pose: np.ndarray
    tension_accel: np.ndarray
    tension_floor: np.ndarray
    head: np.ndarray = dataclasses.field(default_factory=lambda: np.array([0.0, 0.0, 1.0]))
    gravity: float = 9.81
    margin: float = 0.1

    def paper_map(self) -> np.ndarray:
        """M (6, 6) with q − q_g = M c for cueing coordinates c = [x, y, z, roll, pitch, yaw]."""
        return paper_map(self.q_g[0])

    def room(self) -> np.ndarray:
        """Symmetric bounds on |c| (6,) from D less its margin: translations such that the box
        rotated by ψ_g fits D's X–Y box (|cos ψ x − sin ψ y| ≤ (|cos ψ| + |sin ψ|) max(|x|, |y|)),
        angles as D's."""
        q_g = np.asarray(self.q_g, dtype=float)
        room = (1.0 - self.margin) * np.minimum(self.upper - q_g, q_g - self.lower)
        c, s = abs(math.cos(q_g[0])), abs(math.sin(q_g[0]))
        xy = min(room[3], room[4]) / (c + s)
        return np.array([xy, xy, room[5], room[1], room[2], room[0]])

    def budget(self) -> np.ndarray:
        """Tension each tendon may lose before reaching its floor (12,), N."""
        return np.asarray(self.tension) - np.asarray(self.tension_floor)

    def taut_range(self, share: float = 1.0) -> np.ndarray:
        """Largest |c_j| (either sign), one axis at a time, that costs no tendon more than ``share``
        of its budget (6,)."""
        budget = self.budget()
        return np.array(
            [
                float(np.min(share * budget / np.maximum(np.abs(self.tension_pose[:, j]), 1e-300)))
                for j in range(6)
            ]
        )

    def box(self, pose_share: float = 0.7, simultaneity: float = 0.5):
        """Per-axis bounds (|c| ≤ c_max, |c̈| ≤ a_max) for algorithms without constraints (classical
        washout).

        Single-axis limits: the largest |c_j| (either sign) that costs no tendon more than
        ``pose_share`` of its budget (capped by :meth:`room`), and the largest |c̈_j| costing no
        more than the rest; both scaled by ``simultaneity`` (1: one axis at a time). The box
        whose every corner is safe would need the scale min_i share·budget_i / Σ_j |K_ij| c_j,
        far smaller: classical washout is tuned for manoeuvres, not for the worst input.
        """
        budget = self.budget()
        pose = np.minimum(self.room(), self.taut_range(pose_share))
        acc = np.array(
            [
                float(
                    np.min(
                        (1 - pose_share)
                        * budget
                        / np.maximum(np.abs(self.tension_accel[:, j]), 1e-300)
                    )
                )
                for j in range(6)
            ]
        )
        if not (np.all(pose > 0) and np.all(acc > 0)):
            raise TensegrityError(
                "the tendons leave no room to move the cabin at q_g (tension floor too high)"
            )
        return simultaneity * pose, simultaneity * acc

    def to_paper(self, c, cd, cdd):
        """(q, q̇, q̈) in the paper's coordinates for cueing-coordinate (c, ċ, c̈) arrays (..., 6)."""
        m = self.paper_map()
        return self.q_g + c @ m.T, cd @ m.T, cdd @ m.T


def paper_map(psi_g: float) -> np.ndarray:
    """M (6, 6): q − q_g = M c (see the module docstring)."""
    c, s = math.cos(psi_g), math.sin(psi_g)
    m = np.zeros((6, 6))
    m[0, 5] = m[1, 3] = m[2, 4] = m[5, 2] = 1.0
    m[3, 0], m[3, 1], m[4, 0], m[4, 1] = c, -s, s, c
    return m
