"""The design sweep: range parsing, one-line errors, and Dask results equal to the local executor's
bit for bit."""

import json

import numpy as np
import pytest

from tensegrity_mj.cli import main
from tensegrity_mj.errors import TensegrityError
from tensegrity_mj.studies import sweep as sw


def test_parse_range():
    assert np.array_equal(sw.parse_range("30:90:3", "--alpha"), [30.0, 60.0, 90.0])
    assert np.array_equal(sw.parse_range("60", "--alpha"), [60.0])


@pytest.mark.parametrize(
    "text, match",
    [
        ("30:90", "--alpha must be START:STOP:N"),
        ("30:90:0", "N must be an integer >= 1"),
        ("a:b:3", "--alpha must be"),
        ("30:90:x", "N must be an integer"),
        ("30:90:1", "N = 1 needs START == STOP"),
    ],
)
def test_bad_ranges_name_the_parameter(text, match):
    with pytest.raises(TensegrityError, match=match):
        sw.parse_range(text, "--alpha")


@pytest.mark.parametrize(
    "args, match",
    [
        (["--alpha", "30:90", "--delta", "60"], "--alpha must be START:STOP:N"),
        (["--alpha", "60", "--delta", "40:60:0"], "--delta: N must be"),
        (["--alpha", "60", "--delta", "60", "--executor", "spark"], "--executor must be one of"),
        (["--alpha", "60", "--delta", "60", "--workers", "0"], "--workers must be"),
    ],
)
def test_cli_bad_input_exit_2_and_no_files(tmp_path, capsys, args, match):
    out = tmp_path / "out"
    assert main(["sweep", *args, "-o", str(out)]) == 2
    err = capsys.readouterr().err
    assert match in err and err.count("\n") == 1
    assert not out.exists() or not any(out.iterdir())


@pytest.mark.slow
def test_unreachable_scheduler_is_a_one_line_error(tmp_path, capsys):
    pytest.importorskip("distributed")
    out = tmp_path / "out"
    assert (
        main(
            [
                "sweep",
                "--alpha",
                "60",
                "--delta",
                "60",
                "--executor",
                "dask",
                "--scheduler",
                "tcp://127.0.0.1:9",
                "-o",
                str(out),
            ]
        )
        == 2
    )
    assert "--scheduler 'tcp://127.0.0.1:9' is unreachable" in capsys.readouterr().err
    assert not out.exists() or not any(out.iterdir())


POINTS = sw.grid_points([25.0, 60.0, 75.0], [60.0, 45.0])  # 25 deg is infeasible (recorded reason)


@pytest.fixture(scope="module")
def local_rows():
    return sw.run_points(POINTS, "local", workers=2)


@pytest.mark.slow
def test_local_rows_are_sensible(local_rows):
    rows = {(r["alpha_deg"], r["delta_deg"]): r for r in local_rows}
    assert (
        not rows[(25.0, 60.0)]["feasible"] and "alpha must lie in" in rows[(25.0, 60.0)]["reason"]
    )
    paper = rows[(60.0, 60.0)]
    assert paper["feasible"] and paper["mass_ok"] and paper["max_mass"] > 140
    assert paper["active_set"] and paper["sigma_min"] > 0 and paper["clearance_q0"] > 0.1
    assert [(r["alpha_deg"], r["delta_deg"]) for r in local_rows] == [
        (p.alpha_deg, p.delta_deg) for p in POINTS
    ]


def _strip(rows):
    return [{k: v for k, v in r.items() if k != "seconds"} for r in rows]


@pytest.mark.slow
def test_dask_equals_local_bit_for_bit(local_rows):
    distributed = pytest.importorskip("distributed")
    with (
        distributed.LocalCluster(
            n_workers=2,
            threads_per_worker=1,
            processes=True,
            host="127.0.0.1",
            dashboard_address=None,
        ) as cluster,
        distributed.Client(cluster) as client,
    ):
        rows = sw.run_points(POINTS, "dask", client=client)
        # and through --scheduler, as the CLI does
        rows2 = sw.run_points(POINTS[:2], "dask", scheduler=cluster.scheduler_address)
    assert json.dumps(_strip(rows)) == json.dumps(_strip(local_rows))
    assert json.dumps(_strip(rows2)) == json.dumps(_strip(local_rows[:2]))


@pytest.mark.slow
def test_cli_sweep_writes_table_and_maps(tmp_path):
    out = tmp_path / "s"
    assert (
        main(["sweep", "--alpha", "50:70:2", "--delta", "60", "--workers", "1", "-o", str(out)])
        == 0
    )
    lines = (out / "sweep.csv").read_text().splitlines()
    assert len(lines) == 3 and lines[0].startswith("alpha_deg,delta_deg")
    assert (out / "sweep_maps.png").stat().st_size > 1000
