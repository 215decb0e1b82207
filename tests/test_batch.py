"""The batch: many cabins at once, each flown as it would be alone.

Both paths run (the compiled fast path and, with the kernels off, the plain reference loop):
on each, a batch of one equals the single-cabin run bit for bit (the same code on the same
MuJoCo state, step by step), and each cabin of a batch equals its own run — the cabins do
not interact, whatever the thread count.
"""

import dataclasses

import numpy as np
import pytest

from tensegrity_mj.compiled import kernels
from tensegrity_mj.errors import TensegrityError
from tensegrity_mj.model.design import Design
from tensegrity_mj.studies import experiments as ex
from tensegrity_mj.studies.batch import run_batch


def _same(a, b):
    assert a.keys() == b.keys()
    for k in a:
        assert np.array_equal(a[k], b[k], equal_nan=a[k].dtype.kind == "f"), k


@pytest.fixture(params=["fast", "reference"])
def path(request, monkeypatch):
    """Run the test on the compiled fast path and on the reference loop."""
    if request.param == "fast":
        if not kernels.enabled():
            pytest.skip("numba not installed (or TENSEGRITY_MJ_NO_NUMBA set)")
    else:
        monkeypatch.setattr(kernels, "ENABLED", False)
    return request.param


@pytest.mark.slow
@pytest.mark.parametrize("factor", [1.0, 1.5])
def test_batch_of_one_equals_the_single_simulation_loop(factor, path):
    d = Design.paper()
    single = ex.run_experiment({1.0: "robust-nominal", 1.5: "robust-plus"}[factor], duration=0.3)
    run = run_batch(
        [ex.perturbed(d, factor)], d, scenario="robust-nominal", duration=0.3, nthread=1
    )
    _same(single.result.arrays(), run.results[0].arrays())
    assert [f.as_dict() for f in single.result.faults] == [
        f.as_dict() for f in run.results[0].faults
    ]


@pytest.mark.slow
def test_each_simulation_of_a_batch_equals_its_own_run(path):
    d = Design.paper()
    cabins = [
        ex.perturbed(d, 0.5),
        d,
        dataclasses.replace(d, mass=170.0, inertia=(250.0, 450.0, 600.0)),
    ]
    run = run_batch(cabins, d, scenario="robust-nominal", duration=0.2, nthread=2)
    alone = run_batch([cabins[2]], d, scenario="robust-nominal", duration=0.2, nthread=1)
    _same(run.results[2].arrays(), alone.results[0].arrays())
    assert run.steps == 3 * 200
    assert not np.array_equal(run.results[0].q, run.results[1].q)


@pytest.mark.slow
def test_thread_count_does_not_change_the_results():
    if not kernels.enabled():
        pytest.skip("numba not installed")
    d = Design.paper()
    cabins = [ex.perturbed(d, f) for f in (0.6, 0.8, 1.0, 1.2, 1.4)]
    one = run_batch(cabins, d, duration=0.1, nthread=1)
    every = run_batch(cabins, d, duration=0.1, nthread=0)
    for a, b in zip(one.results, every.results, strict=False):
        _same(a.arrays(), b.arrays())


def test_batch_refuses_cabins_that_differ_elsewhere():
    d = Design.paper()
    with pytest.raises(TensegrityError, match="only in mass and inertia"):
        run_batch([dataclasses.replace(d, stiffness=6000.0)], d, duration=0.1)
    with pytest.raises(TensegrityError, match="duration"):
        run_batch([d], d, duration=-1.0)
    with pytest.raises(TensegrityError, match="at least one cabin"):
        run_batch([], d, duration=0.1)
