"""A tiny run of the benchmark script's functions (no wall-clock assertions) and of `robustness`."""

import json
import subprocess
import sys
from pathlib import Path

import pytest

from tensegrity_mj.cli import main

ROOT = Path(__file__).resolve().parents[1]


@pytest.mark.slow
def test_benchmark_script_quick_prints_one_json_object():
    out = subprocess.run(
        [sys.executable, str(ROOT / "benchmarks" / "run.py"), "--quick"],
        capture_output=True,
        text=True,
        check=True,
        timeout=900,
    )
    res = json.loads(out.stdout)
    for key in (
        "raw_step_us",
        "closed_loop_step_us",
        "closed_loop_vs_bare_ratio",
        "batch_steps_per_s",
        "bare_batch_steps_per_s",
        "batch_vs_bare_ratio",
        "batch_threads",
        "scaling",
        "analytic_realtime_factor",
        "analytic_closed_loop_realtime_factor",
        "analytic_closed_loop_realtime_factor_reference_loop",
        "analytic_closed_loop_realtime_factor_dop853",
        "analytic_reference_s_per_sim_s",
        "bounds_grid_s",
        "bounds_naive_extrapolated_s",
        "analytic_rhs_per_s",
        "wall_ratio_mujoco_over_analytic",
        "active_set_s",
        "continuation_s",
        "warp_device",
        "warp_batch_steps_per_s",
        "warp_n",
        "flight_realtime",
        "workspace_poses_per_s",
        "workspace_ranges_s",
        "tension_distribution_call_us",
        "serve",
        "serve_soak",
    ):
        assert key in res
    import mujoco

    assert (
        res["versions"]["mujoco"] == mujoco.__version__
    )  # the figures name the MuJoCo they were measured with
    assert res["bounds_beta3_rel_diff"] < 1e-12 and res["bounds_sample_max_below_beta3"]


@pytest.mark.slow
def test_robustness_cli(tmp_path, capsys):
    out = tmp_path / "r"
    assert (
        main(
            ["robustness", "--samples", "2", "--duration", "0.1", "--threads", "1", "-o", str(out)]
        )
        == 0
    )
    s = json.loads((out / "robustness.json").read_text())
    assert s["samples"] == 2 and len(s["rows"]) == 2 and s["within_r_all"]
    assert len((out / "robustness.csv").read_text().splitlines()) == 3
    assert (out / "robustness.png").stat().st_size > 1000
    bad = tmp_path / "bad"
    assert main(["robustness", "--samples", "0", "-o", str(bad)]) == 2
    assert "--samples must be an integer >= 1" in capsys.readouterr().err and not bad.exists()
