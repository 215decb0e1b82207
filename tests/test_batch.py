"""Fast paths against their references, bit for bit: the record-mode loop against the
per-step reference loop, and the batched loop (mujoco.batch, vectorized controller) against
run_closed_loop on a MujocoPlant of the same cabin."""

import dataclasses
import math

import numpy as np
import pytest

from tensegrity_mj import experiments as ex
from tensegrity_mj.batch import run_batch
from tensegrity_mj.design import Design
from tensegrity_mj.errors import TensegrityError
from tensegrity_mj.mjcf import q_from_qpos
from tensegrity_mj.plants.mujoco_plant import MujocoPlant
from tensegrity_mj.rotations import omega_matrix
from tensegrity_mj.simulation import run_closed_loop_reference


def _same(a, b):
    assert a.keys() == b.keys()
    for k in a:
        assert np.array_equal(a[k], b[k], equal_nan=a[k].dtype.kind == "f"), k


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
def test_record_mode_loop_equals_the_per_step_reference(name, monkeypatch):
    # 2.2 s of elevator: the passive diagonals go slack and the dive leaves D (faults, stop)
    dur = 2.2 if name == "elevator" else 0.4
    fast = ex.run_experiment(name, duration=dur)
    monkeypatch.setattr(ex, "run_closed_loop", run_closed_loop_reference)
    ref = ex.run_experiment(name, duration=dur)
    _same(fast.result.arrays(), ref.result.arrays())
    assert [f.as_dict() for f in fast.result.faults] == [f.as_dict() for f in ref.result.faults]
    assert fast.result.stop_reason == ref.result.stop_reason
    if name == "elevator":
        assert any(f.kind == "slack" for f in ref.result.faults) and ref.result.stop_reason


@pytest.mark.parametrize("factor", [1.0, 1.5])
def test_batch_of_one_equals_the_single_simulation_loop(factor):
    d = Design.paper()
    single = ex.run_experiment({1.0: "robust-nominal", 1.5: "robust-plus"}[factor], duration=0.3)
    run = run_batch([ex.perturbed(d, factor)], d, scenario="robust-nominal", duration=0.3, nthread=1)
    _same(single.result.arrays(), run.results[0].arrays())
    assert [f.as_dict() for f in single.result.faults] == [f.as_dict() for f in run.results[0].faults]


def test_each_simulation_of_a_batch_equals_its_own_run():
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
