"""Run the validation matrix (every case on every engine) and write its outputs.

``DIR/metrics.json`` (every figure with its threshold and verdict, ``engines.<name>.<case>``,
the matrix), ``DIR/report.md`` and its figures, ``DIR/work_precision.csv`` (the data of the
work–precision figure) and ``DIR/timings.json`` (wall times: they vary from run to run, so
they are kept out of metrics.json and report.md, which are reproducible).
"""

from __future__ import annotations

import json
import time
from pathlib import Path
from typing import Any

from tensegrity_mj.model.design import Design

from . import cases, figures
from .cases import CASES
from .engines import KNOWN, EngineUnderTest, Method, engine


def validation_designs(quick: bool) -> dict:
    """The paper's design plus two others (different α, δ, size, mass; one with α in (210°,
    270°))."""
    designs = {"paper": Design.paper()}
    if not quick:
        designs["compact"] = Design.from_degrees(
            50.0,
            45.0,
            bar_length=4.0,
            base_side=3.0,
            mass=80.0,
            inertia=(100.0, 120.0, 150.0),
            pretension=1500.0,
        )
        designs["alpha240"] = Design.from_degrees(
            240.0,
            55.0,
            bar_length=5.0,
            base_side=3.5,
            mass=120.0,
            inertia=(250.0, 300.0, 400.0),
            pretension=2500.0,
        )
    return designs


def run_engine(eng: EngineUnderTest, ctx: cases.Context, timings: dict, progress=None) -> dict:
    """Every case on one engine; returns ``{case: result, 'verdicts': ..., 'all_pass': ...}``."""
    out = {}

    def stage(name, fn):
        start = time.perf_counter()
        out[name] = fn()
        timings[f"{eng.name}.{name}"] = round(time.perf_counter() - start, 2)
        if progress:
            progress(f"{eng.name}: {name}")

    stage("equilibrium", lambda: cases.equilibrium_case(eng, ctx))
    stage("free_response", lambda: cases.free_response_case(eng, ctx, out["equilibrium"]))
    out["energy"] = cases.energy_case(eng, out["free_response"])
    stage("modes", lambda: cases.modes_case(eng, ctx))
    stage("slack", lambda: cases.slack_case(eng, ctx))
    stage("closed_loop", lambda: cases.closed_loop_case(eng, ctx))
    out["verdicts"] = {c: bool(out[c]["pass"]) for c in CASES}
    out["all_pass"] = all(out["verdicts"].values())
    out["methods"] = [m.label for m in eng.methods]
    return out


def run_validation(out_dir, quick: bool = False, engines=None, factory=None, progress=None) -> dict:
    """The matrix on ``engines`` (names or :class:`EngineUnderTest`; default MuJoCo); returns the
    metrics.

    ``quick`` runs the paper's design only, with shorter runs and ladders (for CI). ``factory``,
    a plant factory ``(design, dt, integrator) -> Plant``, adds a user engine (see
    :func:`.engines.from_factory` for ``module:function``).
    """
    from tensegrity_mj.io import check_writable, write_text_atomic
    from tensegrity_mj.provenance import provenance

    out = Path(out_dir)
    check_writable(out / "metrics.json")
    engs = [engine(e) if isinstance(e, str) else e for e in (engines or ["mujoco"])]
    if factory is not None:
        engs.append(
            EngineUnderTest(
                "custom", factory, (Method(None, None, (4e-3, 2e-3, 1e-3), (2e-3, 1e-3)),)
            )
        )
    designs = validation_designs(quick)
    ctx = cases.Context(designs, quick)
    timings: dict = {}
    metrics: dict[str, Any] = {
        "quick": quick,
        "designs": {k: d.as_dict() for k, d in designs.items()},
        "engines": {},
    }
    for eng in engs:
        metrics["engines"][eng.name] = run_engine(eng, ctx, timings, progress)
    start = time.perf_counter()
    metrics["paper_vs_rigid"] = cases.paper_vs_rigid_case(out, duration=0.8 if quick else 1.5)
    timings["paper_vs_rigid"] = round(time.perf_counter() - start, 2)
    primary = engs[0].name
    plots = _figures(engs[0], metrics["engines"][primary], metrics, out)
    metrics.update({c: metrics["engines"][primary][c] for c in CASES})
    metrics["primary_engine"] = primary
    metrics["closed_loop"] = dict(
        metrics["closed_loop"],
        mujoco_max_tracking_error=(
            metrics["closed_loop"]["plant_max_tracking_error"] if primary == "mujoco" else None
        ),
    )  # name reproduce reads
    metrics["verdicts"] = dict(metrics["engines"][primary]["verdicts"])
    metrics["engine_verdicts"] = {name: e["all_pass"] for name, e in metrics["engines"].items()}
    metrics["all_pass"] = all(metrics["engine_verdicts"].values())
    metrics["matrix"] = matrix(metrics)
    metrics["provenance"] = dict(
        provenance(), engine_versions=engine_versions([e.name for e in engs])
    )
    timings["cost_s_per_sim_s"] = _costs(metrics)
    _strip_wall_times(metrics)
    from .report import render_report

    write_text_atomic(out / "metrics.json", json.dumps(metrics, indent=2, default=float) + "\n")
    write_text_atomic(out / "report.md", render_report(metrics, plots))
    write_text_atomic(
        out / "work_precision.csv", _work_precision_csv(timings["cost_s_per_sim_s"], metrics)
    )
    write_text_atomic(out / "timings.json", json.dumps(timings, indent=2) + "\n")
    return dict(metrics, timings_s=timings)


def _figures(eng, results, metrics, out) -> dict:
    """The primary engine's figures and the work–precision figure (before wall times leave the
    metrics)."""
    plots = {
        "free_response": figures.convergence(eng.name, results["free_response"], out),
        "slack": figures.slack_convergence(eng.name, results["slack"], out),
    }
    modes = results["modes"]
    plots["modes"] = figures.modes_spectra(
        eng.name, modes, {k: v.pop("_plot") for k, v in modes["designs"].items()}, out
    )
    for other in metrics["engines"].values():
        for r in other["modes"]["designs"].values():
            r.pop("_plot", None)
    points = {}
    for name, e in metrics["engines"].items():
        paper = e["free_response"]["designs"]["paper"]
        for key, run in paper.items():
            if isinstance(run, dict) and "wall_s_per_sim_s" in run:
                points[f"{name}: {key}"] = (run["wall_s_per_sim_s"], run["max_pos_err_m"])
    plots["work_precision"] = figures.work_precision(points, out)
    return plots


def _runs(metrics):
    for name, e in metrics["engines"].items():
        for design, entry in e["free_response"]["designs"].items():
            for key, run in entry.items():
                if isinstance(run, dict) and "wall_s_per_sim_s" in run:
                    yield name, design, key, run


def _costs(metrics) -> dict:
    """Wall time per simulated second of every free-response run: {engine: {integrator: {dt: s/s}}}
    (paper design)."""
    out: dict = {}
    for name, design, key, run in _runs(metrics):
        if design == "paper":
            out.setdefault(name, {})[key] = {
                f"{dt:g}": round(c, 6)
                for dt, c in zip(run["dt"], run["wall_s_per_sim_s"], strict=False)
            }
    return out


def _strip_wall_times(metrics) -> None:
    for *_, run in _runs(metrics):
        run.pop("wall_s_per_sim_s", None)


def _work_precision_csv(costs: dict, metrics) -> str:
    lines = ["engine,integrator,dt_s,max_pos_err_m,max_ang_err_rad,wall_s_per_sim_s"]
    for name, e in metrics["engines"].items():
        for key, run in e["free_response"]["designs"]["paper"].items():
            if isinstance(run, dict) and "dt" in run:
                for i, dt in enumerate(run["dt"]):
                    lines.append(
                        f"{name},{key},{dt:g},{run['max_pos_err_m'][i]:.6e},{run['max_ang_err_rad'][i]:.6e},"
                        f"{costs[name][key][f'{dt:g}']:.6g}"
                    )
    return "\n".join(lines) + "\n"


def matrix(metrics) -> dict:
    """Engine × case: the headline figure of each case, its threshold and verdict."""
    rows = {}
    for name, e in metrics["engines"].items():
        fr = e["free_response"]
        primary = next(
            run for run in (fr[k] for k in fr if isinstance(fr[k], dict) and "max_err" in fr[k])
        )
        modes = [
            (err, thr)
            for r in e["modes"]["designs"].values()
            for err, thr in zip(r["rel_err"], r["threshold_rel"], strict=False)
        ]
        mode_err, mode_thr = max(modes, key=lambda x: x[0] / x[1])
        slack = max(
            e["slack"]["plant"],
            key=lambda r: (r["time_err_s"] or float("inf")) / r["time_threshold_s"],
        )
        cl = e["closed_loop"]
        rows[name] = {
            "equilibrium": _cell(
                e["equilibrium"]["max_err"],
                e["equilibrium"]["threshold"],
                e["verdicts"]["equilibrium"],
            ),
            "free_response": dict(
                _cell(fr["finest_error"], fr["finest_threshold"], e["verdicts"]["free_response"]),
                order=primary["order"],
                expected_order=primary["expected_order"],
                method_order=primary["method_order"],
                order_tolerance=primary["order_tolerance"],
                integrator=primary["integrator"],
                dt=primary["dt"][-1],
            ),
            "energy": dict(
                _cell(
                    e["energy"]["rel_drift_plant"],
                    e["energy"]["threshold"],
                    e["verdicts"]["energy"],
                ),
                dt=e["energy"]["rel_drift_plant_dt"],
            ),
            "modes": _cell(mode_err, mode_thr, e["verdicts"]["modes"]),
            "slack": dict(
                _cell(slack["time_err_s"], slack["time_threshold_s"], e["verdicts"]["slack"]),
                tendon=slack["first_slack_tendon"],
                dt=slack["dt"],
            ),
            "closed_loop": _cell(
                max(cl["max_pos_err_m"], cl["max_ang_err_rad"]),
                cl["threshold"],
                e["verdicts"]["closed_loop"],
            ),
        }
    return rows


def _cell(measured, threshold, ok) -> dict:
    return {"measured": measured, "threshold": threshold, "pass": bool(ok)}


#: the distributions behind each engine name (what its versions are read from)
ENGINE_PACKAGES = {
    "mujoco": ("mujoco",),
    "mujoco-warp": ("mujoco-warp", "warp-lang"),
    "drake": ("drake",),
    "pybullet": ("pybullet",),
    "dart": ("dartpy",),
    "newton": ("newton", "warp-lang"),
}


def engine_versions(names) -> dict:
    """Versions of the engines' packages (None for one that is not installed)."""
    from tensegrity_mj.provenance import package_versions

    return package_versions([p for name in names for p in ENGINE_PACKAGES.get(name, ())])


__all__ = ["CASES", "KNOWN", "run_validation", "validation_designs", "matrix"]
