"""Runs too long for this machine are refused before they start; the desired motion is built only as
far as it flies."""

import subprocess
import sys

import numpy as np
import pytest

from tensegrity_mj import budget
from tensegrity_mj.errors import TensegrityError
from tensegrity_mj.studies.experiments import run_experiment


def test_the_record_estimate_is_what_a_run_keeps():
    # RunResult's histories, byte for byte per step (a change to them must update the estimate)
    r = run_experiment("elevator", duration=0.01).result
    assert sum(a.nbytes for a in r.arrays().values()) / len(r.t) == budget.RECORD_BYTES_PER_STEP
    assert budget.bytes_per_step() == 2.0 * (604 + 152)


def test_require_fits_names_how_long_a_run_fits():
    budget.require_fits(
        "a flight", 10.0, 1e6, "fly less", available=int(1e7)
    )  # 10 MB of 10 MB: fits
    with pytest.raises(TensegrityError) as info:
        budget.require_fits("a flight", 1e9, 1.5e6, "fly a shorter --duration", available=int(30e9))
    msg = str(info.value)
    assert "\n" not in msg and msg.startswith(
        "a flight of 1e+09 s would need about 1.5e+06 GB (1.5 MB per"
    )
    assert "30 GB are available: at most about 2e+04 s fits; fly a shorter --duration" in msg
    assert budget.available_memory() is None or budget.available_memory() > 0


def test_a_huge_flight_is_refused_in_one_line_before_any_work(tmp_path):
    # a billion seconds of flight (about 1.6e15 bytes of histories) was a MemoryError traceback
    # after minutes
    out = tmp_path / "run.npz"
    r = subprocess.run(
        [
            sys.executable,
            "-m",
            "tensegrity_mj",
            "fly",
            "--manoeuvre",
            "turn",
            "--duration",
            "1e9",
            "-o",
            str(out),
        ],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert r.returncode == 2 and len(r.stderr.strip().splitlines()) == 1, r.stderr
    assert "would need about" in r.stderr and "fly a shorter --duration" in r.stderr
    assert list(tmp_path.iterdir()) == []


def test_simulate_builds_only_the_motion_it_can_fly(tmp_path):
    # the paper's flap motion leaves D after 2.155 s: asked for 1e7 s, the run integrates the
    # aircraft over its first window (4 s) only and stops where the motion leaves D, as the default
    # 3 s run does (it never ended)
    out = tmp_path / "flap.npz"
    r = subprocess.run(
        [
            sys.executable,
            "-m",
            "tensegrity_mj",
            "simulate",
            "flap",
            "--duration",
            "1e7",
            "-o",
            str(out),
        ],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert r.returncode == 0, r.stderr
    assert "STOPPED EARLY (desired motion left the design domain D in Z at t = 2.155 s)" in r.stdout
    assert "2155 steps" in r.stdout


def test_a_motion_that_would_not_fit_is_refused_with_the_way_out(monkeypatch):
    # with 5 MB to spare even the first 4 s window (1.5 MB per simulated second) does not fit: a
    # one-line error before the aircraft is integrated, naming how long a run fits
    monkeypatch.setattr(budget, "available_memory", lambda: int(5e6))
    with pytest.raises(TensegrityError) as info:
        run_experiment("flap", duration=1e7)
    msg = str(info.value)
    assert (
        "desired motion stays inside D for 4 s" in msg
        and "at most about 3 s fits; give a shorter --duration" in msg
    )


def test_windows_end_one_row_past_the_exit_and_match_a_single_pass():
    from tensegrity_mj.flight import aircraft as ac
    from tensegrity_mj.flight.motion import DesiredMotion, sample_while_flyable

    q_g = np.array([5.27, 0.0, 0.0, 0.0, 0.0, 3.46])
    built = []

    def motion_to(seconds):
        built.append(seconds)
        return DesiredMotion(ac.run_scenario("flap", t_end=seconds + 1e-3), q_g)

    leaves = lambda q: next((i for i, z in enumerate(q[:, 5]) if z < q_g[5] - 0.05), None)  # noqa: E731
    t, q, qd, qdd = sample_while_flyable(motion_to, 1e-3, 100.0, leaves, first_window=0.5)
    assert (
        built[:3] == [0.5, 1.0, 2.0] and built[-1] < 100.0
    )  # doubling windows, stopped at the exit
    exit_row = leaves(q)
    assert exit_row == len(t) - 1 and exit_row > 0  # the samples end on the first row outside
    one = DesiredMotion(ac.run_scenario("flap", t_end=built[-1] + 1e-3), q_g).sample(
        1e-3, t_end=built[-1]
    )
    np.testing.assert_array_equal(q, one[1][: len(t)])  # the last window is one plain pass
