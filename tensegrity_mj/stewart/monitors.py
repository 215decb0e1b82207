"""What the Stewart loop watches on every step: the legs' stroke, speed and force, the joints'
angles and the legs' clearance. The counterpart of the tensegrity's slack and touching-bar monitors.

A flag is raised per leg (per pair of legs for clearance) and reported, as a
:class:`~tensegrity_mj.loop.monitors.Fault`, at the row where it comes on; the kinds are
:data:`LEG_FAULT_KINDS`:

* ``leg_stroke``: L < L_min or L > L_max (the leg would sit on an end stop);
* ``leg_speed``: |L̇| above the leg speed limit;
* ``leg_force``: the controller asked more than the force limit (the force is clamped to it);
* ``joint_angle``: a universal joint's hinge, or a spherical joint's tilt, beyond its limit;
* ``legs_touch``: two leg axes closer than a leg diameter.

:func:`detect_leg_faults` is the one implementation, run on whole histories or, row by row,
with the flags of the row before.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from ..loop.monitors import Fault
from .geometry import LEG_PAIRS
from .statics import LegLimits

LEG_FAULT_KINDS = ("leg_stroke", "leg_speed", "leg_force", "joint_angle", "legs_touch")


@dataclasses.dataclass
class LegRows:
    """Histories of what the monitors read, one row per step."""

    t: np.ndarray  #: (n,) s
    lengths: np.ndarray  #: (n, 6) m
    rates: np.ndarray  #: (n, 6) m/s
    requested: np.ndarray  #: (n, 6) N, the forces asked for (before the limit)
    universal: np.ndarray  #: (n, 6, 2) rad
    spherical: np.ndarray  #: (n, 6) rad
    distances: np.ndarray  #: (n, 15) m, leg axes pairwise (:data:`~.geometry.LEG_PAIRS`)


def _columns(rows: LegRows, lim: LegLimits):
    """Every flag as one (n, C) bool matrix, with the kind and the wording of each column."""
    deg = math.degrees
    hinge = np.abs(rows.universal).max(axis=-1)
    flags = [
        rows.lengths < lim.length_min,
        rows.lengths > lim.length_max,
        np.abs(rows.rates) > lim.speed,
        np.abs(np.nan_to_num(rows.requested)) > lim.force,
        hinge > lim.universal,
        rows.spherical > lim.spherical,
        rows.distances < lim.clearance,
    ]
    words = [
        (
            "leg_stroke",
            lambda r, i: (
                f"leg {i + 1} length {rows.lengths[r, i]:.4f} m < L_min {lim.length_min:.4f} m"
            ),
        ),
        (
            "leg_stroke",
            lambda r, i: (
                f"leg {i + 1} length {rows.lengths[r, i]:.4f} m > L_max {lim.length_max:.4f} m"
            ),
        ),
        (
            "leg_speed",
            lambda r, i: f"leg {i + 1} speed {abs(rows.rates[r, i]):.4g} m/s > {lim.speed:.4g} m/s",
        ),
        (
            "leg_force",
            lambda r, i: (
                f"leg {i + 1} force {rows.requested[r, i]:.5g} N asked, beyond "
                f"±{lim.force:.5g} N (clamped)"
            ),
        ),
        (
            "joint_angle",
            lambda r, i: (
                f"leg {i + 1} universal joint hinge {deg(hinge[r, i]):.3f} deg > "
                f"{deg(lim.universal):.3g} deg"
            ),
        ),
        (
            "joint_angle",
            lambda r, i: (
                f"leg {i + 1} spherical joint tilt {deg(rows.spherical[r, i]):.3f} deg > "
                f"{deg(lim.spherical):.3g} deg"
            ),
        ),
        (
            "legs_touch",
            lambda r, i: (
                f"legs {LEG_PAIRS[i][0] + 1} and {LEG_PAIRS[i][1] + 1}: axes "
                f"{rows.distances[r, i]:.4g} m apart < {lim.clearance:.4g} m"
            ),
        ),
    ]
    kinds, say = [], []
    for f, (kind, text) in zip(flags, words, strict=False):
        for i in range(f.shape[1]):
            kinds.append(kind)
            say.append((text, i))
    return np.concatenate(flags, axis=1), kinds, say


def detect_leg_faults(
    rows: LegRows, limits: LegLimits, previous: np.ndarray | None = None
) -> tuple[list[Fault], np.ndarray | None]:
    """The faults that start in ``rows``, in row order (within a row, in the order of
    :data:`LEG_FAULT_KINDS`, legs ascending). ``previous``: the flags of the row before the first
    (None: all off). Returns the faults and the flags of the last row."""
    if not len(rows.t):
        return [], previous
    flags, kinds, say = _columns(rows, limits)
    before = (
        np.zeros((1, flags.shape[1]), bool)
        if previous is None
        else np.asarray(previous, bool)[None]
    )
    new = flags & ~np.concatenate([before, flags[:-1]])
    faults = []
    for r in np.nonzero(new.any(axis=1))[0]:
        for c in np.nonzero(new[r])[0]:
            text, i = say[c]
            faults.append(Fault(float(rows.t[r]), kinds[c], text(r, i)))
    return faults, flags[-1].copy()
