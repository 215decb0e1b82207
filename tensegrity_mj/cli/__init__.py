"""The command line: ``tensegrity-mj SUBCOMMAND ...`` (:func:`main`); subcommands in
:mod:`.commands`."""

from .main import build_parser, main

__all__ = ["build_parser", "main"]
