"""What an integrator's error should be: the linearised structure integrated by the method itself.

About the equilibrium q_g the free structure obeys M Δq̈ + K Δq = 0 (M and K of the analytic
model at q_g). With M-orthonormal modes φ_j (K φ_j = ω_j² M φ_j) a perturbation splits into
independent oscillators η_j(t) = φ_jᵀ M Δq(t). A one-step method applied to
η̈ = −ω² η advances s = (η, η̇) by a 2×2 matrix P(ω h), which is known in closed form:

* an explicit Runge–Kutta method with stability polynomial R(z) gives P = R(h A),
  A = [[0, 1], [−ω², 0]] (RK4: R = Σ_{k≤4} z^k/k!; RK2: Σ_{k≤2}; Dormand–Prince 5 in fixed
  step: Σ_{k≤5} z^k/k! + z⁶/600);
* the semi-implicit (symplectic) Euler step v⁺ = v + h a(x), x⁺ = x + h v⁺ (MuJoCo's Euler,
  Bullet's step, Drake's semi_explicit_euler) gives P = [[1 − h²ω², h], [−hω², 1]].

The predicted error of a free response is then Σ_j φ_j (P^n s_j − exact_j(t_n)) sampled like
the run; the predicted energy error ½Σ_j(η̇_j² + ω_j²η_j²) − E_osc(0); the predicted frequency
error arg λ(P)/h − ω. This is the *exact* discretisation error of the linearised problem,
so for the 0.03 rad / 0.04 m perturbation of the free-response case it matches MuJoCo's
measured errors to a few per cent (report.md shows measured/predicted for every run); the
nonlinear terms and each engine's own coordinates (quaternions, Euler angles) are what the
margin in :mod:`.thresholds` allows for. An error-controlled integrator has no P (its step
adapts); it has no prediction here.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import scipy.linalg

from analytic.dynamics import AnalyticModel
from analytic.statics import equilibrium

#: Stability polynomials (coefficients of z^k) of the explicit Runge–Kutta methods by kind.
STABILITY = {
    "rk2": (1.0, 1.0, 1 / 2),
    "rk4": (1.0, 1.0, 1 / 2, 1 / 6, 1 / 24),
    "rk5": (1.0, 1.0, 1 / 2, 1 / 6, 1 / 24, 1 / 120, 1 / 600),
}
KINDS = (*STABILITY, "symplectic_euler")  #: method kinds with a one-step matrix


def propagator(kind: str, h: float, omega: float) -> np.ndarray:
    """P (2×2) advancing (η, η̇) of η̈ = −ω²η by one step h of the method ``kind``."""
    if kind == "symplectic_euler":
        return np.array([[1.0 - (h * omega) ** 2, h], [-h * omega**2, 1.0]])
    ha = h * np.array([[0.0, 1.0], [-(omega**2), 0.0]])
    p, power = np.zeros((2, 2)), np.eye(2)
    for c in STABILITY[kind]:
        p += c * power
        power = power @ ha
    return p


def refined_equilibrium(model: AnalyticModel, q) -> tuple[np.ndarray, float]:
    """The analytic equilibrium near ``q`` polished by Newton (exact K) until its residual stops
    halving.

    ``analytic.statics.equilibrium`` stops at 1e-10 of its force scale; the reference of the
    validation is taken to the rounding floor of the analytic force balance instead.
    """
    force = lambda x: model.generalized_tendon_force(x) + model.gravity_force()  # noqa: E731
    q = np.array(q, dtype=float)
    f = force(q)
    best = float(np.linalg.norm(f))
    for _ in range(8):
        q_new = q - np.linalg.solve(model.stiffness_matrix(q), f)
        f_new = force(q_new)
        size = float(np.linalg.norm(f_new))
        if not size < best:
            break
        q, f, previous, best = q_new, f_new, best, size
        if best > 0.5 * previous:
            break
    return q, best


@dataclasses.dataclass(frozen=True)
class Linearisation:
    """Modes of the analytic rigid model at its equilibrium under gravity."""

    q_g: np.ndarray  #: (6,)
    omega: np.ndarray  #: (6,) rad/s, ascending
    shapes: np.ndarray  #: (6, 6) columns φ_j, M-orthonormal
    mass: np.ndarray  #: M(q_g)
    stiffness: np.ndarray  #: K(q_g)

    residual: float = 0.0  #: ‖A T + Ĝ‖ at q_g (N, N m)

    @classmethod
    def of(cls, design) -> Linearisation:
        model = AnalyticModel(design, "rigid")
        q_g, residual = refined_equilibrium(model, equilibrium(design, variant="rigid").q)
        m, k = model.mass_matrix(q_g), model.stiffness_matrix(q_g)
        w2, shapes = scipy.linalg.eigh(k, m)
        return cls(q_g, np.sqrt(w2), shapes, m, k, residual)

    def modal(self, dq0, qd0) -> tuple[np.ndarray, np.ndarray]:
        """(η(0), η̇(0)) of a perturbation (Δq0, q̇0)."""
        return self.shapes.T @ self.mass @ dq0, self.shapes.T @ self.mass @ qd0


@dataclasses.dataclass(frozen=True)
class Prediction:
    max_pos_err_m: float  #: max over the samples of the position error (X, Y, Z)
    max_ang_err_rad: float  #: … of the angle error (ψ, φ, θ)
    energy_abs: float  #: max |ΔE| of the oscillation energy (J)

    @property
    def max_err(self) -> float:
        return max(self.max_pos_err_m, self.max_ang_err_rad)


def predict_free_response(
    lin: Linearisation, kind: str, dt: float, dq0, qd0, duration: float, sample: float
) -> Prediction:
    """The linearised free response's error for ``kind`` at step ``dt``, sampled every
    ``sample``."""
    every = int(round(sample / dt))
    n_samples = int(round(duration / sample)) + 1
    t = np.arange(n_samples) * (every * dt)
    eta0, etad0 = lin.modal(np.asarray(dq0, float), np.asarray(qd0, float))
    err = np.zeros((n_samples, 6))
    energy = np.zeros(n_samples)
    for j, w in enumerate(lin.omega):
        step = np.linalg.matrix_power(propagator(kind, dt, w), every)
        s = np.empty((n_samples, 2))
        s[0] = eta0[j], etad0[j]
        for i in range(1, n_samples):
            s[i] = step @ s[i - 1]
        exact = eta0[j] * np.cos(w * t) + etad0[j] / w * np.sin(w * t)
        err += np.outer(s[:, 0] - exact, lin.shapes[:, j])
        energy += 0.5 * (s[:, 1] ** 2 + (w * s[:, 0]) ** 2) - 0.5 * (
            etad0[j] ** 2 + (w * eta0[j]) ** 2
        )
    err = np.abs(err)
    return Prediction(float(err[:, 3:].max()), float(err[:, :3].max()), float(np.abs(energy).max()))


def frequency_error(kind: str, dt: float, omega: float) -> float:
    """Relative error of the method's numerical frequency, |arg λ(P)/(ω h) − 1|."""
    lam = np.linalg.eigvals(propagator(kind, dt, omega))
    return abs(float(np.abs(np.angle(lam)).max()) / (omega * dt) - 1.0)


def spectral_peak(x: np.ndarray, sample: float) -> float:
    """Frequency (Hz) of the largest peak of the Hann-windowed spectrum of ``x``, refined by a
    parabola through the logarithms of the three highest bins."""
    x = np.asarray(x, float) - np.mean(x)
    spec = np.abs(np.fft.rfft(x * np.hanning(len(x))))
    freqs = np.fft.rfftfreq(len(x), sample)
    i = int(np.argmax(spec[1:-1])) + 1
    a, b, c = np.log(spec[i - 1 : i + 2] + 1e-300)
    shift = 0.5 * (a - c) / (a - 2 * b + c)
    return float(freqs[i] + shift * (freqs[1] - freqs[0]))


def estimator_bias(
    duration: float, sample: float, f_lo: float, f_hi: float, trials: int = 64
) -> float:
    """Largest error of :func:`spectral_peak` on pure sinusoids of random frequency and phase in
    [f_lo, f_hi], in bins (1/duration): the resolution of the estimator itself."""
    rng = np.random.default_rng(12345)
    t = np.arange(int(round(duration / sample)) + 1) * sample
    worst = 0.0
    for f in rng.uniform(f_lo, f_hi, trials):
        est = spectral_peak(np.cos(2 * math.pi * f * t + rng.uniform(0, 2 * math.pi)), sample)
        worst = max(worst, abs(est - f) * (len(t) * sample))
    return worst
