"""The validation cases: MuJoCo (or any plant) against the independent analytic model.

Each case takes a plant factory (see :mod:`.harness`) and returns a JSON-ready dict plus
figure paths. Thresholds are derived where they are used and recorded with the verdict.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from analytic.dynamics import AnalyticModel
from analytic.statics import active_tendon_selection, equilibrium

from .harness import REF_TOL, errors, free_response, observed_order, reference

EPS = np.finfo(float).eps
#: perturbation exciting all six coordinates (rad, m) and their rates, about q_g; small enough
#: that every tendon stays taut (checked), large enough to sit far above round-off
PERTURBATION = np.array([0.03, 0.02, -0.025, 0.03, -0.02, 0.04])
PERTURBATION_RATE = np.array([0.05, -0.04, 0.03, -0.05, 0.04, 0.06])
SAMPLE = 0.02  #: s, a multiple of every timestep in the ladders


def _plt():
    """``subplots`` on a plain matplotlib Figure: no pyplot, no backend chosen (no global state)."""
    import types

    from matplotlib.figure import Figure

    def subplots(*args, figsize=None, **kwargs):
        fig = Figure(figsize=figsize)
        return fig, fig.subplots(*args, **kwargs)

    return types.SimpleNamespace(subplots=subplots)


def _save(fig, path):
    from tensegrity_mj.io import save_figure

    return str(save_figure(fig, path, dpi=110))


def _mujoco_equilibrium_q(plant):
    if hasattr(plant, "reset_keyframe"):
        plant.reset_keyframe("equilibrium")
    else:
        plant.reset_equilibrium()
    return plant.read().q


# ------------------------------------------------------------------------------------------ 1
def equilibrium_case(designs: dict, factory, dt: float = 1e-3) -> dict:
    """MuJoCo's equilibrium under gravity (generator, Newton on MuJoCo forces) vs the analytic one.

    Both solve to force residuals ~1e-9 of the load; the generator's keyframe is printed to
    12 digits, so agreement is expected to ~1e-10 m / rad (threshold 1e-8).
    """
    rows = {}
    for name, d in designs.items():
        qm = _mujoco_equilibrium_q(factory(d, dt, "rk4"))
        qa = equilibrium(d, variant="rigid").q
        rows[name] = {"psi_mujoco_deg": math.degrees(qm[0]), "psi_analytic_deg": math.degrees(qa[0]),
                      "z_mujoco": float(qm[5]), "z_analytic": float(qa[5]),
                      "psi_err_rad": float(abs(qm[0] - qa[0])), "z_err_m": float(abs(qm[5] - qa[5])),
                      "max_err_all_coordinates": float(np.abs(qm - qa).max())}
    worst = max(max(r["psi_err_rad"], r["z_err_m"]) for r in rows.values())
    return {"designs": rows, "psi_err_rad": max(r["psi_err_rad"] for r in rows.values()),
            "z_err_m": max(r["z_err_m"] for r in rows.values()), "threshold": 1e-8, "pass": worst < 1e-8}


# ------------------------------------------------------------------------------------------ 2, 3
def free_response_case(designs: dict, factory, out: Path, *, duration: float = 2.0,
                       rk4_dts=(4e-3, 2e-3, 1e-3, 5e-4, 2.5e-4), first_order_dts=(4e-3, 2e-3, 1e-3, 5e-4)) -> dict:
    """Free response from a perturbation of q_g: error vs timestep, observed orders, energy drift.

    Expected: RK4 error ∝ dt⁴ (observed order within ±0.5 of 4); MuJoCo's Euler (semi-implicit)
    and implicitfast are first order (±0.3). At the finest RK4 step the error is bounded by
    C·dt⁴ extrapolated from the coarsest step plus the reference's 1e-13 tolerance times the
    number of steps; the issue's target is 1e-8 m and 1e-8 rad.
    """
    plt = _plt()
    result = {"duration": duration, "designs": {}}
    fig, ax = plt.subplots(figsize=(6, 4.5))
    for name, d in designs.items():
        qg = equilibrium(d, variant="rigid").q
        q0, qd0 = qg + PERTURBATION, PERTURBATION_RATE
        model = AnalyticModel(d, "rigid")
        margin = float((model.tendon_lengths(q0) - d.prestress.rest_lengths).min())
        t_eval = np.arange(0.0, duration + 1e-12, SAMPLE)
        ref = reference(d, q0, qd0, t_eval, stop_on_slack=True)
        entry = {"slack_margin_at_start_m": margin, "reference_status": ref.status}
        e_ref = model.energy(ref.q, ref.qd)
        entry["energy_rel_drift_analytic"] = float(np.abs(e_ref - e_ref[0]).max() / abs(e_ref[0]))
        for integ, dts in (("rk4", rk4_dts), ("euler", first_order_dts), ("implicitfast", first_order_dts)):
            pos, ang, drift = [], [], []
            for dt in dts:
                plant = factory(d, dt, integ)
                energy = _mujoco_energy(plant)
                resp = free_response(plant, q0, qd0, duration, SAMPLE, energy=energy)
                p, a = errors(resp, ref)
                pos.append(p)
                ang.append(a)
                if energy is not None:
                    drift.append(float(np.abs(resp.energy - resp.energy[0]).max() / abs(resp.energy[0])))
            floor = REF_TOL * duration / min(dts) + 1e-12
            entry[integ] = {"dt": list(dts), "max_pos_err_m": pos, "max_ang_err_rad": ang,
                            "order": observed_order(dts, np.maximum(pos, ang), floor),
                            "energy_rel_drift": drift}
            style = {"rk4": "o-", "euler": "s--", "implicitfast": "^:"}[integ]
            ax.loglog(dts, np.maximum(pos, ang), style, label=f"{name}: {integ}")
        result["designs"][name] = entry
    ax.set_xlabel("timestep dt (s)")
    ax.set_ylabel("max error over the run (m or rad)")
    ax.set_title(f"Free response, {duration:g} s: MuJoCo vs analytic reference", fontsize=10)
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=6, ncol=2)
    fig.tight_layout()
    result["figure"] = _save(fig, out / "free_response_convergence.png")
    paper = next(iter(result["designs"].values()))
    result["rk4"] = paper["rk4"]
    result["euler"] = paper["euler"]
    result["implicitfast"] = paper["implicitfast"]
    orders = [e["rk4"]["order"] for e in result["designs"].values()]
    finest = [max(e["rk4"]["max_pos_err_m"][-1], e["rk4"]["max_ang_err_rad"][-1]) for e in result["designs"].values()]
    first = [e[k]["order"] for e in result["designs"].values() for k in ("euler", "implicitfast")]
    result["pass"] = bool(all(abs(o - 4) < 0.5 for o in orders) and all(abs(o - 1) < 0.3 for o in first)
                          and all(f < 1e-8 for f in finest))
    result["finest_rk4_error"] = max(finest)
    return result


def _mujoco_energy(plant):
    """Total energy (kinetic + tendon springs + gravity) from MuJoCo's own energy computation."""
    if not hasattr(plant, "model"):
        return None
    import mujoco

    plant.model.opt.enableflags |= mujoco.mjtEnableBit.mjENBL_ENERGY
    return lambda p: float(p.data.energy.sum())


def energy_case(free: dict) -> dict:
    """Energy drift in the free response (case 3), taken from the free-response runs.

    The analytic reference conserves energy to its tolerance (≲ 1e-11 relative); RK4 drifts
    by O(dt⁴) (≲ 1e-9 relative at 1 ms); semi-implicit Euler stays bounded at O(dt).
    """
    paper = next(iter(free["designs"].values()))
    rk4 = paper["rk4"]
    i = rk4["dt"].index(1e-3) if 1e-3 in rk4["dt"] else -1
    return {"rel_drift_mujoco": rk4["energy_rel_drift"][i], "rel_drift_mujoco_dt": rk4["dt"][i],
            "rel_drift_analytic": paper["energy_rel_drift_analytic"],
            "rel_drift_euler": paper["euler"]["energy_rel_drift"],
            "pass": bool(rk4["energy_rel_drift"][i] < 1e-8 and paper["energy_rel_drift_analytic"] < 1e-10)}


# ------------------------------------------------------------------------------------------ 4
def modes_case(designs: dict, factory, out: Path, *, duration: float = 30.0, dt: float = 1e-3,
               sample: float = 0.01) -> dict:
    """Eigenfrequencies of the linearization at q_g (analytic M⁻¹K) vs MuJoCo's spectrum.

    Each analytic mode shape sets an initial displacement (amplitude 1e-4); MuJoCo's free
    response is projected on nothing but its own coordinates: the frequency is the peak of
    the Hann-windowed spectrum of the coordinate with the largest modal component, refined by
    a parabola through the three highest bins. Resolution 1/duration, refined to ≲ 1 % of a bin
    for a clean sinusoid; the threshold is 0.5 % of each frequency (the linearization error of
    a 1e-4 amplitude is ~1e-8).
    """
    plt = _plt()
    result = {"designs": {}}
    fig, axes = plt.subplots(len(designs), 1, figsize=(7, 2.6 * len(designs)), squeeze=False)
    for (name, d), ax in zip(designs.items(), axes[:, 0]):
        model = AnalyticModel(d, "rigid")
        qg = equilibrium(d, variant="rigid").q
        k = model.stiffness_matrix(qg)
        m = model.mass_matrix(qg)
        w2, shapes = np.linalg.eig(np.linalg.solve(m, k))
        order = np.argsort(w2.real)
        w2, shapes = w2.real[order], shapes.real[:, order]
        f_analytic = np.sqrt(w2) / (2 * np.pi)
        f_mujoco = []
        for j in range(6):
            shape = shapes[:, j] / np.abs(shapes[:, j]).max()
            resp = free_response(factory(d, dt, "rk4"), qg + 1e-4 * shape, np.zeros(6), duration, sample)
            c = int(np.argmax(np.abs(shape)))
            x = resp.q[:, c] - resp.q[:, c].mean()
            spec = np.abs(np.fft.rfft(x * np.hanning(len(x))))
            freqs = np.fft.rfftfreq(len(x), sample)
            i = int(np.argmax(spec[1:])) + 1
            a, b, cc = np.log(spec[i - 1:i + 2] + 1e-300)
            shift = 0.5 * (a - cc) / (a - 2 * b + cc)
            f_mujoco.append(float(freqs[i] + shift * (freqs[1] - freqs[0])))
            ax.semilogy(freqs, spec / spec.max(), lw=0.8)
        for f in f_analytic:
            ax.axvline(f, color="k", ls=":", lw=0.8)
        ax.set_xlim(0, 1.3 * f_analytic[-1])
        ax.set_ylabel(f"{name}\nspectrum", fontsize=8)
        rel = np.abs(np.array(f_mujoco) - f_analytic) / f_analytic
        result["designs"][name] = {"analytic_hz": f_analytic.tolist(), "mujoco_hz": f_mujoco,
                                   "max_rel_err": float(rel.max())}
    axes[-1, 0].set_xlabel("frequency (Hz); dotted: analytic eigenfrequencies")
    fig.suptitle("Small oscillations: MuJoCo spectra of single-mode responses", fontsize=10)
    fig.tight_layout()
    result["figure"] = _save(fig, out / "modes_spectrum.png")
    first = next(iter(result["designs"].values()))
    result["analytic_hz"], result["mujoco_hz"] = first["analytic_hz"], first["mujoco_hz"]
    result["threshold_rel"] = 5e-3
    result["pass"] = all(r["max_rel_err"] < 5e-3 for r in result["designs"].values())
    return result


# ------------------------------------------------------------------------------------------ 5
def slack_case(design, factory, out: Path, *, duration: float = 1.0, dts=(2e-3, 1e-3, 5e-4, 2.5e-4)) -> dict:
    """A push large enough to slacken tendons: when and which, and how the dead band hurts convergence.

    The analytic reference locates the first slack event exactly (DOP853 event, root to
    machine precision); MuJoCo can only see it at a step, so agreement within one dt is the
    expectation. Past a slack event the tendon force has a kink, so RK4's order drops
    (observed order over the whole run, reported).
    """
    plt = _plt()
    qg = equilibrium(design, variant="rigid").q
    q0 = qg.copy()
    qd0 = np.array([0.0, 0.0, 0.0, 2.0, 0.0, 0.0])  # a 2 m/s sideways kick: diagonal 8 slackens first
    t_eval = np.arange(0.0, duration + 1e-12, SAMPLE)
    first = reference(design, q0, qd0, t_eval, stop_on_slack=True)
    full = reference(design, q0, qd0, t_eval, stop_on_slack=False)
    rows = []
    for dt in dts:
        resp = free_response(factory(design, dt, "rk4"), q0, qd0, duration, SAMPLE, detect_slack=True)
        p, a = errors(resp, full)
        rows.append({"dt": dt, "first_slack_time": resp.slack_first[0] if resp.slack_first else None,
                     "first_slack_tendon": resp.slack_first[1] if resp.slack_first else None,
                     "max_pos_err_m": p, "max_ang_err_rad": a})
    errs = [max(r["max_pos_err_m"], r["max_ang_err_rad"]) for r in rows]
    order = observed_order(list(dts), errs, 1e-12)
    fig, ax = plt.subplots(figsize=(6, 4))
    ax.loglog(dts, errs, "o-", label=f"with slack (order {order:.2f})")
    ax.set_xlabel("timestep dt (s)")
    ax.set_ylabel("max error (m or rad)")
    ax.set_title("Slack run: RK4 convergence through the dead band", fontsize=10)
    ax.grid(True, which="both", alpha=0.3)
    ax.legend()
    fig.tight_layout()
    fig_path = _save(fig, out / "slack_convergence.png")
    agree = all(r["first_slack_tendon"] is not None and first.event_time is not None
                and abs(r["first_slack_time"] - first.event_time) <= r["dt"] + 1e-12 for r in rows)
    n_slack_analytic = int(np.sum(np.any(AnalyticModel(design, "rigid").tendon_lengths(full.q)
                                         <= design.prestress.rest_lengths, axis=0)))
    return {"analytic_first_slack_time": first.event_time, "analytic_first_slack_tendon": first.slack_tendon,
            "tendons_slack_during_run_analytic": n_slack_analytic, "mujoco": rows, "order_with_slack": order,
            "figure": fig_path,
            "pass": bool(agree and all(r["first_slack_tendon"] == first.slack_tendon for r in rows))}


# ------------------------------------------------------------------------------------------ 6
def closed_loop_case(factory_backend: str = "mujoco", *, duration: float = 1.5) -> dict:
    """The elevator onset with the same controller and control period on both plants (ZOH at 1 ms).

    Both plants hold the rest lengths over each period; MuJoCo's RK4 errs by ≲ (ω dt)⁴ ≈ 5e-8
    of the excursion and the analytic plant by its rtol 1e-10, so the trajectories should agree
    to ≲ 1e-8 (threshold).
    """
    from tensegrity_mj.loop.experiments import run_experiment

    mj = run_experiment("elevator", backend=factory_backend, duration=duration)
    an = run_experiment("elevator", backend="analytic", variant="rigid", duration=duration)
    n = min(len(mj.result.t), len(an.result.t))
    dq = np.abs(mj.result.q[:n] - an.result.q[:n])
    out = {"duration": duration, "max_pos_err_m": float(dq[:, 3:].max()), "max_ang_err_rad": float(dq[:, :3].max()),
           "max_rest_length_diff_m": float(np.abs(mj.result.rest_lengths[:n] - an.result.rest_lengths[:n]).max()),
           "max_tension_diff_n": float(np.abs(mj.result.tensions[:n] - an.result.tensions[:n]).max()),
           "mujoco_max_tracking_error": mj.summary()["max_tracking_error"],
           "analytic_max_tracking_error": an.summary()["max_tracking_error"], "threshold": 1e-8}
    out["pass"] = out["max_pos_err_m"] < 1e-8 and out["max_ang_err_rad"] < 1e-8
    return out


# ------------------------------------------------------------------------------------------ 7
def paper_vs_rigid_case(out: Path, *, duration: float = 1.5) -> dict:
    """The elevator onset on the analytic `paper` and `rigid` variants: what Appendix A changes."""
    from tensegrity_mj.loop.experiments import run_experiment
    from tensegrity_mj.model.design import Design

    plt = _plt()
    d = Design.paper()
    runs = {v: run_experiment("elevator", backend="analytic", variant=v, duration=duration) for v in ("rigid", "paper")}
    eq = {v: equilibrium(d, variant=v) for v in runs}
    act = {v: active_tendon_selection(AnalyticModel(d, v).jacobian(eq[v].q)) for v in runs}
    r, p = runs["rigid"].result, runs["paper"].result
    n = min(len(r.t), len(p.t))
    fig, axes = plt.subplots(2, 1, figsize=(7, 6), sharex=True)
    for j in range(6):
        axes[0].plot(r.t[:n], r.rest_lengths[:n, j], "-", lw=1, color=f"C{j}")
        axes[0].plot(p.t[:n], p.rest_lengths[:n, j], "--", lw=1, color=f"C{j}")
        axes[1].plot(r.t[:n], r.tensions[:n, j], "-", lw=1, color=f"C{j}", label=f"{j + 1}")
        axes[1].plot(p.t[:n], p.tensions[:n, j], "--", lw=1, color=f"C{j}")
    axes[0].set_ylabel("active rest length (m)")
    axes[1].set_ylabel("active tension (N)")
    axes[1].set_xlabel("t (s); solid rigid, dashed paper variant")
    axes[1].legend(fontsize=7, ncol=6)
    fig.suptitle("Elevator onset: rigid cabin vs the paper's Appendix A model", fontsize=10)
    fig.tight_layout()
    return {
        "psi_g_deg": {v: eq[v].psi_deg for v in runs}, "z_g": {v: eq[v].z for v in runs},
        "psi_g_diff_deg": eq["paper"].psi_deg - eq["rigid"].psi_deg, "z_g_diff_m": eq["paper"].z - eq["rigid"].z,
        "max_rest_length_diff_m": float(np.abs(r.rest_lengths[:n] - p.rest_lengths[:n]).max()),
        "max_tension_diff_n": float(np.abs(r.tensions[:n] - p.tensions[:n]).max()),
        "max_tracking_error": {v: runs[v].summary()["max_tracking_error"] for v in runs},
        "active_set": {v: act[v].best for v in runs}, "active_sigma_min": {v: float(act[v].sigma_min[0]) for v in runs},
        "saddles_sigma_min": {v: _sigma_of(AnalyticModel(d, v).jacobian(eq[v].q), (1, 2, 3, 4, 5, 6)) for v in runs},
        "figure": _save(fig, out / "paper_vs_rigid.png"),
    }


def _sigma_of(a, active):
    return float(np.linalg.svd(a[:, np.array(active) - 1], compute_uv=False).min())
