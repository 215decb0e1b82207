"""The compiled fast path's analytic back-end (kernels.fly_analytic) against the plain reference
loop.

Both paths fly the same AnalyticPlant with integrator "rk4": the reference through
``Plant.read``/``set_tendons``/``step``/``acceleration`` and the numpy controller, the fast path
in one compiled call. The plant's own pieces are the same compiled functions on both
(``analytic.compiled.kinematics``, ``rk4_steps``, ``qdd``), so at equal states the readings, a
step and the left-limit q̈ are equal bit for bit; what differs is the controller's operation
order (explicit sums and Gauss–Jordan in the kernel, numpy's matmul and LAPACK in the
reference), as on the MuJoCo back-end.

Tolerances, derived as in tests/test_fast_path.py: u, T^a and the rest lengths differ per row by
a few ε relative to their size times the terms summed (≲ 8 ε for the 6-term sums, cond(A^a) ~ 1e2
times that for T^a = A^a⁻¹(u0 − u)); the closed loop contracts at γ = 25/s, so these do not grow
along a run: q, q̇ stay within ~1e3 ε of their scale, and the quantities downstream of the
controller within ~1e5 ε of their largest magnitude (u is Q ≈ 1.75e4 times η, T^a carries
cond(A^a), q̈ is M⁻¹ times the tensions). Bounds carry a ×10 margin over those estimates. (Observed
on elevator 2.2 s: q 0.4 ε, q̇ 18 ε, T 1.1e3 ε, q̈ 3.3e3 ε of their scales.)
"""

import numpy as np
import pytest

from tensegrity_mj.compiled import fast_path, kernels, layout
from tensegrity_mj.compiled.closed_loop import Domain, run_cabins, run_closed_loop
from tensegrity_mj.control import ControllerParams, TrackingController
from tensegrity_mj.errors import TensegrityError
from tensegrity_mj.loop.monitors import min_cross_bar_distances
from tensegrity_mj.model.design import Design
from tensegrity_mj.plants.analytic_plant import AnalyticPlant
from tensegrity_mj.studies import experiments as ex

EPS = np.finfo(float).eps
STATE_TOL, DOWNSTREAM_TOL = 1e4 * EPS, 1e6 * EPS  #: × the quantity's scale (module docstring)
STATE = ("q", "qd", "q_des")
GRAVITY = Design.paper().gravity
needs_numba = pytest.mark.skipif(
    not kernels.enabled(), reason="numba not installed (or TENSEGRITY_MJ_NO_NUMBA set)"
)


def _controller(plant, d):
    tracker = ex.design_tracker(plant, d, (1, 2, 3, 4, 5, 6), ControllerParams.paper())
    return TrackingController(tracker, d.prestress.rest_lengths, np.full(12, d.stiffness))


def _close(fast: dict, ref: dict) -> None:
    """Every array of two RunResults (or readings) within the module's bounds; NaNs in the same
    places."""
    assert fast.keys() == ref.keys()
    for k in fast:
        x, y = np.asarray(fast[k]), np.asarray(ref[k])
        assert x.shape == y.shape and x.dtype == y.dtype, k
        if x.dtype.kind != "f":
            assert np.array_equal(x, y), k
            continue
        assert np.array_equal(np.isnan(x), np.isnan(y)), k
        if not np.isfinite(y).any():
            continue
        scale = np.nanmax(np.abs(y))
        if k.endswith(
            "qdd"
        ):  # M⁻¹ times tensions that cancel gravity at rest: its terms are of size g
            scale = max(scale, GRAVITY)
        tol = (STATE_TOL if k.split(".")[-1] in STATE else DOWNSTREAM_TOL) * scale
        assert np.nanmax(np.abs(x - y)) <= tol, (k, np.nanmax(np.abs(x - y)), tol)


@pytest.mark.slow
@needs_numba
def test_analytic_row_equals_the_plant_reading_and_the_controller_on_random_states():
    """kernels.analytic_row (the analytic reading + the shared command row) against read() and
    TrackingController."""
    d = Design.paper()
    plant = AnalyticPlant(d, integrator="rk4")
    ctrl = _controller(plant, d)
    fp, ip = kernels.pack_controller(ctrl, 0.0), kernels.pack_active(ctrl)
    consts = plant.native().consts
    rng = np.random.default_rng(3)
    hist, wk = np.full(layout.WIDTH, np.nan), np.zeros(kernels.SCRATCH)
    jac, bars = np.empty((6, 12)), np.empty((6, 2, 3))
    for _ in range(100):
        q = d.prestress.q0 + rng.uniform(-1, 1, 6) * [0.5, 0.4, 0.4, 0.3, 0.3, 0.3]
        plant.reset(q, rng.standard_normal(6))
        r, qdd = plant.read(), plant.acceleration()
        des = np.concatenate([r.q, r.qd, qdd]) + 0.01 * rng.standard_normal(18)
        st = np.concatenate([d.prestress.rest_lengths, [0.0]])
        assert kernels.analytic_row(plant.native().y, consts, des, fp, ip, st, hist, wk, jac, bars)
        cmd = ctrl(r, type("D", (), {"q": des[:6], "qd": des[6:12], "qdd": des[12:]})())
        # the reading is the plant's own, copied
        assert np.array_equal(hist[kernels.Q : kernels.Q + 6], r.q) and np.array_equal(
            hist[kernels.QD : kernels.QD + 6], r.qd
        )
        assert np.array_equal(hist[kernels.LEN : kernels.LEN + 12], r.lengths)
        assert np.array_equal(wk[kernels.WK_BARS : kernels.WK_BARS + 36].reshape(6, 2, 3), r.bars)
        # the controller in another operation order: 6-term sums (u: Q ≈ 1.75e4 times η, so 1e3 ε
        # of |u|), T^a and the rest lengths with cond(A^a) on top (tests/test_fast_path.py, same
        # bounds)
        u, t_req = cmd.control, cmd.requested_tensions
        np.testing.assert_allclose(
            hist[kernels.U : kernels.U + 6], u, rtol=0, atol=1e3 * EPS * np.abs(u).max()
        )
        np.testing.assert_allclose(
            hist[kernels.REQ : kernels.REQ + 6],
            t_req,
            rtol=0,
            atol=1e3 * cmd.condition * EPS * np.abs(t_req).max(),
        )
        assert hist[kernels.COND] == pytest.approx(cmd.condition, rel=1e3 * EPS * cmd.condition)
        np.testing.assert_array_equal(
            hist[kernels.SLACK : kernels.SLACK + 6] > 0.5, cmd.slack[ctrl.tracker.active_index]
        )
        np.testing.assert_allclose(st[:12], cmd.rest_lengths, rtol=1e3 * cmd.condition * EPS)
        np.testing.assert_allclose(
            hist[kernels.REST : kernels.REST + 12], cmd.rest_lengths, rtol=1e3 * cmd.condition * EPS
        )
        # the least cross-bar distance: sums of ~10 products of coordinates ~5 m, then a square root
        assert hist[kernels.DIST] == pytest.approx(
            min_cross_bar_distances(r.bars), abs=1e2 * EPS * 10
        )


def _experiment(name, duration, enabled, monkeypatch):
    monkeypatch.setattr(kernels, "ENABLED", enabled)
    s = ex.prepare_run(name, backend="analytic", integrator="rk4", duration=duration)
    ctrl = TrackingController(s.tracker, s.passive_rest_lengths, s.stiffness)
    assert fast_path.applies([s.plant], ctrl) == enabled
    steps0 = s.plant.time
    result = run_closed_loop(
        s.plant, ctrl, s.desired, s.domain, bar_diameter=2 * s.nominal.bar_radius, t_end=duration
    )
    return result, s.plant, steps0


@pytest.mark.slow
@needs_numba
@pytest.mark.parametrize("name,duration", [("elevator", 2.2), ("robust-plus", 0.4)])
def test_analytic_fast_path_run_equals_the_reference_loop(name, duration, monkeypatch):
    # 2.2 s of elevator: the passive diagonals go slack and the dive leaves D (faults, stop)
    fast, fast_plant, t0 = _experiment(name, duration, True, monkeypatch)
    ref, ref_plant, _ = _experiment(name, duration, False, monkeypatch)
    _close(fast.arrays(), ref.arrays())
    assert [f.as_dict() for f in fast.faults] == [f.as_dict() for f in ref.faults]
    assert fast.stop_reason == ref.stop_reason
    if name == "elevator":
        assert any(f.kind == "slack" for f in ref.faults) and ref.stop_reason
    # the plant is left where the reference leaves it: at the last row's state (not stepped after
    # it), with the last row's command held and the time of the steps taken; the rows are pinned
    # together above
    assert fast_plant.time == ref_plant.time == t0 + (len(ref.t) - 1) * ref_plant.dt
    for plant, run in ((fast_plant, fast), (ref_plant, ref)):
        reading = plant.read()
        assert np.array_equal(reading.q, run.q[-1]) and np.array_equal(reading.qd, run.qd[-1])
        assert np.array_equal(plant.rest, run.rest_lengths[-1])
    _close({"qdd": fast_plant.acceleration()}, {"qdd": ref_plant.acceleration()})


@pytest.mark.slow
@needs_numba
def test_analytic_divergence_on_the_fast_path_is_reported_as_on_the_reference(monkeypatch):
    """A vertical velocity of 1e100 m/s: the command is finite, the first RK4 step overflows."""
    d = Design.paper()
    out = []
    for enabled in (True, False):
        monkeypatch.setattr(kernels, "ENABLED", enabled)
        plant = AnalyticPlant(d, integrator="rk4")
        ctrl = _controller(plant, d)
        q_g = plant.read().q
        plant.reset(q_g, [0, 0, 0, 0, 0, 1e100])
        n = 5
        desired = (
            np.arange(n) * plant.dt,
            np.tile(q_g, (n, 1)),
            np.zeros((n, 6)),
            np.zeros((n, 6)),
        )
        r = run_closed_loop(
            plant,
            ctrl,
            desired,
            Domain.paper(q_g, d.base_side),
            bar_diameter=2 * d.bar_radius,
            t_end=(n - 1) * plant.dt,
        )
        out.append((r, plant))
    (fast, fast_plant), (ref, ref_plant) = out
    assert (
        ref.faults[-1].kind == "divergence" and "non-finite" in ref.stop_reason and len(ref.t) == 1
    )
    assert [f.as_dict() for f in fast.faults] == [f.as_dict() for f in ref.faults]
    assert fast.stop_reason == ref.stop_reason and len(fast.t) == len(ref.t)
    _close(fast.arrays(), ref.arrays())
    # the failed step is not counted; the state is the failed step's, as the reference leaves it
    assert fast_plant.time == ref_plant.time == 0.0
    assert np.array_equal(np.isfinite(fast_plant.qd), np.isfinite(ref_plant.qd))
    assert np.array_equal(fast_plant.rest, ref_plant.rest)


@pytest.mark.slow
@needs_numba
def test_analytic_cabins_fly_in_one_call_each_as_alone():
    """Two cabins (nominal, +50 % mass) in one compiled call: each bit for bit its own run, on any
    thread count."""
    s = [
        ex.prepare_run(n, backend="analytic", integrator="rk4", duration=0.3)
        for n in ("robust-nominal", "robust-plus")
    ]
    ctrl = TrackingController(s[0].tracker, s[0].passive_rest_lengths, s[0].stiffness)
    y0 = [(x.plant.q, x.plant.qd) for x in s]
    kw = dict(bar_diameter=2 * s[0].nominal.bar_radius, t_end=0.3)
    desired = (
        s[0].desired[0],
        np.stack([x.desired[1] for x in s]),
        np.stack([x.desired[2] for x in s]),
        np.stack([x.desired[3] for x in s]),
    )
    together = run_cabins(
        [x.plant for x in s], ctrl, desired, [x.domain for x in s], threads=2, **kw
    )
    for i, x in enumerate(s):
        x.plant.reset(*y0[i])
        alone = run_closed_loop(x.plant, ctrl, x.desired, x.domain, **kw)
        for k, v in alone.arrays().items():
            assert np.array_equal(v, together[i].arrays()[k], equal_nan=v.dtype.kind == "f"), (i, k)


@pytest.mark.slow
def test_the_dop853_and_uncompiled_analytic_plants_stay_on_the_reference():
    d = Design.paper()
    plants = {
        "dop853": AnalyticPlant(d),
        "numpy rk4": AnalyticPlant(d, integrator="rk4", use_compiled=False),
    }
    ctrl = _controller(plants["dop853"], d)
    for label, plant in plants.items():
        assert not fast_path.applies([plant], ctrl), label
        q_g = plant.read().q
        desired = (
            np.arange(3) * plant.dt,
            np.tile(q_g, (3, 1)),
            np.zeros((3, 6)),
            np.zeros((3, 6)),
        )
        with pytest.raises(TensegrityError, match="fast path"):
            run_closed_loop(
                plant,
                ctrl,
                desired,
                Domain.paper(q_g, d.base_side),
                bar_diameter=2 * d.bar_radius,
                t_end=2 * plant.dt,
                fast=True,
            )
    rk4 = AnalyticPlant(d, integrator="rk4")
    assert not fast_path.applies([rk4, rk4], ctrl)  # one plant flown twice
    assert not fast_path.applies(
        [rk4, AnalyticPlant(d, integrator="rk4", dt=5e-4)], ctrl
    )  # one grid for all
