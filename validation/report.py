"""``report.md`` of a validation run: the engine × case matrix, then each case in detail."""

from __future__ import annotations

import math
from pathlib import Path

from .cases import CASES


def _v(ok) -> str:
    return "—" if ok is None else ("**pass**" if ok else "**FAIL**")


def _g(x, digits=3) -> str:
    if x is None or (isinstance(x, float) and not math.isfinite(x)):
        return "—"
    return f"{x:.{digits}g}"


def _o(x) -> str:
    return "—" if x is None else f"{x:.2f}"


def _e(x) -> str:
    return "—" if x is None else f"{x:.2e}"


def render_report(m: dict, plots: dict) -> str:
    lines = [
        "# Validation: every engine against the analytic Lagrangian model",
        "",
        "Every number below comes from this run (`tensegrity-mj validate"
        + (" --quick" if m["quick"] else "")
        + (
            f" --engines {','.join(m['engines'])}`); `metrics.json` holds them all, each beside "
            "its threshold. The analytic model (`analytic/`) shares only the design and its rest "
            "lengths with the engines. Every threshold is derived in `validation/thresholds.py` "
            "from the engine's integrator (its one-step matrix on the linearised structure, "
            "`validation/error_model.py`), its step and its floating-point type, times a margin "
            "of 2; an engine that misses one is reported as missing it."
        ),
        "",
    ]
    lines += _matrix(m) + _work_precision(plots) + _methods(m)
    lines += (
        _equilibrium(m)
        + _free_response(m, plots)
        + _energy(m)
        + _modes(m, plots)
        + _slack(m, plots)
    )
    lines += _closed_loop(m) + _paper_vs_rigid(m)
    prov = m["provenance"]
    versions = ", ".join(f"{k} {v}" for k, v in prov.get("engine_versions", {}).items())
    lines += [
        f"Produced by tensegrity-mj {prov['tensegrity_mj_version']} "
        f"with MuJoCo {prov['mujoco_version']}"
        + (f" ({versions})" if versions else "")
        + "; wall times per case and the cost of every run are in "
        "`timings.json`, the work–precision data in `work_precision.csv`.",
        "",
    ]
    return "\n".join(lines)


def _matrix(m) -> list[str]:
    head = "| engine | precision | " + " | ".join(c.replace("_", " ") for c in CASES) + " |"
    prov = m["provenance"]
    measured_with = ", ".join(
        f"{k} {v}"
        for k, v in {"mujoco": prov["mujoco_version"], **prov.get("engine_versions", {})}.items()
    )
    lines = [
        "## The matrix",
        "",
        f"Measured with {measured_with}.",
        "",
        "Each cell: measured / threshold, verdict. Equilibrium: max |q − q_analytic| (m or rad); "
        "free response: max error at the finest step of the engine's default integrator, and its "
        "observed order; energy: relative drift; modes: relative frequency error of the worst "
        "mode; slack: lateness of the first slack event (s); closed loop: max |q − q_analytic| on "
        "the elevator onset.",
        "",
        head,
        "|" + "---|" * (len(CASES) + 2),
    ]
    for name, row in m["matrix"].items():
        e = m["engines"][name]
        precision = next(
            (
                r["precision"]
                for r in e["free_response"]["designs"]["paper"].values()
                if isinstance(r, dict) and "precision" in r
            ),
            "?",
        )
        cells = []
        for case in CASES:
            c = row[case]
            text = f"{_e(c['measured'])} / {_e(c['threshold'])} {_v(c['pass'])}"
            if case == "free_response" and c.get("method_order"):
                text += (
                    f"; order {_o(c['order'])} (expected "
                    f"{_o(c['expected_order'])}, nominal {c['method_order']})"
                )
            cells.append(text)
        lines.append(f"| {name} | {precision} | " + " | ".join(cells) + " |")
    lines += [
        "",
        "Verdicts per engine: "
        + ", ".join(f"{k} {_v(v)}" for k, v in m["engine_verdicts"].items())
        + ".",
        "",
    ]
    return lines


def _work_precision(plots) -> list[str]:
    return [
        "## Work–precision",
        "",
        f"![work-precision]({Path(plots['work_precision']).name})",
        "",
        "*Figure: max position error of the free response against wall time per simulated second, "
        "every engine and integrator over its dt ladder (paper design; coarsest step leftmost). "
        "The wall times of this run are in `timings.json` and `work_precision.csv` (they vary "
        "from run to run).*",
        "",
    ]


def _methods(m) -> list[str]:
    lines = [
        "## Engines and integrators",
        "",
        "| engine | integrators run (kind, order or tolerance) |",
        "|---|---|",
    ]
    lines += [f"| {name} | {'; '.join(e['methods'])} |" for name, e in m["engines"].items()]
    return lines + [""]


def _equilibrium(m) -> list[str]:
    lines = [
        "## 1. Equilibrium under gravity",
        "",
        "Each engine's own equilibrium (`reset_equilibrium`) against the analytic one. Threshold: "
        "2 (r_engine + r_analytic)/λ_min(K), the distance two zeros of the same force balance can "
        "sit apart given their residuals r (the engine's from its own accelerations at rest, ‖M "
        "q̈‖).",
        "",
        "| engine | design | ψ engine (deg) | ψ analytic (deg) | Z engine (m) | Z "
        "analytic (m) | max error | threshold | residual (N) | residual threshold | |",
        "|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for name, e in m["engines"].items():
        for design, r in e["equilibrium"]["designs"].items():
            ok = r["max_err"] <= r["threshold"] and r["residual_plant"] <= r["residual_threshold"]
            lines.append(
                f"| {name} | {design} | {r['psi_plant_deg']:.8f} | {r['psi_analytic_deg']:.8f} | "
                f"{r['z_plant']:.10f} | {r['z_analytic']:.10f} | {_e(r['max_err'])} | "
                f"{_e(r['threshold'])} | {_e(r['residual_plant'])} | "
                f"{_e(r['residual_threshold'])} | {_v(ok)} |"
            )
    return lines + [""]


def _free_response(m, plots) -> list[str]:
    first = next(iter(m["engines"].values()))["free_response"]
    lines = [
        "## 2. Free response (no control)",
        "",
        "From q_g + (0.03, 0.02, −0.025 rad, 0.03, −0.02, 0.04 m) with rates exciting all six "
        "coordinates, against the analytic solution (DOP853, tolerance 1e-13). *Predicted*: the "
        "linearised structure integrated by the method's own one-step matrix; threshold 2 × "
        "(predicted + u·S·√N + 1e-13·S + offset) for a fixed-step method (u the unit roundoff of "
        "the engine's float type, S = max|q_g|, N steps, offset the engine's equilibrium offset "
        "of case 1), 2 × (tolerance·S + …) for an error-controlled one. Observed order: "
        "least-squares slope over the steps whose prediction stands 3× above the rounding floor "
        "(—: not observable), expected: the same fit to the predictions (on a coarse ladder it "
        "departs from the nominal order), within ±0.3 (first order) or ±0.5. Duration "
        f"{first['duration']:g} s (the float32 engines, MuJoCo Warp and Newton: 1 s, sampled "
        "every 40 ms).",
        "",
        f"![convergence]({Path(plots['free_response']).name})",
        "",
        "| engine | design | integrator | dt (s) | max pos err (m) | max ang err "
        "(rad) | predicted | threshold | measured/predicted | order (expected) | |",
        "|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for name, e in m["engines"].items():
        for design, entry in e["free_response"]["designs"].items():
            for key, r in entry.items():
                if not (isinstance(r, dict) and "max_err" in r):
                    continue
                for i, dt in enumerate(r["dt"]):
                    ratio = r["max_err"][i] / r["predicted"][i] if r["predicted"][i] else None
                    order = (
                        (
                            f"{_o(r['order'])} ({_o(r['expected_order'])} ± "
                            f"{r['order_tolerance']:g}; nominal {r['method_order']})"
                            if r["method_order"]
                            else "—"
                        )
                        if i == 0
                        else ""
                    )
                    ok = r["threshold"][i] is not None and r["max_err"][i] <= r["threshold"][i]
                    lines.append(
                        f"| {name} | {design} | {key} | {dt:g} | {_e(r['max_pos_err_m'][i])} | "
                        f"{_e(r['max_ang_err_rad'][i])} | {_e(r['predicted'][i])} | "
                        f"{_e(r['threshold'][i])} | {_g(ratio)} | {order} | {_v(ok)} |"
                    )
    return lines + [""]


def _energy(m) -> list[str]:
    lines = [
        "## 3. Energy",
        "",
        "Relative drift of each engine's own total energy (`Plant.energy`: kinetic + tendon "
        "springs + M_t g Z) over the free responses. Threshold 2 × (predicted drift of the "
        "linearised oscillators + u·√N).",
        "",
        "| engine | integrator | dt (s) | relative drift | threshold | |",
        "|---|---|---|---|---|---|",
    ]
    for name, e in m["engines"].items():
        for key, r in e["energy"]["by_integrator"].items():
            for dt, drift, thr in zip(r["dt"], r["rel_drift"], r["threshold"], strict=False):
                lines.append(
                    f"| {name} | {key} | {dt:g} | {_e(drift)} | "
                    f"{_e(thr)} | {_v(thr is not None and drift <= thr)} |"
                )
    e = next(iter(m["engines"].values()))["energy"]
    lines += [
        "",
        f"The analytic reference (DOP853 at 1e-13) drifts by {_e(e['rel_drift_analytic'])} "
        f"(threshold {_e(e['threshold_analytic'])}).",
        "",
    ]
    return lines


def _modes(m, plots) -> list[str]:
    lines = [
        "## 4. Small oscillations",
        "",
        "One run per engine excites every mode (1e-4 along each analytic mode shape); its "
        "response projected on the analytic modal coordinates gives one spectrum per mode, whose "
        "peak (Hann window, log-parabola refinement) is the engine's frequency. Threshold per "
        "mode: 2 × (estimator bias in bins, measured on synthetic sinusoids of the same record, / "
        "(record · f) + the integrator's frequency error).",
        "",
        f"![modes]({Path(plots['modes']).name})",
        "",
        "| engine | design | analytic (Hz) | engine (Hz) | relative error | threshold | |",
        "|---|---|---|---|---|---|---|",
    ]
    for name, e in m["engines"].items():
        for design, r in e["modes"]["designs"].items():
            lines.append(
                f"| {name} | {design} | {', '.join(f'{f:.4f}' for f in r['analytic_hz'])} | "
                f"{', '.join(f'{f:.4f}' for f in r['plant_hz'])} | "
                f"{', '.join(f'{x:.1e}' for x in r['rel_err'])} | "
                f"{', '.join(f'{x:.1e}' for x in r['threshold_rel'])} | {_v(r['pass'])} |"
            )
    return lines + [""]


def _slack(m, plots) -> list[str]:
    sl = next(iter(m["engines"].values()))["slack"]
    lines = [
        "## 5. Slack",
        "",
        "A sideways kick of 2 m/s (along e1) from q_g. Analytic: first slack at t = "
        f"{_g(sl['analytic_first_slack_time'], 6)} s, tendon {sl['analytic_first_slack_tendon']}; "
        f"{sl['tendons_slack_during_run_analytic']} tendons slacken during the run. An engine "
        "must see the same tendon within the step that crosses the event, plus the time its "
        "position error moves the crossing (2 × error/|l̇|).",
        "",
        f"![slack]({Path(plots['slack']).name})",
        "",
        "| engine | dt (s) | first slack (s) | tendon | lateness (s) "
        "| threshold (s) | max pos err (m) | max ang err (rad) | |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for name, e in m["engines"].items():
        for r in e["slack"]["plant"]:
            lines.append(
                f"| {name} | {r['dt']:g} | {_g(r['first_slack_time'], 6)} | "
                f"{r['first_slack_tendon']} | {_e(r['time_err_s'])} | {_e(r['time_threshold_s'])} "
                f"| {_e(r['max_pos_err_m'])} | {_e(r['max_ang_err_rad'])} | {_v(r['pass'])} |"
            )
    orders = ", ".join(
        f"{name} {_o(e['slack']['order_with_slack'])}" for name, e in m["engines"].items()
    )
    lines += [
        "",
        "Observed order through the dead band (the tendon force has a kink where a tendon "
        f"goes slack or taut, so the steps that straddle it lose the method's order): {orders}.",
        "",
    ]
    return lines


def _closed_loop(m) -> list[str]:
    cl0 = next(iter(m["engines"].values()))["closed_loop"]
    lines = [
        "## 6. Closed loop",
        "",
        f"The elevator onset ({cl0['duration']:g} s, command at 0.5 s), the paper's controller "
        "designed on each plant, 1 ms zero-order hold, against the analytic plant (DOP853). "
        "Threshold: 2 × (offset + e/(1 − exp(−γ dt))): the two loops start from their own plants' "
        "equilibria and track the desired motion laid out from there (offset: their first-row "
        "difference), and the engine's one-period error e = δq + δq̇·dt + u·S (measured by "
        "stepping it once from the reference state with the reference's tendons) decays at the "
        "controller's rate γ.",
        "",
        "| engine | integrator | max pos diff (m) | max ang diff (rad) | threshold "
        "| rest length diff (m) | tension diff (N) | max tracking error | |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for name, e in m["engines"].items():
        cl = e["closed_loop"]
        lines.append(
            f"| {name} | {cl['integrator']} | {_e(cl['max_pos_err_m'])} | "
            f"{_e(cl['max_ang_err_rad'])} | {_e(cl['threshold'])} | "
            f"{_e(cl['max_rest_length_diff_m'])} | {_e(cl['max_tension_diff_n'])} | "
            f"{_e(cl['plant_max_tracking_error'])} | {_v(cl['pass'])} |"
        )
    lines += [
        "",
        f"Analytic plant's max tracking error: {_e(cl0['analytic_max_tracking_error'])}.",
        "",
    ]
    return lines


def _paper_vs_rigid(m) -> list[str]:
    pr = m["paper_vs_rigid"]
    return [
        "## 7. Paper vs rigid",
        "",
        "The same onset on the analytic `paper` (Appendix A: cabin-bar "
        "offsets fixed in the inertial frame) and `rigid` variants.",
        "",
        "| | rigid | paper | difference |",
        "|---|---|---|---|",
        f"| ψ_g (deg) | {pr['psi_g_deg']['rigid']:.4f} | "
        f"{pr['psi_g_deg']['paper']:.4f} | {pr['psi_g_diff_deg']:.4f} |",
        f"| Z_g (m) | {pr['z_g']['rigid']:.5f} | "
        f"{pr['z_g']['paper']:.5f} | {pr['z_g_diff_m']:.5f} |",
        f"| best active set | {pr['active_set']['rigid']} | {pr['active_set']['paper']} | |",
        f"| its σ_min | {pr['active_sigma_min']['rigid']:.4f} "
        f"| {pr['active_sigma_min']['paper']:.4f} | |",
        f"| σ_min of the saddles | {pr['saddles_sigma_min']['rigid']:.4f} "
        f"| {pr['saddles_sigma_min']['paper']:.4f} | |",
        f"| max tracking error | {pr['max_tracking_error']['rigid']:.3e} "
        f"| {pr['max_tracking_error']['paper']:.3e} | |",
        f"| max active rest-length difference (m) | | | {pr['max_rest_length_diff_m']:.4f} |",
        f"| max tension difference (N) | | | {pr['max_tension_diff_n']:.2f} |",
        "",
        f"![paper vs rigid]({Path(pr['figure']).name})",
        "",
        "*Figure: active rest lengths and tensions; solid rigid, dashed paper variant.*",
        "",
    ]
