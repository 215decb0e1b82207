"""`tensegrity-mj reproduce --quick`: the main job end to end (reduced), its index and its exit
status."""

import json
import re

import pytest

from tensegrity_mj.cli import main


@pytest.fixture(scope="module")
def quick_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("reproduce")
    rc = main(["reproduce", "-o", str(out), "--quick", "--no-progress"])
    return rc, out


@pytest.mark.slow
def test_quick_reproduce_passes_and_links_every_figure(quick_run):
    rc, out = quick_run
    record = json.loads((out / "reproduce.json").read_text())
    failed = [c for c in record["checks"] if not c["passed"]]
    assert rc == 0 and not failed, failed
    index = (out / "index.md").read_text()
    for fig in (
        "Fig. 3",
        "Fig. 4",
        "Fig. 5",
        "Fig. 6",
        "Fig. 7",
        "Fig. 8",
        "Fig. 9",
        "Fig. 10",
        "Fig. 11",
    ):
        assert f"- {fig}: [figures/" in index
    links = re.findall(r"\]\(([^)]+)\)", index)
    assert links and all((out / link).exists() for link in links), [
        lk for lk in links if not (out / lk).exists()
    ]
    for claim in (
        "| ψ_g at 140 kg | 302.2° | 302.17",
        "| Z_g at 140 kg | 3.46 m | 3.460",
        "| β3 (eq 52) | 40000 |",
    ):
        assert claim in index
    assert (out / "validation" / "report.md").exists() and (out / "video" / "elevator.mp4").exists()
    assert set(json.loads((out / "timings.json").read_text())) >= {"models", "video", "total"}


def test_failed_check_gives_exit_1(monkeypatch, tmp_path, capsys):
    import tensegrity_mj.cli.reproduce as rp

    fake = {
        "checks": [
            {"name": "ok", "passed": True, "detail": ""},
            {"name": "bad", "passed": False, "detail": "x"},
        ],
        "timings_s": {"total": 0.0},
    }
    monkeypatch.setattr(rp, "reproduce", lambda *a, **k: fake)
    assert main(["reproduce", "-o", str(tmp_path), "--quick", "--no-progress"]) == 1
    assert "FAILED: bad" in capsys.readouterr().out


def test_output_that_is_a_file_is_refused(tmp_path, capsys):
    f = tmp_path / "taken"
    f.write_text("x")
    assert main(["reproduce", "-o", str(f), "--quick", "--no-progress"]) == 2
    err = capsys.readouterr().err
    assert "exists and is not a folder" in err and err.count("\n") == 1
    assert f.read_text() == "x"
