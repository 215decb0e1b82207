"""What a cued flight writes: its run file and record, and the Markdown table of many flights.

A cued flight (:mod:`tensegrity_mj.studies.cued_flight`, ``tensegrity-mj fly``) is an aircraft's
manoeuvre flown by JSBSim and cued onto the simulator. :func:`save` writes one as ``simulate``'s
run file plus its own arrays (the aircraft's motion, the perceived signals, the cueing's knots)
and its record as JSON; :func:`table_markdown` turns the records of many
(:func:`~tensegrity_mj.studies.cued_flight.table_rows`) into the results table with the target
checks (``python -m tensegrity_mj.cli.flight_table``, ``docs/flight_results.md``).
"""

from __future__ import annotations

import json
import math
from typing import TYPE_CHECKING, Any

import numpy as np

from ..flight import fidelity as fd
from ..flight import manoeuvres as mv
from ..flight.vestibular import CHANNELS
from ..io import atomic_path, write_text_atomic
from ..provenance import provenance
from .columns import FLIGHT_SUMMARY_UNITS

if TYPE_CHECKING:
    from ..studies.cued_flight import CuedFlight


def save(run: CuedFlight, npz_path, summary_path=None, command=None) -> dict:
    """Write the cued flight (the arrays of ``simulate``'s runs plus its own) and its record;
    returns the record."""
    record = run.record()
    record["units"] = FLIGHT_SUMMARY_UNITS  # what every number of the record is measured in
    record["provenance"] = provenance(run.design, command)
    extra = {
        "aircraft_t": run.motion.t,
        "aircraft_specific_force": run.motion.specific_force,
        "aircraft_angular_velocity": run.motion.angular_velocity,
        "aircraft_attitude": run.motion.attitude,
        "sample_t": run.sample_t,
        "aircraft_stimulus": run.aircraft_stimulus,
        "simulator_stimulus": run.simulator_stimulus,
        "aircraft_perceived": run.aircraft_perceived,
        "simulator_perceived": run.simulator_perceived,
        "workspace_use_t": run.workspace_use_t,
        "knot_t": run.cue.knots.t,
        "knot_c": run.cue.knots.c,
    }
    if run.cue.solve_times is not None:
        extra["solve_times"] = run.cue.solve_times
    arrays: dict[str, Any] = {
        **run.result.arrays(),
        "active": np.array(run.result.active),
        "q_g": run.q_g,
        **extra,
        "summary_json": np.array(json.dumps(record)),
    }
    with atomic_path(npz_path) as tmp:
        with open(tmp, "wb") as fh:
            np.savez_compressed(fh, **arrays)
    if summary_path is not None:
        write_text_atomic(summary_path, json.dumps(record, indent=2) + "\n")
    return record


CHANNEL_LABELS = dict(zip(CHANNELS, ("f_x", "f_y", "f_z", "ω_x", "ω_y", "ω_z"), strict=False))


def _threads(t: dict) -> str:
    caps = [
        f"{k}={t[k]}"
        for k in ("NUMBA_NUM_THREADS", "OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS")
        if t.get(k)
    ]
    return ", ".join(caps) if caps else "thread pools uncapped"


def specific_force_rmse(row: dict) -> float:
    """RMS over the three specific-force channels of their perceived RMSE (the 3-vector's RMS
    error), m/s²."""
    return math.sqrt(sum(row["perceived"][f"specific_force_{a}"]["rmse"] ** 2 for a in "xyz") / 3)


def false_cues(row: dict) -> float:
    """Mean false-cue fraction over the six channels."""
    return sum(v["false_cue_fraction"] for v in row["perceived"].values()) / 6


def _fmt(x, spec=".3g"):
    return "–" if x is None else format(x, spec)


def table_markdown(rows: list[dict]) -> str:
    """The results table (one line per flight) and the target checks, as Markdown."""
    head = (
        "| aircraft | manoeuvre | cueing | completed | slack "
        "| inside D | min T (N) | min bar dist (m) | D use | "
        + " | ".join(
            f"{CHANNEL_LABELS[c]} RMSE "
            f"({'m/s²' if c.startswith('specific') else '°/s'}) / r / delay (s) / false %"
            for c in CHANNELS
        )
        + " | worst vibration band: sim / limit RMS | MPC update mean / p99 / max (ms) |"
    )
    lines = [head, "|" + "---|" * (11 + len(CHANNELS))]
    for r in rows:
        cells = []
        for c in CHANNELS:
            m = r["perceived"][c]
            scale = 1.0 if c.startswith("specific") else 180.0 / math.pi
            cells.append(
                f"{_fmt(m['rmse'] * scale)} / {_fmt(m['correlation'], '.2f')} / "
                f"{_fmt(m['delay_s'], '.2f')} / {100 * m['false_cue_fraction']:.1f}"
            )
        info = r.get("cueing_info", {})
        update = (
            "–"
            if r["solve_time_max_s"] is None
            else " / ".join(
                f"{1e3 * info[k]:.1f}"
                for k in ("solve_time_mean_s", "solve_time_p99_s", "solve_time_max_s")
            )
        )
        lines.append(
            f"| {r['aircraft']} | {r['manoeuvre']} | {r['cueing']} | "
            f"{'yes' if r['completed'] else 'NO'} | {len(r['slack_events'])} | "
            f"{'yes' if r['inside_domain'] else 'NO'} | {_fmt(r['min_tension'], '.1f')} | "
            f"{_fmt(r['min_bar_distance'], '.3f')} | {r['workspace_use']['max']:.2f} | "
            + " | ".join(cells)
            + f" | {_worst_band(r['vibration'])} | {update} |"
        )
    none = sum(m["delay_s"] is None for r in rows for m in r["perceived"].values())
    note = (
        "Units: specific force m/s², angular rates °/s (the JSON beside this table and every fly "
        "summary hold the same numbers in SI, angular rates in rad/s: their `units` table says "
        "so). Vibration: the simulator's RMS at the head per octave band above 2 Hz (2–4, 4–8, "
        f"8–16, 16–32 Hz) against the limit max({fd.VIBRATION_RATIO:g} × the aircraft's, "
        f"{fd.VIBRATION_FLOOR[0]:g} m/s² or {math.degrees(fd.VIBRATION_FLOOR[3]):g} °/s); the "
        f"table shows the band nearest its limit, a * marks one over it. A delay '–' ({none} of "
        f"{6 * len(rows)} channels) is not meaningful and not reported: the signal varies less "
        "than the perception threshold, or the cross-correlation peaks on the ±2 s window's edge "
        "(a sustained signal); its `delay_reason` is in the JSON beside this table."
    )
    return "\n".join(lines) + "\n\n" + note + "\n\n" + targets_markdown(rows)


def _worst_band(vibration: dict) -> str:
    """The band nearest its limit, as "f_y 8-16 Hz 0.0052 / 0.0134" (angular rates in °/s; * where
    over it)."""
    w = vibration["worst"]
    if w["channel"] is None:
        return "–"
    m = vibration["channels"][w["channel"]][w["band"]]
    scale = 1.0 if w["channel"].startswith("specific") else 180.0 / math.pi
    return (
        f"{CHANNEL_LABELS[w['channel']]} {w['band']} {_fmt(m['simulator'] * scale, '.2g')} / "
        f"{_fmt(m['limit'] * scale, '.2g')}{'' if m['within'] else ' *'}"
    )


def targets_markdown(rows: list[dict]) -> str:
    """The cued flights' targets (every flight completed, no slack, inside D; MPC against
    classical), checked on the rows."""
    out = []
    shaky = [
        f"{r['aircraft']}/{r['manoeuvre']}/{r['cueing']} ({_worst_band(r['vibration'])})"
        for r in rows
        if not r["vibration"]["within_target"]
    ]
    out.append(
        f"* In no octave band above 2 Hz does any channel exceed max({fd.VIBRATION_RATIO:g} × the "
        f"aircraft's, {fd.VIBRATION_FLOOR[0]:g} m/s² or {math.degrees(fd.VIBRATION_FLOOR[3]):g} "
        "°/s): "
        + ("yes." if not shaky else f"NO in {len(shaky)} of {len(rows)}: " + ", ".join(shaky) + ".")
    )
    ok = [r for r in rows if r["cueing"] in ("classical", "mpc")]
    bad = [
        f"{r['aircraft']}/{r['manoeuvre']}/{r['cueing']}"
        for r in ok
        if not (r["completed"] and not r["slack_events"] and r["inside_domain"])
    ]
    out.append(
        "* Every flight completed, without slack, inside D: "
        f"{'yes' if not bad else 'NO: ' + ', '.join(bad)}."
    )
    for ac in sorted({r["aircraft"] for r in rows}):
        by = {(r["manoeuvre"], r["cueing"]): r for r in rows if r["aircraft"] == ac}
        mans = [m for m in mv.NAMES if (m, "classical") in by and (m, "mpc") in by]
        if not mans:
            continue
        cl = sum(specific_force_rmse(by[(m, "classical")]) for m in mans) / len(mans)
        mp = sum(specific_force_rmse(by[(m, "mpc")]) for m in mans) / len(mans)
        per = sum(
            1 - specific_force_rmse(by[(m, "mpc")]) / specific_force_rmse(by[(m, "classical")])
            for m in mans
        ) / len(mans)
        fc = sum(false_cues(by[(m, "classical")]) for m in mans) / len(mans)
        fm = sum(false_cues(by[(m, "mpc")]) for m in mans) / len(mans)
        out.append(
            f"* {ac}: perceived specific-force RMSE (RMS over x, y, z) averaged over the "
            f"manoeuvres: classical {cl:.3f} m/s², mpc {mp:.3f} m/s², {100 * (1 - mp / cl):.1f} % "
            f"lower (mean of the per-manoeuvre reductions {100 * per:.1f} %); mean false-cue "
            f"fraction classical {100 * fc:.2f} %, mpc {100 * fm:.2f} %."
        )
        walls = [r for r in rows if r["aircraft"] == ac and r["cueing"] == "mpc"]
        if walls:
            out.append(realtime_markdown(ac, walls))
    return "\n".join(out) + "\n"


def realtime_markdown(aircraft: str, rows: list[dict]) -> str:
    """Wall time per simulated second of the MPC flights, and the distribution of the MPC's update
    times."""
    slow = max(rows, key=lambda r: r["wall_s"] / r["duration"])
    per_s = {
        k: slow["wall"][k] / slow["duration"] for k in ("aircraft_s", "cueing_s", "closed_loop_s")
    }
    info = [r["cueing_info"] for r in rows]
    updates = sum(i["updates"] for i in info)
    status: dict[str, int] = {}
    for i in info:
        for k, v in i["solver_status"].items():
            status[k] = status.get(k, 0) + v
    mean = sum(i["solve_time_mean_s"] * i["updates"] for i in info) / updates
    return (
        f"* {aircraft}, mpc: slowest flight ({slow['manoeuvre']}) "
        f"{slow['wall_s'] / slow['duration']:.2f} s of wall time per simulated second (aircraft "
        f"{per_s['aircraft_s']:.3f}, cueing {per_s['cueing_s']:.3f}, closed loop "
        f"{per_s['closed_loop_s']:.3f}; one process, {_threads(slow.get('threads', {}))}); MPC "
        f"updates ({updates} in all, period {1e3 * info[0]['period']:.0f} ms, at most "
        f"{info[0]['iteration_limit']} OSQP iterations, no wall-clock limit offline): wall clock "
        f"mean {1e3 * mean:.2f} ms, worst p99 "
        f"{1e3 * max(i['solve_time_p99_s'] for i in info):.1f} ms, max "
        f"{1e3 * max(i['solve_time_max_s'] for i in info):.1f} ms "
        f"({sum(i['updates_over_period'] for i in info)} over the period); CPU time worst p99 "
        f"{1e3 * max(i['update_cpu_p99_s'] for i in info):.1f} ms, max "
        f"{1e3 * max(i['update_cpu_max_s'] for i in info):.1f} ms; iterations worst p99 "
        f"{max(i['iterations_p99'] for i in info):.0f}, max "
        f"{max(i['iterations_max'] for i in info):.0f}; solver status "
        f"{', '.join(f'{k} {v}' for k, v in sorted(status.items()))}; fallbacks to the previous "
        f"plan {sum(i['fallbacks'] for i in info)}."
    )
