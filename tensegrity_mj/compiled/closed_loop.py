"""The closed loop as users call it: the compiled fast path where it applies, else the reference.

:func:`run_closed_loop` (one plant) and :func:`run_cabins` (several) fly MuJoCo plants and
analytic plants with the compiled RK4, flown by the paper's controller with faults recorded,
on the compiled fast path (:mod:`.fast_path`); every other plant, controller or fault policy on
the reference loop (:func:`~tensegrity_mj.loop.reference.run_cabins_reference`, a for-loop over
the :class:`~tensegrity_mj.loop.stepper.Stepper`). Both compute the same maths and report the
same faults; ``fast=False`` forces the reference. The loop's types are re-exported here, so one
import serves a run::

    from tensegrity_mj.compiled.closed_loop import Domain, run_closed_loop
"""

from __future__ import annotations

from ..errors import TensegrityError
from ..loop.monitors import CHANNELS, SINGULAR_COND, Domain, Fault
from ..loop.reference import DesiredTrack, run_cabins_reference, run_closed_loop_reference
from ..loop.stepper import RunResult, as_controller

__all__ = [
    "CHANNELS",
    "SINGULAR_COND",
    "DesiredTrack",
    "Domain",
    "Fault",
    "RunResult",
    "run_cabins",
    "run_cabins_reference",
    "run_closed_loop",
    "run_closed_loop_reference",
]


def run_closed_loop(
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
    fast: bool | None = None,
) -> RunResult:
    """Fly ``plant`` along ``desired`` = (t, q^d, q̇^d, q̈^d) on its step grid with ``controller``.

    ``controller`` is any :class:`~tensegrity_mj.control.Controller`, or a
    :class:`~tensegrity_mj.control.RobustTracker` with ``passive_rest_lengths`` (12,) for the
    tendons outside its active set and the tendons' ``stiffness`` k (12,). ``on_fault='stop'``
    stops at the first fault of any kind; ``'record'`` (default) records slack, touching bars,
    leaving D and near-singular A^a, and stops only on divergence, on a singular A^a or when the
    desired motion leaves D. ``fast`` forces (True) or forbids (False) the compiled fast path;
    None takes it where it applies.
    """
    return run_cabins(
        [plant],
        controller,
        desired,
        [domain],
        passive_rest_lengths=passive_rest_lengths,
        stiffness=stiffness,
        bar_diameter=bar_diameter,
        t_end=t_end,
        on_fault=on_fault,
        fast=fast,
    )[0]


def run_cabins(
    plants,
    controller,
    desired,
    domains,
    *,
    passive_rest_lengths=None,
    stiffness=None,
    bar_diameter: float,
    t_end: float,
    on_fault: str = "record",
    fast: bool | None = None,
    record: bool = True,
    threads: int | None = None,
) -> list[RunResult]:
    """Fly N cabins (``plants``, each with its domain) with one controller; a RunResult per cabin.

    ``desired`` holds one motion for all cabins ((n, 6) arrays) or one each ((N, n, 6)).
    ``record=False`` (fast path only) keeps only the last row of each history, for timing.
    ``threads`` caps the fast path's worker threads (default: every core).
    """
    if on_fault not in ("stop", "record"):
        raise TensegrityError(f"on_fault must be 'stop' or 'record', got {on_fault!r}")
    plants = list(plants)
    controller = as_controller(controller, passive_rest_lengths, stiffness)
    track = DesiredTrack.of(desired, len(plants))
    from . import fast_path  # numba loads only when a run may take it

    back_end = fast_path.backend(plants, controller) if on_fault == "record" else None
    eligible = back_end is not None
    if fast and not eligible:
        raise TensegrityError(
            "the compiled fast path needs MuJoCo plants or analytic plants with integrator "
            "'rk4', the paper's controller, on_fault='record' and numba "
            "(pip install 'tensegrity-mj[perf]')"
        )
    if eligible and fast is not False:
        return fast_path.run(
            plants,
            controller,
            track,
            domains,
            bar_diameter=bar_diameter,
            t_end=t_end,
            record=record,
            threads=threads,
            back_end=back_end,
        )
    if not record:
        raise TensegrityError("record=False needs the compiled fast path")
    return run_cabins_reference(
        plants,
        controller,
        track,
        domains,
        bar_diameter=bar_diameter,
        t_end=t_end,
        on_fault=on_fault,
    )
