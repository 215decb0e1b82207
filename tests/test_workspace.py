"""The workspace (tensegrity_mj.workspace) against an independent per-pose check.

The independent check shares nothing with the workspace's maths but the Design: tendon
lengths and nodes from the MuJoCo side's geometry (tensegrity_mj.model.geometry), A by central
differences of those lengths, bar distances by the analytic model's own segment routine, the
tensions by scipy's HiGHS LP (all twelve) or by the direct solve with the passive tensions
fixed by the tendon law (the paper's six). Designs beyond the paper's, tighter bounds, an
acceleration envelope.
"""

from __future__ import annotations

import itertools
import json
import math

import numpy as np
import pytest
from scipy.optimize import linprog

import tensegrity_mj.workspace as ws
from analytic.dynamics import AnalyticModel
from analytic.statics import equilibrium, segment_distance_sq
from tensegrity_mj.cli import main
from tensegrity_mj.model.design import Design
from tensegrity_mj.model.geometry import BARS, tendon_lengths, world_nodes

#: beyond the paper's: other angles, bars, base, stiffness, pretension and mass
DESIGNS = {
    "paper": Design.paper(),
    "a50-d55": Design.from_degrees(50, 55, mass=110, bar_length=4.6, base_side=3.1),
    "a55-d50-long": Design.from_degrees(
        55, 50, bar_length=6.0, base_side=4.0, mass=200, pretension=3000, stiffness=8000
    ),
}
#: central differences of lengths at h = 1e-6: truncation h² l''' ~ 1e-12, rounding ε l / h ~ 1e-9
FD_STEP = 1e-6


def independent_jacobian(design, q) -> np.ndarray:
    A = np.empty((6, 12))
    for m in range(6):
        dq = np.zeros(6)
        dq[m] = FD_STEP
        A[m] = (tendon_lengths(design, q + dq) - tendon_lengths(design, q - dq)) / (2 * FD_STEP)
    return A


def independent_clearance(design, q) -> float:
    nodes = world_nodes(design, q)
    ends = [(nodes[a], nodes[b]) for a, b in BARS]
    return min(
        math.sqrt(float(segment_distance_sq(*ends[i], *ends[j])[0]))
        for i, j in itertools.combinations(range(6), 2)
    )


def required(design, q, corner=None) -> np.ndarray:
    """−Ĝ − M(q) q̈ with q̈_rot = Ω⁻¹α (at rest), from the analytic mass matrix (not Ωᵀ J α)."""
    from analytic.dynamics import omega_matrix

    corner = np.zeros(6) if corner is None else corner
    qdd = np.concatenate([np.linalg.solve(omega_matrix(q), corner[:3]), corner[3:]])
    w = -AnalyticModel(design).mass_matrix(q) @ qdd
    w[5] -= design.mass * design.gravity
    return w


def lp_feasible(design, settings, q, corners=(None,)) -> bool:
    if independent_clearance(design, q) < settings.clearance:
        return False
    A = independent_jacobian(design, q)
    return all(
        linprog(
            np.zeros(12),
            A_eq=A,
            b_eq=required(design, q, c),
            bounds=[(settings.t_min, settings.t_max)] * 12,
            method="highs",
        ).status
        == 0
        for c in corners
    )


def direct_six_code(design, settings, q) -> int:
    """The paper's six: diagonals' tensions by the tendon law, saddles by the direct solve."""
    if independent_clearance(design, q) < settings.clearance:
        return ws.CLEARANCE
    A, lengths = independent_jacobian(design, q), tendon_lengths(design, q)
    rest = design.prestress.rest_lengths[6:]
    t_pas = np.maximum(design.stiffness / rest * (lengths[6:] - rest), 0.0)
    if (t_pas < settings.t_min).any():
        return ws.FLOOR
    if (t_pas > settings.t_max).any():
        return ws.CEILING
    t_act = np.linalg.solve(A[:, :6], required(design, q) - A[:, 6:] @ t_pas)
    below, above = (t_act < settings.t_min).any(), (t_act > settings.t_max).any()
    return {
        (False, False): ws.FEASIBLE,
        (True, False): ws.FLOOR,
        (False, True): ws.CEILING,
        (True, True): ws.FLOOR_AND_CEILING,
    }[(bool(below), bool(above))]


def _random_poses(q_g, n, half, seed):
    rng = np.random.default_rng(seed)
    return q_g + rng.uniform(-1.0, 1.0, (n, 6)) * np.asarray(half)


@pytest.mark.parametrize("name", list(DESIGNS))
def test_all_twelve_feasible_exactly_where_the_independent_lp_is(name):
    d = DESIGNS[name]
    q_g = equilibrium(d).q
    settings = ws.WorkspaceSettings(t_min=50.0, t_max=3000.0)  # tighter: tension binds more often
    poses = _random_poses(q_g, 60, [0.6, 0.4, 0.4, 1.5, 1.3, 1.4], seed=len(name))
    got = ws.PoseChecker(d, settings).classify(poses) == ws.FEASIBLE
    expected = np.array([lp_feasible(d, settings, q) for q in poses])
    assert 0.15 < expected.mean() < 0.85  # both answers represented
    np.testing.assert_array_equal(got, expected)


@pytest.mark.parametrize("name", ["paper", "a50-d55"])
def test_paper_six_agree_with_the_direct_solve(name):
    d = DESIGNS[name]
    q_g = equilibrium(d).q
    settings = ws.WorkspaceSettings(active=ws.PAPER_SIX)
    poses = _random_poses(q_g, 80, [0.15, 0.1, 0.1, 0.4, 0.4, 1.4], seed=7)
    got = ws.PoseChecker(d, settings).classify(poses)
    expected = np.array([direct_six_code(d, settings, q) for q in poses])
    assert len(set(expected)) >= 3
    np.testing.assert_array_equal(got, expected)


def test_acceleration_envelope_needs_every_corner():
    """With ±1.5 m/s² and ±0.3 rad/s² each way, feasible iff all 64 corners are (an LP each)."""
    d = DESIGNS["a50-d55"]
    q_g = equilibrium(d).q
    settings = ws.WorkspaceSettings(t_max=3000.0, accel=1.5, ang_accel=0.3)
    corners = ws.acceleration_corners(settings)
    assert corners.shape == (64, 6)
    poses = _random_poses(q_g, 10, [0.3, 0.2, 0.2, 0.9, 0.9, 1.0], seed=6)
    got = ws.PoseChecker(d, settings).classify(poses) == ws.FEASIBLE
    expected = np.array([lp_feasible(d, settings, q, corners) for q in poses])
    assert expected.any() and not expected.all()
    np.testing.assert_array_equal(got, expected)
    at_rest = ws.PoseChecker(d, ws.WorkspaceSettings(t_max=3000.0)).classify(poses) == ws.FEASIBLE
    assert (at_rest >= got).all() and (at_rest > got).any()  # the envelope only takes poses away


def _lp_exit(design, settings, q_g, axis, sign, coarse, fine):
    """First exit by the independent check: scan at ``coarse``, bisect the bracket to ``fine``."""
    step = 1
    while True:
        q = q_g.copy()
        q[axis] += sign * step * coarse
        if not lp_feasible(design, settings, q):
            break
        step += 1
    lo, hi = (step - 1) * coarse, step * coarse
    while hi - lo > fine:
        mid = 0.5 * (lo + hi)
        q = q_g.copy()
        q[axis] += sign * mid
        lo, hi = (mid, hi) if lp_feasible(design, settings, q) else (lo, mid)
    return sign * lo


@pytest.mark.parametrize("axis", [2, 3])
def test_first_exit_ranges_agree_with_the_independent_lp(axis):
    """θ and X on a design beyond the paper's with a 1.5 kN ceiling, both ends.

    The workspace's grid is 0.05° / 1 mm, its bracket bisected to 1/1000 of that; the LP's is
    bisected to 0.01° / 0.1 mm, so they agree to that (the target: 2 %, or 0.3° and 1 cm).
    """
    d = DESIGNS["a50-d55"]
    q_g = equilibrium(d).q
    settings = ws.WorkspaceSettings(t_max=1500.0)
    r = ws.axis_ranges(d, settings, q_g)[axis]
    coarse, fine = (math.radians(1.0), math.radians(0.01)) if axis < 3 else (0.02, 1e-4)
    for sign, end in ((-1.0, r.lower), (1.0, r.upper)):
        lp_end = _lp_exit(d, settings, q_g, axis, sign, coarse, fine)
        assert abs(lp_end - end) <= fine + ws.LENGTH_STEP * 1e-3
    assert {r.lower_limit, r.upper_limit} <= set(ws.BINDING_NAMES)


@pytest.mark.slow
def test_every_range_of_a_design_beyond_the_papers_agrees_with_the_independent_lp():
    d = DESIGNS["a55-d50-long"]
    q_g = equilibrium(d).q
    settings = ws.WorkspaceSettings(t_max=4000.0, clearance=0.25)
    ranges = ws.axis_ranges(d, settings, q_g)
    for axis, r in enumerate(ranges):
        coarse, fine = (math.radians(1.0), math.radians(0.01)) if axis < 3 else (0.02, 1e-4)
        for sign, end in ((-1.0, r.lower), (1.0, r.upper)):
            assert abs(_lp_exit(d, settings, q_g, axis, sign, coarse, fine) - end) <= fine + 1e-6


def test_papers_ranges_and_what_binds():
    """The paper's design at 50 N..10 kN, 0.2 m: all twelve reach far past the six, bar clearance
    binding at most ends and the tensions at X− and Z+ (docs/workspace.md)."""
    d = Design.paper()
    q_g = equilibrium(d).q
    twelve = ws.axis_ranges(d, ws.WorkspaceSettings(), q_g)
    six = ws.axis_ranges(d, ws.WorkspaceSettings(active=ws.PAPER_SIX), q_g)
    deg = math.degrees
    assert deg(twelve[0].upper) == pytest.approx(51.51, abs=0.01)
    assert deg(six[0].upper) == pytest.approx(6.62, abs=0.01)
    assert twelve[3].lower == pytest.approx(-1.9524, abs=1e-3)
    assert twelve[5].upper == pytest.approx(1.4300, abs=1e-3)
    ends = [
        (k, end, lim)
        for k, r in enumerate(twelve)
        for end, lim in (("-", r.lower_limit), ("+", r.upper_limit))
    ]
    tension = {(k, end) for k, end, lim in ends if lim.startswith("tension")}
    assert tension == {(3, "-"), (5, "+")}
    assert all(r.lower_limit == r.upper_limit == "tension floor" for r in six[:5])


def test_reachable_volume_is_the_connected_set_and_bounded():
    d = DESIGNS["a50-d55"]
    q_g = equilibrium(d).q
    settings = ws.WorkspaceSettings(t_max=3000.0)
    ranges = ws.axis_ranges(d, settings, q_g)
    coarse = ws.reachable_volume(d, settings, q_g, ranges, ws.Executor(), cell=0.2)
    fine = ws.reachable_volume(d, settings, q_g, ranges, ws.Executor(), cell=0.1)
    assert not coarse.touches_box and not fine.touches_box
    # a cell counts by its centre: halving the cell moves the volume by a surface term, here < 10 %
    assert fine.volume_m3 == pytest.approx(coarse.volume_m3, rel=0.1)
    # the axis ranges do not bound the set in general; on this design (measured) the volume lies
    # between the octahedron spanned by the six axis ends and 1.5 × the box of their extents
    ext = [(r.upper - r.lower) for r in ranges[3:]]
    ends = itertools.product(*[(r.lower, r.upper) for r in ranges[3:]])
    octahedron = sum(abs(a * b * c) for a, b, c in ends) / 6
    assert octahedron < fine.volume_m3 < 1.5 * ext[0] * ext[1] * ext[2]


@pytest.mark.slow
def test_pool_and_dask_executors_give_the_same_codes():
    distributed = pytest.importorskip("distributed")
    d = Design.paper()
    q_g = equilibrium(d).q
    settings = ws.WorkspaceSettings()
    poses = _random_poses(q_g, 600, [0.5, 0.4, 0.4, 1.5, 1.3, 1.4], seed=11)
    alone = ws.Executor(workers=1).classify(d, settings, poses)
    pool = ws.Executor("local", workers=2, chunk=150).classify(d, settings, poses)
    with distributed.LocalCluster(
        n_workers=2, threads_per_worker=1, processes=True, host="127.0.0.1", dashboard_address=None
    ) as cluster:
        on_dask = ws.Executor("dask", scheduler=cluster.scheduler_address, chunk=150)
        dask = on_dask.classify(d, settings, poses)
    np.testing.assert_array_equal(pool, alone)
    np.testing.assert_array_equal(dask, alone)


def test_cli_writes_the_report_and_pictures(tmp_path, capsys, monkeypatch):
    monkeypatch.setattr(ws, "SLICE_POINTS", 15)  # the same maths at any size: small pictures
    monkeypatch.setattr(ws, "VOLUME_CELL", 0.25)
    out = tmp_path / "ws"
    assert (
        main(
            [
                "workspace",
                "--t-max",
                "3000",
                "--alpha",
                "50",
                "--delta",
                "55",
                "--mass",
                "110",
                "--bar-length",
                "4.6",
                "--base-side",
                "3.1",
                "--workers",
                "1",
                "-o",
                str(out),
                "--json",
            ]
        )
        == 0
    )
    data = json.loads(capsys.readouterr().out)
    assert data == json.loads((out / "workspace.json").read_text())
    assert set(data["ranges"]) == set(ws.AXES)
    for r in data["ranges"].values():
        assert set(r) == {"lower", "upper", "lower_limit", "upper_limit"}
        assert r["lower"] < 0 < r["upper"]
    d = DESIGNS["a50-d55"]
    expected = ws.axis_ranges(d, ws.WorkspaceSettings(t_max=3000.0), equilibrium(d).q)
    theta_upper = math.degrees(expected[2].upper)
    assert data["ranges"]["theta"]["upper"] == pytest.approx(theta_upper, rel=1e-12)
    assert data["ranges"]["X"]["lower"] == pytest.approx(expected[3].lower, rel=1e-12)
    assert data["volume_m3"] > data["compared"]["volume_m3"] > 0
    assert data["compared"]["active"] == list(range(1, 7))
    assert data["settings"]["t_max"] == 3000.0 and data["design_hash"] == d.digest()
    assert data["q_g"]["Z"] == pytest.approx(equilibrium(d).q[5])
    assert data["provenance"]["command"].startswith("tensegrity-mj workspace")
    for name in ("workspace_xy.png", "workspace_roll_pitch.png", "workspace_x_pitch.png"):
        assert (out / name).stat().st_size > 5000


@pytest.mark.parametrize(
    "argv,message",
    [
        (["--t-min", "500", "--t-max", "400"], "--t-max must exceed --t-min = 500 N"),
        (["--active", "1,2,3"], "six or more distinct numbers in 1..12"),
        (["--active", "one"], "--active must be all or comma-separated tendon numbers"),
        (["--clearance", "-1"], "--clearance must be finite and >= 0 (m)"),
        # at q_g the tensions are ~600 N: a 300 N ceiling could be met only with tendons pushing
        (["--t-max", "300"], "q_g is not feasible with these settings (tension floor and ceiling)"),
    ],
)
def test_bad_input_is_one_line_and_writes_nothing(tmp_path, capsys, argv, message):
    out = tmp_path / "ws"
    assert main(["workspace", *argv, "-o", str(out)]) == 2
    err = capsys.readouterr().err
    assert message in err and "Traceback" not in err and len(err.strip().splitlines()) == 1
    assert not out.exists() or not any(out.iterdir())


def test_output_that_is_a_file_is_refused(tmp_path, capsys):
    f = tmp_path / "taken"
    f.write_text("someone else's")
    assert main(["workspace", "-o", str(f)]) == 2
    assert "must be a folder" in capsys.readouterr().err and f.read_text() == "someone else's"
