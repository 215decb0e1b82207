"""The reference dataset for engines outside Python, and `score`: a MuJoCo run exported as CSV
scores as in-process."""

import csv
import json

import numpy as np
import pytest

from tensegrity_mj.cli import main
from tensegrity_mj.model.design import Design
from tensegrity_mj.model.mjcf import q_from_qpos
from tensegrity_mj.plants import make_plant
from validation import thresholds as th
from validation.cases import PERTURBATION, PERTURBATION_RATE, Context
from validation.error_model import predict_free_response
from validation.harness import errors, free_response
from validation.reference_data import COLUMNS, DATA_CASES, compute_case


@pytest.fixture(scope="module")
def data(tmp_path_factory):
    out = tmp_path_factory.mktemp("refdata")
    assert main(["reference-data", "-o", str(out)]) == 0
    return out


def _rows(path):
    with open(path, newline="") as fh:
        rows = list(csv.reader(fh))
    return rows[0], np.array([[float(x) for x in r] for r in rows[1:]])


@pytest.mark.slow
def test_every_case_has_its_files_with_named_columns_and_units(data):
    assert {p.name for p in data.iterdir()} >= {
        "design.json",
        "model.xml",
        "README.md",
        "cases.json",
        *DATA_CASES,
    }
    readme = (data / "README.md").read_text()
    for words in (
        "Inertial frame e",
        "Cabin frame s",
        "3-1-2 Euler angles",
        "quaternion",
        "Scoring",
    ):
        assert words in readme
    assert json.loads((data / "cases.json").read_text()).keys() == DATA_CASES.keys()
    for name, spec in DATA_CASES.items():
        header, values = _rows(data / name / "reference.csv")
        assert tuple(header) == COLUMNS and header[1] == "psi [rad]" and header[-1] == "T12 [N]"
        assert len(values) == (
            1 if name == "equilibrium" else round(spec.duration / spec.sample) + 1
        )
        assert np.all(values[:, 13:] >= 0)  # tensions pull only
        rest_header, rest = _rows(data / name / "rest_lengths.csv")
        assert rest_header[1] == "rest_length1 [m]" and rest.shape[1] == 25
        state = json.loads((data / name / "initial_state.json").read_text())
        q = np.array(list(state["q"].values()))
        np.testing.assert_array_equal(values[0, 1:7], q)
        # the MuJoCo qpos given there is the same pose (quaternion ↔ 3-1-2 angles: a few ulp of |ψ|)
        assert np.abs(q_from_qpos(np.array(state["mujoco_qpos"])) - q).max() < 1e-14
    _, elevator_rest = _rows(data / "elevator" / "rest_lengths.csv")
    assert len(elevator_rest) == len(
        _rows(data / "elevator" / "reference.csv")[1]
    )  # a schedule row per period


@pytest.mark.slow
def test_reference_csv_is_the_in_memory_reference_to_the_last_bit(data):
    mem = compute_case(Design.paper(), "free_response")
    _, values = _rows(data / "free_response" / "reference.csv")
    np.testing.assert_array_equal(values[:, 1:7], mem["q"])
    np.testing.assert_array_equal(values[:, 7:13], mem["qd"])


def _write_run(path, resp):
    cols = [
        f"{c} [{u}]"
        for c, u in zip(
            ("psi", "phi", "theta", "X", "Y", "Z"), ("rad",) * 3 + ("m",) * 3, strict=False
        )
    ]
    lines = [",".join(["t [s]", *cols, *(f"{c.split()[0]}_dot" for c in cols)])]
    lines += [
        ",".join(repr(float(x)) for x in (t, *q, *qd))
        for t, q, qd in zip(resp.t, resp.q, resp.qd, strict=False)
    ]
    path.write_text("\n".join(lines) + "\n")


@pytest.mark.slow
def test_a_mujoco_run_exported_as_csv_scores_as_in_process(data, tmp_path, capsys):
    d = Design.paper()
    ctx = Context({"paper": d}, quick=False)
    lin = ctx.linearisation("paper")
    plant = make_plant("mujoco", d, dt=1e-3, integrator="rk4")
    resp = free_response(plant, lin.q_g + PERTURBATION, PERTURBATION_RATE, 2.0, 0.02)
    pos, ang = errors(
        resp, ctx.free_reference("paper", 2.0, 0.02)
    )  # what the free-response case measures
    pred = predict_free_response(lin, "rk4", 1e-3, PERTURBATION, PERTURBATION_RATE, 2.0, 0.02)
    run = tmp_path / "mujoco_rk4.csv"
    _write_run(run, resp)
    code = main(
        [
            "score",
            str(run),
            "--case",
            "free_response",
            "--data",
            str(data),
            "--kind",
            "rk4",
            "--dt",
            "0.001",
            "--json",
        ]
    )
    out = json.loads(capsys.readouterr().out)
    assert code == 0 and out["pass"] and out["rows_scored"] == 101
    assert (
        out["max_pos_err_m"] == pos and out["max_ang_err_rad"] == ang
    )  # the same numbers, bit for bit
    assert out["predicted"] == pytest.approx(pred.max_err, rel=1e-12)
    assert out["threshold"] == pytest.approx(
        th.free_response(pred.max_err, "float64", ctx.scale("paper"), 2000), rel=1e-12
    )
    # the energy: the analytic formula on MuJoCo's states drifts like MuJoCo's own (12-digit MJCF:
    # 1e-11)
    assert abs(out["energy_rel_drift"] - _mujoco_energy_drift(d, lin)) < 1e-11


def _mujoco_energy_drift(d, lin):
    plant = make_plant("mujoco", d, dt=1e-3, integrator="rk4")
    resp = free_response(plant, lin.q_g + PERTURBATION, PERTURBATION_RATE, 2.0, 0.02, energy=True)
    return float(np.abs(resp.energy - resp.energy[0]).max() / abs(resp.energy[0]))


@pytest.mark.slow
def test_a_slack_run_scores_its_first_slack_event(data, tmp_path, capsys):
    d = Design.paper()
    lin = Context({"paper": d}, quick=True).linearisation("paper")
    plant = make_plant("pybullet", d, dt=1e-3)
    resp = free_response(plant, lin.q_g, np.array([0.0, 0, 0, 2.0, 0, 0]), 1.0, 1e-3)
    run = tmp_path / "bullet_slack.csv"
    _write_run(run, resp)
    assert (
        main(
            [
                "score",
                str(run),
                "--case",
                "slack",
                "--data",
                str(data),
                "--kind",
                "symplectic_euler",
                "--dt",
                "0.001",
                "--json",
            ]
        )
        == 0
    )
    out = json.loads(capsys.readouterr().out)
    assert (
        out["first_slack_tendon"] == out["analytic_first_slack_tendon"] == 8 and out["slack_pass"]
    )


@pytest.mark.slow
def test_score_without_a_dataset_computes_the_papers_reference(tmp_path, capsys):
    d = Design.paper()
    ref = compute_case(d, "equilibrium")
    run = tmp_path / "rest.csv"
    run.write_text(
        "t,psi,phi,theta,X,Y,Z\n0.0," + ",".join(repr(float(x)) for x in ref["q"][0]) + "\n"
    )
    assert main(["score", str(run), "--case", "equilibrium"]) == 0
    assert "error_pass                   True" in capsys.readouterr().out


@pytest.mark.parametrize(
    "content, text",
    [
        ("t,psi,phi\n0,1,2\n", "lacks the column(s) theta, X, Y, Z"),
        ("t,psi,phi,theta,X,Y,Z\n0.005,1,2,3,4,5,6\n", "no row at t = 0"),
        ("t,psi,phi,theta,X,Y,Z\n0,1,2,x,4,5,6\n", "must be a number"),
        ("t,psi,phi,theta,X,Y,Z\n0,1,2,nan,4,5,6\n", "non-finite"),
        ("t,psi\n", "no data rows"),
    ],
)
def test_bad_trajectories_are_one_line_errors(tmp_path, capsys, content, text):
    run = tmp_path / "bad.csv"
    run.write_text(content)
    assert main(["score", str(run), "--case", "free_response"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and text in err[0], err


def test_unknown_case_and_missing_dataset_are_one_line_errors(tmp_path, capsys):
    run = tmp_path / "r.csv"
    run.write_text("t,psi,phi,theta,X,Y,Z\n0,1,2,3,4,5,6\n")
    assert main(["score", str(run), "--case", "bogus"]) == 2
    assert "unknown case 'bogus'" in capsys.readouterr().err
    assert main(["score", str(run), "--case", "equilibrium", "--data", str(tmp_path / "none")]) == 2
    assert "is not a reference dataset" in capsys.readouterr().err


def test_a_trajectory_that_stops_early_fails_the_case(tmp_path, capsys):
    # the reference's own first 19 of 101 rows: every metric on them is perfect, yet the rest of the
    # case was never flown, so the verdict fails (exit 1) and says why; the whole reference passes
    from validation.harness import Response

    ref = compute_case(Design.paper(), "free_response")
    for rows, code in ((19, 1), (len(ref["t"]), 0)):
        run = tmp_path / f"first_{rows}.csv"
        _write_run(run, Response(ref["t"][:rows], ref["q"][:rows], ref["qd"][:rows]))
        assert (
            main(
                [
                    "score",
                    str(run),
                    "--case",
                    "free_response",
                    "--kind",
                    "rk4",
                    "--dt",
                    "0.001",
                    "--json",
                ]
            )
            == code
        )
        out = json.loads(capsys.readouterr().out)
        assert out["rows_scored"] == rows and out["rows_expected"] == 101
        assert out["covers_case_pass"] is (rows == 101) and out["pass"] is (rows == 101)


def test_a_binary_file_is_a_one_line_error(tmp_path, capsys):
    run = tmp_path / "run.npz"
    np.savez_compressed(run, q=np.zeros((3, 6)))
    assert main(["score", str(run), "--case", "free_response"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "is not a CSV text file" in err[0], err
