"""Equilibria and small-oscillation frequencies of a compiled MuJoCo model, found with MuJoCo
itself.

The generator uses this to write the ``equilibrium`` keyframe and to choose the timestep;
the analytic model finds its equilibria with its own code, so the two can be compared.
Poses are perturbed in MuJoCo's velocity space (``mj_integratePos``), so the quaternion
never leaves the unit sphere and no Euler-angle singularity is involved.
"""

from __future__ import annotations

import mujoco
import numpy as np
import scipy.optimize

from ..errors import InfeasibleError

_FD_STEP = (
    1e-6  # central differences: truncation h²·f''' ≪ rounding ε·|f|/h ≈ 1e-10·|f| at h = 1e-6 m/rad
)


def generalized_force(model: mujoco.MjModel, data: mujoco.MjData, qpos: np.ndarray) -> np.ndarray:
    """Net generalized force (tendons + gravity) at rest at ``qpos``: qfrc_passive − qfrc_bias (N, N
    m)."""
    data.qpos[:] = qpos
    data.qvel[:] = 0.0
    mujoco.mj_forward(model, data)
    return data.qfrc_passive - data.qfrc_bias


def _displaced(model, qpos, dv):
    out = qpos.copy()
    mujoco.mj_integratePos(model, out, dv, 1.0)
    return out


def _central_jacobian(f, x: np.ndarray) -> np.ndarray:
    """∂f/∂x by central differences with step _FD_STEP."""
    jac = np.empty((x.size, x.size))
    for j in range(x.size):
        dx = np.zeros(x.size)
        dx[j] = _FD_STEP
        jac[:, j] = (f(x + dx) - f(x - dx)) / (2 * _FD_STEP)
    return jac


def force_jacobian(model: mujoco.MjModel, data: mujoco.MjData, qpos: np.ndarray) -> np.ndarray:
    """∂(generalized force)/∂(velocity-space displacement) by central differences (6×6)."""

    def force(dv):
        return generalized_force(model, data, _displaced(model, qpos, dv))

    return _central_jacobian(force, np.zeros(model.nv))


def _solve_at_rest(
    model, data, qpos_start, tol_force: float, max_evaluations: int
) -> np.ndarray | None:
    """The pose near ``qpos_start`` where the generalized force at rest vanishes, or None.

    ``scipy.optimize.root`` (MINPACK's hybrj: Powell's hybrid method, Newton steps in a trust
    region) in the velocity-space displacement x from ``qpos_start``, with a central-difference
    Jacobian ∂force/∂x; its step tolerance is ε (relative), so
    it iterates to MuJoCo's rounding floor. None when the force there still exceeds ``tol_force``;
    ``data`` is left at the returned pose.
    """

    def force(x):
        return generalized_force(model, data, _displaced(model, qpos_start, x))

    sol = scipy.optimize.root(
        force,
        np.zeros(model.nv),
        jac=lambda x: _central_jacobian(force, x),
        method="hybr",
        options={"xtol": np.finfo(float).eps, "maxfev": max_evaluations},
    )
    qpos = _displaced(model, qpos_start, np.asarray(sol.x, dtype=float))
    return qpos if np.max(np.abs(generalized_force(model, data, qpos))) <= tol_force else None


def find_equilibrium(
    model: mujoco.MjModel,
    qpos_start: np.ndarray,
    *,
    gravity_steps: int = 16,
    tol: float = 1e-9,
    max_evaluations: int = 100,
    check=None,
) -> np.ndarray:
    """Feasible equilibrium under the model's gravity, by continuation in gravity.

    Starts at ``qpos_start`` (an equilibrium without gravity, e.g. the prestress pose) and
    raises gravity in ``gravity_steps`` equal increments, each solved (:func:`_solve_at_rest`)
    to ‖force‖ ≤ tol·(weight + prestress scale). Raises :class:`InfeasibleError` when a tendon
    goes slack on the way (the structure cannot carry the load) or the solver fails.
    ``check(qpos, fraction)``, if given, is called at each converged step and may raise
    (the generator uses it to refuse equilibria where bars touch).
    The model's gravity is restored on return.
    """
    data = mujoco.MjData(model)
    g_full = model.opt.gravity.copy()
    total_mass = float(model.body_subtreemass[0])
    qpos = np.array(qpos_start, dtype=float)
    try:
        for step in range(1, gravity_steps + 1):
            model.opt.gravity[:] = g_full * step / gravity_steps
            weight = total_mass * float(np.linalg.norm(g_full))
            scale = weight + float(np.max(np.abs(generalized_force(model, data, qpos)))) + 1.0
            solved = _solve_at_rest(model, data, qpos, tol * scale, max_evaluations)
            if solved is None:
                raise InfeasibleError(
                    f"no equilibrium found at {100 * step / gravity_steps:.0f}% "
                    "of gravity (the solver did not converge)"
                )
            qpos = solved
            slack = np.nonzero(data.ten_length <= model.tendon_lengthspring[:, 1])[0]
            if slack.size:
                names = ", ".join(model.tendon(int(i)).name for i in slack)
                raise InfeasibleError(
                    f"the structure cannot carry its mass: tendon(s) {names} go slack at "
                    f"{100 * step / gravity_steps:.0f}% of gravity"
                )
            if check is not None:
                check(qpos, step / gravity_steps)
    finally:
        model.opt.gravity[:] = g_full
    return qpos


def oscillation_frequencies(model: mujoco.MjModel, qpos: np.ndarray) -> np.ndarray:
    """Natural angular frequencies ω (rad/s) of the linearization at an equilibrium ``qpos``.

    ω² are the eigenvalues of −M⁻¹ ∂f/∂x (f the generalized force, x velocity-space
    displacement); returned sorted ascending.
    """
    data = mujoco.MjData(model)
    stiffness = -force_jacobian(model, data, qpos)
    generalized_force(model, data, qpos)
    mass = np.zeros((model.nv, model.nv))
    mujoco.mj_fullM(model, data, mass)
    eig = np.linalg.eigvals(np.linalg.solve(mass, stiffness))
    return np.sqrt(np.sort(np.abs(eig.real)))
