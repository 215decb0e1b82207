"""Figures in the style of the paper's Figs 3–11 (PNG).

Drawn on plain :class:`matplotlib.figure.Figure` objects (no pyplot, no backend chosen):
the host process's matplotlib state is left as it was.
"""

from __future__ import annotations

import math

import numpy as np
from matplotlib.figure import Figure

from ..io import save_figure


def continuation_figure(result, title=None):
    """Fig. 3-style figure: ψ_g, Z_g and the min bar distance versus M_t, as a plain
    :class:`matplotlib.figure.Figure` (no pyplot state). ``result`` may be an
    :class:`analytic.statics.ContinuationResult` or a list of them (overlaid, e.g. both
    variants)."""
    results = result if isinstance(result, (list, tuple)) else [result]
    fig = Figure(figsize=(6, 8))
    ax = fig.subplots(3, 1, sharex=True)
    for r in results:
        ax[0].plot(r.mass, r.psi_deg, label=r.variant)
        ax[1].plot(r.mass, r.z, label=r.variant)
        ax[2].plot(r.mass, r.min_bar_distance, label=r.variant)
    ax[0].set_ylabel(r"$\psi_g$ (deg)")
    ax[1].set_ylabel(r"$Z_g$ (m)")
    ax[2].set_ylabel("min bar distance (m)")
    ax[2].set_xlabel(r"$M_t$ (kg)")
    for a in ax:
        a.grid(True, alpha=0.3)
    ax[0].legend()
    if title:
        ax[0].set_title(title)
    fig.tight_layout()
    return fig


def surge_axis(psi_g: float, surge: str) -> np.ndarray:
    return (
        np.array([1.0, 0.0]) if surge == "paper" else np.array([math.cos(psi_g), math.sin(psi_g)])
    )


def accelerations(exp, path, command=None):
    """Desired (solid) vs simulator (dashed) accelerations: surge, heave, pitch, and pitch rate
    (Figs 4, 7, 9)."""
    r = exp.result
    ax_s = surge_axis(exp.q_g[0], exp.surge)
    rows = [
        ("surge acceleration (m/s²)", r.qdd_des[:, 3:5] @ ax_s, r.qdd[:, 3:5] @ ax_s),
        ("vertical acceleration Z̈ (m/s²)", r.qdd_des[:, 5], r.qdd[:, 5]),
        ("pitch acceleration θ̈ (deg/s²)", np.degrees(r.qdd_des[:, 2]), np.degrees(r.qdd[:, 2])),
        ("pitch rate θ̇ (deg/s)", np.degrees(r.qd_des[:, 2]), np.degrees(r.qd[:, 2])),
    ]
    fig = Figure(figsize=(7, 9))
    axes = fig.subplots(len(rows), 1, sharex=True)
    for ax, (label, want, got) in zip(axes, rows, strict=False):
        ax.plot(r.t, want, "k-", lw=1.4, label="desired")
        ax.plot(r.t, got, "r--", lw=1.2, label=f"simulator ({exp.backend})")
        ax.set_ylabel(label, fontsize=8)
        ax.grid(alpha=0.3)
    axes[0].legend(fontsize=8)
    axes[-1].set_xlabel("t (s)")
    fig.suptitle(f"{exp.name}: desired vs simulator accelerations", fontsize=10)
    fig.tight_layout()
    return save_figure(fig, path, design=exp.design, command=command)


def controls(exp, path, command=None):
    """Active rest lengths (Figs 5, 8, 10)."""
    r = exp.result
    fig = Figure(figsize=(7, 4))
    ax = fig.subplots()
    for n in exp.active:
        ax.plot(r.t, r.rest_lengths[:, n - 1], label=f"tendon {n}")
    ax.set_xlabel("t (s)")
    ax.set_ylabel("rest length l_r (m)")
    ax.set_title(f"{exp.name}: control time histories (active rest lengths)", fontsize=10)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7, ncol=3)
    fig.tight_layout()
    return save_figure(fig, path, design=exp.design, command=command)


def forces(exp, path, command=None):
    """Tensions of all 12 tendons, actuators solid (Fig. 6)."""
    r = exp.result
    fig = Figure(figsize=(7, 4))
    ax = fig.subplots()
    for n in range(1, 13):
        style = "-" if n in exp.active else ":"
        ax.plot(r.t, r.tensions[:, n - 1], style, lw=1.0, label=f"{n}")
    ax.axhline(0.0, color="k", lw=0.8)
    ax.set_xlabel("t (s)")
    ax.set_ylabel("tension (N)")
    ax.set_title(f"{exp.name}: actuator (solid) and passive (dotted) tensions", fontsize=10)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=6, ncol=6)
    fig.tight_layout()
    return save_figure(fig, path, design=exp.design, command=command)


def robustness(experiments: dict, path, command=None):
    """Fig. 11: vertical acceleration, desired vs nominal and ±50 % inertia simulators."""
    fig = Figure(figsize=(7, 4))
    ax = fig.subplots()
    first = next(iter(experiments.values()))
    ax.plot(first.result.t, first.result.qdd_des[:, 5], "k-", lw=1.4, label="desired")
    styles = {
        "robust-nominal": ("r--", None),
        "robust-plus": ("b", "+"),
        "robust-minus": ("g", "x"),
    }
    for name, exp in experiments.items():
        style, marker = styles.get(name, ("m-", None))
        r = exp.result
        if marker:
            every = max(1, len(r.t) // 60)
            ax.plot(
                r.t[::every], r.qdd[::every, 5], marker, color=style, ls="none", ms=5, label=name
            )
        else:
            ax.plot(r.t, r.qdd[:, 5], style, lw=1.2, label=name)
    ax.set_xlabel("t (s)")
    ax.set_ylabel("vertical acceleration Z̈ (m/s²)")
    ax.set_title("Robustness: nominal controller on ±50 % mass and inertia", fontsize=10)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    return save_figure(fig, path, design=first.nominal, command=command)


def experiment_figures(exp, folder, command=None) -> list:
    """Figs 4–10 style: accelerations, controls and forces of ``exp`` as PNGs in ``folder``."""
    from pathlib import Path

    folder = Path(folder)
    return [
        accelerations(exp, folder / f"{exp.name}_accelerations.png", command),
        controls(exp, folder / f"{exp.name}_controls.png", command),
        forces(exp, folder / f"{exp.name}_forces.png", command),
    ]
