"""Writing a flown run: its histories as npz (arrays with their column names) or CSV, and its
summary.

Both formats take their column names and units from :mod:`.columns`. The npz holds each
array ``X`` of the run with ``columns_X`` (its column names) beside it, plus ``active``,
``q_g`` and ``summary_json`` (the summary with provenance and a ``units`` table). The CSV
starts with ``#`` comment lines (the provenance and the summary as JSON), then one header row
of names with units and one row per control step, numbers written with 17 significant
digits (they read back bit for bit); slack flags are 0 or 1. Read it with
:func:`~tensegrity_mj.outputs.inputs.load_run_csv` or ``pandas.read_csv(path, comment="#")``.
"""

from __future__ import annotations

import csv
import json
from pathlib import Path

import numpy as np

from ..errors import TensegrityError
from ..io import atomic_path, write_text_atomic
from ..provenance import provenance
from .columns import RUN_EXTRAS, SUMMARY_UNITS, run_columns

RUN_SUFFIXES = (".npz", ".csv")


def run_summary(exp, command=None) -> dict:
    """The run's summary with its provenance and the units of its numbers."""
    from ..studies.experiments import summarize

    summary = summarize(exp)
    summary["provenance"] = provenance(exp.design, command)
    summary["units"] = SUMMARY_UNITS
    return summary


def _table(result, active) -> tuple[list[str], np.ndarray]:
    """(column names, matrix) of every per-step array of ``result``, in :func:`run_columns`
    order."""
    names, blocks = [], []
    for key, cols in run_columns(active).items():
        a = np.asarray(getattr(result, key), dtype=float).reshape(len(result.t), -1)
        if a.shape[1] != len(cols):
            raise TensegrityError(f"run array {key} has {a.shape[1]} columns, expected {len(cols)}")
        names += cols
        blocks.append(a)
    return names, np.concatenate(blocks, axis=1)


def write_npz(exp, path, summary: dict) -> Path:
    """The run as npz: every per-step array, its ``columns_<name>``, ``active``, ``q_g``,
    ``summary_json``."""
    r = exp.result
    arrays = {}
    for key, cols in run_columns(exp.active).items():
        arrays[key] = getattr(r, key)
        arrays[f"columns_{key}"] = np.array(cols)
    arrays["active"], arrays["q_g"] = np.array(exp.active), np.asarray(exp.q_g)
    for key, (cols, _) in RUN_EXTRAS.items():
        arrays[f"columns_{key}"] = np.array(cols)
    # six or twelve active tendons
    arrays["columns_active"] = np.array([f"active_{i}" for i in range(1, len(exp.active) + 1)])
    with atomic_path(path) as tmp:
        with open(tmp, "wb") as fh:
            np.savez_compressed(fh, **arrays, summary_json=np.array(json.dumps(summary)))
    return Path(path)


def write_csv(exp, path, summary: dict) -> Path:
    """The run as CSV: ``#`` lines (provenance, summary), a header of names with units, one row per
    step."""
    names, table = _table(exp.result, exp.active)
    with atomic_path(path) as tmp:
        with open(tmp, "w", newline="") as fh:
            fh.write(
                f"# tensegrity-mj run of {exp.name}; columns: "
                "name [unit]; slack_n: 1 if tendon n is slack\n"
            )
            fh.write(f"# provenance: {json.dumps(summary['provenance'], sort_keys=True)}\n")
            fh.write(
                "# summary: "
                f"{json.dumps({k: v for k, v in summary.items() if k != 'provenance'})}\n"
            )
            csv.writer(fh, lineterminator="\n").writerow(names)
            np.savetxt(fh, table, fmt="%.17g", delimiter=",")
    return Path(path)


def save_run(exp, path, summary_path=None, command=None) -> dict:
    """Write ``exp``'s histories to ``path`` (.npz or .csv) and, if given, its summary JSON; returns
    the summary."""
    suffix = Path(path).suffix.lower()
    if suffix not in RUN_SUFFIXES:
        raise TensegrityError(f"run output {str(path)!r} must end in .npz or .csv")
    summary = run_summary(exp, command)
    (write_npz if suffix == ".npz" else write_csv)(exp, path, summary)
    if summary_path is not None:
        write_text_atomic(summary_path, json.dumps(summary, indent=2) + "\n")
    return summary
