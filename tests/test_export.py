"""Meshes (trimesh): assets, the structure export round trips, the cabin's mass properties, bar
clearance."""

import math
import os
from pathlib import Path

import mujoco
import numpy as np
import pytest
import trimesh

from tensegrity_mj.cli import main
from tensegrity_mj.errors import TensegrityError
from tensegrity_mj.model import assets, geometry
from tensegrity_mj.model.design import Design
from tensegrity_mj.outputs import export

REPO = Path(__file__).resolve().parents[1]
STL_FLOAT32 = 1e-6  #: STL stores float32: ~6e-8 relative at these sizes (≤ 5 m)


@pytest.mark.slow
def test_assets_are_closed_and_the_committed_files_match(paper_model):
    fresh = assets.meshes()
    assert tuple(fresh) == assets.MESH_NAMES
    for name, mesh in fresh.items():
        assert mesh.is_watertight and mesh.is_winding_consistent and mesh.volume > 0, name
        committed = trimesh.load(REPO / "models" / "tensegrity_simulator_assets" / f"{name}.stl")
        np.testing.assert_allclose(committed.bounds, mesh.bounds, atol=STL_FLOAT32)
        assert committed.volume == pytest.approx(mesh.volume, rel=1e-5)
        # the MJCF inlines exactly these vertices and faces
        assert f'<mesh name="{name}" {assets.mjcf_mesh_attributes(mesh)}/>' in paper_model.xml


@pytest.mark.slow
def test_generated_model_loads_from_any_folder(tmp_path, monkeypatch):
    out = tmp_path / "a" / "model.xml"
    assert main(["generate", "-o", str(out), "--scene"]) == 0
    assert sorted(p.name for p in (out.parent / "model_assets").iterdir()) == sorted(
        f"{n}.stl" for n in assets.MESH_NAMES
    )
    elsewhere = tmp_path / "b"
    elsewhere.mkdir()
    monkeypatch.chdir(elsewhere)
    for path in (out, out.with_name("model_scene.xml")):
        model = mujoco.MjModel.from_xml_path(os.path.relpath(path, elsewhere))
        assert model.nmesh == len(assets.MESH_NAMES)
    # and the model text alone compiles (no file references at all)
    assert "file=" not in out.read_text()


def test_cabin_mass_properties():
    d = Design.paper()
    mp = assets.cabin_mass_properties(d)
    assert mp.mass == d.mass and mp.density * mp.volume == pytest.approx(d.mass)
    # symmetric about the s1–s3 plane: no y offset, no xy/yz products
    assert (
        abs(mp.centre_of_mass[1]) < 1e-4
        and abs(mp.inertia_com[0, 1]) < 1e-3
        and abs(mp.inertia_com[1, 2]) < 1e-3
    )
    assert 0 < mp.centre_of_mass[2] < d.bar_length  # above the deck's bottom face (origin of s)
    assert np.all(np.linalg.eigvalsh(mp.inertia_com) > 0)
    # parallel axis: I_O = I_G + m(|c|²1 − c cᵀ)
    c = mp.centre_of_mass
    np.testing.assert_allclose(
        mp.inertia_origin, mp.inertia_com + d.mass * (c @ c * np.eye(3) - np.outer(c, c))
    )
    # the solid's inertia ordering matches the design's (roll < pitch < yaw), its size does not (see
    # docs)
    assert np.all(np.diff(np.diag(mp.inertia_com)) > 0)
    assert "| design J (eq 51) | 300.0 | 400.0 | 500.0 |" in mp.table()


def expected_bounds(d, q):
    """Bounds of the structure from the nodes (± bar radius) and the plate and cabin meshes,
    independently."""
    nodes = np.array(list(geometry.world_nodes(d, q).values()))
    pts = [nodes - d.bar_radius, nodes + d.bar_radius]
    m = assets.meshes(d)
    pts.append(m["base_plate"].vertices)
    t = export.cabin_transform(q)
    for name in ("cabin_deck", "cabin_fuselage", "cabin_canopy"):
        pts.append(m[name].vertices @ t[:3, :3].T + t[:3, 3])
    pts = np.concatenate(pts)
    return pts.min(axis=0), pts.max(axis=0)


@pytest.mark.slow
@pytest.mark.parametrize("pose", export.POSES)
@pytest.mark.parametrize("fmt", [".stl", ".obj"])
def test_export_round_trip(tmp_path, pose, fmt):
    d = Design.paper()
    out = tmp_path / f"structure{fmt}"
    info = export.export_structure(out, d, pose)
    mesh = trimesh.load(out, force="mesh")
    assert mesh.is_watertight  # every part is closed, so the merged mesh is too
    lo, hi = expected_bounds(d, export.pose_q(d, pose))
    # capsule ends bulge at most r beyond a node; faceting keeps them inside the nodes ± r box
    np.testing.assert_allclose(mesh.bounds[0], lo, atol=d.bar_radius + STL_FLOAT32)
    np.testing.assert_allclose(mesh.bounds[1], hi, atol=d.bar_radius + STL_FLOAT32)
    assert np.all(mesh.bounds[0] >= lo - STL_FLOAT32) and np.all(mesh.bounds[1] <= hi + STL_FLOAT32)
    np.testing.assert_allclose(mesh.bounds, info["bounds"], atol=STL_FLOAT32)
    assert info["all_parts_watertight"] and info["parts"] == 6 + 12 + len(assets.MESH_NAMES)


@pytest.mark.slow
def test_export_glb_keeps_named_coloured_parts(tmp_path):
    out = tmp_path / "s.glb"
    export.export_structure(out, pose="equilibrium")
    scene = trimesh.load(out)
    names = set(scene.geometry)
    assert {f"t{i}" for i in range(1, 13)} | {f"bar_{b}" for b in geometry.BAR_NAMES} | set(
        assets.MESH_NAMES
    ) == names
    assert all(g.is_watertight for g in scene.geometry.values())
    # equilibrium under gravity: the cabin sits lower than at q0
    assert export.pose_q(Design.paper(), "equilibrium")[5] < Design.paper().prestress.z0


@pytest.mark.slow
def test_bar_clearance_at_q0_matches_the_mesh_distance():
    d = Design.paper()
    mesh = export.bar_clearance(d)
    axis = geometry.bar_distances(d, d.prestress.q0)
    assert set(mesh) == set(axis)
    tol = export.mesh_tolerance(
        d
    )  # faceted capsules lie inside the true ones by ≤ r(1 − cos(π/n)) each
    fcl_eps = 1e-6  # GJK termination tolerance
    for pair, dist in axis.items():
        surface = dist - 2 * d.bar_radius
        assert surface - fcl_eps <= mesh[pair] <= surface + tol + fcl_eps, pair
    # the clearance (closest pair; several tie by the 3-fold symmetry) agrees to the faceting
    # tolerance
    assert min(mesh.values()) == pytest.approx(
        min(axis.values()) - 2 * d.bar_radius, abs=tol + fcl_eps
    )
    assert min(axis.values()) == pytest.approx(1.1963, abs=5e-5)  # docs/errata.md: clearance at q0


@pytest.mark.parametrize(
    "args,message",
    [
        (["-o", "{d}/s.ply"], "must end in .glb, .stl or .obj"),
        (["-o", "{d}/s.stl", "--pose", "upside-down"], "invalid choice: 'upside-down'"),
        (["-o", "{d}/file.txt/s.stl"], "cannot create the folder for output"),
    ],
)
def test_export_bad_input_one_line_no_file(tmp_path, capsys, args, message):
    (tmp_path / "file.txt").write_text("x")
    rc = None
    try:
        rc = main(["export", *[a.format(d=tmp_path) for a in args]])
    except SystemExit as exc:  # argparse choices
        rc = exc.code
    assert rc == 2
    err = capsys.readouterr().err
    assert message in err and err.count("\n") == 1
    assert sorted(p.name for p in tmp_path.iterdir()) == ["file.txt"]


def test_export_api_errors(tmp_path):
    with pytest.raises(TensegrityError, match="unknown pose 'sideways'"):
        export.export_structure(tmp_path / "s.stl", pose="sideways")
    with pytest.raises(TensegrityError, match="mesh format must be stl or obj"):
        assets.write_assets(tmp_path, fmt="step")
    assert not list(tmp_path.iterdir())
    assert math.isclose(export.mesh_tolerance(Design.paper()), 0.1 * (1 - math.cos(math.pi / 32)))
