"""Benchmarks (``make bench``): prints ONE JSON object.

Every figure is the median of ``repeats`` runs; every ratio compares figures measured side by
side in this same run (interleaved, so machine load affects both alike).
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import numpy as np  # noqa: E402


def _median(f, repeats):
    return statistics.median(f() for _ in range(repeats))


def raw_and_closed_loop(steps=3000, repeats=7):
    """(bare mj_step µs, closed-loop µs per step) on one core, interleaved: the elevator onset on
    the MuJoCo plant (record mode, monitors and results included; the paper's 3 s, of which the
    ~2.2 s before the desired motion leaves D are flown) against plain mj_step of the same model."""
    import mujoco

    from tensegrity_mj.model.design import Design
    from tensegrity_mj.plants.mujoco_plant import MujocoPlant
    from tensegrity_mj.studies import experiments as ex

    plant = MujocoPlant(Design.paper())
    m, d = plant.model, plant.data

    def raw():
        mujoco.mj_resetDataKeyframe(m, d, m.key("equilibrium").id)
        t = time.perf_counter()
        for _ in range(steps):
            mujoco.mj_step(m, d)
        return (time.perf_counter() - t) / steps * 1e6

    def loop():
        e = ex.run_experiment("elevator", duration=steps * 1e-3)
        return e.wall_s / (len(e.result.t) - 1) * 1e6

    ex.run_experiment(
        "elevator", duration=0.01
    )  # warm-up: loads (or compiles) the kernels outside the timing
    raws, loops = [], []
    for _ in range(repeats):
        raws.append(raw())
        loops.append(loop())
    return statistics.median(raws), statistics.median(loops)


def _closed_batch(n, duration, nthread, record=False):
    from tensegrity_mj.model.design import Design
    from tensegrity_mj.studies.batch import run_batch

    d = Design.paper()
    b = run_batch([d] * n, d, duration=duration, nthread=nthread, record=record)
    return b.steps / b.wall_s


def _bare_batch(n, steps, nthread):
    """Plain mj_step (RK4) of the same physics model, N simulations in one mujoco.batch.Batch."""
    from mujoco import batch as mjbatch

    from tensegrity_mj.model.design import Design
    from tensegrity_mj.model.mjcf import generate
    from tensegrity_mj.plants.mujoco_plant import physics_model

    model = physics_model(generate(Design.paper()))
    b = mjbatch.Batch(model, n, nthread)
    b.reset(keyframe=model.key("equilibrium").id)
    t = time.perf_counter()
    for _ in range(steps):
        b.step()
    return n * steps / (time.perf_counter() - t)


def batch_throughput(ns=(64, 256), duration=0.5, repeats=3):
    """Closed-loop cabin-steps/s against bare Batch mj_step of the same model, every core,
    interleaved.

    The closed loop records its histories and runs its monitors (what robustness runs do);
    ``..._lean`` keeps only the last row (record=False), ``..._one_thread`` uses one core.
    """
    cores = os.cpu_count() or 1
    _closed_batch(2, 0.01, 0)  # warm-up: kernels, thread pool
    steps = int(round(duration / 1e-3))
    out = {
        k: {}
        for k in (
            "batch_steps_per_s",
            "bare_batch_steps_per_s",
            "batch_steps_per_s_lean",
            "batch_steps_per_s_one_thread",
        )
    }
    for n in ns:
        runs = {k: [] for k in out}
        for _ in range(repeats):
            runs["batch_steps_per_s"].append(_closed_batch(n, duration, 0, record=True))
            runs["bare_batch_steps_per_s"].append(_bare_batch(n, steps, cores))
            runs["batch_steps_per_s_lean"].append(_closed_batch(n, duration, 0))
            runs["batch_steps_per_s_one_thread"].append(_closed_batch(n, duration, 1, record=True))
        for k in out:
            out[k][str(n)] = statistics.median(runs[k])
    ratio = {
        k: out["batch_steps_per_s"][k] / out["bare_batch_steps_per_s"][k]
        for k in out["batch_steps_per_s"]
    }
    return {"batch_threads": cores, **out, "batch_vs_bare_ratio": ratio}


def scaling(ns=(1, 4, 16, 64, 256, 1024, 4096), cabin_steps=2e5, plot=None, repeats=3):
    """Closed-loop cabin-steps/s against the number of cabins N (every core, histories recorded),
    the median of ``repeats``, and where adding cabins stops paying: the least N within 5 % of the
    best throughput.

    Each run flies at most 1.5 s (robust-nominal's desired motion stays inside D that long, so every
    requested step is flown) and about ``cabin_steps`` cabin-steps; fewer cabins fly more runs."""
    _closed_batch(2, 0.01, 0)
    out = {}
    for n in ns:
        duration = min(1.5, max(0.02, round(cabin_steps / n) * 1e-3))
        runs = max(1, int(round(cabin_steps / (n * duration / 1e-3))))
        out[str(n)] = statistics.median(
            statistics.mean(_closed_batch(n, duration, 0, record=True) for _ in range(runs))
            for _ in range(repeats)
        )
    best = max(out.values())
    saturation = min(int(k) for k, v in out.items() if v >= 0.95 * best)
    if plot:
        from matplotlib.figure import Figure

        fig = Figure(figsize=(6, 4))
        ax = fig.add_subplot()
        ax.semilogx([int(k) for k in out], list(out.values()), "o-")
        ax.axvline(saturation, color="k", ls=":", lw=0.8)
        ax.set_xlabel("cabins N")
        ax.set_ylabel("closed-loop cabin-steps per second")
        ax.set_title(
            f"Batched closed loop on {os.cpu_count()} CPU cores (saturates at N = {saturation})",
            fontsize=9,
        )
        ax.grid(True, which="both", alpha=0.3)
        fig.tight_layout()
        Path(plot).parent.mkdir(parents=True, exist_ok=True)
        fig.savefig(plot, dpi=110)
    return {
        "scaling": out,
        "scaling_saturates_at_n": saturation,
        "scaling_plot": str(plot) if plot else None,
    }


def warp_batch_throughput(n=None, steps=None, device=None):
    """Closed-loop cabin-steps/s of the MuJoCo Warp batch (record=False) on ``device`` (Warp's
    preferred one: a GPU if there is one), and which device gave the figure. N = 4096 cabins and
    1000 steps on a GPU (the goal there: >= 1e6 steps/s), 64 and 100 on Warp's CPU device (one
    thread: ~0.2 ms + ~25 us per cabin a step). A warm-up run compiles or loads the kernels first;
    the figure times the steps and the final copy, not the set-up."""
    from tensegrity_mj.compiled import warp_batch as wb
    from tensegrity_mj.errors import TensegrityError
    from tensegrity_mj.model.design import Design
    from tensegrity_mj.studies.batch import run_batch

    try:
        where = wb.device_name(device)
    except TensegrityError as exc:
        return {
            "warp_device": None,
            "warp_batch_steps_per_s": None,
            "warp_n": n,
            "warp_error": str(exc),
        }
    gpu = where.startswith("cuda")
    n = n or (4096 if gpu else 64)
    steps = steps or (1000 if gpu else 100)
    d = Design.paper()
    run_batch([d] * 2, d, duration=0.002, backend="mujoco-warp", device=where, record=False)
    b = run_batch(
        [d] * n, d, duration=steps * 1e-3, backend="mujoco-warp", device=where, record=False
    )
    return {
        "warp_device": b.device,
        "warp_batch_steps_per_s": b.steps / b.wall_s,
        "warp_n": n,
        "warp_steps": steps,
        "warp_precision": b.precision,
    }


def bounds(sample=50, repeats=1, seed=0):
    from analytic.bounds import BoundsGrid, controller_bounds, naive_point_values
    from analytic.statics import equilibrium
    from tensegrity_mj.model.design import Design

    d = Design.paper()
    q_g = equilibrium(d).q
    grid = BoundsGrid.paper(q_g, d.base_side)
    res = []
    for _ in range(repeats):
        t = time.perf_counter()
        b = controller_bounds(d, q_g)
        res.append((time.perf_counter() - t, b))
    fast_s = statistics.median(r[0] for r in res)
    b = res[0][1]
    poses = grid.poses()
    rng = np.random.default_rng(seed)
    pick = rng.choice(len(poses), size=sample, replace=False)
    masses = rng.choice(grid.masses, size=sample)
    t = time.perf_counter()
    vals = [
        naive_point_values(d, q_g, (1, 2, 3, 4, 5, 6), poses[i], mu)
        for i, mu in zip(pick, masses, strict=False)
    ]
    per_point = (time.perf_counter() - t) / sample
    # identical maxima: the naive evaluation at the argmax of beta3 and at the grid's extremes
    q_arg, mu_arg = b.argmax_beta3
    naive_at_arg = naive_point_values(d, q_g, (1, 2, 3, 4, 5, 6), q_arg, mu_arg)[3]
    return {
        "bounds_grid_s": fast_s,
        "bounds_naive_extrapolated_s": per_point * b.n_points,
        "bounds_ratio": per_point * b.n_points / fast_s,
        "bounds_n_points": b.n_points,
        "bounds_beta3": b.beta3,
        "bounds_naive_beta3_at_argmax": naive_at_arg,
        "bounds_beta3_rel_diff": abs(naive_at_arg - b.beta3) / b.beta3,
        "bounds_sample_max_below_beta3": bool(max(v[3] for v in vals) <= b.beta3 * (1 + 1e-12)),
    }


def analytic_rhs(n=2000, repeats=3):
    """The numpy analytic model's right-hand side q̈ = M⁻¹(u − C q̇ − F), evaluations per second at
    one state."""
    from analytic.dynamics import AnalyticModel
    from tensegrity_mj.model.design import Design

    model = AnalyticModel(Design.paper(), "rigid")
    q = np.array(Design.paper().prestress.q0, float)
    qd = np.zeros(6)

    def one():
        t = time.perf_counter()
        for _ in range(n):
            model.qdd(q, qd)
        return n / (time.perf_counter() - t)

    return {"analytic_rhs_per_s": _median(one, repeats)}


def _analytic_closed_loop(integrator: str, fast: bool, duration: float):
    """A function timing the elevator onset on the analytic plant (``integrator``), on the compiled
    fast path or the reference loop; it returns simulated seconds per wall-clock second."""
    from tensegrity_mj.compiled.closed_loop import run_closed_loop
    from tensegrity_mj.control import TrackingController
    from tensegrity_mj.studies import experiments as ex

    s = ex.prepare_run("elevator", backend="analytic", integrator=integrator, duration=duration)
    controller = TrackingController(s.tracker, s.passive_rest_lengths, s.stiffness)
    q0, qd0 = s.plant.q, s.plant.qd

    def one():
        s.plant.reset(q0, qd0)
        t = time.perf_counter()
        r = run_closed_loop(
            s.plant,
            controller,
            s.desired,
            s.domain,
            bar_diameter=2 * s.nominal.bar_radius,
            t_end=duration,
            fast=fast,
        )
        return (len(r.t) - 1) * s.plant.dt / (time.perf_counter() - t)

    return one


def analytic_speed(repeats=3, duration=2.0):
    """The analytic plant's real-time factor (compiled RK4, read every 1 ms step, as the loop reads
    it), the closed loop on it — the compiled fast path, and beside it the reference loop (per-step
    Python around the plant) on the same plant, and the reference loop on the DOP853 plant (the
    tight-tolerance reference) — and the validation reference's cost (DOP853 at 1e-13 over a free
    response), each the median of ``repeats``."""
    from analytic.statics import equilibrium
    from tensegrity_mj.model.design import Design
    from tensegrity_mj.plants.analytic_plant import realtime_factor
    from validation.harness import reference

    d = Design.paper()
    plant = [realtime_factor(d, duration=duration) for _ in range(repeats)]
    loops = {
        "fast": _analytic_closed_loop("rk4", True, duration),
        "reference": _analytic_closed_loop("rk4", False, duration),
        "dop853": _analytic_closed_loop("dop853", False, duration),
    }
    loops["fast"]()  # warm-up: loads (or compiles) the kernels outside the timing
    rtf = {k: [] for k in loops}
    for _ in range(repeats):  # interleaved
        for k, f in loops.items():
            rtf[k].append(f())
    rtf = {k: statistics.median(v) for k, v in rtf.items()}
    q_g = equilibrium(d).q
    t_eval = np.arange(0.0, duration + 1e-12, 0.02)

    def ref():
        t = time.perf_counter()
        reference(d, q_g + 0.01, np.full(6, 0.05), t_eval)
        return (time.perf_counter() - t) / duration

    step_us = {k: 1e-3 / v * 1e6 for k, v in rtf.items()}  # 1 ms steps
    return {
        "analytic_realtime_factor": statistics.median(p["analytic_realtime_factor"] for p in plant),
        "analytic_plant_integrator": plant[0]["integrator"],
        "analytic_plant_compiled": plant[0]["compiled"],
        "analytic_closed_loop_realtime_factor": rtf["fast"],
        "analytic_closed_loop_realtime_factor_reference_loop": rtf["reference"],
        "analytic_closed_loop_fast_vs_reference_ratio": rtf["fast"] / rtf["reference"],
        "analytic_closed_loop_step_us": step_us["fast"],
        "analytic_closed_loop_reference_loop_step_us": step_us["reference"],
        "analytic_closed_loop_realtime_factor_dop853": rtf["dop853"],
        "analytic_reference_s_per_sim_s": _median(ref, repeats),
    }


def statics(repeats=3):
    from analytic.dynamics import AnalyticModel
    from analytic.statics import active_tendon_selection, continuation, equilibrium
    from tensegrity_mj.model.design import Design

    d = Design.paper()
    q_g = equilibrium(d).q
    a = AnalyticModel(d, "rigid").jacobian(q_g)

    def act():
        t = time.perf_counter()
        active_tendon_selection(a)
        return time.perf_counter() - t

    def cont():
        t = time.perf_counter()
        continuation(d, 300.0, "rigid")
        continuation(d, 300.0, "paper")
        return time.perf_counter() - t

    return {"active_set_s": _median(act, repeats), "continuation_s": _median(cont, repeats)}


def workspace_speed(n=20000, repeats=3, workers=(1, 2)):
    """Poses checked per second by ``tensegrity-mj workspace``'s feasibility test (the paper's
    design, poses drawn around q_g over ±0.5 rad and ±1.3 m, ~45 % feasible): all twelve and the
    paper's six, with the binding constraint named and as a yes or no; the all-twelve yes-or-no
    over the local process pool by workers; the per-axis ranges' wall time; one tension
    distribution at q_g (what the all-tendon controller pays per step on the reference loop)."""
    import tensegrity_mj.workspace as ws
    from analytic.statics import equilibrium
    from tensegrity_mj.model.design import Design
    from tensegrity_mj.tension_distribution import distribute

    d = Design.paper()
    q_g = equilibrium(d).q
    poses = q_g + np.random.default_rng(0).uniform(-1, 1, (n, 6)) * np.array([0.5] * 3 + [1.3] * 3)
    out = {}
    for label, active in (("all", ws.ALL_TENDONS), ("six", ws.PAPER_SIX)):
        chk = ws.PoseChecker(d, ws.WorkspaceSettings(active=active))
        for named in (True, False):

            def run(chk=chk, named=named):
                t = time.perf_counter()
                chk.classify(poses, name=named)
                return time.perf_counter() - t

            out[f"{label}{'_named' if named else ''}"] = n / _median(run, repeats)
    by_workers = {}
    for w in workers:
        ex = ws.Executor("local", workers=w, chunk=max(1, n // (2 * w)))

        def run_pool(ex=ex):
            t = time.perf_counter()
            ex.classify(d, ws.WorkspaceSettings(), poses, name=False)
            return time.perf_counter() - t

        by_workers[str(w)] = n / _median(run_pool, repeats)

    def ranges():
        t = time.perf_counter()
        ws.axis_ranges(d, ws.WorkspaceSettings(), q_g)
        return time.perf_counter() - t

    _, A = ws.PoseChecker(d, ws.WorkspaceSettings()).kin.lengths_and_jacobian(q_g)
    tg = equilibrium(d).tensions

    def one_call(k=200):
        t = time.perf_counter()
        for _ in range(k):
            distribute(A, A @ tg + 1.0, 50.0, 1e4, tg, closest=True)
        return (time.perf_counter() - t) / k * 1e6

    return {
        "workspace_poses_per_s": out,
        "workspace_poses_per_s_by_workers": by_workers,
        "workspace_ranges_s": _median(ranges, repeats),
        "tension_distribution_call_us": _median(one_call, repeats),
    }


def sweep_scaling(workers=(1, 2), grid="40:80:4", delta="40:70:3"):
    from tensegrity_mj.studies import sweep as sw

    pts = sw.grid_points(sw.parse_range(grid, "alpha"), sw.parse_range(delta, "delta"))
    out = {}
    for w in workers:
        t = time.perf_counter()
        sw.run_points(pts, "local", workers=w)
        out[str(w)] = len(pts) / (time.perf_counter() - t)
    return out


FLIGHT_CHILD = """
import json, sys, time
from tensegrity_mj.studies.cued_flight import fly
out = {}
for ac, man in json.loads(sys.argv[1]):
    start = time.perf_counter()
    run = fly(ac, man, float(sys.argv[2]), "mpc")
    wall = time.perf_counter() - start
    i = run.cue.info
    out[f"{ac}/{man}"] = {"wall_per_sim_s": wall / run.duration,
                          **{k[:-2] + "_per_sim_s": v / run.duration for k, v in run.wall.items()},
                          "update_mean_ms": 1e3 * i["solve_time_mean_s"],
                          "update_p99_ms": 1e3 * i["solve_time_p99_s"],
                          "update_max_ms": 1e3 * i["solve_time_max_s"], "updates": i["updates"],
                          "fallbacks": i["fallbacks"], "solver_status": i["solver_status"]}
print(json.dumps(out))
"""


def flight_realtime(duration=60.0, flights=(("c172p", "turbulence"), ("A320", "turbulence"))):
    """Whole flights with MPC cueing (aircraft, cueing, closed loop, metrics) by the wall clock,
    single-threaded: a child process with numba's, OpenMP's and BLAS's pools capped at one thread.
    Wall seconds per simulated second (below 1: faster than real time), per stage, and the MPC's
    update-time distribution."""
    import subprocess

    try:
        import jsbsim  # noqa: F401
        import osqp  # noqa: F401
    except ImportError:
        return {"flight_realtime": "needs the flight extra"}
    env = dict(
        os.environ,
        NUMBA_NUM_THREADS="1",
        OMP_NUM_THREADS="1",
        OPENBLAS_NUM_THREADS="1",
        MKL_NUM_THREADS="1",
    )
    res = subprocess.run(
        [sys.executable, "-c", FLIGHT_CHILD, json.dumps(flights), str(duration)],
        env=env,
        capture_output=True,
        text=True,
        check=True,
    )
    per = json.loads(res.stdout)
    return {
        "flight_realtime": per,
        "flight_mpc_wall_per_sim_s_max": max(v["wall_per_sim_s"] for v in per.values()),
    }


def _serve_child(args, timeout=300.0):
    """``tensegrity-mj serve ARGS`` in a child process: (process, port) once it is ready."""
    import queue
    import subprocess
    import threading

    proc = subprocess.Popen(
        [sys.executable, "-m", "tensegrity_mj", "serve", *args],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        cwd=Path(__file__).resolve().parents[1],
    )
    lines: queue.Queue = queue.Queue()
    threading.Thread(target=lambda: [lines.put(x) for x in proc.stdout], daemon=True).start()
    try:
        line = lines.get(timeout=timeout)
    except queue.Empty:
        line = ""
    if not line.startswith("listening on udp://"):
        proc.kill()
        raise RuntimeError(f"serve did not start: {line!r} {proc.stderr.read()}")
    return proc, int(line.strip().rsplit(":", 1)[1])


def _rss_mb(pid: int) -> float:
    with open(f"/proc/{pid}/status") as fh:
        return next(int(x.split()[1]) for x in fh if x.startswith("VmRSS:")) / 1024


def _served(
    cueing: str, duration: float, rate_hz: float, rss_every: float | None = None, folder=None
):
    """One served session: JSBSim (c172p in turbulence, paced to the wall clock) streaming
    FGNetFDM at ``rate_hz`` to ``serve`` on 127.0.0.1 for ``duration`` s, then SIGINT; its
    summary, the machine's load average before and after, the server's RSS (MB) every
    ``rss_every`` s."""
    import signal
    import tempfile
    import threading

    from tensegrity_mj.live.reference_client import stream_jsbsim

    with tempfile.TemporaryDirectory(prefix="bench-serve-", dir=folder) as tmp:
        summary = Path(tmp) / "s.json"
        proc, port = _serve_child(
            [
                "--listen",
                "127.0.0.1:0",
                "--cueing",
                cueing,
                "-o",
                str(Path(tmp) / "r.npz"),
                "--summary-json",
                str(summary),
            ]
        )
        rss, stop = [], threading.Event()

        def sample():
            start = time.monotonic()
            while not stop.wait(rss_every):
                rss.append((time.monotonic() - start, _rss_mb(proc.pid)))

        load0 = os.getloadavg()
        rss.append((0.0, _rss_mb(proc.pid)))
        sampler = threading.Thread(target=sample, daemon=True) if rss_every else None
        if sampler:
            sampler.start()
        try:
            stream_jsbsim(
                port,
                aircraft="c172p",
                manoeuvre="turbulence",
                duration=duration,
                rate_hz=rate_hz,
                realtime=True,
            )
        finally:
            stop.set()
            rss.append((duration, _rss_mb(proc.pid)))
            proc.send_signal(signal.SIGINT)
            proc.wait(timeout=600)
        s = json.loads(summary.read_text())
    return s, {"load_before": load0, "load_after": os.getloadavg()}, rss


def serve_latency(duration=60.0, rate_hz=60.0, cueings=("classical", "mpc")):
    """``serve`` at 60 Hz input and 1 kHz physics: latency (packet arrival → first command using
    it) p50 / p99 / max, late steps (commands out after their 1 ms period ended), per cueing, on
    127.0.0.1; the targets beside."""
    try:
        import jsbsim  # noqa: F401
        import osqp  # noqa: F401
    except ImportError:
        return {"serve": "needs the flight extra"}
    targets = {"classical": 5.0, "mpc": 45.0}
    out = {}
    for cueing in cueings:
        s, load, _ = _served(cueing, duration, rate_hz)
        info = s["cueing_info"]
        out[cueing] = {
            "latency_ms": s["latency_ms"],
            "late_steps": s["late_steps"],
            "steps": s["steps"],
            "late_step_fraction": s["late_step_fraction"],
            "command_delay_ms": s["command_delay_ms"],
            "clock_resyncs": s["clock_resyncs"],
            "packets_accepted": s["packets_accepted"],
            "duration_flown": s["duration_flown"],
            "stream_s": duration,
            "input_hz": rate_hz,
            **load,
            "p99_target_ms": targets[cueing],
            "p99_met": s["latency_ms"]["p99"] is not None
            and s["latency_ms"]["p99"] <= targets[cueing],
            "late_target_met": s["late_step_fraction"] is not None
            and s["late_step_fraction"] <= 1e-3,
        }
        if cueing == "mpc":
            out[cueing]["mpc"] = {
                k: info[k]
                for k in (
                    "updates",
                    "fallbacks",
                    "updates_late",
                    "solve_time_p99_s",
                    "solve_time_max_s",
                    "budget_s",
                    "osqp_time_limit_s",
                )
            }
    return {"serve": out}


def serve_soak(duration=600.0, rate_hz=120.0, rss_every=10.0):
    """``serve`` (classical) for ``duration`` s at 120 Hz input: the server's RSS over time
    (growth after the first minute, when every buffer is held: the record's window is taken up
    front), latency percentiles."""
    try:
        import jsbsim  # noqa: F401
    except ImportError:
        return {"serve_soak": "needs the flight extra"}
    s, load, rss = _served("classical", duration, rate_hz, rss_every=min(rss_every, duration / 4))
    t, mb = np.array(rss).T
    late = t >= min(60.0, duration / 2)
    slope = float(np.polyfit(t[late], mb[late], 1)[0] * 60.0) if late.sum() >= 2 else None
    return {
        "serve_soak": {
            "stream_s": duration,
            "input_hz": rate_hz,
            "rss_mb_start": float(mb[0]),
            "rss_mb_end": float(mb[-1]),
            "rss_mb_max": float(mb.max()),
            "rss_growth_mb_after_first_minute": float(mb[-1] - mb[late][0]),
            "rss_slope_mb_per_min": slope,
            "latency_ms": s["latency_ms"],
            "late_steps": s["late_steps"],
            "steps": s["steps"],
            "late_step_fraction": s["late_step_fraction"],
            "packets_accepted": s["packets_accepted"],
            "clock_resyncs": s["clock_resyncs"],
            **load,
        }
    }


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--quick", action="store_true", help="tiny sizes (smoke test)")
    ap.add_argument(
        "--out", default="out/bench", help="folder for the bench's figures (default out/bench)"
    )
    ap.add_argument(
        "--only",
        choices=("serve",),
        default=None,
        help="one section only: serve (the live server's latency, late steps, soak)",
    )
    args = ap.parse_args(argv)
    q = args.quick
    if args.only == "serve":
        res = {"cpus": os.cpu_count(), "load_average": os.getloadavg()}
        res.update(serve_latency(duration=3.0 if q else 60.0))
        res.update(serve_soak(duration=4.0 if q else 600.0))
        print(json.dumps(res, indent=1))
        return 0
    from tensegrity_mj.compiled import kernels
    from tensegrity_mj.provenance import package_versions

    res = {
        "cpus": os.cpu_count(),
        "numba_kernels": kernels.enabled(),
        "versions": package_versions(
            [
                "tensegrity-mj",
                "mujoco",
                "numpy",
                "scipy",
                "numba",
                "mujoco-warp",
                "warp-lang",
                "jsbsim",
                "osqp",
            ]
        ),
    }
    if not kernels.enabled():
        print(
            json.dumps(
                {
                    "error": (
                        "the benchmarks time the compiled fast "
                        "path: pip install 'tensegrity-mj[perf]'"
                    )
                }
            )
        )
        return 2
    raw, loop = raw_and_closed_loop(steps=50 if q else 3000, repeats=1 if q else 7)
    res.update(raw_step_us=raw, closed_loop_step_us=loop, closed_loop_vs_bare_ratio=loop / raw)
    res.update(
        batch_throughput(
            ns=(2, 4) if q else (64, 256), duration=0.02 if q else 0.5, repeats=1 if q else 3
        )
    )
    res.update(
        scaling(
            ns=(1, 4) if q else (1, 4, 16, 64, 256, 1024, 4096),
            cabin_steps=200 if q else 1e5,
            repeats=1 if q else 3,
            plot=None if q else Path(args.out) / "scaling.png",
        )
    )
    res.update(warp_batch_throughput(n=2 if q else None, steps=5 if q else None))
    res.update(bounds(sample=3 if q else 50))
    res.update(analytic_rhs(n=20 if q else 2000, repeats=1 if q else 3))
    res.update(analytic_speed(repeats=1 if q else 3, duration=0.05 if q else 2.0))
    # the MuJoCo closed loop's step against the DOP853 analytic plant's on the reference loop (both
    # measured above)
    res["wall_ratio_mujoco_over_analytic"] = res["closed_loop_step_us"] / (
        1e6 * 1e-3 / res["analytic_closed_loop_realtime_factor_dop853"]
    )
    res.update(statics(repeats=1 if q else 3))
    res.update(
        flight_realtime(
            duration=1.0 if q else 60.0,
            flights=(("c172p", "turn"),)
            if q
            else (("c172p", "turbulence"), ("A320", "turbulence")),
        )
    )
    res.update(
        workspace_speed(n=200 if q else 20000, repeats=1 if q else 3, workers=(1,) if q else (1, 2))
    )
    res.update(serve_latency(duration=3.0 if q else 60.0))
    res.update(serve_soak(duration=4.0 if q else 600.0))
    res["sweep_designs_per_s_by_workers"] = sweep_scaling(
        workers=(1,) if q else (1, 2),
        grid="60:60:1" if q else "40:80:4",
        delta="60:60:1" if q else "40:70:3",
    )
    print(json.dumps(res, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
