"""argparse, the house style: one-line errors, each option's default in its help, runnable examples.

Every subcommand is added with :func:`add_subcommand`, which gives it an epilog of examples
(``tests/test_cli_help.py`` runs the parser on each) and the :class:`HelpFormatter`, which
appends ``(default: X)`` to every option that has a default and does not say it already.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence

#: the epilog's first line; examples follow, one command per line
EXAMPLES_HEADING = "examples:"


def _says_its_default(action: argparse.Action) -> bool:
    return "%(default)" in (action.help or "")


def has_default(action: argparse.Action) -> bool:
    """Whether ``action`` has a default worth showing (not None, not a flag's False, not
    help/version)."""
    if (
        isinstance(
            action,
            (
                argparse._HelpAction,
                argparse._VersionAction,
                argparse._StoreTrueAction,
                argparse._StoreFalseAction,
                argparse._SubParsersAction,
            ),
        )
        or action.required
    ):
        return False
    return (
        action.default is not None
        and action.default is not argparse.SUPPRESS
        and action.help is not argparse.SUPPRESS
    )


def shown(value) -> str:
    """A default as the user would type it: 60 not 60.0, ``300 400 500`` not a Python list."""
    if isinstance(value, float):
        return f"{value:g}"
    if isinstance(value, (list, tuple)):
        return " ".join(shown(v) for v in value)
    return str(value)


class HelpFormatter(argparse.HelpFormatter):
    """Shows each option's default; keeps the examples epilog line by line (not re-wrapped)."""

    def _get_help_string(self, action: argparse.Action) -> str:
        text = action.help or ""
        if has_default(action) and not _says_its_default(action):
            text += f" (default: {shown(action.default).replace('%', '%%')})"
        return text

    def _fill_text(self, text: str, width: int, indent: str) -> str:
        if text.startswith(EXAMPLES_HEADING):
            return "".join(indent + line for line in text.splitlines(keepends=True))
        return super()._fill_text(text, width, indent)


class Parser(argparse.ArgumentParser):
    """argparse with one-line errors (no usage dump), exit code 2, and :class:`HelpFormatter`."""

    def __init__(self, *args, **kwargs):
        kwargs.setdefault("formatter_class", HelpFormatter)
        super().__init__(*args, **kwargs)

    def error(self, message: str):  # noqa: D401 (argparse API)
        self.exit(2, f"{self.prog}: error: {message}\n")


class VersionAction(argparse.Action):
    """``--version``: the package's and MuJoCo's versions (MuJoCo imported only when asked)."""

    def __init__(
        self, option_strings, dest=argparse.SUPPRESS, default=argparse.SUPPRESS, help=None
    ):
        super().__init__(
            option_strings,
            dest=dest,
            default=default,
            nargs=0,
            help=help or "print the versions of tensegrity-mj and MuJoCo and exit",
        )

    def __call__(self, parser, namespace, values, option_string=None):
        import mujoco

        from .. import __version__

        parser._print_message(
            f"tensegrity-mj {__version__} (MuJoCo {mujoco.__version__})\n", sys.stdout
        )
        parser.exit(0)


def examples_epilog(examples: Sequence[str]) -> str:
    """The epilog of a subcommand: its examples, one runnable command per line."""
    return "\n".join([EXAMPLES_HEADING, *(f"  {e}" for e in examples)])


def option(*flags: str, **kwargs) -> tuple:
    """One option of a subcommand: the flags and the keyword arguments of ``add_argument``."""
    return flags, kwargs


def add_subcommand(
    sub,
    name: str,
    *,
    func,
    help: str,
    description: str,
    examples: Sequence[str],
    options: Sequence[tuple] = (),
    design_arguments=None,
) -> argparse.ArgumentParser:
    """Add subcommand ``name`` to ``sub`` (the subparsers action): its options, then the design
    options when ``design_arguments`` (a function adding them) is given, and ``func`` to run."""
    p = sub.add_parser(name, help=help, description=description, epilog=examples_epilog(examples))
    for flags, kwargs in options:
        p.add_argument(*flags, **kwargs)
    if design_arguments is not None:
        design_arguments(p)
    p.set_defaults(func=func)
    return p
