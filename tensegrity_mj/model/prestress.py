"""Prestressable configuration and rest lengths (paper eqs 16–25).

At q0 = [300°, 0, 0, 0, 0, Z0] every saddle has length S0 and every diagonal D0 (eqs 17–18);
h0 = 2 l cos δ − Z0 is the overlap. Eq 19's second row,
(h0 − l cos δ) T_D / D0 + h0 T_S / S0 = 0, gives the tension ratio

    T_S / T_D = [(l cos δ − h0) / h0] (S0 / D0)

(the transcribed eq 23 has D0/S0; the two agree only where S0 = D0, see docs/errata.md).
The unit vector [T0_S, T0_D] makes the Euclidean norm of all 12 tensions one for P = 1:
6 T0_S² + 6 T0_D² = 1. Rest lengths follow from T = (k/l_r)(l − l_r) (eq 25).
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from ..errors import DesignError

PSI0 = math.radians(300.0)  #: ψ at the prestressable configuration (eq 16)


@dataclasses.dataclass(frozen=True)
class Prestress:
    """The prestressable configuration of a design and its rest lengths (SI units)."""

    h0: float  #: overlap at q0 (eq 21), m
    z0: float  #: cabin height at q0, Z0 = 2 l cos δ − h0, m
    saddle_length: float  #: S0 (eq 17), m
    diagonal_length: float  #: D0 (eq 18), m
    saddle_tension: float  #: T_S = P T0_S, N
    diagonal_tension: float  #: T_D = P T0_D, N
    saddle_rest_length: float  #: S_r (eq 25), m
    diagonal_rest_length: float  #: D_r (eq 25), m

    @property
    def q0(self) -> np.ndarray:
        """q0 = [ψ, φ, θ, X, Y, Z] = [300°, 0, 0, 0, 0, Z0] (rad, m)."""
        return np.array([PSI0, 0.0, 0.0, 0.0, 0.0, self.z0])

    @property
    def rest_lengths(self) -> np.ndarray:
        """Rest length of tendons 1..12 (paper numbering: 1–6 saddles, 7–12 diagonals), m."""
        return np.array([self.saddle_rest_length] * 6 + [self.diagonal_rest_length] * 6)

    @property
    def lengths(self) -> np.ndarray:
        """Length of tendons 1..12 at q0, m."""
        return np.array([self.saddle_length] * 6 + [self.diagonal_length] * 6)

    @property
    def tensions(self) -> np.ndarray:
        """Tension of tendons 1..12 at q0, N."""
        return np.array([self.saddle_tension] * 6 + [self.diagonal_tension] * 6)


def compute_prestress(design) -> Prestress:
    """Eqs 17–25 for ``design`` (a :class:`~tensegrity_mj.model.design.Design`)."""
    a, d, l, b = design.alpha, design.delta, design.bar_length, design.base_side
    k, p = design.stiffness, design.pretension
    lc = l * math.cos(d)
    h0 = -lc * math.cos(a + math.pi / 3) / math.cos(a - math.pi / 3)  # eq 21
    if not 0.0 < h0 < lc:  # eq 20; guaranteed by the α check, kept for direct callers
        raise DesignError(
            f"no prestressable configuration: overlap h0 = {h0:.6g} m is outside (0, l cos delta)"
        )
    s0_sq = (
        h0**2
        + b**2 / 3
        + (l * math.sin(d)) ** 2
        - (2 / math.sqrt(3)) * l * b * math.sin(d) * math.cos(a - math.pi / 6)
    )
    d0_sq = (
        l**2
        + b**2 / 3
        + h0**2
        - 2 * l * h0 * math.cos(d)
        - (2 / math.sqrt(3)) * l * b * math.sin(d) * math.sin(a)
    )
    if s0_sq <= 0.0 or d0_sq <= 0.0:
        raise DesignError(
            "degenerate design: a tendon has zero length at the prestressable configuration"
        )
    s0, d0 = math.sqrt(s0_sq), math.sqrt(d0_sq)
    ratio = (lc - h0) / h0 * (s0 / d0)  # T_S / T_D from eq 19, second row
    t0_d = 1.0 / math.sqrt(6.0 * (1.0 + ratio**2))
    t0_s = ratio * t0_d
    ts, td = p * t0_s, p * t0_d
    return Prestress(
        h0=h0,
        z0=2 * lc - h0,
        saddle_length=s0,
        diagonal_length=d0,
        saddle_tension=ts,
        diagonal_tension=td,
        saddle_rest_length=k * s0 / (ts + k),
        diagonal_rest_length=k * d0 / (td + k),
    )
