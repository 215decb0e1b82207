"""A plant-agnostic harness: run any :class:`~tensegrity_mj.plants.Plant` and compare it with the
analytic reference.

A *plant factory* is a callable ``factory(design, dt, integrator) -> Plant``; every case
drives plants through the Plant protocol only (reset, set_tendons, step, read, energy,
reset_equilibrium), so an engine joins every case by supplying its factory
(:mod:`.engines`, ``docs/validation.md``). The reference is the analytic model integrated
with DOP853 at rtol = atol = 1e-13 (:func:`reference`).
"""

from __future__ import annotations

import dataclasses
import time

import numpy as np

from analytic.integrate import simulate
from tensegrity_mj.errors import TensegrityError

from .thresholds import REF_TOL


def mujoco_factory(design, dt: float, integrator: str = "rk4"):
    from tensegrity_mj.plants.mujoco_plant import MujocoPlant

    return MujocoPlant(design, dt=dt, integrator=integrator)


@dataclasses.dataclass
class Response:
    t: np.ndarray
    q: np.ndarray
    qd: np.ndarray
    slack_first: tuple | None = None  #: (time, tendon number) of the first slack seen, if any
    energy: np.ndarray | None = None  #: total energy at the samples (J), when asked for
    wall_s: float = 0.0  #: wall time of the stepping loop (s), the plant's cost


def free_response(
    plant,
    q0,
    qd0,
    duration: float,
    sample_period: float,
    *,
    energy: bool = False,
    detect_slack: bool = False,
) -> Response:
    """Step ``plant`` from (q0, q̇0) with the prestress rest lengths held; sample every
    ``sample_period``.

    ``sample_period`` must be a whole number of steps. With ``detect_slack`` the plant is read
    at every step until a tendon is at or below its rest length, and that first step is recorded.
    With ``energy`` the plant's :meth:`~tensegrity_mj.plants.Plant.energy` is sampled too. One
    step is taken and undone before the clock starts, so a compiling engine (numba, Warp)
    is timed warm.
    """
    every = int(round(sample_period / plant.dt))
    if every < 1 or abs(every * plant.dt - sample_period) > 1e-9 * sample_period:
        raise TensegrityError(f"sample period {sample_period} is not a multiple of dt = {plant.dt}")
    n = int(round(duration / plant.dt))
    rest = plant.design.prestress.rest_lengths
    plant.reset(q0, qd0)
    plant.step()  # warm-up (compilation), undone by the reset below
    plant.reset(q0, qd0)
    plant.set_tendons(rest, plant.design.stiffness / rest)
    r = plant.read()
    ts, qs, qds, es = [0.0], [r.q], [r.qd], [plant.energy()] if energy else []
    slack: tuple | None = None if detect_slack else ()  # () when not watched
    start = time.perf_counter()
    for i in range(1, n + 1):
        plant.step()
        if slack is None or i % every == 0:
            r = plant.read()
            if slack is None:
                low = np.nonzero(r.lengths <= rest)[0]
                if low.size:
                    slack = (i * plant.dt, int(low[0]) + 1)
            if i % every == 0:
                ts.append(i * plant.dt)
                qs.append(r.q)
                qds.append(r.qd)
                if energy:
                    es.append(plant.energy())
    wall = time.perf_counter() - start
    return Response(
        np.array(ts),
        np.array(qs),
        np.array(qds),
        slack or None,
        np.array(es) if energy else None,
        wall,
    )


def reference(design, q0, qd0, t_eval, *, variant: str = "rigid", stop_on_slack: bool = False):
    """The analytic reference on ``t_eval`` (DOP853 at :data:`REF_TOL`)."""
    return simulate(
        design,
        variant,
        q0,
        qd0,
        (0.0, float(t_eval[-1])),
        t_eval=t_eval,
        rtol=REF_TOL,
        atol=REF_TOL,
        stop_on_slack=stop_on_slack,
    )


def errors(resp: Response, ref) -> tuple[float, float]:
    """(max position error m, max angle error rad) of a response against the reference."""
    n = min(len(resp.t), len(ref.t))
    e = np.abs(resp.q[:n] - ref.q[:n])
    return float(e[:, 3:].max()), float(e[:, :3].max())


def observed_order(dts, errs, usable=None) -> float | None:
    """Least-squares slope of log(error) against log(dt) over the ``usable`` steps (all by default).

    The caller picks the usable steps a priori (where the predicted truncation error stands
    well above the rounding floor); with fewer than two the order is not observable (None).
    """
    dts, errs = np.asarray(dts, float), np.asarray(errs, float)
    keep = np.ones(len(dts), bool) if usable is None else np.asarray(usable, bool)
    keep &= errs > 0
    if keep.sum() < 2:
        return None
    return float(np.polyfit(np.log(dts[keep]), np.log(errs[keep]), 1)[0])
