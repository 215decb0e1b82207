"""The compiled fast path of the closed loop: set-up around :func:`tensegrity_mj.loop.kernels.fly`.

It applies to MuJoCo plants (each with its own model: rest lengths are written into it)
flown by the paper's controller (:class:`~tensegrity_mj.control.TrackingController`) with
faults recorded, when numba is installed. The run is one compiled call: every cabin in
parallel over the cores (numba's threads), every step with MuJoCo called from compiled code.
The monitors then run on the recorded histories (:func:`~.monitors.detect_faults`, the same
function the reference loop calls per step), so both paths report the same faults.
"""

from __future__ import annotations

import ctypes
import functools
import glob
import os

import numpy as np

from ..control import TrackingController
from ..errors import SimulationError
from . import kernels as kn
from .closed_loop import DesiredTrack, RunResult, singular_stop, steps_to_fly
from .monitors import Fault, detect_faults, first_violations


def applies(plants, controller) -> bool:
    """Whether the compiled path can fly these plants with this controller."""
    if not kn.enabled() or not isinstance(controller, TrackingController) or _mujoco_functions() is None:
        return False
    from ..plants.mujoco_plant import MujocoPlant

    if not all(type(p) is MujocoPlant for p in plants):
        return False
    models = [p.model for p in plants]
    if len({id(m) for m in models}) != len(models):
        return False  # cabins sharing a model would share their rest lengths
    first = models[0]
    return all(m.nq == 7 and m.nv == 6 and m.ntendon == 12 and not m.opt.enableflags & _FWDINV
               and np.array_equal(m.ten_J_colind, first.ten_J_colind) and m.opt.timestep == first.opt.timestep
               for m in models)


_FWDINV = 1 << 4  #: mjENBL_FWDINV: mj_step would also compare forward and inverse dynamics


@functools.lru_cache(maxsize=1)
def _mujoco_functions() -> np.ndarray | None:
    """Addresses of the MuJoCo functions the kernel calls, in the loaded libmujoco (None if not found)."""
    import mujoco

    folder = os.path.dirname(mujoco.__file__)
    found = sorted(glob.glob(os.path.join(folder, "libmujoco.so*")) + glob.glob(os.path.join(folder, "libmujoco*.dylib"))
                   + glob.glob(os.path.join(folder, "mujoco.dll")))
    if not found:
        return None
    lib = ctypes.CDLL(found[0])
    try:
        return np.array([ctypes.cast(getattr(lib, n), ctypes.c_void_p).value for n in kn.MUJOCO_FUNCTIONS],
                        dtype=np.uint64)
    except AttributeError:  # pragma: no cover (a libmujoco without these exports)
        return None


def desired_rows(track: DesiredTrack, n: int) -> tuple[np.ndarray, np.ndarray]:
    """([q^d q̇^d q̈^d] rows of each motion (K, n, 18), the motion of each cabin (N,)): cabins share rows."""
    rows = np.concatenate([track.q[:, :n], track.qd[:, :n], track.qdd[:, :n]], axis=-1)
    return np.ascontiguousarray(rows), np.ascontiguousarray(track.index, dtype=np.int64)


def run(plants, controller: TrackingController, track: DesiredTrack, domains, *, bar_diameter: float, t_end: float,
        record: bool = True, threads: int | None = None) -> list[RunResult]:
    """Fly every cabin in one compiled call; a RunResult per cabin (see the module docstring)."""
    import numba

    from ..model.prestress import PSI0
    from ..plants.mujoco_plant import DIVERGENCE_WARNINGS, quiet_warnings

    n_cab = len(plants)
    n, n_run, ends = steps_to_fly(track, domains, plants[0].dt, t_end)
    handles = [p.native() for p in plants]
    fp, ip = kn.pack(controller, PSI0, handles[0].sites, plants[0].model)
    des, des_index = desired_rows(track, n)
    hist = np.full((n_cab, n if record else 1, kn.WIDTH), np.nan)
    st = np.empty((n_cab, 13))
    st[:, :12] = controller.passive_rest_lengths
    st[:, 12] = [p.psi_branch for p in plants]
    status = np.zeros(n_cab, dtype=np.int64)
    last = np.zeros(n_cab, dtype=np.int64)
    addr = np.stack([h.addresses for h in handles])
    dims = np.array([handles[0].nsite, handles[0].ten_j_nnz, handles[0].nwarning], dtype=np.int64)
    integrator = np.array([h.integrator for h in handles], dtype=np.int64)
    warn_cols = np.array(DIVERGENCE_WARNINGS, dtype=np.int64)
    saved_threads = numba.get_num_threads()
    try:
        numba.set_num_threads(max(1, min(threads or saved_threads, saved_threads, n_cab)))
        with quiet_warnings():
            kn.fly(n_run.astype(np.int64), record, addr, dims, integrator, _mujoco_functions(), warn_cols, des,
                   des_index, fp, ip, st, hist, status, last)
    finally:
        numba.set_num_threads(saved_threads)
        for s, p in enumerate(plants):
            p.adopt(st[s, 12])
    if not record:
        return [timing_result(hist[s], int(last[s]), track, controller, plants[s].dt) for s in range(n_cab)]
    return [_result(hist[s, :last[s]], track, s, status[s], ends[s], plants[s], controller, domains[s], bar_diameter)
            for s in range(n_cab)]


def _result(h, track: DesiredTrack, s: int, status: int, end: Fault | None, plant, controller, domain,
            bar_diameter: float) -> RunResult:
    """A MuJoCo cabin's RunResult (its least bar distances come from the kernel)."""
    from ..plants.mujoco_plant import divergence_cause

    def diverged(t_end: float) -> str:
        return f"MuJoCo diverged in the step ending at t = {t_end:.6g} s ({divergence_cause(plant.data)})"

    return history_result(h, track, s, status, end, controller, domain, bar_diameter, plant.dt,
                          dist=h[:, kn.DIST].copy(), diverged=diverged)


def history_result(h, track: DesiredTrack, s: int, status: int, end: Fault | None, controller, domain,
                   bar_diameter: float, dt: float, *, dist, diverged) -> RunResult:
    """A cabin's RunResult from its history rows (:mod:`.kernels`' layout), with the monitors run on them.

    ``dist`` (n,) holds the least base-bar/cabin-bar distances; ``diverged(t_end)`` words a
    divergence in the step ending at t_end. Shared by every compiled path (numba, Warp).
    """
    last = len(h)
    col = lambda a, w: np.ascontiguousarray(h[:, a:a + w])  # noqa: E731
    q, rest, lengths = col(kn.Q, 6), col(kn.REST, 12), col(kn.LEN, 12)
    tension = np.maximum(controller.stiffness / rest * (lengths - rest), 0.0)  # rates k/l_r, as the reference's
    slack = tension <= 0.0
    slack[:, controller.tracker.active_index] |= h[:, kn.SLACK:kn.SLACK + 6] > 0.5
    t = np.asarray(track.t[:last], dtype=float)
    faults, _ = detect_faults(t, slack, dist, first_violations(domain, q), h[:, kn.COND].copy(), bar_diameter)
    stop_reason = None
    if status == kn.DIVERGED:
        stop_reason = str(SimulationError(diverged(float(t[-1]) + dt)))
        faults.append(Fault(float(t[-1]), "divergence", stop_reason))
    elif status == kn.SINGULAR:
        stop_reason = singular_stop(float(t[-1]), faults)
    elif end is not None:
        faults.append(end)
        stop_reason = end.detail
    q_des, qd_des, qdd_des = (np.array(x) for x in track.of_cabin(s, slice(0, last)))
    return RunResult(t=t, q=q, qd=col(kn.QD, 6), qdd=col(kn.QDD, 6), q_des=q_des, qd_des=qd_des, qdd_des=qdd_des,
                     rest_lengths=rest, tensions=tension, requested_tensions=col(kn.REQ, 6), slack=slack,
                     min_bar_distance=dist, control=col(kn.U, 6), faults=faults, stop_reason=stop_reason,
                     active=controller.active, dt=dt)


def timing_result(h, last: int, track: DesiredTrack, controller, dt: float) -> RunResult:
    """record=False: only the last row was kept; the result carries it (and the steps flown in ``t``)."""
    empty = np.empty((0, 6))
    return RunResult(t=np.asarray(track.t[:last], dtype=float), q=h[:, kn.Q:kn.Q + 6], qd=h[:, kn.QD:kn.QD + 6],
                     qdd=h[:, kn.QDD:kn.QDD + 6], q_des=empty, qd_des=empty, qdd_des=empty,
                     rest_lengths=h[:, kn.REST:kn.REST + 12], tensions=np.empty((0, 12)),
                     requested_tensions=h[:, kn.REQ:kn.REQ + 6], slack=np.empty((0, 12), bool),
                     min_bar_distance=np.empty(0), control=h[:, kn.U:kn.U + 6], faults=[], stop_reason=None,
                     active=controller.active, dt=dt)
