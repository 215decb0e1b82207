"""Run the validation cases and write ``report.md``, ``metrics.json`` and the figures."""

from __future__ import annotations

import json
import time
from pathlib import Path

from tensegrity_mj.model.design import Design
from tensegrity_mj.provenance import provenance

from . import cases
from .harness import mujoco_factory


def validation_designs(quick: bool) -> dict:
    """The paper's design plus two others (different α, δ, size, mass; one with α in (210°, 270°))."""
    designs = {"paper": Design.paper()}
    if not quick:
        designs["compact"] = Design.from_degrees(50.0, 45.0, bar_length=4.0, base_side=3.0, mass=80.0,
                                                 inertia=(100.0, 120.0, 150.0), pretension=1500.0)
        designs["alpha240"] = Design.from_degrees(240.0, 55.0, bar_length=5.0, base_side=3.5, mass=120.0,
                                                  inertia=(250.0, 300.0, 400.0), pretension=2500.0)
    return designs


def run_validation(out_dir, quick: bool = False, factory=mujoco_factory, progress=None) -> dict:
    """All seven cases; returns the metrics dict (also written to ``out_dir/metrics.json``).

    ``quick`` runs the paper's design only, with shorter runs and ladders (seconds, for CI).
    ``factory`` builds the plant under test (MuJoCo by default, see :mod:`.harness`).
    """
    from tensegrity_mj.io import check_writable, write_text_atomic

    out = Path(out_dir)
    check_writable(out / "metrics.json")
    designs = validation_designs(quick)
    timings = {}

    def stage(name, fn):
        start = time.perf_counter()
        value = fn()
        timings[name] = round(time.perf_counter() - start, 2)
        if progress:
            progress(name)
        return value

    metrics = {"quick": quick, "designs": {k: d.as_dict() for k, d in designs.items()}}
    metrics["equilibrium"] = stage("equilibrium", lambda: cases.equilibrium_case(designs, factory))
    if quick:
        fr = lambda: cases.free_response_case(designs, factory, out, duration=1.0, rk4_dts=(4e-3, 2e-3, 1e-3, 5e-4),
                                              first_order_dts=(2e-3, 1e-3, 5e-4))  # noqa: E731
    else:
        fr = lambda: cases.free_response_case(designs, factory, out)  # noqa: E731
    metrics["free_response"] = stage("free_response", fr)
    metrics["energy"] = cases.energy_case(metrics["free_response"])
    metrics["modes"] = stage("modes", lambda: cases.modes_case(designs, factory, out, duration=15.0 if quick else 30.0))
    metrics["slack"] = stage("slack", lambda: cases.slack_case(designs["paper"], factory, out,
                                                               dts=(2e-3, 1e-3, 5e-4) if quick else (2e-3, 1e-3, 5e-4, 2.5e-4)))
    metrics["closed_loop"] = stage("closed_loop", lambda: cases.closed_loop_case(duration=0.8 if quick else 1.5))
    metrics["paper_vs_rigid"] = stage("paper_vs_rigid", lambda: cases.paper_vs_rigid_case(out, duration=0.8 if quick else 1.5))
    verdicts = {k: metrics[k]["pass"] for k in ("equilibrium", "free_response", "energy", "modes", "slack", "closed_loop")}
    metrics["verdicts"] = verdicts
    metrics["all_pass"] = all(verdicts.values())
    metrics["provenance"] = provenance()
    write_text_atomic(out / "metrics.json", json.dumps(metrics, indent=2, default=float) + "\n")
    write_text_atomic(out / "report.md", render_report(metrics))
    # wall times vary from run to run: kept apart so metrics.json and report.md are reproducible
    write_text_atomic(out / "timings.json", json.dumps(timings, indent=2) + "\n")
    return dict(metrics, timings_s=timings)


def _v(ok: bool) -> str:
    return "**pass**" if ok else "**FAIL**"


def _g(x, digits=3):
    return "—" if x is None else f"{x:.{digits}g}"


def render_report(m: dict) -> str:
    eq, fr, en, mo, sl, cl, pr = (m[k] for k in ("equilibrium", "free_response", "energy", "modes", "slack",
                                                   "closed_loop", "paper_vs_rigid"))
    lines = ["# Validation: MuJoCo against the analytic Lagrangian model", "",
             "Every number below comes from this run (`tensegrity-mj validate`"
             + (" --quick" if m["quick"] else "") + "); `metrics.json` holds them all. The analytic model "
             "(`analytic/`) shares only the design and its rest lengths with the MuJoCo side.", "",
             "| case | verdict |", "|---|---|"]
    lines += [f"| {k.replace('_', ' ')} | {_v(v)} |" for k, v in m["verdicts"].items()]
    lines += ["", "## 1. Equilibrium under gravity", "",
              "MuJoCo's equilibrium (found by the generator with MuJoCo forces) vs the analytic rigid model's. "
              f"Threshold {eq['threshold']:g} (both are Newton solutions to ~1e-9 of the load). {_v(eq['pass'])}", "",
              "| design | ψ MuJoCo (deg) | ψ analytic (deg) | Z MuJoCo (m) | Z analytic (m) | ψ error (rad) | Z error (m) |",
              "|---|---|---|---|---|---|---|"]
    for name, r in eq["designs"].items():
        lines.append(f"| {name} | {r['psi_mujoco_deg']:.6f} | {r['psi_analytic_deg']:.6f} | {r['z_mujoco']:.8f} | "
                     f"{r['z_analytic']:.8f} | {r['psi_err_rad']:.2e} | {r['z_err_m']:.2e} |")
    lines += ["", f"## 2. Free response ({fr['duration']:g} s, no control)", "",
              "From q_g + (0.03, 0.02, −0.025 rad, 0.03, −0.02, 0.04 m) with rates exciting all six coordinates; "
              "MuJoCo at a ladder of timesteps against the analytic solution (DOP853, tolerance 1e-13). "
              "Expected orders: RK4 4 (±0.5), Euler (semi-implicit) and implicitfast 1 (±0.3); "
              f"finest RK4 error below 1e-8. {_v(fr['pass'])}", "",
              f"![convergence]({Path(fr['figure']).name})", "",
              "*Figure: maximum position/angle error over the run against the timestep, log-log; slopes are the "
              "observed orders.*", "",
              "| design | integrator | dt (s) | max pos err (m) | max ang err (rad) | order |", "|---|---|---|---|---|---|"]
    for name, e in fr["designs"].items():
        for integ in ("rk4", "euler", "implicitfast"):
            r = e[integ]
            for i, dt in enumerate(r["dt"]):
                lines.append(f"| {name} | {integ} | {dt:g} | {r['max_pos_err_m'][i]:.2e} | {r['max_ang_err_rad'][i]:.2e} | "
                             + (f"{r['order']:.2f}" if i == 0 else "") + " |")
    lines += ["", "## 3. Energy", "",
              f"Relative drift of total energy over the free response: MuJoCo RK4 at dt = {en['rel_drift_mujoco_dt']:g} s "
              f"{en['rel_drift_mujoco']:.2e}; analytic (DOP853) {en['rel_drift_analytic']:.2e}; MuJoCo Euler "
              f"{', '.join(f'{x:.2e}' for x in en['rel_drift_euler'])} over its ladder. {_v(en['pass'])}", "",
              "## 4. Small oscillations", "",
              "Eigenfrequencies of M⁻¹K at q_g (analytic) vs the spectral peak of MuJoCo's response to each mode "
              f"shape (threshold {mo['threshold_rel']:.1%} relative). {_v(mo['pass'])}", "",
              f"![modes]({Path(mo['figure']).name})", "",
              "*Figure: MuJoCo spectra of the six single-mode responses; dotted lines are the analytic frequencies.*", "",
              "| design | analytic (Hz) | MuJoCo (Hz) | max relative error |", "|---|---|---|---|"]
    for name, r in mo["designs"].items():
        lines.append(f"| {name} | {', '.join(f'{f:.4f}' for f in r['analytic_hz'])} | "
                     f"{', '.join(f'{f:.4f}' for f in r['mujoco_hz'])} | {r['max_rel_err']:.1e} |")
    lines += ["", "## 5. Slack", "",
              "A sideways kick of 2 m/s (along e1) from q_g. Analytic: first slack at "
              f"t = {_g(sl['analytic_first_slack_time'], 6)} s, "
              f"tendon {sl['analytic_first_slack_tendon']}; {sl['tendons_slack_during_run_analytic']} tendons slacken during "
              f"the run. MuJoCo must see the same tendon within one step. {_v(sl['pass'])}", "",
              "| dt (s) | MuJoCo first slack (s) | tendon | max pos err (m) | max ang err (rad) |", "|---|---|---|---|---|"]
    for r in sl["mujoco"]:
        lines.append(f"| {r['dt']:g} | {_g(r['first_slack_time'], 6)} | {r['first_slack_tendon']} | "
                     f"{r['max_pos_err_m']:.2e} | {r['max_ang_err_rad']:.2e} |")
    lines += ["", f"Through the dead band RK4's observed order drops to {sl['order_with_slack']:.2f} (the tendon force has "
              "a kink where a tendon goes slack or taut, so the error constant of a 4th-order method no longer applies "
              "to the steps that straddle it).", "", f"![slack]({Path(sl['figure']).name})", "",
              "## 6. Closed loop", "",
              f"The elevator onset ({cl['duration']:g} s, command at 0.5 s), same controller, same 1 ms control period "
              f"(zero-order hold on rest lengths) on both plants. Max position difference {cl['max_pos_err_m']:.2e} m, "
              f"angle {cl['max_ang_err_rad']:.2e} rad, rest length {cl['max_rest_length_diff_m']:.2e} m, tension "
              f"{cl['max_tension_diff_n']:.2e} N (threshold {cl['threshold']:g}). Tracking error: MuJoCo "
              f"{cl['mujoco_max_tracking_error']:.3e}, analytic {cl['analytic_max_tracking_error']:.3e}. {_v(cl['pass'])}", "",
              "## 7. Paper vs rigid", "",
              "The same onset on the analytic `paper` (Appendix A: cabin-bar offsets fixed in the inertial frame) and "
              "`rigid` variants.", "",
              "| | rigid | paper | difference |", "|---|---|---|---|",
              f"| ψ_g (deg) | {pr['psi_g_deg']['rigid']:.4f} | {pr['psi_g_deg']['paper']:.4f} | {pr['psi_g_diff_deg']:.4f} |",
              f"| Z_g (m) | {pr['z_g']['rigid']:.5f} | {pr['z_g']['paper']:.5f} | {pr['z_g_diff_m']:.5f} |",
              f"| best active set | {pr['active_set']['rigid']} | {pr['active_set']['paper']} | |",
              f"| its σ_min | {pr['active_sigma_min']['rigid']:.4f} | {pr['active_sigma_min']['paper']:.4f} | |",
              f"| σ_min of the saddles | {pr['saddles_sigma_min']['rigid']:.4f} | {pr['saddles_sigma_min']['paper']:.4f} | |",
              f"| max tracking error | {pr['max_tracking_error']['rigid']:.3e} | {pr['max_tracking_error']['paper']:.3e} | |",
              f"| max active rest-length difference (m) | | | {pr['max_rest_length_diff_m']:.4f} |",
              f"| max tension difference (N) | | | {pr['max_tension_diff_n']:.2f} |", "",
              f"![paper vs rigid]({Path(pr['figure']).name})", "",
              "*Figure: active rest lengths and tensions; solid rigid, dashed paper variant.*", "",
              f"Produced by tensegrity-mj {m['provenance']['tensegrity_mj_version']} with MuJoCo "
              f"{m['provenance']['mujoco_version']}; wall times per case are in `timings.json`.", ""]
    return "\n".join(lines)
