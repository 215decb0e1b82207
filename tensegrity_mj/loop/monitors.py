"""What the closed loop watches on every step: the design domain D, bar clearance, slack, faults.

The controller's guarantee holds inside the design domain D, a box in q around the nominal
equilibrium (paper, after eq 52): [ψ_g ± 30°] × [±30°]² × [±b/3]² × [Z_g ± b/3]. A run
records, when each starts: a tendon going slack (its tension, or the tension the controller
asked for, ≤ 0), bar axes closer than a bar diameter, the state leaving D, and an active
tendon matrix A^a so ill-conditioned (1-norm condition number above :data:`SINGULAR_COND`)
that its tensions are numerically meaningless, and a controller with tension bounds finding
no tensions within them (``tension_infeasible``). :func:`detect_faults` is the one
implementation: the stepper (:mod:`.stepper`) calls it on its new rows, the compiled fast path
on the whole history after the run, and both report the same faults in the same order;
:func:`inspect_state` asks it about a state between two rows (a Gymnasium step's new state).
A run ends when its desired motion leaves D (:func:`desired_outside`) or at an A^a with no
inverse (:func:`singular_active_set`).
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from ..model.geometry import segment_distances
from ..model.tendons import tensions_at_rates

ANGLE_HALF_WIDTH = math.radians(30.0)  #: D's half width in ψ, φ, θ (paper, after eq 52)
CHANNELS = ("psi", "phi", "theta", "X", "Y", "Z")
#: 1-norm cond(A^a) = ‖A^a‖₁‖(A^a)⁻¹‖₁ above which T^a = (A^a)⁻¹(u0 − u) has lost more than half
#: the digits of a double (ε cond ≳ 1e-8): the tensions are numerically meaningless
SINGULAR_COND = 1e8
FAULT_KINDS = (
    "slack",
    "bars_touch",
    "state_left_domain",
    "singular_active_set",
    "divergence",
    "desired_left_domain",
    "tension_infeasible",
)


@dataclasses.dataclass(frozen=True)
class Domain:
    """The controller's design domain D: a box in q (rad, m)."""

    lower: np.ndarray
    upper: np.ndarray

    @classmethod
    def paper(cls, q_g, base_side: float) -> Domain:
        """[ψ_g ± 30°] × [±30°]² × [±b/3]² × [Z_g ± b/3]."""
        half = np.array([ANGLE_HALF_WIDTH] * 3 + [base_side / 3] * 3)
        centre = np.array([q_g[0], 0, 0, 0, 0, q_g[5]], dtype=float)
        return cls(centre - half, centre + half)

    def violation(self, q) -> int | None:
        """Index of the first coordinate outside D, or None."""
        out = np.nonzero((q < self.lower) | (q > self.upper))[0]
        return int(out[0]) if out.size else None


def first_violations(domain: Domain, q) -> np.ndarray:
    """Per row of ``q`` (..., 6): the first coordinate outside D, or −1."""
    out = (q < domain.lower) | (q > domain.upper)
    return np.where(out.any(axis=-1), np.argmax(out, axis=-1), -1)


#: the 9 pairs (base bar, cabin bar) whose distance changes with the motion
_CROSS_PAIRS = np.array([(i, j) for i in range(3) for j in range(3, 6)])


def min_cross_bar_distances(bars) -> np.ndarray:
    """Least axis distance between a base bar and a cabin bar, for bar sets (..., 6, 2, 3)."""
    bars = np.asarray(bars, dtype=float)
    lead = bars.shape[:-3]
    if not np.prod(lead, dtype=int):
        return np.zeros(lead)
    i, j = _CROSS_PAIRS[:, 0], _CROSS_PAIRS[:, 1]
    pi, pj = bars[..., i, :, :].reshape(-1, 2, 3), bars[..., j, :, :].reshape(-1, 2, 3)
    d = segment_distances(pi[:, 0], pi[:, 1], pj[:, 0], pj[:, 1])
    return d.reshape(*lead, len(_CROSS_PAIRS)).min(axis=-1)


def min_cross_bar_distance(bars) -> float:
    """:func:`min_cross_bar_distances` of one bar set (6, 2, 3)."""
    return float(min_cross_bar_distances(bars))


@dataclasses.dataclass
class Fault:
    time: float  #: s
    kind: str  #: one of :data:`FAULT_KINDS`
    detail: str

    def as_dict(self) -> dict:
        return {"time": self.time, "kind": self.kind, "detail": self.detail}


@dataclasses.dataclass
class MonitorFlags:
    """The flags of one row, so that the next rows report only what starts there."""

    slack: np.ndarray  #: (12,) bool
    bars_touch: bool
    state_left_domain: bool
    singular_active_set: bool
    tension_infeasible: bool = False


def detect_faults(
    t,
    slack,
    dist,
    state_viol,
    cond,
    bar_diameter: float,
    previous: MonitorFlags | None = None,
    *,
    infeasible=None,
) -> tuple[list[Fault], MonitorFlags | None]:
    """The faults that start in rows of a history, in the order a per-step monitor sees them.

    ``t`` (n,) s; ``slack`` (n, 12) bool; ``dist`` (n,) least cross-bar distance (m);
    ``state_viol`` (n,) first coordinate outside D or −1; ``cond`` (n,) cond(A^a) (NaN when
    the controller has no A^a); ``infeasible`` (n,) bool, no tensions within the controller's
    bounds delivered its force (None: never). A flag is reported at the row where it comes on:
    new slack tendons (ascending), bars touching, the state leaving D, near-singular A^a,
    tensions infeasible. ``previous``
    holds the flags of the row before the first (None: all off). Returns the faults and the
    flags of the last row.
    """
    slack = np.asarray(slack, dtype=bool)
    if not len(slack):
        return [], previous
    infeasible = (
        np.zeros(len(slack), dtype=bool)
        if infeasible is None
        else np.asarray(infeasible, dtype=bool)
    )
    flags = np.column_stack(
        [
            np.asarray(dist) < bar_diameter,
            np.asarray(state_viol) >= 0,
            np.nan_to_num(np.asarray(cond, dtype=float), nan=0.0) > SINGULAR_COND,
            infeasible,
        ]
    )
    before_slack = (
        np.zeros((1, slack.shape[1]), dtype=bool) if previous is None else previous.slack[None]
    )
    before = (
        np.zeros((1, 4), dtype=bool)
        if previous is None
        else np.array(
            [
                [
                    previous.bars_touch,
                    previous.state_left_domain,
                    previous.singular_active_set,
                    previous.tension_infeasible,
                ]
            ]
        )
    )
    new_slack = slack & ~np.concatenate([before_slack, slack[:-1]])
    new = flags & ~np.concatenate([before, flags[:-1]])
    faults = []
    for i in np.nonzero(new_slack.any(axis=1) | new.any(axis=1))[0]:
        ti = float(t[i])
        for idx in np.nonzero(new_slack[i])[0]:
            faults.append(
                Fault(ti, "slack", f"tendon {idx + 1} slack (requested or actual tension <= 0)")
            )
        if new[i, 0]:
            faults.append(
                Fault(
                    ti,
                    "bars_touch",
                    f"bar axes {dist[i]:.4g} m apart < diameter {bar_diameter:.4g} m",
                )
            )
        if new[i, 1]:
            faults.append(
                Fault(ti, "state_left_domain", f"state left D in {CHANNELS[state_viol[i]]}")
            )
        if new[i, 2]:
            faults.append(Fault(ti, "singular_active_set", f"cond(A^a) = {cond[i]:.3g}"))
        if new[i, 3]:
            faults.append(
                Fault(
                    ti,
                    "tension_infeasible",
                    "no tensions within the controller's bounds deliver its generalized "
                    "force (the closest within them were commanded)",
                )
            )
    last = MonitorFlags(slack[-1].copy(), *(bool(x) for x in flags[-1]))
    return faults, last


def desired_left_domain(t: float, channel: int) -> Fault:
    """The fault that ends a run when the *desired* motion leaves D (the guarantee is only claimed
    inside)."""
    return Fault(
        t,
        "desired_left_domain",
        f"desired motion left the design domain D in {CHANNELS[channel]} at t = {t:.4g} s",
    )


def desired_outside(domain: Domain, t: float, q_des) -> Fault | None:
    """The ``desired_left_domain`` fault if the desired pose ``q_des`` (6,) at ``t`` lies outside D,
    else None."""
    channel = int(first_violations(domain, np.asarray(q_des, dtype=float)[None])[0])
    return None if channel < 0 else desired_left_domain(float(t), channel)


def singular_active_set(t: float) -> tuple[Fault, str]:
    """The fault of an A^a with no inverse at ``t`` (the active tensions are undefined) and the stop
    reason."""
    return (
        Fault(t, "singular_active_set", "A^a has no inverse: the active tensions are undefined"),
        f"stopped: the active tendon matrix A^a is singular at t = {t:.4g} s",
    )


@dataclasses.dataclass
class Inspection:
    """What the monitors see in one state (:func:`inspect_state`)."""

    t: float  #: s
    slack: np.ndarray  #: (12,) bool: tension <= 0 with the tendons in force
    min_bar_distance: float  #: m, least base-bar/cabin-bar axis distance
    #: every fault condition on now (:func:`detect_faults` on this one row, nothing before it)
    faults: list


def inspect_state(t: float, reading, held, domain: Domain, bar_diameter: float) -> Inspection:
    """The monitors on the state of ``reading`` with the tendons in force ``held`` = (rest lengths,
    spring rates) (None: none written yet, no tendon counts as slack); no A^a is inverted here, so
    no ``singular_active_set``. The row a stepper records at this state reports the same slack,
    bars and domain faults, except that its slack is that of the new command."""
    slack = (
        np.zeros(12, dtype=bool)
        if held is None
        else tensions_at_rates(reading.lengths, *held) <= 0.0
    )
    dist = min_cross_bar_distances(np.asarray(reading.bars)[None])
    faults, _ = detect_faults(
        [t],
        slack[None],
        dist,
        first_violations(domain, np.asarray(reading.q)[None]),
        [np.nan],
        bar_diameter,
    )
    return Inspection(float(t), slack, float(dist[0]), faults)
