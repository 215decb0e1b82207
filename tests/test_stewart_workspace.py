"""The Stewart platform's workspace report, checked by an independent leg-length computation."""

import json
import math

import mujoco
import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from tensegrity_mj.model.design import Design
from tensegrity_mj.stewart.workspace import (
    ANGLE_STEP,
    AXES,
    BISECTIONS,
    LENGTH_STEP,
    LIMIT_NAMES,
    domain_of,
    reachable_volume,
    stewart_workspace,
)


@pytest.fixture(scope="module")
def report():
    ws = stewart_workspace(Design.paper())
    return ws, json.loads(
        json.dumps(ws.as_json(command=["tensegrity-mj", "workspace", "--base", "stewart"]))
    )


def independent_leg_lengths(geometry: dict, axis: int, excursion: float) -> np.ndarray:
    """Leg lengths at home + excursion along one coordinate, from the JSON's numbers only, with
    scipy's rotation (intrinsic z, x, y: R3(ψ) R1(φ) R2(θ)) instead of the package's."""
    home = geometry["home"]
    q = np.array(
        [
            math.radians(home["psi"]),
            math.radians(home["phi"]),
            math.radians(home["theta"]),
            home["X"],
            home["Y"],
            home["Z"],
        ]
    )
    q[axis] += math.radians(excursion) if axis < 3 else excursion
    rot = Rotation.from_euler("ZXY", q[:3]).as_matrix()
    top = np.asarray(geometry["platform_joints"]) @ rot.T + q[3:]
    return np.linalg.norm(top - np.asarray(geometry["base_joints"]), axis=1)


def test_the_report_has_the_issues_format(report):
    _, j = report
    assert set(j["ranges"]) == set(AXES)
    for r in j["ranges"].values():
        assert {"lower", "upper", "lower_limit", "upper_limit"} <= set(r)
        assert (
            r["lower"] < 0 < r["upper"]
            and r["lower_limit"] in LIMIT_NAMES
            and r["upper_limit"] in LIMIT_NAMES
        )
    g = j["geometry"]
    assert np.shape(g["base_joints"]) == (6, 3) and np.shape(g["platform_joints"]) == (6, 3)
    assert 0 < g["leg_length_min"] < g["leg_length_max"]
    assert set(g["home"]) == {"psi", "phi", "theta", "X", "Y", "Z"}
    assert j["volume_m3"] > 0
    assert j["settings"]["angle_step_deg"] <= 0.05 and j["settings"]["length_step_m"] <= 1e-3
    p = j["provenance"]
    assert (
        p["mujoco_version"] == mujoco.__version__
        and p["command"] == "tensegrity-mj workspace --base stewart"
    )
    assert j["design_hash"] == Design.paper().digest()


def test_ranges_match_an_independent_leg_length_check(report):
    """At each reported end every leg is within its stroke; one scan step (0.05°, 1 mm) beyond, the
    legs the report names are out of it. Every end of the paper design's Stewart is stroke-bound
    (its joints and clearance bind later), so the leg lengths alone decide each end. And the binding
    leg sits at its limit to the bisection's resolution: step/2^10 times |∂L/∂q| (≤ 2.2 m/rad,
    and 1)."""
    _, j = report
    g = j["geometry"]
    lo, hi = g["leg_length_min"], g["leg_length_max"]
    for k, axis in enumerate(AXES):
        r = j["ranges"][axis]
        step = math.degrees(ANGLE_STEP) if k < 3 else LENGTH_STEP
        resolution = (
            (ANGLE_STEP if k < 3 else LENGTH_STEP) / 2**BISECTIONS * (2.2 if k < 3 else 1.0)
        )
        for end, sign in (("lower", -1.0), ("upper", 1.0)):
            name, legs = r[f"{end}_limit"], r[f"{end}_legs"]
            assert name in ("leg stroke min", "leg stroke max"), (axis, end, name)
            at = independent_leg_lengths(g, k, r[end])
            beyond = independent_leg_lengths(g, k, r[end] + sign * step)
            assert (at >= lo).all() and (at <= hi).all(), (axis, end)
            out = (
                np.nonzero(beyond < lo)[0]
                if name == "leg stroke min"
                else np.nonzero(beyond > hi)[0]
            )
            assert sorted(int(i) + 1 for i in out) == sorted(legs), (axis, end)
            limit = lo if name == "leg stroke min" else hi
            assert np.abs(at[np.array(legs) - 1] - limit).max() <= resolution, (axis, end)


def test_ranges_scale_with_the_footprint():
    """A smaller footprint scales every length by σ: the same angles, translations × σ'/σ (to the
    scan's resolution; the legs' clearance, one bar diameter, does not scale but does not bind)."""
    big, small = stewart_workspace(Design.paper()), stewart_workspace(Design(base_side=2.5))
    ratio = small.geometry.scale / big.geometry.scale
    for k in range(6):
        for end in ("lower", "upper"):
            a, b = getattr(big.ranges[k], end), getattr(small.ranges[k], end)
            if k < 3:
                assert b == pytest.approx(a, abs=ANGLE_STEP / 2**BISECTIONS)
            else:
                assert b == pytest.approx(a * ratio, abs=LENGTH_STEP / 2**BISECTIONS)


def test_volume_converges_with_the_cell(report):
    """Counting cell centres errs by about the surface × half a cell; halving the cell from 0.1 m
    to 0.05 m moves the volume by less than 2 %."""
    ws, j = report
    coarse = reachable_volume(ws.geometry, ws.ranges, cell=0.1)
    assert coarse.volume_m3 == pytest.approx(j["volume_m3"], rel=0.02)
    box = np.array([max(-r.lower, r.upper) for r in ws.ranges[3:]])
    assert j["volume_m3"] < np.prod(2 * box)  # inside the box of the single-axis extents


def test_domain_is_the_box_of_the_ranges(report):
    ws, _ = report
    d = domain_of(ws.geometry, ws.ranges)
    np.testing.assert_allclose(d.lower - ws.geometry.home, [r.lower for r in ws.ranges])
    np.testing.assert_allclose(d.upper - ws.geometry.home, [r.upper for r in ws.ranges])
    assert d.violation(ws.geometry.home) is None
