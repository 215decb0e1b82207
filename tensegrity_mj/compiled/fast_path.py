"""The compiled fast path of the closed loop: set-up around :mod:`.kernels`' runs.

One loop body (:func:`~.kernels.command_row`: the paper's controller and the monitors'
inputs) with two plant back-ends, which differ only in reading the state and advancing one
period:

* MuJoCo plants (:func:`~.kernels.fly`): MuJoCo's C functions called by address on each
  cabin's own model and data (rest lengths are written into the model, so cabins never share one);
* analytic plants with the compiled RK4 (``integrator="rk4"``, :func:`~.kernels.fly_analytic`):
  the state is q, q̇ itself; lengths, A and the bars come from ``analytic.compiled.kinematics``,
  each period is ``analytic.compiled.rk4_steps``. The DOP853 analytic plant stays on the
  reference loop: it is the tight-tolerance reference the others are checked against.

Either applies when every cabin is of one kind, flown by the paper's controller
(:class:`~tensegrity_mj.control.TrackingController`) with faults recorded, with numba
installed. The run is one compiled call: every cabin in parallel over the cores (numba's
threads). The monitors then run on the recorded histories
(:func:`~tensegrity_mj.loop.monitors.detect_faults`,
the same function the reference loop calls per step), so both paths report the same faults.
Afterwards each plant holds the state, time and tendons the reference loop would leave it with.
"""

from __future__ import annotations

import contextlib
import ctypes
import dataclasses
import functools
import glob
import os

import numpy as np

from ..control import TrackingController
from ..errors import SimulationError
from ..loop.monitors import Fault, detect_faults, first_violations, singular_active_set
from ..loop.reference import DesiredTrack, steps_to_fly
from ..loop.stepper import RunResult
from ..model.tendons import spring_tensions
from . import kernels as kn
from . import layout as ly


def applies(plants, controller) -> bool:
    """Whether the compiled path can fly these plants with this controller."""
    return backend(plants, controller) is not None


def backend(plants, controller) -> str | None:
    """The compiled path's plant back-end for these plants and this controller ('mujoco',
    'analytic'), or None."""
    if not kn.enabled() or not isinstance(controller, TrackingController):
        return None
    return _backend(plants)


def _backend(plants) -> str | None:
    """'mujoco' or 'analytic' when every plant is of that kind and the compiled path can fly them,
    else None."""
    from ..plants.analytic_plant import AnalyticPlant
    from ..plants.mujoco_plant import MujocoPlant

    if len({id(p) for p in plants}) != len(plants):
        return None  # one plant flown twice
    if all(type(p) is MujocoPlant for p in plants):
        return "mujoco" if _mujoco_functions() is not None and _mujoco_plants_fit(plants) else None
    if all(
        type(p) is AnalyticPlant and p.integrator == "rk4" and p.compiled and p.dt == plants[0].dt
        for p in plants
    ):
        return "analytic"
    return None


def _mujoco_plants_fit(plants) -> bool:
    models = [p.model for p in plants]
    if len({id(m) for m in models}) != len(models):
        return False  # cabins sharing a model would share their rest lengths
    import mujoco

    first = models[0]
    fwdinv = int(
        mujoco.mjtEnableBit.mjENBL_FWDINV
    )  # mj_step would also compare forward and inverse dynamics
    return all(
        m.nq == 7
        and m.nv == 6
        and m.ntendon == 12
        and not m.opt.enableflags & fwdinv
        and int(m.opt.integrator) in kn.INTEGRATORS_STEPPED
        and m.opt.timestep == first.opt.timestep
        and np.array_equal(m.ten_J_colind, first.ten_J_colind)
        for m in models
    )


@functools.lru_cache(maxsize=1)
def _mujoco_functions() -> np.ndarray | None:
    """Addresses of the MuJoCo functions the kernel calls, in the loaded libmujoco (None if not
    found)."""
    import mujoco

    folder = os.path.dirname(mujoco.__file__)
    found = sorted(
        glob.glob(os.path.join(folder, "libmujoco.so*"))
        + glob.glob(os.path.join(folder, "libmujoco*.dylib"))
        + glob.glob(os.path.join(folder, "mujoco.dll"))
    )
    if not found:
        return None
    lib = ctypes.CDLL(found[0])
    try:
        return np.array(
            [ctypes.cast(getattr(lib, n), ctypes.c_void_p).value for n in kn.MUJOCO_FUNCTIONS],
            dtype=np.uint64,
        )
    except AttributeError:  # pragma: no cover (a libmujoco without these exports)
        return None


def desired_rows(track: DesiredTrack, n: int) -> tuple[np.ndarray, np.ndarray]:
    """([q^d q̇^d q̈^d] rows of each motion (K, n, 18), the motion of each cabin (N,)): cabins share
    rows."""
    rows = np.concatenate([track.q[:, :n], track.qd[:, :n], track.qdd[:, :n]], axis=-1)
    return np.ascontiguousarray(rows), np.ascontiguousarray(track.index, dtype=np.int64)


@contextlib.contextmanager
def _threads(threads: int | None, n_cab: int):
    """numba's worker threads capped at ``threads`` (default every core) and at the cabins, restored
    after."""
    import numba

    saved = numba.get_num_threads()
    try:
        numba.set_num_threads(max(1, min(threads or saved, saved, n_cab)))
        yield
    finally:
        numba.set_num_threads(saved)


@dataclasses.dataclass
class _CompiledRun:
    """The arrays one compiled run shares with the kernels (see :func:`run`)."""

    n_run: np.ndarray  #: (N,) rows each cabin may fly
    record: bool
    des: np.ndarray  #: (K, n, 18) desired rows
    des_index: np.ndarray  #: (N,) motion of each cabin
    hist: np.ndarray  #: (N, n or 1, WIDTH) history rows
    st: np.ndarray  #: (N, 13) rest lengths of the last command, ψ branch
    status: np.ndarray  #: (N,) kernels.DONE, DIVERGED or SINGULAR
    last: np.ndarray  #: (N,) rows recorded


def run(
    plants,
    controller: TrackingController,
    track: DesiredTrack,
    domains,
    *,
    bar_diameter: float,
    t_end: float,
    record: bool = True,
    threads: int | None = None,
    back_end: str | None = None,
) -> list[RunResult]:
    """Fly every cabin in one compiled call; a RunResult per cabin (see the module docstring).

    ``back_end`` is :func:`backend`'s answer for these plants when the caller has it already."""
    n_cab, backend = len(plants), back_end or _backend(plants)
    n, n_run, ends = steps_to_fly(track, domains, plants[0].dt, t_end)
    des, des_index = desired_rows(track, n)
    st = np.empty((n_cab, 13))
    st[:, :12] = controller.passive_rest_lengths
    st[:, 12] = [
        getattr(p, "psi_branch", 0.0) for p in plants
    ]  # the analytic state's ψ needs no branch
    # a recorded row has every column written by the kernel and no row past a cabin's last is read,
    # so the histories need no fill (np.full would touch ~1 kB per cabin-step before the run); the
    # one row of record=False is read even for a cabin that never flew, so it starts as NaN
    hist = np.empty((n_cab, n, ly.WIDTH)) if record else np.full((n_cab, 1, ly.WIDTH), np.nan)
    f = _CompiledRun(
        n_run.astype(np.int64),
        record,
        des,
        des_index,
        hist,
        st,
        np.zeros(n_cab, dtype=np.int64),
        np.zeros(n_cab, dtype=np.int64),
    )
    with _threads(threads, n_cab):
        diverged = (_fly_mujoco if backend == "mujoco" else _fly_analytic)(plants, controller, f)
    if not record:
        return [
            timing_result(f.hist[s], int(f.last[s]), track, controller, plants[s].dt)
            for s in range(n_cab)
        ]
    return history_results(
        f.hist,
        f.last,
        f.status,
        ends,
        track,
        controller,
        domains,
        bar_diameter,
        plants[0].dt,
        dist=f.hist[:, :, ly.DIST],
        diverged=diverged,
    )


def _fly_mujoco(plants, controller: TrackingController, f: _CompiledRun) -> list:
    """MuJoCo cabins (kernels.fly); each plant adopts the state MuJoCo's data holds after. Returns
    the wording of a divergence per cabin."""
    from ..model.prestress import PSI0
    from ..plants.mujoco_plant import DIVERGENCE_WARNINGS, divergence_cause, quiet_warnings

    handles = [p.native() for p in plants]
    fp, ip = kn.pack(controller, PSI0, handles[0].sites, plants[0].model)
    addr = np.stack([h.addresses for h in handles])
    dims = np.array([handles[0].nsite, handles[0].ten_j_nnz, handles[0].nwarning], dtype=np.int64)
    integrator = np.array([h.integrator for h in handles], dtype=np.int64)
    try:
        with quiet_warnings():
            kn.fly(
                f.n_run,
                f.record,
                addr,
                dims,
                integrator,
                _mujoco_functions(),
                np.array(DIVERGENCE_WARNINGS, dtype=np.int64),
                f.des,
                f.des_index,
                fp,
                ip,
                f.st,
                f.hist,
                f.status,
                f.last,
            )
    finally:
        for s, p in enumerate(plants):
            p.adopt(f.st[s, 12])

    def worded(plant):
        return lambda t_end: (
            "MuJoCo diverged in the step ending at t = "
            f"{t_end:.6g} s ({divergence_cause(plant.data)})"
        )

    return [worded(p) for p in plants]


def _fly_analytic(plants, controller: TrackingController, f: _CompiledRun) -> list:
    """Analytic rk4 cabins (kernels.fly_analytic); each plant adopts the state, time and tendons it
    ends with. Returns the wording of a divergence per cabin."""
    from ..plants.analytic_plant import NON_FINITE, integration_failure

    native = [p.native() for p in plants]
    y = np.stack([c.y for c in native])
    tendons = np.stack([c.tendons for c in native])
    kn.fly_analytic(
        f.n_run,
        f.record,
        y,
        float(plants[0].dt),
        np.stack([c.consts for c in native]),
        tendons,
        f.des,
        f.des_index,
        kn.pack_controller(controller, 0.0),
        kn.pack_active(controller),
        f.st,
        f.hist,
        f.status,
        f.last,
    )
    for s, p in enumerate(plants):
        p.adopt(y[s], max(int(f.last[s]) - 1, 0), tendons[s, :12], tendons[s, 12:])

    def worded(plant):  # the step that failed started at the plant's time now (it was not counted)
        return lambda _t_end: str(integration_failure(plant.time, NON_FINITE))

    return [worded(p) for p in plants]


def history_results(
    hist,
    last,
    status,
    ends,
    track: DesiredTrack,
    controller,
    domains,
    bar_diameter: float,
    dt: float,
    *,
    dist,
    diverged,
) -> list[RunResult]:
    """Every cabin's RunResult from the histories (N, n, width) of a compiled run (:mod:`.kernels`'
    layout), with the monitors run on each; shared by every compiled path (numba, Warp).

    ``last`` (N,) rows recorded per cabin (rows past them are never read), ``status`` (N,) why each
    ended, ``ends`` the desired motion's exit from D per cabin (or None), ``dist`` (N, n) the least
    base-bar/cabin-bar distances, ``diverged[s](t_end)`` words a divergence in the step ending at
    t_end. The results' histories are views of ``hist`` (no copies: a batch's histories can be
    hundreds of MB); the tensions and slack flags are computed once for all cabins.
    """
    block = lambda a, w: hist[:, :, a : a + w]  # noqa: E731
    q, qd, qdd, rest, lengths, req, u = (
        block(a, w)
        for a, w in (
            (ly.Q, 6),
            (ly.QD, 6),
            (ly.QDD, 6),
            (ly.REST, 12),
            (ly.LEN, 12),
            (ly.REQ, 6),
            (ly.U, 6),
        )
    )
    with np.errstate(
        all="ignore"
    ):  # rows past a cabin's last hold whatever the allocator left there
        tension = spring_tensions(
            lengths, rest, controller.stiffness
        )  # rates k/l_r, as the reference's
    slack = tension <= 0.0
    slack[..., controller.tracker.active_index] |= hist[:, :, ly.SLACK : ly.SLACK + 6] > 0.5
    cond = hist[:, :, ly.COND]
    results = []
    for s in range(len(last)):
        r = slice(0, int(last[s]))
        t = np.asarray(track.t[r], dtype=float)
        faults, _ = detect_faults(
            t,
            slack[s, r],
            dist[s, r],
            first_violations(domains[s], q[s, r]),
            cond[s, r],
            bar_diameter,
        )
        stop_reason = _stop(int(status[s]), t, faults, ends[s], diverged[s], dt)
        q_des, qd_des, qdd_des = track.of_cabin(
            s, r
        )  # views: cabins flying one motion share its rows
        results.append(
            RunResult(
                t=t,
                q=q[s, r],
                qd=qd[s, r],
                qdd=qdd[s, r],
                q_des=q_des,
                qd_des=qd_des,
                qdd_des=qdd_des,
                rest_lengths=rest[s, r],
                tensions=tension[s, r],
                requested_tensions=req[s, r],
                slack=slack[s, r],
                min_bar_distance=dist[s, r],
                control=u[s, r],
                faults=faults,
                stop_reason=stop_reason,
                active=controller.active,
                dt=dt,
            )
        )
    return results


def _stop(status: int, t, faults: list, end: Fault | None, diverged, dt: float) -> str | None:
    """Why a cabin's run ended (the fault that says so appended to ``faults``), or None if it flew
    to the end."""
    if status == ly.DIVERGED:
        reason = str(SimulationError(diverged(float(t[-1]) + dt)))
        faults.append(Fault(float(t[-1]), "divergence", reason))
        return reason
    if status == ly.SINGULAR:
        fault, reason = singular_active_set(float(t[-1]))
        faults.append(fault)
        return reason
    if end is not None:
        faults.append(end)
        return end.detail
    return None


def timing_result(h, last: int, track: DesiredTrack, controller, dt: float) -> RunResult:
    """record=False: only the last row was kept; the result carries it (and the steps flown in
    ``t``)."""
    empty = np.empty((0, 6))
    return RunResult(
        t=np.asarray(track.t[:last], dtype=float),
        q=h[:, ly.Q : ly.Q + 6],
        qd=h[:, ly.QD : ly.QD + 6],
        qdd=h[:, ly.QDD : ly.QDD + 6],
        q_des=empty,
        qd_des=empty,
        qdd_des=empty,
        rest_lengths=h[:, ly.REST : ly.REST + 12],
        tensions=np.empty((0, 12)),
        requested_tensions=h[:, ly.REQ : ly.REQ + 6],
        slack=np.empty((0, 12), bool),
        min_bar_distance=np.empty(0),
        control=h[:, ly.U : ly.U + 6],
        faults=[],
        stop_reason=None,
        active=controller.active,
        dt=dt,
    )
