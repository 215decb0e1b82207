"""The catalogue of bad inputs and injected faults behind ``docs/robustness.md``.

One list serves two readers: ``tests/test_robustness_table.py`` runs every case and checks
the outcome, and ``python -m tests.robustness_cases docs/robustness.md`` writes the
table from a real run (the message column is what the tool actually printed).

CLI cases are ``(argv, expected substring of the one-line error)``; each must exit 2 with
one line on stderr, no traceback and no file in its (empty) working folder. API cases are
``(label, callable, exception type name, expected substring)``.
"""

from __future__ import annotations

import math

#: {FILE} is replaced by a path inside the case's empty working folder
CLI_CASES: list[tuple[list[str], str]] = [
    (
        ["generate", "-o", "{FILE}.xml", "--alpha", "20"],
        "alpha must lie in (30, 90) or (210, 270) deg",
    ),
    (["generate", "-o", "{FILE}.xml", "--alpha", "abc"], "expected a number (deg)"),
    (["generate", "-o", "{FILE}.xml", "--delta", "90"], "delta must satisfy 0 < delta < 90 deg"),
    (["generate", "-o", "{FILE}.xml", "--delta", "nan"], "expected a finite number (deg)"),
    (
        ["generate", "-o", "{FILE}.xml", "--bar-length", "0"],
        "bar_length must be positive and finite (m)",
    ),
    (
        ["generate", "-o", "{FILE}.xml", "--base-side", "-3"],
        "base_side must be positive and finite (m)",
    ),
    (["generate", "-o", "{FILE}.xml", "--stiffness", "inf"], "expected a finite number (N)"),
    (
        ["generate", "-o", "{FILE}.xml", "--pretension", "-5"],
        "pretension must be positive and finite",
    ),
    (["generate", "-o", "{FILE}.xml", "--mass", "0"], "mass must be positive and finite (kg)"),
    (["generate", "-o", "{FILE}.xml", "--inertia", "100", "100", "500"], "J1 + J2 >= J3"),
    (["generate", "-o", "{FILE}.xml", "--inertia", "1", "2"], "expected 3 arguments"),
    (["generate", "-o", "{FILE}.xml", "--gravity", "-9.81"], "gravity must be finite and >= 0"),
    (
        ["generate", "-o", "{FILE}.xml", "--bar-radius", "0.7"],
        "touch at the prestressable configuration",
    ),
    (
        ["generate", "-o", "{FILE}.xml", "--pretension", "300"],
        "cannot carry its mass: tendon(s) t7",
    ),
    (["generate", "-o", "{FILE}.xml", "--mass", "5000"], "cannot carry its mass: bars"),
    (
        ["generate", "-o", "{FILE}.xml", "--bar-length", "0.001"],
        "the cabin's equilibrium is not above the base",
    ),
    (["generate", "-o", "{FILE}.txt"], "must end in .xml"),
    (["generate", "-o", "/proc/none/m.xml"], "cannot create the folder"),
    (["generate"], "the following arguments are required: -o/--output"),
    (
        ["generate", "-o", "/proc/m.xml"],
        "cannot write output '/proc/m.xml': its folder does not take a new file",
    ),
    (
        ["generate", "-o", "/sys/m.xml"],
        "cannot write output '/sys/m.xml': its folder does not take a new file",
    ),
    (["design", "--alpha", "100"], "alpha must lie in (30, 90) or (210, 270) deg"),
    (["trim", "--altitude", "50000", "--speed", "80"], "altitude"),
    (["trim", "--altitude", "100", "--speed", "-5"], "speed"),
    (["trim", "--altitude", "100", "--speed", "10"], "trim"),
    (["statics", "--mass", "5000"], "cannot be carried"),
    (["statics", "--model", "flexible"], "invalid choice: 'flexible'"),
    (["continuation", "-o", "{FILE}.png", "--mass-max", "-1"], "--mass-max must be positive"),
    (["continuation", "-o", "{FILE}.pdf"], "must end in .png"),
    (["bounds", "--active", "1,2,3"], "six"),
    (["simulate", "barrel-roll", "-o", "{FILE}.npz"], "invalid choice: 'barrel-roll'"),
    (
        ["simulate", "elevator", "-o", "{FILE}.npz", "--active", "1,2,3,4,5"],
        "six distinct tendon numbers",
    ),
    (
        ["simulate", "elevator", "-o", "{FILE}.npz", "--active", "1,2,3,4,5,5"],
        "six distinct tendon numbers",
    ),
    (
        ["simulate", "elevator", "-o", "{FILE}.npz", "--active", "0,1,2,3,4,5"],
        "six distinct tendon numbers",
    ),
    (
        ["simulate", "elevator", "-o", "{FILE}.npz", "--active", "1,2,3,4,5,13"],
        "six distinct tendon numbers",
    ),
    (
        ["simulate", "elevator", "-o", "{FILE}.npz", "--active", "a,b,c,d,e,f"],
        "six comma-separated",
    ),
    (
        ["simulate", "elevator", "-o", "{FILE}.npz", "--duration", "0"],
        "--duration must be positive",
    ),
    (
        ["simulate", "elevator", "-o", "{FILE}.npz", "--duration", "nan"],
        "expected a finite number (s)",
    ),
    (["simulate", "elevator", "-o", "{FILE}.npz", "--model", "paper"], "rigid structure only"),
    (["simulate", "elevator", "-o", "{FILE}.txt"], "must end in .npz"),
    (
        ["simulate", "elevator", "-o", "{FILE}.npz", "--mass", "-1"],
        "mass must be positive and finite (kg)",
    ),
    (["simulate", "elevator", "-o", "/proc/r.npz"], "cannot write output '/proc/r.npz'"),
    (
        ["simulate", "elevator", "-o", "{FILE}.npz", "--summary-json", "/proc/s.json"],
        "cannot write output '/proc/s.json'",
    ),
    (["export", "-o", "/proc/s.glb"], "cannot write output '/proc/s.glb'"),
    (["render", "elevator", "-o", "/sys/v.mp4"], "cannot write output '/sys/v.mp4'"),
    (["continuation", "-o", "/proc/fig3.png"], "cannot write output '/proc/fig3.png'"),
    (["robustness-figure", "-o", "{FILE}.png", "--duration", "-2"], "--duration must be positive"),
    (["validate", "-o", "/proc/none/dir"], "cannot create the folder"),
    (["inspect", "{FILE}.npz"], "does not exist"),
    (["inspect", "{FILE}.bin"], "expected a run (.npz, .csv) or a model (.xml)"),
    (["inspect", "@corrupt.npz"], "is not a readable npz archive"),
    (["inspect", "@foreign.npz"], "is not a tensegrity-mj run: missing"),
    (["inspect", "@foreign.xml"], "is not a tensegrity-mj model: missing site"),
    (["inspect", "@broken.xml"], "does not compile"),
    (["fly", "--manoeuvre", "turn", "--duration", "1e9", "-o", "{FILE}.npz"], "would need about"),
    (["inspect", "@negative_stiffness.xml"], "is not physical: tendon stiffness t3 = -1801"),
    (["score", "@foreign.npz", "--case", "free_response"], "is not a CSV text file"),
    (["frobnicate"], "invalid choice: 'frobnicate'"),
]

#: files the '@name' CLI arguments refer to, written into the case folder first
FIXTURE_FILES = {
    "corrupt.npz": b"this is not a zip archive",
    "foreign.xml": b"<mujoco><worldbody><body name='x'><freejoint/><geom size='1'/></body>"
    b"</worldbody></mujoco>",
    "broken.xml": b"<mujoco><worldbody>",
}


def _foreign_npz(path):
    import numpy as np

    np.savez(path, a=np.ones(3))


def _negative_stiffness_model(path):
    """The paper's model with tendon t3's spring rate negated (it compiles: only a physical check
    catches it)."""
    from tensegrity_mj.model.mjcf import generate

    xml = generate().xml
    head = 'name="t3" class="saddle" stiffness="'
    assert xml.count(head) == 1
    path.write_text(xml.replace(head, head + "-"))


def api_cases():
    """(label, callable, exception type name, expected substring)."""
    import numpy as np

    from tensegrity_mj.control import ControllerParams, RobustTracker
    from tensegrity_mj.flight.aircraft import Aircraft, Command, scenario
    from tensegrity_mj.model.design import Design
    from tensegrity_mj.plants import make_plant
    from tensegrity_mj.studies.experiments import run_experiment

    return [
        ("Design(delta=0)", lambda: Design(delta=0.0), "DesignError", "delta must satisfy"),
        ("Design(alpha=pi)", lambda: Design(alpha=math.pi), "DesignError", "alpha must lie in"),
        (
            "Design(bar_length=nan)",
            lambda: Design(bar_length=float("nan")),
            "DesignError",
            "bar_length must be positive",
        ),
        (
            "Design(inertia=(1, 2))",
            lambda: Design(inertia=(1.0, 2.0)),
            "DesignError",
            "three numbers",
        ),
        (
            "Design(bar_radius=0.7)",
            lambda: Design(bar_radius=0.7),
            "DesignError",
            "touch at the prestressable",
        ),
        (
            "ControllerParams(Q=17500)",
            lambda: ControllerParams(Q=17500.0),
            "ControllerError",
            "Q > gamma*beta1*I",
        ),
        (
            "ControllerParams(epsilon=1e6)",
            lambda: ControllerParams(epsilon=1e6),
            "ControllerError",
            "epsilon must satisfy",
        ),
        (
            "ControllerParams(Lambda=20)",
            lambda: ControllerParams(Lambda=20.0),
            "ControllerError",
            "Lambda > gamma*I",
        ),
        (
            "RobustTracker(active=(1,1,2,3,4,5))",
            lambda: RobustTracker(ControllerParams(), (1, 1, 2, 3, 4, 5), np.zeros(6), 5000.0),
            "ControllerError",
            "six distinct",
        ),
        (
            "run_experiment('loop')",
            lambda: run_experiment("loop"),
            "TensegrityError",
            "unknown scenario",
        ),
        (
            "run_experiment(duration=-1)",
            lambda: run_experiment("elevator", duration=-1.0),
            "TensegrityError",
            "duration must be positive",
        ),
        (
            "make_plant('bullet')",
            lambda: make_plant("bullet", Design.paper()),
            "TensegrityError",
            "unknown engine",
        ),
        (
            "Aircraft().trim(100, 10)",
            lambda: Aircraft().trim(100.0, 10.0),
            "InfeasibleError",
            "trim",
        ),
        ("Aircraft().density(-5)", lambda: Aircraft().density(-5.0), "TensegrityError", "altitude"),
        (
            "Command('rudder', 1)",
            lambda: Command("rudder", 1.0),
            "TensegrityError",
            "kind must be one of",
        ),
        (
            "Command('elevator', 1, tau=0)",
            lambda: Command("elevator", 1.0, tau=0.0),
            "TensegrityError",
            "tau",
        ),
        (
            "scenario('spin')",
            lambda: scenario("spin"),
            "TensegrityError",
            "scenario must be one of",
        ),
    ]


#: injected physical faults and where the test that injects each lives
FAULTS = [
    (
        "slack tendon (elevator dive, t = 1.94 s)",
        "recorded, run goes on",
        "tests/test_flight_loop.py, tests/test_faults.py",
    ),
    (
        "bars closer than their diameter (0.3 m bars, elevator)",
        "recorded once when it starts, run goes on",
        "tests/test_faults.py::test_bars_closer_than_their_diameter_are_recorded_on_mujoco",
    ),
    ("state leaves D", "recorded, run goes on", "tests/test_faults.py (scripted plant)"),
    ("desired motion leaves D", "run stops cleanly with the reason", "tests/test_flight_loop.py"),
    (
        "near-singular A^a during the run",
        "recorded (1-norm cond > 1e8)",
        "tests/test_faults.py (scripted plant)",
    ),
    (
        "A^a singular at q_g",
        "refused before the run (ControllerError, 1-norm cond > 1e8)",
        "tests/test_faults.py",
    ),
    (
        "MuJoCo divergence (RK4 at dt = 0.05 s)",
        "run stops, divergence recorded with time",
        "tests/test_faults.py::test_mujoco_divergence_is_detected_not_hidden",
    ),
    (
        "non-finite state",
        "run stops (SimulationError recorded)",
        "tests/test_faults.py (scripted plant)",
    ),
    (
        "Ctrl-C during simulate",
        "exit 130, 'no partial output was written', no file",
        "tests/test_faults.py::test_ctrl_c_and_sigterm_leave_no_partial_output_and_say_so",
    ),
    (
        "SIGTERM (`kill`) during simulate",
        "exit 143, 'terminated (SIGTERM); no partial output was written', no file, "
        "no hidden temporary",
        "same test",
    ),
    ("stdout closed early (piped into head)", "exit 0, no traceback", "tensegrity_mj/cli/main.py"),
]


def prepare_folder(folder) -> None:
    from pathlib import Path

    folder = Path(folder)
    for name, content in FIXTURE_FILES.items():
        (folder / name).write_bytes(content)
    _foreign_npz(folder / "foreign.npz")
    _negative_stiffness_model(folder / "negative_stiffness.xml")


def expand(argv, folder) -> list[str]:
    import os

    out = []
    for a in argv:
        a = a.replace("{FILE}", os.path.join(str(folder), "out"))
        if a.startswith("@"):
            a = os.path.join(str(folder), a[1:])
        out.append(a)
    return out


def run_cli_case(argv, folder):
    """(exit code, stderr, files left that were not fixtures) for one CLI case in ``folder``."""
    import contextlib
    import io
    from pathlib import Path

    from tensegrity_mj.cli import main

    prepare_folder(folder)
    err = io.StringIO()
    with contextlib.redirect_stderr(err), contextlib.redirect_stdout(io.StringIO()):
        try:
            code = main(expand(argv, folder))
        except SystemExit as exc:
            code = exc.code
    fixtures = set(FIXTURE_FILES) | {"foreign.npz", "negative_stiffness.xml"}
    left = [p.name for p in Path(folder).rglob("*") if p.name not in fixtures]
    return code, err.getvalue(), left


def write_table(path) -> dict:
    """Run every case and write the markdown table; returns counts."""
    import tempfile

    from tensegrity_mj.io import write_text_atomic

    rows, tracebacks = [], 0
    for argv, _expected in CLI_CASES:
        with tempfile.TemporaryDirectory() as folder:
            code, err, left = run_cli_case(argv, folder)
        tracebacks += "Traceback" in err
        shown = " ".join(a.replace("{FILE}", "out").replace("@", "") for a in argv)
        msg = err.strip().replace("|", "\\|")
        rows.append(f"| `tensegrity-mj {shown}` | {code} | {msg} |")
    api_rows = []
    for label, fn, _exc, _expected in api_cases():
        try:
            fn()
            api_rows.append(f"| `{label}` | no error | |")
        except Exception as exc:  # noqa: BLE001 (the table records whatever happens)
            api_rows.append(f"| `{label}` | {type(exc).__name__} | {str(exc).replace('|', '/')} |")
    lines = [
        "# Robustness: bad inputs and physical faults",
        "",
        "Generated by `python -m tests.robustness_cases docs/robustness.md` from a real run; "
        "`tests/test_robustness_table.py` checks every row (exit code 2, one line, no traceback, "
        "no file). Random arguments to every subcommand are covered as well by the property tests "
        "in `tests/test_cli_properties.py`.",
        "",
        f"Inputs tried here: {len(CLI_CASES)} at the CLI, {len(api_rows)} in "
        f"the API; faults injected: {len(FAULTS)}; tracebacks seen: {tracebacks}.",
        "",
        "## Command line",
        "",
        "| command | exit | message (stderr) |",
        "|---|---|---|",
        *rows,
        "",
        "## API (typed exceptions)",
        "",
        "| call | exception | message |",
        "|---|---|---|",
        *api_rows,
        "",
        "## Physical faults during a run",
        "",
        "Detected at the step they happen and recorded in the run's `faults` (time, kind, "
        "detail). Policy `--on-fault record` (default) records slack, touching bars, leaving D "
        "and near-singular A^a and goes on; divergence and the desired motion leaving D always "
        "stop the run; `--on-fault stop` stops at the first.",
        "",
        "| fault | handling | test |",
        "|---|---|---|",
        *[f"| {a} | {b} | `{c}` |" for a, b, c in FAULTS],
        "",
    ]
    write_text_atomic(path, "\n".join(lines))
    return {
        "cli": len(CLI_CASES),
        "api": len(api_rows),
        "faults": len(FAULTS),
        "tracebacks": tracebacks,
    }


if __name__ == "__main__":  # pragma: no cover
    import sys

    print(write_table(sys.argv[1] if len(sys.argv) > 1 else "docs/robustness.md"))
