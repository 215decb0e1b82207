"""The validation cases: any engine against the independent analytic model.

Each case takes an :class:`~.engines.EngineUnderTest` and a :class:`Context` (the designs and
the caches the engines share: linearisations, analytic references) and returns a JSON-ready
dict whose every measured figure sits beside its threshold (from :mod:`.thresholds`) and
verdict. Plants are driven through the Plant protocol only, so every case runs on every
engine, the analytic plant included.
"""

from __future__ import annotations

import functools
import math
from typing import Any

import numpy as np

from analytic.dynamics import AnalyticModel
from analytic.statics import equilibrium

from . import thresholds as th
from .engines import EngineUnderTest, Method, resolve_kind
from .error_model import (
    Linearisation,
    estimator_bias,
    frequency_error,
    predict_free_response,
    spectral_peak,
)
from .harness import errors, free_response, observed_order, reference

#: the cases, in the order every engine runs them and the report lists them
CASES = ("equilibrium", "free_response", "energy", "modes", "slack", "closed_loop")
#: perturbation exciting all six coordinates (rad, m) and their rates, about q_g; small enough
#: that every tendon stays taut (checked), large enough to sit far above round-off
PERTURBATION = np.array([0.03, 0.02, -0.025, 0.03, -0.02, 0.04])
PERTURBATION_RATE = np.array([0.05, -0.04, 0.03, -0.05, 0.04, 0.06])
MODE_AMPLITUDE = 1e-4  #: rad or m per mode in the small-oscillation run
SLACK_KICK = np.array(
    [0.0, 0.0, 0.0, 2.0, 0.0, 0.0]
)  #: a 2 m/s sideways kick: diagonal 8 slackens first
CONTROL_DT = 1e-3  #: s, the closed loop's control period (the paper's)


class Context:
    """The designs of a run and what every engine is compared with (computed once, shared)."""

    def __init__(self, designs: dict, quick: bool):
        self.designs, self.quick = designs, quick

    @functools.cache  # noqa: B019 (one Context per run)
    def linearisation(self, name: str) -> Linearisation:
        return Linearisation.of(self.designs[name])

    @functools.cache  # noqa: B019
    def free_reference(self, name: str, duration: float, sample: float):
        q_g = self.linearisation(name).q_g
        t_eval = np.arange(int(round(duration / sample)) + 1) * sample
        return reference(
            self.designs[name], q_g + PERTURBATION, PERTURBATION_RATE, t_eval, stop_on_slack=True
        )

    @functools.cache  # noqa: B019
    def slack_references(self, sample: float):
        d = self.designs["paper"]
        q_g = self.linearisation("paper").q_g
        t_eval = np.arange(int(round(1.0 / sample)) + 1) * sample
        return (
            reference(d, q_g, SLACK_KICK, t_eval, stop_on_slack=True),
            reference(d, q_g, SLACK_KICK, t_eval, stop_on_slack=False),
        )

    def scale(self, name: str) -> float:
        """Size S of the state (largest |q_g| entry, ψ ≈ 5.2 rad): what rounding is relative to."""
        return float(np.abs(self.linearisation(name).q_g).max())


def _plant(engine: EngineUnderTest, design, dt, method: Method | None = None):
    method = method or engine.primary
    plant = engine.factory(design, dt, method.integrator)
    return plant, resolve_kind(method, plant)


# ------------------------------------------------------------------------------------------ 1
def equilibrium_case(engine: EngineUnderTest, ctx: Context) -> dict:
    """The engine's own equilibrium under gravity vs the analytic one, each within its residual."""
    rows = {}
    for name, d in ctx.designs.items():
        plant, _ = _plant(engine, d, None)
        plant.reset_equilibrium()
        qe, qdd = plant.read().q, plant.acceleration()
        lin = ctx.linearisation(name)
        ref_q = lin.q_g
        k_eig = np.linalg.eigvalsh(lin.stiffness)
        model = AnalyticModel(d, "rigid")
        res_engine = float(np.linalg.norm(model.mass_matrix(qe) @ qdd))
        force_scale = float(model.tensions(ref_q).sum() + d.mass * d.gravity)
        rows[name] = {
            "psi_plant_deg": math.degrees(qe[0]),
            "psi_analytic_deg": math.degrees(ref_q[0]),
            "z_plant": float(qe[5]),
            "z_analytic": float(ref_q[5]),
            "psi_err_rad": float(abs(qe[0] - ref_q[0])),
            "z_err_m": float(abs(qe[5] - ref_q[5])),
            "max_err": float(np.abs(qe - ref_q).max()),
            "threshold": th.equilibrium(res_engine, lin.residual, float(k_eig[0])),
            "residual_plant": res_engine,
            "residual_analytic": lin.residual,
            "residual_threshold": th.equilibrium_residual(
                plant.precision,
                force_scale,
                float(k_eig[-1]),
                ctx.scale(name),
                engine.stored_digits,
            ),
        }
    ok = all(
        r["max_err"] <= r["threshold"] and r["residual_plant"] <= r["residual_threshold"]
        for r in rows.values()
    )
    worst = max(rows.values(), key=lambda r: r["max_err"] / r["threshold"])
    return {
        "designs": rows,
        "psi_err_rad": max(r["psi_err_rad"] for r in rows.values()),
        "z_err_m": max(r["z_err_m"] for r in rows.values()),
        "max_err": worst["max_err"],
        "threshold": worst["threshold"],
        "pass": bool(ok),
    }


# ------------------------------------------------------------------------------------------ 2, 3
def free_response_case(
    engine: EngineUnderTest, ctx: Context, equilibria: dict | None = None
) -> dict:
    """Free response from a perturbation of q_g on every integrator over its ladder of steps.

    ``equilibria`` (case 1's result for this engine) gives each design's equilibrium offset,
    part of the error floor (:func:`.thresholds.free_response`).
    """
    duration = engine.duration[1 if ctx.quick else 0]
    result: dict[str, Any] = {"duration": duration, "sample": engine.sample, "designs": {}}
    for name, d in ctx.designs.items():
        ref = ctx.free_reference(name, duration, engine.sample)
        model = AnalyticModel(d, "rigid")
        q0 = ctx.linearisation(name).q_g + PERTURBATION
        entry = {
            "slack_margin_at_start_m": float(
                (model.tendon_lengths(q0) - d.prestress.rest_lengths).min()
            ),
            "reference_status": ref.status,
        }
        e_ref = model.energy(ref.q, ref.qd)
        drift = float(np.abs(e_ref - e_ref[0]).max() / abs(e_ref[0]))
        entry["reference_energy"] = {
            "rel_drift": drift,
            "threshold": th.energy_adaptive(th.REF_TOL, "float64", ref.nfev),
        }
        offset = (equilibria or {}).get("designs", {}).get(name, {}).get("max_err", 0.0)
        entry["equilibrium_offset"] = offset
        for method in engine.methods:
            entry[method.integrator or "default"] = _ladder(
                engine, method, ctx, name, ref, duration, offset
            )
        result["designs"][name] = entry
    first = next(iter(result["designs"].values()))
    for method in engine.methods:
        result[method.integrator or "default"] = first[method.integrator or "default"]
    runs = [
        e[m.integrator or "default"] for e in result["designs"].values() for m in engine.methods
    ]
    primary = [e[engine.primary.integrator or "default"] for e in result["designs"].values()]
    worst = max(primary, key=lambda r: r["max_err"][-1] / (r["threshold"][-1] or float("inf")))
    result["finest_error"], result["finest_threshold"] = (
        worst["max_err"][-1],
        worst["threshold"][-1],
    )
    result["pass"] = bool(all(r["pass"] for r in runs))
    return result


def _ladder(engine, method, ctx, name, ref, duration, offset) -> dict:
    """One integrator over its ladder: errors, predictions, thresholds, observed order, energy,
    cost."""
    d, lin, scale = ctx.designs[name], ctx.linearisation(name), ctx.scale(name)
    rows: dict[str, list] = {
        k: []
        for k in (
            "dt",
            "max_pos_err_m",
            "max_ang_err_rad",
            "max_err",
            "predicted",
            "threshold",
            "energy_rel_drift",
            "energy_predicted",
            "energy_threshold",
            "wall_s_per_sim_s",
        )
    }
    usable = []
    for dt in method.ladder(ctx.quick):
        plant, method = _plant(engine, d, dt, method)
        resp = free_response(
            plant, lin.q_g + PERTURBATION, PERTURBATION_RATE, duration, engine.sample, energy=True
        )
        assert resp.energy is not None  # sampled: energy=True
        p, a = errors(resp, ref)
        steps = int(round(duration / dt))
        e0 = abs(resp.energy[0])
        pred = thr = e_pred = e_thr = None
        if method.kind is not None:
            pred = predict_free_response(
                lin, method.kind, dt, PERTURBATION, PERTURBATION_RATE, duration, engine.sample
            )
            thr = th.free_response(pred.max_err, plant.precision, scale, steps, offset)
            e_pred, e_thr = (
                pred.energy_abs / e0,
                th.energy(pred.energy_abs / e0, plant.precision, steps),
            )
            usable.append(pred.max_err >= 3 * th.rounding_floor(plant.precision, scale, steps))
        elif method.tolerance is not None:
            thr = th.adaptive(method.tolerance, plant.precision, scale, steps, offset)
            e_thr = th.energy_adaptive(method.tolerance, plant.precision, steps)
        for key, value in (
            ("dt", dt),
            ("max_pos_err_m", p),
            ("max_ang_err_rad", a),
            ("max_err", max(p, a)),
            ("predicted", pred.max_err if pred else None),
            ("threshold", thr),
            ("energy_rel_drift", float(np.abs(resp.energy - resp.energy[0]).max() / e0)),
            ("energy_predicted", e_pred),
            ("energy_threshold", e_thr),
            ("wall_s_per_sim_s", resp.wall_s / duration),
        ):
            rows[key].append(value)
    order = observed_order(rows["dt"], rows["max_err"], usable) if method.order else None
    expected = observed_order(rows["dt"], rows["predicted"], usable) if order is not None else None
    tol = th.order_tolerance(method.order) if method.order else None
    order_ok = order is None or (
        expected is not None and tol is not None and abs(order - expected) <= tol
    )
    err_ok = all(
        t is None or e <= t for e, t in zip(rows["max_err"], rows["threshold"], strict=False)
    )
    energy_ok = all(
        t is None or e <= t
        for e, t in zip(rows["energy_rel_drift"], rows["energy_threshold"], strict=False)
    )
    known = method.kind is not None or method.tolerance is not None
    return dict(
        rows,
        integrator=method.integrator,
        kind=method.kind,
        tolerance=method.tolerance,
        method_order=method.order,
        order=order,
        expected_order=expected,
        order_tolerance=tol,
        precision=plant.precision,
        error_pass=bool(err_ok and known),
        order_pass=bool(order_ok),
        energy_pass=bool(energy_ok and known),
        **{"pass": bool(err_ok and order_ok and known)},
    )


def energy_case(engine: EngineUnderTest, free: dict) -> dict:
    """Energy drift of every free-response run (case 2), against its integrator's predicted
    drift."""
    first = next(iter(free["designs"].values()))
    primary = first[engine.primary.integrator or "default"]
    i = primary["dt"].index(CONTROL_DT) if CONTROL_DT in primary["dt"] else len(primary["dt"]) - 1
    runs = [e[m.integrator or "default"] for e in free["designs"].values() for m in engine.methods]
    ref = first["reference_energy"]
    return {
        "rel_drift_plant": primary["energy_rel_drift"][i],
        "rel_drift_plant_dt": primary["dt"][i],
        "threshold": primary["energy_threshold"][i],
        "rel_drift_analytic": ref["rel_drift"],
        "threshold_analytic": ref["threshold"],
        "by_integrator": {
            m.integrator or "default": {
                "dt": first[m.integrator or "default"]["dt"],
                "rel_drift": first[m.integrator or "default"]["energy_rel_drift"],
                "threshold": first[m.integrator or "default"]["energy_threshold"],
            }
            for m in engine.methods
        },
        "pass": bool(all(r["energy_pass"] for r in runs) and ref["rel_drift"] <= ref["threshold"]),
    }


# ------------------------------------------------------------------------------------------ 4
def modes_case(engine: EngineUnderTest, ctx: Context) -> dict:
    """Eigenfrequencies of the linearisation at q_g (analytic M⁻¹K) vs the engine's spectrum.

    One run excites every mode (1e-4 along each analytic mode shape); the engine's response
    is projected on the analytic modal coordinates η = Φᵀ M (q − mean q), and each η_j's
    spectral peak (:func:`~.error_model.spectral_peak`) is the engine's frequency of mode j.
    """
    record = engine.modes_record[1 if ctx.quick else 0]
    dt = engine.modes_dt
    sample = max(0.01, dt)
    result: dict[str, Any] = {"record_s": record, "dt": dt, "designs": {}}
    for name, d in ctx.designs.items():
        lin = ctx.linearisation(name)
        f_analytic = lin.omega / (2 * math.pi)
        dq0 = MODE_AMPLITUDE * (lin.shapes / np.abs(lin.shapes).max(axis=0)).sum(axis=1)
        plant, method = _plant(engine, d, dt)
        resp = free_response(plant, lin.q_g + dq0, np.zeros(6), record, sample)
        eta = (resp.q - resp.q.mean(axis=0)) @ (lin.mass @ lin.shapes)
        f_plant = np.array([spectral_peak(eta[:, j], sample) for j in range(6)])
        bins = estimator_bias(record, sample, 0.8 * f_analytic[0], 1.2 * f_analytic[-1])
        method_err = [
            frequency_error(method.kind, dt, w) if method.kind else (method.tolerance or 0.0)
            for w in lin.omega
        ]
        thr = [
            th.mode_frequency(bins, record, f, e)
            for f, e in zip(f_analytic, method_err, strict=False)
        ]
        rel = np.abs(f_plant - f_analytic) / f_analytic
        result["designs"][name] = {
            "analytic_hz": f_analytic.tolist(),
            "plant_hz": f_plant.tolist(),
            "rel_err": rel.tolist(),
            "threshold_rel": thr,
            "max_rel_err": float(rel.max()),
            "estimator_bins": bins,
            "pass": bool(np.all(rel <= np.array(thr))),
            "_plot": (eta, sample),
        }
    first = next(iter(result["designs"].values()))
    result.update(
        analytic_hz=first["analytic_hz"],
        plant_hz=first["plant_hz"],
        max_rel_err=max(r["max_rel_err"] for r in result["designs"].values()),
        threshold_rel=min(min(r["threshold_rel"]) for r in result["designs"].values()),
        **{"pass": all(r["pass"] for r in result["designs"].values())},
    )
    return result


# ------------------------------------------------------------------------------------------ 5
def slack_case(engine: EngineUnderTest, ctx: Context) -> dict:
    """A push large enough to slacken tendons: when and which, and how the dead band hurts
    convergence.

    The analytic reference locates the first slack event exactly (a DOP853 event); an engine
    sees it at the first step whose end finds the tendon at or below its rest length.
    """
    d = ctx.designs["paper"]
    q_g = ctx.linearisation("paper").q_g
    sample = max(SLACK_SAMPLE, max(engine.slack_dts[0]))
    first, full = ctx.slack_references(sample)
    n = first.slack_tendon - 1
    length_rate = (
        float(AnalyticModel(d, "rigid").jacobian(first.q[-1])[:, n] @ first.qd[-1])
        if first.event_time
        else 0.0
    )
    rows = []
    for dt in engine.slack_dts[1 if ctx.quick else 0]:
        plant, _ = _plant(engine, d, dt)
        resp = free_response(plant, q_g, SLACK_KICK, 1.0, sample, detect_slack=True)
        p, a = errors(resp, full)
        t_slack, tendon = resp.slack_first if resp.slack_first else (None, None)
        thr = th.slack_time(dt, max(p, a), length_rate)
        late = (
            None if t_slack is None or first.event_time is None else abs(t_slack - first.event_time)
        )
        rows.append(
            {
                "dt": dt,
                "first_slack_time": t_slack,
                "first_slack_tendon": tendon,
                "time_err_s": late,
                "time_threshold_s": thr,
                "max_pos_err_m": p,
                "max_ang_err_rad": a,
                "pass": bool(late is not None and late <= thr and tendon == first.slack_tendon),
            }
        )
    errs = [max(r["max_pos_err_m"], r["max_ang_err_rad"]) for r in rows]
    slack_any = AnalyticModel(d, "rigid").tendon_lengths(full.q) <= d.prestress.rest_lengths
    return {
        "analytic_first_slack_time": first.event_time,
        "analytic_first_slack_tendon": first.slack_tendon,
        "length_rate_at_event_m_s": length_rate,
        "tendons_slack_during_run_analytic": int(np.sum(np.any(slack_any, axis=0))),
        "plant": rows,
        "order_with_slack": observed_order([r["dt"] for r in rows], errs),
        "max_time_err_s": max((r["time_err_s"] or math.inf) for r in rows),
        "threshold_s": min(r["time_threshold_s"] for r in rows),
        "pass": all(r["pass"] for r in rows),
    }


SLACK_SAMPLE = 0.02  #: s


# ------------------------------------------------------------------------------------------ 6
def fly_elevator(plant, design, duration: float):
    """The elevator onset flown by the paper's controller on ``plant`` (designed on it, from its
    own equilibrium, 1 ms zero-order hold), as
    :func:`tensegrity_mj.studies.experiments.run_experiment` does."""
    from tensegrity_mj.compiled.closed_loop import Domain, run_closed_loop
    from tensegrity_mj.control import ACTIVE_SADDLES, ControllerParams
    from tensegrity_mj.flight import aircraft
    from tensegrity_mj.flight.motion import DesiredMotion
    from tensegrity_mj.studies.experiments import design_tracker

    params = ControllerParams.paper()
    tracker = design_tracker(plant, design, ACTIVE_SADDLES, params)
    plant.reset_equilibrium()
    q_g = plant.read().q
    trajectory = aircraft.run_scenario("elevator", t_end=duration + plant.dt)
    desired = DesiredMotion(trajectory, q_g, surge="cabin").sample(plant.dt, t_end=duration)
    result = run_closed_loop(
        plant,
        tracker,
        desired,
        Domain.paper(q_g, design.base_side),
        passive_rest_lengths=design.prestress.rest_lengths,
        stiffness=np.full(12, design.stiffness),
        bar_diameter=2 * design.bar_radius,
        t_end=duration,
        on_fault="record",
    )
    return result, params


@functools.cache
def _closed_loop_reference(duration: float):
    from tensegrity_mj.model.design import Design
    from tensegrity_mj.plants import make_plant

    d = Design.paper()
    return fly_elevator(make_plant("analytic", d, dt=CONTROL_DT, integrator="dop853"), d, duration)[
        0
    ]


def closed_loop_case(engine: EngineUnderTest, ctx: Context) -> dict:
    """The elevator onset with the same controller and control period on the engine and the analytic
    plant."""
    duration = 0.8 if ctx.quick else 1.5
    d = ctx.designs["paper"]
    plant, method = _plant(engine, d, CONTROL_DT)
    run, params = fly_elevator(plant, d, duration)
    ref = _closed_loop_reference(duration)
    n = min(len(run.t), len(ref.t))
    dq = np.abs(run.q[:n] - ref.q[:n])
    dq_step, dqd_step = one_step_errors(plant, ref, d, engine.one_step_stride)
    offset = float(dq[0].max())
    thr = th.closed_loop(
        offset, dq_step, dqd_step, plant.precision, ctx.scale("paper"), params.gamma, CONTROL_DT
    )
    track = lambda r: float(np.linalg.norm(r.q - r.q_des, axis=1).max())  # noqa: E731
    out = {
        "duration": duration,
        "dt": CONTROL_DT,
        "integrator": method.integrator,
        "max_pos_err_m": float(dq[:, 3:].max()),
        "max_ang_err_rad": float(dq[:, :3].max()),
        "max_rest_length_diff_m": float(np.abs(run.rest_lengths[:n] - ref.rest_lengths[:n]).max()),
        "max_tension_diff_n": float(np.abs(run.tensions[:n] - ref.tensions[:n]).max()),
        "plant_max_tracking_error": track(run),
        "analytic_max_tracking_error": track(ref),
        "initial_offset": offset,
        "one_step_q_err": dq_step,
        "one_step_qd_err": dqd_step,
        "gamma": params.gamma,
        "threshold": thr,
        "stop_reason": run.stop_reason,
        "faults": len(run.faults),
    }
    out["pass"] = bool(
        out["max_pos_err_m"] <= thr and out["max_ang_err_rad"] <= thr and n == len(ref.t)
    )
    return out


def one_step_errors(plant, ref, design, stride: int = 1) -> tuple[float, float]:
    """The engine's largest one-period error along the reference closed loop: from the reference
    state at t_k with the reference's tendons of period k, one step, against the reference at t_k+1.
    Returns (max |δq|, max |δq̇|) over every ``stride``-th period."""
    k = design.stiffness
    worst_q = worst_qd = 0.0
    for i in range(0, len(ref.t) - 1, stride):
        plant.reset(ref.q[i], ref.qd[i])
        plant.set_tendons(ref.rest_lengths[i], k / ref.rest_lengths[i])
        plant.step()
        r = plant.read()
        worst_q = max(worst_q, float(np.abs(r.q - ref.q[i + 1]).max()))
        worst_qd = max(worst_qd, float(np.abs(r.qd - ref.qd[i + 1]).max()))
    return worst_q, worst_qd


# ------------------------------------------------------------------------------------------ 7
def paper_vs_rigid_case(out, *, duration: float = 1.5) -> dict:
    """The elevator onset on the analytic `paper` and `rigid` variants: what Appendix A changes."""
    from analytic.statics import active_tendon_selection
    from tensegrity_mj.model.design import Design
    from tensegrity_mj.studies.experiments import run_experiment

    from . import figures

    d = Design.paper()
    runs = {
        v: run_experiment("elevator", backend="analytic", variant=v, duration=duration)
        for v in ("rigid", "paper")
    }
    eq = {v: equilibrium(d, variant=v) for v in runs}
    act = {v: active_tendon_selection(AnalyticModel(d, v).jacobian(eq[v].q)) for v in runs}
    r, p = runs["rigid"].result, runs["paper"].result
    n = min(len(r.t), len(p.t))
    return {
        "psi_g_deg": {v: eq[v].psi_deg for v in runs},
        "z_g": {v: eq[v].z for v in runs},
        "psi_g_diff_deg": eq["paper"].psi_deg - eq["rigid"].psi_deg,
        "z_g_diff_m": eq["paper"].z - eq["rigid"].z,
        "max_rest_length_diff_m": float(np.abs(r.rest_lengths[:n] - p.rest_lengths[:n]).max()),
        "max_tension_diff_n": float(np.abs(r.tensions[:n] - p.tensions[:n]).max()),
        "max_tracking_error": {v: runs[v].summary()["max_tracking_error"] for v in runs},
        "active_set": {v: act[v].best for v in runs},
        "active_sigma_min": {v: float(act[v].sigma_min[0]) for v in runs},
        "saddles_sigma_min": {
            v: _sigma_of(AnalyticModel(d, v).jacobian(eq[v].q), (1, 2, 3, 4, 5, 6)) for v in runs
        },
        "figure": figures.paper_vs_rigid(r, p, out),
    }


def _sigma_of(a, active):
    return float(np.linalg.svd(a[:, np.array(active) - 1], compute_uv=False).min())
