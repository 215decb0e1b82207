"""A reference dataset for engines outside Python, and the scoring of their trajectories.

:func:`write_reference_data` writes, for one design, ``design.json``, ``model.xml`` (the
generated MJCF), ``README.md`` (coordinates, frames, units, file formats) and one folder per
case with ``initial_state.json``, ``rest_lengths.csv`` and ``reference.csv``: the analytic
solution at DOP853 tolerance 1e-13 with named columns (:data:`COLUMNS`, units in brackets).
:func:`score` measures a trajectory against a case's reference with the metrics and
thresholds of the validation cases (:mod:`.thresholds`, :mod:`.error_model`).
"""

from __future__ import annotations

import csv
import dataclasses
import json
import math
from pathlib import Path

import numpy as np

from analytic.dynamics import AnalyticModel
from tensegrity_mj.errors import TensegrityError, about

from . import thresholds as th
from .cases import MODE_AMPLITUDE, PERTURBATION, PERTURBATION_RATE, SLACK_KICK
from .error_model import (
    Linearisation,
    estimator_bias,
    frequency_error,
    predict_free_response,
    spectral_peak,
)
from .harness import Response, errors, reference

COORDS = ("psi", "phi", "theta", "X", "Y", "Z")
_UNITS = ("rad", "rad", "rad", "m", "m", "m")
#: reference.csv columns: time, q, q̇, the 12 tensions (paper numbering), units in brackets
COLUMNS = (
    ("t [s]",)
    + tuple(f"{c} [{u}]" for c, u in zip(COORDS, _UNITS, strict=False))
    + tuple(f"{c}_dot [{u}/s]" for c, u in zip(COORDS, _UNITS, strict=False))
    + tuple(f"T{n} [N]" for n in range(1, 13))
)
REST_COLUMNS = (
    ("t [s]",)
    + tuple(f"rest_length{n} [m]" for n in range(1, 13))
    + tuple(f"spring_rate{n} [N/m]" for n in range(1, 13))
)


@dataclasses.dataclass(frozen=True)
class DataCase:
    name: str
    duration: float  #: s
    sample: float  #: s between reference rows
    what: str  #: one line for the README
    scored: str  #: what ``score`` measures


DATA_CASES = {
    c.name: c
    for c in (
        DataCase(
            "equilibrium",
            0.0,
            1.0,
            "at rest in the equilibrium under gravity (one row)",
            "max |q − q_g| over the rows (an engine at rest in its own equilibrium)",
        ),
        DataCase(
            "free_response",
            2.0,
            0.02,
            "free response from q_g + (0.03, 0.02, −0.025 rad, 0.03, −0.02, 0.04 m) with rates "
            "(0.05, −0.04, 0.03 rad/s, −0.05, 0.04, 0.06 m/s), prestress rest lengths held",
            "max position and angle error; relative drift of "
            "the energy (analytic formula on the trajectory)",
        ),
        DataCase(
            "modes",
            30.0,
            0.01,
            "small oscillations: 1e-4 along each analytic mode shape, from rest",
            "the six eigenfrequencies from the trajectory's modal coordinates (spectral peaks)",
        ),
        DataCase(
            "slack",
            1.0,
            0.001,
            "a 2 m/s kick along e1 from q_g at rest: tendons slacken",
            "time and tendon of the first slack (length at or below rest length); max errors",
        ),
        DataCase(
            "elevator",
            1.5,
            0.001,
            "the elevator onset of the paper's controller on the analytic plant; rest_lengths.csv "
            "is its rest-length and spring-rate schedule (zero-order hold, 1 ms) to replay open "
            "loop",
            "max position and angle error of the replay (no derived "
            "threshold: open-loop replay has no error model here)",
        ),
    )
}


# ---------------------------------------------------------------------------------- reference
def initial_state(design, case: str) -> tuple[np.ndarray, np.ndarray]:
    """(q0, q̇0) of a case, paper coordinates."""
    lin = Linearisation.of(design)
    if case == "free_response":
        return lin.q_g + PERTURBATION, PERTURBATION_RATE.copy()
    if case == "modes":
        return lin.q_g + MODE_AMPLITUDE * (lin.shapes / np.abs(lin.shapes).max(axis=0)).sum(
            axis=1
        ), np.zeros(6)
    if case == "slack":
        return lin.q_g.copy(), SLACK_KICK.copy()
    return lin.q_g.copy(), np.zeros(6)


def compute_case(design, case: str) -> dict:
    """The reference of ``case`` in memory: {'t', 'q', 'qd', 'tensions', 'rest' (rows of
    REST_COLUMNS), 'q0', 'qd0'}."""
    spec = _spec(case)
    q0, qd0 = initial_state(design, case)
    rest = design.prestress.rest_lengths
    schedule = np.concatenate([[0.0], rest, design.stiffness / rest])[None]
    if case == "elevator":
        return _elevator(design, spec, q0)
    if case == "equilibrium":
        t, q, qd = np.zeros(1), q0[None], qd0[None]
    else:
        t_eval = np.arange(int(round(spec.duration / spec.sample)) + 1) * spec.sample
        ref = reference(design, q0, qd0, t_eval, stop_on_slack=False)
        t, q, qd = ref.t, ref.q, ref.qd
    tensions = AnalyticModel(design, "rigid").tensions(q)
    return {"t": t, "q": q, "qd": qd, "tensions": tensions, "rest": schedule, "q0": q0, "qd0": qd0}


def _elevator(design, spec, q0) -> dict:
    """The onset flown on the analytic plant at the reference tolerance; its schedule replays it."""
    from tensegrity_mj.plants.analytic_plant import AnalyticPlant

    from .cases import CONTROL_DT, fly_elevator

    plant = AnalyticPlant(
        design, dt=CONTROL_DT, integrator="dop853", rtol=th.REF_TOL, atol=th.REF_TOL
    )
    run, _ = fly_elevator(plant, design, spec.duration)
    model = AnalyticModel(design, "rigid")
    rest, rates = run.rest_lengths, design.stiffness / run.rest_lengths
    schedule = np.column_stack([run.t, rest, rates])
    return {
        "t": run.t,
        "q": run.q,
        "qd": run.qd,
        "tensions": model.tensions(run.q, rest_lengths=rest),
        "rest": schedule,
        "q0": run.q[0],
        "qd0": run.qd[0],
    }


def _spec(case: str) -> DataCase:
    try:
        return DATA_CASES[case]
    except KeyError:
        raise TensegrityError(
            f"unknown case {case!r}: choose one of {', '.join(DATA_CASES)}"
        ) from None


# ---------------------------------------------------------------------------------- files
def _csv_text(header, rows) -> str:
    lines = [",".join(header)]
    lines += [",".join(repr(float(x)) for x in row) for row in rows]
    return "\n".join(lines) + "\n"


def write_reference_data(out_dir, design, command: str | None = None) -> list[Path]:
    """Write the dataset for ``design`` into ``out_dir``; returns the files written."""
    from tensegrity_mj.io import check_writable, write_text_atomic
    from tensegrity_mj.model.mjcf import generate
    from tensegrity_mj.provenance import provenance

    out = Path(out_dir)
    check_writable(out / "design.json")
    # everything is computed before the first file is written: a design that fails leaves no files
    exact = {
        "alpha_rad": design.alpha,
        "delta_rad": design.delta,
    }  # the degrees above, without their rounding
    files = {
        "design.json": json.dumps(
            dict(
                design.as_dict(),
                **exact,
                design_hash=design.digest(),
                provenance=provenance(design),
            ),
            indent=2,
        )
        + "\n",
        "model.xml": generate(design).xml,
    }
    for name in DATA_CASES:
        data = compute_case(design, name)
        rows = np.column_stack([data["t"], data["q"], data["qd"], data["tensions"]])
        files[f"{name}/reference.csv"] = _csv_text(COLUMNS, rows)
        files[f"{name}/rest_lengths.csv"] = _csv_text(REST_COLUMNS, data["rest"])
        files[f"{name}/initial_state.json"] = json.dumps(_initial_json(data), indent=2) + "\n"
    files["cases.json"] = (
        json.dumps({n: dataclasses.asdict(s) for n, s in DATA_CASES.items()}, indent=2) + "\n"
    )
    files["README.md"] = readme(design)
    return [write_text_atomic(out / name, text) for name, text in files.items()]


def _initial_json(data) -> dict:
    """The initial state in the paper's coordinates and in MuJoCo's, Drake's and Bullet's
    conventions."""
    from tensegrity_mj.model.rotations import euler312_to_matrix, euler312_to_quat, omega_matrix

    q, qd = np.asarray(data["q0"], float), np.asarray(data["qd0"], float)
    rot = euler312_to_matrix(*q[:3])
    w_body = omega_matrix(q[1], q[2]) @ qd[:3]
    quat = euler312_to_quat(*q[:3])
    return {
        "q": dict(zip(COORDS, q.tolist(), strict=False)),
        "q_dot": dict(zip(COORDS, qd.tolist(), strict=False)),
        "units": "rad, m, rad/s, m/s",
        "cabin_position_e_m": q[3:].tolist(),
        "quaternion_wxyz": quat.tolist(),
        "rotation_matrix_s_to_e": rot.tolist(),
        "velocity_e_m_s": qd[3:].tolist(),
        "angular_velocity_body_rad_s": w_body.tolist(),
        "angular_velocity_e_rad_s": (rot @ w_body).tolist(),
        "mujoco_qpos": [*q[3:].tolist(), *quat.tolist()],
        "mujoco_qvel": [*qd[3:].tolist(), *w_body.tolist()],
    }


def read_csv(path, required=COLUMNS[:7]) -> dict[str, np.ndarray]:
    """Columns of a CSV by name (units in brackets optional: 'psi' matches 'psi [rad]'); one-line
    errors."""
    try:
        with open(path, newline="") as fh:
            rows = list(csv.reader(fh))
    except OSError as exc:
        raise TensegrityError(f"cannot read {str(path)!r}: {exc.strerror}") from None
    except (UnicodeDecodeError, csv.Error):  # binary bytes, a NUL: an npz or another program's file
        raise TensegrityError(
            f"{str(path)!r} is not a CSV text file (a header line, then one row of numbers per "
            "sample; simulate -o run.csv writes a run as one)"
        ) from None
    if len(rows) < 2:
        raise TensegrityError(
            f"{str(path)!r} has no data rows (a header line, then one row per sample)"
        )
    names = [h.split("[")[0].strip() for h in rows[0]]
    try:
        values = np.array([[float(x) for x in r] for r in rows[1:] if r], dtype=float)
    except ValueError:
        raise TensegrityError(
            f"{str(path)!r}: every value after the header must be a number"
        ) from None
    if values.ndim != 2 or values.shape[1] != len(names):
        raise TensegrityError(
            f"{str(path)!r}: every row must have {len(names)} values like the header"
        )
    if not np.all(np.isfinite(values)):
        raise TensegrityError(f"{str(path)!r} holds non-finite values (the run diverged?)")
    cols = dict(zip(names, values.T, strict=False))
    missing = [c.split("[")[0].strip() for c in required if c.split("[")[0].strip() not in cols]
    if missing:
        raise TensegrityError(
            f"{str(path)!r} lacks the column(s) {', '.join(missing)} "
            "(header names: t, psi, phi, theta, X, Y, Z, ...)"
        )
    return cols


def design_from_json(d: dict):
    """The Design of a dataset's ``design.json`` (radians when given, else the degrees)."""
    from tensegrity_mj.model.design import Design

    try:
        alpha = d["alpha_rad"] if "alpha_rad" in d else math.radians(d["alpha_deg"])
        delta = d["delta_rad"] if "delta_rad" in d else math.radians(d["delta_deg"])
        return Design(
            alpha=alpha,
            delta=delta,
            bar_length=d["bar_length"],
            base_side=d["base_side"],
            stiffness=d["stiffness"],
            pretension=d["pretension"],
            mass=d["mass"],
            inertia=tuple(d["inertia"]),
            gravity=d["gravity"],
            bar_radius=d["bar_radius"],
        )
    except (KeyError, TypeError) as exc:
        raise TensegrityError(f"design.json lacks or mistypes a design field ({exc})") from None


def load_case(data_dir, case: str) -> dict:
    """A case's reference from a dataset folder written by :func:`write_reference_data`."""
    _spec(case)
    folder = Path(data_dir)
    try:
        design_dict = json.loads((folder / "design.json").read_text())
    except (OSError, ValueError) as exc:
        raise TensegrityError(
            f"{str(folder)!r} is not a reference dataset (design.json: {exc})"
        ) from None
    design = design_from_json(design_dict)
    cols = read_csv(folder / case / "reference.csv", COLUMNS)
    rest = read_csv(folder / case / "rest_lengths.csv", REST_COLUMNS[:1])
    return {
        "design": design,
        "t": cols["t"],
        "q": np.column_stack([cols[c] for c in COORDS]),
        "qd": np.column_stack([cols[f"{c}_dot"] for c in COORDS]),
        "rest": np.column_stack(list(rest.values())),
    }


# ---------------------------------------------------------------------------------- scoring
def trajectory_from_csv(path) -> Response:
    cols = read_csv(path)
    qd = (
        np.column_stack([cols[f"{c}_dot"] for c in COORDS])
        if all(f"{c}_dot" in cols for c in COORDS)
        else None
    )
    q = np.column_stack([cols[c] for c in COORDS])
    return Response(cols["t"], q, qd if qd is not None else np.full_like(q, np.nan))


def _align(traj: Response, ref: dict) -> Response:
    """The trajectory's rows at the reference's sample times (each must be there within 1e-9 s), as
    far as the trajectory goes (:func:`score` fails one that stops before the reference's end)."""
    idx = []
    for t in ref["t"]:
        hits = np.nonzero(np.abs(traj.t - t) <= 1e-9 * max(1.0, abs(t)))[0]
        if not hits.size:
            if t > traj.t[-1] + 1e-9:
                break
            raise TensegrityError(
                f"the trajectory has no row at t = {t:.6g} s: sample it at the reference's times "
                f"(every {ref['t'][1] - ref['t'][0] if len(ref['t']) > 1 else 0:g} s)"
            )
        idx.append(int(hits[0]))
    if not idx:
        raise TensegrityError("the trajectory does not start at t = 0 like the reference")
    return Response(traj.t[idx], traj.q[idx], traj.qd[idx])


def score(
    traj: Response,
    case: str,
    ref: dict,
    design,
    *,
    kind: str | None = None,
    dt: float | None = None,
    tolerance: float | None = None,
    precision: str = "float64",
) -> dict:
    """Metrics, thresholds and verdicts of a trajectory for ``case`` (see :data:`DATA_CASES`).

    ``kind`` (rk4, rk2, rk5, symplectic_euler) and ``dt``, or ``tolerance`` for an
    error-controlled integrator, say what produced the trajectory; the thresholds follow from
    them as in the validation cases. Without them, the metrics come with no verdict.
    """
    _spec(case)
    if kind is not None and kind not in ("rk4", "rk2", "rk5", "symplectic_euler"):
        raise about(
            TensegrityError(f"kind must be rk4, rk2, rk5 or symplectic_euler, got {kind!r}"), "kind"
        )
    if dt is not None and not (dt > 0 and math.isfinite(dt)):
        raise about(TensegrityError(f"dt must be positive and finite (s), got {dt!r}"), "dt")
    th.unit_roundoff(precision)
    aligned = _align(traj, ref)
    scorer = {
        "equilibrium": _score_equilibrium,
        "free_response": _score_free,
        "modes": _score_modes,
        "slack": _score_slack,
        "elevator": _score_replay,
    }[case]
    out = scorer(aligned, ref, design, kind, dt, tolerance, precision)
    out.update(
        case=case,
        rows_scored=len(aligned.t),
        rows_expected=len(ref["t"]),
        kind=kind,
        dt=dt,
        tolerance=tolerance,
        precision=precision,
    )
    # a trajectory that stops early is not scored on the rest of the case: it fails, whatever its
    # part scored
    out["covers_case_pass"] = len(aligned.t) == len(ref["t"])
    verdicts = [v for k, v in out.items() if k.endswith("pass") and v is not None]
    out["pass"] = all(verdicts) if verdicts else None
    return out


def _reference_response(ref) -> Response:
    return Response(ref["t"], ref["q"], ref["qd"])


def _score_equilibrium(traj, ref, design, kind, dt, tol, precision) -> dict:
    lin = Linearisation.of(design)
    k_eig = np.linalg.eigvalsh(lin.stiffness)
    model = AnalyticModel(design, "rigid")
    force = float(model.tensions(lin.q_g).sum() + design.mass * design.gravity)
    floor = th.equilibrium_residual(
        precision, force, float(k_eig[-1]), float(np.abs(lin.q_g).max())
    ) / (2 * th.MARGIN * 10)
    res_ref = float(np.linalg.norm(model.generalized_tendon_force(lin.q_g) + model.gravity_force()))
    err = float(np.abs(traj.q - ref["q"][0]).max())
    thr = th.equilibrium(floor, res_ref, float(k_eig[0]))
    return {"max_err": err, "threshold": thr, "error_pass": err <= thr}


def _free_thresholds(design, kind, dt, tol, precision, duration, sample, scale):
    """(predicted error, error threshold, energy threshold) for a free response, as in the cases."""
    steps = int(round(duration / dt)) if dt else 1
    if kind is not None and dt is not None:
        lin = Linearisation.of(design)
        pred = predict_free_response(
            lin, kind, dt, PERTURBATION, PERTURBATION_RATE, duration, sample
        )
        e0 = abs(AnalyticModel(design, "rigid").energy(lin.q_g + PERTURBATION, PERTURBATION_RATE))
        return (
            pred.max_err,
            th.free_response(pred.max_err, precision, scale, steps),
            th.energy(pred.energy_abs / e0, precision, steps),
        )
    if tol is not None:
        return (
            None,
            th.adaptive(tol, precision, scale, steps),
            th.energy_adaptive(tol, precision, steps),
        )
    return None, None, None


def _score_free(traj, ref, design, kind, dt, tol, precision) -> dict:
    p, a = errors(traj, _reference_response(ref))
    scale = float(np.abs(Linearisation.of(design).q_g).max())
    duration = float(traj.t[-1])
    pred, thr, e_thr = _free_thresholds(
        design, kind, dt, tol, precision, duration, float(ref["t"][1]), scale
    )
    out = {
        "max_pos_err_m": p,
        "max_ang_err_rad": a,
        "max_err": max(p, a),
        "predicted": pred,
        "threshold": thr,
        "error_pass": None if thr is None else max(p, a) <= thr,
    }
    if np.all(np.isfinite(traj.qd)):
        e = AnalyticModel(design, "rigid").energy(traj.q, traj.qd)
        drift = float(np.abs(e - e[0]).max() / abs(e[0]))
        out.update(
            energy_rel_drift=drift,
            energy_threshold=e_thr,
            energy_pass=None if e_thr is None else drift <= e_thr,
        )
    return out


def _score_modes(traj, ref, design, kind, dt, tol, precision) -> dict:
    lin = Linearisation.of(design)
    sample = float(ref["t"][1] - ref["t"][0])
    record = float(traj.t[-1])
    eta = (traj.q - traj.q.mean(axis=0)) @ (lin.mass @ lin.shapes)
    f_plant = np.array([spectral_peak(eta[:, j], sample) for j in range(6)])
    f_analytic = lin.omega / (2 * math.pi)
    bins = estimator_bias(record, sample, 0.8 * f_analytic[0], 1.2 * f_analytic[-1])
    method = [frequency_error(kind, dt, w) if kind and dt else (tol or 0.0) for w in lin.omega]
    thr = [th.mode_frequency(bins, record, f, e) for f, e in zip(f_analytic, method, strict=False)]
    rel = np.abs(f_plant - f_analytic) / f_analytic
    return {
        "analytic_hz": f_analytic.tolist(),
        "plant_hz": f_plant.tolist(),
        "rel_err": rel.tolist(),
        "threshold_rel": thr,
        "modes_pass": bool(np.all(rel <= np.array(thr))),
    }


def _score_slack(traj, ref, design, kind, dt, tol, precision) -> dict:
    model = AnalyticModel(design, "rigid")
    rest = design.prestress.rest_lengths
    first = reference(design, ref["q"][0], ref["qd"][0], ref["t"], stop_on_slack=True)
    low = model.tendon_lengths(traj.q) <= rest
    hit = np.nonzero(low.any(axis=1))[0]
    t_slack = float(traj.t[hit[0]]) if hit.size else None
    tendon = int(np.nonzero(low[hit[0]])[0][0]) + 1 if hit.size else None
    p, a = errors(traj, _reference_response(ref))
    n = first.slack_tendon - 1
    rate = float(model.jacobian(first.q[-1])[:, n] @ first.qd[-1])
    step = dt or float(ref["t"][1] - ref["t"][0])
    thr = th.slack_time(step, max(p, a), rate)
    late = None if t_slack is None else abs(t_slack - first.event_time)
    return {
        "analytic_first_slack_time": first.event_time,
        "analytic_first_slack_tendon": first.slack_tendon,
        "first_slack_time": t_slack,
        "first_slack_tendon": tendon,
        "time_err_s": late,
        "time_threshold_s": thr,
        "max_pos_err_m": p,
        "max_ang_err_rad": a,
        "slack_pass": late is not None and late <= thr and tendon == first.slack_tendon,
    }


def _score_replay(traj, ref, design, kind, dt, tol, precision) -> dict:
    p, a = errors(traj, _reference_response(ref))
    return {"max_pos_err_m": p, "max_ang_err_rad": a, "threshold": None}


def readme(design) -> str:
    """The dataset's README: coordinates, frames, conventions, files, how to score."""
    from tensegrity_mj.model import geometry

    lines = [
        "# Reference dataset: the tensegrity flight simulator",
        "",
        f"Design {design.digest()} (`design.json`; SI units, angles in radians). Generated by "
        "`tensegrity-mj reference-data`; score a trajectory with `tensegrity-mj score TRAJ.csv "
        "--case NAME --data DIR`.",
        "",
        "## Frames and coordinates",
        "",
        "* Inertial frame e: origin at the centre of the base triangle "
        "A11 A21 A31, e3 up (gravity −g e3), e1 parallel to A11→A31.",
        "* Cabin frame s: origin at the centre of B12 B22 B32 (the cabin's mass centre), s3 up, "
        "s1 ∥ B12→B32; the cabin's principal inertia J = diag(J1, J2, J3) is about these axes.",
        "* q = [psi, phi, theta, X, Y, Z]: 3-1-2 Euler angles of s relative to e, R = R3(psi) "
        "R1(phi) R2(theta) (x_e = p + R x_s), and p = (X, Y, Z), the cabin mass centre in e. psi "
        "sits near 300°.",
        "* Rates: q_dot = dq/dt. The body angular velocity is ω_s = Ω q̇_rot with Ω = [[−cos "
        "φ sin θ, cos θ, 0], [sin φ, 0, 1], [cos φ cos θ, sin θ, 0]]; in e, ω_e = R ω_s.",
        "* `initial_state.json` gives the initial state in these coordinates and as a quaternion "
        "[w x y z], a rotation matrix, ω in s and in e, and MuJoCo's qpos/qvel ([x y z qw qx qy "
        "qz], [v_e, ω_s]).",
        "",
        "## Structure",
        "",
        "Base nodes (fixed in e) and cabin nodes (fixed in s), m:",
        "",
    ]
    for name, p in {**geometry.base_nodes(design)}.items():
        lines.append(f"* {name} (e): {', '.join(f'{x:.12g}' for x in p)}")
    for name, p in geometry.cabin_nodes(design).items():
        lines.append(f"* {name} (s): {', '.join(f'{x:.12g}' for x in p)}")
    lines += [
        "",
        "Tendons (paper numbering; each pulls only: T = (k/l_r)(l − l_r) for l > l_r, else 0; "
        f"k = {design.stiffness:g} N, so the spring rate is k/l_r):",
        "",
    ]
    lines += [f"* {t.number}: {t.nodes[0]}–{t.nodes[1]} ({t.kind})" for t in geometry.TENDONS]
    lines += [
        "",
        f"Cabin mass M_t = {design.mass:g} kg, J = {', '.join(f'{j:g}' for j in design.inertia)} "
        f"kg m², g = {design.gravity:g} m/s². No contacts; bars are lines. `model.xml` is the "
        "same structure as MJCF.",
        "",
        "## Files per case",
        "",
        "* `reference.csv`: the analytic solution (DOP853, rtol = atol = 1e-13), columns "
        + ", ".join(f"`{c}`" for c in COLUMNS)
        + ".",
        "* `rest_lengths.csv`: rest lengths (m) and spring rates k/l_r (N/m) of the 12 tendons "
        "from time t on (one row: held for the whole case; `elevator`: one row per 1 ms period, "
        "zero-order hold).",
        "* `initial_state.json`: the state at t = 0.",
        "",
        "## Cases",
        "",
    ]
    lines += [
        f"* `{c.name}` ({c.duration:g} s, a row every "
        f"{c.sample:g} s): {c.what}. Scored: {c.scored}."
        for c in DATA_CASES.values()
    ]
    lines += [
        "",
        "## Scoring",
        "",
        "Write your run as CSV with a header row naming at least `t, psi, phi, theta, X, Y, Z` "
        "(units in brackets allowed; the rates are needed for the energy), sampled at the "
        "reference's times, then `tensegrity-mj score run.csv --case free_response --data DIR "
        "--kind rk4 --dt 0.001` (`--kind` rk4, rk2, rk5 or symplectic_euler, or `--tolerance TOL` "
        "for an error-controlled integrator; `--precision float32` for a single-precision "
        "engine). The thresholds are those of `tensegrity-mj validate`: the linearised structure "
        "integrated by your method at your step, times 2, plus rounding. Add `--json` for "
        "machines.",
        "",
    ]
    return "\n".join(lines)
