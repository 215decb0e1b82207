"""CLI habits: --version, defaults and a runnable example in every --help, the paper's
flight conditions in trim's help, no raw RST at the root, and "stopped early" said first."""

import argparse
import shlex
import subprocess
import sys

import pytest

from tensegrity_mj.cli import build_parser, main
from tensegrity_mj.cli.parsing import EXAMPLES_HEADING, HelpFormatter, has_default, shown


def run_cli(*args):
    return subprocess.run(
        [sys.executable, "-m", "tensegrity_mj", *args], capture_output=True, text=True, timeout=600
    )


def subparsers():
    sub = next(a for a in build_parser()._actions if isinstance(a, argparse._SubParsersAction))
    return sub.choices


@pytest.mark.slow
def test_version():
    import mujoco

    from tensegrity_mj import __version__

    r = run_cli("--version")
    assert (
        r.returncode == 0
        and r.stdout == f"tensegrity-mj {__version__} (MuJoCo {mujoco.__version__})\n"
    )


@pytest.mark.slow
def test_root_help_lists_every_subcommand_without_raw_rst():
    r = run_cli("--help")
    assert r.returncode == 0 and "``" not in r.stdout and ":func:" not in r.stdout
    for name in subparsers():
        assert f"    {name}" in r.stdout, name
    assert EXAMPLES_HEADING in r.stdout


@pytest.mark.parametrize("name", sorted(subparsers()))
def test_every_help_shows_its_defaults_and_runnable_examples(name):
    p = subparsers()[name]
    text = p.format_help()
    assert f"\n{EXAMPLES_HEADING}\n" in text, name
    examples = [line.strip() for line in p.epilog.splitlines()[1:]]
    assert examples and all((e + " ").startswith(f"tensegrity-mj {name} ") for e in examples), (
        examples
    )
    for e in examples:  # each example parses (runs up to the command itself)
        args = build_parser().parse_args(shlex.split(e)[1:])
        assert args.command == name and callable(args.func)
    flat = " ".join(text.split())  # help is wrapped: compare on single spaces
    for action in p._actions:
        if has_default(action):
            help_text = HelpFormatter(name)._get_help_string(action)
            assert "default" in help_text, (name, action.dest)
            if "%(default)" not in help_text:
                assert f"(default: {shown(action.default)})" in flat, (name, action.dest)


@pytest.mark.slow
def test_trim_help_names_the_papers_flight_conditions():
    r = run_cli("trim", "--help")
    flat = " ".join(r.stdout.split())
    assert "3000 m at 86.4 m/s" in flat and "100 m at 74.8 m/s" in flat


@pytest.mark.slow
def test_a_run_that_stopped_early_says_so_first(tmp_path, capsys):
    # the elevator's desired motion leaves D at t = 2.04 s (docs/sign_conventions.md): 2.5 s is cut
    # short
    assert main(["simulate", "elevator", "--duration", "2.5", "-o", str(tmp_path / "e.npz")]) == 0
    line = capsys.readouterr().out.strip().splitlines()[-1]
    assert line.startswith(
        "elevator on mujoco/rigid: STOPPED EARLY (desired motion left the design domain D"
    )
    assert line.index("STOPPED EARLY") < line.index("guarantee")
    assert main(["simulate", "elevator", "--duration", "0.2", "-o", str(tmp_path / "f.npz")]) == 0
    assert "STOPPED" not in capsys.readouterr().out
