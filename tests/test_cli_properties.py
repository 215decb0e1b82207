"""Property tests: random arguments to every CLI subcommand never give a traceback.

For each subcommand the parser's own actions are sampled: each option is left out or given a
value drawn from a mix of sensible and hostile tokens (NaN, inf, negatives, zero, text,
empty); options that set the cost of a run (durations, sample counts, steps, sizes) draw
from short values only, so the suite stays fast. Every call must exit 0 or 2, print no
traceback, and leave no temporary or partial file behind (exit 2 leaves the folder empty).
"""

from __future__ import annotations

import argparse
import contextlib
import io
import os
import tempfile
from pathlib import Path

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from tensegrity_mj.cli import build_parser, main

HOSTILE = ["nan", "inf", "-inf", "-1", "0", "abc", "", "1e308", "-0.0", "1,2"]
SENSIBLE = {
    "--alpha": ["60", "45", "240", "20"],
    "--delta": ["60", "30", "95"],
    "--bar-length": ["5", "4"],
    "--base-side": ["3.33", "3"],
    "--stiffness": ["5000", "8000"],
    "--pretension": ["2000", "2500", "300"],
    "--mass": ["140", "100", "5000"],
    "--gravity": ["9.81", "0"],
    "--bar-radius": ["0.05", "0.7"],
    "--inertia": ["300 400 500", "100 100 500"],
    "--altitude": ["3000", "100", "50000"],
    "--speed": ["86.4", "74.8", "10"],
    "--flap": ["0", "5"],
    "--active": ["1,2,3,4,5,6", "1,2,3", "1,1,2,3,4,5", "7,8,9,10,11,12", "all"],
}
#: options whose value sets the cost of a run: short values only (plus hostile ones)
CHEAP = {
    "--duration": ["0.05", "0.1"],
    "--mass-max": ["50", "150"],
    "--steps": ["2", "5"],
    "--samples": ["1", "2"],
    "--width": ["64", "32"],
    "--height": ["48", "32"],
    "--fps": ["10", "5"],
    "--workers": ["1"],
}
#: the output suffix each subcommand wants (clean draws use it)
OUTPUT_SUFFIX = {
    "generate": ".xml",
    "simulate": ".npz",
    "continuation": ".png",
    "robustness-figure": ".png",
    "render": ".mp4",
    "export": ".stl",
}
#: subcommands whose shortest valid run still takes too long for a property test: hostile values
#: only
SLOW = {"reproduce", "validate", "sweep", "reference-data", "workspace"}


def subcommands():
    parser = build_parser()
    action = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
    return action.choices


def token_strategy(option: str, slow: bool, clean: bool):
    if slow:
        return st.sampled_from(HOSTILE)
    if clean and (option in CHEAP or option in SENSIBLE):  # a run that may well succeed
        return st.sampled_from(CHEAP.get(option, SENSIBLE.get(option)))
    return st.sampled_from(SENSIBLE.get(option, []) + CHEAP.get(option, []) * 3 + HOSTILE)


@st.composite
def argv_for(draw, name: str, sub: argparse.ArgumentParser, folder: str):
    slow = name in SLOW
    clean = draw(
        st.booleans()
    )  # half the draws avoid hostile values, to reach the success paths too
    argv = [name]
    for action in sub._actions:
        if isinstance(action, argparse._HelpAction):
            continue
        opt = action.option_strings[0] if action.option_strings else None
        if opt is None:  # positional: a valid choice or junk
            if action.choices:
                choices = list(action.choices) + ([] if clean else ["junk"])
            else:  # a file argument: missing files of several kinds, or junk
                choices = [os.path.join(folder, n) for n in ("run.npz", "model.xml", "x.bin")] + [
                    "",
                    "junk",
                ]
            argv.append(draw(st.sampled_from(choices)))
            continue
        if opt in ("-o", "--output", "--summary-json", "--plot"):
            if action.required or draw(st.booleans()):
                suffix = draw(
                    st.sampled_from(
                        [
                            ".xml",
                            ".npz",
                            ".png",
                            ".json",
                            ".mp4",
                            ".gif",
                            ".stl",
                            ".glb",
                            "",
                            ".txt",
                        ]
                    )
                )
                if clean and name in OUTPUT_SUFFIX and opt in ("-o", "--output"):
                    suffix = OUTPUT_SUFFIX[name]
                argv += [
                    opt,
                    os.path.join(folder, "out" + suffix)
                    if opt != "--plot"
                    else os.path.join(folder, "plots"),
                ]
            continue
        if slow and not action.required and draw(st.integers(0, 2)):
            continue
        if not action.required and draw(st.booleans()):
            continue
        if action.nargs == 0:
            argv.append(opt)
        elif action.choices:
            argv += [opt, draw(st.sampled_from(list(action.choices) + ([] if clean else ["junk"])))]
        elif action.nargs == 3:
            argv += [
                opt,
                *draw(st.sampled_from(["300 400 500", "100 100 500", "1 nan 2", "a b c"])).split(),
            ]
        else:
            argv += [opt, draw(token_strategy(opt, slow, clean))]
    if slow:  # make sure at least one value is hostile so the command refuses before working
        argv += (
            ["--alpha", "20"]
            if any("--alpha" in a.option_strings for a in sub._actions)
            else ["--bad-flag"]
        )
    return argv


def run_main(argv):
    err, out = io.StringIO(), io.StringIO()
    with contextlib.redirect_stderr(err), contextlib.redirect_stdout(out):
        try:
            code = main(argv)
        except SystemExit as exc:
            code = exc.code if isinstance(exc.code, int) else 2
    return code, err.getvalue()


@pytest.mark.slow
@pytest.mark.parametrize("name", sorted(subcommands()))
def test_random_arguments_never_give_a_traceback(name):
    sub = subcommands()[name]

    @settings(max_examples=12 if name not in SLOW else 6, deadline=None, database=None)
    @given(st.data())
    def check(data):
        with tempfile.TemporaryDirectory() as folder:
            argv = data.draw(argv_for(name, sub, folder))
            code, err = run_main(argv)
            assert code in (0, 1, 2) if name == "validate" else code in (0, 2), (argv, code, err)
            if "--debug" not in argv:  # --debug asks for the traceback before the one-line error
                assert "Traceback" not in err, (argv, err)
            left = [p for p in Path(folder).rglob("*")]
            assert not [p for p in left if ".tmp" in p.name], (argv, left)
            if code == 2:  # one line (after the traceback that --debug asks for)
                last = err.strip().splitlines()[-1] if "--debug" in argv else err.strip()
                assert last.count("\n") == 0 and "error:" in last, (argv, err)
                assert [p for p in left if p.is_file()] == [], (argv, left)

    check()
