"""The pins of .ci/constraints.txt are what is installed, and the check that says so can fail."""

import subprocess
import sys
from pathlib import Path

import mujoco
import pytest

ROOT = Path(__file__).resolve().parents[1]
PINS = ROOT / ".ci" / "constraints.txt"
CHECK = ROOT / ".ci" / "check_pins.py"
EXTRAS = "test,dask,perf,gym,engines,flight"  # the Makefile's EXTRAS


def check(pins: Path, extras: str = EXTRAS) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, str(CHECK), str(pins), extras], capture_output=True, text=True, timeout=60
    )


def test_the_makefile_installs_and_checks_the_extras_named_here():
    make = (ROOT / "Makefile").read_text()
    assert f"EXTRAS := {EXTRAS}" in make and "-c $(PINS)" in make and "check-pins" in make


def test_installed_versions_are_the_pinned_ones():
    res = check(PINS)
    assert res.returncode == 0, res.stderr


@pytest.mark.slow
def test_a_different_mujoco_fails_with_a_clear_message(tmp_path):
    """What a fresh machine resolving a newer MuJoCo than the pin would see (the check compares the
    installed version with the pin, so a wrong pin stands in for a wrong install)."""
    text = PINS.read_text().replace(f"mujoco=={mujoco.__version__}\n", "mujoco==0.0.1\n")
    assert "mujoco==0.0.1" in text
    (tmp_path / "c.txt").write_text(text)
    res = check(tmp_path / "c.txt")
    assert res.returncode == 1
    assert f"mujoco is {mujoco.__version__} here but {tmp_path / 'c.txt'} pins 0.0.1" in res.stderr


@pytest.mark.slow
def test_an_unpinned_dependency_and_a_stale_pin_are_errors(tmp_path):
    lines = [line for line in PINS.read_text().splitlines() if not line.startswith("scipy==")]
    (tmp_path / "c.txt").write_text("\n".join([*lines, "not-a-real-dependency==1.0"]) + "\n")
    res = check(tmp_path / "c.txt")
    assert res.returncode == 1
    assert "scipy" in res.stderr and "is installed but not pinned" in res.stderr
    assert "not-a-real-dependency==1.0 is pinned but nothing installed needs it" in res.stderr
