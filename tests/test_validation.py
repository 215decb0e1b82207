"""The validation suite's quick subset (paper design): MuJoCo against the analytic model."""

import json

import pytest

from tensegrity_mj.cli import main
from validation import cases


@pytest.fixture(scope="module")
def quick(tmp_path_factory):
    out = tmp_path_factory.mktemp("validation")
    assert main(["validate", "-o", str(out), "--quick"]) == 0
    return out, json.loads((out / "metrics.json").read_text())


def test_report_and_metrics_exist_with_the_documented_keys(quick):
    out, m = quick
    report = (out / "report.md").read_text()
    for fig in ("free_response_convergence.png", "modes_spectrum.png", "slack_convergence.png", "paper_vs_rigid.png"):
        assert (out / fig).stat().st_size > 1000 and fig in report
    for path in ("equilibrium.psi_err_rad", "equilibrium.z_err_m", "free_response.rk4.dt", "free_response.rk4.max_pos_err_m",
                 "free_response.rk4.max_ang_err_rad", "free_response.rk4.order", "free_response.euler.order",
                 "energy.rel_drift_mujoco", "energy.rel_drift_analytic", "modes.analytic_hz", "modes.mujoco_hz",
                 "closed_loop.max_pos_err_m", "closed_loop.max_ang_err_rad", "paper_vs_rigid"):
        node = m
        for key in path.split("."):
            node = node[key]
    assert m["all_pass"], m["verdicts"]


def test_equilibrium_agrees(quick):
    # both are Newton solutions to ~1e-9 of the load; the keyframe carries 12 digits
    _, m = quick
    assert m["equilibrium"]["psi_err_rad"] < 1e-8 and m["equilibrium"]["z_err_m"] < 1e-8


def test_convergence_orders_and_finest_error(quick):
    _, m = quick
    fr = m["free_response"]
    assert abs(fr["rk4"]["order"] - 4) < 0.5  # RK4 is 4th order
    assert abs(fr["euler"]["order"] - 1) < 0.3 and abs(fr["implicitfast"]["order"] - 1) < 0.3
    # RK4 error ∝ dt⁴: halving dt from 1 ms must cut it by 2⁴ = 16 (±50 % for the constant)
    rk4 = fr["rk4"]
    i = rk4["dt"].index(1e-3)
    assert 8 < rk4["max_pos_err_m"][i - 1] / rk4["max_pos_err_m"][i] < 24
    assert fr["finest_rk4_error"] < 1e-8


def test_energy_modes_slack_closed_loop(quick):
    _, m = quick
    assert m["energy"]["rel_drift_analytic"] < 1e-10 and m["energy"]["rel_drift_mujoco"] < 1e-8
    assert len(m["modes"]["mujoco_hz"]) == 6
    assert max(abs(a - b) / a for a, b in zip(m["modes"]["analytic_hz"], m["modes"]["mujoco_hz"])) < 5e-3
    s = m["slack"]
    assert all(r["first_slack_tendon"] == s["analytic_first_slack_tendon"] for r in s["mujoco"])
    assert all(abs(r["first_slack_time"] - s["analytic_first_slack_time"]) <= r["dt"] for r in s["mujoco"])
    assert m["closed_loop"]["max_pos_err_m"] < 1e-8
    assert m["paper_vs_rigid"]["active_set"]["paper"] == [1, 2, 3, 4, 5, 6]


def test_another_plant_plugs_into_the_harness():
    # the analytic plant stands in for "another engine": the equilibrium case runs on it unchanged
    from tensegrity_mj.model.design import Design
    from tensegrity_mj.plants.analytic_plant import AnalyticPlant

    r = cases.equilibrium_case({"paper": Design.paper()}, lambda d, dt, integ: AnalyticPlant(d, dt=dt))
    assert r["pass"] and r["z_err_m"] < 1e-12


def test_unwritable_output_is_a_one_line_error(tmp_path, capsys):
    target = tmp_path / "file"
    target.write_text("x")
    assert main(["validate", "-o", str(target / "sub"), "--quick"]) == 2
    assert "cannot create the folder" in capsys.readouterr().err
