"""The validation matrix end to end: `validate --engines all --quick` plus a user engine
from --engine-factory."""

import importlib
import json

import numpy as np
import pytest

from tensegrity_mj.cli import main
from tensegrity_mj.plants import ENGINES
from validation.engines import KNOWN
from validation.suite import CASES

INSTALLED = [
    n for n in KNOWN if all(importlib.util.find_spec(p) is not None for p in ENGINES[n].packages)
]


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    out = tmp_path_factory.mktemp("validation")
    code = main(
        [
            "validate",
            "-o",
            str(out),
            "--quick",
            "--engines",
            ",".join(INSTALLED),
            "--engine-factory",
            "tests.validation_factory:analytic_rk4",
        ]
    )
    metrics = json.loads((out / "metrics.json").read_text())
    return out, metrics, code


@pytest.mark.slow
def test_every_engine_runs_every_case_with_thresholds_beside_the_figures(run):
    out, m, code = run
    assert list(m["engines"]) == [*INSTALLED, "user-rk4"]
    for name, e in m["engines"].items():
        assert set(e["verdicts"]) == set(CASES)
        cells = m["matrix"][name]
        for case in CASES:
            cell = cells[case]
            assert {"measured", "threshold", "pass"} <= set(cell)
            assert cell["pass"] == e["verdicts"][case]
        for entry in e["free_response"]["designs"].values():
            for r in entry.values():
                if isinstance(r, dict) and "dt" in r:
                    assert (
                        len(r["threshold"])
                        == len(r["dt"])
                        == len(r["max_err"])
                        == len(r["energy_threshold"])
                    )
    assert code == (0 if m["all_pass"] else 1)
    assert m["all_pass"] == all(all(e["verdicts"].values()) for e in m["engines"].values())


@pytest.mark.slow
def test_every_engine_passes_on_the_papers_design(run):
    _, m, _ = run
    failed = {
        name: [c for c, ok in e["verdicts"].items() if not ok] for name, e in m["engines"].items()
    }
    assert not any(failed.values()), failed


@pytest.mark.slow
def test_report_matrix_figures_and_work_precision(run):
    out, m, _ = run
    report = (out / "report.md").read_text()
    for fig in (
        "free_response_convergence.png",
        "modes_spectrum.png",
        "slack_convergence.png",
        "paper_vs_rigid.png",
        "work_precision.png",
    ):
        assert (out / fig).stat().st_size > 1000 and fig in report
    for name in m["engines"]:
        assert f"| {name} | float" in report  # a matrix row per engine
    import mujoco

    assert (
        f"Measured with mujoco {mujoco.__version__}" in report
    )  # the matrix names the versions it measured
    rows = (out / "work_precision.csv").read_text().splitlines()
    assert rows[0] == "engine,integrator,dt_s,max_pos_err_m,max_ang_err_rad,wall_s_per_sim_s"
    ladder_points = sum(
        len(r["dt"])
        for e in m["engines"].values()
        for r in e["free_response"]["designs"]["paper"].values()
        if isinstance(r, dict) and "dt" in r
    )
    assert len(rows) - 1 == ladder_points
    timings = json.loads((out / "timings.json").read_text())
    assert set(timings["cost_s_per_sim_s"]) == set(m["engines"])
    assert (
        "wall" not in (out / "metrics.json").read_text()
    )  # wall times vary: kept out of the metrics


@pytest.mark.slow
def test_the_error_model_predicts_every_fixed_step_run(run):
    # measured/predicted within the margin (2) for every engine and integrator with a one-step
    # matrix
    _, m, _ = run
    for name, e in m["engines"].items():
        for key, r in e["free_response"]["designs"]["paper"].items():
            if isinstance(r, dict) and r.get("kind"):
                for err, pred, thr in zip(
                    r["max_err"], r["predicted"], r["threshold"], strict=False
                ):
                    assert err <= thr, (name, key)
                    floor = thr / 2 - pred  # threshold = 2 (prediction + floors)
                    if (
                        pred >= 10 * floor
                    ):  # where truncation dominates, the prediction itself holds
                        assert 0.5 <= err / pred <= 2.0, (name, key, err, pred)


@pytest.mark.slow
def test_mujoco_thresholds_would_catch_a_30x_regression(run):
    # the old closed-loop threshold sat 1e4 above its figure; every MuJoCo threshold now sits within
    # 30×
    _, m, _ = run
    for case, cell in m["matrix"]["mujoco"].items():
        assert cell["measured"] > 0 and cell["threshold"] < 30 * cell["measured"], case


@pytest.mark.slow
def test_legacy_top_level_keys_are_mujocos(run):
    _, m, _ = run
    assert m["primary_engine"] == "mujoco"
    for path in (
        "equilibrium.psi_err_rad",
        "equilibrium.z_err_m",
        "free_response.rk4.dt",
        "free_response.rk4.max_pos_err_m",
        "free_response.rk4.max_ang_err_rad",
        "free_response.rk4.order",
        "free_response.euler.order",
        "energy.rel_drift_plant",
        "energy.rel_drift_analytic",
        "modes.analytic_hz",
        "modes.plant_hz",
        "closed_loop.max_pos_err_m",
        "closed_loop.mujoco_max_tracking_error",
        "paper_vs_rigid.active_set",
    ):
        node = m
        for key in path.split("."):
            node = node[key]
    fr = m["free_response"]
    assert abs(fr["rk4"]["order"] - 4) < 0.5 and abs(fr["euler"]["order"] - 1) < 0.3
    s = m["slack"]
    assert all(r["first_slack_tendon"] == s["analytic_first_slack_tendon"] == 8 for r in s["plant"])
    assert m["paper_vs_rigid"]["active_set"]["paper"] == [1, 2, 3, 4, 5, 6]


@pytest.mark.slow
def test_user_engine_from_a_factory_joins_every_case(run):
    _, m, _ = run
    user = m["engines"]["user-rk4"]
    assert user["all_pass"] and user["free_response"]["rk4"]["kind"] == "rk4"
    analytic = np.array(m["engines"]["analytic"]["free_response"]["rk4"]["max_err"])
    assert np.array_equal(
        np.array(user["free_response"]["rk4"]["max_err"]), analytic
    )  # the same plant, the same figures
    assert (
        m["engines"]["analytic"]["closed_loop"]["integrator"] == "rk4"
    )  # the fast path against the dop853 reference


@pytest.mark.slow
def test_bad_engine_options_are_one_line_errors(tmp_path, capsys):
    for args, text in (
        (["--engines", "bullet"], "unknown engine 'bullet'"),
        (["--engines", "mujoco,mujoco"], "twice"),
        (["--engine-factory", "nomodule"], "module:function"),
        (["--engine-factory", "tests.validation_factory:nothing"], "cannot load it"),
    ):
        assert main(["validate", "-o", str(tmp_path / "v"), "--quick", *args]) == 2
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and text in err[0], err
    assert not (tmp_path / "v" / "metrics.json").exists()


def test_unwritable_output_is_a_one_line_error(tmp_path, capsys):
    target = tmp_path / "file"
    target.write_text("x")
    assert main(["validate", "-o", str(target / "sub"), "--quick"]) == 2
    assert "cannot create the folder" in capsys.readouterr().err
