"""A plant-agnostic harness: run any :class:`~tensegrity_mj.plants.Plant` and compare it with the
analytic reference.

A *plant factory* is a callable ``factory(design, dt, integrator) -> Plant``. MuJoCo's is
:func:`mujoco_factory`; another engine joins every case by supplying its own factory (see
``docs/validation.md``). The reference is the analytic model integrated with DOP853 at
rtol = atol = 1e-13 (:func:`reference`), whose error is below every threshold used here.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from analytic.integrate import simulate

REF_TOL = 1e-13  #: DOP853 rtol = atol of the reference


def mujoco_factory(design, dt: float, integrator: str = "rk4"):
    from tensegrity_mj.plants.mujoco_plant import MujocoPlant

    return MujocoPlant(design, dt=dt, integrator=integrator)


@dataclasses.dataclass
class Response:
    t: np.ndarray
    q: np.ndarray
    qd: np.ndarray
    slack_first: tuple | None = None  #: (time, tendon number) of the first slack seen, if any


def free_response(plant, q0, qd0, duration: float, sample_period: float, *, energy=None,
                  detect_slack: bool = False) -> Response:
    """Step ``plant`` from (q0, q̇0) with the prestress rest lengths held; sample every ``sample_period``.

    ``sample_period`` must be a whole number of steps. With ``detect_slack`` the plant is read
    at every step until a tendon is at or below its rest length, and that first step is recorded.
    ``energy``, if given, is a callable on the plant
    returning its total energy; it is sampled too (returned as ``Response.energy``).
    """
    every = int(round(sample_period / plant.dt))
    if every < 1 or abs(every * plant.dt - sample_period) > 1e-9 * sample_period:
        raise ValueError(f"sample period {sample_period} is not a multiple of dt = {plant.dt}")
    n = int(round(duration / plant.dt))
    rest = plant.design.prestress.rest_lengths
    plant.reset(q0, qd0)
    plant.set_tendons(rest, plant.design.stiffness / rest)
    r = plant.read()
    ts, qs, qds, es = [0.0], [r.q], [r.qd], [energy(plant)] if energy else []
    slack = None if detect_slack else ()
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
                    es.append(energy(plant))
    out = Response(np.array(ts), np.array(qs), np.array(qds), slack or None)
    if energy:
        out.energy = np.array(es)
    return out


def reference(design, q0, qd0, t_eval, *, variant: str = "rigid", stop_on_slack: bool = False):
    """The analytic reference on ``t_eval`` (DOP853 at :data:`REF_TOL`)."""
    return simulate(design, variant, q0, qd0, (0.0, float(t_eval[-1])), t_eval=t_eval, rtol=REF_TOL, atol=REF_TOL,
                    stop_on_slack=stop_on_slack)


def errors(resp: Response, ref) -> tuple[float, float]:
    """(max position error m, max angle error rad) of a response against the reference."""
    n = min(len(resp.t), len(ref.t))
    e = np.abs(resp.q[:n] - ref.q[:n])
    return float(e[:, 3:].max()), float(e[:, :3].max())


def observed_order(dts, errs, floor: float) -> float:
    """Least-squares slope of log(error) vs log(dt) over the points well above the round-off floor."""
    dts, errs = np.asarray(dts), np.asarray(errs)
    keep = errs > 100 * floor
    if keep.sum() < 2:
        keep = np.argsort(dts)[-2:]
    return float(np.polyfit(np.log(dts[keep]), np.log(errs[keep]), 1)[0])
