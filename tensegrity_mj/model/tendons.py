"""The tendon law: a pull-only linear spring whose rest length is the actuator's command (eq 38).

A tendon of stiffness k (N; the spring rate is k/l_r, so k is the tension per unit strain)
at length l with rest length l_r pulls with

    T = (k/l_r)(l − l_r)  for l > l_r,   0 otherwise (a slack tendon pushes nothing);

the rest length that makes it pull with T ≥ 0 at length l inverts that, l_r = k l/(k + T).
Every plant holds the spring rates k/l_r themselves (what MuJoCo's ``tendon_stiffness`` is),
so :func:`tensions_at_rates` takes them; :func:`spring_tensions` takes k. Each function works
on stacks (leading axes broadcast), element by element the same arithmetic.
"""

from __future__ import annotations

import numpy as np


def spring_rates(stiffness, rest_lengths) -> np.ndarray:
    """The spring rates k/l_r (N/m) of tendons of stiffness k (N) at rest lengths l_r (m)."""
    return stiffness / rest_lengths


def tensions_at_rates(lengths, rest_lengths, spring_rates) -> np.ndarray:
    """The pull-only law with the spring rates k/l_r themselves (a plant holds them):
    max(rate (l − l_r), 0) (N)."""
    return np.maximum(spring_rates * (lengths - rest_lengths), 0.0)


def spring_tensions(lengths, rest_lengths, stiffness) -> np.ndarray:
    """Pull-only tendon law T = (k/l_r)(l − l_r) for l > l_r, else 0 (N), with the stiffness k."""
    return tensions_at_rates(lengths, rest_lengths, spring_rates(stiffness, rest_lengths))


def rest_lengths_for(tensions, lengths, stiffness) -> np.ndarray:
    """The rest lengths l_r = k l/(k + T) (m) at which tendons of length l pull with T ≥ 0."""
    return stiffness * lengths / (stiffness + tensions)
