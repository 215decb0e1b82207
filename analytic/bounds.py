"""Controller bounds β0..β3 (paper eq 40) by gridding D × Δ, exploiting the structure.

Over the grid (5° in ψ, φ, θ; b/6 in X, Y, Z; 2 kg in μ = M_t over Δ = [90, 190] kg, which
is 13³·5³·51 ≈ 14 million points for the paper's D):

* M(q, μ) = blockdiag(ΩᵀJΩ, μ I): its eigenvalues are those of ΩᵀJΩ, which depends on
  (φ, θ) only, and μ. So β0 = min(λ_min over 13² angle pairs, μ_min), β1 likewise.
* C = Σ_m q̇_m Γ_m with Γ_m the Christoffel matrices; stacking C̃ = [Γ_1; …; Γ_6] (36×6)
  gives ‖C‖ ≤ ‖q̇‖ σ_max(C̃) (the paper's C = diag(q̇ᵀ)C̃ device). Γ depends on (φ, θ) only.
* F(q, μ) = u0 + A^p(q)T^p(q) + μ g e6 is affine in μ, so ‖F‖ is convex in μ and its
  maximum over the mass grid sits at an end point: F needs the 13³·5³ poses, not ×51.
* With all twelve tendons active there is no passive term: F = u0 + μ g e6 does not depend on
  q, and β3 = max over the two end masses of ‖u0 + μ g e6‖ (for the nominal cabin u0 = −Ĝ,
  so β3 is the weight of the mass uncertainty, 50 kg × g on the paper's Δ, plus the
  equilibrium's residual).

:func:`naive_point_values` evaluates the same quantities point by point, for checking.
"""

from __future__ import annotations

import dataclasses
import math
import time

import numpy as np

from .dynamics import AnalyticModel

ANGLE_STEP = math.radians(5.0)
ANGLE_HALF = math.radians(30.0)


@dataclasses.dataclass(frozen=True)
class BoundsGrid:
    psi: np.ndarray
    phi: np.ndarray
    theta: np.ndarray
    x: np.ndarray
    y: np.ndarray
    z: np.ndarray
    masses: np.ndarray

    @classmethod
    def paper(
        cls, q_g, base_side: float, masses=(90.0, 190.0), mass_step: float = 2.0
    ) -> BoundsGrid:
        ang = np.arange(-6, 7) * ANGLE_STEP  # −30°..30° in 5° steps
        pos = np.arange(-2, 3) * base_side / 6  # −b/3..b/3 in b/6 steps
        n_mass = int(round((masses[1] - masses[0]) / mass_step)) + 1
        return cls(
            q_g[0] + ang,
            ang,
            ang,
            pos,
            pos,
            q_g[5] + pos,
            np.linspace(masses[0], masses[1], n_mass),
        )

    @property
    def n_points(self) -> int:
        return (
            len(self.psi)
            * len(self.phi)
            * len(self.theta)
            * len(self.x)
            * len(self.y)
            * len(self.z)
            * len(self.masses)
        )

    def poses(self) -> np.ndarray:
        """All grid poses (N, 6)."""
        g = np.meshgrid(self.psi, self.phi, self.theta, self.x, self.y, self.z, indexing="ij")
        return np.stack([a.ravel() for a in g], axis=-1)


@dataclasses.dataclass(frozen=True)
class Bounds:
    beta0: float  #: min eigenvalue of M over the grid (kg, kg m²)
    beta1: float  #: max eigenvalue of M
    beta2: float  #: max σ_max(C̃)
    beta3: float  #: max ‖u0 + A^p T^p + Ĝ(μ)‖ (N, N m)
    n_points: int
    seconds: float
    argmax_beta3: tuple  #: (q, μ) where β3 is attained

    def as_dict(self) -> dict:
        return {
            "beta0": self.beta0,
            "beta1": self.beta1,
            "beta2": self.beta2,
            "beta3": self.beta3,
            "n_points": self.n_points,
            "seconds": self.seconds,
            "argmax_beta3": {
                "q": list(map(float, self.argmax_beta3[0])),
                "mass": float(self.argmax_beta3[1]),
            },
        }


def christoffel_stack(model: AnalyticModel, q) -> np.ndarray:
    """C̃(q) (..., 36, 6): Γ_m stacked, (Γ_m)_ij = ½(∂_m M_ij + ∂_j M_im − ∂_i M_jm)."""
    dM = model.mass_matrix_derivatives(q)  # [..., k, i, j] = ∂M_ij/∂q_k
    gam = 0.5 * (dM + np.einsum("...jim->...mij", dM) - np.einsum("...ijm->...mij", dM))
    return gam.reshape(gam.shape[:-3] + (36, 6))


def active_equilibrium_force(model: AnalyticModel, q_g, active) -> np.ndarray:
    """u0 = A^a(q_g) T^a(q_g) (eq 37)."""
    idx = np.asarray(active) - 1
    a = model.jacobian(q_g)[:, idx]
    return a @ model.tensions(q_g)[idx]


def _passive_force(model: AnalyticModel, poses, passive_idx) -> np.ndarray:
    ln, a = model.kin.lengths_and_jacobian(poses)
    lr = model.rest_lengths[passive_idx]
    t = np.maximum(model.stiffness[passive_idx] / lr * (ln[..., passive_idx] - lr), 0.0)
    return np.einsum("...mn,...n->...m", a[..., passive_idx], t)


def controller_bounds(
    design,
    q_g,
    active=(1, 2, 3, 4, 5, 6),
    *,
    variant: str = "rigid",
    grid: BoundsGrid | None = None,
    chunk: int = 20000,
) -> Bounds:
    """β0..β3 over the paper's grid of D × Δ (or ``grid``) around the nominal equilibrium
    ``q_g``."""
    start = time.perf_counter()
    model = AnalyticModel(design, variant)
    grid = grid or BoundsGrid.paper(q_g, design.base_side)
    # (φ, θ) part: inertia eigenvalues and Christoffel stack
    ph, th = np.meshgrid(grid.phi, grid.theta, indexing="ij")
    q_ang = np.zeros(ph.shape + (6,))
    q_ang[..., 1], q_ang[..., 2] = ph, th
    eig = np.linalg.eigvalsh(model.mass_matrix(q_ang)[..., :3, :3])
    beta0 = float(min(eig.min(), grid.masses.min()))
    beta1 = float(max(eig.max(), grid.masses.max()))
    beta2 = float(np.linalg.norm(christoffel_stack(model, q_ang), ord=2, axis=(-2, -1)).max())
    # F over poses; μ at the two ends of the mass grid (convexity in μ)
    u0 = active_equilibrium_force(model, np.asarray(q_g, dtype=float), active)
    passive = np.setdiff1d(np.arange(12), np.asarray(active) - 1)
    if not passive.size:  # F = u0 + μ g e6 alone: the same at every pose
        best, arg = _mass_only_bound(u0, grid, design.gravity, q_g)
        return Bounds(beta0, beta1, beta2, best, grid.n_points, time.perf_counter() - start, arg)
    poses = grid.poses()
    best, arg = -1.0, None
    for lo in range(0, len(poses), chunk):
        p = poses[lo : lo + chunk]
        v = u0 + _passive_force(model, p, passive)
        for mu in (grid.masses.min(), grid.masses.max()):
            w = v.copy()
            w[:, 5] += mu * design.gravity
            nrm = np.linalg.norm(w, axis=1)
            i = int(np.argmax(nrm))
            if nrm[i] > best:
                best, arg = float(nrm[i]), (p[i].copy(), float(mu))
    assert arg is not None, "an empty grid"  # BoundsGrid has at least one pose
    return Bounds(beta0, beta1, beta2, best, grid.n_points, time.perf_counter() - start, arg)


def _mass_only_bound(u0, grid: BoundsGrid, gravity: float, q_g) -> tuple[float, tuple]:
    """max over the end masses of ‖u0 + μ g e6‖ and where (any pose: q_g is reported)."""
    values = []
    for mu in (grid.masses.min(), grid.masses.max()):
        w = np.array(u0, dtype=float)
        w[5] += mu * gravity
        values.append((float(np.linalg.norm(w)), float(mu)))
    best, mu = max(values)
    return best, (np.array(q_g, dtype=float), mu)


def naive_point_values(
    design, q_g, active, q, mass, *, variant: str = "rigid"
) -> tuple[float, float, float, float]:
    """(λ_min M, λ_max M, σ_max C̃, ‖F‖) at one grid point, evaluated directly (no structure
    used)."""
    model = AnalyticModel(design, variant)
    m = model.mass_matrix(q, mass=mass)
    eig = np.linalg.eigvalsh(m)
    sigma = float(np.linalg.norm(christoffel_stack(model, q), ord=2))
    u0 = active_equilibrium_force(model, np.asarray(q_g, dtype=float), active)
    idx = np.asarray(active) - 1
    passive = np.setdiff1d(np.arange(12), idx)
    a = model.jacobian(q)
    t = model.tensions(q)
    f = u0 + a[:, passive] @ t[passive] + model.gravity_force(mass)
    return float(eig[0]), float(eig[-1]), sigma, float(np.linalg.norm(f))
