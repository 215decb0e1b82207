"""Every engine behind the Plant protocol: state round trip, Jacobian, dead band, dynamics, energy,
equilibrium.

Each engine runs on the paper's design and on one other. Tolerances follow from the engine's
floating-point type: unit roundoff u = 2⁻⁵³ (float64) or 2⁻²⁴ (MuJoCo Warp's and Newton's float32).
"""

import importlib
import math
import sys

import numpy as np
import pytest

from analytic.dynamics import AnalyticModel
from tensegrity_mj.errors import TensegrityError
from tensegrity_mj.model.design import Design
from tensegrity_mj.plants import ENGINES, Plant, make_plant
from validation import thresholds as th
from validation.engines import KIND_BY_NAME
from validation.error_model import Linearisation, predict_free_response

DESIGNS = {
    "paper": Design.paper(),
    "compact": Design.from_degrees(
        50.0,
        45.0,
        bar_length=4.0,
        base_side=3.0,
        mass=80.0,
        inertia=(100.0, 120.0, 150.0),
        pretension=1500.0,
    ),
}
NAMES = ("mujoco", "mujoco-warp", "drake", "pybullet", "dart", "newton", "analytic")
DQ = np.array([0.03, 0.02, -0.025, 0.03, -0.02, 0.04])
QD = np.array([0.05, -0.04, 0.03, -0.05, 0.04, 0.06])


def _installed(name):
    return all(importlib.util.find_spec(p) is not None for p in ENGINES[name].packages)


def _engine_case(name: str, design: str):
    """Every engine on the paper's design; the second design and MuJoCo Warp (its kernels compile
    and run on Warp's CPU device here: seconds per case) only in the full suite."""
    slow = design != "paper" or name == "mujoco-warp"
    return pytest.param(
        (name, design), marks=pytest.mark.slow if slow else (), id=f"{name}-{design}"
    )


@pytest.fixture(scope="module", params=[_engine_case(n, d) for n in NAMES for d in DESIGNS])
def engine(request):
    name, design_name = request.param
    if not _installed(name):
        pytest.skip(f"{name} is not installed (pip install 'tensegrity-mj[engines]')")
    d = DESIGNS[design_name]
    plant = make_plant(name, d)
    return plant, d, Linearisation.of(d), th.unit_roundoff(plant.precision)


def test_plant_speaks_the_protocol(engine):
    plant, d, _, _ = engine
    assert isinstance(plant, Plant)
    assert (
        plant.precision in ("float64", "float32")
        and plant.integrator == ENGINES[plant.name].integrators[0]
    )
    assert plant.dt > 0 and plant.design is d


def test_state_round_trip_and_time(engine):
    plant, _, lin, u = engine
    q0 = lin.q_g + DQ
    plant.reset(q0, QD)
    r = plant.read()
    # paper coordinates → the engine's quaternion and velocity convention → back: a few roundings of
    # a state of size S = |ψ| ≈ 5.2 (float32 engines store the state itself in float32): 16 u S
    assert np.abs(r.q - q0).max() <= 16 * u * 5.3
    assert np.abs(r.qd - QD).max() <= 16 * u * 5.3
    assert plant.time == 0.0
    plant.step()
    plant.step()
    assert plant.time == pytest.approx(2 * plant.dt, rel=1e-12)
    plant.reset(q0, QD)
    assert plant.time == 0.0


def test_reset_restores_the_prestress_tendons(engine, request):
    plant, d, lin, _ = engine
    plant.reset(lin.q_g, np.zeros(6))
    before = plant.energy()
    plant.set_tendons(
        d.prestress.rest_lengths * 0.99, d.stiffness / (d.prestress.rest_lengths * 0.99)
    )
    plant.reset(lin.q_g, np.zeros(6))
    assert plant.energy() == pytest.approx(before, rel=1e-9)


def test_readings_and_jacobian_against_finite_differences(engine):
    plant, d, lin, u = engine
    q = lin.q_g + DQ
    plant.reset(q, np.zeros(6))
    r = plant.read()
    model = AnalyticModel(d, "rigid")
    # lengths from the engine's own kinematics (MuJoCo: its tendons; Drake: its poses) vs the
    # analytic closed form: both exact to rounding of lengths ≤ 10 m (MJCF numbers carry 12 digits)
    tol_l = max(64 * u, 1e-11) * 10
    assert np.abs(r.lengths - model.tendon_lengths(q)).max() <= tol_l
    assert r.bars.shape == (6, 2, 3) and r.jacobian.shape == (6, 12)
    # central differences of the engine's own lengths: truncation h²·l‴/6 (l‴ ≲ 10 /m²) plus
    # rounding of the lengths ε·l/h; h = 1e-6 (float64) or 1e-3 (float32, ε·l/h ≈ 6e-4)
    h = 1e-6 if plant.precision == "float64" else 1e-3
    fd = np.empty((6, 12))
    for j in range(6):
        step = np.zeros(6)
        step[j] = h
        plant.reset(q + step, np.zeros(6))
        up = plant.read().lengths
        plant.reset(q - step, np.zeros(6))
        fd[j] = (up - plant.read().lengths) / (2 * h)
    assert np.abs(fd - r.jacobian).max() <= 10 * (h * h * 10 / 6 + tol_l / h)


def test_dynamics_at_speed_match_the_analytic_model(engine):
    # q̈ at a moving state with the prestress tendons: rigid-body dynamics, gyroscopic terms and
    # the velocity conventions (world vs body angular velocity) all enter
    plant, d, lin, u = engine
    q = lin.q_g + DQ
    plant.set_tendons(
        d.prestress.rest_lengths, d.stiffness / d.prestress.rest_lengths
    )  # before reset: MuJoCo's
    plant.reset(
        q, QD
    )  # reset keeps them and evaluates q̈ there (its acceleration() reads that forward pass)
    expected = AnalyticModel(d, "rigid").qdd(q, QD)
    # q̈ sums forces of ~1e3 N over masses ~1e2 kg and inertias ~3e2 kg m²: rounding ~1e3 u relative
    # to |q̈|, and the MJCF's 12 digits (5e-12) on the MuJoCo engines
    assert (
        np.abs(plant.acceleration() - expected).max() <= max(1e4 * u, 1e-9) * np.abs(expected).max()
    )


def test_pull_only_dead_band(engine):
    # a tendon shorter than its rest length does not push: one step with three slack tendons is the
    # step with those tendons removed (spring rate 0); made taut again, they pull
    plant, d, lin, u = engine
    q = lin.q_g + DQ
    lengths = AnalyticModel(d, "rigid").tendon_lengths(q)
    rest = d.prestress.rest_lengths.copy()
    slack_idx = [0, 6, 9]
    rest[slack_idx] = lengths[slack_idx] + np.array([0.01, 0.05, 0.2])
    rates = d.stiffness / rest
    removed = rates.copy()
    removed[slack_idx] = 0.0
    taut = rest.copy()
    taut[slack_idx] = lengths[slack_idx] - 0.01

    def one_step(rest_lengths, spring_rates):
        plant.reset(q, QD)
        plant.set_tendons(rest_lengths, spring_rates)
        plant.step()
        return plant.read()

    a, b, c = one_step(rest, rates), one_step(rest, removed), one_step(taut, d.stiffness / taut)
    # identical forces, so identical steps up to rounding of the state (16 u S, as the round trip)
    assert np.abs(a.q - b.q).max() <= 16 * u * 5.3 and np.abs(a.qd - b.qd).max() <= 16 * u * 5.3
    # taut, the three tendons pull with ~(k/l_r)·0.01 m ≈ 1e2 N: q̇ moves by ~F dt / M ≳ 1e-4 in one
    # step
    assert np.abs(c.qd - a.qd).max() > 1e-5


def test_energy_conserved_within_the_integrators_bound(engine):
    plant, d, lin, u = engine
    dt = (
        plant.dt if plant.precision == "float64" else 1e-2
    )  # float32: where truncation stands above rounding
    if dt != plant.dt:
        plant = make_plant(plant.name, d, dt=dt)
    duration = 0.2 if plant.precision == "float64" else 0.4
    q0 = lin.q_g + DQ
    plant.reset(q0, QD)
    plant.set_tendons(
        d.prestress.rest_lengths, d.stiffness / d.prestress.rest_lengths
    )  # as the validation harness
    e = [plant.energy()]
    for _ in range(int(round(duration / dt))):
        plant.step()
        e.append(plant.energy())
    e = np.array(e)
    assert abs(e[0] - AnalyticModel(d, "rigid").energy(q0, QD)) <= max(64 * u, 1e-11) * abs(e[0])
    drift = np.abs(e - e[0]).max() / abs(e[0])
    steps = len(e) - 1
    kind = KIND_BY_NAME.get(plant.integrator)  # None: error-controlled
    if kind:
        pred = predict_free_response(lin, kind, dt, DQ, QD, duration, dt)
        bound = th.energy(pred.energy_abs / abs(e[0]), plant.precision, steps)
    else:  # error-controlled (Drake's runge_kutta3, the analytic DOP853)
        bound = th.energy_adaptive(
            getattr(plant, "accuracy", None) or plant.rtol, plant.precision, steps
        )
    assert drift <= bound


def test_equilibrium_is_the_engines_own_and_agrees_with_the_analytic_one(engine):
    plant, d, lin, u = engine
    plant.reset_equilibrium()
    r = plant.read()
    assert plant.time == 0.0 and np.all(r.qd == 0.0)
    residual = float(
        np.linalg.norm(AnalyticModel(d, "rigid").mass_matrix(r.q) @ plant.acceleration())
    )
    k = np.linalg.eigvalsh(lin.stiffness)
    assert np.abs(r.q - lin.q_g).max() <= th.equilibrium(residual, lin.residual, float(k[0]))
    force = float(AnalyticModel(d, "rigid").tensions(lin.q_g).sum() + d.mass * d.gravity)
    digits = 12 if plant.name == "mujoco" else None
    assert residual <= th.equilibrium_residual(plant.precision, force, float(k[-1]), 5.3, digits)


def test_missing_engine_package_is_a_one_line_error(monkeypatch, capsys):
    monkeypatch.setitem(sys.modules, "pybullet", None)  # import pybullet now raises ImportError
    with pytest.raises(
        TensegrityError,
        match=r"^the pybullet engine needs the Python package 'pybullet': "
        r"pip install 'tensegrity-mj\[engines\]'$",
    ):
        make_plant("pybullet", Design.paper())
    from tensegrity_mj.cli import main

    assert main(["validate", "-o", "unused", "--engines", "pybullet", "--quick"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "pip install 'tensegrity-mj[engines]'" in err[0]


def test_unknown_engine_and_integrator_are_one_line_errors():
    with pytest.raises(TensegrityError, match="unknown engine 'bullet'"):
        make_plant("bullet", Design.paper())
    with pytest.raises(TensegrityError, match="unknown integrator 'rk4' for drake"):
        make_plant("drake", Design.paper(), integrator="rk4")


def test_analytic_plant_runs_well_above_real_time():
    # the figure make bench reports; here only that it runs and says what it measured
    from tensegrity_mj.plants.analytic_plant import realtime_factor

    out = realtime_factor(duration=0.05)
    assert (
        out["steps"] == 50 and out["analytic_realtime_factor"] > 0 and math.isfinite(out["wall_s"])
    )
