"""Design-space sweep over (α, δ) (optionally bar length and base side): statics per design.

Per design point (every combination of the ranges):

* feasibility: :class:`~tensegrity_mj.model.design.Design` raises DesignError for designs without
  a prestressable configuration or with touching bars at q0 — the reason is recorded;
* ``clearance_q0``: least bar axis distance at q0 (analytic rigid model);
* ``max_mass``: the end of the feasible equilibrium branch in M_t (analytic.statics.continuation
  with ``mass_max=None``) and why it ends (a tendon slackens or bars touch);
* ``active_set`` / ``sigma_min``: the best six active tendons at q_g (design mass) and σ_min of
  A^a there (analytic.statics.active_tendon_selection on the analytic Jacobian);
* with ``closed_loop``: the elevator onset on MuJoCo (max ‖q̃‖, min tension, slack events);
  with ``backend='mujoco-warp'`` on MuJoCo Warp (a batch of one, float32:
  :mod:`tensegrity_mj.compiled.warp_batch`).

Every point is a pure function of its parameters, so the executors ('local': a process pool;
'dask': a distributed cluster) return the same numbers bit for bit; results come back in
grid order whatever order the workers finish in.
"""

from __future__ import annotations

import concurrent.futures
import csv
import dataclasses
import io
import itertools
import json
import math
import time

import numpy as np

from ..errors import INPUT_ERRORS, REPORTED_ERRORS, TensegrityError, about

EXECUTORS = ("local", "dask")
COLUMNS = (
    "alpha_deg",
    "delta_deg",
    "bar_length",
    "base_side",
    "feasible",
    "reason",
    "clearance_q0",
    "max_mass",
    "branch_end",
    "slack_tendon",
    "mass_ok",
    "psi_g_deg",
    "z_g",
    "active_set",
    "sigma_min",
    "max_tracking_error",
    "min_tension",
    "slack_events",
)
#: per-row wall time (s): kept in memory for the scaling figure, never written (files stay
#: reproducible)
TIMING = "seconds"


def parse_range(text: str, name: str) -> np.ndarray:
    """``"A0:A1:N"`` → N values from A0 to A1 inclusive; a single number → one value."""
    parts = str(text).split(":")
    try:
        if len(parts) == 1:
            v = float(parts[0])
            if not math.isfinite(v):
                raise ValueError
            return np.array([v])
        if len(parts) != 3:
            raise ValueError
        a0, a1, n = float(parts[0]), float(parts[1]), parts[2]
        if not (math.isfinite(a0) and math.isfinite(a1)):
            raise ValueError
    except ValueError:
        raise TensegrityError(
            f"{name} must be START:STOP:N (e.g. 40:80:9) or one number, got {text!r}"
        ) from None
    try:
        count = int(n)
    except ValueError:
        raise TensegrityError(f"{name}: N must be an integer >= 1, got {n!r} in {text!r}") from None
    if count < 1:
        raise TensegrityError(f"{name}: N must be an integer >= 1, got {count} in {text!r}")
    if count == 1 and a0 != a1:
        raise TensegrityError(f"{name}: N = 1 needs START == STOP, got {text!r}")
    return np.linspace(a0, a1, count)


@dataclasses.dataclass(frozen=True)
class Point:
    alpha_deg: float
    delta_deg: float
    bar_length: float
    base_side: float
    overrides: tuple = ()  #: other Design fields (name, value), shared by all points
    closed_loop: bool = False
    duration: float = 1.5
    backend: str = "mujoco"  #: closed-loop engine: 'mujoco' or 'mujoco-warp'


def evaluate(p: Point) -> dict:
    """Everything the sweep reports for one design (a pure function of ``p``)."""
    from analytic.dynamics import AnalyticModel
    from analytic.statics import active_tendon_selection, continuation, min_bar_distance

    from ..errors import DesignError
    from ..model.design import Design

    start = time.perf_counter()
    row = {c: None for c in COLUMNS}
    row.update(
        alpha_deg=p.alpha_deg, delta_deg=p.delta_deg, bar_length=p.bar_length, base_side=p.base_side
    )
    try:
        design = Design.from_degrees(
            p.alpha_deg,
            p.delta_deg,
            bar_length=p.bar_length,
            base_side=p.base_side,
            **dict(p.overrides),
        )
    except DesignError as exc:
        row.update(feasible=False, reason=str(exc), seconds=time.perf_counter() - start)
        return row
    row["feasible"], row["reason"] = True, ""
    model = AnalyticModel(design, "rigid")
    row["clearance_q0"] = float(min_bar_distance(model.kin, design.prestress.q0)[0])
    try:
        br = continuation(design, None, "rigid")
        row["max_mass"] = float(br.stop_mass) if br.stop_mass is not None else float(br.mass[-1])
        row["branch_end"], row["slack_tendon"] = br.stop_reason, br.slack_tendon
        row["mass_ok"] = bool(row["max_mass"] > design.mass)
        if row["mass_ok"]:
            i = int(np.searchsorted(br.mass, design.mass))
            # the equilibrium at the design mass: continue from the branch point below it
            q_g = continuation(design, design.mass, "rigid", n_steps=max(i, 1)).q[-1]
            row["psi_g_deg"], row["z_g"] = math.degrees(q_g[0]), float(q_g[5])
            act = active_tendon_selection(model.jacobian(q_g))
            row["active_set"] = " ".join(str(x) for x in act.best)
            row["sigma_min"] = float(act.sigma_min[0])
        else:
            row["reason"] = (
                f"the branch ends ({br.stop_reason}) at {row['max_mass']:.6g} kg < design mass"
            )
    except INPUT_ERRORS as exc:  # the analytic statics' errors are their own
        row["reason"] = f"statics failed: {exc}"
    if p.closed_loop and row["mass_ok"]:
        try:
            row.update(_closed_loop(design, p))
        except REPORTED_ERRORS as exc:
            row["reason"] = f"closed loop failed: {exc}"
    row["seconds"] = time.perf_counter() - start
    return row


def _closed_loop(design, p: Point) -> dict:
    """The elevator onset's max ‖q̃‖, min tension and slack events on ``p.backend``."""
    if p.backend == "mujoco-warp":
        from .batch import run_batch

        r = run_batch(
            [design], design, scenario="elevator", duration=p.duration, backend="mujoco-warp"
        ).results[0]
        return {
            "max_tracking_error": float(np.linalg.norm(r.q - r.q_des, axis=1).max()),
            "min_tension": float(np.nanmin(r.tensions)),
            "slack_events": sum(f.kind == "slack" for f in r.faults),
        }
    from .experiments import run_experiment

    s = run_experiment("elevator", design=design, duration=p.duration).summary()
    return {
        "max_tracking_error": s["max_tracking_error"],
        "min_tension": s["min_tension"],
        "slack_events": len(s["slack_events"]),
    }


def grid_points(
    alpha,
    delta,
    bar_length=(5.0,),
    base_side=(3.33,),
    *,
    overrides=(),
    closed_loop=False,
    duration=1.5,
    backend="mujoco",
) -> list[Point]:
    return [
        Point(
            float(a),
            float(d),
            float(lb),
            float(bs),
            tuple(overrides),
            bool(closed_loop),
            float(duration),
            str(backend),
        )
        for a, d, lb, bs in itertools.product(alpha, delta, bar_length, base_side)
    ]


def check_executor(executor: str, workers, scheduler) -> None:
    if executor not in EXECUTORS:
        raise about(
            TensegrityError(f"executor must be one of {', '.join(EXECUTORS)}, got {executor!r}"),
            "executor",
        )
    if workers is not None and (not isinstance(workers, int) or workers < 1):
        raise about(TensegrityError(f"workers must be an integer >= 1, got {workers!r}"), "workers")
    if executor == "local" and scheduler:
        raise about(TensegrityError("scheduler needs executor dask"), "scheduler", "executor")


def dask_client(scheduler: str | None, workers: int | None, timeout: float = 5.0):
    """A distributed Client on ``scheduler``, or on a new LocalCluster (127.0.0.1) when None."""
    try:
        from distributed import Client, LocalCluster
    except ImportError:
        raise about(
            TensegrityError(
                "executor dask needs the dask extra: pip install 'tensegrity-mj[dask]'"
            ),
            "executor",
        ) from None
    if scheduler:
        try:
            return Client(scheduler, timeout=timeout), None
        except (OSError, TimeoutError, ValueError) as exc:
            first = str(exc).splitlines()[0] if str(exc) else ""
            raise about(
                TensegrityError(
                    f"scheduler {scheduler!r} is unreachable: {type(exc).__name__}: {first}".rstrip(
                        ": "
                    )
                ),
                "scheduler",
            ) from None
    cluster = LocalCluster(
        n_workers=workers or 2,
        threads_per_worker=1,
        host="127.0.0.1",
        dashboard_address=None,
        processes=True,
    )
    return Client(cluster), cluster


def run_points(
    points,
    executor: str = "local",
    *,
    workers: int | None = None,
    scheduler: str | None = None,
    client=None,
) -> list[dict]:
    """Evaluate ``points`` on the chosen executor; rows in the order of ``points``."""
    return map_ordered(
        evaluate, points, executor, workers=workers, scheduler=scheduler, client=client
    )


def map_ordered(
    func,
    items,
    executor: str = "local",
    *,
    workers: int | None = None,
    scheduler: str | None = None,
    client=None,
) -> list:
    """``[func(x) for x in items]`` on the chosen executor (a process pool, or Dask), in order.

    ``func`` must be a module-level function (it travels to the workers by name).
    """
    check_executor(executor, workers, scheduler)
    items = list(items)
    if executor == "local":
        if workers == 1 or len(items) <= 1:
            return [func(x) for x in items]
        with concurrent.futures.ProcessPoolExecutor(max_workers=workers) as pool:
            return list(pool.map(func, items, chunksize=1))
    own = None
    if client is None:
        client, own = dask_client(scheduler, workers)
    try:
        futures = client.map(func, items, pure=False)
        return client.gather(futures)
    finally:
        if own is not None or scheduler:
            client.close()
        if own is not None:
            own.close()


def table_csv(rows) -> str:
    buf = io.StringIO()
    w = csv.DictWriter(buf, fieldnames=COLUMNS, lineterminator="\n")
    w.writeheader()
    for r in rows:
        w.writerow(
            {
                k: ("" if r[k] is None else (repr(r[k]) if isinstance(r[k], float) else r[k]))
                for k in COLUMNS
            }
        )
    return buf.getvalue()


def plot_maps(rows, alpha, delta, path, command=None) -> None:
    """Maps over (α, δ) of clearance, largest mass and σ_min (first bar length / base side)."""
    from matplotlib.figure import Figure

    lb, bs = rows[0]["bar_length"], rows[0]["base_side"]
    sel = {
        (r["alpha_deg"], r["delta_deg"]): r
        for r in rows
        if r["bar_length"] == lb and r["base_side"] == bs
    }
    fig = Figure(figsize=(13, 4), layout="constrained")
    axes = fig.subplots(1, 3)
    for ax, key, label in zip(
        axes,
        ("clearance_q0", "max_mass", "sigma_min"),
        ("clearance at q0 (m)", "largest cabin mass (kg)", "σ_min of best active set"),
        strict=False,
    ):
        z = np.array(
            [
                [
                    np.nan
                    if sel[(float(a), float(d))][key] is None
                    else sel[(float(a), float(d))][key]
                    for a in alpha
                ]
                for d in delta
            ],
            dtype=float,
        )
        if len(alpha) > 1 and len(delta) > 1:
            im = ax.pcolormesh(alpha, delta, z, shading="nearest")
            fig.colorbar(im, ax=ax)
        else:
            ax.plot(alpha if len(alpha) > 1 else delta, z.ravel(), "o-")
        ax.set_xlabel("α (deg)")
        ax.set_ylabel("δ (deg)")
        ax.set_title(label)
    fig.suptitle(f"design sweep (l = {lb:g} m, b = {bs:g} m); blank = infeasible")
    from ..io import save_figure

    save_figure(fig, path, dpi=110, command=command)


def summary_json(rows, command=None) -> str:
    from ..provenance import provenance

    rows = [{k: v for k, v in r.items() if k != TIMING} for r in rows]
    return json.dumps(
        {
            "rows": rows,
            "n": len(rows),
            "feasible": sum(bool(r["feasible"]) for r in rows),
            "provenance": provenance(command=command),
        },
        indent=1,
    )
