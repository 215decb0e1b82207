"""Cued flights: an aircraft's manoeuvre flown by JSBSim, cued onto the simulator, and what the
pilot feels.

A *cued flight* is one study of the closed loop (not the aircraft stage,
:mod:`tensegrity_mj.flight`, nor any closed-loop run): :func:`fly` trims the aircraft and flies the
manoeuvre (:mod:`tensegrity_mj.flight.sources`), turns its motion into the desired cabin motion with
a cueing algorithm (:mod:`tensegrity_mj.flight.cueing`), flies that in closed loop on a plant with
the paper's controller (designed on the nominal plant as :func:`.experiments.design_tracker` does;
the loop writes rest lengths every step and monitors slack, touching bars, leaving D and
divergence on every step), then applies the vestibular model to the aircraft's motion and to
the cabin's actual motion at the pilot's head (:mod:`tensegrity_mj.flight.fidelity`).

The aircraft is sampled at the control rate h, the multiple of the plant's step nearest
JSBSim's default 1/120 s (8 ms for the paper's 1 ms step); the cueing updates on that grid
(the MPC every ``MPCParams.period``); the metrics are computed on it.

:func:`table_rows` flies every manoeuvre on c172p and A320 with ``classical`` and ``mpc``;
``python -m tensegrity_mj.cli.flight_table --table docs/flight_results.md`` writes them as the
results table (:mod:`tensegrity_mj.outputs.cued_flight`, which also saves one flight's run file).
"""

from __future__ import annotations

import dataclasses
import math
import time

import numpy as np

from .. import budget
from ..compiled.closed_loop import run_closed_loop
from ..control import ACTIVE_SADDLES, ControllerParams, DesiredState
from ..errors import TensegrityError
from ..flight import cueing as cu
from ..flight import fidelity as fd
from ..flight import manoeuvres as mv
from ..flight.sources import AircraftMotion, check_aircraft, fly_aircraft
from ..flight.vestibular import VestibularModel
from ..loop.monitors import Domain
from ..loop.stepper import RunResult, Stepper
from ..model.design import Design
from ..model.geometry import PILOT_HEAD
from ..model.rotations import omega_matrix
from ..model.tendons import spring_tensions
from .experiments import design_tracker, equilibrium_reading

#: the pilot's head in the cabin frame s: 1 m above the cabin's mass centre (site pilot_head)
HEAD = PILOT_HEAD
TENSION_MARGIN = (
    0.2  #: the cueing keeps every tendon above this fraction of its equilibrium tension
)
SUMMARY_KEYS = (
    "duration_flown",
    "completed",
    "stopped_reason",
    "slack_events",
    "min_tension",
    "min_bar_distance",
    "workspace_use",
    "perceived",
    "vibration",
    "solve_time_max_s",
)


def control_period(dt: float) -> float:
    """The aircraft's sample period: the multiple of the plant step nearest 1/120 s (at least one
    step)."""
    return max(1, round((1.0 / 120.0) / dt)) * dt


def workspace(
    plant,
    tracker,
    design: Design,
    q_g,
    domain: Domain,
    *,
    head=HEAD,
    tension_margin: float = TENSION_MARGIN,
    margin: float = 0.1,
    step: float = 1e-4,
) -> cu.Workspace:
    """The cueing's workspace: D less ``margin``, and the tensions linearized about the rest at q_g.

    Statics at a pose q (at rest): the passive tendons pull T^p = k (l − l_r)/l_r with their
    prestress rest lengths, and the active ones carry the rest of gravity's load,
    T^a = A^a⁻¹ (G − A^p T^p) with G = A(q_g) T(q_g) (gravity's generalized force, constant
    since q's translation is the mass centre). K_c = ∂T/∂c by central differences of step h
    (truncation O(h²)) along each cueing axis. Accelerating the cabin at rest asks
    ΔT^a = −A^a⁻¹ M q̈ of the active tendons (eq 37 with u = M q̈), M = diag(Ωᵀ J Ω, m I) at q_g,
    so K_a = −A^a⁻¹ M P (P the map from cueing to paper coordinates). The floor is
    ``tension_margin`` × T_g. Leaves ``plant`` at rest in its equilibrium.
    """
    if not 0.0 <= tension_margin < 1.0:
        raise TensegrityError(f"tension margin must lie in [0, 1), got {tension_margin!r}")
    k = np.full(12, design.stiffness)
    rest = design.prestress.rest_lengths
    act = tracker.active_index
    pas = np.setdiff1d(np.arange(12), act)

    def statics(q):
        plant.reset(q, np.zeros(6))
        r = plant.read()
        tension = spring_tensions(r.lengths, rest, k)
        a = r.jacobian
        tension[act] = np.linalg.solve(a[:, act], gravity_force - a[:, pas] @ tension[pas])
        return tension, a

    plant.reset(q_g, np.zeros(6))
    r = plant.read()
    gravity_force = r.jacobian @ spring_tensions(r.lengths, rest, k)
    t_g, a_g = statics(q_g)
    pmap = cu.paper_map(q_g[0])
    k_c = np.column_stack(
        [
            (statics(q_g + step * pmap[:, j])[0] - statics(q_g - step * pmap[:, j])[0]) / (2 * step)
            for j in range(6)
        ]
    )
    om = omega_matrix(q_g[1], q_g[2])
    mass = np.zeros((6, 6))
    mass[:3, :3] = om.T @ np.diag(design.inertia) @ om
    mass[3:, 3:] = design.mass * np.eye(3)
    k_a = np.zeros((12, 6))
    k_a[act] = -np.linalg.solve(a_g[:, act], mass @ pmap)
    equilibrium_reading(plant)
    return cu.Workspace(
        np.asarray(q_g, float),
        domain.lower,
        domain.upper,
        t_g,
        k_c,
        k_a,
        tension_margin * t_g,
        np.asarray(head, float),
        design.gravity,
        margin,
    )


@dataclasses.dataclass
class CuedFlight:
    """Everything one cued flight produced; :meth:`summary` has the keys of :data:`SUMMARY_KEYS`."""

    aircraft: str
    manoeuvre: str
    cueing: str
    backend: str
    duration: float
    design: Design
    q_g: np.ndarray
    domain: Domain
    motion: AircraftMotion
    cue: cu.CueingResult
    result: RunResult
    sample_t: np.ndarray  #: (K,) times of the perceived signals
    aircraft_stimulus: np.ndarray  #: (K, 6)
    simulator_stimulus: np.ndarray  #: (K, 6)
    aircraft_perceived: np.ndarray
    simulator_perceived: np.ndarray
    perceived: dict
    workspace_use: dict
    workspace_use_t: np.ndarray  #: (n,) max use over coordinates at each step
    wall: dict  #: seconds per stage (kept out of the summary: not deterministic)
    realtime: dict | None = None
    vibration: dict = dataclasses.field(
        default_factory=dict
    )  #: octave-band RMS at the head (fidelity.vibration_metrics)

    def summary(self) -> dict:
        r = self.result
        flown = float(r.t[-1] - r.t[0]) if len(r.t) else 0.0
        st = self.cue.solve_times
        return {
            "duration_flown": flown,
            "completed": r.stop_reason is None and flown >= self.duration - 0.5 * r.dt,
            "stopped_reason": r.stop_reason,
            "slack_events": [f.as_dict() for f in r.faults if f.kind == "slack"],
            "min_tension": _f(np.nanmin(r.tensions)) if len(r.t) else None,
            "min_bar_distance": _f(np.nanmin(r.min_bar_distance)) if len(r.t) else None,
            "workspace_use": self.workspace_use,
            "perceived": self.perceived,
            "vibration": self.vibration,
            "solve_time_max_s": float(np.max(st)) if st is not None and len(st) else None,
        }

    def record(self) -> dict:
        """The summary plus context: what was flown, every fault, whether the cabin stayed
        inside D."""
        r = self.result
        return {
            "experiment": "fly",
            "aircraft": self.aircraft,
            "manoeuvre": self.manoeuvre,
            "cueing": self.cueing,
            "backend": self.backend,
            "duration": self.duration,
            "dt": r.dt,
            "steps": int(len(r.t)),
            **self.summary(),
            "inside_domain": not any(f.kind == "state_left_domain" for f in r.faults),
            "bars_touch": any(f.kind == "bars_touch" for f in r.faults),
            "faults": [f.as_dict() for f in r.faults],
            "trim": self.motion.trim,
            "cueing_info": self.cue.info,
            "head": list(HEAD),
            "q_g": {"psi_deg": math.degrees(self.q_g[0]), "z": float(self.q_g[5])},
            "design": self.design.as_dict(),
            "design_hash": self.design.digest(),
        }


def _f(x):
    return None if x is None or not np.isfinite(x) else float(x)


def fly(
    aircraft: str = "c172p",
    manoeuvre: str = "elevator",
    duration: float = 60.0,
    cueing: str = "classical",
    backend: str = "mujoco",
    design: Design | None = None,
    *,
    altitude: float | None = None,
    speed: float | None = None,
    params=None,
    seed: int = 1,
    realtime: bool = False,
    dt: float | None = None,
    tension_margin: float = TENSION_MARGIN,
    margin: float = 0.1,
    integrator: str | None = None,
) -> CuedFlight:
    """Fly ``manoeuvre`` of ``aircraft`` for ``duration`` s with ``cueing`` on ``backend`` (see the
    module docstring).

    ``params``: :class:`~tensegrity_mj.flight.cueing.ClassicalParams` or
    :class:`~tensegrity_mj.flight.cueing_mpc.MPCParams` (defaults when None). ``realtime``
    paces the closed loop to the wall clock in 50 ms chunks and counts the chunks that ended late
    (the reference loop, :class:`~tensegrity_mj.loop.stepper.Stepper`: one period at a time, as a
    live feed would).
    """
    from ..plants import make_plant

    if not (isinstance(duration, (int, float)) and math.isfinite(duration) and duration > 0):
        raise TensegrityError(f"duration must be positive and finite (s), got {duration!r}")
    if cueing not in cu.ALGORITHMS:
        raise TensegrityError(
            f"unknown cueing {cueing!r}: choose one of {', '.join(cu.ALGORITHMS)}"
        )
    check_aircraft(aircraft)
    mv.check(manoeuvre, aircraft)
    design = design or Design.paper()
    wall = {}
    start = time.perf_counter()
    plant = make_plant(backend, design, dt=dt, integrator=integrator)
    h = control_period(plant.dt)
    budget.require_fits(
        "a flight",
        duration,
        budget.bytes_per_step() / plant.dt + budget.FLIGHT_BYTES_PER_SAMPLE / h,
        "fly a shorter --duration",
    )
    tracker = design_tracker(plant, design, ACTIVE_SADDLES, ControllerParams.paper())
    reading = equilibrium_reading(plant)
    q_g = reading.q.copy()
    domain = Domain.paper(q_g, design.base_side)
    ws = workspace(
        plant, tracker, design, q_g, domain, tension_margin=tension_margin, margin=margin
    )
    wall["setup_s"] = time.perf_counter() - start

    start = time.perf_counter()
    motion = fly_aircraft(
        aircraft,
        manoeuvre,
        duration + 3 * h,
        h,
        altitude=altitude,
        speed=speed,
        pilot_offset=HEAD,
        seed=seed,
    )
    wall["aircraft_s"] = time.perf_counter() - start
    start = time.perf_counter()
    cue = cu.cue(cueing, motion, ws, params, realtime=realtime)
    t, c, cd, cdd = cu.sample_knots(cue.knots, plant.dt, duration)
    desired = (t, *ws.to_paper(c, cd, cdd))
    wall["cueing_s"] = time.perf_counter() - start

    start = time.perf_counter()
    loop = dict(
        passive_rest_lengths=design.prestress.rest_lengths,
        stiffness=np.full(12, design.stiffness),
        bar_diameter=2 * design.bar_radius,
    )
    if realtime:
        result, rt = _paced(plant, tracker, desired, domain, loop, duration)
    else:
        result, rt = (
            run_closed_loop(
                plant, tracker, desired, domain, t_end=duration, on_fault="record", **loop
            ),
            None,
        )
    wall["closed_loop_s"] = time.perf_counter() - start

    start = time.perf_counter()
    run = _measure(
        aircraft,
        manoeuvre,
        cueing,
        backend,
        duration,
        design,
        q_g,
        domain,
        motion,
        cue,
        result,
        h,
        wall,
        rt,
    )
    wall["metrics_s"] = time.perf_counter() - start
    return run


def _measure(
    aircraft,
    manoeuvre,
    cueing,
    backend,
    duration,
    design,
    q_g,
    domain,
    motion,
    cue,
    result,
    h,
    wall,
    rt,
):
    """Perceived signals and metrics on the aircraft's sample grid, over what was flown."""
    m = int(round(h / result.dt))
    rows = np.arange(0, len(result.t), m)
    f_sim, w_sim = fd.head_motion(
        result.q[rows], result.qd[rows], result.qdd[rows], HEAD, design.gravity
    )
    sim = np.hstack([f_sim, w_sim])
    air = motion.stimulus(design.gravity)[: len(rows)]
    model = VestibularModel()
    perceived, sim_p, air_p = fd.perceived_metrics(sim, air, h, model)
    use, use_t = fd.workspace_use(result.q, q_g, domain.lower, domain.upper)
    return CuedFlight(
        aircraft,
        manoeuvre,
        cueing,
        backend,
        float(duration),
        design,
        q_g,
        domain,
        motion,
        cue,
        result,
        result.t[rows],
        air,
        sim,
        air_p,
        sim_p,
        perceived,
        use,
        use_t,
        wall,
        rt,
        vibration=fd.vibration_metrics(sim, air, h),
    )


def _paced(plant, tracker, desired, domain, loop: dict, duration: float, chunk: float = 0.05):
    """The closed loop (:class:`~tensegrity_mj.loop.stepper.Stepper`, the reference loop) stepped in
    ``chunk``-second pieces, each started no earlier than its time on the wall clock; counts the
    pieces that ended late."""
    t, q, qd, qdd = desired
    stepper = Stepper([plant], tracker, [domain], **loop)
    n = min(len(t), int(round(duration / plant.dt)) + 1)
    stepper.reset(rows=n)
    steps = max(1, int(round(chunk / plant.dt)))
    chunks, late, worst = 0, 0, 0.0
    start = time.perf_counter()
    for i in range(n):
        if not stepper.step(DesiredState(float(t[i]), q[i], qd[i], qdd[i]))[0]:
            break
        if (i + 1) % steps == 0 or i == n - 1:
            chunks += 1
            lag = time.perf_counter() - start - t[i]
            if lag > 0:
                late += 1
                worst = max(worst, lag)
            else:
                time.sleep(-lag)
    return stepper.result(), {
        "chunks": chunks,
        "late_chunks": late,
        "worst_lag_s": worst,
        "chunk_s": chunk,
    }


# ------------------------------------------------------------------------------------- many flights
TABLE_AIRCRAFT = ("c172p", "A320")
TABLE_CUEING = ("classical", "mpc")


def table_rows(
    aircraft=TABLE_AIRCRAFT,
    cueings=TABLE_CUEING,
    duration: float = 60.0,
    backend: str = "mujoco",
    progress=None,
) -> list[dict]:
    """Fly every manoeuvre × cueing × aircraft; one row per flight (its record and wall times)."""
    rows = []
    for ac in aircraft:
        for man in mv.NAMES:
            for cue in cueings:
                start = time.perf_counter()
                run = fly(ac, man, duration, cue, backend)
                row = run.record()
                row["wall_s"] = time.perf_counter() - start
                row["wall"] = run.wall
                row["threads"] = thread_settings()
                rows.append(row)
                if progress:
                    progress(row)
    return rows


def thread_settings() -> dict:
    """The thread settings the timings were taken with: numba's pool (one cabin's closed loop uses
    one of its threads whatever its size) and the environment variables that cap the thread
    pools."""
    import os

    try:
        import numba

        nb = numba.get_num_threads()
    except ImportError:  # pragma: no cover - numba is in the perf extra
        nb = None
    names = ("NUMBA_NUM_THREADS", "OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS")
    return {"numba_pool": nb, **{k: os.environ.get(k) for k in names}}
