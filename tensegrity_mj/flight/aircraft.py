"""Longitudinal rigid-body model of a symmetric aircraft (paper eqs 44–47, Appendix C).

Frame and signs (see ``docs/sign_conventions.md``)
-------------------------------------------------
The Earth-fixed frame f is dextral with f1 horizontal and forward (the direction of the
trimmed flight), f3 vertical **up**, so f2 = f3 × f1 points to the pilot's left.
X_a is the horizontal range along f1, Z_a the **altitude** along f3 (the same Z_a that the
atmosphere model eq 47 takes). θ_a is the pitch attitude, **nose-up positive** (the usual
aviation sign: a right-handed rotation about the right wing, −f2), α_a the angle of
attack, γ = θ_a − α_a the flight-path angle (positive = climbing), ω_y = θ̇_a the pitch
rate and M_y the pitching moment, both nose-up positive.

State x = [X_a, Z_a, θ_a, v, α_a, ω_y]; controls u = (δ_e, δ_f, T_r). The equations are

    Ẋ_a = v cos γ,   Ż_a = +v sin γ,   θ̇_a = ω_y
    m_a v̇      = T_r cos α_a − D − m_a g sin γ
    m_a v α̇_a  = −T_r sin α_a − L + m_a g cos γ + m_a v ω_y
    J_a ω̇_y    = M_y

Eq 44 as transcribed has Ż_a = −v sin γ; that contradicts Z_a being the altitude in
eq 47 (with γ > 0 climbing). The force equations are the standard wind-axis ones and are
kept as printed: along the velocity m v̇ = T cos α − D − m g sin γ, and normal to it (up
positive) m v γ̇ = T sin α + L − m g cos γ with γ̇ = ω_y − α̇_a, which rearranges to the
α̇_a equation above. Their gravity signs agree with Z_a up and θ_a nose-up.

Aerodynamics (eq 46): L = q̄ S C_l, D = q̄ S C_d, M_y = q̄ S c̃ C_M with q̄ = ρ_a v²/2 and the
Appendix C polynomials in radians. δ_e > 0 (trailing edge down) gives a nose-down moment
(C_M^{δ_e} ≈ −3 δ_e), δ_f > 0 adds lift (C_l^{δ_f} ≈ 1.153 δ_f).

Main entry points: :class:`Aircraft` (parameters, forces, right-hand side, trim),
:class:`Command` (eqs 55, 57, 58), :data:`SCENARIOS` (the paper's experiments) and
:func:`simulate` / :func:`run_scenario`, which return an :class:`AircraftTrajectory`
giving q_a, q̇_a, q̈_a (eq 45) at any time.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence

import numpy as np
from scipy.integrate import solve_ivp
from scipy.optimize import least_squares

from ..checks import finite as _finite
from ..checks import positive as _positive
from ..errors import InfeasibleError, SimulationError, TensegrityError

#: Altitude at which the eq-47 density vanishes (m); valid altitudes are [0, this).
ATMOSPHERE_CEILING = 44300.0
#: Sea-level density of eq 47 (kg m⁻³).
RHO_SEA_LEVEL = 1.22625
#: α_a at which the Appendix C lift polynomial C_l^{α} peaks (rad): dC_l/dα = 0 there.
#: Trims beyond it sit on the back of the lift curve, outside the fit's useful range.
ALPHA_STALL = float((-8.0024 + math.sqrt(8.0024**2 + 4 * 17.181 * 6.2083)) / (2 * 17.181))

# state indices
IX, IZ, ITHETA, IV, IALPHA, IOMEGA = range(6)
STATE_NAMES = ("X_a", "Z_a", "theta_a", "v", "alpha_a", "omega_y")


def _altitude(value) -> float:
    z = _finite("altitude", value, "m")
    if not 0.0 <= z < ATMOSPHERE_CEILING:
        raise TensegrityError(
            f"altitude must lie in [0, {ATMOSPHERE_CEILING:g}) m (eq 47), got {value!r}"
        )
    return z


def _rho(z):
    """Eq 47 without validation (array-friendly)."""
    return RHO_SEA_LEVEL * np.exp(
        4.256 * np.log(1.0 - np.asarray(z, dtype=float) / ATMOSPHERE_CEILING)
    )


def aero_coefficients(alpha, delta_e, delta_f):
    """Appendix C: (C_l, C_d, C_M) for α_a, δ_e, δ_f in radians (broadcasts over arrays)."""
    a = np.asarray(alpha, dtype=float)
    de = np.asarray(delta_e, dtype=float)
    df = np.asarray(delta_f, dtype=float)
    a2, a3 = a * a, a * a * a
    cl_a = 0.3492 + 6.2083 * a - 4.0012 * a2 - 5.727 * a3
    cl = cl_a + de * (0.40165 + 0.9437 * a - 4.756 * a2) + df * (1.153 - 0.2016 * a - 3.993 * a2)
    cd = (
        0.01 * (4.2084 + cl_a * (-5.049 + 8.8544 * cl_a))
        + de * (-0.0573 + 0.4815 * a + 0.627 * a2)
        + df * (0.1514 + 0.3226 * a + 0.6544 * a2)
    )
    cm = (
        (-2.13 * a + 0.46 * a2 + 1.73 * a3)
        + df * (-0.92 * a + 6.74 * a2)
        + de * (-3.0 + 0.71 * a + 4.1 * a2)
        - 0.07
    )
    return cl, cd, cm


@dataclasses.dataclass(frozen=True)
class Trim:
    """A level-flight equilibrium (γ = 0, θ_a = α_a, ω_y = 0) at given altitude and speed.

    ``residual`` is [m v̇ (N), m v α̇ (N), J ω̇ (N m)] evaluated at the solution.
    """

    altitude: float
    speed: float
    alpha: float
    delta_e: float
    delta_f: float
    thrust: float
    residual: tuple[float, float, float]

    @property
    def state(self) -> np.ndarray:
        """x0 = [0, Z_a0, θ_a0 = α_a0, v0, α_a0, 0]."""
        return np.array([0.0, self.altitude, self.alpha, self.speed, self.alpha, 0.0])

    @property
    def controls(self) -> tuple[float, float, float]:
        return (self.delta_e, self.delta_f, self.thrust)


@dataclasses.dataclass(frozen=True)
class Aircraft:
    """Parameters of the longitudinal aircraft model (SI units; paper values by default).

    ============  =====  ==============================  =======
    field         paper  meaning                         unit
    ============  =====  ==============================  =======
    ``mass``      m_a    aircraft mass                   kg
    ``inertia``   J_a    pitching moment of inertia      kg m²
    ``area``      S      lifting surface                 m²
    ``chord``     c̃      mean aerodynamic chord          m
    ``gravity``   g      gravitational acceleration      m s⁻²
    ============  =====  ==============================  =======
    """

    mass: float = 1400.0
    inertia: float = 60000.0
    area: float = 11.9
    chord: float = 1.22
    gravity: float = 9.81

    def __post_init__(self):
        for name, unit in (
            ("mass", "kg"),
            ("inertia", "kg m^2"),
            ("area", "m^2"),
            ("chord", "m"),
            ("gravity", "m/s^2"),
        ):
            object.__setattr__(self, name, _positive(name, getattr(self, name), unit))

    # ---------------------------------------------------------------- physics
    @staticmethod
    def density(altitude: float) -> float:
        """Eq 47: ρ_a = 1.22625 exp[4.256 log(1 − Z_a/44300)] kg m⁻³, Z_a ∈ [0, 44300) m."""
        return float(_rho(_altitude(altitude)))

    def aero(self, altitude, speed, alpha, delta_e, delta_f):
        """Eq 46: (L, D, M_y) in N, N, N m (broadcasts; no validation)."""
        qs = 0.5 * _rho(altitude) * np.asarray(speed, dtype=float) ** 2 * self.area
        cl, cd, cm = aero_coefficients(alpha, delta_e, delta_f)
        return qs * cl, qs * cd, qs * self.chord * cm

    def rhs(self, x, delta_e, delta_f, thrust) -> np.ndarray:
        """ẋ for x = [X_a, Z_a, θ_a, v, α_a, ω_y] (shape (6,) or (6, N)); see module docstring."""
        x = np.asarray(x, dtype=float)
        _, z, th, v, a, w = x
        lift, drag, moment = self.aero(z, v, a, delta_e, delta_f)
        m, g = self.mass, self.gravity
        gam = th - a
        sg, cg = np.sin(gam), np.cos(gam)
        vdot = (thrust * np.cos(a) - drag - m * g * sg) / m
        adot = (-thrust * np.sin(a) - lift + m * g * cg) / (m * v) + w
        wdot = moment / self.inertia
        # a scalar state with array controls (or the reverse) broadcasts every row to one shape
        return np.stack(np.broadcast_arrays(v * cg, v * sg, w, vdot, adot, wdot))

    def balance(self, altitude, speed, alpha, delta_e, thrust, delta_f=0.0) -> np.ndarray:
        """Level-flight residual [m v̇, m v α̇, J ω̇] = [T cos α − D, −T sin α − L + m g, M_y].

        Units N, N, N m; zero at a trim. Evaluates at any values (e.g. the paper's printed ones).
        """
        z = _altitude(altitude)
        v = _positive("speed", speed, "m/s")
        lift, drag, moment = self.aero(z, v, alpha, delta_e, delta_f)
        return np.array(
            [
                thrust * math.cos(alpha) - drag,
                -thrust * math.sin(alpha) - lift + self.mass * self.gravity,
                float(moment),
            ]
        )

    def trim(
        self, altitude: float, speed: float, delta_f: float = 0.0, *, tol: float = 1e-13
    ) -> Trim:
        """Solve the level-flight equilibrium for (α_a0, δ_e0, T_r0).

        Unknowns α_a, δ_e, T_r; equations v̇ = α̇_a = ω̇_y = 0 with γ = 0 and ω_y = 0, solved by
        :func:`scipy.optimize.least_squares` on residuals scaled by m g (forces) and
        q̄ S c̃ (moment), to ``tol`` in x and f. Raises :class:`InfeasibleError` when no trim
        exists on the front of the lift curve (α_a < ALPHA_STALL) with T_r ≥ 0 — typically a
        speed too low to carry the weight.
        """
        z = _altitude(altitude)
        v = _positive("speed", speed, "m/s")
        df = _finite("delta_f", delta_f, "rad")
        wgt = self.mass * self.gravity
        qsc = 0.5 * _rho(z) * v * v * self.area * self.chord
        scale = np.array([wgt, wgt, qsc])

        def f(p):
            return self.balance(z, v, p[0], p[1], p[2], df) / scale

        lift0, drag0, _ = self.aero(z, v, 0.0, 0.0, df)
        sol = least_squares(
            f,
            x0=[0.0, 0.0, float(drag0)],
            xtol=tol,
            ftol=tol,
            gtol=tol,
            x_scale=[0.1, 0.05, wgt],
            method="lm",
            max_nfev=2000,
        )
        alpha, de, thrust = (float(c) for c in sol.x)
        res = self.balance(z, v, alpha, de, thrust, df)
        ok = (
            np.all(np.isfinite(sol.x))
            and np.max(np.abs(res / scale)) < 1e-9
            and -ALPHA_STALL < alpha < ALPHA_STALL
            and thrust >= 0.0
        )
        if not ok:
            v_min = math.sqrt(
                2 * wgt / (_rho(z) * self.area * float(aero_coefficients(ALPHA_STALL, 0, df)[0]))
            )
            raise InfeasibleError(
                f"no level-flight trim at altitude={z:g} m, speed={v:g} m/s: speed must exceed "
                f"about {v_min:.1f} m/s (lift-curve peak at alpha={math.degrees(ALPHA_STALL):.1f} "
                "deg)"
            )
        return Trim(z, v, alpha, de, df, thrust, (float(res[0]), float(res[1]), float(res[2])))


# ------------------------------------------------------------------ commands
COMMAND_KINDS = ("elevator", "flap", "throttle")
_UNITS = {"elevator": "rad", "flap": "rad", "throttle": "N"}


@dataclasses.dataclass(frozen=True)
class Command:
    """First-order step of one control (eqs 55, 57, 58).

    u(t) = u0 for t < t0 and u(t) = u0 + A {1 − exp[−(t − t0)/τ]} for t ≥ t0, where u is δ_e
    (``'elevator'``, rad), δ_f (``'flap'``, rad) or T_r (``'throttle'``, N).
    """

    kind: str
    amplitude: float
    t0: float = 0.5
    tau: float = 0.2

    def __post_init__(self):
        if self.kind not in COMMAND_KINDS:
            raise TensegrityError(f"kind must be one of {COMMAND_KINDS}, got {self.kind!r}")
        object.__setattr__(
            self, "amplitude", _finite("amplitude", self.amplitude, _UNITS[self.kind])
        )
        t0 = _finite("t0", self.t0, "s")
        if t0 < 0.0:
            raise TensegrityError(f"t0 must be >= 0 s, got {self.t0!r}")
        object.__setattr__(self, "t0", t0)
        object.__setattr__(self, "tau", _positive("tau", self.tau, "s"))

    @property
    def index(self) -> int:
        """Position in the control tuple (δ_e, δ_f, T_r)."""
        return COMMAND_KINDS.index(self.kind)

    def increment(self, t):
        """u(t) − u0 (broadcasts over t)."""
        t = np.asarray(t, dtype=float)
        s = np.maximum(t - self.t0, 0.0)
        return self.amplitude * (-np.expm1(-s / self.tau))


@dataclasses.dataclass(frozen=True)
class Scenario:
    """One of the paper's experiments: trim condition plus a command."""

    name: str
    altitude: float
    speed: float
    command: Command
    t_end: float = 10.0
    description: str = ""


SCENARIOS: dict[str, Scenario] = {
    s.name: s
    for s in (
        Scenario(
            "elevator",
            3000.0,
            86.4,
            Command("elevator", math.radians(2.0), 0.5, 0.2),
            description="Elevator command, eqs 53, 55: delta_e^A = 2 deg, Figs 4-6",
        ),
        Scenario(
            "flap",
            100.0,
            74.8,
            Command("flap", math.radians(5.0), 0.5, 0.5),
            description="Flap command, eqs 56, 57: delta_f^A = 5 deg, Figs 7-8",
        ),
        Scenario(
            "throttle",
            100.0,
            74.8,
            Command("throttle", 500.0, 0.5, 0.5),
            description="Throttle command, eq 58: T_r^A = 500 N, Figs 9-10",
        ),
        Scenario(
            "robustness",
            3000.0,
            86.4,
            Command("elevator", math.radians(5.0), 0.5, 0.2),
            description="Robustness, elevator delta_e^A = 5 deg, Fig 11",
        ),
    )
}


def scenario(name: str) -> Scenario:
    """Look up a named scenario of :data:`SCENARIOS`."""
    try:
        return SCENARIOS[name]
    except (KeyError, TypeError):
        raise TensegrityError(f"scenario must be one of {tuple(SCENARIOS)}, got {name!r}") from None


# ---------------------------------------------------------------- trajectory
def commanded_controls(trim: Trim, commands, t):
    """(δ_e, δ_f, T_r) at t: the trim's controls plus each command's increment (each broadcast like
    t)."""
    t = np.asarray(t, dtype=float)
    u = [np.full(t.shape, c) for c in trim.controls]
    for cmd in commands:
        u[cmd.index] = u[cmd.index] + cmd.increment(t)
    return tuple(u)


class AircraftTrajectory:
    """Dense solution of eq 44 from a trim; q_a (eq 45), q̇_a, q̈_a at any t in [0, t_end].

    q_a = [ψ_a, φ_a, θ_a, X_a, Y_a, Z_a] with ψ_a = φ_a = Y_a = 0. Derivatives are analytic:
    q̇_a = [0, 0, ω_y, v cos γ, 0, v sin γ] and
    q̈_a = [0, 0, ω̇_y, v̇ cos γ − v γ̇ sin γ, 0, v̇ sin γ + v γ̇ cos γ] with γ̇ = ω_y − α̇_a and
    v̇, α̇_a, ω̇_y from :meth:`Aircraft.rhs` on the dense state (no differencing).
    Methods take a scalar t (return shape (6,)) or an array (return t.shape + (6,)).
    """

    def __init__(
        self, aircraft: Aircraft, trim: Trim, commands: tuple[Command, ...], pieces, t_end: float
    ):
        self.aircraft = aircraft
        self.trim = trim
        self.commands = commands
        self.t_end = float(t_end)
        self._pieces = pieces  # list of (t_a, t_b, OdeSolution)
        self._bounds = np.array([p[1] for p in pieces[:-1]])

    def controls(self, t):
        """(δ_e, δ_f, T_r) at t (each broadcast like t)."""
        return commanded_controls(self.trim, self.commands, t)

    def _t(self, t):
        t = np.asarray(t, dtype=float)
        span = 1e-12 * max(1.0, self.t_end)
        if np.any(~np.isfinite(t)) or np.any(t < -span) or np.any(t > self.t_end + span):
            raise TensegrityError(f"t must lie in [0, {self.t_end:g}] s (the integrated span)")
        return t

    def state(self, t) -> np.ndarray:
        """x(t) = [X_a, Z_a, θ_a, v, α_a, ω_y]; shape t.shape + (6,)."""
        t = self._t(t)
        flat = t.reshape(-1)
        out = np.empty((6, flat.size))
        idx = np.searchsorted(self._bounds, flat, side="right")
        for k, (_, _, sol) in enumerate(self._pieces):
            sel = idx == k
            if np.any(sel):
                out[:, sel] = sol(flat[sel]).reshape(6, -1)
        return out.T.reshape(t.shape + (6,))

    def state_derivative(self, t) -> np.ndarray:
        """ẋ(t) from the right-hand side on the dense state; shape t.shape + (6,)."""
        t = self._t(t)
        x = self.state(t).reshape(-1, 6).T
        de, df, thr = (u.reshape(-1) for u in self.controls(t))
        return self.aircraft.rhs(x, de, df, thr).T.reshape(t.shape + (6,))

    def _all(self, t):
        t = self._t(t)
        x = self.state(t).reshape(-1, 6).T
        de, df, thr = (u.reshape(-1) for u in self.controls(t))
        xd = self.aircraft.rhs(x, de, df, thr)
        _, z, th, v, a, w = x
        gam = th - a
        sg, cg = np.sin(gam), np.cos(gam)
        vdot, adot, wdot = xd[IV], xd[IALPHA], xd[IOMEGA]
        gdot = w - adot
        n = x.shape[1]
        zero = np.zeros(n)
        q = np.stack([zero, zero, th, x[IX], zero, z], axis=-1)
        qd = np.stack([zero, zero, w, v * cg, zero, v * sg], axis=-1)
        qdd = np.stack(
            [zero, zero, wdot, vdot * cg - v * gdot * sg, zero, vdot * sg + v * gdot * cg], axis=-1
        )
        shape = t.shape + (6,)
        return q.reshape(shape), qd.reshape(shape), qdd.reshape(shape)

    def q(self, t) -> np.ndarray:
        """q_a(t) = [0, 0, θ_a, X_a, 0, Z_a] (rad, m)."""
        return self._all(t)[0]

    def qdot(self, t) -> np.ndarray:
        """q̇_a(t) = [0, 0, ω_y, Ẋ_a, 0, Ż_a] (rad/s, m/s)."""
        return self._all(t)[1]

    def qddot(self, t) -> np.ndarray:
        """q̈_a(t) = [0, 0, ω̇_y, Ẍ_a, 0, Z̈_a] (rad/s², m/s²), from the right-hand side."""
        return self._all(t)[2]

    def evaluate(self, t) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(q_a, q̇_a, q̈_a) at t in one pass."""
        return self._all(t)


def simulate(
    aircraft: Aircraft,
    trim: Trim,
    commands: Command | Sequence[Command] = (),
    t_end: float = 10.0,
    *,
    rtol: float = 1e-11,
    atol: float = 1e-11,
    method: str = "DOP853",
) -> AircraftTrajectory:
    """Integrate eq 44 from ``trim`` over [0, t_end] under ``commands``.

    The command profiles have a kink at each t0, so the integration restarts there
    (pieces [0, t0_1], [t0_1, t0_2], …, [.., t_end]) and the high-order method never steps
    across a derivative discontinuity.
    """
    t_end = _positive("t_end", t_end, "s")
    if isinstance(commands, Command):
        commands = (commands,)
    commands = tuple(commands)
    for c in commands:
        if not isinstance(c, Command):
            raise TensegrityError(f"commands must be Command objects, got {c!r}")
    breaks = sorted({c.t0 for c in commands if 0.0 < c.t0 < t_end})
    edges = [0.0, *breaks, t_end]

    def fun(t, x):
        de, df, thr = (float(u) for u in commanded_controls(trim, commands, t))
        return aircraft.rhs(x, de, df, thr)

    pieces = []
    x0 = trim.state
    for ta, tb in zip(edges[:-1], edges[1:], strict=False):
        sol = solve_ivp(fun, (ta, tb), x0, method=method, rtol=rtol, atol=atol, dense_output=True)
        if not sol.success or not np.all(np.isfinite(sol.y)):
            raise SimulationError(
                f"aircraft integration failed on [{ta:g}, {tb:g}] s: {sol.message}"
            )
        if np.any(sol.y[IZ] >= ATMOSPHERE_CEILING) or np.any(sol.y[IV] <= 0.0):
            raise SimulationError(
                "aircraft left the model's domain (altitude in [0, 44300) m, speed > 0)"
            )
        pieces.append((ta, tb, sol.sol))
        x0 = sol.y[:, -1]
    return AircraftTrajectory(aircraft, trim, commands, pieces, t_end)


def run_scenario(
    name: str, aircraft: Aircraft | None = None, t_end: float | None = None, **kwargs
) -> AircraftTrajectory:
    """Trim at the scenario's condition and integrate its command (see :data:`SCENARIOS`)."""
    sc = scenario(name)
    ac = aircraft if aircraft is not None else Aircraft()
    tr = ac.trim(sc.altitude, sc.speed)
    return simulate(ac, tr, sc.command, sc.t_end if t_end is None else t_end, **kwargs)
