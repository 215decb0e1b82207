"""Every bad input in the robustness catalogue gets its one-line error (docs/robustness.md)."""

import pytest

from tensegrity_mj import errors
from tests.robustness_cases import CLI_CASES, api_cases, run_cli_case


@pytest.mark.parametrize("argv,expected", CLI_CASES, ids=[" ".join(c[0])[:60] for c in CLI_CASES])
def test_cli_bad_input(tmp_path, argv, expected):
    code, err, left = run_cli_case(argv, tmp_path)
    assert code == 2, err
    assert expected in err and err.strip().count("\n") == 0 and "Traceback" not in err, err
    assert left == []


@pytest.mark.parametrize("case", api_cases(), ids=lambda c: c[0])
def test_api_bad_input_raises_the_typed_error(case):
    label, fn, exc_name, expected = case
    with pytest.raises(getattr(errors, exc_name)) as info:
        fn()
    assert expected in str(info.value) and "\n" not in str(info.value)


@pytest.mark.slow
def test_inputs_accept_what_the_tool_wrote(tmp_path):
    from tensegrity_mj.cli import main
    from tensegrity_mj.outputs.inputs import load_model, load_run

    assert load_model("models/tensegrity_simulator_scene.xml").ntendon == 12
    out = tmp_path / "run.npz"
    assert main(["simulate", "throttle", "--duration", "0.05", "-o", str(out)]) == 0
    data, summary = load_run(out)
    assert summary["experiment"] == "throttle" and data["q"].shape == (51, 6)
    assert main(["inspect", str(out), "--json"]) == 0
