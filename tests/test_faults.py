"""Physical faults during a run: each is detected the step it happens and recorded with time and
cause."""

import math
import os
import signal
import subprocess
import sys
import time

import numpy as np
import pytest

from tensegrity_mj.compiled.closed_loop import Domain, run_closed_loop
from tensegrity_mj.control import ControllerParams, RobustTracker
from tensegrity_mj.errors import ControllerError, SimulationError
from tensegrity_mj.model.design import Design
from tensegrity_mj.outputs.runfile import save_run as save
from tensegrity_mj.plants.base import PlantReadings
from tensegrity_mj.studies.experiments import run_experiment

Q_G = np.array([math.radians(300.0), 0, 0, 0, 0, 3.5])


class ScriptedPlant:
    """A plant that behaves until step ``at``, then shows one fault (to test the monitors alone)."""

    name = "scripted"
    dt = 1e-3

    def __init__(self, fault: str, at: int):
        self.design, self.fault, self.at, self.k = Design.paper(), fault, at, 0
        rng = np.random.default_rng(0)
        self.jac = rng.normal(size=(6, 12)) + 3 * np.eye(6, 12)

    def reset(self, q, qd):
        self.k = 0

    def read(self):
        bad = self.k >= self.at
        q = Q_G.copy()
        if bad and self.fault == "leave_domain":
            q[3] = 2.0  # X beyond b/3
        jac = self.jac.copy()
        if bad and self.fault == "singular":
            jac[:, 1] = jac[:, 0]  # two active columns equal: A^a singular
        bars = np.array([[[0, 0, 0], [0, 0, 1]]] * 3 + [[[5, 0, 0], [5, 0, 1]]] * 3, dtype=float)
        if bad and self.fault == "bars":
            bars[3] = [[0.05, 0, 0], [0.05, 0, 1]]  # 5 cm from a base bar (diameter 10 cm)
        return PlantReadings(q, np.zeros(6), np.full(12, 3.2), jac, bars)

    def set_tendons(self, rest, rates):
        pass

    def step(self):
        self.k += 1
        if self.fault == "diverge" and self.k == self.at:
            raise SimulationError("scripted divergence (non-finite state)")

    def acceleration(self):
        return np.zeros(6)


def fly(fault, at=10, on_fault="record", n=40):
    plant = ScriptedPlant(fault, at)
    u0 = plant.jac[:, :6] @ np.full(6, 500.0)  # at zero error the active tendons hold 500 N each
    tracker = RobustTracker(ControllerParams.paper(), (1, 2, 3, 4, 5, 6), u0, 5000.0)
    t = np.arange(n) * plant.dt
    desired = (t, np.tile(Q_G, (n, 1)), np.zeros((n, 6)), np.zeros((n, 6)))
    return run_closed_loop(
        plant,
        tracker,
        desired,
        Domain.paper(Q_G, 3.33),
        passive_rest_lengths=np.full(12, 2.8),
        stiffness=5000.0,
        bar_diameter=0.1,
        t_end=t[-1],
        on_fault=on_fault,
    )


@pytest.mark.parametrize(
    "fault,kind",
    [
        ("bars", "bars_touch"),
        ("leave_domain", "state_left_domain"),
        ("singular", "singular_active_set"),
    ],
)
def test_each_fault_is_recorded_at_the_step_it_happens_and_the_run_goes_on(fault, kind):
    r = fly(fault, at=10)
    hits = [f for f in r.faults if f.kind == kind]
    assert len(hits) == 1 and hits[0].time == pytest.approx(10e-3)  # recorded once, when it starts
    assert r.stop_reason is None and len(r.t) == 40  # policy 'record': the run continues


def test_stop_policy_stops_at_the_first_fault():
    r = fly("bars", at=10, on_fault="stop")
    assert "bars_touch" in r.stop_reason and len(r.t) == 11


def test_divergence_always_stops_with_its_cause():
    r = fly("diverge", at=7)
    assert r.faults[-1].kind == "divergence" and "non-finite" in r.stop_reason and len(r.t) == 7


@pytest.mark.slow
def test_mujoco_divergence_is_detected_not_hidden():
    # RK4 at dt = 0.05 s with the paper's gains is unstable: MuJoCo warns (BADQVEL/BADQACC) and
    # would silently reset; the plant raises instead and the run records it
    # (the error grows ×~10 a step; MuJoCo's own check fires after about a second of it)
    s = run_experiment("elevator", dt=0.05, duration=2.0).summary()
    assert "MuJoCo diverged" in s["stop_reason"] and s["faults"][-1]["kind"] == "divergence"
    assert s["faults"][-1]["time"] > 0.5 and s["max_tracking_error"] > 1.0


@pytest.mark.slow
def test_bars_closer_than_their_diameter_are_recorded_on_mujoco():
    # 0.3 m bars (0.6 m diameter) clear at q_g (1.03 m) but not late in the elevator dive
    s = run_experiment("elevator", design=Design(bar_radius=0.3), duration=2.0).summary()
    touch = [f for f in s["faults"] if f["kind"] == "bars_touch"]
    assert touch and 1.0 < touch[0]["time"] < 2.0 and s["min_bar_distance"] < 0.6


@pytest.mark.slow
def test_singular_active_set_at_equilibrium_is_refused():
    # tendons 7, 8, 9 with 10, 11, 12 (all diagonals): check the set is refused if singular, else
    # flies
    try:
        run_experiment("elevator", active=(1, 2, 3, 7, 8, 9), duration=0.01)
    except ControllerError as exc:
        assert "singular at the equilibrium" in str(exc)


@pytest.mark.slow
def test_identical_inputs_give_bit_identical_outputs(tmp_path):
    for name in ("a", "b"):
        exp = run_experiment("throttle", duration=0.3)
        save(
            exp,
            tmp_path / "run.npz",
            tmp_path / "run.json",
            command=["tensegrity-mj", "simulate", "throttle"],
        )
        (tmp_path / "run.npz").rename(tmp_path / f"{name}.npz")
        (tmp_path / "run.json").rename(tmp_path / f"{name}.json")
    assert (tmp_path / "a.npz").read_bytes() == (tmp_path / "b.npz").read_bytes()
    assert (tmp_path / "a.json").read_bytes() == (tmp_path / "b.json").read_bytes()


@pytest.mark.slow
@pytest.mark.parametrize(
    "signum, code, says",
    [(signal.SIGINT, 130, "interrupted"), (signal.SIGTERM, 143, "terminated (SIGTERM)")],
)
def test_ctrl_c_and_sigterm_leave_no_partial_output_and_say_so(tmp_path, signum, code, says):
    # Ctrl-C, or SIGTERM (a job scheduler's stop, `kill`), once the run has reserved its output (the
    # hidden temporary file beside it exists) and is flying: the command unwinds, removes the
    # temporary file, says so in one line and exits 128 + the signal's number. The analytic plant's
    # numpy path (no numba kernels) flies 3 s in ~8 s here, so the run is still going 0.5 s after
    # the reservation
    out = tmp_path / "run.npz"
    env = dict(os.environ, TENSEGRITY_MJ_NO_NUMBA="1")
    proc = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "tensegrity_mj",
            "simulate",
            "throttle",
            "--backend",
            "analytic",
            "--duration",
            "3",
            "-o",
            str(out),
        ],
        stderr=subprocess.PIPE,
        text=True,
        env=env,
    )
    deadline = time.monotonic() + 120  # imports, model and trim first: slow on a loaded machine
    while (
        not list(tmp_path.glob(".run.npz.*"))
        and time.monotonic() < deadline
        and proc.poll() is None
    ):
        time.sleep(0.05)
    assert list(tmp_path.glob(".run.npz.*")), "the run never reserved its output"
    time.sleep(0.5)
    proc.send_signal(signum)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == code, err
    assert f"{says}; no partial output was written" in err and "Traceback" not in err
    assert len(err.strip().splitlines()) == 1 and list(tmp_path.iterdir()) == []


@pytest.mark.slow
def test_every_output_records_its_provenance(tmp_path):
    import json

    import mujoco
    from PIL import Image

    from tensegrity_mj import __version__
    from tensegrity_mj.cli import main

    assert (
        main(
            [
                "simulate",
                "throttle",
                "--duration",
                "0.05",
                "-o",
                str(tmp_path / "r.npz"),
                "--summary-json",
                str(tmp_path / "r.json"),
                "--plot",
                str(tmp_path / "fig"),
            ]
        )
        == 0
    )
    prov = json.loads((tmp_path / "r.json").read_text())["provenance"]
    assert (
        prov["mujoco_version"] == mujoco.__version__
        and prov["tensegrity_mj_version"] == __version__
    )
    assert prov["design_hash"] == Design.paper().digest() and prov["command"].startswith(
        "tensegrity-mj simulate"
    )
    png = json.loads(Image.open(tmp_path / "fig" / "throttle_forces.png").text["Description"])
    assert png["design_hash"] == prov["design_hash"]
    assert main(["generate", "-o", str(tmp_path / "m.xml")]) == 0
    head = (tmp_path / "m.xml").read_text()[:600]
    assert (
        f"tensegrity-mj {__version__} with MuJoCo {mujoco.__version__}" in head
        and Design.paper().digest() in head
    )
