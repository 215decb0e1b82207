"""The batched closed loop on MuJoCo Warp (float32, Warp's CPU device here) against MuJoCo C
(float64).

Two checks, each against the plain float64 implementation:

* one step of the device loop on random states — the control kernel against the numpy
  reference (TrackingController.commands on the very float32 inputs the kernel read), and the
  row's left-limit q̈ against MuJoCo C's own forward dynamics with the old tendons;
* a whole flight of three cabins (mass and inertia ×0.7, ×1, ×1.3, the robust-nominal
  manoeuvre until its desired motion leaves D at 1.742 s: 1742 steps, slack events from
  1.48 s) against the MuJoCo C batch.

Every bound is written in ε32 = 2⁻²³ ≈ 1.2e-7, the float32 relative spacing (one rounding
is ≤ ε32/2; a formula of k operations is good to ~k ε32/2). Warp's kernel cache makes reruns
fast: the first run compiles MuJoCo Warp's kernels and ours (~20 s here), later runs load them.
"""

import json
import math

import mujoco
import numpy as np
import pytest

pytest.importorskip("mujoco_warp")

from tensegrity_mj.compiled import layout as ly  # noqa: E402
from tensegrity_mj.compiled import warp_batch as wb  # noqa: E402
from tensegrity_mj.control import ControllerParams, TrackingController  # noqa: E402
from tensegrity_mj.errors import TensegrityError  # noqa: E402
from tensegrity_mj.loop.reference import DesiredTrack, Domain  # noqa: E402
from tensegrity_mj.model.design import Design  # noqa: E402
from tensegrity_mj.studies import experiments as ex  # noqa: E402
from tensegrity_mj.studies.batch import nominal_tracker, run_batch  # noqa: E402

EPS32 = float(np.finfo(np.float32).eps)
GAMMA = ControllerParams.paper().gamma  # 25/s: the closed loop's guaranteed contraction rate
LAMBDA = 26.0  # Λ of eq 52 (1/s)


def random_state(rng):
    """A state inside D (ψ, φ, θ within ±0.5 rad, X, Y within ±1 m) with random rates."""
    q = np.array(
        [
            math.radians(300) + rng.uniform(-0.5, 0.5),
            *rng.uniform(-0.5, 0.5, 2),
            *rng.uniform(-1, 1, 2),
            3.4,
        ]
    )
    return q, rng.standard_normal(6)


# ------------------------------------------------------------------------------- one step, pieces
@pytest.fixture(scope="module")
def one_step():
    """One step of the device loop on 40 random worlds with random old tendons; the MuJoCo C
    readings there."""
    d = Design.paper()
    tracker, plant = nominal_tracker(d, params=ControllerParams.paper())
    ctrl = TrackingController(tracker, d.prestress.rest_lengths, np.full(12, d.stiffness))
    n_world, rng = 40, np.random.default_rng(7)
    states, olds, des, ref = [], [], [], []
    for _ in range(n_world):
        plant.reset(*random_state(rng))
        qpos, qvel = (
            np.asarray(plant.data.qpos, np.float32),
            np.asarray(plant.data.qvel, np.float32),
        )
        old = (d.prestress.rest_lengths * (1 + 0.02 * rng.standard_normal(12))).astype(np.float32)
        rate = (d.stiffness / old.astype(float)).astype(np.float32)
        # MuJoCo C at exactly the float32 values the device holds
        plant.data.qpos[:], plant.data.qvel[:] = qpos, qvel
        plant.set_tendons(old.astype(float), rate.astype(float))
        mujoco.mj_forward(plant.model, plant.data)
        psi = np.float32(plant.psi_branch)
        plant.adopt(float(psi))
        r, qdd = plant.read(), plant.acceleration()
        row = (np.concatenate([r.q, r.qd, qdd]) + 0.01 * rng.standard_normal(18)).astype(np.float32)
        states.append((qpos, qvel, psi))
        olds.append((old, rate))
        des.append(row)
        ref.append((r, qdd))
    des = np.array(des, dtype=float)
    track = DesiredTrack(
        np.zeros(1), des[:, None, :6], des[:, None, 6:12], des[:, None, 12:], np.arange(n_world)
    )
    cabins = wb.WarpCabins([d] * n_world, plant.dt, device="cpu")
    wp = cabins.wp
    with wb.quiet_warp(wp), wp.ScopedDevice("cpu"):
        loop = wb._DeviceLoop(cabins, ctrl, track, 1, np.ones(n_world, dtype=int), True)
        loop.d.qpos.assign(np.array([s[0] for s in states]))
        loop.d.qvel.assign(np.array([s[1] for s in states]))
        loop.psi_ref.assign(np.array([s[2] for s in states]))
        loop.m.tendon_lengthspring.assign(
            np.stack([np.column_stack([np.zeros(12, np.float32), o[0]]) for o in olds])
        )
        loop.m.tendon_stiffness.assign(np.array([o[1] for o in olds]))
        cabins.mjw.forward(loop.m, loop.d)  # the position stage and q̈ with the old tendons
        loop.launch_step()
        rows = loop.hist.numpy()[0].T.astype(float)  # (worlds, WIDTH)
    return ctrl, plant, des, ref, rows


@pytest.mark.slow
def test_control_kernel_equals_the_numpy_controller_within_float32(one_step):
    """The kernel's row against TrackingController.commands on the same float32 state, lengths and
    Jacobian.

    The kernel reads MuJoCo Warp's float32 kinematics (lengths, ten_J, site positions: each a
    few operations from qpos, ≤ 8 ε32 of its scale) and computes in float32:
    q: angles from the quaternion (~10 operations; ψ then shifted by 2π next to 5.2 rad) → 8 ε32
    (1 + |q|); q̇ = Ω⁻¹ω: 8 ε32 |q̇| / cos φ, plus |q̇| times the angle error;
    u = −(Q + g) η with η = q̃̇ + Λq̃ (g = ρ²/(ρ‖η‖ + ε), the robust gain): the state errors through
    the gains, (‖Q‖ + g)(δq̇ + ‖Λ‖ δq), plus 16 ε32 of the two terms' size;
    T^a = A⁻¹(u0 − u): ‖A⁻¹‖∞ δu, plus 32 ε32 cond(A^a) |T| for A's float32 entries and
    Gauss–Jordan; l_r = k l/(k + T): l_r (16 ε32 + δT/(k + T)); cond = ‖A‖₁‖A⁻¹‖₁: 16 ε32 cond (1 +
    cond).
    """
    ctrl, plant, des, ref, rows = one_step
    trk = ctrl.tracker
    act = trk.active_index
    worst = {}
    for w, (r, _) in enumerate(ref):
        cmd = ctrl.commands(
            r.q[None],
            r.qd[None],
            r.lengths[None],
            r.jacobian[None],
            des[w, None, :6],
            des[w, None, 6:12],
            des[w, None, 12:],
        )
        h = rows[w]
        tol_q = 8 * EPS32 * (1 + np.abs(r.q))
        cos_phi = math.cos(r.q[1])
        tol_qd = (
            8 * EPS32 * np.abs(r.qd) / cos_phi + np.abs(r.qd).max() * tol_q[1:3].max()
        )  # Ω⁻¹ reads φ, θ
        q_err, qd_err = r.q - des[w, :6], r.qd - des[w, 6:12]
        eta = qd_err + trk.Lambda @ q_err
        u = cmd.control[0]
        qn = np.linalg.norm(trk.Q, 2)
        gain = np.linalg.norm(u + trk.Q @ eta) / np.linalg.norm(eta)
        tol_u = (qn + gain) * (tol_qd.max() + LAMBDA * tol_q.max()) + 16 * EPS32 * (
            qn + gain
        ) * np.abs(eta).max()
        a_inv = np.linalg.inv(r.jacobian[:, act])
        t_req, cond = cmd.requested_tensions[0], float(cmd.condition[0])
        tol_t = np.abs(a_inv).sum(axis=1).max() * tol_u + 32 * EPS32 * cond * np.abs(t_req).max()
        rest = cmd.rest_lengths[0]
        t_all = np.zeros(12)
        t_all[act] = np.maximum(t_req, 0.0)
        tol_rest = rest * (16 * EPS32 + tol_t / (ctrl.stiffness + t_all))
        checks = {
            "q": (h[ly.Q : ly.Q + 6], r.q, tol_q),
            "qd": (h[ly.QD : ly.QD + 6], r.qd, tol_qd),
            "u": (h[ly.U : ly.U + 6], u, tol_u),
            "T": (h[ly.REQ : ly.REQ + 6], t_req, tol_t),
            "rest": (h[ly.REST : ly.REST + 12], rest, tol_rest),
            "cond": (h[ly.COND], cond, 16 * EPS32 * cond * (1 + cond)),
            "bars": (h[ly.BARS : ly.BARS + 36], r.bars.ravel(), 8 * EPS32 * np.abs(r.bars).max()),
            "lengths": (h[ly.LEN : ly.LEN + 12], r.lengths, 8 * EPS32 * r.lengths),
        }
        for name, (got, want, tol) in checks.items():
            err = np.abs(np.asarray(got) - want)
            assert np.all(err <= tol), (name, w, err, tol)
            worst[name] = max(worst.get(name, 0.0), float(np.max(err / tol)))
        far = np.abs(t_req) > tol_t  # slack flags agree wherever T^a is not within its error of 0
        assert np.array_equal((h[ly.SLACK : ly.SLACK + 6] > 0.5)[far], cmd.slack[0, act][far])
    # observed here: errors reach 1/3 of the lengths' and bars' bounds, 1/15 of q's and u's, 1/170
    # of T's (the worst-case alignment with A⁻¹'s largest direction does not happen on random
    # states)
    assert worst["lengths"] > 0.03 and worst["q"] > 3e-3, worst  # the bounds are not vacuous


def test_left_limit_acceleration_equals_mujoco_c_with_the_old_tendons(one_step):
    """The row's q̈ (the new-tendon q̈ less M⁻¹ Σ J_tᵀ(T_old − T_new), in paper coordinates) against
    MuJoCo C's mj_forward with the old tendons at the same float32 state.

    Both sum tendon forces of ~1e3 N that cancel against gravity: float32 leaves ~16 ε32 of the
    force scale F = Σ_t |T_t| max|J| + M g per unit of the least inertia (the cabin mass, 140 kg;
    inertia 300 kg m² with lever arms ≤ 5 m), the correction adds as much again for the tension
    change, and Ω⁻¹ (1/cos φ) and Ω̇ q̇ (~|q̇|² times the angle error) carry it to paper coordinates.
    """
    ctrl, plant, des, ref, rows = one_step
    d = Design.paper()
    for w, (r, qdd) in enumerate(ref):
        tension = np.maximum(
            ctrl.stiffness
            / rows[w, ly.REST : ly.REST + 12]
            * (r.lengths - rows[w, ly.REST : ly.REST + 12]),
            0,
        )
        force = (np.abs(r.jacobian).max() * tension.sum() * 2 + d.mass * d.gravity) / d.mass
        tol = (32 * EPS32 * force / math.cos(r.q[1]) + 16 * EPS32 * np.abs(r.qd).max() ** 2) * 2
        err = np.abs(rows[w, ly.QDD : ly.QDD + 6] - qdd)
        assert np.all(err <= tol), (w, err, tol)


def test_gauss_jordan_inverts_and_reports_a_singular_matrix():
    """[A | I] → [I | A⁻¹] in float32, and a zero pivot column marked NaN.

    Gauss–Jordan with partial pivoting on n = 6 (growth factor ~1 here) leaves ≲ n ε32 cond₁(A) of
    A⁻¹'s scale (observed: 1/30 of that).
    """
    wp = wb.modules()[0]
    wk = wb.modules()[2]

    @wp.kernel
    def invert(aug: wp.array(dtype=wk.mat6x12), out: wp.array(dtype=wk.mat6x12)):
        i = wp.tid()
        out[i] = wk.gauss_jordan(aug[i])

    rng = np.random.default_rng(3)
    mats = [rng.standard_normal((6, 6)) + 3 * np.eye(6) for _ in range(20)]
    singular = np.eye(6)
    singular[:, 2] = 0.0
    aug = np.stack([np.hstack([a, np.eye(6)]) for a in [*mats, singular]]).astype(np.float32)
    with wb.quiet_warp(wp), wp.ScopedDevice("cpu"):
        src = wp.array(aug, dtype=wk.mat6x12)
        out = wp.zeros_like(src)
        wp.launch(invert, dim=len(aug), inputs=[src, out])
        res = out.numpy().astype(float)
    for a, r in zip(mats, res, strict=False):
        a32 = a.astype(np.float32).astype(float)
        inv = np.linalg.inv(a32)
        bound = 6 * EPS32 * np.linalg.cond(a32, 1)
        assert np.abs(r[:, :6] - np.eye(6)).max() <= bound
        assert np.abs(r[:, 6:] - inv).max() <= bound * np.abs(inv).max()
    assert np.isnan(res[-1][0, 0])


@pytest.mark.slow
def test_divergence_is_reported_for_its_world_only(monkeypatch):
    """A world started above MuJoCo's 1e10 bound on qvel diverges in its first step (one row, as on
    MuJoCo C); the other world flies on unchanged."""
    d = Design.paper()
    cabins = [ex.perturbed(d, 0.8), ex.perturbed(d, 1.2)]
    base = run_batch(cabins, d, duration=0.005, backend="mujoco-warp", device="cpu")
    original = wb.WarpCabins._device_data

    def kicked(self, m):
        data = original(self, m)
        qvel = data.qvel.numpy()
        qvel[1, 5] = 2e10
        data.qvel.assign(qvel)
        return data

    monkeypatch.setattr(wb.WarpCabins, "_device_data", kicked)
    run = run_batch(cabins, d, duration=0.005, backend="mujoco-warp", device="cpu")
    bad = run.results[1]
    assert len(bad.t) == 1 and bad.faults[-1].kind == "divergence"
    assert (
        bad.stop_reason
        == "MuJoCo Warp diverged in the step ending at t = 0.001 s (" + wb.DIVERGENCE + ")"
    )
    for name, x in base.results[0].arrays().items():
        np.testing.assert_array_equal(x, getattr(run.results[0], name), err_msg=name)


# ------------------------------------------------------------------------------- a whole flight
@pytest.fixture(scope="module")
def flights():
    """Three cabins (×0.7, ×1, ×1.3), robust-nominal until the desired motion leaves D: MuJoCo C and
    MuJoCo Warp."""
    d = Design.paper()
    cabins = [ex.perturbed(d, 0.7), d, ex.perturbed(d, 1.3)]
    c = run_batch(cabins, d, scenario="robust-nominal", duration=2.0)
    w = run_batch(
        cabins, d, scenario="robust-nominal", duration=2.0, backend="mujoco-warp", device="cpu"
    )
    return cabins, c, w


def _tolerances(res, cabin):
    """Bounds on the float32 − float64 difference over a run, from its scales.

    State: each of the 4 RK4 stages of a step rounds the state to float32 (≤ ε32/2 of |q|); the
    closed loop contracts at γ = 25/s, so an error older than ~1/(γ dt) = 40 steps has decayed:
    |δq| ≤ 40 · 4 · ε32/2 · |q|max = 80 ε32 |q|max ≈ 1e-5 |q|max (ψ ≈ 5.2 rad, Z ≈ 3.5 m).
    q̇: the controller holds η = q̃̇ + Λq̃ near 0 in both runs, so |δq̇| ≤ Λ |δq|.
    Tensions: T^a = A^a⁻¹(u0 − u) amplifies that relative error by cond(A^a) ≤ 1e2 (checked on the
    run): |δT| ≤ 1e2 · 1e-5 |T|max ≈ 1e-3 |T|max. Control: u = u0 − A^a T^a in both runs, A^a's
    entries ≤ the bar length l (lever arms) or 1 (directions): |δu| ≤ 6 l |δT|.
    q̈ = M⁻¹(Σ J_tᵀ T_t + …): 12 tendons of |δT| through directions ≤ 1 over the mass (translations)
    and lever arms ≤ l over the least moment of inertia (rotations).
    Rest lengths: l_r = k l/(k + T): |δl_r| ≤ l_r (|δT|/k + 1e-5). Bar distances move with q: ≤ |δq|
    (observed here: 0.3–0.5 of the tension bounds, 0.08 of q's and q̇'s, 0.01–0.2 of the others).
    """
    state = 40 * 4 * EPS32 / 2
    tol_q = state * np.abs(res.q).max()
    cond = 1e2
    tol_t = cond * state * np.abs(res.tensions).max()
    length = cabin.bar_length
    rot = 12 * length * tol_t / min(cabin.inertia)
    return {
        "q": tol_q,
        "qd": LAMBDA * tol_q,
        "tensions": tol_t,
        "requested_tensions": tol_t,
        "control": 6 * length * tol_t,
        "qdd": np.array([rot] * 3 + [12 * tol_t / cabin.mass] * 3),
        "rest_lengths": np.abs(res.rest_lengths).max() * (tol_t / cabin.stiffness + state),
        "min_bar_distance": tol_q,
    }


def _max_condition(cabin, res, every=50):
    """Largest 1-norm cond(A^a) on every ``every``-th state of a run (MuJoCo C's Jacobian there)."""
    from tensegrity_mj.plants.mujoco_plant import MujocoPlant

    plant, act = MujocoPlant(cabin), np.array(res.active) - 1
    out = 0.0
    for i in range(0, len(res.t), every):
        plant.reset(res.q[i], res.qd[i])
        out = max(out, np.linalg.cond(plant.read().jacobian[:, act], 1))
    return out


@pytest.mark.slow
def test_warp_flight_tracks_the_mujoco_c_flight_within_float32(flights):
    cabins, c, w = flights
    assert (w.backend, w.precision, w.device, c.backend, c.precision) == (
        "mujoco-warp",
        "float32",
        "cpu",
        "mujoco",
        "float64",
    )
    assert w.steps == c.steps == 3 * 1741
    np.testing.assert_array_equal(w.q_g, c.q_g)
    for cabin, a, b in zip(cabins, c.results, w.results, strict=False):
        assert np.array_equal(a.t, b.t) and np.array_equal(a.q_des, b.q_des)
        assert _max_condition(cabin, a) <= 1e2  # the bound _tolerances assumes
        for name, tol in _tolerances(a, cabin).items():
            err = np.abs(getattr(a, name) - getattr(b, name))
            assert np.all(err <= tol), (name, err.max(), tol)
        assert np.all(np.isfinite(b.q)) and b.stop_reason == a.stop_reason


@pytest.mark.slow
def test_warp_flight_reports_the_same_faults(flights):
    """The same faults in the same order; a slack onset may move by a step only where that tendon's
    tension at the two onset rows is within its float32 bound of zero (the runs are not far from the
    threshold there)."""
    cabins, c, w = flights
    for cabin, a, b in zip(cabins, c.results, w.results, strict=False):
        assert [(f.kind, f.detail) for f in a.faults] == [(f.kind, f.detail) for f in b.faults]
        assert sum(f.kind == "slack" for f in a.faults) >= 5
        tol_t = _tolerances(a, cabin)["tensions"]
        for fa, fb in zip(a.faults, b.faults, strict=False):
            if fa.time == fb.time:
                continue
            assert fa.kind == "slack" and abs(fa.time - fb.time) <= a.dt * 1.5, (fa, fb)
            tendon = int(fa.detail.split()[1]) - 1
            rows = [int(round(fa.time / a.dt)), int(round(fb.time / a.dt))]
            near = [
                min(abs(r.tensions[i, tendon]), abs(_requested(r, tendon, i)))
                for r in (a, b)
                for i in rows
            ]
            assert max(near) <= tol_t, (fa, fb, near, tol_t)


def _requested(res, tendon, i):
    act = list(np.array(res.active) - 1)
    return res.requested_tensions[i, act.index(tendon)] if tendon in act else np.inf


@pytest.mark.slow
def test_record_false_keeps_the_last_row_of_the_recorded_run():
    d = Design.paper()
    cabins = [ex.perturbed(d, 0.8), ex.perturbed(d, 1.2)]
    full = run_batch(cabins, d, duration=0.03, backend="mujoco-warp", device="cpu")
    last = run_batch(cabins, d, duration=0.03, backend="mujoco-warp", device="cpu", record=False)
    assert full.steps == last.steps == 2 * 30
    for a, b in zip(full.results, last.results, strict=False):
        for name in ("q", "qd", "qdd", "rest_lengths", "requested_tensions", "control"):
            np.testing.assert_array_equal(getattr(a, name)[-1:], getattr(b, name))


@pytest.mark.slow
def test_the_captured_step_equals_launching_every_kernel():
    """The graph replayed each step (the default) does exactly what launching each kernel from
    Python does."""
    d = Design.paper()
    cabins = [ex.perturbed(d, 0.8), ex.perturbed(d, 1.2)]
    tracker, plant = nominal_tracker(d)
    ctrl = TrackingController(tracker, d.prestress.rest_lengths, np.full(12, d.stiffness))
    base = run_batch(cabins, d, duration=0.03, backend="mujoco-warp", device="cpu")
    track = DesiredTrack(
        base.results[0].t,
        *(np.stack([getattr(r, k) for r in base.results]) for k in ("q_des", "qd_des", "qdd_des")),
        np.arange(len(cabins)),
    )
    domains = [Domain.paper(q, d.base_side) for q in base.q_g]
    runs = [
        wb.WarpCabins(cabins, plant.dt, "cpu").run(
            ctrl, track, domains, bar_diameter=2 * d.bar_radius, t_end=0.03, graph=g
        )
        for g in (True, False)
    ]
    for a, b, c in zip(*runs, base.results, strict=False):
        for name, x in a.arrays().items():
            np.testing.assert_array_equal(x, getattr(b, name), err_msg=name)
            np.testing.assert_array_equal(x, getattr(c, name), err_msg=name)


# ------------------------------------------------------------------------------- bad input
@pytest.mark.slow
def test_backend_errors_are_one_line(monkeypatch):
    d = Design.paper()
    with pytest.raises(
        TensegrityError, match="backend must be one of mujoco, mujoco-warp, got 'jax'"
    ):
        run_batch([d], d, duration=0.01, backend="jax")
    with pytest.raises(TensegrityError, match="paper's controller only"):
        run_batch([d], d, duration=0.01, backend="mujoco-warp", controller=lambda r, s: None)
    with pytest.raises(TensegrityError, match="unknown Warp device 'cuda:99'"):
        run_batch([d], d, duration=0.01, backend="mujoco-warp", device="cuda:99")
    real = wb.importlib.import_module

    def missing(name, *args):
        if name == "mujoco_warp":
            raise ImportError(name)
        return real(name, *args)

    monkeypatch.setattr(wb.importlib, "import_module", missing)
    with pytest.raises(
        TensegrityError,
        match=r"needs the Python package 'mujoco_warp': pip install 'tensegrity-mj\[engines\]'",
    ):
        run_batch([d], d, duration=0.01, backend="mujoco-warp")


@pytest.mark.slow
def test_robustness_cli_on_mujoco_warp(tmp_path, capsys):
    from tensegrity_mj.cli import main

    out = tmp_path / "r"
    assert (
        main(
            [
                "robustness",
                "--samples",
                "2",
                "--duration",
                "0.02",
                "--backend",
                "mujoco-warp",
                "-o",
                str(out),
            ]
        )
        == 0
    )
    s = json.loads((out / "robustness.json").read_text())
    assert (s["backend"], s["precision"]) == ("mujoco-warp", "float32") and len(s["rows"]) == 2
    assert "on mujoco-warp (float32, " in capsys.readouterr().out
    bad = tmp_path / "bad"
    assert main(["robustness", "--samples", "2", "--backend", "cuda", "-o", str(bad)]) == 2
    assert (
        "backend must be one of mujoco, mujoco-warp" in capsys.readouterr().err and not bad.exists()
    )
    assert (
        main(
            ["sweep", "--alpha", "60", "--delta", "60", "--backend", "mujoco-warp", "-o", str(bad)]
        )
        == 2
    )
    assert "needs --closed-loop" in capsys.readouterr().err and not bad.exists()


@pytest.mark.slow
def test_sweep_closed_loop_on_mujoco_warp_agrees_with_mujoco_c():
    """One design point's elevator onset on both backends (a batch of one; the float32 bounds
    above)."""
    from tensegrity_mj.studies import sweep as sw

    c, w = (
        sw.run_points(
            sw.grid_points([60.0], [60.0], closed_loop=True, duration=0.05, backend=b), workers=1
        )[0]
        for b in ("mujoco", "mujoco-warp")
    )
    assert c["max_tracking_error"] == pytest.approx(w["max_tracking_error"], abs=1e-5 * 5.3)
    assert c["min_tension"] == pytest.approx(w["min_tension"], rel=1e-3)
    assert c["slack_events"] == w["slack_events"]
