"""All twelve tendons active (tensegrity_mj.all_tendon_control): eq 41 via a tension distribution.

What is checked: the first command at q_g is the prestress (no jump at the start); the
paper's elevator flies on MuJoCo with no slack where the six let tendon 11 go slack, and
tracks no worse; it flies on the analytic plant; the guarantee (eq 39) holds with the β3 of
the all-tendon bounds; a force no tensions within the bounds can deliver is the
``tension_infeasible`` fault, recorded or stopping like the others; the CLI's ``--active all``.
"""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from analytic.bounds import controller_bounds
from analytic.dynamics import AnalyticModel
from analytic.statics import equilibrium
from tensegrity_mj.all_tendon_control import ALL_TENDONS, AllTendonController
from tensegrity_mj.cli import main
from tensegrity_mj.compiled.closed_loop import Domain, run_closed_loop
from tensegrity_mj.control import ControllerParams, DesiredState
from tensegrity_mj.loop.monitors import detect_faults
from tensegrity_mj.model.design import Design
from tensegrity_mj.plants.base import PlantReadings
from tensegrity_mj.studies.experiments import prepare_run as prepare_flight
from tensegrity_mj.studies.experiments import run_experiment
from tensegrity_mj.tension_distribution import TensionLimits


def test_first_command_at_rest_at_the_equilibrium_is_the_prestress():
    """u = 0 at rest at q_g, and the distribution's reference is T(q_g): T = T(q_g), prestress l_r.

    Rounding only: l_r = k l/(k + T) from T = (k/l_r0)(l − l_r0) returns l_r0 to a few ε.
    """
    s = prepare_flight("elevator", active="all", duration=0.01)
    ctrl = AllTendonController.designed(s.controller_setup())
    r = s.equilibrium
    cmd = ctrl(r, DesiredState(0.0, r.q, np.zeros(6), np.zeros(6)))
    assert not cmd.infeasible and not cmd.slack.any()
    np.testing.assert_allclose(cmd.requested_tensions, ctrl.reference, rtol=1e-12)
    np.testing.assert_allclose(cmd.rest_lengths, s.nominal.prestress.rest_lengths, rtol=1e-13)
    np.testing.assert_allclose(cmd.spring_rates, s.nominal.stiffness / cmd.rest_lengths, rtol=0)


@pytest.mark.slow
def test_papers_elevator_with_all_twelve_has_no_slack_and_tracks_no_worse_than_the_six():
    """Over 2.2 s (past the six's first slack tendon, 11 at 1.94 s) on MuJoCo."""
    six = run_experiment("elevator", duration=2.2).summary()
    assert six["slack_events"] and six["slack_events"][0]["detail"].startswith("tendon 11")
    exp = run_experiment("elevator", active="all", duration=2.2)
    s = exp.summary()
    assert s["controller_name"] == "all-tendons" and s["active_tendons"] == list(ALL_TENDONS)
    assert not s["slack_events"]
    assert not [f for f in s["faults"] if f["kind"] != "desired_left_domain"]
    assert s["min_tension"] >= 50.0 - 1e-6  # T_min, up to the solver's 1e-9 relative tolerance
    assert s["guarantee_holds"]
    assert s["max_tracking_error"] <= six["max_tracking_error"]
    # no jumps: at 1 ms the tensions move ~1 N a step (measured 1.1 N); an active-set change that
    # jumped would move a tendon by a share of its ~600 N
    assert np.abs(np.diff(exp.result.tensions, axis=0)).max() < 5.0
    rates = s["max_rest_length_rate"]
    assert len(rates) == 12 and all(0.0 < v < 10.0 for v in rates)  # every winch works, m/s scale
    most = list(np.nanmax(exp.result.tensions, axis=0))
    assert s["max_tension_per_tendon"] == pytest.approx(most)


def test_flies_on_the_analytic_plant():
    s = run_experiment("elevator", backend="analytic", active="all", duration=0.3).summary()
    assert s["guarantee_holds"] and not s["faults"] and s["min_tension"] > 50.0


def test_guarantee_with_the_all_tendon_bounds():
    """β3 of ``bounds --active all`` is the mass uncertainty's weight; eq 39 holds with it."""
    d = Design.paper()
    q_g = equilibrium(d).q
    b = controller_bounds(d, q_g, ALL_TENDONS)
    # F = u0 + μ g e6 with u0 = −M_t g e6 up to the equilibrium's residual (Newton, 1e-10 relative)
    assert b.beta3 == pytest.approx(50.0 * d.gravity, rel=1e-8)
    params = ControllerParams(beta=(b.beta0, 700.0, 500.0, b.beta3 * (1 + 1e-6)))
    s = run_experiment("elevator", active="all", duration=1.0, params=params).summary()
    assert s["guarantee_holds"] and s["max_tracking_error"] < params.r


class FixedPosePlant:
    """A cabin held at q_g whose tendon map weakens ×0.01 from step ``at``: then no bounded T."""

    name, dt, integrator, precision = "fixed", 1e-3, "none", "float64"

    def __init__(self, at: int):
        self.design, self.at, self.k = Design.paper(), at, 0
        model = AnalyticModel(self.design)
        self.q = equilibrium(self.design).q
        self.lengths, self.jac = model.kin.lengths_and_jacobian(self.q)
        self.tensions = model.tensions(self.q)
        self.bars = np.stack(model.kin.bar_endpoints(self.q), axis=-2)

    def read(self):
        jac = self.jac * (0.01 if self.k >= self.at else 1.0)
        return PlantReadings(self.q.copy(), np.zeros(6), self.lengths.copy(), jac, self.bars)

    def set_tendons(self, rest, rates):
        pass

    def step(self):
        self.k += 1

    def acceleration(self):
        return np.zeros(6)


def _fly_fixed(on_fault: str, at: int = 10, n: int = 30):
    plant = FixedPosePlant(at)
    ctrl = AllTendonController(
        ControllerParams.paper(),
        plant.jac @ plant.tensions,
        plant.tensions,
        5000.0,
        TensionLimits(50.0, 10000.0),
    )
    t = np.arange(n) * plant.dt
    desired = (t, np.tile(plant.q, (n, 1)), np.zeros((n, 6)), np.zeros((n, 6)))
    return run_closed_loop(
        plant,
        ctrl,
        desired,
        Domain.paper(plant.q, 3.33),
        bar_diameter=0.1,
        t_end=t[-1],
        on_fault=on_fault,
    )


def test_no_tensions_within_bounds_is_a_recorded_fault_and_the_bounds_hold():
    r = _fly_fixed("record")
    hits = [f for f in r.faults if f.kind == "tension_infeasible"]
    assert len(hits) == 1 and hits[0].time == pytest.approx(10e-3)  # once, when it starts
    assert r.stop_reason is None and len(r.t) == 30
    # the closest tensions within the bounds were commanded: the bounds, not the force, gave way
    assert r.requested_tensions.shape == (30, 12)
    assert r.requested_tensions.min() >= 50.0 and r.requested_tensions.max() <= 10000.0
    assert (r.requested_tensions[10:] == 10000.0).any()


def test_no_tensions_within_bounds_stops_a_run_with_on_fault_stop():
    r = _fly_fixed("stop")
    assert "tension_infeasible" in r.stop_reason and len(r.t) == 11


def test_the_monitor_reports_infeasibility_when_it_starts():
    n = 6
    infeasible = np.array([False, True, True, False, True, True])
    faults, last = detect_faults(
        np.arange(n) * 0.1,
        np.zeros((n, 12), bool),
        np.ones(n),
        np.full(n, -1),
        np.ones(n),
        0.1,
        infeasible=infeasible,
    )
    starts = [(f.kind, round(f.time, 6)) for f in faults]
    assert starts == [("tension_infeasible", 0.1), ("tension_infeasible", 0.4)]
    assert last.tension_infeasible
    more, _ = detect_faults(
        [0.6], np.zeros((1, 12), bool), [1.0], [-1], [1.0], 0.1, last, infeasible=[True]
    )
    assert more == []  # still infeasible: not a new fault


def test_cli_simulate_and_bounds_with_active_all(tmp_path, capsys):
    out, summary = tmp_path / "run.npz", tmp_path / "run.json"
    assert (
        main(
            [
                "simulate",
                "elevator",
                "--active",
                "all",
                "--duration",
                "0.2",
                "-o",
                str(out),
                "--summary-json",
                str(summary),
            ]
        )
        == 0
    )
    assert "guarantee holds" in capsys.readouterr().out
    s = json.loads(summary.read_text())
    assert s["active_tendons"] == list(range(1, 13))
    assert s["units"]["max_rest_length_rate"].startswith("m/s")
    with np.load(out) as data:
        assert data["requested_tensions"].shape == (201, 12) and len(data["columns_active"]) == 12
    assert main(["inspect", str(out)]) == 0
    capsys.readouterr()
    assert main(["bounds", "--active", "all", "--model", "rigid", "--json"]) == 0
    b = json.loads(capsys.readouterr().out)["rigid"]
    assert b["beta3"] == pytest.approx(50.0 * 9.81, rel=1e-8) and b["paper_values_are_valid_bounds"]
    assert main(["simulate", "elevator", "--active", "1,2,3", "-o", str(tmp_path / "x.npz")]) == 2
    assert "six distinct tendon numbers in 1..12 (or all)" in capsys.readouterr().err
    assert not (tmp_path / "x.npz").exists()
    assert math.isfinite(s["max_tracking_error"])
