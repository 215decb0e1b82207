"""Fast paths against their references: the record-mode loop against the per-step reference
loop, and the batched loop (mujoco.batch, vectorized controller) against run_closed_loop on a
MujocoPlant of the same cabin.

Each runs twice: on the numpy path (numba's kernels off), which must equal its reference bit
for bit, and on the compiled kernels (tensegrity_mj/loop/kernels.py), which compute the same maths
in another operation order. The batch of one against the single loop stays bit for bit on the
kernels too (the same kernel code on the same MuJoCo state); the kernel loop against the numpy
reference agrees to round-off, with the bound derived in
test_record_mode_loop_equals_the_per_step_reference.
"""

import dataclasses
import math

import numpy as np
import pytest

from tensegrity_mj.errors import TensegrityError
from tensegrity_mj.loop import experiments as ex
from tensegrity_mj.loop import kernels
from tensegrity_mj.loop.batch import run_batch
from tensegrity_mj.loop.closed_loop import run_closed_loop_reference
from tensegrity_mj.model.design import Design
from tensegrity_mj.model.mjcf import q_from_qpos
from tensegrity_mj.model.rotations import omega_matrix
from tensegrity_mj.plants.mujoco_plant import MujocoPlant


def _same(a, b):
    assert a.keys() == b.keys()
    for k in a:
        assert np.array_equal(a[k], b[k], equal_nan=a[k].dtype.kind == "f"), k


@pytest.fixture(params=["kernels", "numpy"])
def path(request, monkeypatch):
    """Run the test on the compiled kernels and on the numpy fallback."""
    if request.param == "kernels":
        if not kernels.enabled():
            pytest.skip("numba not installed (or TENSEGRITY_MJ_NO_NUMBA set)")
    else:
        monkeypatch.setattr(kernels, "ENABLED", False)
    return request.param


#: Kernel path against the numpy reference. Each step's arithmetic (quaternion → Euler angles,
#: closed-form Ω⁻¹ instead of LU, explicit sums, Gauss–Jordan A^a⁻¹ instead of LAPACK's) rounds
#: differently, by a few ε relative to each quantity (cond(A^a) ~ 1e2 amplifies T^a's to ~1e-13).
#: The closed loop is contracting (rate γ = 25/s), so such differences do not accumulate: q and
#: q̇ stay within ~1e3 ε ~ 1e-13 of each other over the run. Bounds with margin: q, q̇ to
#: 1e-10 (m, rad, per s); every other float history to 1e-9 of its largest magnitude (u is
#: Q ~ 1.75e4 times η, q̈ ~ M⁻¹ times the tensions). Flags, faults and stop reasons exactly.
KERNEL_ATOL = {"q": 1e-10, "qd": 1e-10}
KERNEL_RTOL = 1e-9


def _close(a, b):
    assert a.keys() == b.keys()
    for k in a:
        x, y = a[k], b[k]
        assert x.shape == y.shape and x.dtype == y.dtype, k
        if x.dtype.kind != "f":
            assert np.array_equal(x, y), k
            continue
        assert np.array_equal(np.isnan(x), np.isnan(y)), k
        scale = np.nanmax(np.abs(y)) if y.size else 0.0
        tol = KERNEL_ATOL.get(k, KERNEL_RTOL * scale)
        assert not y.size or np.nanmax(np.abs(x - y)) <= tol, (k, np.nanmax(np.abs(x - y)), tol)


def test_plant_state_conversion_is_the_reference_formula_bit_for_bit():
    plant = MujocoPlant(Design.paper())
    rng = np.random.default_rng(3)
    for _ in range(200):
        q = np.array([math.radians(300) + rng.uniform(-0.5, 0.5), *rng.uniform(-0.5, 0.5, 2), *rng.uniform(-1, 1, 2),
                      3.4])
        plant.reset(q, rng.standard_normal(6))
        r = plant.read()
        ref = q_from_qpos(plant.data.qpos)
        ref[0] += 2 * np.pi * np.round((q[0] - ref[0]) / (2 * np.pi))
        assert np.array_equal(r.q, ref)
        om = omega_matrix(ref[1], ref[2])
        assert np.array_equal(r.qd[:3], np.linalg.solve(om, plant.data.qvel[3:]))


@pytest.mark.parametrize("name", ["elevator", "robust-plus"])
def test_record_mode_loop_equals_the_per_step_reference(name, path, monkeypatch):
    # 2.2 s of elevator: the passive diagonals go slack and the dive leaves D (faults, stop)
    dur = 2.2 if name == "elevator" else 0.4
    fast = ex.run_experiment(name, duration=dur)
    monkeypatch.setattr(ex, "run_closed_loop", run_closed_loop_reference)
    ref = ex.run_experiment(name, duration=dur)
    (_same if path == "numpy" else _close)(fast.result.arrays(), ref.result.arrays())
    assert [f.as_dict() for f in fast.result.faults] == [f.as_dict() for f in ref.result.faults]
    assert fast.result.stop_reason == ref.result.stop_reason
    if name == "elevator":
        assert any(f.kind == "slack" for f in ref.result.faults) and ref.result.stop_reason


@pytest.mark.parametrize("factor", [1.0, 1.5])
def test_batch_of_one_equals_the_single_simulation_loop(factor, path):
    d = Design.paper()
    single = ex.run_experiment({1.0: "robust-nominal", 1.5: "robust-plus"}[factor], duration=0.3)
    run = run_batch([ex.perturbed(d, factor)], d, scenario="robust-nominal", duration=0.3, nthread=1)
    _same(single.result.arrays(), run.results[0].arrays())
    assert [f.as_dict() for f in single.result.faults] == [f.as_dict() for f in run.results[0].faults]


def test_each_simulation_of_a_batch_equals_its_own_run(path):
    d = Design.paper()
    cabins = [ex.perturbed(d, 0.5), d, dataclasses.replace(d, mass=170.0, inertia=(250.0, 450.0, 600.0))]
    run = run_batch(cabins, d, scenario="robust-nominal", duration=0.2, nthread=2)
    alone = run_batch([cabins[2]], d, scenario="robust-nominal", duration=0.2, nthread=1)
    _same(run.results[2].arrays(), alone.results[0].arrays())
    assert run.steps == 3 * 200
    assert not np.array_equal(run.results[0].q, run.results[1].q)


def test_batch_refuses_cabins_that_differ_elsewhere():
    d = Design.paper()
    with pytest.raises(TensegrityError, match="only in mass and inertia"):
        run_batch([dataclasses.replace(d, stiffness=6000.0)], d, duration=0.1)
    with pytest.raises(TensegrityError, match="duration"):
        run_batch([d], d, duration=-1.0)


def test_kernel_state_control_and_tensions_match_the_numpy_formulas_on_random_states():
    # one kernel call against MujocoPlant.read/acceleration and RobustTracker on random states
    # (angles up to ±0.5 rad, ψ near 300°): the same quantities to a few hundred ε
    if not kernels.enabled():
        pytest.skip("numba not installed")
    from tensegrity_mj.loop.batch import nominal_tracker
    from tensegrity_mj.model.mjcf import PSI0

    d = Design.paper()
    tracker, plant = nominal_tracker(d)
    k = np.full(12, d.stiffness)
    fp, ip = kernels.pack(tracker, k, PSI0, plant._site_flat, plant.model)
    rng = np.random.default_rng(5)
    hist, wk = np.full((1, kernels.WIDTH), np.nan), np.zeros(kernels.SCRATCH)
    for _ in range(100):
        q = np.array([math.radians(300) + rng.uniform(-0.5, 0.5), *rng.uniform(-0.5, 0.5, 2), *rng.uniform(-1, 1, 2),
                      3.4])
        plant.reset(q, rng.standard_normal(6))
        st = np.concatenate([d.prestress.rest_lengths, [q[0]]])
        des = kernels.desired_rows(*(q + 0.01 * rng.standard_normal((3, 6))))[None]
        r, qdd = plant.read(), plant.acceleration()
        spring, stiff = plant.model.tendon_lengthspring.copy(), plant.model.tendon_stiffness.copy()
        assert kernels.step_one(0, plant._qpos, plant._qvel, plant._qacc, plant._ten_J, plant._ten_length,
                                plant.data.site_xpos, spring, stiff, des, fp, ip, st, hist, wk) == 0
        h = hist[0]
        u = tracker.control(r.q, r.qd, des[0, 0:6], des[0, 6:12], des[0, 12:18])
        t_req, cond = tracker.active_tensions(u, r.jacobian[:, tracker.active_index])
        rest, slack = tracker.rest_lengths(t_req, r.lengths[tracker.active_index])
        eps = np.finfo(float).eps
        np.testing.assert_allclose(h[kernels.Q:kernels.Q + 6], r.q, rtol=0, atol=8 * eps * 6)
        np.testing.assert_allclose(h[kernels.QD:kernels.QD + 6], r.qd, rtol=0, atol=64 * eps * np.abs(r.qd).max())
        np.testing.assert_allclose(h[kernels.QDD:kernels.QDD + 6], qdd, rtol=0, atol=1e3 * eps * np.abs(qdd).max())
        np.testing.assert_allclose(h[kernels.U:kernels.U + 6], u, rtol=0, atol=1e3 * eps * np.abs(u).max())
        np.testing.assert_allclose(h[kernels.REQ:kernels.REQ + 6], t_req, rtol=0, atol=1e3 * cond * eps * np.abs(t_req).max())
        assert h[kernels.COND] == pytest.approx(cond, rel=1e-9)
        np.testing.assert_array_equal(h[kernels.SLACK:kernels.SLACK + 6] > 0.5, slack)
        np.testing.assert_allclose(spring[tracker.active_index, 1], rest, rtol=1e-12)
        np.testing.assert_allclose(stiff, k / spring[:, 1], rtol=1e-15)
        np.testing.assert_array_equal(h[kernels.BARS:].reshape(6, 2, 3), r.bars)


def test_no_numba_environment_variable_forces_the_numpy_path():
    import subprocess
    import sys

    code = "from tensegrity_mj.loop import kernels; print(kernels.enabled())"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True,
                         env={**__import__("os").environ, "TENSEGRITY_MJ_NO_NUMBA": "1"})
    assert out.stdout.strip() == "False"
