"""Provenance is passed explicitly: the CLI records its own command line, the API a fixed text."""

import json
import sys

import pytest

from tensegrity_mj.cli import main
from tensegrity_mj.provenance import API_COMMAND, cli_command, command_text, provenance


def test_the_api_default_reads_nothing_from_the_process(monkeypatch, capsys):
    monkeypatch.setattr(sys, "argv", ["some-host-program", "--its-own-flag"])
    assert provenance()["command"] == API_COMMAND
    # a CLI call in the same process leaves nothing behind for later API calls
    assert main(["design", "--json"]) == 0
    capsys.readouterr()
    assert provenance()["command"] == API_COMMAND


def test_commands_are_shell_quoted_text():
    assert cli_command(["generate", "-o", "a b.xml"]) == "tensegrity-mj generate -o 'a b.xml'"
    assert command_text("tensegrity-mj design") == "tensegrity-mj design"
    assert command_text(None) == API_COMMAND


@pytest.mark.slow
def test_the_cli_hands_its_command_to_the_writers(tmp_path, capsys):
    from PIL import Image

    out = tmp_path / "fig3.png"
    assert (
        main(
            ["continuation", "--mass-max", "20", "--steps", "3", "--model", "rigid", "-o", str(out)]
        )
        == 0
    )
    capsys.readouterr()
    meta = json.loads(Image.open(out).text["Description"])
    assert (
        meta["command"]
        == f"tensegrity-mj continuation --mass-max 20 --steps 3 --model rigid -o {out}"
    )
    assert meta["design_hash"]
