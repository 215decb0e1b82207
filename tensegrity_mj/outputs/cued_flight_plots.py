"""Figures of a flight (``tensegrity-mj fly --plot DIR``), drawn on matplotlib Figure objects (no
pyplot state).

``<aircraft>_<manoeuvre>_<cueing>_channels.png``: per channel of the pilot's frame, the aircraft's
stimulus, the simulator's stimulus at the head, and both as perceived (vestibular model);
``..._workspace.png``: the fraction of the domain D in use over time (largest coordinate) and
the least tendon tension.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from matplotlib.figure import Figure

from ..flight.vestibular import CHANNELS
from ..io import atomic_path
from ..provenance import png_metadata

LABELS = ("f_x (m/s²)", "f_y (m/s²)", "f_z (m/s²)", "ω_x (°/s)", "ω_y (°/s)", "ω_z (°/s)")


def _save(fig: Figure, path: Path, design) -> Path:
    with atomic_path(path) as tmp:
        fig.savefig(tmp, dpi=110, format="png", metadata=png_metadata(design))
    return path


def channels(run, path) -> Path:
    """Aircraft vs simulator vs perceived, one panel per channel."""
    fig = Figure(figsize=(11, 9))
    axes = fig.subplots(3, 2, sharex=True)
    t = run.sample_t
    for i, (name, label) in enumerate(zip(CHANNELS, LABELS, strict=False)):
        ax = axes[i % 3, i // 3]
        scale = 1.0 if i < 3 else 180.0 / np.pi
        ax.plot(t, scale * run.aircraft_stimulus[:, i], color="0.6", lw=1.0, label="aircraft")
        ax.plot(
            t,
            scale * run.simulator_stimulus[:, i],
            color="tab:blue",
            lw=0.8,
            label="simulator (head)",
        )
        ax.plot(t, scale * run.aircraft_perceived[:, i], "k--", lw=1.1, label="aircraft, perceived")
        ax.plot(
            t,
            scale * run.simulator_perceived[:, i],
            color="tab:red",
            ls="--",
            lw=1.1,
            label="simulator, perceived",
        )
        m = run.perceived[name]
        ax.set_title(
            f"{name}: RMSE {m['rmse'] * scale:.3g}, false "
            f"cues {100 * m['false_cue_fraction']:.1f} %",
            fontsize=8,
        )
        ax.set_ylabel(label, fontsize=8)
        ax.grid(alpha=0.3)
    axes[0, 0].legend(fontsize=7)
    for ax in axes[-1]:
        ax.set_xlabel("t (s)")
    fig.suptitle(
        f"{run.aircraft} {run.manoeuvre}, {run.cueing} cueing on {run.backend}", fontsize=10
    )
    fig.tight_layout()
    return _save(fig, Path(path), run.design)


def workspace(run, path) -> Path:
    """Workspace use (largest coordinate's fraction of D) and least tension over time."""
    r = run.result
    fig = Figure(figsize=(8, 5))
    ax1, ax2 = fig.subplots(2, 1, sharex=True)
    ax1.plot(r.t, run.workspace_use_t, color="tab:blue")
    ax1.axhline(1.0, color="r", lw=0.8, ls=":")
    ax1.set_ylabel("fraction of D used")
    ax1.grid(alpha=0.3)
    ax2.plot(r.t, np.nanmin(r.tensions, axis=1), color="tab:green")
    ax2.axhline(0.0, color="r", lw=0.8, ls=":")
    ax2.set_ylabel("least tension (N)")
    ax2.set_xlabel("t (s)")
    ax2.grid(alpha=0.3)
    fig.suptitle(
        f"{run.aircraft} {run.manoeuvre}, {run.cueing}: "
        f"workspace use {run.workspace_use['max']:.2f}",
        fontsize=10,
    )
    fig.tight_layout()
    return _save(fig, Path(path), run.design)


def figure_paths(aircraft: str, manoeuvre: str, cueing: str, folder) -> tuple[Path, Path]:
    """The files :func:`flight_figures` writes into ``folder`` (known before the flight: check them
    first)."""
    stem = Path(folder) / f"{aircraft}_{manoeuvre}_{cueing}"
    return stem.with_name(stem.name + "_channels.png"), stem.with_name(stem.name + "_workspace.png")


def flight_figures(run, folder) -> list[Path]:
    from ..io import check_writable

    paths = figure_paths(run.aircraft, run.manoeuvre, run.cueing, folder)
    for path in paths:
        check_writable(path)
    return [channels(run, paths[0]), workspace(run, paths[1])]
