"""Output files get the permissions open() gives, without the process umask being touched.

Reading the umask means setting it (os.umask), so a reader that toggles it can make another
thread's file world-writable meanwhile; tensegrity_mj.io creates its temporary files with
os.open(O_CREAT | O_EXCL, 0o666) and lets the system apply the umask.
"""

import os
import threading

import pytest

from tensegrity_mj import io


@pytest.fixture
def umask_027():
    previous = os.umask(0o027)  # the test's own setting, restored after
    try:
        yield 0o027
    finally:
        os.umask(previous)


def _mode(path) -> int:
    return os.stat(path).st_mode & 0o777


def test_an_output_gets_what_open_gives_under_the_current_umask(tmp_path, umask_027):
    with open(tmp_path / "by_open.txt", "w") as fh:
        fh.write("x")
    with io.reserved(tmp_path / "out.txt") as (res,):
        assert _mode(res.temp) == 0o640 == _mode(tmp_path / "by_open.txt")
        assert res.temp.name.startswith(".out.txt.") and res.temp.name.endswith(".tmp.txt")
        io.write_text_atomic(res, "done")
    assert _mode(tmp_path / "out.txt") == 0o640
    assert [p.name for p in tmp_path.iterdir() if ".tmp" in p.name] == []


def test_writing_outputs_never_reads_or_sets_the_umask(tmp_path, monkeypatch):
    def forbidden(mask):
        raise AssertionError("os.umask called")

    monkeypatch.setattr(os, "umask", forbidden)
    io.write_text_atomic(tmp_path / "a" / "b.txt", "text")
    io.check_writable(tmp_path / "c.txt")
    assert (tmp_path / "a" / "b.txt").read_text() == "text" and not (tmp_path / "c.txt").exists()


def test_many_threads_reserve_beside_one_destination_without_clashing(tmp_path):
    temps, errors = [], []

    def reserve():
        try:
            temps.append(io.reserve_output(tmp_path / "same.npz").temp)
        except Exception as exc:  # noqa: BLE001 - reported below
            errors.append(exc)

    threads = [threading.Thread(target=reserve) for _ in range(32)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert not errors and len(set(temps)) == 32 and all(p.exists() for p in temps)
