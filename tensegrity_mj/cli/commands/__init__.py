"""Subcommands that live in their own modules.

Each module listed in :data:`COMMAND_MODULES` defines ``register(sub, add_design_arguments)``,
which adds its subparser(s) to the CLI's subparsers action with
:func:`tensegrity_mj.cli.parsing.add_subcommand` (help, description, runnable examples, the
options and ``func``; every option's default is shown by the help formatter).
``tests/test_cli_help.py`` checks that every subcommand's help has examples that parse.
Functions raise :class:`~tensegrity_mj.errors.TensegrityError` for bad input; the CLI turns
that into a one-line message and exit code 2.
"""

COMMAND_MODULES: tuple[str, ...] = (
    "validate",
    "render",
    "export",
    "reproduce",
    "robustness",
    "sweep",
    "inspect",
    "view",
    "fly",
    "reference_data",
    "score",
    "workspace",
    "serve",
)
