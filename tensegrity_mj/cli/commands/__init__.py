"""Subcommands that live in their own modules.

Each module listed in :data:`COMMAND_MODULES` defines ``register(sub, add_design_arguments)``,
which adds its subparser(s) to the CLI's subparsers action and sets ``func`` on them.
Functions raise :class:`~tensegrity_mj.errors.TensegrityError` for bad input; the CLI turns
that into a one-line message and exit code 2.
"""

COMMAND_MODULES: tuple[str, ...] = ("validate", "render", "export", "reproduce", "robustness", "sweep", "inspect",
                                   "view")
