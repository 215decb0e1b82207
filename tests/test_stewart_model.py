"""The Stewart platform's MuJoCo model and plant: structure, closure, readings, holding home,
files and the CLI."""

import math
from pathlib import Path

import mujoco
import numpy as np
import pytest

from tensegrity_mj.cli import main
from tensegrity_mj.model.design import Design
from tensegrity_mj.stewart.control import LegServo
from tensegrity_mj.stewart.loop import run_stewart
from tensegrity_mj.stewart.mjcf import generate, pilot_head
from tensegrity_mj.stewart.plant import StewartPlant
from tests.test_mjcf import PROVENANCE_PHRASE, assert_no_warnings, assert_same_model_text

REPO = Path(__file__).resolve().parents[1]
EPS = np.finfo(float).eps


@pytest.fixture(scope="module")
def plant():
    return StewartPlant(Design.paper())


def test_model_structure_and_names(plant):
    m = plant.model
    d = Design.paper()
    assert (m.nq, m.nv, m.nu, m.neq) == (
        25,
        24,
        6,
        6,
    )  # free cabin + 6 × (2 hinges, 1 slide); 6 connects
    assert m.joint("cabin").type == mujoco.mjtJoint.mjJNT_FREE and m.joint("cabin").qposadr[0] == 0
    assert m.body("cabin").mass[0] == pytest.approx(d.mass) and np.allclose(
        m.body("cabin").inertia, d.inertia
    )
    for n in range(1, 7):
        assert (
            m.joint(f"leg{n}_u1").type == m.joint(f"leg{n}_u2").type == mujoco.mjtJoint.mjJNT_HINGE
        )
        assert m.joint(f"leg{n}").type == mujoco.mjtJoint.mjJNT_SLIDE
        assert m.eq(f"leg{n}_spherical").type == mujoco.mjtEq.mjEQ_CONNECT
        assert m.actuator(f"leg{n}").trnid[0] == m.joint(f"leg{n}").id
        assert m.actuator(f"leg{n}").ctrlrange[1] == pytest.approx(plant.limits.force, rel=1e-11)
        assert m.body(f"leg{n}_housing").mass[0] > 0 and m.body(f"leg{n}_rod").mass[0] > 0
    np.testing.assert_allclose(m.site("pilot_head").pos, pilot_head())
    assert m.site("pilot_head").bodyid[0] == m.body("cabin").id


def test_closure_is_well_posed_at_home(plant):
    """24 DOF − 18 independent connect rows = the platform's 6 (no redundant constraint)."""
    plant.reset_equilibrium()
    d = plant.data
    assert d.nefc == 18
    jac = d.efc_J.reshape(d.nefc, plant.model.nv)
    s = np.linalg.svd(jac, compute_uv=False)
    assert s[-1] / s[0] > 1e-2  # full row rank, well conditioned


def test_reset_closes_every_leg_and_reads_back_the_state(plant):
    rng = np.random.default_rng(11)
    g = plant.geometry
    for _ in range(3):
        q = g.home + rng.uniform(-1, 1, 6) * np.array([math.radians(12)] * 3 + [0.25] * 3)
        qd = rng.normal(size=6) * np.array([0.3] * 3 + [0.4] * 3)
        plant.reset(q, qd)
        d, m = plant.data, plant.model
        r = plant.read()
        np.testing.assert_allclose(r.q, q, atol=1e-13)
        np.testing.assert_allclose(r.qd, qd, atol=1e-13)
        # the tips sit on the platform joints and move with them: the analytic IK and MuJoCo's
        # kinematics agree to the model file's 12 significant digits (positions and quaternions,
        # 5e-13 relative, over levers of ≤ 2.6 m, a few of them in a chain: 2e-11 m)
        for n in range(1, 7):
            tip, joint = m.site(f"leg{n}_tip").id, m.site(f"platform_joint_{n}").id
            assert np.linalg.norm(d.site_xpos[tip] - d.site_xpos[joint]) < 2e-11
        np.testing.assert_allclose(r.lengths, g.leg_lengths(q), atol=1e-12)
        np.testing.assert_allclose(r.rates, g.leg_rates(q, qd), atol=1e-12)
        np.testing.assert_allclose(r.universal, g.universal_angles(q), atol=1e-12)
        np.testing.assert_allclose(
            r.spherical, g.spherical_angles(q), atol=1e-9
        )  # arctan2 of two readings
        np.testing.assert_allclose(r.jacobian, g.leg_jacobian(q))
        vel = np.zeros(6)
        for n in range(
            1, 7
        ):  # the tips' velocities equal the platform joints' (the connects' rows)
            mujoco.mj_objectVelocity(
                m, d, mujoco.mjtObj.mjOBJ_SITE, m.site(f"leg{n}_tip").id, vel, 0
            )
            v_tip = vel[3:].copy()
            mujoco.mj_objectVelocity(
                m, d, mujoco.mjtObj.mjOBJ_SITE, m.site(f"platform_joint_{n}").id, vel, 0
            )
            np.testing.assert_allclose(v_tip, vel[3:], atol=2e-11)


def test_home_keyframe_holds_the_static_forces(plant):
    plant.reset_equilibrium()
    np.testing.assert_allclose(plant.data.ctrl, plant.generated.ctrl_home)
    np.testing.assert_allclose(plant.read().q, plant.geometry.home, atol=1e-15)
    assert (plant.generated.ctrl_home > 0).all()  # every leg carries weight


def test_servo_holds_home_under_gravity_without_warnings(plant):
    """2 s at home with the servo. The connects start unloaded (the keyframe has no violation) and
    settle within ~0.1 s (the servo's slowest mode decays as e^(−31 t)). Then:

    * each connect's gap r is MuJoCo's soft-constraint rest: a_ref = −K·imp·r balances the
      regularised force R f, so |r| = |R f| / (K imp) (efc_R, efc_KBIP), to 1e-6 relative;
    * the cabin sits off home by those gaps moved rigidly onto its platform joints: at most
      2 max|r| in position and 2 max|r| / (joint radius) in angle;
    * the feedforward is exact at home, and the sag δ ≤ 2 max|r| changes the legs' inclination by
      δ/L, so the force needed differs by ≲ f δ / L, which the servo takes up with an error
      f δ / (L k_p); twice that bounds the leg lengths' error."""
    plant.reset_equilibrium()
    g = plant.geometry
    n = 2001
    t = np.arange(n) * plant.dt
    still = np.zeros((n, 6))
    servo = LegServo(g, plant.limits)
    run = run_stewart(plant, servo, (t, np.tile(g.home, (n, 1)), still, still), t_end=t[-1])
    assert run.stop_reason is None and run.faults == []
    assert_no_warnings(plant.data)
    d = plant.data
    rest = np.abs(d.efc_R * d.efc_force) / (d.efc_KBIP[:, 0] * d.efc_KBIP[:, 2])
    np.testing.assert_allclose(np.abs(d.efc_pos), rest, rtol=1e-6)
    gap = np.abs(d.efc_pos).max()
    assert 0 < gap < 1e-4
    assert np.abs(run.q[-1, 3:] - g.home[3:]).max() <= 2 * gap
    assert np.abs(run.q[-1, :3]).max() <= 2 * gap / np.linalg.norm(g.platform_joints[0, :2])
    settled = run.t >= 1.0
    force = np.abs(plant.generated.ctrl_home).max()
    bound = 2 * force * (2 * gap) / (g.leg_length_min * servo.gains.stiffness)
    assert np.abs(run.leg_lengths[settled] - g.leg_length_home).max() <= bound


def test_committed_model_matches_a_fresh_generation():
    committed = (REPO / "models" / "stewart_platform.xml").read_text()
    gen = generate(
        Design.paper(),
        command="tensegrity-mj generate --base stewart -o models/stewart_platform.xml --scene",
    )
    assert_same_model_text(committed, gen.xml)
    assert (REPO / "models" / "stewart_platform_scene.xml").read_text() == gen.scene_xml(
        "stewart_platform.xml"
    )
    from importlib import metadata

    assert PROVENANCE_PHRASE.search(gen.xml).groups() == (
        metadata.version("tensegrity-mj"),
        mujoco.__version__,
    )


def test_scenes_load_and_hold_the_keyframe_without_warnings(tmp_path):
    gen = generate(Design.paper())
    (tmp_path / "s.xml").write_text(gen.xml)
    (tmp_path / "s_scene.xml").write_text(gen.scene_xml("s.xml"))
    (tmp_path / "alone.xml").write_text(gen.standalone_scene_xml())
    model = mujoco.MjModel.from_xml_string(gen.xml)
    for name in ("s_scene.xml", "alone.xml"):
        scene = mujoco.MjModel.from_xml_path(str(tmp_path / name))
        assert scene.ngeom == model.ngeom + 1 and scene.nq == model.nq  # the floor
        data = mujoco.MjData(scene)
        mujoco.mj_resetDataKeyframe(scene, data, scene.key("home").id)
        for _ in range(200):
            mujoco.mj_step(scene, data)
        assert_no_warnings(data)
        # the static forces alone hold home over 0.2 s: only the connects' settling (≲ 0.1 mm)
        # moves it
        np.testing.assert_allclose(data.qpos[:3], gen.qpos_home[:3], atol=1e-4)


def test_generate_base_stewart_cli(tmp_path):
    out = tmp_path / "sub" / "hexapod.xml"
    assert (
        main(
            [
                "generate",
                "--base",
                "stewart",
                "-o",
                str(out),
                "--base-side",
                "2.5",
                "--mass",
                "90",
                "--scene",
            ]
        )
        == 0
    )
    model = mujoco.MjModel.from_xml_path(str(out))
    assert model.body("cabin").mass[0] == pytest.approx(90.0)
    joints = np.array([model.site(f"base_joint_{n}").pos for n in range(1, 7)])
    np.testing.assert_allclose(np.linalg.norm(joints, axis=1), 2.5 / math.sqrt(3), rtol=1e-11)
    assert "Regenerate: tensegrity-mj generate --base stewart -o " in out.read_text()
    assert "--base-side 2.5 --mass 90 --scene" in out.read_text()
    assert (
        mujoco.MjModel.from_xml_path(str(out.with_name("hexapod_scene.xml"))).ngeom
        == model.ngeom + 1
    )


@pytest.mark.parametrize(
    "args,message",
    [
        (["-o", "m.txt"], "must end in .xml"),
        (["-o", "m.xml", "--base-side", "-1"], "base_side must be positive and finite (m)"),
    ],
)
def test_generate_base_stewart_bad_input(tmp_path, monkeypatch, capsys, args, message):
    monkeypatch.chdir(tmp_path)
    assert main(["generate", "--base", "stewart", *args]) == 2
    err = capsys.readouterr().err
    assert message in err and len(err.strip().splitlines()) == 1 and list(tmp_path.iterdir()) == []


def test_generate_unknown_base_is_a_usage_error(capsys):
    with pytest.raises(SystemExit) as exc:
        main(["generate", "--base", "hexapod", "-o", "m.xml"])
    assert exc.value.code == 2 and "invalid choice: 'hexapod'" in capsys.readouterr().err


def test_scalar_cabin_state_is_the_coordinates_modules():
    """The plant's per-step conversion against tensegrity_mj.model.coordinates (the one
    implementation): the same formulas, the same numbers to a few ulp."""
    from tensegrity_mj.model.coordinates import paper_acceleration, paper_state
    from tensegrity_mj.stewart.plant import cabin_acceleration, cabin_state

    rng = np.random.default_rng(2)
    for _ in range(20):
        quat = rng.normal(size=4)
        qpos = np.concatenate(
            [rng.normal(size=3), quat / np.linalg.norm(quat) * rng.uniform(0.9, 1.1)]
        )
        qvel, qacc = rng.normal(size=6), rng.normal(size=6)
        psi_ref = rng.uniform(-7, 7)
        ref = paper_state(qpos, qvel, psi_ref)
        q, qd = cabin_state(qpos, qvel, psi_ref)
        np.testing.assert_allclose(q, ref.q, rtol=1e-14, atol=1e-14)
        np.testing.assert_allclose(qd, ref.qd, rtol=1e-12, atol=1e-13)
        np.testing.assert_allclose(
            cabin_acceleration(qacc, q, qd), paper_acceleration(qacc, ref), rtol=1e-12, atol=1e-12
        )


def test_reset_refuses_a_state_that_is_not_six_finite_numbers(plant):
    from tensegrity_mj.errors import SimulationError

    with pytest.raises(SimulationError, match="6 finite numbers"):
        plant.reset(np.full(6, np.nan), np.zeros(6))
    with pytest.raises(SimulationError, match="6 finite numbers"):
        plant.reset(np.zeros(7), np.zeros(6))
    plant.reset_equilibrium()
