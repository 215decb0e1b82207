"""The analytic plant: the independent Lagrangian model (``analytic/``) as a plant.

Integrators (``integrator=``):

* ``dop853`` (default): each control period integrated by scipy's DOP853 at tight tolerance
  (rtol 1e-10, atol 1e-12) with the rest lengths held, so the plant is exact to the
  integrator's tolerance and a cross-check against an engine measures the engine's
  discretisation, not this one's.
* ``rk4``: one classical Runge–Kutta step of dt per period, the same order as MuJoCo's RK4,
  for runs where speed matters (the compiled path runs several hundred times faster than
  real time; :func:`realtime_factor` measures it).

With numba (the ``perf`` extra) the right-hand side, the RK4 steps and the readings use the
compiled kernels of :mod:`analytic.compiled`; without it, the numpy reference
(:class:`analytic.dynamics.AnalyticModel`). Tests pin the two together.
"""

from __future__ import annotations

import math
import time

import numpy as np
from scipy.integrate import solve_ivp

from analytic import compiled
from analytic.dynamics import AnalyticModel
from analytic.statics import equilibrium

from ..errors import SimulationError, TensegrityError
from .base import PlantReadings
from .rigid_cabin import newton_equilibrium

RTOL, ATOL = 1e-10, 1e-12
DEFAULT_DT = 1e-3  #: same control period as the generated MuJoCo model
INTEGRATORS = ("dop853", "rk4")
EQUILIBRIUM_TOL = 1e-9  #: accept a residual acceleration (m/s², rad/s²) below this
#: bar end points as indices into the per-tendon cabin nodes of the compiled kinematics
#: (A12 is tendon 1's cabin node, A22 tendon 3's, A32 tendon 5's, B12 tendon 10's, ...)
_CABIN_BAR_TENDON = ((0, 9), (2, 10), (4, 11))


class AnalyticPlant:
    name = "analytic"
    precision = "float64"

    def __init__(self, design, *, variant: str = "rigid", dt: float | None = None, integrator: str | None = None,
                 rtol: float = RTOL, atol: float = ATOL, use_compiled: bool | None = None):
        self.design = design
        self.variant = variant
        self.model = AnalyticModel(design, variant)
        self.dt = float(DEFAULT_DT if dt is None else dt)
        if not (self.dt > 0 and np.isfinite(self.dt)):
            raise TensegrityError(f"timestep must be positive and finite (s), got {dt!r}")
        self.integrator = integrator or INTEGRATORS[0]
        if self.integrator not in INTEGRATORS:
            raise TensegrityError(f"unknown integrator {integrator!r} for analytic: choose one of {', '.join(INTEGRATORS)}")
        self.compiled = compiled.AVAILABLE if use_compiled is None else bool(use_compiled and compiled.AVAILABLE)
        self._consts = compiled.pack(design, variant)
        self.rtol, self.atol = rtol, atol
        self._base_bars = None
        self._eq = None
        self.reset(design.prestress.q0, np.zeros(6))

    def reset(self, q, qd) -> None:
        self._y = np.concatenate([np.asarray(q, dtype=float), np.asarray(qd, dtype=float)])
        self._steps = 0
        rest = self.design.prestress.rest_lengths
        self.set_tendons(rest, self.design.stiffness / rest)

    def reset_equilibrium(self) -> None:
        """At rest in the model's equilibrium: the analytic statics' solution, polished by Newton on
        this plant's own accelerations to their rounding floor."""
        if self._eq is None:
            start = equilibrium(self.design, variant=self.variant).q
            rest = self.design.prestress.rest_lengths

            def rest_acceleration(q):
                self.reset(q, np.zeros(6))
                return self.acceleration()

            self._eq = newton_equilibrium(rest_acceleration, start, tol=EQUILIBRIUM_TOL)
            self.set_tendons(rest, self.design.stiffness / rest)
        self.reset(self._eq, np.zeros(6))

    @property
    def q(self) -> np.ndarray:
        return self._y[:6].copy()

    @property
    def qd(self) -> np.ndarray:
        return self._y[6:].copy()

    @property
    def time(self) -> float:
        return self._steps * self.dt

    def read(self) -> PlantReadings:
        q = self._y[:6].copy()
        if not self.compiled:
            lengths, jac = self.model.kin.lengths_and_jacobian(q)
            a, b = self.model.kin.bar_endpoints(q)
            return PlantReadings(q, self._y[6:].copy(), lengths, jac, np.stack([a, b], axis=1))
        lengths, jac, cabin = np.empty(12), np.empty((6, 12)), np.empty((12, 3))
        compiled.kinematics(q, self._consts, lengths, jac, cabin)
        if self._base_bars is None:
            a, b = self.model.kin.bar_endpoints(q)
            self._base_bars = np.stack([a[:3], b[:3]], axis=1)
        bars = np.empty((6, 2, 3))
        bars[:3] = self._base_bars
        for i, (top, bottom) in enumerate(_CABIN_BAR_TENDON):
            bars[3 + i, 0], bars[3 + i, 1] = cabin[top], cabin[bottom]
        return PlantReadings(q, self._y[6:].copy(), lengths, jac, bars)

    def set_tendons(self, rest_lengths, spring_rates) -> None:
        self.rest = np.array(rest_lengths, dtype=float)
        self.rate = np.array(spring_rates, dtype=float)
        self.k = self.rate * self.rest  # spring rate k/l_r → k, the numpy model's parameter

    def _rhs(self, _t, y):
        if self.compiled:
            return compiled.rhs(y, self.rest, self.rate, self._consts, np.empty(12))
        return np.concatenate([y[6:], self.model.qdd(y[:6], y[6:], rest_lengths=self.rest, stiffness=self.k)])

    def step(self) -> None:
        t0 = self.time
        if self.integrator == "rk4":
            if self.compiled:
                compiled.rk4_steps(self._y, self.dt, 1, self.rest, self.rate, self._consts)
            else:
                self._y = _rk4_numpy(self._rhs, self._y, self.dt)
            ok, message = bool(np.all(np.isfinite(self._y))), "non-finite state"
        else:
            sol = solve_ivp(self._rhs, (t0, t0 + self.dt), self._y, method="DOP853", rtol=self.rtol, atol=self.atol)
            ok, message = sol.success and bool(np.all(np.isfinite(sol.y[:, -1]))), sol.message
            if ok:
                self._y = sol.y[:, -1].copy()
        if not ok:
            raise SimulationError(f"analytic integration failed in the step from t = {t0:.6g} s: {message}")
        self._steps += 1

    def acceleration(self) -> np.ndarray:
        return self._rhs(0.0, self._y)[6:].copy()

    def energy(self) -> float:
        return float(self.model.energy(self._y[:6], self._y[6:], rest_lengths=self.rest, stiffness=self.k))


def _rk4_numpy(rhs, y, dt):
    """One classical RK4 step of ``rhs`` (the numpy fallback of :func:`analytic.compiled.rk4_steps`)."""
    k1 = rhs(0.0, y)
    k2 = rhs(0.0, y + 0.5 * dt * k1)
    k3 = rhs(0.0, y + 0.5 * dt * k2)
    k4 = rhs(0.0, y + dt * k3)
    return y + dt / 6.0 * (k1 + 2.0 * k2 + 2.0 * k3 + k4)


def realtime_factor(design=None, *, integrator: str = "rk4", duration: float = 2.0, dt: float = DEFAULT_DT,
                    read: bool = True) -> dict:
    """Simulated seconds per wall-clock second of the analytic plant (the figure for ``make bench``).

    Steps the free response from the equilibrium with a small kick (what the validation cases
    do), reading the plant every step when ``read`` (what the closed loop does). The first
    step runs before the clock starts, so numba's compilation (or cache load) is not counted.
    Returns ``{"analytic_realtime_factor", "integrator", "compiled", "dt", "steps", "wall_s"}``.
    """
    from ..model.design import Design

    plant = AnalyticPlant(design or Design.paper(), dt=dt, integrator=integrator)
    plant.reset_equilibrium()
    q0 = plant.q
    plant.reset(q0, np.array([0.05, -0.04, 0.03, -0.05, 0.04, 0.06]))
    plant.step()
    plant.read()
    steps = max(1, int(math.ceil(duration / dt)))
    start = time.perf_counter()
    for _ in range(steps):
        plant.step()
        if read:
            plant.read()
    wall = time.perf_counter() - start
    return {"analytic_realtime_factor": steps * dt / wall, "integrator": integrator, "compiled": plant.compiled,
            "dt": dt, "steps": steps, "wall_s": wall}
