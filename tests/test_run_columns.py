"""Readable run data: named columns with units in the CSV and beside every npz array, one table for
both."""

import csv
import json

import numpy as np
import pytest

from tensegrity_mj.cli import main
from tensegrity_mj.outputs.columns import (
    RUN_EXTRAS,
    SUMMARY_UNITS,
    csv_header,
    run_columns,
    unit_of,
)
from tensegrity_mj.outputs.inputs import load_run, load_run_csv
from tensegrity_mj.outputs.runfile import save_run
from tensegrity_mj.studies.experiments import run_experiment


@pytest.fixture(scope="module")
def saved(tmp_path_factory):
    out = tmp_path_factory.mktemp("runs")
    exp = run_experiment("elevator", duration=0.05, active=(1, 2, 3, 4, 5, 7))
    save_run(exp, out / "run.npz")
    save_run(exp, out / "run.csv", out / "run.json")
    return exp, out


def test_csv_and_npz_column_names_round_trip(saved):
    exp, out = saved
    data, summary = load_run(out / "run.npz")
    with open(out / "run.csv", newline="") as fh:
        rows = list(csv.reader(line for line in fh if not line.startswith("#")))
    header, values = rows[0], np.array(rows[1:], dtype=float)
    npz_names = [str(c) for key in run_columns(exp.active) for c in data[f"columns_{key}"]]
    assert header == npz_names == csv_header(exp.active)
    assert load_run_csv(out / "run.csv")[0] == header
    # requested tensions are named for the active tendons, 7 included
    assert list(data["columns_requested_tensions"])[-1] == "requested_tension_7 [N]"
    for key, (cols, _) in RUN_EXTRAS.items():
        assert list(data[f"columns_{key}"]) == cols
    # the values too, bit for bit: 17 significant digits round-trip an IEEE double
    col = 0
    for key, cols in run_columns(exp.active).items():
        block = np.asarray(data[key], dtype=float).reshape(len(data["t"]), -1)
        np.testing.assert_array_equal(values[:, col : col + len(cols)], block)
        col += len(cols)
    assert values.shape == (len(exp.result.t), col)


def test_every_column_carries_its_unit():
    for key, cols in run_columns().items():
        for c in cols:
            assert unit_of(c) or key == "slack", c
    assert unit_of("psi_ddot [rad/s^2]") == "rad/s^2" and unit_of("slack_3") == ""


def test_summary_numbers_have_units(saved):
    _, out = saved
    summary = json.loads((out / "run.json").read_text())
    assert summary["units"] == SUMMARY_UNITS

    def numeric_keys(d, prefix=""):
        for k, v in d.items():
            if isinstance(v, dict):
                yield from numeric_keys(v, f"{prefix}{k}.")
            elif isinstance(v, (int, float)) and not isinstance(v, bool) or v is None:
                yield f"{prefix}{k}"

    skip = (
        "provenance",
        "units",
        "design",
        "rms_accel_error",
        "peak_desired_accel",
        "rms_accel_error_relative",
    )
    for key in numeric_keys({k: v for k, v in summary.items() if k not in skip}):
        assert key in SUMMARY_UNITS or key.endswith("_deg") or key == "stop_reason", key


def test_inspect_lists_arrays_shapes_and_units(saved, capsys):
    _, out = saved
    assert main(["inspect", str(out / "run.npz"), "--json"]) == 0
    info = json.loads(capsys.readouterr().out)
    assert info["arrays"]["q"]["shape"][1] == 6
    assert info["arrays"]["tensions"]["columns"][0] == "tension_1 [N]"
    assert info["units"]["min_tension"] == "N"
    assert main(["inspect", str(out / "run.npz")]) == 0
    text = capsys.readouterr().out
    assert "rest_lengths (" in text and "rest_length_12 [m]" in text
    assert main(["inspect", str(out / "run.csv")]) == 0
    assert "t [s], psi [rad]" in capsys.readouterr().out


@pytest.mark.slow
def test_simulate_writes_csv_and_refuses_other_suffixes(tmp_path, capsys):
    assert main(["simulate", "throttle", "--duration", "0.02", "-o", str(tmp_path / "r.csv")]) == 0
    names, table = load_run_csv(tmp_path / "r.csv")
    assert names[:2] == ["t [s]", "psi [rad]"] and table.shape == (21, len(names))
    assert main(["simulate", "throttle", "--duration", "0.02", "-o", str(tmp_path / "r.txt")]) == 2
    assert "must end in .npz" in capsys.readouterr().err
    assert not (tmp_path / "r.txt").exists()
