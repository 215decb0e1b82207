"""``tensegrity-mj robustness``: the nominal controller on N random cabins, all in one MuJoCo batch.

Each sample scales the cabin mass by f_m and the three principal moments of inertia by one
common f_J, drawn independently and uniformly in [0.5, 1.5] (±50 %) from a seeded generator
(numpy default_rng(seed)). One common inertia factor keeps J a rigid body's (the triangle
inequality J1 + J2 ≥ J3 can fail when the three are drawn separately). The controller is the
one designed for the nominal cabin (u0, bounds, gains unchanged), as in Fig. 11; the desired
motion is the 'robust-nominal' scenario (δ_e^A = 5°, the paper's robustness manoeuvre) unless
--scenario elevator (2°) is given. Samples that cannot carry their mass are reported as such.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np

SCENARIOS = ("robust-nominal", "elevator")
COLUMNS = (
    "sample",
    "mass_factor",
    "inertia_factor",
    "mass",
    "steps",
    "max_tracking_error",
    "guarantee_holds",
    "min_tension",
    "slack_events",
    "first_slack_time",
    "min_bar_distance",
    "stop_reason",
)


def draw_samples(nominal, samples: int, seed: int):
    import dataclasses

    from ...studies.experiments import perturbed  # noqa: F401 (the same scaling, with separate factors)

    rng = np.random.default_rng(seed)
    f = rng.uniform(0.5, 1.5, size=(samples, 2))
    designs = [
        dataclasses.replace(
            nominal, mass=nominal.mass * fm, inertia=tuple(j * fj for j in nominal.inertia)
        )
        for fm, fj in f
    ]
    return f, designs


def summarize_run(result, params) -> dict:
    err = np.linalg.norm(result.q - result.q_des, axis=1)
    derr0 = float(np.linalg.norm(result.qd[0] - result.qd_des[0]))
    bound = params.guarantee(result.t - result.t[0], float(err[0]), derr0)
    slack = [f for f in result.faults if f.kind == "slack"]
    return {
        "steps": int(len(result.t)),
        "max_tracking_error": float(err.max()),
        "guarantee_holds": bool(np.all(err <= bound)),
        "min_tension": float(np.nanmin(result.tensions)),
        "slack_events": len(slack),
        "first_slack_time": slack[0].time if slack else None,
        "min_bar_distance": float(np.nanmin(result.min_bar_distance)),
        "stop_reason": result.stop_reason,
    }


def _plot(rows, path, scenario, command=None):
    from matplotlib.figure import Figure

    ok = [r for r in rows if r["steps"]]
    fm = np.array([r["mass_factor"] for r in ok])
    fj = np.array([r["inertia_factor"] for r in ok])
    fig = Figure(figsize=(14, 4), layout="constrained")
    axes = fig.subplots(1, 3)
    for ax, key, label in zip(
        axes,
        ("max_tracking_error", "min_tension", "slack_events"),
        ("max ‖q̃‖", "min tendon tension (N)", "slack events"),
        strict=False,
    ):
        v = np.array([r[key] for r in ok], dtype=float)
        sc = ax.scatter(fm, v, c=fj, cmap="viridis", vmin=0.5, vmax=1.5)
        ax.set_xlabel("mass factor f_m")
        ax.set_ylabel(label)
        ax.grid(alpha=0.3)
    fig.colorbar(sc, ax=axes[-1], label="inertia factor f_J")
    fig.suptitle(f"nominal controller on {len(rows)} cabins (±50 % mass and inertia), {scenario}")
    from ...io import save_figure

    save_figure(fig, path, dpi=110, command=command)


def _cmd(args: argparse.Namespace) -> int:
    from ...checks import positive, whole
    from ...errors import TensegrityError
    from ...io import reserved
    from ..main import design_from_args

    whole("--samples", args.samples, 1)
    positive("--duration", args.duration, "s")
    if args.scenario not in SCENARIOS:
        raise TensegrityError(
            f"--scenario must be one of {', '.join(SCENARIOS)}, got {args.scenario!r}"
        )
    from ...studies.batch import check_backend

    check_backend(args.backend)
    out = Path(args.output)
    if out.exists() and not out.is_dir():
        raise TensegrityError(f"output {str(out)!r} must be a folder")
    nominal = design_from_args(args)
    with reserved(
        *(out / name for name in ("robustness.csv", "robustness.json", "robustness.png"))
    ) as files:
        return _fly_and_write(args, nominal, files, out)


def _fly_and_write(args, nominal, files, out) -> int:
    """Fly the batch and write the CSV, JSON and PNG into the reserved ``files``."""
    import csv
    import io

    from ...io import write_text_atomic
    from ...provenance import provenance
    from ...studies.batch import run_batch

    factors, designs = draw_samples(nominal, args.samples, args.seed)
    run = run_batch(
        designs,
        nominal,
        scenario=args.scenario,
        duration=args.duration,
        nthread=args.threads,
        backend=args.backend,
    )
    rows = []
    for s, (res, (fm, fj), d) in enumerate(zip(run.results, factors, designs, strict=False)):
        rows.append(
            {
                "sample": s,
                "mass_factor": float(fm),
                "inertia_factor": float(fj),
                "mass": d.mass,
                **summarize_run(res, run.params),
            }
        )
    err = np.array([r["max_tracking_error"] for r in rows])
    tmin = np.array([r["min_tension"] for r in rows])
    nslack = np.array([r["slack_events"] for r in rows])
    pct = lambda v: {p: float(np.percentile(v, p)) for p in (0, 5, 50, 95, 100)}  # noqa: E731
    summary = {
        "scenario": args.scenario,
        "samples": args.samples,
        "seed": args.seed,
        "duration": args.duration,
        "backend": run.backend,
        "precision": run.precision,
        "device": run.device,
        "draw": (
            "mass x f_m, inertia x f_J, f_m, f_J ~ U[0.5, "
            "1.5] independent (numpy default_rng(seed))"
        ),
        "controller": {
            "designed_for": nominal.as_dict(),
            "active": list(run.active),
            "r": run.params.r,
        },
        "max_tracking_error": pct(err),
        "min_tension": pct(tmin),
        "samples_with_slack": int((nslack > 0).sum()),
        "slack_events_total": int(nslack.sum()),
        "guarantee_holds_all": bool(all(r["guarantee_holds"] for r in rows)),
        "within_r_all": bool(np.all(err <= run.params.r)),
        "rows": rows,
        "provenance": provenance(nominal, args.invocation),
    }
    buf = io.StringIO()
    w = csv.DictWriter(buf, fieldnames=COLUMNS, lineterminator="\n")
    w.writeheader()
    for r in rows:
        w.writerow({k: ("" if r[k] is None else r[k]) for k in COLUMNS})
    csv_file, json_file, png_file = files
    write_text_atomic(csv_file, buf.getvalue())
    write_text_atomic(json_file, json.dumps(summary, indent=1) + "\n")
    _plot(rows, png_file, args.scenario, args.invocation)
    print(
        f"{args.samples} cabins, {args.scenario}, {args.duration:g} s: max |q~| median "
        f"{summary['max_tracking_error'][50]:.3g} (max {err.max():.3g}, r = {run.params.r:g}), "
        f"min tension min {tmin.min():.4g} N, {summary['samples_with_slack']} with slack; "
        f"{run.steps} steps in {run.wall_s:.2f} s on {run.backend} ({run.precision}, "
        f"{run.device}); wrote {out}"
    )
    return 0


def register(sub, add_design_arguments) -> None:
    from ..parsing import add_subcommand, option

    add_subcommand(
        sub,
        "robustness",
        func=_cmd,
        help="the nominal controller on N random cabins (+/-50%% mass, inertia), batched",
        description=(
            "Draws N cabins with mass and inertia within +/-50%% of the design's (seeded), flies "
            "them all at once in a MuJoCo batch with the controller designed for the nominal "
            "cabin, and reports the tracking error, minimum tension and slack events "
            "(robustness.json, robustness.csv, robustness.png)."
        ),
        examples=(
            "tensegrity-mj robustness --samples 64 -o robustness",
            "tensegrity-mj robustness --samples 16 --seed 3 "
            "--scenario elevator --duration 2 -o rob-elevator",
        ),
        options=(
            option("--samples", type=int, required=True, metavar="N", help="number of cabins"),
            option("--seed", type=int, default=0, metavar="S", help="random seed"),
            option("--duration", type=float, default=3.0, metavar="S", help="seconds to fly"),
            option(
                "--scenario",
                default="robust-nominal",
                metavar="|".join(SCENARIOS),
                help="desired motion (robust-nominal: the 5 deg elevator of Fig. 11)",
            ),
            option(
                "--threads", type=int, default=0, metavar="N", help="batch threads (0: all CPUs)"
            ),
            option(
                "--backend",
                default="mujoco",
                metavar="mujoco|mujoco-warp",
                help=(
                    "engine: MuJoCo C (float64) or MuJoCo Warp (float32, the controller on "
                    "a GPU if Warp finds one, else on Warp's CPU device; the engines extra)"
                ),
            ),
            option("-o", "--output", required=True, metavar="DIR", help="folder for the outputs"),
        ),
        design_arguments=add_design_arguments,
    )
