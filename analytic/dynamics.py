"""Lagrangian dynamics of the two-stage simulator in paper coordinates (eqs 2–6).

    M(q) q̈ + C(q, q̇) q̇ + A(q) T(q) + Ĝ = Q_extra                          (eq 2)

* ``M(q) = blockdiag(Ωᵀ J Ω, M_t I₃)`` (eq 3), ``J = diag(J1, J2, J3)`` in the cabin frame s and
  ``Ω = [[-cosφ sinθ, cosθ, 0], [sinφ, 0, 1], [cosφ cosθ, sinθ, 0]]`` so that the body angular
  velocity is ``ω = Ω [ψ̇, φ̇, θ̇]`` (3-1-2 Euler angles; derived, not assumed: ω_s =
  R2(θ)ᵀR1(φ)ᵀ ψ̇ e3 + R2(θ)ᵀ φ̇ e1 + θ̇ e2).
* ``C`` from the Christoffel symbols, ``C_ij = ½ Σ_m (∂M_ij/∂q_m + ∂M_im/∂q_j − ∂M_jm/∂q_i) q̇_m``.
  The transcribed eq 6 prints ``+ ∂M_jm/∂q_i``; with that sign neither ``Ṁ − 2C`` is skew nor
  ``C q̇`` equal to eq 4 (see docs/errata.md); the minus sign restores both.
* ``A_mn = ∂l_n/∂q_m`` (closed form, :mod:`analytic.kinematics`), ``T_n = (k_n/l_rn)(l_n − l_rn)``
  when ``l_n > l_rn`` and 0 otherwise (pull-only), ``Ĝ = [0, 0, 0, 0, 0, M_t g]``.
* Energy ``E = ½ q̇ᵀ M q̇ + ½ Σ_taut (k_n/l_rn)(l_n − l_rn)² + M_t g Z`` (eq 26 lacks the ½ that
  makes ``T_n = ∂V/∂l_n``).
"""

from __future__ import annotations

import numpy as np

from .errors import AnalyticError
from .kinematics import Kinematics, check_q, check_variant


def omega_matrix(q) -> np.ndarray:
    """Ω(q) (..., 3, 3) of the paper (eq 3), ω_body = Ω [ψ̇, φ̇, θ̇]."""
    q = np.asarray(q)
    cp, sp, ct, st = np.cos(q[..., 1]), np.sin(q[..., 1]), np.cos(q[..., 2]), np.sin(q[..., 2])
    z, o = np.zeros_like(cp), np.ones_like(cp)
    return np.stack(
        [np.stack([-cp * st, ct, z], -1), np.stack([sp, z, o], -1), np.stack([cp * ct, st, z], -1)],
        -2,
    )


def _omega_derivatives(q):
    """∂Ω/∂q_k for k = ψ, φ, θ: (..., 3, 3, 3); ∂Ω/∂ψ = 0."""
    cp, sp, ct, st = np.cos(q[..., 1]), np.sin(q[..., 1]), np.cos(q[..., 2]), np.sin(q[..., 2])
    z = np.zeros_like(cp)
    d_phi = np.stack(
        [np.stack([sp * st, z, z], -1), np.stack([cp, z, z], -1), np.stack([-sp * ct, z, z], -1)],
        -2,
    )
    d_th = np.stack(
        [
            np.stack([-cp * ct, -st, z], -1),
            np.stack([z, z, z], -1),
            np.stack([-cp * st, ct, z], -1),
        ],
        -2,
    )
    return np.stack([np.zeros_like(d_phi), d_phi, d_th], -3)


class AnalyticModel:
    """Independent analytic model of the simulator (paper coordinates, SI units, radians).

    Parameters
    ----------
    design : tensegrity_mj.model.design.Design
    variant : {'rigid', 'paper'}
        ``'rigid'``: the cabin bars are rigidly attached to the cabin (what MuJoCo simulates).
        ``'paper'``: Appendix A exactly (cabin-bar offsets fixed in the inertial frame).
    rest_lengths : array (12,), optional
        Default rest lengths; ``design.prestress.rest_lengths`` (eq 25) if omitted. Every
        method that uses rest lengths accepts a per-call override.
    """

    def __init__(self, design, variant: str = "rigid", rest_lengths=None):
        self.design = design
        self.variant = check_variant(variant)
        self.kin = Kinematics(design, variant)
        self.rest_lengths = self._check_rest(
            rest_lengths if rest_lengths is not None else design.prestress.rest_lengths
        )
        self.stiffness = np.full(12, float(design.stiffness))
        self.J = np.diag(np.asarray(design.inertia, dtype=float))
        self.mass = float(design.mass)
        self.g = float(design.gravity)

    # -------------------------------------------------------------------- input checks
    @staticmethod
    def _check_rest(rest_lengths) -> np.ndarray:
        lr = np.asarray(rest_lengths, dtype=float)
        if lr.shape[-1:] != (12,):
            raise AnalyticError(f"rest_lengths must have shape (..., 12), got {lr.shape}")
        if not np.all(np.isfinite(lr)) or np.any(lr <= 0):
            raise AnalyticError("rest_lengths must be finite and positive (m)")
        return lr

    def _rest(self, rest_lengths):
        return self.rest_lengths if rest_lengths is None else self._check_rest(rest_lengths)

    def _k(self, stiffness):
        if stiffness is None:
            return self.stiffness
        k = np.asarray(stiffness, dtype=float)
        if k.shape not in ((), (12,)) or not np.all(np.isfinite(k)) or np.any(k < 0):
            raise AnalyticError(
                f"stiffness must be a non-negative scalar or shape (12,), got shape {k.shape}"
            )
        return np.broadcast_to(k, (12,))

    # -------------------------------------------------------------------- kinematics
    def node_positions(self, q):
        return self.kin.node_positions(q)

    def tendon_lengths(self, q):
        """l(q) (..., 12), m."""
        return self.kin.tendon_lengths(q)

    def jacobian(self, q):
        """A(q) (..., 6, 12), A_mn = ∂l_n/∂q_m."""
        return self.kin.jacobian(q)

    def tensions(self, q, rest_lengths=None, stiffness=None, signed: bool = False):
        """T_n = (k_n/l_rn)(l_n − l_rn), clipped at 0 (pull-only) unless ``signed``. (...,
        12), N."""
        lr, k = self._rest(rest_lengths), self._k(stiffness)
        t = k / lr * (self.tendon_lengths(q) - lr)
        return t if signed else np.maximum(t, 0.0)

    def generalized_tendon_force(self, q, rest_lengths=None, stiffness=None, signed: bool = False):
        """A(q) T(q) (..., 6)."""
        lr, k = self._rest(rest_lengths), self._k(stiffness)
        ln, A = self.kin.lengths_and_jacobian(q)
        t = k / lr * (ln - lr)
        if not signed:
            t = np.maximum(t, 0.0)
        return np.einsum("...mn,...n->...m", A, t)

    def gravity_force(self, mass=None):
        """Ĝ = [0, 0, 0, 0, 0, M_t g]."""
        m = self.mass if mass is None else float(mass)
        return np.array([0.0, 0.0, 0.0, 0.0, 0.0, m * self.g])

    # -------------------------------------------------------------------- inertia
    def mass_matrix(self, q, mass=None):
        """M(q) (..., 6, 6) = blockdiag(Ωᵀ J Ω, M_t I) (eq 3)."""
        q = check_q(q)
        W = omega_matrix(q)
        M = np.zeros(q.shape[:-1] + (6, 6))
        M[..., :3, :3] = np.swapaxes(W, -1, -2) @ self.J @ W
        M[..., 3:, 3:] = (self.mass if mass is None else float(mass)) * np.eye(3)
        return M

    def mass_matrix_derivatives(self, q):
        """∂M/∂q_k (..., 6, 6, 6) with the derivative index k first: dM[..., k, i, j]
        = ∂M_ij/∂q_k."""
        q = check_q(q)
        W = omega_matrix(q)
        dW = _omega_derivatives(q)
        dM = np.zeros(q.shape[:-1] + (6, 6, 6))
        t = np.swapaxes(dW, -1, -2) @ (self.J @ W)[..., None, :, :]
        dM[..., :3, :3, :3] = t + np.swapaxes(t, -1, -2)
        return dM

    def coriolis(self, q, qd, mass=None):
        """C(q, q̇) (..., 6, 6), Christoffel form (corrected eq 6): Ṁ − 2C is skew, C q̇ = eq 4."""
        q = check_q(q)
        qd = check_q(qd, "qd")
        dM = self.mass_matrix_derivatives(q)  # [k, i, j] = ∂M_ij/∂q_k
        t1 = np.einsum("...mij,...m->...ij", dM, qd)  # Σ_m ∂M_ij/∂q_m q̇_m
        t2 = np.einsum("...jim,...m->...ij", dM, qd)  # Σ_m ∂M_im/∂q_j q̇_m
        t3 = np.einsum("...ijm,...m->...ij", dM, qd)  # Σ_m ∂M_jm/∂q_i q̇_m
        return 0.5 * (t1 + t2 - t3)

    def coriolis_vector(self, q, qd):
        """c(q, q̇) of eq 4: c_i = Σ_jm (∂M_ij/∂q_m − ½ ∂M_jm/∂q_i) q̇_j q̇_m."""
        q = check_q(q)
        qd = check_q(qd, "qd")
        dM = self.mass_matrix_derivatives(q)
        return np.einsum("...mij,...j,...m->...i", dM, qd, qd) - 0.5 * np.einsum(
            "...ijm,...j,...m->...i", dM, qd, qd
        )

    # -------------------------------------------------------------------- dynamics
    def qdd(self, q, qd, rest_lengths=None, stiffness=None, extra_force=None, mass=None):
        """q̈ from eq 2: M q̈ = −C q̇ − A T − Ĝ + Q_extra (single q or batched)."""
        q = check_q(q)
        qd = check_q(qd, "qd")
        M = self.mass_matrix(q, mass=mass)
        rhs = -(
            self.coriolis_vector(q, qd)
            + self.generalized_tendon_force(q, rest_lengths, stiffness)
            + self.gravity_force(mass)
        )
        if extra_force is not None:
            f = np.asarray(extra_force, dtype=float)
            if f.shape[-1:] != (6,) or not np.all(np.isfinite(f)):
                raise AnalyticError(
                    f"extra_force must be finite with shape (..., 6), got {f.shape}"
                )
            rhs = rhs + f
        return np.linalg.solve(M, rhs[..., None])[..., 0]

    def elastic_energy(self, q, rest_lengths=None, stiffness=None):
        """V = ½ Σ_taut (k_n/l_rn)(l_n − l_rn)² (J)."""
        lr, k = self._rest(rest_lengths), self._k(stiffness)
        s = np.maximum(self.tendon_lengths(q) - lr, 0.0)
        return 0.5 * np.sum(k / lr * s * s, axis=-1)

    def energy(self, q, qd, rest_lengths=None, stiffness=None, mass=None):
        """Total energy: kinetic + elastic + M_t g Z (J)."""
        q = check_q(q)
        qd = check_q(qd, "qd")
        M = self.mass_matrix(q, mass=mass)
        kin = 0.5 * np.einsum("...i,...ij,...j->...", qd, M, qd)
        m = self.mass if mass is None else float(mass)
        return kin + self.elastic_energy(q, rest_lengths, stiffness) + m * self.g * q[..., 5]

    # -------------------------------------------------------------------- statics helpers
    def stiffness_matrix(self, q, rest_lengths=None, stiffness=None, signed: bool = False):
        """K = ∂²V/∂q² = Σ_taut [(k/l_r) ∂l ∂lᵀ + T ∂²l] (..., 6, 6), analytic.

        Gravity adds nothing (M_t g Z is linear in q). With ``signed`` every tendon counts
        (smooth model used by Newton's method away from slack).
        """
        lr, k = self._rest(rest_lengths), self._k(stiffness)
        ln, A, H = self.kin.length_hessians(q)
        t = k / lr * (ln - lr)
        w = k / lr * np.ones_like(t)
        if not signed:
            taut = ln > lr
            t, w = np.where(taut, t, 0.0), np.where(taut, w, 0.0)
        return np.einsum("...n,...mn,...kn->...mk", w, A, A) + np.einsum("...n,...nmk->...mk", t, H)
