"""The validation report's figures, drawn on :class:`matplotlib.figure.Figure` (no pyplot state)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
from matplotlib.figure import Figure

_STYLE = ("o-", "s--", "^:", "v-.", "D-", "P--", "X:")


def _save(fig: Figure, path: Path) -> str:
    from tensegrity_mj.io import save_figure

    return str(save_figure(fig, path, dpi=110))


def convergence(engine_name: str, free: dict, out: Path) -> str:
    """Max error against dt for each integrator and design of one engine (log-log: slopes are
    orders)."""
    fig = Figure(figsize=(6, 4.5))
    ax = fig.add_subplot()
    style = iter(_STYLE * 8)
    for design, entry in free["designs"].items():
        for key, run in entry.items():
            if isinstance(run, dict) and "max_err" in run:
                ax.loglog(run["dt"], run["max_err"], next(style), label=f"{design}: {key}")
    ax.set_xlabel("timestep dt (s)")
    ax.set_ylabel("max error over the run (m or rad)")
    ax.set_title(
        f"Free response, {free['duration']:g} s: {engine_name} vs analytic reference", fontsize=10
    )
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=6, ncol=2)
    fig.tight_layout()
    return _save(fig, out / "free_response_convergence.png")


def work_precision(points: dict, out: Path) -> str:
    """Max position error against wall time per simulated second, every engine and integrator.

    ``points`` maps a label ('engine: integrator') to (wall s per simulated s, max error) lists
    over the dt ladder; each line runs from the coarsest step (cheap, inaccurate) to the finest.
    """
    fig = Figure(figsize=(9.5, 5))
    ax = fig.add_subplot()
    colours = [f"C{i}" for i in range(10)] + ["k", "olive", "navy", "maroon", "teal"]
    for (label, (cost, err)), style, colour in zip(
        points.items(), _STYLE * 8, colours * 4, strict=False
    ):
        ax.loglog(cost, err, style, ms=4, lw=1, label=label, color=colour)
    ax.set_xlabel("wall time per simulated second (s/s); 1 = real time")
    ax.set_ylabel("max position error over the free response (m)")
    ax.axvline(1.0, color="k", lw=0.6, ls=":")
    ax.set_title(
        "Work–precision: every engine and integrator over its dt ladder (paper design)", fontsize=10
    )
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(
        fontsize=7, loc="upper left", bbox_to_anchor=(1.02, 1.0)
    )  # outside: the points stay visible
    fig.tight_layout()
    return _save(fig, out / "work_precision.png")


def modes_spectra(engine_name: str, modes: dict, plots: dict, out: Path) -> str:
    """Spectra of the engine's modal coordinates, one panel per design; dotted: analytic
    frequencies."""
    fig = Figure(figsize=(7, 2.6 * len(plots)))
    axes = fig.subplots(len(plots), 1, squeeze=False)[:, 0]
    for ax, (name, (eta, sample)) in zip(axes, plots.items(), strict=False):
        f_analytic = modes["designs"][name]["analytic_hz"]
        for j in range(eta.shape[1]):
            x = eta[:, j] - eta[:, j].mean()
            spec = np.abs(np.fft.rfft(x * np.hanning(len(x))))
            ax.semilogy(np.fft.rfftfreq(len(x), sample), spec / spec.max(), lw=0.8)
        for f in f_analytic:
            ax.axvline(f, color="k", ls=":", lw=0.8)
        ax.set_xlim(0, 1.3 * f_analytic[-1])
        ax.set_ylabel(f"{name}\nspectrum", fontsize=8)
    axes[-1].set_xlabel("frequency (Hz); dotted: analytic eigenfrequencies")
    fig.suptitle(f"Small oscillations: {engine_name} spectra of the modal coordinates", fontsize=10)
    fig.tight_layout()
    return _save(fig, out / "modes_spectrum.png")


def slack_convergence(engine_name: str, slack: dict, out: Path) -> str:
    dts = [r["dt"] for r in slack["plant"]]
    errs = [max(r["max_pos_err_m"], r["max_ang_err_rad"]) for r in slack["plant"]]
    fig = Figure(figsize=(6, 4))
    ax = fig.add_subplot()
    order = slack["order_with_slack"]
    ax.loglog(
        dts, errs, "o-", label="with slack" + (f" (order {order:.2f})" if order is not None else "")
    )
    ax.set_xlabel("timestep dt (s)")
    ax.set_ylabel("max error (m or rad)")
    ax.set_title(f"Slack run: {engine_name} convergence through the dead band", fontsize=10)
    ax.grid(True, which="both", alpha=0.3)
    ax.legend()
    fig.tight_layout()
    return _save(fig, out / "slack_convergence.png")


def paper_vs_rigid(rigid, paper, out: Path) -> str:
    """Active rest lengths and tensions of the onset on both analytic variants."""
    n = min(len(rigid.t), len(paper.t))
    fig = Figure(figsize=(7, 6))
    axes = fig.subplots(2, 1, sharex=True)
    for j in range(6):
        axes[0].plot(rigid.t[:n], rigid.rest_lengths[:n, j], "-", lw=1, color=f"C{j}")
        axes[0].plot(paper.t[:n], paper.rest_lengths[:n, j], "--", lw=1, color=f"C{j}")
        axes[1].plot(rigid.t[:n], rigid.tensions[:n, j], "-", lw=1, color=f"C{j}", label=f"{j + 1}")
        axes[1].plot(paper.t[:n], paper.tensions[:n, j], "--", lw=1, color=f"C{j}")
    axes[0].set_ylabel("active rest length (m)")
    axes[1].set_ylabel("active tension (N)")
    axes[1].set_xlabel("t (s); solid rigid, dashed paper variant")
    axes[1].legend(fontsize=7, ncol=6)
    fig.suptitle("Elevator onset: rigid cabin vs the paper's Appendix A model", fontsize=10)
    fig.tight_layout()
    return _save(fig, out / "paper_vs_rigid.png")
