"""What a cueing algorithm produces: cabin states at its update instants (knots), and the C² motion
between them.

Between knots the motion is the quintic matching position, velocity and acceleration at both
ends (:func:`sample_knots`); see :mod:`.cueing`. Shared by every cueing algorithm.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from ..errors import TensegrityError


@dataclasses.dataclass
class CabinKnots:
    """Cabin states at update instants, cueing coordinates: t (K,), c, ċ, c̈ (K, 6)."""

    t: np.ndarray
    c: np.ndarray
    cd: np.ndarray
    cdd: np.ndarray


@dataclasses.dataclass
class CueingResult:
    """Knots plus what the algorithm reports (e.g. the MPC's solve time per update)."""

    algorithm: str
    knots: CabinKnots
    solve_times: np.ndarray | None = None  #: s per update (mpc)
    info: dict = dataclasses.field(default_factory=dict)


def sample_knots(knots: CabinKnots, dt: float, t_end: float):
    """(t, c, ċ, c̈) on the grid t_j = j dt ≤ t_end: the C² quintic Hermite interpolant of the knots.

    On [t_k, t_k+1] with τ = (t − t_k)/Δ: c = Σ c_i τ^i, i = 0..5, with c_0 = c_k, c_1 = Δ ċ_k,
    c_2 = Δ² c̈_k/2 and, for P = c_k+1 − c_0 − c_1 − c_2, V = Δ ċ_k+1 − c_1 − 2c_2,
    A = Δ² c̈_k+1 − 2c_2: c_3 = 10P − 4V + A/2, c_4 = −15P + 7V − A, c_5 = 6P − 3V + A/2.
    """
    n = int(math.floor(t_end / dt * (1 + 1e-12))) + 1
    t = dt * np.arange(n)
    tk = knots.t
    if t[-1] > tk[-1] * (1 + 1e-12) + 1e-12:
        raise TensegrityError(f"cueing knots end at {tk[-1]:g} s, before the requested {t_end:g} s")
    k = np.clip(np.searchsorted(tk, t, side="right") - 1, 0, len(tk) - 2)
    h = (tk[k + 1] - tk[k])[:, None]
    tau = (t - tk[k])[:, None] / h
    c0, c1, c2 = knots.c[k], h * knots.cd[k], 0.5 * h * h * knots.cdd[k]
    p = knots.c[k + 1] - c0 - c1 - c2
    v = h * knots.cd[k + 1] - c1 - 2 * c2
    a = h * h * knots.cdd[k + 1] - 2 * c2
    c3, c4, c5 = 10 * p - 4 * v + 0.5 * a, -15 * p + 7 * v - a, 6 * p - 3 * v + 0.5 * a
    q = c0 + tau * (c1 + tau * (c2 + tau * (c3 + tau * (c4 + tau * c5))))
    qd = (c1 + tau * (2 * c2 + tau * (3 * c3 + tau * (4 * c4 + 5 * tau * c5)))) / h
    qdd = (2 * c2 + tau * (6 * c3 + tau * (12 * c4 + 20 * tau * c5))) / (h * h)
    return t, q, qd, qdd


def delayed(t, c, cd, cdd, delay: float) -> CabinKnots:
    """Knots at t + delay, with the rest state prepended at t = 0 (the cabin waits at q_g
    meanwhile)."""
    zero = np.zeros((1, 6))
    return CabinKnots(
        np.concatenate([[0.0], t + delay]),
        np.vstack([zero, c]),
        np.vstack([zero, cd]),
        np.vstack([zero, cdd]),
    )
