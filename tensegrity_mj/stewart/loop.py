"""The Stewart platform's closed loop: desired motion → leg controller → leg forces, every step.

Each control period k (length dt, zero-order hold): read the plant at t_k
(:class:`~.plant.LegReadings`), ask the controller for the leg forces at the desired
q^d, q̇^d, q̈^d of t_k (a :class:`~tensegrity_mj.control.DesiredState`), write them
(:meth:`~.plant.StewartPlant.set_legs`), advance dt. The monitors (:mod:`.monitors`) report the
legs' stroke, speed, force, joint-angle and clearance faults when they start; the state
leaving the domain, the desired motion leaving it (which ends the run, as in the tensegrity's
loop) and divergence use the tensegrity's own :class:`~tensegrity_mj.loop.monitors.Fault`
kinds. ``on_fault='stop'`` ends the run at the first fault.

This is the tensegrity loop's plain reference loop (``run_cabins_reference``) for one cabin,
with legs where it has tendons; :class:`StewartRun` carries the same time histories under the
same names (``t``, ``q``, ``qd``, ``qdd``, ``q_des``, ``qd_des``, ``qdd_des``, ``faults``,
``stop_reason``, ``dt``), so the flight metrics read either.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from ..control import DesiredState
from ..errors import ControllerError, SimulationError
from ..loop.monitors import CHANNELS, Domain, Fault, desired_left_domain, first_violations
from .control import LegCommand
from .monitors import LegRows, detect_leg_faults


@dataclasses.dataclass
class StewartRun:
    """Time histories of a Stewart closed-loop run (arrays share the first axis, time)."""

    t: np.ndarray
    q: np.ndarray
    qd: np.ndarray
    qdd: np.ndarray  #: left limit at t_k: reached with the forces of period k − 1
    q_des: np.ndarray
    qd_des: np.ndarray
    qdd_des: np.ndarray
    leg_lengths: np.ndarray  #: (n, 6) measured, m
    leg_rates: np.ndarray  #: (n, 6) measured, m/s
    leg_lengths_des: np.ndarray  #: (n, 6) the controller's L^d (NaN if it gives none)
    leg_forces: np.ndarray  #: (n, 6) applied over [t_k, t_k+1), N
    requested_forces: np.ndarray  #: (n, 6) asked for before the force limit (NaN if not given)
    universal: np.ndarray  #: (n, 6, 2) hinge angles, rad
    spherical: np.ndarray  #: (n, 6) spherical tilts, rad
    min_leg_distance: np.ndarray  #: (n,) least distance between leg axes, m
    faults: list
    stop_reason: str | None
    dt: float

    def arrays(self) -> dict:
        return {
            f.name: getattr(self, f.name)
            for f in dataclasses.fields(self)
            if isinstance(getattr(self, f.name), np.ndarray)
        }


def _checked(out, t: float) -> LegCommand:
    if not isinstance(out, LegCommand):
        raise ControllerError(
            f"the leg controller returned {type(out).__name__} at t = {t:.4g} s: expected a "
            "LegCommand"
        )
    forces = np.asarray(out.forces, dtype=float)
    if forces.shape != (6,) or not np.isfinite(forces).all():
        raise ControllerError(
            f"the leg controller's forces at t = {t:.4g} s must be 6 finite numbers (N), "
            f"got shape {forces.shape}"
        )
    return out


class _Rows:
    def __init__(self, n: int):
        self.q, self.qd, self.qdd = (np.full((n, 6), np.nan) for _ in range(3))
        self.lengths, self.rates, self.lengths_des = (np.full((n, 6), np.nan) for _ in range(3))
        self.forces, self.requested = np.full((n, 6), np.nan), np.full((n, 6), np.nan)
        self.universal, self.spherical = np.full((n, 6, 2), np.nan), np.full((n, 6), np.nan)
        self.distances = np.full((n, 15), np.nan)

    def record(self, i: int, r, cmd: LegCommand) -> None:
        self.q[i], self.qd[i], self.lengths[i], self.rates[i] = r.q, r.qd, r.lengths, r.rates
        self.forces[i] = cmd.forces
        if cmd.requested is not None:
            self.requested[i] = cmd.requested
        if cmd.lengths is not None:
            self.lengths_des[i] = cmd.lengths
        self.universal[i], self.spherical[i] = r.universal, r.spherical

    def monitored(self, t, rows: slice) -> LegRows:
        requested = np.where(
            np.isnan(self.requested[rows]), self.forces[rows], self.requested[rows]
        )
        return LegRows(
            t[rows],
            self.lengths[rows],
            self.rates[rows],
            requested,
            self.universal[rows],
            self.spherical[rows],
            self.distances[rows],
        )


def _stepper(controller, t, q, qd, qdd):
    """``(reading, i) -> command`` for step i: a controller with ``references`` and ``command``
    (:class:`~.control.LegServo`) gets its references for the whole track at once, any other is
    called with the step's :class:`~tensegrity_mj.control.DesiredState`."""
    if hasattr(controller, "references") and hasattr(controller, "command"):
        refs = controller.references(q, qd, qdd)
        return lambda r, i: controller.command(r, refs[0][i], refs[1][i], refs[2][i])
    return lambda r, i: controller(r, DesiredState(float(t[i]), q[i], qd[i], qdd[i]))


def _domain_faults(t, q, domain: Domain | None) -> list[Fault]:
    """``state_left_domain`` where the state leaves the domain (first, and after each return)."""
    if domain is None:
        return []
    viol = first_violations(domain, q)
    out = viol >= 0
    start = np.nonzero(out & ~np.concatenate([[False], out[:-1]]))[0]
    return [
        Fault(float(t[i]), "state_left_domain", f"state left D in {CHANNELS[viol[i]]}")
        for i in start
    ]


def run_stewart(
    plant,
    controller,
    desired,
    *,
    t_end: float,
    domain: Domain | None = None,
    on_fault: str = "record",
) -> StewartRun:
    """Fly ``plant`` along ``desired`` = (t, q^d, q̇^d, q̈^d) ((n,) and (n, 6) arrays on the plant's
    step grid) with ``controller`` (reading, DesiredState) -> :class:`~.control.LegCommand`.

    ``domain``: a box in q (e.g. :func:`~.workspace.domain_of` of the workspace); the run ends
    where the desired motion leaves it, and the state leaving it is recorded. ``on_fault='stop'``
    ends at the first fault of any kind; ``'record'`` only on divergence and the desired motion
    leaving the domain.
    """
    if on_fault not in ("stop", "record"):
        raise ValueError(f"on_fault must be 'stop' or 'record', got {on_fault!r}")
    t, q_des, qd_des, qdd_des = (np.asarray(x, dtype=float) for x in desired)
    if q_des.shape != (len(t), 6) or qd_des.shape != q_des.shape or qdd_des.shape != q_des.shape:
        raise SimulationError(
            f"desired motion of shape {q_des.shape} does not fit {len(t)} steps of 6 coordinates"
        )
    n = min(len(t), int(round(t_end / plant.dt)) + 1)
    end_fault = None
    if domain is not None:
        viol = first_violations(domain, q_des[:n])
        hit = np.nonzero(viol >= 0)[0]
        if hit.size:
            n, end_fault = int(hit[0]), desired_left_domain(float(t[hit[0]]), int(viol[hit[0]]))
    rows = _Rows(n)
    faults, flags, stop, last = [], None, None, n
    step_command = _stepper(controller, t[:n], q_des[:n], qd_des[:n], qdd_des[:n])
    if n:
        rows.qdd[0] = plant.acceleration()
    for i in range(n):
        r = plant.read()
        cmd = _checked(step_command(r, i), float(t[i]))
        plant.set_legs(cmd.forces)
        rows.record(i, r, cmd)
        if on_fault == "stop":
            rows.distances[i] = plant.geometry.leg_distances(r.q)
            new, flags = detect_leg_faults(rows.monitored(t, slice(i, i + 1)), plant.limits, flags)
            new += _domain_faults(t[i : i + 1], r.q[None], domain)
            if new:
                faults += new
                stop, last = (
                    f"stopped on fault: {new[0].kind} at t = {t[i]:.4g} s ({new[0].detail})",
                    i + 1,
                )
                break
        if i == n - 1:
            break
        try:
            plant.step()
        except SimulationError as exc:
            faults.append(Fault(float(t[i]), "divergence", str(exc)))
            stop, last = str(exc), i + 1
            break
        rows.qdd[i + 1] = plant.acceleration()
    if on_fault == "record":  # the monitors observed only: run them on the histories once
        rows.distances[:last] = plant.geometry.leg_distances(rows.q[:last])
        faults = (
            detect_leg_faults(rows.monitored(t, slice(0, last)), plant.limits)[0]
            + _domain_faults(t[:last], rows.q[:last], domain)
            + faults
        )
        faults.sort(
            key=lambda f: f.time
        )  # stable: within a time, legs first, then the domain, then divergence
    if end_fault is not None and stop is None:
        faults.append(end_fault)
    sl = slice(0, last)
    return StewartRun(
        t[sl].copy(),
        rows.q[sl],
        rows.qd[sl],
        rows.qdd[sl],
        q_des[sl].copy(),
        qd_des[sl].copy(),
        qdd_des[sl].copy(),
        rows.lengths[sl],
        rows.rates[sl],
        rows.lengths_des[sl],
        rows.forces[sl],
        rows.requested[sl],
        rows.universal[sl],
        rows.spherical[sl],
        np.nanmin(rows.distances[sl], axis=1) if last else np.zeros(0),
        faults,
        stop or (end_fault.detail if end_fault else None),
        float(plant.dt),
    )
