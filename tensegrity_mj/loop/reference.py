"""The reference closed loop: a :class:`~.stepper.Stepper` stepped along a whole desired track.

Each control period k (length dt, zero-order hold), for every cabin still flying:

1. read the plant at t_k: q, q̇, tendon lengths l, Jacobian A(q), bar end points;
2. the controller's tendon command from the reading and the desired q^d, q̇^d, q̈^d at t_k
   (the paper's: u from eq 41, T^a = A^a(q)⁻¹(u0 − u), rest lengths l_r = k l/(k + T) of
   eq 38 with T ≤ 0 clamped (slack); passive tendons keep their prestress rest lengths);
3. write all 12 rest lengths and spring rates into the plant; advance it dt;
4. the monitors (:mod:`.monitors`): slack tendons, bars closer than their diameter, the state
   leaving the design domain D, near-singular A^a — each recorded when it starts.

A cabin's run stops cleanly when its *desired* motion leaves D (the controller's guarantee
is only claimed inside D), on engine divergence, on an A^a with no inverse, or — with
``on_fault='stop'`` — at the first fault of any kind. With ``on_fault='record'`` the monitors
only observe, so they run once on the recorded histories after the flight (the same
function, :func:`~.monitors.detect_faults`, that ``'stop'`` calls on every new row).

:func:`run_cabins_reference` is the plain loop, written once for N cabins (a single run is
N = 1): a for-loop over the stepper, every step for every cabin through the
:class:`~tensegrity_mj.plants.base.Plant` and :class:`~tensegrity_mj.control.Controller`
interfaces. The compiled fast path (:mod:`tensegrity_mj.compiled`) computes the same maths
and is checked against it (``tests/test_fast_path.py``, ``tests/test_fast_path_analytic.py``);
:func:`~tensegrity_mj.compiled.closed_loop.run_closed_loop` chooses between them.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from ..control import DesiredState
from ..errors import TensegrityError
from .monitors import CHANNELS, SINGULAR_COND, Domain, Fault, desired_left_domain, first_violations
from .stepper import RunResult, Stepper, as_controller

__all__ = [
    "CHANNELS",
    "SINGULAR_COND",
    "DesiredTrack",
    "Domain",
    "Fault",
    "RunResult",
    "run_cabins_reference",
    "run_closed_loop_reference",
    "steps_to_fly",
    "guarantee_holds",
]


@dataclasses.dataclass
class DesiredTrack:
    """Desired motions on the control grid: t (n,), K motions q, q̇, q̈ (K, n, 6), and the motion
    each of the N cabins flies, ``index`` (N,) (cabins that share a motion share its rows)."""

    t: np.ndarray
    q: np.ndarray
    qd: np.ndarray
    qdd: np.ndarray
    index: np.ndarray

    @classmethod
    def of(cls, desired, n_cabins: int) -> DesiredTrack:
        """From a (t, q^d, q̇^d, q̈^d) tuple with (n, 6) arrays (one motion for all cabins) or (N, n,
        6)."""
        if isinstance(desired, DesiredTrack):
            if len(desired.index) != n_cabins:
                raise TensegrityError(
                    f"desired motions for {len(desired.index)} cabins, not {n_cabins}"
                )
            return desired
        t, q, qd, qdd = (np.asarray(x, dtype=float) for x in desired)
        if q.ndim == 2:
            q, qd, qdd = q[None], qd[None], qdd[None]
        if (
            q.shape[0] not in (1, n_cabins)
            or not q.shape == qd.shape == qdd.shape
            or q.shape[1:] != (len(t), 6)
        ):
            raise TensegrityError(
                f"desired motion of shape {q.shape} does "
                f"not fit {n_cabins} cabins on {len(t)} steps"
            )
        index = np.zeros(n_cabins, dtype=np.int64) if q.shape[0] == 1 else np.arange(n_cabins)
        return cls(t, q, qd, qdd, index)

    def at(self, i: int) -> DesiredState:
        """Every cabin's desired state at row ``i`` (one row per cabin, or (6,) rows when all fly
        one motion)."""
        if len(self.q) == 1:
            return DesiredState(float(self.t[i]), self.q[0, i], self.qd[0, i], self.qdd[0, i])
        k = self.index
        return DesiredState(float(self.t[i]), self.q[k, i], self.qd[k, i], self.qdd[k, i])

    def of_cabin(self, s: int, rows=slice(None)) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(q^d, q̇^d, q̈^d) of cabin ``s`` on ``rows``."""
        k = self.index[s]
        return self.q[k, rows], self.qd[k, rows], self.qdd[k, rows]


def steps_to_fly(
    track: DesiredTrack, domains, dt: float, t_end: float
) -> tuple[int, np.ndarray, list]:
    """(n, per-cabin steps before the desired motion leaves D, the fault that ends each there or
    None)."""
    n = min(len(track.t), int(round(t_end / dt)) + 1)
    n_run = np.full(len(domains), n)
    ends: list[Fault | None] = []
    for s, domain in enumerate(domains):
        viol = first_violations(domain, track.of_cabin(s, slice(0, n))[0])
        hit = np.nonzero(viol >= 0)[0]
        if hit.size:
            n_run[s] = hit[0]
            ends.append(desired_left_domain(float(track.t[hit[0]]), int(viol[hit[0]])))
        else:
            ends.append(None)
    return n, n_run, ends


def run_closed_loop_reference(
    plant,
    controller,
    desired,
    domain: Domain,
    *,
    passive_rest_lengths=None,
    stiffness=None,
    bar_diameter: float,
    t_end: float,
    on_fault: str = "record",
) -> RunResult:
    """Fly ``plant`` along ``desired`` = (t, q^d, q̇^d, q̈^d) on the plain loop, whatever the plant
    (the arguments of :func:`~tensegrity_mj.compiled.closed_loop.run_closed_loop`)."""
    controller = as_controller(controller, passive_rest_lengths, stiffness)
    return run_cabins_reference(
        [plant],
        controller,
        DesiredTrack.of(desired, 1),
        [domain],
        bar_diameter=bar_diameter,
        t_end=t_end,
        on_fault=on_fault,
    )[0]


def run_cabins_reference(
    plants,
    controller,
    track: DesiredTrack,
    domains,
    *,
    bar_diameter: float,
    t_end: float,
    on_fault: str = "record",
) -> list[RunResult]:
    """The plain loop: a :class:`~.stepper.Stepper` stepped along the track, every live cabin
    through the Plant and Controller interfaces; the monitors see each row at once with
    ``on_fault='stop'``, else the whole history once at the end. The track is checked against D
    whole, once (:func:`steps_to_fly`): each cabin's run ends where its desired motion leaves D."""
    track = DesiredTrack.of(track, len(plants))
    n, n_run, ends = steps_to_fly(track, domains, float(plants[0].dt), t_end)
    leaving: dict[int, list] = {}  #: row → the cabins whose desired motion leaves D there
    for s, end in enumerate(ends):
        if end is not None:
            leaving.setdefault(int(n_run[s]), []).append(s)
    stepper = Stepper(plants, controller, domains, bar_diameter=bar_diameter, on_fault=on_fault)
    stepper.reset(rows=n)
    for i in range(n):
        for s in leaving.get(i, ()):
            if stepper.live[s]:
                stepper.end(s, ends[s])
        stepper.step(track.at(i), inside=True)
        if not stepper.n_live:
            break
    return stepper.results()


def guarantee_holds(result: RunResult, params) -> bool:
    """Eq 39 along a run: ‖q̃(t)‖ ≤ (c1‖q̃0‖ + c2‖q̃̇0‖)e^{−γt} + r at every recorded step."""
    err = np.linalg.norm(result.q - result.q_des, axis=1)
    derr0 = float(np.linalg.norm(result.qd[0] - result.qd_des[0]))
    return bool(np.all(err <= params.guarantee(result.t - result.t[0], float(err[0]), derr0)))
