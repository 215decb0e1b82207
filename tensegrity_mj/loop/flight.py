"""Fly an aircraft's manoeuvre on the simulator with motion cueing, and measure what the pilot feels.

:func:`fly` trims the aircraft and flies the manoeuvre (:mod:`tensegrity_mj.flight.sources`),
turns its motion into the desired cabin motion with a cueing algorithm
(:mod:`tensegrity_mj.flight.cueing`), flies that in closed loop on a plant with the paper's
controller (designed on the nominal plant as :func:`.experiments.design_tracker` does; the
loop writes rest lengths every step and monitors slack, touching bars, leaving D and
divergence on every step), then applies the vestibular model to the aircraft's motion and to
the cabin's actual motion at the pilot's head (:mod:`tensegrity_mj.flight.fidelity`).

The aircraft is sampled at the control rate h, the multiple of the plant's step nearest
JSBSim's default 1/120 s (8 ms for the paper's 1 ms step); the cueing updates on that grid
(the MPC every ``MPCParams.period``); the metrics are computed on it.

``python -m tensegrity_mj.loop.flight --table docs/flight_results.md`` flies every manoeuvre
on c172p and A320 with ``classical`` and ``mpc`` for 60 s and writes the results table.
"""

from __future__ import annotations

import dataclasses
import json
import math
import time

import numpy as np

from .. import budget
from ..control import ACTIVE_SADDLES, ControllerParams, spring_tensions
from ..errors import TensegrityError
from ..flight import cueing as cu
from ..flight import fidelity as fd
from ..flight import manoeuvres as mv
from ..flight.sources import AircraftMotion, check_aircraft, fly_aircraft
from ..flight.vestibular import CHANNELS, VestibularModel
from ..io import atomic_path, write_text_atomic
from ..model.design import Design
from ..model.geometry import PILOT_HEAD
from ..model.rotations import omega_matrix
from ..outputs.columns import FLIGHT_SUMMARY_UNITS
from ..provenance import provenance
from .closed_loop import Domain, RunResult, run_closed_loop
from .experiments import design_tracker, equilibrium_reading

HEAD = PILOT_HEAD  #: the pilot's head in the cabin frame s: 1 m above the cabin's mass centre (site pilot_head)
TENSION_MARGIN = 0.2  #: the cueing keeps every tendon above this fraction of its equilibrium tension
SUMMARY_KEYS = ("duration_flown", "completed", "stopped_reason", "slack_events", "min_tension", "min_bar_distance",
                "workspace_use", "perceived", "vibration", "solve_time_max_s")


def control_period(dt: float) -> float:
    """The aircraft's sample period: the multiple of the plant step nearest 1/120 s (at least one step)."""
    return max(1, round((1.0 / 120.0) / dt)) * dt


def workspace(plant, tracker, design: Design, q_g, domain: Domain, *, head=HEAD,
              tension_margin: float = TENSION_MARGIN, margin: float = 0.1, step: float = 1e-4) -> cu.Workspace:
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
    k_c = np.column_stack([(statics(q_g + step * pmap[:, j])[0] - statics(q_g - step * pmap[:, j])[0]) / (2 * step)
                           for j in range(6)])
    om = omega_matrix(q_g[1], q_g[2])
    mass = np.zeros((6, 6))
    mass[:3, :3] = om.T @ np.diag(design.inertia) @ om
    mass[3:, 3:] = design.mass * np.eye(3)
    k_a = np.zeros((12, 6))
    k_a[act] = -np.linalg.solve(a_g[:, act], mass @ pmap)
    equilibrium_reading(plant)
    return cu.Workspace(np.asarray(q_g, float), domain.lower, domain.upper, t_g, k_c, k_a, tension_margin * t_g,
                        np.asarray(head, float), design.gravity, margin)


@dataclasses.dataclass
class FlightRun:
    """Everything one flight produced; :meth:`summary` has exactly the issue's keys."""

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
    vibration: dict = dataclasses.field(default_factory=dict)  #: octave-band RMS at the head (fidelity.vibration_metrics)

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
        """The summary plus context: what was flown, every fault, whether the cabin stayed inside D."""
        r = self.result
        return {"experiment": "fly", "aircraft": self.aircraft, "manoeuvre": self.manoeuvre, "cueing": self.cueing,
                "backend": self.backend, "duration": self.duration, "dt": r.dt, "steps": int(len(r.t)),
                **self.summary(),
                "inside_domain": not any(f.kind == "state_left_domain" for f in r.faults),
                "bars_touch": any(f.kind == "bars_touch" for f in r.faults),
                "faults": [f.as_dict() for f in r.faults], "trim": self.motion.trim,
                "cueing_info": self.cue.info, "head": list(HEAD),
                "q_g": {"psi_deg": math.degrees(self.q_g[0]), "z": float(self.q_g[5])},
                "design": self.design.as_dict(), "design_hash": self.design.digest(), "units": FLIGHT_SUMMARY_UNITS}


def _f(x):
    return None if x is None or not np.isfinite(x) else float(x)


def fly(aircraft: str = "c172p", manoeuvre: str = "elevator", duration: float = 60.0, cueing: str = "classical",
        backend: str = "mujoco", design: Design | None = None, *, altitude: float | None = None,
        speed: float | None = None, params=None, seed: int = 1, realtime: bool = False, dt: float | None = None,
        tension_margin: float = TENSION_MARGIN, margin: float = 0.1, integrator: str | None = None) -> FlightRun:
    """Fly ``manoeuvre`` of ``aircraft`` for ``duration`` s with ``cueing`` on ``backend`` (see the module docstring).

    ``params``: :class:`~tensegrity_mj.flight.cueing.ClassicalParams` or
    :class:`~tensegrity_mj.flight.cueing_mpc.MPCParams` (defaults when None). ``realtime``
    paces the closed loop to the wall clock in 50 ms chunks and counts the chunks that ended late.
    """
    from ..plants import make_plant

    if not (isinstance(duration, (int, float)) and math.isfinite(duration) and duration > 0):
        raise TensegrityError(f"duration must be positive and finite (s), got {duration!r}")
    if cueing not in cu.ALGORITHMS:
        raise TensegrityError(f"unknown cueing {cueing!r}: choose one of {', '.join(cu.ALGORITHMS)}")
    check_aircraft(aircraft)
    mv.check(manoeuvre, aircraft)
    design = design or Design.paper()
    wall = {}
    start = time.perf_counter()
    plant = make_plant(backend, design, dt=dt, integrator=integrator)
    h = control_period(plant.dt)
    budget.require_fits("a flight", duration, budget.bytes_per_step() / plant.dt + budget.FLIGHT_BYTES_PER_SAMPLE / h,
                        "fly a shorter --duration")
    tracker = design_tracker(plant, design, ACTIVE_SADDLES, ControllerParams.paper())
    reading = equilibrium_reading(plant)
    q_g = reading.q.copy()
    domain = Domain.paper(q_g, design.base_side)
    ws = workspace(plant, tracker, design, q_g, domain, tension_margin=tension_margin, margin=margin)
    wall["setup_s"] = time.perf_counter() - start

    start = time.perf_counter()
    motion = fly_aircraft(aircraft, manoeuvre, duration + 3 * h, h, altitude=altitude, speed=speed,
                          pilot_offset=HEAD, seed=seed)
    wall["aircraft_s"] = time.perf_counter() - start
    start = time.perf_counter()
    cue = cu.cue(cueing, motion, ws, params, realtime=realtime)
    t, c, cd, cdd = cu.sample_knots(cue.knots, plant.dt, duration)
    desired = (t, *ws.to_paper(c, cd, cdd))
    wall["cueing_s"] = time.perf_counter() - start

    start = time.perf_counter()
    loop = dict(passive_rest_lengths=design.prestress.rest_lengths, stiffness=np.full(12, design.stiffness),
                bar_diameter=2 * design.bar_radius)
    if realtime:
        result, rt = _paced(plant, tracker, desired, domain, loop, duration)
    else:
        result, rt = run_closed_loop(plant, tracker, desired, domain, t_end=duration, on_fault="record", **loop), None
    wall["closed_loop_s"] = time.perf_counter() - start

    start = time.perf_counter()
    run = _measure(aircraft, manoeuvre, cueing, backend, duration, design, q_g, domain, motion, cue, result, h, wall, rt)
    wall["metrics_s"] = time.perf_counter() - start
    return run


def _measure(aircraft, manoeuvre, cueing, backend, duration, design, q_g, domain, motion, cue, result, h, wall, rt):
    """Perceived signals and metrics on the aircraft's sample grid, over what was flown."""
    m = int(round(h / result.dt))
    rows = np.arange(0, len(result.t), m)
    f_sim, w_sim = fd.head_motion(result.q[rows], result.qd[rows], result.qdd[rows], HEAD, design.gravity)
    sim = np.hstack([f_sim, w_sim])
    air = motion.stimulus(design.gravity)[: len(rows)]
    model = VestibularModel()
    perceived, sim_p, air_p = fd.perceived_metrics(sim, air, h, model)
    use, use_t = fd.workspace_use(result.q, q_g, domain.lower, domain.upper)
    return FlightRun(aircraft, manoeuvre, cueing, backend, float(duration), design, q_g, domain, motion, cue, result,
                     result.t[rows], air, sim, air_p, sim_p, perceived, use, use_t, wall, rt,
                     vibration=fd.vibration_metrics(sim, air, h))


def _paced(plant, tracker, desired, domain, loop: dict, duration: float, chunk: float = 0.05):
    """The closed loop in ``chunk``-second pieces, each started no earlier than its time on the wall clock.

    Each piece starts from the plant's state where the last one ended (its first row repeats the
    last row of the previous piece, and is dropped, with any fault reported on it again).
    """
    t, q, qd, qdd = desired
    steps = max(1, int(round(chunk / plant.dt)))
    pieces, late, worst = [], 0, 0.0
    start = time.perf_counter()
    i = 0
    while i < len(t) - 1:
        j = min(i + steps, len(t) - 1)
        sl = slice(i, j + 1)
        res = run_closed_loop(plant, tracker, (t[sl], q[sl], qd[sl], qdd[sl]), domain, t_end=t[j] - t[i] + 0.5 * plant.dt,
                              on_fault="record", **loop)
        lag = time.perf_counter() - start - t[j]
        if lag > 0:
            late += 1
            worst = max(worst, lag)
        else:
            time.sleep(-lag)
        pieces.append(res)
        if res.stop_reason is not None:
            break
        i = j
    return _concatenate(pieces), {"chunks": len(pieces), "late_chunks": late, "worst_lag_s": worst, "chunk_s": chunk}


def _concatenate(pieces: list[RunResult]) -> RunResult:
    first = pieces[0]
    arrays = {k: [v] for k, v in first.arrays().items()}
    faults = list(first.faults)
    for p in pieces[1:]:
        for k, v in p.arrays().items():
            arrays[k].append(v[1:])
        t0 = p.t[0]
        faults.extend(f for f in p.faults if f.time != t0 or f.kind in ("divergence", "desired_left_domain"))
    joined = {k: np.concatenate(v) for k, v in arrays.items()}
    return dataclasses.replace(first, **joined, faults=faults, stop_reason=pieces[-1].stop_reason)


# ------------------------------------------------------------------------------------------ output
def save(run: FlightRun, npz_path, summary_path=None, command=None) -> dict:
    """Write the run (arrays of ``simulate``'s runs plus the flight's own) and its record; returns the record."""
    record = run.record()
    record["provenance"] = provenance(run.design, command)
    extra = {"aircraft_t": run.motion.t, "aircraft_specific_force": run.motion.specific_force,
             "aircraft_angular_velocity": run.motion.angular_velocity, "aircraft_attitude": run.motion.attitude,
             "sample_t": run.sample_t, "aircraft_stimulus": run.aircraft_stimulus,
             "simulator_stimulus": run.simulator_stimulus, "aircraft_perceived": run.aircraft_perceived,
             "simulator_perceived": run.simulator_perceived, "workspace_use_t": run.workspace_use_t,
             "knot_t": run.cue.knots.t, "knot_c": run.cue.knots.c}
    if run.cue.solve_times is not None:
        extra["solve_times"] = run.cue.solve_times
    with atomic_path(npz_path) as tmp:
        with open(tmp, "wb") as fh:
            np.savez_compressed(fh, **run.result.arrays(), active=np.array(run.result.active), q_g=run.q_g, **extra,
                                summary_json=np.array(json.dumps(record)))
    if summary_path is not None:
        write_text_atomic(summary_path, json.dumps(record, indent=2) + "\n")
    return record


CHANNEL_LABELS = dict(zip(CHANNELS, ("f_x", "f_y", "f_z", "ω_x", "ω_y", "ω_z")))


# ------------------------------------------------------------------------------------------ results table
TABLE_AIRCRAFT = ("c172p", "A320")
TABLE_CUEING = ("classical", "mpc")


def table_rows(aircraft=TABLE_AIRCRAFT, cueings=TABLE_CUEING, duration: float = 60.0, backend: str = "mujoco",
               progress=None) -> list[dict]:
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
    """The thread settings the timings were taken with: numba's pool (one cabin's closed loop uses one of its
    threads whatever its size) and the environment variables that cap the thread pools."""
    import os

    try:
        import numba

        nb = numba.get_num_threads()
    except ImportError:  # pragma: no cover - numba is in the perf extra
        nb = None
    names = ("NUMBA_NUM_THREADS", "OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS")
    return {"numba_pool": nb, **{k: os.environ.get(k) for k in names}}


def _threads(t: dict) -> str:
    caps = [f"{k}={t[k]}" for k in ("NUMBA_NUM_THREADS", "OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS") if t.get(k)]
    return ", ".join(caps) if caps else "thread pools uncapped"


def specific_force_rmse(row: dict) -> float:
    """RMS over the three specific-force channels of their perceived RMSE (the 3-vector's RMS error), m/s²."""
    return math.sqrt(sum(row["perceived"][f"specific_force_{a}"]["rmse"] ** 2 for a in "xyz") / 3)


def false_cues(row: dict) -> float:
    """Mean false-cue fraction over the six channels."""
    return sum(v["false_cue_fraction"] for v in row["perceived"].values()) / 6


def _fmt(x, spec=".3g"):
    return "–" if x is None else format(x, spec)


def table_markdown(rows: list[dict]) -> str:
    """The results table (one line per flight) and the target checks, as Markdown."""
    head = ("| aircraft | manoeuvre | cueing | completed | slack | inside D | min T (N) | min bar dist (m) | D use | "
            + " | ".join(f"{CHANNEL_LABELS[c]} RMSE ({'m/s²' if c.startswith('specific') else '°/s'}) / r / delay (s) / "
                         "false %" for c in CHANNELS)
            + " | worst vibration band: sim / limit RMS | MPC update mean / p99 / max (ms) |")
    lines = [head, "|" + "---|" * (11 + len(CHANNELS))]
    for r in rows:
        cells = []
        for c in CHANNELS:
            m = r["perceived"][c]
            scale = 1.0 if c.startswith("specific") else 180.0 / math.pi
            cells.append(f"{_fmt(m['rmse'] * scale)} / {_fmt(m['correlation'], '.2f')} / {_fmt(m['delay_s'], '.2f')} / "
                         f"{100 * m['false_cue_fraction']:.1f}")
        info = r.get("cueing_info", {})
        update = "–" if r["solve_time_max_s"] is None else " / ".join(
            f"{1e3 * info[k]:.1f}" for k in ("solve_time_mean_s", "solve_time_p99_s", "solve_time_max_s"))
        lines.append(f"| {r['aircraft']} | {r['manoeuvre']} | {r['cueing']} | {'yes' if r['completed'] else 'NO'} | "
                     f"{len(r['slack_events'])} | {'yes' if r['inside_domain'] else 'NO'} | {_fmt(r['min_tension'], '.1f')} | "
                     f"{_fmt(r['min_bar_distance'], '.3f')} | {r['workspace_use']['max']:.2f} | " + " | ".join(cells)
                     + f" | {_worst_band(r['vibration'])} | {update} |")
    none = sum(m["delay_s"] is None for r in rows for m in r["perceived"].values())
    note = ("Units: specific force m/s², angular rates °/s (the JSON beside this table and every fly summary hold the "
            "same numbers in SI, angular rates in rad/s: their `units` table says so). "
            f"Vibration: the simulator's RMS at the head per octave band above 2 Hz (2–4, 4–8, 8–16, 16–32 Hz) against "
            f"the limit max({fd.VIBRATION_RATIO:g} × the aircraft's, {fd.VIBRATION_FLOOR[0]:g} m/s² or "
            f"{math.degrees(fd.VIBRATION_FLOOR[3]):g} °/s); the table shows the band nearest its limit, a * marks one over "
            f"it. A delay '–' ({none} of {6 * len(rows)} channels) is not meaningful and not reported: "
            "the signal varies less than the perception threshold, or the cross-correlation peaks on the ±2 s window's "
            "edge (a sustained signal); its `delay_reason` is in the JSON beside this table.")
    return "\n".join(lines) + "\n\n" + note + "\n\n" + targets_markdown(rows)


def _worst_band(vibration: dict) -> str:
    """The band nearest its limit, as "f_y 8-16 Hz 0.0052 / 0.0134" (angular rates in °/s; * where over it)."""
    w = vibration["worst"]
    if w["channel"] is None:
        return "–"
    m = vibration["channels"][w["channel"]][w["band"]]
    scale = 1.0 if w["channel"].startswith("specific") else 180.0 / math.pi
    return (f"{CHANNEL_LABELS[w['channel']]} {w['band']} {_fmt(m['simulator'] * scale, '.2g')} / "
            f"{_fmt(m['limit'] * scale, '.2g')}{'' if m['within'] else ' *'}")


def targets_markdown(rows: list[dict]) -> str:
    """The issue's targets, checked on the rows."""
    out = []
    shaky = [f"{r['aircraft']}/{r['manoeuvre']}/{r['cueing']} ({_worst_band(r['vibration'])})" for r in rows
             if not r["vibration"]["within_target"]]
    out.append(f"* In no octave band above 2 Hz does any channel exceed max({fd.VIBRATION_RATIO:g} × the aircraft's, "
               f"{fd.VIBRATION_FLOOR[0]:g} m/s² or {math.degrees(fd.VIBRATION_FLOOR[3]):g} °/s): "
               + ("yes." if not shaky else f"NO in {len(shaky)} of {len(rows)}: " + ", ".join(shaky) + "."))
    ok = [r for r in rows if r["cueing"] in ("classical", "mpc")]
    bad = [f"{r['aircraft']}/{r['manoeuvre']}/{r['cueing']}" for r in ok
           if not (r["completed"] and not r["slack_events"] and r["inside_domain"])]
    out.append(f"* Every flight completed, without slack, inside D: {'yes' if not bad else 'NO: ' + ', '.join(bad)}.")
    for ac in sorted({r["aircraft"] for r in rows}):
        by = {(r["manoeuvre"], r["cueing"]): r for r in rows if r["aircraft"] == ac}
        mans = [m for m in mv.NAMES if (m, "classical") in by and (m, "mpc") in by]
        if not mans:
            continue
        cl = sum(specific_force_rmse(by[(m, "classical")]) for m in mans) / len(mans)
        mp = sum(specific_force_rmse(by[(m, "mpc")]) for m in mans) / len(mans)
        per = sum(1 - specific_force_rmse(by[(m, "mpc")]) / specific_force_rmse(by[(m, "classical")]) for m in mans) / len(mans)
        fc = sum(false_cues(by[(m, "classical")]) for m in mans) / len(mans)
        fm = sum(false_cues(by[(m, "mpc")]) for m in mans) / len(mans)
        out.append(f"* {ac}: perceived specific-force RMSE (RMS over x, y, z) averaged over the manoeuvres: classical "
                   f"{cl:.3f} m/s², mpc {mp:.3f} m/s², {100 * (1 - mp / cl):.1f} % lower (mean of the per-manoeuvre "
                   f"reductions {100 * per:.1f} %); mean false-cue fraction classical {100 * fc:.2f} %, mpc {100 * fm:.2f} %.")
        walls = [r for r in rows if r["aircraft"] == ac and r["cueing"] == "mpc"]
        if walls:
            out.append(realtime_markdown(ac, walls))
    return "\n".join(out) + "\n"


def realtime_markdown(aircraft: str, rows: list[dict]) -> str:
    """Wall time per simulated second of the MPC flights, and the distribution of the MPC's update times."""
    slow = max(rows, key=lambda r: r["wall_s"] / r["duration"])
    per_s = {k: slow["wall"][k] / slow["duration"] for k in ("aircraft_s", "cueing_s", "closed_loop_s")}
    info = [r["cueing_info"] for r in rows]
    updates = sum(i["updates"] for i in info)
    status: dict[str, int] = {}
    for i in info:
        for k, v in i["solver_status"].items():
            status[k] = status.get(k, 0) + v
    mean = sum(i["solve_time_mean_s"] * i["updates"] for i in info) / updates
    return (f"* {aircraft}, mpc: slowest flight ({slow['manoeuvre']}) {slow['wall_s'] / slow['duration']:.2f} s of wall "
            f"time per simulated second (aircraft {per_s['aircraft_s']:.3f}, cueing {per_s['cueing_s']:.3f}, closed loop "
            f"{per_s['closed_loop_s']:.3f}; one process, {_threads(slow.get('threads', {}))}); "
            f"MPC updates ({updates} in all, period {1e3 * info[0]['period']:.0f} ms, at most "
            f"{info[0]['iteration_limit']} OSQP iterations, no wall-clock limit offline): wall clock mean "
            f"{1e3 * mean:.2f} ms, worst p99 {1e3 * max(i['solve_time_p99_s'] for i in info):.1f} ms, max "
            f"{1e3 * max(i['solve_time_max_s'] for i in info):.1f} ms ({sum(i['updates_over_period'] for i in info)} over "
            f"the period); CPU time worst p99 {1e3 * max(i['update_cpu_p99_s'] for i in info):.1f} ms, max "
            f"{1e3 * max(i['update_cpu_max_s'] for i in info):.1f} ms; iterations worst p99 "
            f"{max(i['iterations_p99'] for i in info):.0f}, max {max(i['iterations_max'] for i in info):.0f}; solver status "
            f"{', '.join(f'{k} {v}' for k, v in sorted(status.items()))}; fallbacks to the previous plan "
            f"{sum(i['fallbacks'] for i in info)}.")


def main(argv=None) -> int:
    import argparse
    import sys

    parser = argparse.ArgumentParser(prog="python -m tensegrity_mj.loop.flight",
                                     description="Fly every manoeuvre x cueing x aircraft and write the results table.")
    parser.add_argument("--table", required=True, metavar="FILE.md", help="Markdown table to write (JSON beside it)")
    parser.add_argument("--duration", type=float, default=60.0)
    parser.add_argument("--aircraft", default=",".join(TABLE_AIRCRAFT))
    args = parser.parse_args(argv)
    rows = table_rows(tuple(args.aircraft.split(",")), duration=args.duration,
                      progress=lambda r: print(f"{r['aircraft']} {r['manoeuvre']} {r['cueing']}: "
                                               f"{r['wall_s']:.1f} s", file=sys.stderr, flush=True))
    write_text_atomic(args.table, table_markdown(rows))
    from pathlib import Path

    write_text_atomic(Path(args.table).with_suffix(".json"), json.dumps(rows, indent=1, default=float) + "\n")
    return 0


if __name__ == "__main__":  # pragma: no cover
    raise SystemExit(main())
