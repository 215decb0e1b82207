"""Many cabins at once: the closed loop (:func:`~tensegrity_mj.compiled.closed_loop.run_cabins`)
over N MuJoCo plants.

Each cabin has its own mass M_t and inertia J (its own compiled model: the loop writes rest
lengths into it) and is flown by the *same* controller, the one designed for the nominal
cabin (u0, bounds and gains unchanged), as the robustness experiments do. Each starts at
rest in its own equilibrium and tracks the scenario's desired motion about it (eqs 48–50);
its run ends when that motion leaves its D, on divergence (the others go on) or at the end.

With numba the whole batch is one compiled call, the cabins spread over every core
(:mod:`tensegrity_mj.compiled.fast_path`); each cabin's result equals what
:func:`~.experiments.run_experiment` would give alone (the same kernel on the same MuJoCo state),
and without numba the plain reference loop runs them (tests/test_batch.py).
``backend='mujoco-warp'`` flies the cabins as the worlds of one MuJoCo Warp model instead, the
controller on the device, in float32 (:mod:`tensegrity_mj.compiled.warp_batch`;
tests/test_warp_batch.py checks it against this batch).
"""

from __future__ import annotations

import dataclasses
import time

import numpy as np

from ..checks import positive
from ..compiled.closed_loop import run_cabins
from ..control import ACTIVE_SADDLES, ControllerParams, TrackingController
from ..errors import TensegrityError
from ..flight import aircraft as ac
from ..flight.motion import DesiredMotion
from ..loop.monitors import Domain
from ..loop.reference import DesiredTrack
from ..model.design import Design
from ..model.mjcf import generate
from .experiments import EXPERIMENTS, design_tracker, experiment


@dataclasses.dataclass
class BatchRun:
    """What :func:`run_batch` returns: one RunResult per cabin, and the set-up they share."""

    designs: list  #: the plants' designs
    nominal: Design  #: what the controller was designed for
    results: list  #: RunResult per simulation
    q_g: np.ndarray  #: (N, 6) each plant's equilibrium (start of its run)
    params: ControllerParams
    active: tuple
    dt: float
    wall_s: float  #: seconds in the loop (all simulations)
    steps: int  #: simulation-steps taken in the loop (sum over simulations)
    backend: str = "mujoco"  #: one of :data:`BACKENDS`
    precision: str = "float64"  #: the engine's and controller's floating point
    device: str = "cpu"  #: where the loop ran (a Warp device name for mujoco-warp)


BACKENDS = ("mujoco", "mujoco-warp")  #: MuJoCo C (numba fast path or reference loop); MuJoCo Warp


def nominal_tracker(
    nominal: Design,
    active=ACTIVE_SADDLES,
    params: ControllerParams | None = None,
    generated=None,
    dt=None,
):
    """The controller designed on the nominal plant (as run_experiment builds it) and its
    MujocoPlant."""
    from ..plants.mujoco_plant import MujocoPlant

    plant = MujocoPlant(nominal, dt=dt, generated=generated)
    return design_tracker(plant, nominal, active, params or ControllerParams.paper()), plant


def cabin_plants(designs, dt: float, generated=None):
    """One MujocoPlant per cabin, at rest in its equilibrium; each distinct design generated once
    (``generated``: models already generated, by design)."""
    from ..plants.mujoco_plant import MujocoPlant

    generated = generated or {}
    by_design: dict[Design, list[int]] = {}
    for s, d in enumerate(designs):
        by_design.setdefault(d, []).append(s)
    plants = [None] * len(designs)
    for d, cabins in by_design.items():
        gen = generated.get(d) or generate(d)
        if gen.timestep != dt:
            raise TensegrityError(
                f"cabin M_t = {d.mass:g} kg needs timestep {gen.timestep:g} s, the nominal "
                f"{dt:g} s: batch only cabins that share it"
            )
        for s, plant in zip(
            cabins, MujocoPlant.copies(d, len(cabins), generated=gen), strict=False
        ):
            plants[s] = plant
    return plants


def check_backend(backend: str) -> None:
    """A one-line error for a backend that is not one of :data:`BACKENDS` or whose packages are
    missing."""
    if backend not in BACKENDS:
        raise TensegrityError(f"backend must be one of {', '.join(BACKENDS)}, got {backend!r}")
    if backend == "mujoco-warp":
        from ..compiled.warp_batch import modules

        modules()


def _desired_track(
    designs, q_g, scenario: str, duration: float, dt: float, surge: str
) -> DesiredTrack:
    """The scenario's desired motion about each cabin's equilibrium, once per distinct design."""
    traj = ac.run_scenario(experiment(scenario)[0], t_end=duration + dt)
    first: dict[
        Design, int
    ] = {}  #: the first cabin of each distinct design, in order of appearance
    for s, d in enumerate(designs):
        first.setdefault(d, s)
    motion_of = {d: k for k, d in enumerate(first)}
    index = np.array([motion_of[d] for d in designs], dtype=np.int64)
    motions = [
        DesiredMotion(traj, q_g[s], surge=surge).sample(dt, t_end=duration) for s in first.values()
    ]
    return DesiredTrack(
        motions[0][0], *(np.stack([m[k] for m in motions]) for k in (1, 2, 3)), index
    )


def _check(designs, nominal: Design, scenario: str, duration, backend: str = "mujoco") -> None:
    check_backend(backend)
    if not designs:
        raise TensegrityError("designs must hold at least one cabin")
    if scenario not in EXPERIMENTS:
        experiment(scenario)  # raises with the list
    positive("duration", duration, "s")
    for d in designs:
        if dataclasses.replace(nominal, mass=d.mass, inertia=d.inertia) != d:
            raise TensegrityError(
                "batched cabins may differ from the nominal design only in mass and inertia"
            )


def run_batch(
    designs,
    nominal: Design | None = None,
    *,
    scenario: str = "robust-nominal",
    duration: float = 3.0,
    active=ACTIVE_SADDLES,
    params: ControllerParams | None = None,
    nthread: int = 0,
    surge: str = "cabin",
    record: bool = True,
    controller=None,
    backend: str = "mujoco",
    device: str | None = None,
) -> BatchRun:
    """Fly every cabin of ``designs`` (they may differ from ``nominal`` only in mass and inertia).

    ``scenario`` names the desired motion as in
    :data:`~tensegrity_mj.studies.experiments.EXPERIMENTS` ('robust-nominal': δ_e^A = 5°, Fig. 11;
    'elevator': 2°); its mass factor is ignored, the cabins are those given. ``nthread`` caps the
    worker threads (0: every core). ``record=False`` keeps only what the loop needs (for timing).
    ``controller`` replaces the paper's controller by any :class:`~tensegrity_mj.control.Controller`
    (reference loop). ``backend`` 'mujoco' (MuJoCo C, float64) or 'mujoco-warp' (MuJoCo Warp,
    float32, the paper's controller on the device: :mod:`tensegrity_mj.compiled.warp_batch`, the
    ``engines`` extra) on Warp ``device`` ('cpu', 'cuda:0'; None: a GPU if Warp finds one).
    """
    nominal = nominal or Design.paper()
    designs = list(designs)
    _check(designs, nominal, scenario, duration, backend)
    if backend == "mujoco-warp" and controller is not None:
        raise TensegrityError(
            "the mujoco-warp backend flies the paper's controller only (controller=None)"
        )
    tracker, nominal_plant = nominal_tracker(nominal, active, params)
    dt = nominal_plant.dt
    if backend == "mujoco-warp":
        from ..compiled.warp_batch import PRECISION, WarpCabins

        cabins = WarpCabins(designs, dt, device)
        q_g = cabins.q_g
    else:
        plants = cabin_plants(designs, dt, {nominal: nominal_plant.generated})
        q_g = np.stack([p.read().q for p in plants])
    track = _desired_track(designs, q_g, scenario, duration, dt, surge)
    domains = [Domain.paper(q_g[s], nominal.base_side) for s in range(len(designs))]
    k = np.full(12, nominal.stiffness)
    ctrl = controller or TrackingController(tracker, nominal.prestress.rest_lengths, k)
    start = time.perf_counter()
    if backend == "mujoco-warp":
        results = cabins.run(
            ctrl, track, domains, bar_diameter=2 * nominal.bar_radius, t_end=duration, record=record
        )
        wall, where = (
            cabins.loop_wall_s,
            (PRECISION, cabins.device),
        )  # the steps, not the device set-up
    else:
        results = run_cabins(
            plants,
            ctrl,
            track,
            domains,
            bar_diameter=2 * nominal.bar_radius,
            t_end=duration,
            record=record,
            threads=nthread or None,
        )
        wall, where = time.perf_counter() - start, ("float64", "cpu")
    steps = sum(max(len(r.t) - 1, 0) for r in results)
    return BatchRun(
        designs,
        nominal,
        results,
        q_g,
        tracker.params,
        tracker.active,
        dt,
        wall,
        steps,
        backend,
        *where,
    )
