"""The generated MuJoCo model: structure, names, prestress, equilibrium, dead band, golden files."""

import math
import re
from pathlib import Path

import mujoco
import numpy as np
import pytest
from hypothesis import given, settings

from tensegrity_mj.errors import InfeasibleError
from tensegrity_mj.model import geometry
from tensegrity_mj.model.design import Design
from tensegrity_mj.model.equilibrium import generalized_force, oscillation_frequencies
from tensegrity_mj.model.mjcf import generate

from .conftest import designs

REPO = Path(__file__).resolve().parents[1]
EPS = np.finfo(float).eps
#: numbers in the XML carry 12 significant digits: a relative rounding of at most 5e-12
XML_ROUNDING = 5e-12


def compile_model(gen):
    return mujoco.MjModel.from_xml_string(gen.xml)


def assert_no_warnings(data):
    counts = {mujoco.mjtWarning(i).name: data.warning[i].number for i in range(len(data.warning))}
    assert not any(counts.values()), counts


def length_scale(d):
    return 2 * d.bar_length + d.base_side


def force_rounding_bound(model, d):
    """Generalized-force error from node/keyframe positions rounded to 12 digits.

    A position error δ = XML_ROUNDING·L moves each tendon end by ≤ 2δ; with spring rates
    k/l_r this changes each of 12 tension vectors by ≤ 2δ·k/l_r, and torques by that times
    the lever arm L. The prestress closed forms themselves are exact to ~100 ε·P.
    """
    L = length_scale(d)
    rate = float(model.tendon_stiffness.max())
    return 12 * 2 * XML_ROUNDING * L * rate * (1 + L) + 100 * EPS * d.pretension * (1 + L)


@pytest.mark.slow
@settings(max_examples=25)
@given(designs())
def test_many_designs_compile_prestress_and_step(d):
    try:
        gen = generate(d)
    except InfeasibleError:  # a heavy draw the structure cannot carry: refused, not a bug
        return
    model = compile_model(gen)
    data = mujoco.MjData(model)
    ps = d.prestress
    # at q0 every saddle has length S0 and every diagonal D0 (eqs 17–18)
    mujoco.mj_resetDataKeyframe(model, data, model.key("prestress").id)
    mujoco.mj_forward(model, data)
    tol_len = 10 * XML_ROUNDING * length_scale(d)
    np.testing.assert_allclose(data.ten_length[:6], ps.saddle_length, atol=tol_len)
    np.testing.assert_allclose(data.ten_length[6:], ps.diagonal_length, atol=tol_len)
    # stiffness k/l_r and springlength [0, l_r] as eq 25 gives
    np.testing.assert_allclose(model.tendon_lengthspring[:, 1], ps.rest_lengths, rtol=XML_ROUNDING)
    np.testing.assert_array_equal(model.tendon_lengthspring[:, 0], 0.0)
    np.testing.assert_allclose(
        model.tendon_stiffness, d.stiffness / ps.rest_lengths, rtol=XML_ROUNDING
    )
    # with gravity off, q0 is an equilibrium
    model.opt.gravity[:] = 0.0
    f = generalized_force(model, data, model.key("prestress").qpos)
    bound = force_rounding_bound(model, d)
    assert np.max(np.abs(f)) <= bound
    # ... and stays put: a stable equilibrium driven by a residual force f moves at most
    # 2|f|/K_min (static offset, doubled by the undamped overshoot), K_min = M ω_min²
    omega_min = oscillation_frequencies(model, model.key("prestress").qpos)[0]
    drift_bound = 2 * bound / (d.mass * omega_min**2) + 10 * XML_ROUNDING * length_scale(d)
    mujoco.mj_resetDataKeyframe(model, data, model.key("prestress").id)
    for _ in range(300):
        mujoco.mj_step(model, data)
    assert_no_warnings(data)
    assert np.max(np.abs(data.qpos[:3] - model.key("prestress").qpos[:3])) <= drift_bound


@pytest.mark.slow
@settings(max_examples=15)
@given(designs())
def test_equilibrium_keyframe_is_an_equilibrium_under_gravity(d):
    try:
        gen = generate(d)
    except InfeasibleError:
        return
    model = compile_model(gen)
    data = mujoco.MjData(model)
    f = generalized_force(model, data, model.key("equilibrium").qpos)
    # Newton stopped at |f| ≤ 1e-9·(weight + prestress scale); the keyframe adds 12-digit rounding
    newton = 1e-9 * (d.mass * d.gravity + 2 * d.pretension * (1 + length_scale(d)) + 1)
    assert np.max(np.abs(f)) <= newton + force_rounding_bound(model, d)
    # every tendon is taut there (a feasible equilibrium, eq 8)
    assert np.all(data.ten_length > model.tendon_lengthspring[:, 1])


def test_tension_of_each_tendon_is_k_over_lr_times_stretch(paper_model):
    # Isolate one tendon at a time (others' stiffness zeroed); MuJoCo's generalized force is then
    # −J_nᵀ T_n, so T_n = −J_n·f / J_n·J_n, to compare with (k/l_r)(l − l_r) at a stretched pose.
    model = compile_model(paper_model)
    model.opt.gravity[:] = 0.0
    data = mujoco.MjData(model)
    qpos = model.key("prestress").qpos.copy()
    mujoco.mj_integratePos(model, qpos, np.array([0.03, -0.02, 0.05, 0.01, 0.02, -0.015]), 1.0)
    rates = model.tendon_stiffness.copy()
    for n in range(12):
        model.tendon_stiffness[:] = 0.0
        model.tendon_stiffness[n] = rates[n]
        f = generalized_force(model, data, qpos)
        jac = np.zeros((model.ntendon, model.nv))
        mujoco.mju_sparse2dense(
            jac, data.ten_J, model.ten_J_rownnz, model.ten_J_rowadr, model.ten_J_colind
        )
        tension = -jac[n] @ f / (jac[n] @ jac[n])
        l, lr = data.ten_length[n], model.tendon_lengthspring[n, 1]
        expected = max(0.0, rates[n] * (l - lr))
        assert tension == pytest.approx(expected, rel=1e-12, abs=1e-9), n


def test_dead_band_slack_tendon_carries_no_force(paper_model):
    model = compile_model(paper_model)
    model.opt.gravity[:] = 0.0
    data = mujoco.MjData(model)
    qpos = model.key("prestress").qpos
    f_taut = generalized_force(model, data, qpos).copy()
    assert np.max(np.abs(f_taut)) < 1e-6  # q0 is balanced
    # make tendon 1 slack (rest length above its length): the structure loses its pull
    spring = model.tendon_lengthspring.copy()
    spring[0, 1] = data.ten_length[0] * 1.1
    model.tendon_lengthspring[:] = spring
    f_slack = generalized_force(model, data, qpos)
    jac = np.zeros((model.ntendon, model.nv))
    mujoco.mju_sparse2dense(
        jac, data.ten_J, model.ten_J_rownnz, model.ten_J_rowadr, model.ten_J_colind
    )
    t1 = model.tendon_stiffness[0] * (data.ten_length[0] - Design.paper().prestress.rest_lengths[0])
    # removing tendon 1's tension T1 changes the generalized force by exactly +J_1ᵀ T1
    np.testing.assert_allclose(f_slack - f_taut, jac[0] * t1, rtol=1e-10, atol=1e-9)
    # a tendon exactly at or below its rest length has zero force: push all rest lengths up
    spring[:, 1] = data.ten_length * 1.5
    model.tendon_lengthspring[:] = spring
    np.testing.assert_array_equal(generalized_force(model, data, qpos), 0.0)


def test_names_and_site_positions_follow_the_conventions(paper_model):
    model = compile_model(paper_model)
    data = mujoco.MjData(model)
    mujoco.mj_resetDataKeyframe(model, data, model.key("prestress").id)
    mujoco.mj_forward(model, data)
    d = Design.paper()
    assert [model.tendon(i).name for i in range(12)] == [f"t{i}" for i in range(1, 13)]
    assert {model.site(i).name for i in range(model.nsite)} == set(
        geometry.BASE_NODES + geometry.CABIN_NODES
    ) | {"pilot_head"}
    assert model.body("cabin").id > 0 and model.joint("cabin").type == mujoco.mjtJoint.mjJNT_FREE
    assert [model.key(i).name for i in range(model.nkey)] == ["prestress", "equilibrium"]
    assert model.opt.integrator == mujoco.mjtIntegrator.mjINT_RK4
    # By hand from docs/conventions.md (R = b/√3, φ = 210°, 90°, 330°): A11 = (−b/2, −b/(2√3), 0),
    # A21 = (0, b/√3, 0), A31 = (b/2, −b/(2√3), 0), so A11→A31 ∥ e1; B11 = A11 + l(sin δ cos α, sin
    # δ sin α, cos δ).
    b, l, a, dl = d.base_side, d.bar_length, d.alpha, d.delta
    site = lambda name: data.site_xpos[model.site(name).id]  # noqa: E731
    tol = 10 * XML_ROUNDING * length_scale(d)
    np.testing.assert_allclose(site("A11"), [-b / 2, -b / (2 * math.sqrt(3)), 0], atol=tol)
    np.testing.assert_allclose(site("A21"), [0, b / math.sqrt(3), 0], atol=tol)
    np.testing.assert_allclose(site("A31"), [b / 2, -b / (2 * math.sqrt(3)), 0], atol=tol)
    u1 = [math.sin(dl) * math.cos(a), math.sin(dl) * math.sin(a), math.cos(dl)]
    np.testing.assert_allclose(site("B11"), site("A11") + l * np.array(u1), atol=tol)
    # bar 2 at α + 240°, bar 3 at α + 120° (the paper's Fig. 2 convention)
    u2 = [
        math.sin(dl) * math.cos(a + 4 * math.pi / 3),
        math.sin(dl) * math.sin(a + 4 * math.pi / 3),
        math.cos(dl),
    ]
    np.testing.assert_allclose(site("B21"), site("A21") + l * np.array(u2), atol=tol)
    # cabin frame s: origin at the centre of B12B22B32 (the mass centre), s1 ∥ B12→B32, rotated by
    # ψ0 = 300°
    np.testing.assert_allclose(
        (site("B12") + site("B22") + site("B32")) / 3, [0, 0, d.prestress.z0], atol=tol
    )
    s1 = site("B32") - site("B12")
    np.testing.assert_allclose(
        s1 / np.linalg.norm(s1), [math.cos(-math.pi / 3), math.sin(-math.pi / 3), 0], atol=tol
    )
    np.testing.assert_allclose(data.xipos[model.body("cabin").id], [0, 0, d.prestress.z0], atol=tol)
    np.testing.assert_allclose(model.body("cabin").mass, d.mass)
    np.testing.assert_allclose(model.body("cabin").inertia, d.inertia)
    # cabin bar A12B12 points down and out like the base bars, mirrored: −cos δ vertical
    bar = site("A12") - site("B12")
    assert bar[2] == pytest.approx(-l * math.cos(dl), abs=tol)
    # tendon endpoints are exactly the paper's (Appendix A) pairs
    for t in geometry.TENDONS:
        adr = model.tendon_adr[t.number - 1]
        ends = [model.site(int(model.wrap_objid[adr + k])).name for k in range(2)]
        assert tuple(ends) == t.nodes


def _tokens(text):
    return re.split(r"(-?\d+\.?\d*(?:e[-+]?\d+)?)", text)


#: the generator's provenance phrase in the header comment: which versions made the file, not the
#: model
PROVENANCE_PHRASE = re.compile(r"generated by tensegrity-mj (\S+) with MuJoCo (\S+?)\.(?=\s)")


def model_text(xml: str) -> str:
    """The XML without the versions that made it (checked by the provenance tests instead)."""
    text, n = PROVENANCE_PHRASE.subn("generated by tensegrity-mj with MuJoCo", xml, count=1)
    assert n == 1, "the header comment no longer says which versions generated the model"
    return text


def assert_same_model_text(committed: str, fresh: str):
    """Same model: same text but for the versions that generated it, numbers equal to 1e-9
    relative (12-digit printing may differ in the last digit across BLAS builds; anything
    larger is a real change)."""
    a, b = _tokens(model_text(committed)), _tokens(model_text(fresh))
    assert len(a) == len(b), "structure differs; regenerate with `make models`"
    for i, (x, y) in enumerate(zip(a, b, strict=False)):
        if i % 2:
            assert float(x) == pytest.approx(float(y), rel=1e-9, abs=1e-12), f"number {x} vs {y}"
        else:
            assert x == y, f"text differs: {x!r} vs {y!r}; regenerate with `make models`"


@pytest.mark.slow
def test_committed_models_match_a_fresh_generation(paper_model):
    committed = (REPO / "models" / "tensegrity_simulator.xml").read_text()
    fresh = generate(
        Design.paper(), command="tensegrity-mj generate -o models/tensegrity_simulator.xml --scene"
    ).xml
    assert_same_model_text(committed, fresh)
    assert (
        REPO / "models" / "tensegrity_simulator_scene.xml"
    ).read_text() == paper_model.scene_xml("tensegrity_simulator.xml")


@pytest.mark.slow
def test_golden_comparison_ignores_the_versions_but_not_the_model():
    fresh = generate(Design.paper()).xml
    older = PROVENANCE_PHRASE.sub(
        "generated by tensegrity-mj 0.0.9 with MuJoCo 3.9.9.", fresh, count=1
    )
    assert_same_model_text(older, fresh)  # another generator version is the same model
    changed = fresh.replace('stiffness="', 'stiffness="1', 1)
    with pytest.raises(AssertionError, match="number"):
        assert_same_model_text(changed, fresh)


@pytest.mark.slow
def test_fresh_model_records_the_versions_that_made_it():
    from importlib import metadata

    made = PROVENANCE_PHRASE.search(generate(Design.paper()).xml)
    assert made.groups() == (metadata.version("tensegrity-mj"), mujoco.__version__)


def test_committed_models_were_made_with_the_pinned_mujoco():
    """Upgrading MuJoCo is deliberate: the pin in .ci/constraints.txt moves with regenerated
    models."""
    pins = dict(
        line.split("==")
        for line in (REPO / ".ci" / "constraints.txt").read_text().split()
        if "==" in line and not line.startswith("#")
    )
    made = PROVENANCE_PHRASE.search((REPO / "models" / "tensegrity_simulator.xml").read_text())
    assert made.group(2) == pins["mujoco"], (
        f"models/ were generated with MuJoCo {made.group(2)} but .ci/constraints.txt "
        f"pins {pins['mujoco']}: regenerate them (make models) and re-run the validation"
    )


def test_committed_scene_loads_and_steps_without_warnings():
    model = mujoco.MjModel.from_xml_path(str(REPO / "models" / "tensegrity_simulator_scene.xml"))
    data = mujoco.MjData(model)
    mujoco.mj_resetDataKeyframe(model, data, model.key("equilibrium").id)
    for _ in range(500):
        mujoco.mj_step(model, data)
    assert_no_warnings(data)
    # the equilibrium keyframe does not move (residual force ≲ 1e-6 N, K ~ 1e4 N/m)
    np.testing.assert_allclose(data.qpos, model.key("equilibrium").qpos, atol=1e-8)


def test_infeasible_mass_is_refused():
    # 5 t pushes the paper's cabin down through the base (Z < 0) before any tendon slackens
    with pytest.raises(InfeasibleError, match=r"cannot carry its mass: bars \w+ and \w+ touch"):
        generate(Design(mass=5000.0, inertia=(3000.0, 4000.0, 5000.0)))
    # a low pretension lets the diagonals go slack under the paper's mass
    with pytest.raises(InfeasibleError, match="cannot carry its mass: tendon"):
        generate(Design(pretension=300.0))


def _same_compiled_model(a, b):
    """Two compiled models are the same: sizes and every scene-relevant array equal (to 12-digit
    text rounding)."""
    for size in (
        "nbody",
        "ngeom",
        "nsite",
        "ntendon",
        "nlight",
        "ntex",
        "nmat",
        "nmesh",
        "nkey",
        "nmocap",
        "nq",
    ):
        assert getattr(a, size) == getattr(b, size), size
    for field in (
        "geom_size",
        "geom_pos",
        "geom_quat",
        "geom_rgba",
        "light_pos",
        "light_dir",
        "light_diffuse",
        "light_type",
        "mat_texrepeat",
        "mat_reflectance",
        "mat_texid",
        "tex_type",
        "tex_width",
        "tex_height",
        "tendon_lengthspring",
        "tendon_stiffness",
        "key_qpos",
        "mesh_vertnum",
        "body_mass",
    ):
        np.testing.assert_allclose(
            getattr(a, field), getattr(b, field), rtol=XML_ROUNDING, atol=0, err_msg=field
        )
    for vis in (
        lambda m: m.vis.headlight.diffuse,
        lambda m: m.vis.headlight.ambient,
        lambda m: m.stat.center,
        lambda m: [m.stat.extent, m.vis.global_.azimuth, m.vis.global_.elevation],
        lambda m: m.vis.rgba.haze,
    ):
        np.testing.assert_array_equal(vis(a), vis(b))


@pytest.mark.slow
def test_scene_built_with_mjspec_equals_the_scene_files(paper_model, tmp_path):
    """The in-memory scene (MjSpec: model + floor, sky, lights) compiles to the same model as the
    scene file that includes the model and as the standalone scene text (one description, three
    forms)."""
    (tmp_path / "m.xml").write_text(paper_model.xml)
    (tmp_path / "s.xml").write_text(paper_model.scene_xml("m.xml"))
    from_file = mujoco.MjModel.from_xml_path(str(tmp_path / "s.xml"))
    from_spec = paper_model.scene_spec().compile()
    standalone = mujoco.MjModel.from_xml_string(paper_model.standalone_scene_xml())
    _same_compiled_model(from_spec, from_file)
    _same_compiled_model(standalone, from_file)
    assert from_spec.ngeom == mujoco.MjModel.from_xml_string(paper_model.xml).ngeom + 1  # the floor
    # the standalone text keeps the model file's numbers and comments (MjSpec.to_xml would keep six
    # digits)
    assert (
        paper_model.xml.split("\n", 1)[1].rsplit("</mujoco>", 1)[0]
        in paper_model.standalone_scene_xml()
    )


def test_render_model_adds_only_a_mocap_ghost(paper_model):
    from tensegrity_mj.outputs.render import render_model

    scene = paper_model.scene_spec().compile()
    model = render_model(paper_model)
    assert model.nq == scene.nq and model.nkey == scene.nkey and model.nmocap == 1
    ghost = model.body("ghost").id
    names = [model.geom(i).name for i in range(model.ngeom) if model.geom_bodyid[i] == ghost]
    assert names == [
        "ghost_cabin_deck",
        "ghost_cabin_fuselage",
        "ghost_bar_A12B12",
        "ghost_bar_A22B22",
        "ghost_bar_A32B32",
    ]
    # the ghost's bars lie where the cabin's do (same frame s), 1.4 times thicker
    for name in ("A12B12", "A22B22", "A32B32"):
        g, c = model.geom(f"ghost_bar_{name}"), model.geom(f"bar_{name}")
        np.testing.assert_allclose(g.pos, c.pos, atol=1e-12)
        assert g.size[0] == pytest.approx(1.4 * paper_model.design.bar_radius)
    assert np.all(model.geom_contype[model.geom_bodyid == ghost] == 0)


def _tumbling_plant():
    """The paper's MuJoCo plant flying free (prestress rest lengths held) from q_g kicked in every
    coordinate: the cabin translates, rotates and its tendons stretch and relax."""
    from tensegrity_mj.plants.mujoco_plant import MujocoPlant

    plant = MujocoPlant(Design.paper())
    q_g = plant.read().q
    plant.reset(
        q_g + np.array([0.05, -0.04, 0.03, 0.05, -0.04, 0.06]),
        np.array([0.4, -0.3, 0.5, 0.3, 0.2, -0.4]),
    )
    return plant


def test_pilot_head_sensors_measure_the_projects_specific_force():
    # MuJoCo's accelerometer and gyro at site pilot_head against the project's own kinematics at the
    # pilot's head (fidelity.head_motion: f = Rᵀ(Ẍ + g e3) + ω̇ × r + ω × (ω × r), ω = Ω q̇ in s) on
    # the same state and the same qacc, over 300 steps of a tumbling cabin. Two float64 paths
    # through the same kinematics (MuJoCo's spatial accelerations, and the 3-1-2 angles with Ω, Ω̇
    # and the qacc -> q̈ map, well conditioned at |φ|, |θ| < 0.1): a few hundred operations on terms
    # up to |f| + |ω̇||r| ≲ 30 m/s², so ≲ 300 ε · 30 ≈ 2e-12 m/s²: the tolerance
    from tensegrity_mj.flight.fidelity import head_motion

    plant = _tumbling_plant()
    m, d = plant.model, plant.data
    acc, gyro = (d.sensor(f"pilot_head_{k}") for k in ("accelerometer", "gyro"))
    worst_f = worst_w = 0.0
    spread = []
    for _ in range(300):
        plant.step()
        r = plant.read()
        f, w = head_motion(
            r.q[None],
            r.qd[None],
            plant.acceleration()[None],
            geometry.PILOT_HEAD,
            Design.paper().gravity,
        )
        worst_f = max(worst_f, float(np.abs(acc.data - f[0]).max()))
        worst_w = max(worst_w, float(np.abs(gyro.data - w[0]).max()))
        spread.append(f[0].copy())
        # the tendon and frame sensors are MuJoCo's own state, copied
        np.testing.assert_array_equal(
            d.sensordata[m.sensor("t1_length").adr[0] :][:12], d.ten_length
        )
        np.testing.assert_array_equal(d.sensor("cabin_pos").data, d.xpos[m.body("cabin").id])
        np.testing.assert_array_equal(d.sensor("cabin_quat").data, d.xquat[m.body("cabin").id])
    assert (
        np.ptp(np.array(spread), axis=0).max() > 1.0
    )  # the motion was not a rest: metres per second² of change
    assert worst_f <= 2e-12 and worst_w <= 2e-12, (
        worst_f,
        worst_w,
    )  # observed 3e-14 m/s², 2e-15 rad/s
    np.testing.assert_allclose(
        d.sensordata[m.sensor("t1_velocity").adr[0] :][:12], d.ten_velocity, rtol=0, atol=0
    )


def test_sensors_do_not_change_the_dynamics():
    # the same 300 free steps with MuJoCo's sensors computed and with them disabled (mjDSBL_SENSOR):
    # the states are bit-identical (the sensors read the state, they feed nothing back)
    runs = []
    for disable in (False, True):
        plant = _tumbling_plant()
        if disable:
            plant.model.opt.disableflags |= int(mujoco.mjtDisableBit.mjDSBL_SENSOR)
        start = plant.data.sensordata.copy()
        for _ in range(300):
            plant.step()
        runs.append(
            (plant.data.qpos.copy(), plant.data.qvel.copy(), np.any(plant.data.sensordata != start))
        )
    np.testing.assert_array_equal(runs[0][0], runs[1][0])
    np.testing.assert_array_equal(runs[0][1], runs[1][1])
    assert runs[0][2] and not runs[1][2]  # ... and the sensors were computed in the first run only
