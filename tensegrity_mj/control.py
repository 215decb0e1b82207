"""The Zenieh–Corless robust r–γ tracking controller (paper eqs 36–43) and eq 38's rest lengths.

Plant (eq 36), in the paper's coordinates q = [ψ φ θ X Y Z]:

    M(q, μ) q̈ + C(q, q̇, μ) q̇ + F(q, μ) = u,   F = u0 + A^p(q) T^p(q) + Ĝ(μ),
    u = −A^a(q) T^a + u0,   u0 = A^a(q_g) T^a(q_g).

Control law (eq 41) with ν = q̇^d − Λ q̃ and η = q̃̇ + Λ q̃:

    u = −Q η − ρ² η / (ρ‖η‖ + ε),   ρ = β1‖ν̇‖ + β2‖q̇‖‖ν‖ + β3.

**The ρ question.** Eq 41 as transcribed has β2‖ν‖; the Lyapunov argument needs ρ to bound
w = M ν̇ + C(q, q̇) ν + F, and eq 40 bounds ‖C(q, q̇)‖ by β2‖q̇‖, so ‖w‖ ≤ β1‖ν̇‖ +
β2‖q̇‖‖ν‖ + β3. With V = ½ ηᵀMη and Ṁ − 2C skew, V̇ = ηᵀ(u − w) ≤ −λ_min(Q)‖η‖² + ε, which
gives the r–γ guarantee (eq 39) under eq 42. Without ‖q̇‖ the bound, and the guarantee,
fail whenever ‖q̇‖ > 1. We use the ‖q̇‖ form (docs/errata.md).

Rest lengths (eq 38): T = (k/l_r)(l − l_r) inverts to l_r = k l / (k + T) (the tendon law,
:mod:`tensegrity_mj.model.tendons`). A tension the tendon cannot deliver (T ≤ 0) is clamped to
0, i.e. l_r = l, and reported as slack.
"""

from __future__ import annotations

import dataclasses
import math
from typing import Protocol

import numpy as np

from .checks import positive
from .errors import ControllerError
from .model.tendons import rest_lengths_for, spring_rates, spring_tensions, tensions_at_rates  # noqa: F401  (the tendon law's old home)

ACTIVE_SADDLES = (1, 2, 3, 4, 5, 6)  #: the paper's active set (eq 38 onwards)


def _as_matrix(name: str, value) -> np.ndarray:
    a = np.asarray(value, dtype=float)
    if a.ndim == 0:
        a = a * np.eye(6)
    elif a.shape == (6,):
        a = np.diag(a)
    if a.shape != (6, 6) or not np.all(np.isfinite(a)):
        raise ControllerError(
            f"{name} must be a finite scalar, 6-vector or 6x6 matrix, got shape {a.shape}"
        )
    if not np.allclose(a, a.T, rtol=0, atol=1e-12 * np.abs(a).max()):
        raise ControllerError(f"{name} must be symmetric")
    return a


@dataclasses.dataclass(frozen=True)
class ControllerParams:
    """Gains and bounds of the robust tracker (SI units; the paper's values by :meth:`paper`).

    ``gamma`` (γ, 1/s) is the guaranteed convergence rate, ``r`` the tolerance on ‖q̃‖ (mixed
    rad and m, as in the paper), ``beta`` = (β0, β1, β2, β3) the bounds of eq 40, ``epsilon``
    (ε), ``Lambda`` (Λ, 1/s) and ``Q`` (N s or N m s per unit of η) the gains of eq 41.
    """

    gamma: float = 25.0
    r: float = 0.2
    beta: tuple[float, float, float, float] = (90.0, 700.0, 500.0, 40000.0)
    epsilon: float = 56252.0
    Lambda: float | tuple = 26.0
    Q: float | tuple = 17501.0

    @classmethod
    def paper(cls) -> ControllerParams:
        """Eq 52: γ = 25, r = 0.2, β = (90, 700, 500, 40000), ε = 56252, Λ = 26 I, Q = 17501 I."""
        return cls()

    @classmethod
    def design_for(
        cls, beta, *, gamma: float = 25.0, r: float = 0.2, margin: float = 1e-4
    ) -> ControllerParams:
        """The least gains that satisfy eq 42 for bounds ``beta`` (with a relative ``margin``)."""
        b0, b1 = float(beta[0]), float(beta[1])
        q = gamma * b1 * (1 + margin)
        eps = (gamma * r) ** 2 * q * b0 / b1 * (1 - margin)
        return cls(
            gamma=gamma,
            r=r,
            beta=tuple(float(b) for b in beta),
            epsilon=eps,
            Lambda=gamma * (1 + margin),
            Q=q,
        )

    def __post_init__(self) -> None:
        for name in ("gamma", "r", "epsilon"):
            object.__setattr__(
                self, name, positive(name, getattr(self, name), error=ControllerError)
            )
        try:
            beta = tuple(positive("beta", b, error=ControllerError) for b in self.beta)
        except (ControllerError, TypeError):
            beta = ()
        if len(beta) != 4:
            raise ControllerError(
                f"beta must be four positive finite bounds (beta0..beta3), got {self.beta!r}"
            )
        if beta[0] > beta[1]:
            raise ControllerError(
                "beta0 <= beta1 is required (eq 40: beta0 I "
                f"<= M <= beta1 I), got {beta[0]} > {beta[1]}"
            )
        object.__setattr__(self, "beta", beta)
        q, lam = self.Q_matrix, self.Lambda_matrix
        b0, b1 = beta[0], beta[1]
        q_min = float(np.linalg.eigvalsh(q)[0])
        lam_min = float(np.linalg.eigvalsh(lam)[0])
        # eq 42
        if not q_min > self.gamma * b1:
            raise ControllerError(
                "Q must satisfy Q > gamma*beta1*I (eq 42): "
                f"lambda_min(Q) = {q_min:.6g} <= {self.gamma * b1:.6g}"
            )
        eps_max = (self.gamma * self.r) ** 2 * q_min * b0 / b1
        if self.epsilon > eps_max:
            raise ControllerError(
                "epsilon must satisfy 0 < epsilon <= (gamma r)^2 lambda_min(Q) "
                f"beta0/beta1 = {eps_max:.6g} (eq 42), got {self.epsilon:.6g}"
            )
        if not lam_min > self.gamma:
            raise ControllerError(
                "Lambda must satisfy Lambda > gamma*I (eq 42): "
                f"lambda_min = {lam_min:.6g} <= {self.gamma:g}"
            )

    @property
    def Q_matrix(self) -> np.ndarray:
        return _as_matrix("Q", self.Q)

    @property
    def Lambda_matrix(self) -> np.ndarray:
        return _as_matrix("Lambda", self.Lambda)

    @property
    def gamma1(self) -> float:
        """γ1 = λ_min(Q)/β1 (eq 43), the decay rate of V = ½ηᵀMη."""
        return float(np.linalg.eigvalsh(self.Q_matrix)[0]) / self.beta[1]

    @property
    def c2(self) -> float:
        """c2 = β1 / [β0 (γ1 − γ)] (eq 43)."""
        return self.beta[1] / (self.beta[0] * (self.gamma1 - self.gamma))

    @property
    def c1(self) -> float:
        """c1 = 1 + λ_max(Λ) c2 (eq 43)."""
        return 1.0 + float(np.linalg.eigvalsh(self.Lambda_matrix)[-1]) * self.c2

    def guarantee(self, t, q_err0: float, q_err_dot0: float) -> np.ndarray:
        """Right-hand side of eq 39: (c1‖q̃0‖ + c2‖q̃̇0‖) e^{−γ t} + r."""
        return (self.c1 * q_err0 + self.c2 * q_err_dot0) * np.exp(
            -self.gamma * np.asarray(t)
        ) + self.r


class RobustLaw:
    """Eq 41's control law: the generalized force u the tendons take from u0 (paper coordinates).

    Shared by every way of turning u into tensions: the paper's six active tendons
    (:class:`RobustTracker`) and a tension distribution over all twelve
    (:mod:`tensegrity_mj.all_tendon_control`).
    """

    def __init__(self, params: ControllerParams):
        self.params = params
        self.Lambda = params.Lambda_matrix  #: Λ (6×6)
        self.Q = params.Q_matrix  #: Q (6×6)
        self.beta1, self.beta2, self.beta3 = params.beta[1:]
        self.epsilon = params.epsilon

    def control(self, q, qd, q_des, qd_des, qdd_des) -> np.ndarray:
        """u of eq 41 (generalized force, paper coordinates), (..., 6)."""
        lam, gain = self.Lambda, self.Q
        q_err = q - q_des
        qd_err = qd - qd_des
        lq = (lam @ q_err[..., None])[..., 0]
        nu = qd_des - lq
        nu_dot = qdd_des - (lam @ qd_err[..., None])[..., 0]
        eta = qd_err + lq
        rho = self.beta1 * _norm(nu_dot) + self.beta2 * _norm(qd) * _norm(nu) + self.beta3
        return (
            -(gain @ eta[..., None])[..., 0]
            - (rho * rho / (rho * _norm(eta) + self.epsilon))[..., None] * eta
        )


class RobustTracker(RobustLaw):
    """Eq 41's control law plus eq 37/38's map to active tensions and rest lengths.

    Every method takes one cabin (vectors) or a stack of cabins (leading axis), row by row
    the same arithmetic, so a batch of cabins computes what each would alone.

    Parameters
    ----------
    params : ControllerParams
    active : sequence of six distinct tendon numbers (1..12)
    u0 : (6,) generalized force A^a(q_g) T^a(q_g) of the active tendons at the equilibrium
    stiffness : k (N) of the active tendons (scalar or six values)
    """

    def __init__(self, params: ControllerParams, active, u0, stiffness):
        active = tuple(int(a) for a in active)
        if len(active) != 6 or len(set(active)) != 6 or not all(1 <= a <= 12 for a in active):
            raise ControllerError(
                f"the active set must be six distinct tendon numbers in 1..12, got {list(active)}"
            )
        u0 = np.asarray(u0, dtype=float)
        if u0.shape != (6,) or not np.all(np.isfinite(u0)):
            raise ControllerError(f"u0 must be 6 finite numbers, got {u0!r}")
        super().__init__(params)
        self.active = active
        self.active_index = np.array(active) - 1
        self.u0 = u0
        self.k = np.broadcast_to(np.asarray(stiffness, dtype=float), (6,)).copy()

    def active_tensions(
        self, u, a_active, *, singular: str = "raise"
    ) -> tuple[np.ndarray, np.ndarray]:
        """T^a = A^a(q)⁻¹ (u0 − u) (eq 37) and the 1-norm condition number ‖A^a‖₁‖A^a⁻¹‖₁.

        ``a_active`` (..., 6, 6) holds the active columns of A(q). One inverse serves both the
        tensions and the singularity monitor (cheaper than a solve plus an SVD per step). A
        singular A^a is a :class:`ControllerError` naming the cabins, or with
        ``singular='nan'`` NaN tensions and condition number for those rows.
        """
        a_active = np.asarray(a_active, dtype=float)
        inv = _inverses(a_active)
        bad = ~np.isfinite(inv).all(axis=(-1, -2))
        if bad.any():
            if singular != "nan":
                rows = np.nonzero(np.atleast_1d(bad))[0].tolist()
                raise ControllerError(
                    f"the active set {list(self.active)} is singular (A^a has no inverse)"
                    + (f" for cabins {rows}" if a_active.ndim > 2 else "")
                )
            inv = np.where(bad[..., None, None], np.nan, inv)
        cond = np.abs(a_active).sum(axis=-2).max(axis=-1) * np.abs(inv).sum(axis=-2).max(axis=-1)
        return (inv @ (self.u0 - u)[..., None])[..., 0], cond

    def rest_lengths(self, tensions, lengths) -> tuple[np.ndarray, np.ndarray]:
        """Eq 38: l_r = k l/(k + T), T clamped at 0 (l_r = l); returns (rest lengths, slack
        mask)."""
        slack = tensions <= 0.0
        t = np.where(slack, 0.0, tensions)
        return rest_lengths_for(t, lengths, self.k), slack


def _inverses(a) -> np.ndarray:
    """A⁻¹ of each matrix of a stack (..., 6, 6); NaN for those with no inverse.

    numpy's inv raises LinAlgError (under its own error state) if any matrix of the stack is
    exactly singular; then each is inverted alone, so one singular cabin leaves the others theirs.
    """
    try:
        return np.linalg.inv(a)
    except np.linalg.LinAlgError:
        if a.ndim == 2:
            return np.full_like(a, np.nan)
        return np.stack([_inverses(m) for m in a.reshape(-1, *a.shape[-2:])]).reshape(a.shape)


def _norm(v) -> np.ndarray:
    """‖v‖ over the last axis as sqrt(Σ v²), row by row the same for any number of rows."""
    return (
        np.sqrt(np.vecdot(v, v)) if hasattr(np, "vecdot") else np.sqrt(np.einsum("...i,...i", v, v))
    )


# ---------------------------------------------------------------------------------------- protocol
@dataclasses.dataclass(frozen=True)
class DesiredState:
    """The desired cabin motion at one control step, paper coordinates (rad, m, per s, per s²)."""

    t: float  #: s
    q: np.ndarray  #: (6,) q^d
    qd: np.ndarray  #: (6,) q̇^d
    qdd: np.ndarray  #: (6,) q̈^d


@dataclasses.dataclass
class TendonCommand:
    """What a controller returns each step: all 12 rest lengths and spring rates, plus what it
    knows.

    ``slack`` marks tendons the controller asked to go slack (it could not pull them); the
    loop records them as slack faults. ``infeasible`` says that no tensions within the
    controller's bounds deliver its generalized force (a ``tension_infeasible`` fault). The
    diagnostics (``requested_tensions``, ``control``, ``condition``) are recorded where given
    and NaN otherwise. For a stack of cabins every field gains a leading axis.
    """

    rest_lengths: np.ndarray  #: (12,) m
    spring_rates: np.ndarray  #: (12,) k/l_r, N/m
    slack: np.ndarray | None = None  #: (12,) bool
    requested_tensions: np.ndarray | None = None  #: (n_active,) N, the active tensions asked for
    control: np.ndarray | None = None  #: (6,) generalized force u
    condition: float | np.ndarray = math.nan  #: condition number of the map from u to the tensions
    infeasible: bool | np.ndarray = False  #: no tensions within bounds deliver u


def command_problem(values: np.ndarray) -> str | None:
    """What is wrong with a command vector that must hold 12 positive finite numbers (rest lengths,
    spring rates), in words naming the tendons; None when nothing is."""
    if values.shape != (12,):
        return f"shape {values.shape}"
    bad = []
    for label, mask in (
        ("NaN", np.isnan(values)),
        ("infinite", np.isinf(values)),
        ("zero or negative", values <= 0),
    ):
        if mask.any():
            tendons = np.nonzero(mask)[0] + 1
            shown = ", ".join(f"t{k} = {values[k - 1]:.4g}" for k in tendons[:4]) + (
                ", ..." if len(tendons) > 4 else ""
            )
            bad.append(f"{label} at {len(tendons)} tendon(s) ({shown})")
    return "; ".join(bad) or None


def controller_name(controller) -> str:
    """How an error names a controller: its function's or its class's qualified name, with its
    module."""
    name = getattr(controller, "__qualname__", None) or type(controller).__qualname__
    module = getattr(controller, "__module__", None) or type(controller).__module__
    return f"{module}.{name}" if module and module != "__main__" else name


class Controller(Protocol):
    """A controller the closed loop can fly: readings and desired motion in, tendon settings out.

    Called once per control period, before the plant advances; it may return a
    :class:`TendonCommand` or a plain ``(rest_lengths, spring_rates)`` pair of 12-vectors.
    ``reading`` is a :class:`~tensegrity_mj.plants.base.PlantReadings`.
    """

    def __call__(self, reading, desired: DesiredState) -> TendonCommand | tuple: ...


@dataclasses.dataclass(frozen=True)
class ControllerSetup:
    """What a controller factory (``simulate --controller module:function``) is given.

    ``equilibrium`` is the nominal plant's readings at rest in its equilibrium under gravity,
    with the prestress rest lengths ``design.prestress.rest_lengths``.
    """

    design: object  #: the nominal Design the controller is designed for
    dt: float  #: control period, s
    equilibrium: object  #: PlantReadings there
    active: tuple  #: the active tendon set asked for (paper numbering)
    params: ControllerParams


class TrackingController:
    """The paper's controller as a :class:`Controller`: eq 41, T^a = A^a⁻¹(u0 − u), eq 38.

    The six active tendons get the rest lengths of eq 38 for the tensions T^a; the other six
    keep ``passive_rest_lengths``; every spring rate is k/l_r with the tendons' ``stiffness``
    k. :meth:`commands` does a stack of cabins at once (each row as :meth:`__call__` would).
    """

    def __init__(self, tracker: RobustTracker, passive_rest_lengths, stiffness):
        self.tracker = tracker
        self.active = tracker.active
        self.passive_rest_lengths = np.array(passive_rest_lengths, dtype=float)
        self.stiffness = np.broadcast_to(np.asarray(stiffness, dtype=float), (12,)).copy()
        if self.passive_rest_lengths.shape != (12,) or not (
            np.isfinite(self.passive_rest_lengths).all() and (self.passive_rest_lengths > 0).all()
        ):
            raise ControllerError("passive_rest_lengths must be 12 positive finite lengths (m)")
        if not (np.isfinite(self.stiffness).all() and (self.stiffness > 0).all()):
            raise ControllerError("stiffness must be positive and finite (N)")

    def commands(self, q, qd, lengths, jacobian, q_des, qd_des, qdd_des) -> TendonCommand:
        """Tendon commands for stacks of readings (rows are cabins): fields (N, 12), (N, 6),
        (N,)."""
        trk = self.tracker
        act = trk.active_index
        u = trk.control(q, qd, q_des, qd_des, qdd_des)
        t_req, cond = trk.active_tensions(u, jacobian[..., :, act], singular="nan")
        rest_act, slack_act = trk.rest_lengths(t_req, lengths[..., act])
        rest = np.empty_like(lengths)
        rest[...] = self.passive_rest_lengths
        rest[..., act] = rest_act
        slack = np.zeros(lengths.shape, dtype=bool)
        slack[..., act] = slack_act
        return TendonCommand(rest, spring_rates(self.stiffness, rest), slack, t_req, u, cond)

    def __call__(self, reading, desired: DesiredState) -> TendonCommand:
        c = self.commands(
            reading.q[None],
            reading.qd[None],
            reading.lengths[None],
            reading.jacobian[None],
            desired.q[None],
            desired.qd[None],
            desired.qdd[None],
        )
        return TendonCommand(
            c.rest_lengths[0],
            c.spring_rates[0],
            c.slack[0],
            c.requested_tensions[0],
            c.control[0],
            float(c.condition[0]),
        )
