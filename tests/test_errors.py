"""The two error families: bad input (TensegrityError, a ValueError) and a run that cannot
continue (SimulationError, not a ValueError); the CLI reports either as one line, exit code 2."""

import numpy as np
import pytest

from analytic.errors import AnalyticError, IntegrationError
from tensegrity_mj import errors
from tensegrity_mj.cli import main
from tensegrity_mj.model.design import Design
from tensegrity_mj.plants.mujoco_plant import MujocoPlant


def test_bad_input_is_a_value_error_and_a_run_failure_is_not():
    for cls in (errors.DesignError, errors.InfeasibleError, errors.ControllerError):
        assert issubclass(cls, errors.TensegrityError) and issubclass(cls, ValueError)
    assert issubclass(errors.SimulationError, RuntimeError)
    assert not issubclass(errors.SimulationError, (ValueError, errors.TensegrityError))
    # the analytic model's two families mirror these: bad input a ValueError, a failed integration
    # not
    assert issubclass(AnalyticError, ValueError) and issubclass(IntegrationError, RuntimeError)
    assert not issubclass(IntegrationError, ValueError)
    assert errors.REPORTED_ERRORS == (
        errors.TensegrityError,
        AnalyticError,
        errors.SimulationError,
        IntegrationError,
    )


def test_a_diverging_engine_raises_a_simulation_error():
    plant = MujocoPlant(Design.paper())
    plant.reset_equilibrium()
    plant.data.qvel[:] = np.inf  # what a blown-up step leaves behind
    with pytest.raises(
        errors.SimulationError, match=r"^MuJoCo diverged in the step ending at t = 0.001 s \("
    ) as info:
        plant.step()
    assert not isinstance(info.value, ValueError)


@pytest.mark.parametrize(
    "error",
    [
        errors.SimulationError("MuJoCo diverged in the step ending at t = 1 s"),
        errors.InfeasibleError("no trim at 3000 m"),
    ],
)
def test_cli_reports_either_family_as_one_line_with_exit_code_2(error, monkeypatch, capsys):
    from tensegrity_mj.flight import aircraft

    def fail(*args, **kwargs):
        raise error

    monkeypatch.setattr(aircraft.Aircraft, "trim", fail)
    assert main(["trim", "--altitude", "3000", "--speed", "86.4"]) == 2
    captured = capsys.readouterr()
    assert captured.err == f"tensegrity-mj trim: error: {error}\n" and captured.out == ""
