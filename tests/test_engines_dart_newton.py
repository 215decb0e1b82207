"""DART and Newton on a design no other test uses, against the independent analytic model.

``tests/test_engines.py`` puts every engine (these two included) through the Plant protocol on
the paper's design and one other. Here a third design, seen nowhere else, is

* left free from a perturbation of its equilibrium on every integrator of each engine, over two
  steps: the error against the analytic reference (DOP853 at 1e-13) stays within the threshold
  the validation suite derives for the integrator (its one-step matrix on the linearised
  structure, the float type, the engine's equilibrium offset), and the observed order of
  convergence is the predicted one (first order for semi-implicit Euler);
* flown by the paper's controller along a smooth heave-and-roll motion, against the same flight
  on the analytic plant: within the closed-loop threshold of the suite (the engine's measured
  one-period error, carried by the loop's contraction rate γ);
* simulated and flown from the command line (``simulate``, ``fly`` with ``--backend``).
"""

import importlib.util
import json
import sys

import numpy as np
import pytest

from analytic.dynamics import AnalyticModel
from tensegrity_mj.errors import TensegrityError
from tensegrity_mj.model.design import Design
from tensegrity_mj.plants import ENGINES, make_plant
from validation import thresholds as th
from validation.cases import PERTURBATION, PERTURBATION_RATE, one_step_errors
from validation.engines import KIND_BY_NAME
from validation.error_model import Linearisation, predict_free_response
from validation.harness import errors, free_response, observed_order, reference

UNSEEN = Design.from_degrees(
    55.0,
    55.0,
    bar_length=4.6,
    base_side=3.1,
    stiffness=6000.0,
    mass=120.0,
    inertia=(220.0, 260.0, 330.0),
    pretension=2400.0,
)
DURATION = 1.0  #: s of free response
SAMPLE = 0.04  #: s, a multiple of every step below
#: steps per engine: float64 DART at the control period and twice it; float32 Newton where its
#: truncation error stands far above the float32 floor (as the validation suite's ladders)
STEPS = {"dart": (2e-3, 1e-3), "newton": (2e-2, 1e-2)}
CASES = [(name, integrator) for name in STEPS for integrator in ENGINES[name].integrators]


def _installed(name):
    return all(importlib.util.find_spec(p) is not None for p in ENGINES[name].packages)


def _skip_missing(name):
    if not _installed(name):
        pytest.skip(f"{name} is not installed (pip install 'tensegrity-mj[engines]')")


@pytest.fixture(scope="module")
def unseen():
    lin = Linearisation.of(UNSEEN)
    t_eval = np.arange(int(round(DURATION / SAMPLE)) + 1) * SAMPLE
    ref = reference(UNSEEN, lin.q_g + PERTURBATION, PERTURBATION_RATE, t_eval, stop_on_slack=True)
    assert (
        ref.status == "done"
    )  # no tendon slackens: the response is the smooth one the model predicts
    return lin, ref, float(np.abs(lin.q_g).max())


@pytest.mark.parametrize("name,integrator", CASES, ids=[f"{n}-{i}" for n, i in CASES])
def test_free_response_of_an_unseen_design_converges_at_the_predicted_order(
    name, integrator, unseen
):
    _skip_missing(name)
    lin, ref, scale = unseen
    kind = KIND_BY_NAME[integrator]
    measured, predicted, usable = [], [], []
    offset = None
    for dt in STEPS[name]:
        plant = make_plant(name, UNSEEN, dt=dt, integrator=integrator)
        if offset is None:  # its own equilibrium vs the analytic one (the step does not move it)
            plant.reset_equilibrium()
            offset = float(np.abs(plant.read().q - lin.q_g).max())
        resp = free_response(plant, lin.q_g + PERTURBATION, PERTURBATION_RATE, DURATION, SAMPLE)
        err = max(errors(resp, ref))
        pred = predict_free_response(
            lin, kind, dt, PERTURBATION, PERTURBATION_RATE, DURATION, SAMPLE
        ).max_err
        steps = int(round(DURATION / dt))
        # the suite's threshold: 2 × (linear-model error + u·S·√N + 1e-13·S + equilibrium offset)
        assert err <= th.free_response(pred, plant.precision, scale, steps, offset), (dt, err, pred)
        measured.append(err)
        predicted.append(pred)
        usable.append(pred >= 3 * th.rounding_floor(plant.precision, scale, steps))
    assert all(usable)  # the order is observable on these steps: truncation ≫ rounding
    order, expected = observed_order(STEPS[name], measured), observed_order(STEPS[name], predicted)
    # the expected slope is that of the first-order semi-implicit Euler step's own predictions on
    # this ladder (1.0 on fine steps, up to 1.3 on Newton's coarse float32 ones, where ω·dt
    # reaches 0.4); the measured one within the suite's ±0.3 of it: a second-order method
    # (slope ≥ 2) or a step that loses accuracy fails
    assert abs(order - expected) <= th.order_tolerance(1), (order, expected)


@pytest.mark.parametrize("name,integrator", CASES, ids=[f"{n}-{i}" for n, i in CASES])
def test_every_integrators_accelerations_at_speed_match_the_analytic_model(
    name, integrator, unseen
):
    # tests/test_engines.py checks the default integrator; Newton's other solvers read their
    # accelerations from their own probe step (XPBD's from its poses), so each is checked here
    _skip_missing(name)
    lin, _, _ = unseen
    plant = make_plant(name, UNSEEN, integrator=integrator)
    q = lin.q_g + PERTURBATION
    plant.reset(q, PERTURBATION_RATE)
    expected = AnalyticModel(UNSEEN, "rigid").qdd(q, PERTURBATION_RATE)
    # as tests/test_engines.py: rounding ~1e3 u relative to |q̈| (forces ~1e3 N on ~1e2 kg) × 10
    u = th.unit_roundoff(plant.precision)
    assert np.abs(plant.acceleration() - expected).max() <= 1e4 * u * np.abs(expected).max()


def _heave_and_roll(q_g, dt: float, duration: float):
    """A smooth desired motion from rest at q_g: heave 2 cm × (1 − cos ωt), roll 1° × (1 − cos ωt)
    (q̇^d(0) = 0, so the loop starts on it), sampled on the plant's step grid."""
    t = np.arange(int(round(duration / dt)) + 1) * dt
    rate = 2 * np.pi / 0.6  # rad/s: one cycle in 0.6 s
    shape = np.zeros(6)
    shape[1], shape[5] = np.radians(1.0), 0.02
    q = q_g + np.outer(1 - np.cos(rate * t), shape)
    qd = np.outer(rate * np.sin(rate * t), shape)
    qdd = np.outer(rate**2 * np.cos(rate * t), shape)
    return t, q, qd, qdd


def _fly(plant, duration: float):
    from tensegrity_mj.compiled.closed_loop import Domain, run_closed_loop
    from tensegrity_mj.control import ACTIVE_SADDLES, ControllerParams
    from tensegrity_mj.studies.experiments import design_tracker

    params = ControllerParams.paper()
    tracker = design_tracker(plant, UNSEEN, ACTIVE_SADDLES, params)
    plant.reset_equilibrium()
    q_g = plant.read().q
    result = run_closed_loop(
        plant,
        tracker,
        _heave_and_roll(q_g, plant.dt, duration),
        Domain.paper(q_g, UNSEEN.base_side),
        passive_rest_lengths=UNSEEN.prestress.rest_lengths,
        stiffness=np.full(12, UNSEEN.stiffness),
        bar_diameter=2 * UNSEEN.bar_radius,
        t_end=duration,
        on_fault="record",
    )
    return result, params


FLIGHT = 0.3  #: s: half a cycle of the motion (4 cm, 2°), at up to 0.21 m/s and 10.5°/s


@pytest.fixture(scope="module")
def analytic_flight():
    return _fly(make_plant("analytic", UNSEEN, dt=1e-3, integrator="dop853"), FLIGHT)[0]


@pytest.mark.parametrize("name", tuple(STEPS))
def test_an_unseen_design_flown_on_the_engine_agrees_with_the_analytic_plant(
    name, analytic_flight, unseen
):
    _skip_missing(name)
    _, _, scale = unseen
    ref = analytic_flight
    plant = make_plant(name, UNSEEN, dt=1e-3)
    run, params = _fly(plant, FLIGHT)
    assert run.stop_reason is None and len(run.t) == len(ref.t) and not run.faults
    # the cabin really moves: 4 cm of heave at the half cycle, far above any threshold
    assert np.abs(run.q[:, 5] - run.q[0, 5]).max() > 0.03
    dq_step, dqd_step = one_step_errors(plant, ref, UNSEEN, stride=10)
    offset = float(np.abs(run.q[0] - ref.q[0]).max())
    # the suite's closed-loop threshold: 2 × (offset + e/(1 − e^(−γ dt))), e the one-period error
    thr = th.closed_loop(offset, dq_step, dqd_step, plant.precision, scale, params.gamma, plant.dt)
    assert np.abs(run.q - ref.q).max() <= thr


@pytest.mark.parametrize("name", tuple(STEPS))
def test_simulate_and_fly_take_the_engine(name, tmp_path, capsys):
    _skip_missing(name)
    from tensegrity_mj.cli import main

    for command in (
        ["simulate", "elevator"],
        ["fly", "--aircraft", "paper", "--manoeuvre", "elevator"],
    ):
        out, summary = tmp_path / f"{command[0]}.npz", tmp_path / f"{command[0]}.json"
        args = [
            *command,
            "--backend",
            name,
            "--duration",
            "0.1",
            "-o",
            str(out),
            "--summary-json",
            str(summary),
        ]
        assert main(args) == 0
        assert out.exists() and json.loads(summary.read_text())["backend"] == name
        assert f"on {name}" in capsys.readouterr().out


@pytest.mark.parametrize("name,package", [("dart", "dartpy"), ("newton", "newton")])
def test_a_missing_package_is_a_one_line_error_naming_the_extra(name, package, monkeypatch):
    monkeypatch.setitem(sys.modules, package, None)  # import now raises ImportError
    with pytest.raises(
        TensegrityError,
        match=rf"^the {name} engine needs the Python package '{package}': "
        r"pip install 'tensegrity-mj\[engines\]'$",
    ):
        make_plant(name, Design.paper())


def test_unknown_integrators_name_the_engines_own():
    with pytest.raises(
        TensegrityError,
        match="unknown integrator 'rk4' for dart: choose one of semi_implicit_euler",
    ):
        make_plant("dart", Design.paper(), integrator="rk4")
    with pytest.raises(
        TensegrityError,
        match="unknown integrator 'vbd' for newton: choose one of featherstone, "
        "semi_implicit, xpbd$",
    ):
        make_plant("newton", Design.paper(), integrator="vbd")


def test_validate_all_runs_every_registered_engine():
    from validation.engines import KNOWN

    assert set(KNOWN) == set(ENGINES)
