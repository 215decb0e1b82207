"""`trim`, `simulate`, `statics`, `continuation`, `bounds` from the command line."""

import json
import subprocess
import sys

import numpy as np
import pytest


def run_cli(*args):
    return subprocess.run(
        [sys.executable, "-m", "tensegrity_mj", *args], capture_output=True, text=True
    )


@pytest.mark.slow
def test_trim_json_reproduces_the_papers_trim():
    r = run_cli("trim", "--altitude", "3000", "--speed", "86.4", "--json")
    out = json.loads(r.stdout)
    # printed −1.34° and 1479 N: rounding half-units 0.005° and 0.5 N
    assert out["delta_e_deg"] == pytest.approx(-1.34, abs=0.005)
    assert out["thrust"] == pytest.approx(1479.0, abs=0.5)


@pytest.mark.slow
def test_simulate_writes_npz_summary_and_plots(tmp_path):
    npz, js, plots = tmp_path / "run.npz", tmp_path / "s.json", tmp_path / "plots"
    r = run_cli(
        "simulate",
        "throttle",
        "--duration",
        "0.6",
        "-o",
        str(npz),
        "--summary-json",
        str(js),
        "--plot",
        str(plots),
    )
    assert r.returncode == 0, r.stderr
    s = json.loads(js.read_text())
    for key in (
        "max_tracking_error",
        "guarantee_holds",
        "rms_accel_error",
        "peak_desired_accel",
        "min_tension",
        "slack_events",
        "min_bar_distance",
        "left_domain_at",
        "duration",
    ):
        assert key in s
    assert s["duration"] == pytest.approx(0.6) and s["left_domain_at"] is None
    data = np.load(npz)
    assert data["q"].shape == (601, 6) and data["tensions"].shape == (601, 12)
    assert sorted(p.name for p in plots.iterdir()) == [
        "throttle_accelerations.png",
        "throttle_controls.png",
        "throttle_forces.png",
    ]
    assert json.loads(str(data["summary_json"]))["provenance"]["mujoco_version"]


@pytest.mark.slow
@pytest.mark.parametrize(
    "args,message",
    [
        (["simulate", "loop", "-o", "x.npz"], "invalid choice"),
        (["simulate", "elevator", "-o", "x.npz", "--active", "1,2,3"], "six"),
        (["simulate", "elevator", "-o", "x.npz", "--active", "1,2,3,4,5,x"], "six comma-separated"),
        (["simulate", "elevator", "-o", "x.txt"], "must end in .npz"),
        (
            ["simulate", "elevator", "-o", "x.npz", "--duration", "-1"],
            "--duration must be positive",
        ),
        (
            ["simulate", "elevator", "-o", "x.npz", "--backend", "mujoco", "--model", "paper"],
            "rigid structure only",
        ),
        (["trim", "--altitude", "50000", "--speed", "80"], "altitude"),
        (["trim", "--altitude", "1000", "--speed", "10"], "trim"),
        (["statics", "--mass", "5000"], "cannot be carried"),
        (["continuation", "-o", "f.pdf"], "must end in .png"),
    ],
)
def test_bad_input_exit_2_one_line(tmp_path, args, message):
    r = subprocess.run(
        [sys.executable, "-m", "tensegrity_mj", *args], capture_output=True, text=True, cwd=tmp_path
    )
    assert r.returncode == 2, r.stderr
    assert r.stderr.count("\n") == 1 and message in r.stderr and "Traceback" not in r.stderr
    assert list(tmp_path.iterdir()) == []


@pytest.mark.slow
def test_statics_json_keys():
    r = run_cli("statics", "--model", "paper", "--json")
    out = json.loads(r.stdout)
    for key in (
        "psi_deg",
        "z",
        "tensions",
        "rest_lengths",
        "min_bar_distance",
        "stiffness_eigenvalues",
        "stable",
        "active_tendons",
        "active_sigma_min",
    ):
        assert key in out
    assert len(out["tensions"]) == 12 and len(out["stiffness_eigenvalues"]) == 6
    assert out["psi_deg"] == pytest.approx(302.2, abs=0.05) and out["z"] == pytest.approx(
        3.46, abs=0.005
    )
    assert out["active_tendons"] == [1, 2, 3, 4, 5, 6]


@pytest.mark.slow
def test_bounds_json_reports_both_variants_next_to_the_paper():
    out = json.loads(run_cli("bounds", "--json").stdout)
    assert set(out) == {"paper_eq52", "rigid", "paper"}
    assert (
        out["paper"]["paper_values_are_valid_bounds"]
        and not out["rigid"]["paper_values_are_valid_bounds"]
    )
