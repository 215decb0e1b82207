"""`tensegrity-mj generate` and `design` from the command line."""

import json
import subprocess
import sys

import mujoco
import pytest

from tensegrity_mj.cli import main


def run_cli(*args):
    return subprocess.run(
        [sys.executable, "-m", "tensegrity_mj", *args], capture_output=True, text=True
    )


@pytest.mark.slow
def test_generate_writes_a_loadable_model_and_scene(tmp_path):
    out = tmp_path / "sub" / "model.xml"
    assert (
        main(
            [
                "generate",
                "-o",
                str(out),
                "--alpha",
                "50",
                "--delta",
                "45",
                "--bar-length",
                "4",
                "--base-side",
                "3",
                "--mass",
                "80",
                "--inertia",
                "100",
                "120",
                "150",
                "--scene",
            ]
        )
        == 0
    )
    model = mujoco.MjModel.from_xml_path(str(out))
    assert model.ntendon == 12 and model.body("cabin").mass == pytest.approx(80.0)
    scene = mujoco.MjModel.from_xml_path(str(out.with_name("model_scene.xml")))
    assert scene.ngeom == model.ngeom + 1  # the floor
    assert (
        "--alpha 50 --delta 45 --bar-length 4 --base-side 3 --mass 80 --inertia 100 120 150"
        in out.read_text()
    )


@pytest.mark.slow
@pytest.mark.parametrize(
    "args,message",
    [
        (["--alpha", "20"], "alpha must lie in (30, 90) or (210, 270) deg"),
        (["--delta", "95"], "delta must satisfy 0 < delta < 90 deg"),
        (["--bar-length", "-1"], "bar_length must be positive and finite (m)"),
        (["--stiffness", "nan"], "argument --stiffness: expected a finite number (N)"),
        (["--mass", "heavy"], "argument --mass: expected a number (kg)"),
        (["--inertia", "1", "1", "5"], "J1 + J2 >= J3"),
        (["--bar-radius", "0.7"], "touch at the prestressable configuration"),
        (["--pretension", "300"], "cannot carry its mass: tendon(s) t7"),
    ],
)
def test_bad_input_exit_2_one_line_no_file(tmp_path, args, message):
    out = tmp_path / "m.xml"
    r = run_cli("generate", "-o", str(out), *args)
    assert r.returncode == 2
    assert r.stderr.count("\n") == 1 and message in r.stderr and "Traceback" not in r.stderr
    assert not out.exists() and list(tmp_path.iterdir()) == []


@pytest.mark.slow
def test_bad_output_paths(tmp_path):
    r = run_cli("generate", "-o", str(tmp_path))
    assert r.returncode == 2 and "must end in .xml" in r.stderr
    (tmp_path / "d.xml").mkdir()
    r = run_cli("generate", "-o", str(tmp_path / "d.xml"))
    assert r.returncode == 2 and "is a directory" in r.stderr
    r = run_cli("generate", "-o", "/proc/none/x.xml")
    assert r.returncode == 2 and "cannot create the folder" in r.stderr


@pytest.mark.slow
def test_help_explains_units():
    r = run_cli("generate", "--help")
    assert r.returncode == 0
    for unit in ("degrees", "metres", "newtons", "kg m^2", "kg"):
        assert unit in r.stdout


@pytest.mark.slow
def test_design_json():
    r = run_cli("design", "--json")
    info = json.loads(r.stdout)
    assert info["prestress"]["h0"] == pytest.approx(1.25)
    assert info["design"]["alpha_deg"] == pytest.approx(60.0)


@pytest.mark.slow
def test_every_subcommand_has_working_help():
    from tensegrity_mj.cli import build_parser

    sub = next(a for a in build_parser()._actions if a.choices and isinstance(a.choices, dict))
    assert run_cli("--help").returncode == 0
    for name in sub.choices:
        r = run_cli(name, "--help")
        assert r.returncode == 0 and "Traceback" not in r.stderr, name


@pytest.mark.slow
def test_outputs_get_ordinary_file_permissions(tmp_path):
    import os

    out = tmp_path / "m.xml"
    assert main(["generate", "-o", str(out)]) == 0
    umask = os.umask(0)
    os.umask(umask)
    assert (
        out.stat().st_mode & 0o777 == 0o666 & ~umask
    )  # as open() would make it, not mkstemp's 0600


@pytest.mark.slow
def test_two_models_in_one_folder_keep_their_own_files(tmp_path, capsys):
    """`generate -o a.xml` then `-o d.xml` into one folder keeps a's assets and scene (they were
    once overwritten): every file is named for its model; each scene loads its own model's
    meshes."""
    import numpy as np

    assert main(["generate", "-o", str(tmp_path / "a.xml"), "--scene"]) == 0
    a_files = {p.relative_to(tmp_path): p.read_bytes() for p in tmp_path.rglob("*") if p.is_file()}
    assert (
        main(
            [
                "generate",
                "-o",
                str(tmp_path / "d.xml"),
                "--scene",
                "--bar-length",
                "4",
                "--base-side",
                "2.8",
            ]
        )
        == 0
    )
    capsys.readouterr()
    for rel, content in a_files.items():  # a's files are untouched
        assert (tmp_path / rel).read_bytes() == content, rel
    assert sorted(p.name for p in tmp_path.iterdir()) == [
        "a.xml",
        "a_assets",
        "a_scene.xml",
        "d.xml",
        "d_assets",
        "d_scene.xml",
    ]
    scenes = {n: mujoco.MjModel.from_xml_path(str(tmp_path / f"{n}_scene.xml")) for n in ("a", "d")}
    models = {n: mujoco.MjModel.from_xml_path(str(tmp_path / f"{n}.xml")) for n in ("a", "d")}
    for n in ("a", "d"):  # each scene carries its own model's meshes, not the other's
        np.testing.assert_array_equal(scenes[n].mesh_vert, models[n].mesh_vert)
    assert scenes["a"].mesh_vert.shape == scenes["d"].mesh_vert.shape
    assert not np.allclose(scenes["a"].mesh_vert, scenes["d"].mesh_vert)
    import trimesh

    from tensegrity_mj.model import assets
    from tensegrity_mj.model.design import Design

    designs = {"a": Design.paper(), "d": Design(bar_length=4.0, base_side=2.8)}
    for (
        n,
        design,
    ) in designs.items():  # and the STL files beside each are its own (float32 STL: ~1e-6 m)
        stl = trimesh.load(tmp_path / f"{n}_assets" / "base_plate.stl")
        np.testing.assert_allclose(
            stl.bounds, assets.meshes(design)["base_plate"].bounds, atol=1e-6
        )


@pytest.mark.slow
def test_a_file_of_another_model_is_refused(tmp_path):
    (tmp_path / "a.xml").write_text("<mujoco/>")
    (tmp_path / "b_scene.xml").write_text(
        '<mujoco model="x">\n  <include file="a.xml"/>\n</mujoco>\n'
    )
    r = run_cli(
        "generate", "-o", str(tmp_path / "b.xml"), "--scene"
    )  # b's scene name is taken by a's scene
    assert r.returncode == 2 and r.stderr.count("\n") == 1 and "is the scene of 'a.xml'" in r.stderr
    r = run_cli(
        "generate", "-o", str(tmp_path / "b_scene.xml")
    )  # a model may not replace a scene either
    assert r.returncode == 2 and "is the scene of 'a.xml', not a model" in r.stderr
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a.xml", "b_scene.xml"]


@pytest.mark.slow
def test_standalone_scene_is_one_self_contained_file(tmp_path, capsys):
    out = tmp_path / "m.xml"
    assert main(["generate", "-o", str(out), "--scene", "standalone"]) == 0
    capsys.readouterr()
    text = out.with_name("m_scene.xml").read_text()
    assert "<include" not in text and "file=" not in text
    elsewhere = tmp_path / "elsewhere.xml"
    elsewhere.write_text(text)  # loads without its model file beside it
    scene = mujoco.MjModel.from_xml_path(str(elsewhere))
    assert scene.ngeom == mujoco.MjModel.from_xml_path(str(out)).ngeom + 1 and scene.nkey == 2
    assert "Regenerate: tensegrity-mj generate -o " + str(out) + " --scene standalone" in text


@pytest.mark.slow
def test_a_dependency_that_refuses_the_environment_is_one_line_exit_2(tmp_path):
    import os

    out = tmp_path / "m.xml"
    r = subprocess.run(
        [sys.executable, "-m", "tensegrity_mj", "generate", "-o", str(out)],
        capture_output=True,
        text=True,
        env={**os.environ, "MUJOCO_GL": "bogus"},
    )
    assert (
        r.returncode == 2
        and "Traceback" not in r.stderr
        and len(r.stderr.strip().splitlines()) == 1
    )
    assert "MUJOCO_GL" in r.stderr and not out.exists()
