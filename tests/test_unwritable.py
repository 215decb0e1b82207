"""An unwritable output is a one-line error (exit 2), found before the work, also as root.

``os.access`` says yes to root for any folder, so the tool tries: it creates the output's
temporary file beside the destination first (``tensegrity_mj.io.reserve_output``). Folders
that refuse a new file even to root: /proc (virtual), /sys (read-only), and a folder made
immutable with ``chattr +i`` (or, for other users, mode 0555).
"""

import contextlib
import os
import subprocess
import sys

import pytest

from tensegrity_mj.cli import main


def run_cli(*args):
    return subprocess.run(
        [sys.executable, "-m", "tensegrity_mj", *args], capture_output=True, text=True, timeout=600
    )


def assert_one_line_error(r, command):
    assert r.returncode == 2, r.stderr
    assert r.stderr.count("\n") == 1 and "Traceback" not in r.stderr, r.stderr
    assert r.stderr.startswith(f"tensegrity-mj {command}: error: cannot write output"), r.stderr


@pytest.mark.slow
@pytest.mark.parametrize(
    "args",
    [
        ["simulate", "elevator", "-o", "/proc/r.npz"],
        ["generate", "-o", "/proc/m.xml"],
        ["export", "-o", "/proc/s.glb"],
        ["generate", "-o", "/sys/m.xml"],
    ],
    ids=lambda a: " ".join(a),
)
def test_unwritable_output_under_proc_or_sys(args):
    assert_one_line_error(run_cli(*args), args[0])
    assert not os.path.exists(args[-1])


@contextlib.contextmanager
def read_only_folder(path):
    """``path`` made a folder that refuses new files to this user: chattr +i as root, mode 0555
    otherwise."""
    path.mkdir()
    if os.geteuid() == 0:
        if subprocess.run(["chattr", "+i", str(path)], capture_output=True).returncode != 0:
            pytest.skip("chattr +i is not available here (root ignores file modes)")
        undo = ["chattr", "-i", str(path)]
    else:
        path.chmod(0o555)
        undo = None
    try:
        yield path
    finally:
        if undo:
            subprocess.run(undo, check=True)
        path.chmod(0o755)


@pytest.mark.slow
@pytest.mark.parametrize(
    "command",
    [
        ["simulate", "elevator", "--duration", "0.05", "-o", "{d}/r.npz"],
        ["generate", "-o", "{d}/m.xml"],
        ["export", "-o", "{d}/s.glb"],
        ["render", "elevator", "-o", "{d}/v.mp4"],
    ],
    ids=lambda a: a[0],
)
def test_read_only_folder_as_root(tmp_path, command):
    with read_only_folder(tmp_path / "ro") as ro:
        r = run_cli(*[a.format(d=ro) for a in command])
        assert_one_line_error(r, command[0])
        assert list(ro.iterdir()) == []


@pytest.mark.parametrize(
    "argv",
    [
        ["simulate", "elevator", "--duration", "100", "-o", "/proc/r.npz"],
        ["simulate", "elevator", "-o", "{d}/r.npz", "--summary-json", "/proc/s.json"],
        ["simulate", "elevator", "-o", "{d}/r.npz", "--plot", "/proc/figures"],
        ["render", "elevator", "-o", "/proc/v.mp4"],
        ["render", "elevator", "-o", "{d}/v.mp4", "--gif"],
    ],
    ids=lambda a: " ".join(a)[:50],
)
def test_a_long_command_finds_out_before_it_flies(tmp_path, monkeypatch, capsys, argv):
    from tensegrity_mj.studies import experiments

    def never(*args, **kwargs):  # the flight must not start when an output cannot be written
        raise AssertionError("run_experiment was called before the outputs were checked")

    monkeypatch.setattr(experiments, "run_experiment", never)
    argv = [a.format(d=tmp_path) for a in argv]
    if argv[0] == "render" and "--gif" in argv:  # the GIF beside it is the unwritable one
        (tmp_path / "v.gif").mkdir()
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "error:" in err and "Traceback" not in err, err
    assert [p.name for p in tmp_path.iterdir()] in ([], ["v.gif"])
