"""The batched closed loop on MuJoCo Warp: N cabins as the N worlds of one device model.

What runs on the device (Warp's CPU device, or a GPU), every step, for every world at once:

* :func:`~.warp_kernels.control_step` — the paper's controller (eq 41, T^a = A^a⁻¹(u0 − u),
  eq 38) from MuJoCo Warp's own state, tendon lengths and sparse tendon Jacobian; the rest
  lengths and spring rates written into the world's rows of the model's batched
  ``tendon_lengthspring`` / ``tendon_stiffness``; one history row; the world's status;
* MuJoCo Warp's velocity and acceleration stages with the new tendons (the position stage
  was done at the end of the previous step), ``solve_m`` and
  :func:`~.warp_kernels.finish_row` for the row's left-limit q̈, the model's integrator
  (RK4 for the generated model) and the position stage at the new state — the work of one
  ``mujoco_warp.step``, its position stage moved to the end so the controller can read it.

The whole step is captured once as a graph and replayed (a CUDA graph on a GPU; on Warp's
CPU device its recorded launches, ~15× faster than launching each kernel from Python); the
step index lives on the device, so one graph serves every step. Nothing is copied to the
host per step: the history rows stay in a device buffer of ``chunk`` rows (columns × worlds,
so the writes of a row coalesce) that is copied back once per ``chunk`` steps (the whole run when it
fits :data:`HISTORY_BUDGET`), with the status and row count of every world at the end. The monitors
then run on the host on those histories (:func:`~tensegrity_mj.loop.monitors.detect_faults`, the
function every path uses), and each cabin's :class:`~tensegrity_mj.loop.stepper.RunResult` is built
as the numba fast path builds it.

Per-world model fields: each cabin's design is compiled to its own mesh-free MuJoCo model
(:func:`~tensegrity_mj.plants.mujoco_plant.physics_model`); every model field that differs
between them (mass, inertia and the quantities MuJoCo derives from them) is a batched field of
the device model, one row per world (``mujoco_warp.put_model(..., batch_sizes=...)``); a field
that differs but cannot be batched is refused. Each world starts at rest in its own
``equilibrium`` keyframe. Precision is float32 throughout (MuJoCo Warp's), the state and the
controller alike; :data:`PRECISION` records it in the results.
"""

from __future__ import annotations

import contextlib
import dataclasses
import functools
import importlib
import time

import numpy as np

from ..control import TrackingController
from ..errors import TensegrityError
from ..loop.monitors import min_cross_bar_distances
from ..loop.reference import DesiredTrack, steps_to_fly
from ..loop.stepper import RunResult
from ..model.coordinates import paper_state
from ..model.geometry import BARS
from ..model.prestress import PSI0
from . import kernels as kn
from . import layout as ly

PRECISION = "float32"
EXTRA = "engines"  #: the pip extra that installs mujoco-warp and warp-lang
HISTORY_BUDGET = (
    256 * 2**20
)  #: bytes of device memory for the history buffer (rows × 97 × N float32)
#: model fields that may differ between worlds without being batched: the keyframes (each world
#: starts from its own, set here)
UNBATCHED_OK = ("key_qpos", "key_qvel", "key_act", "key_mpos", "key_mquat", "key_ctrl", "key_time")
#: ... and fields MuJoCo Warp reads only for sleeping bodies (the velocity-norm weights), while
#: sleep is off
UNBATCHED_WITHOUT_SLEEP = ("dof_length",)
DIVERGENCE = "a non-finite or huge (> 1e10) entry in qpos, qvel or qacc"


def modules():
    """(warp, mujoco_warp, warp_kernels), or a one-line TensegrityError naming the extra."""
    for name in ("warp", "mujoco_warp"):
        try:
            importlib.import_module(name)
        except ImportError:
            raise TensegrityError(
                f"the mujoco-warp backend needs the Python package {name!r}: "
                f"pip install 'tensegrity-mj[{EXTRA}]'"
            ) from None
    import mujoco_warp
    import warp

    from . import warp_kernels

    return warp, mujoco_warp, warp_kernels


@contextlib.contextmanager
def quiet_warp(wp):
    """Warp's info messages (module loads, the init banner) off for the block; the caller's level
    restored."""
    level = wp.config.log_level
    wp.config.log_level = max(level, 30)  # warp's LOG_WARNING
    try:
        yield
    finally:
        wp.config.log_level = level


def device_name(device: str | None = None) -> str:
    """The Warp device a run would use: ``device``, else Warp's preferred one (a GPU if there is
    one)."""
    wp, _, _ = modules()
    with quiet_warp(wp):
        try:
            return str(wp.get_device(device))
        except (RuntimeError, ValueError) as exc:
            raise TensegrityError(f"unknown Warp device {device!r}: {exc}") from None


class WarpCabins:
    """N cabins (designs differing in mass and inertia) as the worlds of one MuJoCo Warp model.

    Parameters
    ----------
    designs : the cabins' designs (one world each)
    dt : control period = the models' timestep (s); every design's generated model must have it
    device : Warp device ('cpu', 'cuda:0', ...); None takes Warp's preferred device
    """

    def __init__(self, designs, dt: float, device: str | None = None):
        from ..model.mjcf import generate
        from ..plants.mujoco_plant import physics_model

        self.wp, self.mjw, self.wk = modules()
        self.designs = list(designs)
        self.dt = float(dt)
        compiled = {}
        for d in self.designs:
            if d not in compiled:
                gen = generate(d)
                if gen.timestep != dt:
                    raise TensegrityError(
                        f"cabin M_t = {d.mass:g} kg needs timestep {gen.timestep:g} s, the nominal "
                        f"{dt:g} s: batch only cabins that share it"
                    )
                compiled[d] = physics_model(gen)
        self.models = [compiled[d] for d in self.designs]
        self.template = self.models[0]
        key = self.template.key("equilibrium").id
        self.start_qpos = np.stack([m.key_qpos[key] for m in self.models])
        #: (N, 6) each cabin's equilibrium in paper coordinates (ψ near ψ0), as its MuJoCo plant
        #: reads it
        self.q_g = paper_state(self.start_qpos, np.zeros((len(self.models), 6))).q
        self.sites = np.array([[self.template.site(n).id for n in bar] for bar in BARS]).ravel()
        self.device = device_name(device)
        self.loop_wall_s = float(
            "nan"
        )  #: seconds of the last run's steps and copies (device set-up excluded)

    @property
    def n_world(self) -> int:
        return len(self.models)

    # -- device model and data -------------------------------------------------------------
    def _device_model(self):
        """put_model with every per-cabin field batched, one row per world."""
        wp, mjw = self.wp, self.mjw
        differing = self._differing_fields()
        batched = {
            name: self.n_world for name in ("tendon_lengthspring", "tendon_stiffness", *differing)
        }
        m = mjw.put_model(self.template, batch_sizes=batched)
        for name in differing:
            shared = getattr(m, name)
            if not np.array_equal(
                shared.numpy()[0], np.asarray(getattr(self.template, name), dtype=np.float32)
            ):
                raise TensegrityError(
                    "mujoco_warp.put_model transforms the model "
                    f"field {name!r}: cannot batch it per cabin"
                )
            rows = np.stack([np.asarray(getattr(mm, name)) for mm in self.models]).astype(
                np.float32
            )
            setattr(m, name, wp.array(rows, dtype=shared.dtype, shape=shared.shape))
        return m

    def _differing_fields(self) -> list[str]:
        """Names of the device-model fields whose values differ between the cabins' models."""
        import mujoco
        from mujoco_warp._src import types as mjw_types
        from mujoco_warp._src import warp_util

        sleep = bool(self.template.opt.enableflags & mujoco.mjtEnableBit.mjENBL_SLEEP)
        out = []
        for f in dataclasses.fields(mjw_types.Model):
            if not warp_util.is_array_spec(f.type) or not hasattr(self.template, f.name):
                continue
            values = [np.asarray(getattr(mm, f.name)) for mm in self.models]
            if all(np.array_equal(values[0], v) for v in values[1:]):
                continue
            if getattr(f.type, "shape", ("",))[0] == "*":
                out.append(f.name)
            elif not (f.name in UNBATCHED_OK or (f.name in UNBATCHED_WITHOUT_SLEEP and not sleep)):
                raise TensegrityError(
                    f"the cabins' models differ in {f.name!r}, "
                    "which MuJoCo Warp cannot batch per world"
                )
        return out

    def _device_data(self, m):
        """put_data for N worlds, each at rest in its own equilibrium keyframe, forward dynamics
        done."""
        import mujoco

        wp, mjw = self.wp, self.mjw
        data = mujoco.MjData(self.template)
        mujoco.mj_resetDataKeyframe(self.template, data, self.template.key("equilibrium").id)
        mujoco.mj_forward(self.template, data)
        d = mjw.put_data(self.template, data, nworld=self.n_world, nconmax=0, njmax=0)
        d.qpos.assign(wp.array(self.start_qpos.astype(np.float32), dtype=float))
        d.qvel.zero_()
        mjw.forward(m, d)
        return d

    # -- the run -----------------------------------------------------------------------------
    def run(
        self,
        controller: TrackingController,
        track: DesiredTrack,
        domains,
        *,
        bar_diameter: float,
        t_end: float,
        record: bool = True,
        graph: bool = True,
    ) -> list[RunResult]:
        """Fly every cabin along ``track`` with the paper's controller; a RunResult per cabin.

        ``graph=False`` launches every kernel of every step from Python instead of replaying the
        captured step (the same operations, bit for bit; for checking the graph).
        """
        if not isinstance(controller, TrackingController):
            raise TensegrityError(
                "the mujoco-warp backend flies the paper's controller (TrackingController) only"
            )
        wp = self.wp
        n, n_run, ends = steps_to_fly(track, domains, self.dt, t_end)
        with quiet_warp(wp), wp.ScopedDevice(self.device):
            loop = _DeviceLoop(self, controller, track, n, n_run, record, graph)
            start = time.perf_counter()
            rows = loop.fly()
            status, last = loop.status.numpy(), loop.last.numpy()
            self.loop_wall_s = time.perf_counter() - start
        if not record:
            from .fast_path import timing_result

            return [
                timing_result(rows[s].astype(float), int(last[s]), track, controller, self.dt)
                for s in range(self.n_world)
            ]
        return _results(
            rows.astype(float),
            last,
            status,
            ends,
            track,
            controller,
            domains,
            bar_diameter,
            self.dt,
        )


class _DeviceLoop:
    """The device arrays of one run and the launches of one step."""

    def __init__(
        self,
        cabins: WarpCabins,
        controller: TrackingController,
        track: DesiredTrack,
        n: int,
        n_run,
        record: bool,
        graph: bool = True,
    ):
        from .fast_path import desired_rows

        wp = cabins.wp
        self.cabins, self.n, self.record, self.graph = cabins, n, record, graph
        nw = cabins.n_world
        self.m = cabins._device_model()
        self.d = cabins._device_data(self.m)
        fp, ip = kn.pack(controller, PSI0, cabins.sites, cabins.template)
        des, des_index = desired_rows(track, n)
        self.chunk = max(1, min(n, HISTORY_BUDGET // (ly.WARP_WIDTH * nw * 4))) if record else 1
        f32 = lambda a: wp.array(np.ascontiguousarray(a, dtype=np.float32), dtype=float)  # noqa: E731
        i32 = lambda a: wp.array(np.ascontiguousarray(a, dtype=np.int32), dtype=int)  # noqa: E731
        self.step = wp.zeros(1, dtype=int)
        self.des, self.des_index, self.fp, self.ip = f32(des), i32(des_index), f32(fp), i32(ip)
        self.rest = f32(np.broadcast_to(controller.passive_rest_lengths, (nw, 12)))
        self.psi_ref = f32(cabins.q_g[:, 0])
        self.status = wp.zeros(nw, dtype=int)
        self.last = i32(n_run)
        self.hist = f32(np.full((self.chunk, ly.WARP_WIDTH, nw), np.nan))
        self.slot = wp.zeros(nw, dtype=int)
        self.scratch = wp.zeros((nw, cabins.wk.SCRATCH), dtype=float)
        self.dforce = wp.zeros((nw, 6), dtype=float)
        self.correction = wp.zeros((nw, 6), dtype=float)

    def launch_step(self) -> None:
        """One closed-loop step of every world (module docstring)."""
        wp, mjw, wk, m, d = self.cabins.wp, self.cabins.mjw, self.cabins.wk, self.m, self.d
        nw = self.cabins.n_world
        wp.launch(
            wk.control_step,
            dim=nw,
            inputs=[
                self.step,
                self.chunk,
                d.qpos,
                d.qvel,
                d.qacc,
                d.ten_J,
                d.ten_length,
                d.site_xpos,
                self.des,
                self.des_index,
                self.fp,
                self.ip,
                m.tendon_lengthspring,
                m.tendon_stiffness,
                self.rest,
                self.psi_ref,
                self.status,
                self.last,
                self.hist,
                self.slot,
                self.scratch,
                self.dforce,
            ],
        )
        # mj_forward's velocity and acceleration stages with the new tendons (no constraints: qacc
        # = qacc_smooth)
        mjw.fwd_velocity(m, d)
        mjw.fwd_actuation(m, d)
        mjw.fwd_acceleration(m, d, factorize=True)
        mjw.solve(m, d)
        mjw.solve_m(m, d, self.correction, self.dforce)
        wp.launch(
            wk.finish_row,
            dim=nw,
            inputs=[d.qacc, self.correction, self.scratch, self.slot, self.hist],
        )
        _integrate(mjw, m, d)
        mjw.fwd_position(m, d, factorize=False)
        wp.launch(wk.advance_step, dim=1, inputs=[self.step])

    def fly(self) -> np.ndarray:
        """Every step; the histories (N, n, WARP_WIDTH) float32 (record=False: (N, 1, WARP_WIDTH),
        the last row)."""
        wp = self.cabins.wp
        nw = self.cabins.n_world
        rows = np.full((nw, self.n if self.record else 1, ly.WARP_WIDTH), np.nan, dtype=np.float32)
        graph = self._graph()
        start = 0
        for i in range(self.n):
            if graph is None:
                self.launch_step()
            else:
                wp.capture_launch(graph)
            if self.record and ((i + 1) % self.chunk == 0 or i == self.n - 1):
                buf = self.hist.numpy()[: i + 1 - start]  # (rows, WIDTH, N): one copy per chunk
                rows[:, start : i + 1] = np.transpose(buf, (2, 0, 1))
                start = i + 1
        if not self.record:
            rows[:, 0] = self.hist.numpy()[0].T
        return rows

    def _graph(self):
        """The step captured once as a graph (a CUDA graph on a GPU, Warp's recorded launches on the
        CPU device), or None (``graph=False``: every launch from Python, the same operations)."""
        if not self.graph:
            return None
        wp = self.cabins.wp
        with wp.ScopedCapture(device=wp.get_device()) as capture:
            self.launch_step()
        return capture.graph


def _integrate(mjw, m, d) -> None:
    """The model's integrator, as mujoco_warp.step calls it."""
    from mujoco_warp import IntegratorType

    if m.opt.integrator == IntegratorType.EULER:
        mjw.euler(m, d)
    elif m.opt.integrator == IntegratorType.RK4:
        mjw.rungekutta4(m, d)
    elif m.opt.integrator in (IntegratorType.IMPLICITFAST, IntegratorType.IMPLICIT):
        mjw.implicit(m, d)
    else:
        raise TensegrityError(
            f"the mujoco-warp backend does not step integrator {m.opt.integrator}"
        )


def _results(
    rows,
    last,
    status,
    ends,
    track: DesiredTrack,
    controller,
    domains,
    bar_diameter: float,
    dt: float,
) -> list[RunResult]:
    """The Warp cabins' RunResults (fast_path.history_results; bar distances from the recorded bar
    ends)."""
    from .fast_path import history_results

    n_world, n = rows.shape[:2]
    with np.errstate(all="ignore"):  # rows past a cabin's last are NaN
        dist = min_cross_bar_distances(
            np.ascontiguousarray(rows[:, :, ly.BARS : ly.BARS + 36]).reshape(n_world, n, 6, 2, 3)
        )
    diverged = lambda t_end: (
        f"MuJoCo Warp diverged in the step ending at t = {t_end:.6g} s ({DIVERGENCE})"
    )  # noqa: E731
    return history_results(
        rows,
        last,
        status,
        ends,
        track,
        controller,
        domains,
        bar_diameter,
        dt,
        dist=dist,
        diverged=[diverged] * n_world,
    )


@functools.lru_cache(maxsize=1)
def available() -> bool:
    """Whether mujoco-warp and warp-lang are installed."""
    try:
        modules()
    except TensegrityError:
        return False
    return True
