"""The compiled fast path (tensegrity_mj/compiled/kernels.py) against the plain numpy reference.

Each kernel function is pinned to the numpy function it mirrors on random states, then whole
runs of the compiled loop to the reference loop (tensegrity_mj.loop.reference.run_cabins_reference).

Tolerances. The kernels compute the same formulas in another operation order (explicit sums,
Gauss–Jordan instead of LAPACK's LU), so each quantity differs by a few ε relative to its own
magnitude times the number of terms summed: for the 6-term dot products of the control law and
Ω, ≲ 8 ε; for T^a = A^a⁻¹(u0 − u), cond(A^a) (~1e2 here) times that. Over a run the closed loop
is contracting (rate γ = 25/s), so such differences do not grow: q, q̇ stay within ~1e3 ε of
each other. Bounds below carry a ×10 margin over those estimates.
"""

import math

import mujoco
import numpy as np
import pytest

from tensegrity_mj.compiled import kernels, layout
from tensegrity_mj.control import ControllerParams, TrackingController
from tensegrity_mj.loop.monitors import min_cross_bar_distances
from tensegrity_mj.model.coordinates import paper_acceleration, paper_jacobian, paper_state
from tensegrity_mj.model.design import Design
from tensegrity_mj.model.prestress import PSI0
from tensegrity_mj.plants.mujoco_plant import MujocoPlant, physics_model
from tensegrity_mj.studies import experiments as ex
from tensegrity_mj.studies.batch import nominal_tracker

EPS = np.finfo(float).eps
needs_numba = pytest.mark.skipif(
    not kernels.enabled(), reason="numba not installed (or TENSEGRITY_MJ_NO_NUMBA set)"
)


def random_state(rng):
    q = np.array(
        [
            math.radians(300) + rng.uniform(-0.5, 0.5),
            *rng.uniform(-0.5, 0.5, 2),
            *rng.uniform(-1, 1, 2),
            3.4,
        ]
    )
    return q, rng.standard_normal(6)


@pytest.fixture(scope="module")
def setup():
    d = Design.paper()
    tracker, plant = nominal_tracker(d, params=ControllerParams.paper())
    return d, TrackingController(tracker, d.prestress.rest_lengths, np.full(12, d.stiffness)), plant


@pytest.mark.slow
@needs_numba
def test_each_kernel_piece_equals_its_numpy_function_on_random_states(setup):
    d, ctrl, plant = setup
    h_ = plant.native()
    fp, ip = kernels.pack(ctrl, PSI0, h_.sites, plant.model)
    rng = np.random.default_rng(5)
    hist, wk = np.full(layout.WIDTH, np.nan), np.zeros(kernels.SCRATCH)
    for _ in range(100):
        plant.reset(*random_state(rng))
        r, qdd = plant.read(), plant.acceleration()
        st = np.concatenate([d.prestress.rest_lengths, [plant.psi_branch]])
        des = np.concatenate([r.q, r.qd, qdd]) + 0.01 * rng.standard_normal(18)
        spring, stiff = plant.model.tendon_lengthspring.copy(), plant.model.tendon_stiffness.copy()
        dd = plant.data
        assert kernels.step_row(
            dd.qpos,
            dd.qvel,
            dd.ten_J,
            dd.ten_length,
            dd.site_xpos,
            spring,
            stiff,
            des,
            fp,
            ip,
            st,
            hist,
            wk,
        )
        cmd = ctrl(r, type("D", (), {"q": des[:6], "qd": des[6:12], "qdd": des[12:]})())
        np.testing.assert_allclose(hist[kernels.Q : kernels.Q + 6], r.q, rtol=0, atol=80 * EPS * 6)
        np.testing.assert_allclose(
            hist[kernels.QD : kernels.QD + 6], r.qd, rtol=0, atol=80 * EPS * np.abs(r.qd).max()
        )
        u = cmd.control
        np.testing.assert_allclose(
            hist[kernels.U : kernels.U + 6], u, rtol=0, atol=1e3 * EPS * np.abs(u).max()
        )
        t_req = cmd.requested_tensions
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
        np.testing.assert_allclose(spring[:, 1], cmd.rest_lengths, rtol=1e3 * cmd.condition * EPS)
        np.testing.assert_allclose(stiff, ctrl.stiffness / spring[:, 1], rtol=EPS)
        np.testing.assert_array_equal(
            wk[kernels.WK_BARS : kernels.WK_BARS + 36].reshape(6, 2, 3), r.bars
        )
        # the least cross-bar distance: sums of ~10 products of coordinates ~5 m, then a square root
        assert hist[kernels.DIST] == pytest.approx(
            min_cross_bar_distances(r.bars), abs=1e2 * EPS * 10
        )


@needs_numba
def test_left_limit_acceleration_from_the_new_tendons_equals_mujocos_with_the_old(setup):
    """q̈_old = q̈_new − M⁻¹ Σ J_tᵀ(T_old − T_new): against MuJoCo's own mj_forward with the old
    tendons.

    The correction is exact in exact arithmetic (only the tendon forces depend on the settings);
    in floating point it adds the round-off of a 6×6 solve and of tensions ~1e3 N: ~1e2 ε of q̈'s
    scale.
    """
    from tensegrity_mj.compiled.fast_path import _mujoco_functions

    d, ctrl, plant = setup
    fns = _mujoco_functions()
    _, ip = kernels.pack(ctrl, PSI0, plant.native().sites, plant.model)
    rng = np.random.default_rng(11)
    wk, out = np.zeros(kernels.SCRATCH), np.zeros(6)
    m, dd = plant.model, plant.data
    for _ in range(50):
        plant.reset(*random_state(rng))
        old_rest = d.prestress.rest_lengths * (1 + 0.02 * rng.standard_normal(12))
        plant.set_tendons(old_rest, d.stiffness / old_rest)
        mujoco.mj_forward(m, dd)
        plant.adopt(plant.psi_branch)
        expected = plant.acceleration()
        st = paper_state(dd.qpos, dd.qvel)
        wk[layout.WK_QD : layout.WK_QD + 6] = st.qd
        wk[layout.WK_TRIG : layout.WK_TRIG + 4] = st.cos_phi, st.sin_phi, st.cos_theta, st.sin_theta
        old = np.concatenate([m.tendon_lengthspring[:, 1], m.tendon_stiffness])
        new_rest = d.prestress.rest_lengths * (1 + 0.02 * rng.standard_normal(12))
        plant.set_tendons(new_rest, d.stiffness / new_rest)
        mujoco.mj_forwardSkip(m, dd, mujoco.mjtStage.mjSTAGE_POS, 0)
        new = np.concatenate([m.tendon_lengthspring[:, 1], m.tendon_stiffness])
        kernels.left_limit_acceleration(
            fns,
            np.uint64(m._address),
            np.uint64(dd._address),
            dd.qacc,
            dd.ten_J,
            dd.ten_length,
            ip,
            old,
            new,
            wk,
            out,
        )
        np.testing.assert_allclose(out, expected, rtol=0, atol=1e3 * EPS * np.abs(expected).max())


@needs_numba
def test_kernel_segment_distance_equals_the_geometry_function():
    """Random segment pairs, with parallel, crossing, touching and end-to-end cases among them.

    Both evaluate the same candidates (clipped stationary point, four edges) in another order:
    the distances agree to ~1e2 ε of the coordinates' scale (≤ 4 here), absolute."""
    from tensegrity_mj.model.geometry import segment_distances

    rng = np.random.default_rng(8)
    p0, p1, q0, q1 = (rng.uniform(-2, 2, (2000, 3)) for _ in range(4))
    q1[:200] = q0[:200] + (p1[:200] - p0[:200]) * rng.uniform(0.2, 2, (200, 1))  # parallel
    q0[200:300], q1[200:300] = (
        p1[200:300],
        p1[200:300] + rng.uniform(-1, 1, (100, 3)),
    )  # touching end to end
    mid = 0.5 * (p0[300:400] + p1[300:400])
    q0[300:400], q1[300:400] = (
        mid - rng.uniform(-1, 1, (100, 3)),
        mid + rng.uniform(-1, 1, (100, 3)),
    )  # crossing
    ref = segment_distances(p0, p1, q0, q1)
    u, v = np.zeros(3), np.zeros(3)
    got = np.array(
        [kernels.segment_distance(p0[i], p1[i], q0[i], q1[i], u, v) for i in range(len(p0))]
    )
    np.testing.assert_allclose(got, ref, rtol=0, atol=1e2 * EPS * 4)


@needs_numba
def test_singular_active_matrix_is_reported_not_inverted():
    aug = np.zeros(72)
    for c in range(6):
        aug[c * 12 + c], aug[c * 12 + 6 + c] = 1.0, 1.0
    aug[1 * 12 + 1] = 0.0  # a zero column: singular
    assert not kernels.invert(aug)
    a = np.random.default_rng(1).standard_normal((6, 6))
    aug = np.zeros((6, 12))
    aug[:, :6], aug[:, 6:] = a, np.eye(6)
    aug = aug.ravel()
    assert kernels.invert(aug)
    np.testing.assert_allclose(
        aug.reshape(6, 12)[:, 6:], np.linalg.inv(a), rtol=0, atol=1e3 * EPS * np.linalg.cond(a)
    )


def test_coordinates_are_one_function_for_stacks_and_single_states(setup):
    """paper_state on a stack equals it row by row (so a batch computes what each cabin would)."""
    _, _, plant = setup
    rng = np.random.default_rng(2)
    qpos, qvel, qacc, jac = [], [], [], []
    for _ in range(20):
        plant.reset(*random_state(rng))
        qpos.append(plant.data.qpos.copy())
        qvel.append(plant.data.qvel.copy())
        qacc.append(plant.data.qacc.copy())
        j = np.zeros((12, 6))
        mujoco.mju_sparse2dense(
            j,
            plant.data.ten_J,
            plant.model.ten_J_rownnz,
            plant.model.ten_J_rowadr,
            plant.model.ten_J_colind,
        )
        jac.append(j)
    stack = paper_state(np.array(qpos), np.array(qvel))
    for i in range(20):
        one = paper_state(qpos[i], qvel[i])
        assert np.array_equal(stack.q[i], one.q) and np.array_equal(stack.qd[i], one.qd)
        assert np.array_equal(
            paper_acceleration(np.array(qacc), stack)[i], paper_acceleration(qacc[i], one)
        )
        assert np.array_equal(paper_jacobian(np.array(jac), stack)[i], paper_jacobian(jac[i], one))


@pytest.mark.slow
@needs_numba
@pytest.mark.parametrize("name,duration", [("elevator", 2.2), ("robust-plus", 0.4)])
def test_fast_path_run_equals_the_reference_loop(name, duration, monkeypatch):
    # 2.2 s of elevator: the passive diagonals go slack and the dive leaves D (faults, stop)
    fast = ex.run_experiment(name, duration=duration)
    monkeypatch.setattr(kernels, "ENABLED", False)
    ref = ex.run_experiment(name, duration=duration)
    a, b = fast.result.arrays(), ref.result.arrays()
    assert a.keys() == b.keys()
    for k in a:
        x, y = a[k], b[k]
        assert x.shape == y.shape and x.dtype == y.dtype, k
        if x.dtype.kind != "f":
            assert np.array_equal(x, y), k
            continue
        assert np.array_equal(np.isnan(x), np.isnan(y)), k
        scale = np.nanmax(np.abs(y))
        # q, q̇: 1e3 ε of their scale (×10 margin) since the loop contracts; the rest: u is Q
        # ≈ 1.75e4 times η and T^a carries cond(A^a) ~ 1e2, so 1e5 ε of the largest magnitude (q̈ is
        # M⁻¹ times the tensions)
        tol = (1e4 if k in ("q", "qd", "q_des") else 1e6) * EPS * scale
        assert np.nanmax(np.abs(x - y)) <= tol, (k, np.nanmax(np.abs(x - y)), tol)
    assert [f.as_dict() for f in fast.result.faults] == [f.as_dict() for f in ref.result.faults]
    assert fast.result.stop_reason == ref.result.stop_reason
    if name == "elevator":
        assert any(f.kind == "slack" for f in ref.result.faults) and ref.result.stop_reason


@pytest.mark.slow
@needs_numba
@pytest.mark.parametrize("integrator", ["euler", "implicit", "implicitfast"])
def test_fast_path_flies_every_integrator_like_the_reference(integrator, monkeypatch):
    d = Design.paper()
    runs = []
    for enabled in (True, False):
        monkeypatch.setattr(kernels, "ENABLED", enabled)
        plant = MujocoPlant(d, integrator=integrator)
        tracker = ex.design_tracker(plant, d, (1, 2, 3, 4, 5, 6), ControllerParams.paper())
        runs.append(_fly(plant, tracker, d, 0.3))
    np.testing.assert_allclose(
        runs[0].q, runs[1].q, rtol=0, atol=1e4 * EPS * np.abs(runs[1].q).max()
    )


def _fly(plant, tracker, d, duration):
    from tensegrity_mj.compiled.closed_loop import Domain, run_closed_loop
    from tensegrity_mj.flight import aircraft as ac
    from tensegrity_mj.flight.motion import DesiredMotion

    plant.reset_equilibrium()
    q_g = plant.read().q
    desired = DesiredMotion(ac.run_scenario("elevator", t_end=duration + plant.dt), q_g).sample(
        plant.dt, duration
    )
    return run_closed_loop(
        plant,
        tracker,
        desired,
        Domain.paper(q_g, d.base_side),
        passive_rest_lengths=d.prestress.rest_lengths,
        stiffness=d.stiffness,
        bar_diameter=2 * d.bar_radius,
        t_end=duration,
    )


@pytest.mark.parametrize("integrator", ["rk4", "euler", "implicit", "implicitfast"])
def test_plant_step_is_mj_step_bit_for_bit(integrator):
    d = Design.paper()
    plant = MujocoPlant(d, integrator=integrator)
    m, data = plant.model, mujoco.MjData(plant.model)
    rng = np.random.default_rng(4)
    plant.reset(*random_state(rng))
    data.qpos[:], data.qvel[:] = plant.data.qpos, plant.data.qvel
    for i in range(50):
        rest = d.prestress.rest_lengths * (1 + 0.01 * rng.standard_normal(12))
        plant.set_tendons(rest, d.stiffness / rest)
        plant.step()
        mujoco.mj_step(m, data)
        assert np.array_equal(plant.data.qpos, data.qpos) and np.array_equal(
            plant.data.qvel, data.qvel
        ), i


@pytest.mark.slow
def test_physics_model_without_meshes_steps_bit_for_bit_like_the_full_model():
    d = Design.paper()
    full = MujocoPlant(d)
    lean = MujocoPlant(d, generated=full.generated, model=physics_model(full.generated))
    assert lean.model.nmesh == 0 and full.model.nmesh > 0
    q, qd = random_state(np.random.default_rng(7))
    for p in (full, lean):
        p.reset(q, qd)
        for _ in range(100):
            p.step()
    assert np.array_equal(full.data.qpos, lean.data.qpos) and np.array_equal(
        full.data.qvel, lean.data.qvel
    )
    # its small arena holds what a step needs with the 100× margin PHYSICS_MEMORY promises
    used = lean.data.maxuse_arena + lean.data.maxuse_stack
    assert 0 < used and 100 * used <= lean.model.narena, (used, lean.model.narena)


def _fly_both_from_rest_kicked(monkeypatch, velocity, n=5):
    """(fast, reference): the paper's controller from the equilibrium with q̇ = ``velocity``, n steps
    held at q_g."""
    from tensegrity_mj.compiled.closed_loop import Domain, run_closed_loop

    d = Design.paper()
    out = []
    for enabled in (True, False):
        monkeypatch.setattr(kernels, "ENABLED", enabled)
        plant = MujocoPlant(d)
        tracker = ex.design_tracker(plant, d, (1, 2, 3, 4, 5, 6), ControllerParams.paper())
        q_g = plant.read().q
        plant.reset(q_g, velocity)
        desired = (
            np.arange(n) * plant.dt,
            np.tile(q_g, (n, 1)),
            np.zeros((n, 6)),
            np.zeros((n, 6)),
        )
        out.append(
            run_closed_loop(
                plant,
                tracker,
                desired,
                Domain.paper(q_g, d.base_side),
                passive_rest_lengths=d.prestress.rest_lengths,
                stiffness=d.stiffness,
                bar_diameter=2 * d.bar_radius,
                t_end=(n - 1) * plant.dt,
            )
        )
    return out


@pytest.mark.slow
@needs_numba
def test_divergence_on_the_fast_path_is_reported_as_on_the_reference(monkeypatch, capfd):
    # above MuJoCo's 1e10 bound on qvel: the first step diverges
    fast, ref = _fly_both_from_rest_kicked(monkeypatch, [0, 0, 0, 0, 0, 2e10])
    assert ref.faults[-1].kind == "divergence" and "QVEL" in ref.stop_reason and len(ref.t) == 1
    assert [f.as_dict() for f in fast.faults] == [f.as_dict() for f in ref.faults]
    assert fast.stop_reason == ref.stop_reason and len(fast.t) == len(ref.t)
    captured = capfd.readouterr()
    assert (
        "WARNING" not in captured.out + captured.err
    )  # MuJoCo's own print is silenced; the fault says it


@pytest.mark.slow
@needs_numba
@pytest.mark.parametrize("speed,ends", [(1e50, "divergence"), (1e150, "singular_active_set")])
def test_a_non_finite_command_stops_both_paths_alike(speed, ends, monkeypatch):
    """States far beyond round-off: at 1e50 m/s the command is still finite and MuJoCo's step
    diverges; at 1e150 m/s the command overflows (an invertible A^a, NaN rest lengths) and the cabin
    stops as singular."""
    fast, ref = _fly_both_from_rest_kicked(monkeypatch, [0, 0, 0, 0, 0, speed])
    assert ref.faults[-1].kind == ends
    assert [f.as_dict() for f in fast.faults] == [f.as_dict() for f in ref.faults]
    assert fast.stop_reason == ref.stop_reason and len(fast.t) == len(ref.t)


@pytest.mark.slow
def test_no_numba_environment_variable_forces_the_reference_path():
    import os
    import subprocess
    import sys

    code = "from tensegrity_mj.compiled import kernels; print(kernels.enabled())"
    out = subprocess.run(
        [sys.executable, "-c", code],
        capture_output=True,
        text=True,
        check=True,
        env={**os.environ, "TENSEGRITY_MJ_NO_NUMBA": "1"},
    )
    assert out.stdout.strip() == "False"


def test_the_kernels_mujoco_constants_are_mujocos():
    """The compiled path names MuJoCo's enums by value (it cannot import mujoco): they must
    match."""
    assert kernels.STAGE_POS == int(mujoco.mjtStage.mjSTAGE_POS)
    assert (
        kernels.INT_EULER,
        kernels.INT_RK4,
        kernels.INT_IMPLICIT,
        kernels.INT_IMPLICITFAST,
    ) == tuple(
        int(getattr(mujoco.mjtIntegrator, f"mjINT_{n}"))
        for n in ("EULER", "RK4", "IMPLICIT", "IMPLICITFAST")
    )
    assert tuple(kernels.MUJOCO_FUNCTIONS[i] for i in (kernels.FN_RK4, kernels.FN_SOLVEM)) == (
        "mj_RungeKutta",
        "mj_solveM",
    )


@pytest.mark.slow
def test_a_model_that_compares_forward_and_inverse_dynamics_stays_on_the_reference():
    """mjENBL_FWDINV adds a comparison to mj_step that the compiled step does not make."""
    from tensegrity_mj.compiled import fast_path

    d = Design.paper()
    plant = MujocoPlant(d)
    ctrl = TrackingController(
        ex.design_tracker(plant, d, (1, 2, 3, 4, 5, 6), ControllerParams.paper()),
        d.prestress.rest_lengths,
        np.full(12, d.stiffness),
    )
    assert fast_path.applies([plant], ctrl) == kernels.enabled()
    plant.model.opt.enableflags |= int(mujoco.mjtEnableBit.mjENBL_FWDINV)
    assert not fast_path.applies([plant], ctrl)
