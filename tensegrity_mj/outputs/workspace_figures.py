"""Pictures of a workspace report: 2-D slices coloured by what binds, the six beside the twelve.

Each panel is a grid of poses through q_g (``tensegrity_mj.workspace.Slice``): green where the
tendons can hold the cabin, otherwise the colour of what binds. The dashed box is the design
domain D; the cross is q_g. Axes are excursions from q_g in degrees or metres.
"""

from __future__ import annotations

import math

import numpy as np

from ..workspace import AXES, BINDING_NAMES, FEASIBLE, PAPER_SIX

#: one colour per binding code (tensegrity_mj.workspace.BINDING_NAMES order)
COLOURS = ("#4caf50", "#2196f3", "#e53935", "#8e24aa", "#9e9e9e", "#212121", "#ff9800")
_LABEL = {"psi": "ψ", "phi": "φ (roll)", "theta": "θ (pitch)", "X": "X", "Y": "Y", "Z": "Z"}
FIGURES = ("workspace_xy.png", "workspace_roll_pitch.png", "workspace_x_pitch.png")


def _scale(axis: int) -> float:
    return math.degrees(1.0) if axis < 3 else 1.0


def _axis_label(axis: int) -> str:
    unit = "deg" if axis < 3 else "m"
    return f"{_LABEL[AXES[axis]]} − q_g ({unit})"


def _scheme_title(active) -> str:
    return (
        "all twelve active"
        if len(active) == 12
        else (
            "the paper's six (saddles), diagonals passive"
            if tuple(active) == PAPER_SIX
            else f"active {','.join(map(str, active))}"
        )
    )


def _panel(ax, sl, active, volume, domain) -> None:
    from matplotlib.colors import BoundaryNorm, ListedColormap

    a, b = sl.axis_a, sl.axis_b
    cmap = ListedColormap(COLOURS)
    norm = BoundaryNorm(np.arange(len(COLOURS) + 1) - 0.5, len(COLOURS))
    ax.pcolormesh(
        sl.values_a * _scale(a),
        sl.values_b * _scale(b),
        sl.codes,
        cmap=cmap,
        norm=norm,
        shading="nearest",
    )
    da, db = domain[a] * _scale(a), domain[b] * _scale(b)
    ax.plot([-da, da, da, -da, -da], [-db, -db, db, db, -db], "k--", lw=0.8)
    ax.plot([0], [0], "k+", ms=8)
    ax.set_xlabel(_axis_label(a))
    ax.set_ylabel(_axis_label(b))
    share = float(np.mean(sl.codes == FEASIBLE))
    vol = "" if volume is None else f" ({volume.volume_m3:.3g} m³ reachable at q_g's orientation)"
    ax.set_title(
        f"{_scheme_title(active)}{vol}\n{sl.name}: {100 * share:.0f} % of the panel feasible",
        fontsize=8,
    )


def _legend(fig) -> None:
    from matplotlib.patches import Patch

    used = range(len(BINDING_NAMES) - 1)  # every code but the unnamed 'tension bounds'
    fig.legend(
        [Patch(color=COLOURS[c]) for c in used],
        [BINDING_NAMES[c] for c in used],
        loc="lower center",
        ncol=len(used),
        fontsize=7,
        frameon=False,
    )


def workspace_figures(report, out_dir, *, command=None) -> list:
    """The three PNGs of :data:`FIGURES` in ``out_dir`` (or the reservations given for them)."""
    from matplotlib.figure import Figure

    from ..io import save_figure

    paths = out_dir if isinstance(out_dir, (list, tuple)) else [out_dir / name for name in FIGURES]
    six_chosen = tuple(report.chosen.settings.active) == PAPER_SIX
    six_first = [report.chosen, report.compared] if six_chosen else [report.compared, report.chosen]
    groups = (report.slices[:3], report.slices[3:4], report.slices[4:5])
    written = []
    for path, group in zip(paths, groups, strict=False):
        fig = Figure(figsize=(10, 3.6 * len(group) + 0.6), layout="constrained")
        axes = np.atleast_2d(fig.subplots(len(group), 2, squeeze=False))
        for row, pair in zip(axes, group, strict=False):
            for ax, sl, scheme in zip(row, pair, six_first, strict=False):
                _panel(ax, sl, scheme.settings.active, scheme.volume, report.domain_half_widths)
        _legend(fig)
        fig.get_layout_engine().set(rect=(0, 0.05, 1, 0.95))
        written.append(save_figure(fig, path, design=report.design, dpi=110, command=command))
    return written
